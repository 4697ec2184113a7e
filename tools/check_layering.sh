#!/usr/bin/env bash
# The include layering of docs/architecture.md, checked on every #include of src/ and tools/ (the
# CMake link graph cannot catch a stray system header: yaml-cpp, <thread> and spdlog are on the
# default include path of every target).
#   tools/check_layering.sh [ROOT]      ROOT: a tree with src/ and tools/ (default: this repository)
# Prints one "FAIL: file:line: #include X: why" per violation and exits 1 if there is any, else
# prints the number of includes checked and exits 0.
set -euo pipefail
root=${1:-$(cd "$(dirname "$0")/.." && pwd)}
[[ -d $root/src ]] || { echo "check_layering: no src/ under $root" >&2; exit 2; }

# The C++ standard library headers (C++20) and the C ones in their <cxxx> form.
std_headers=" algorithm any array atomic bit bitset charconv chrono compare complex concepts condition_variable
  deque exception execution filesystem format forward_list fstream functional future initializer_list iomanip ios
  iosfwd iostream istream iterator limits list locale map memory memory_resource mutex new numbers numeric
  optional ostream queue random ranges ratio regex scoped_allocator set shared_mutex source_location span
  sstream stack stdexcept stop_token streambuf string string_view syncstream system_error thread tuple
  type_traits typeindex typeinfo unordered_map unordered_set utility valarray variant vector version
  cassert cctype cerrno cfenv cfloat cinttypes climits clocale cmath csetjmp csignal cstdarg cstddef cstdint
  cstdio cstdlib cstring ctime cuchar cwchar cwctype "
# control/ is the diagram: no threads, no locks, no clocks.
control_forbidden=" thread mutex shared_mutex condition_variable future stop_token chrono ctime atomic "
posix_headers=" unistd.h fcntl.h poll.h pthread.h sched.h signal.h time.h malloc.h errno.h grp.h pwd.h termios.h "
std_headers=" $(echo $std_headers) "  # one space between names, for the " name " matches below
control_forbidden=" $(echo $control_forbidden) "

# Project modules each module may include (its own always), and system categories it may use.
declare -A may_include=(
  [common]=""
  [control]="common"
  [analysis]="common control"
  [plant]="common control"
  [can]="common"
  [canopen]="common can"
  [runtime]="common control can canopen"
  [config]="common control analysis plant can canopen runtime"
  [app]="common control analysis plant can canopen runtime config"
  [offline_sim]="common control analysis plant config"
  [plant_emulator]="common control plant can canopen runtime config"
  [pdrctl]="common"
)
declare -A may_use=(
  [common]="std"
  [control]="std eigen"
  [analysis]="std eigen fftw"
  [plant]="std"
  [can]="std posix"
  [canopen]="std posix"
  [runtime]="std posix"
  [config]="std posix yaml"
  [app]="std posix spdlog json"
  [offline_sim]="std posix"
  [plant_emulator]="std posix spdlog"
  [pdrctl]="std posix json"
)

category_of() {  # system header -> cat = std | posix | eigen | yaml | spdlog | fftw | json | other (no fork)
  local h=$1
  if [[ $std_headers == *" $h "* ]]; then cat=std
  elif [[ $h == Eigen/* || $h == unsupported/Eigen/* ]]; then cat=eigen
  elif [[ $h == yaml-cpp/* ]]; then cat=yaml
  elif [[ $h == spdlog/* ]]; then cat=spdlog
  elif [[ $h == fftw3.h ]]; then cat=fftw
  elif [[ $h == nlohmann/* ]]; then cat=json
  elif [[ $h == linux/* || $h == sys/* || $h == net/* || $h == netinet/* || $h == arpa/* || $posix_headers == *" $h "* ]]; then cat=posix
  else cat=other
  fi
}

fails=0 checked=0
fail() { echo "FAIL: $1"; fails=$((fails + 1)); }

while IFS= read -r -d '' file; do
  rel=${file#"$root"/}
  case $rel in
    src/*) module=${rel#src/}; module=${module%%/*} ;;
    tools/*/*) module=${rel#tools/}; module=${module%%/*} ;;
    *) continue ;;
  esac
  [[ -n ${may_use[$module]+x} ]] || { fail "$rel: module '$module' is not in the layering table (docs/architecture.md)"; continue; }
  while IFS= read -r numbered; do
    lineno=${numbered%%:*} line=${numbered#*:}
    [[ $line =~ ^[[:space:]]*#[[:space:]]*include[[:space:]]*([\<\"])([^\>\"]+)[\>\"] ]] || continue
    checked=$((checked + 1))
    kind=${BASH_REMATCH[1]} header=${BASH_REMATCH[2]}
    close='"'
    [[ $kind == '<' ]] && close='>'
    where="$rel:$lineno: #include $kind$header$close"
    if [[ $kind == '"' ]]; then
      target=${header%%/*}
      [[ $header == */* ]] || { fail "$where: a project include is spelled from src/ (\"module/file.hpp\")"; continue; }
      [[ $target == "$module" ]] && continue
      [[ " ${may_include[$module]} " == *" $target "* ]] || fail "$where: $module/ may not depend on $target/"
    else
      category_of "$header"
      if [[ $cat == other ]]; then
        fail "$where: $module/ may not use this header (not in the layering table)"
        continue
      fi
      if [[ " ${may_use[$module]} " != *" $cat "* ]]; then
        fail "$where: $module/ may not use $cat headers"
        continue
      fi
      if [[ $module == control && $control_forbidden == *" $header "* ]]; then
        fail "$where: control/ is the diagram: no threads, locks, atomics or clocks"
      fi
      if [[ $cat == fftw && $rel != src/analysis/spectrum.cpp ]]; then
        fail "$where: FFTW is planned in src/analysis/spectrum.cpp only (its planner is not thread-safe)"
      fi
    fi
  done < <(grep -n '^[[:space:]]*#[[:space:]]*include' "$file" || true)
done < <(find "$root/src" "$root/tools" -type f \( -name '*.hpp' -o -name '*.cpp' -o -name '*.h' \) -print0 | sort -z)

if ((fails > 0)); then
  echo "check_layering: $fails violation(s) of the layering in docs/architecture.md"
  exit 1
fi
echo "check_layering: $checked includes follow the layering of docs/architecture.md"
