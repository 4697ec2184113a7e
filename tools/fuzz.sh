#!/usr/bin/env bash
# libFuzzer over every parser of outside input (docs/testing.md, "Fuzzing"): builds the harnesses of
# tests/fuzz with clang++-14, -fsanitize=fuzzer plus ASan and UBSan (every report fatal; warnings
# are errors, as in the sanitizer trees), and runs
# each for SECONDS from its seed corpus (tests/fuzz/corpus/NAME, and the shipped configs for the
# loaders). Prints per harness: executions, coverage (edges), features, corpus size, exec/s.
# A crash, a leak, a sanitizer report, a timeout (> 10 s on one input) or an out-of-memory
# (> 2048 MB) fails the run; its input is kept in BUILD/fuzz-artifacts/ — make it a regression test.
#   tools/fuzz.sh [SECONDS] [HARNESS...]      default 30 s each (at least 1), every harness
# Build tree: PDR_FUZZ_BUILD_DIR (default build-fuzz). The corpus grown by a run stays in
# BUILD/fuzz-corpus/NAME (not in the repository).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tree="${PDR_FUZZ_BUILD_DIR:-$root/build-fuzz}"
seconds=30
if (($#)) && [[ $1 =~ ^[0-9]+$ ]]; then
  seconds=$1
  shift
fi
# 0 would be libFuzzer's "no limit": a CI run that never ends.
((seconds >= 1)) || { echo "fuzz.sh: SECONDS must be at least 1 ('$seconds')" >&2; exit 2; }
"$root/tools/install-deps.sh" --fuzz
harnesses=(fuzz_frames fuzz_cannelloni fuzz_canopen fuzz_daemon_config fuzz_plant_config fuzz_scenario
           fuzz_record_csv fuzz_control)
(($#)) && harnesses=("$@")
mkdir -p "$tree"
san="-fsanitize=fuzzer-no-link,address,undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer"
cmake -S "$root" -B "$tree" -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-g -O1" \
  "-DCMAKE_CXX_FLAGS=$san" "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined" \
  -DPDR_WERROR=ON -DPDR_BUILD_FUZZ=ON -DPDR_BUILD_TESTS=OFF -DPDR_BUILD_BENCH=OFF -DPDR_BUILD_TOOLS=ON >"$tree/configure.log" 2>&1 ||
  { cat "$tree/configure.log"; exit 1; }
cmake --build "$tree" -j "$(nproc)" --target "${harnesses[@]}" >"$tree/build.log" 2>&1 ||
  { tail -40 "$tree/build.log"; echo "fuzz.sh: the build failed ($tree/build.log)" >&2; exit 1; }
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:halt_on_error=1:allocator_may_return_null=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
mkdir -p "$tree/fuzz-artifacts"
fails=0
printf '%-20s %12s %8s %8s %8s %10s  %s\n' harness executions cov ft corpus exec/s result
for h in "${harnesses[@]}"; do
  seeds=("$root/tests/fuzz/corpus/$h")
  case "$h" in
    fuzz_daemon_config) seeds+=("$root/config/pdrd.yaml" "$root/config/examples") ;;
    fuzz_plant_config) seeds+=("$root/config/plant") ;;
    fuzz_scenario) seeds+=("$root/config/scenarios") ;;
  esac
  work="$tree/fuzz-corpus/$h"
  mkdir -p "$work"
  # Seed files (not directories) go in as a directory of their own: libFuzzer takes directories.
  dirs=()
  for s in "${seeds[@]}"; do
    if [[ -d $s ]]; then dirs+=("$s"); elif [[ -f $s ]]; then mkdir -p "$work.seeds" && cp "$s" "$work.seeds/" && dirs+=("$work.seeds"); fi
  done
  log="$tree/$h.log"
  if "$tree/tests/fuzz/$h" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
       -artifact_prefix="$tree/fuzz-artifacts/$h-" "$work" "${dirs[@]}" >"$log" 2>&1; then result=ok
  else result="FAILED ($log)"; fails=$((fails + 1)); fi
  done_line=$(grep -E '^#[0-9]+[[:space:]]+DONE' "$log" | tail -1 || true)
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1 || true)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1 || true)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$done_line")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$done_line")
  corp=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$done_line")
  printf '%-20s %12s %8s %8s %8s %10s  %s\n' "$h" "${execs:--}" "${cov:--}" "${ft:--}" "${corp:--}" "${rate:--}" "$result"
  [[ $result == ok ]] || grep -E "ERROR|SUMMARY|runtime error|deadly|Test unit written|what\(\)" "$log" | head -5 || true
done
((fails == 0)) && echo "fuzz.sh: ${#harnesses[@]} harnesses, ${seconds} s each, no crash" || echo "fuzz.sh: $fails harness(es) FAILED"
exit $((fails > 0))
