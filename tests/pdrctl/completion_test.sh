#!/usr/bin/env bash
# tools/pdrctl/pdrctl.bash-completion: sourced into a plain bash (no bash-completion package), the
# completion function offers the commands, the options, retuner's actions and file names.
#   completion_test.sh COMPLETION_FILE
# Prints "FAIL: ..." for each wrong completion and exits 1 if there is any.
set -u
source "$1" || { echo "FAIL: cannot source $1"; exit 1; }
complete -p pdrctl >/dev/null || { echo "FAIL: no completion registered for pdrctl"; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
touch "$tmp/trace.csv" "$tmp/other.txt"
fails=0

# expect "WORDS..." "EXPECTED (sorted, space-separated)": completes the last word of WORDS.
expect() {
  local line=$1 want=$2
  read -r -a COMP_WORDS <<<"$line"
  [[ $line == *" " ]] && COMP_WORDS+=("")
  COMP_CWORD=$((${#COMP_WORDS[@]} - 1))
  COMPREPLY=()
  _pdrctl
  local got
  got=$(printf '%s\n' "${COMPREPLY[@]}" | sort | xargs)
  if [[ $got == "$want" ]]; then
    echo "PASS: '$line' -> $got"
  else
    echo "FAIL: '$line': expected '$want', got '$got'"
    fails=$((fails + 1))
  fi
}

expect "pdrctl " "abort disable enable identify metrics record reload reset-faults retuner set-reference status watch"
expect "pdrctl re" "record reload reset-faults retuner"
expect "pdrctl --" "--help --json --socket --timeout-s --version"
expect "pdrctl --socket /x.sock ret" "retuner"
expect "pdrctl --timeout-s 3 st" "status"
expect "pdrctl retuner " "analyze-now freeze status thaw"
expect "pdrctl retuner th" "thaw"
expect "pdrctl watch --r" "--rate-hz"
expect "pdrctl record --d" "--duration-s"
expect "pdrctl record $tmp/tr" "$tmp/trace.csv"
expect "pdrctl --socket $tmp/oth" "$tmp/other.txt"
expect "pdrctl --json status --" "--help --json --socket --timeout-s --version"
expect "pdrctl identify " "relay result step"
expect "pdrctl identify step st" "steady_band= steady_window_s= step_u="
expect "pdrctl identify relay d_" "d_high= d_low="
expect "pdrctl identify step --w" "--wait"
expect "pdrctl identify step --yaml $tmp/oth" "$tmp/other.txt"
echo "completion test: $fails failure(s)"
[[ $fails -eq 0 ]]
