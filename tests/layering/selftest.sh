#!/usr/bin/env bash
# The layering check is shown able to fail: on a copy of src/ and tools/ it passes, and each stray
# include injected into the copy (one at a time) makes it fail with exactly that violation.
#   tests/layering/selftest.sh SOURCE_DIR
set -u
src=$1
check="$src/tools/check_layering.sh"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
fresh() {
  rm -rf "$tmp/tree"
  mkdir -p "$tmp/tree"
  (cd "$src" && find src tools -type f \( -name '*.hpp' -o -name '*.cpp' -o -name '*.h' \) -print0 |
     xargs -0 cp --parents -t "$tmp/tree")
}
fresh
if out=$(bash "$check" "$tmp/tree"); then
  echo "PASS: the pristine copy passes ($out)"
else
  echo "FAIL: the pristine copy fails:"
  echo "$out"
  fails=$((fails + 1))
fi
# file | line to add | the message the check must print
cases=(
  "src/control/comb_filter.hpp|#include <yaml-cpp/yaml.h>|control/ may not use yaml headers"
  "src/control/controller.cpp|#include <thread>|control/ is the diagram: no threads, locks, atomics or clocks"
  "src/control/u2_path.hpp|#include <chrono>|control/ is the diagram"
  "src/runtime/control_loop.cpp|#include \"app/supervisor.hpp\"|runtime/ may not depend on app/"
  "src/runtime/control_loop.cpp|#include <spdlog/spdlog.h>|runtime/ may not use spdlog headers"
  "src/analysis/retuner.cpp|#include <fftw3.h>|FFTW is planned in src/analysis/spectrum.cpp only"
  "src/can/bus.hpp|#include \"control/controller.hpp\"|can/ may not depend on control/"
  "tools/offline_sim/simulation.cpp|#include <yaml-cpp/yaml.h>|offline_sim/ may not use yaml headers"
  "src/plant/disturbance.cpp|#include <boost/asio.hpp>|plant/ may not use this header"
)
for c in "${cases[@]}"; do
  IFS='|' read -r file line message <<<"$c"
  fresh
  printf '%s\n' "$line" >>"$tmp/tree/$file"
  out=$(bash "$check" "$tmp/tree")
  rc=$?
  if [[ $rc -eq 1 ]] && grep -qF -- "FAIL: $file:" <<<"$out" && grep -qF -- "$message" <<<"$out"; then
    echo "PASS: '$line' in $file is refused: $message"
  else
    echo "FAIL: '$line' in $file: status $rc, expected 1 and '$message'; the check printed:"
    echo "$out"
    fails=$((fails + 1))
  fi
done
echo "layering self-test: $fails failure(s)"
[[ $fails -eq 0 ]]
