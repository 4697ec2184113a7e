#!/usr/bin/env bash
# Self-test of the vcan harness (ctest: vcan.harness). One harness run checks what the end-to-end
# tests rely on: COMMAND's exit status, stdout and stderr kept apart, arguments with spaces, the
# environment passed (PATH, HOME, PDR_*, GTEST_*), the working directory, a writable share, /tmp,
# loopback up, two vcan interfaces up, and can-utils (cansend -> candump) as a peer on vcan0.
# Plus the harness's own failure status (125) for bad arguments.
#   tools/vcan/selftest.sh [--mode auto|native|qemu] SCRATCH_DIR
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
mode=auto
if [[ "${1:-}" == --mode ]]; then mode="$2"; shift 2; fi
scratch="${1:?usage: selftest.sh [--mode M] SCRATCH_DIR}"
mkdir -p "$scratch"
scratch=$(cd "$scratch" && pwd)
work=$(mktemp -d "$scratch/vcan-selftest.XXXXXX")
trap 'rm -rf "$work"' EXIT
failures=0
check() {  # DESCRIPTION COMMAND...
  local what="$1"
  shift
  if "$@"; then echo "ok: $what"; else echo "FAILED: $what"; failures=$((failures + 1)); fi
}

rc=0
"$here/run.sh" --mode nonsense -- true 2>/dev/null || rc=$?
check "a bad --mode is a harness failure (125)" test "$rc" -eq 125
rc=0
"$here/run.sh" --writable relative/dir -- true 2>/dev/null || rc=$?
check "a relative --writable is a harness failure (125)" test "$rc" -eq 125

# The guest side: writes what it saw, prints to both streams, exits 42.
cat > "$work/inside.sh" <<'EOF'
#!/bin/bash
out="$1"; shift
{
  echo "args=$#|$1|$2"
  echo "cwd=$(pwd)"
  echo "selftest=${PDR_VCAN_SELFTEST:-unset}"
  echo "gtest=${GTEST_SELFTEST:-unset}"
  echo "harness=${PDR_VCAN_HARNESS:-unset}"
  echo "other=${VCAN_SELFTEST_OTHER:-unset}"
  ip -o link show dev vcan0 | grep -q '[<,]UP[,>]' && echo "vcan0=up"
  ip -o link show dev vcan1 | grep -q '[<,]UP[,>]' && echo "vcan1=up"
  ip -o link show dev lo | grep -q '[<,]UP[,>]' && echo "lo=up"
  echo x > /tmp/selftest && echo "tmp=writable"
  candump -n 1 vcan0 > /tmp/candump.txt &
  dump=$!
  while kill -0 "$dump" 2>/dev/null; do  # until candump, once it has bound, got one (no time limit
    cansend vcan0 123#DEADBEEF             # but the harness's --timeout-s, which ends a hang)
    sleep 0.2
  done
  kill "$dump" 2>/dev/null
  wait "$dump"
  grep -q '123.*DE AD BE EF' /tmp/candump.txt && echo "candump=ok"
} > "$out"
echo "to stdout"
echo "to stderr" >&2
exit 42
EOF
chmod +x "$work/inside.sh"

rc=0
(cd "$work" && PDR_VCAN_SELFTEST="a b" GTEST_SELFTEST=g VCAN_SELFTEST_OTHER=o \
   "$here/run.sh" --mode "$mode" --ifaces vcan0,vcan1 --writable "$work" --timeout-s 300 \
   -- ./inside.sh "$work/seen.txt" "one arg" 'two $args' > "$work/stdout" 2> "$work/stderr") || rc=$?
harness=$(sed -n 's/^harness=//p' "$work/seen.txt" 2>/dev/null || true)
echo "--- harness stderr:"
grep '^vcan harness' "$work/stderr" || true
echo "--- seen in the harness:"
cat "$work/seen.txt" 2>/dev/null || echo "(nothing: $work/seen.txt was not written)"
echo "---"
check "COMMAND's exit status comes back (42, got $rc)" test "$rc" -eq 42
check "COMMAND's stdout comes back on stdout" grep -qx 'to stdout' "$work/stdout"
check "COMMAND's stderr comes back on stderr" grep -qx 'to stderr' "$work/stderr"
check "stdout and stderr are not mixed" bash -c "! grep -q 'to stderr' '$work/stdout' && ! grep -q 'to stdout' '$work/stderr'"
check "the writable share is written" test -s "$work/seen.txt"
check "arguments keep their spaces and \$" grep -qxF 'args=2|one arg|two $args' "$work/seen.txt"
check "cwd is the caller's" grep -qxF "cwd=$work" "$work/seen.txt"
check "PDR_* is passed" grep -qxF 'selftest=a b' "$work/seen.txt"
check "GTEST_* is passed" grep -qx 'gtest=g' "$work/seen.txt"
check "PDR_VCAN_HARNESS says native or qemu" grep -qE '^harness=(native|qemu)$' "$work/seen.txt"
if [[ "$harness" == qemu ]]; then
  check "other variables are not passed into the guest" grep -qx 'other=unset' "$work/seen.txt"
fi
check "vcan0 is up" grep -qx 'vcan0=up' "$work/seen.txt"
check "vcan1 is up" grep -qx 'vcan1=up' "$work/seen.txt"
check "lo is up" grep -qx 'lo=up' "$work/seen.txt"
check "/tmp is writable" grep -qx 'tmp=writable' "$work/seen.txt"
check "candump sees cansend's frame on vcan0" grep -qx 'candump=ok' "$work/seen.txt"

if ((failures > 0)); then
  echo "vcan harness self-test: $failures check(s) FAILED (mode ${harness:-unknown})"
  echo "--- COMMAND's stderr:"
  cat "$work/stderr"
  exit 1
fi
echo "vcan harness self-test: all checks passed (mode $harness)"
