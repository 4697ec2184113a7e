#!/usr/bin/env bash
# The whole test suite (docs/testing.md), in four stages, each in its own build tree:
#   release  build/       Release; every test with ctest, incl. the vcan tests (qemu guest where the
#                         kernel has no CAN) and the systemd checks
#   asan     build-asan/  ASan + UBSan, Debug at -O1, -Werror; the tests labelled unit and threaded
#   tsan     build-tsan/  TSan, Debug at -O1, -Werror; the tests labelled threaded
#   fuzz     build-fuzz/  clang 14, libFuzzer + ASan + UBSan: each harness of tests/fuzz for
#                         PDR_FUZZ_SECONDS (30) from its seed corpus (tools/fuzz.sh)
# Every sanitizer report fails its stage: -fno-sanitize-recover=all, halt_on_error=1, and the reports
# go to <tree>/sanitizer-logs/, which must be empty at the end (a report in a child process, e.g.
# pdrd run by a test, counts too). At the end: wall and CPU time of each step, and which failed.
#
#   tools/test.sh                  all four stages (what .ci/run runs)
#   tools/test.sh asan tsan        only these stages, in this order
# Build trees: PDR_BUILD_DIR (release), PDR_ASAN_BUILD_DIR, PDR_TSAN_BUILD_DIR, PDR_FUZZ_BUILD_DIR.
# PDR_FUZZ_SECONDS: each fuzzer's time (30). Exit status 0 only if
# every step of every stage selected passed.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PDR_BUILD_DIR:-$root/build}"
build_asan="${PDR_ASAN_BUILD_DIR:-$root/build-asan}"
build_tsan="${PDR_TSAN_BUILD_DIR:-$root/build-tsan}"
jobs=$(nproc)

stages=("$@")
((${#stages[@]})) || stages=(release asan tsan fuzz)
for s in "${stages[@]}"; do
  case "$s" in
    release|asan|tsan|fuzz) ;;
    *) echo "test.sh: unknown stage '$s' (expected release, asan, tsan, fuzz)" >&2; exit 2 ;;
  esac
done

# --vcan: also what the vcan harness needs (the tests labelled vcan run through tools/vcan/run.sh:
# natively where the kernel has vcan, else in a qemu guest; docs/vcan_harness.md).
"$root/tools/install-deps.sh" --vcan

# The sanitizer trees: Debug (assertions on: PDR_ASSERT, Eigen's index checks and
# EIGEN_RUNTIME_NO_MALLOC in the tests) at -O1 (several times faster than -O0 under the sanitizers,
# as fast as -O2 for the slowest tests, and quicker to build), warnings as errors, no benchmarks;
# only the test targets of their labels
# (tests_unit, tests_threaded: tests/CMakeLists.txt), which include the programs the tests run.
sanitizer_cmake_args=(-DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-g -O1" -DPDR_WERROR=ON
                      -DPDR_BUILD_BENCH=OFF)
supp="$root/tools/sanitizers"

# Steps: name, wall s, user+sys CPU s (of the children), status.
step_names=()
step_wall=()
step_cpu=()
step_status=()

# Sets cpu_s to the user+sys CPU seconds of this shell's finished children so far. `times` must run
# in this shell (not in a $(...) subshell, which has no children of its own yet).
times_file=$(mktemp)
cpu_now() {
  times >"$times_file"
  cpu_s=$(awk 'NR == 2 {
                 t = 0
                 for (i = 1; i <= 2; ++i) { split($i, p, "m"); sub("s", "", p[2]); t += p[1] * 60 + p[2] }
                 printf "%.1f", t
               }' "$times_file")
}

# step NAME COMMAND...: runs COMMAND, records its times and status; never exits the script.
step() {
  local name=$1
  shift
  echo
  echo "=== test.sh: $name: $*"
  local t0 c0 rc=0
  t0=$EPOCHREALTIME
  cpu_now
  c0=$cpu_s
  "$@" || rc=$?
  cpu_now
  step_names+=("$name")
  step_wall+=("$(awk -v a="$t0" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.0f", b - a }')")
  step_cpu+=("$(awk -v a="$c0" -v b="$cpu_s" 'BEGIN { printf "%.0f", b - a }')")
  step_status+=("$rc")
  if ((rc != 0)); then
    echo "=== test.sh: $name FAILED (status $rc)"
  fi
  return 0
}

# A stage's steps after a failed one are not run (a failed build leaves nothing to test).
last_failed() { ((${#step_status[@]})) && ((step_status[-1] != 0)); }
skip() {
  step_names+=("$1")
  step_wall+=(-)
  step_cpu+=(-)
  step_status+=(skipped)
}

# Fails if the sanitizers wrote any report into DIR (listing them), else passes.
no_reports() {
  local dir=$1 f
  shopt -s nullglob
  local reports=("$dir"/*)
  shopt -u nullglob
  ((${#reports[@]} == 0)) && { echo "no sanitizer reports in $dir"; return 0; }
  for f in "${reports[@]}"; do
    echo "--- $f"
    head -n 80 "$f"
  done
  echo "${#reports[@]} sanitizer report(s) in $dir" >&2
  return 1
}

# The Release build's compiler output is also kept, to count its warnings for the summary (the
# sanitizer builds fail on any: -Werror).
release_log=$(mktemp)
trap 'rm -f "$release_log" "$times_file"' EXIT
release_build() { PDR_BUILD_DIR="$build" "$root/tools/build.sh" --vcan 2>&1 | tee "$release_log"; }
# run_ctest CTEST-ARGS...: ctest, and a failure if any test did not run (a GTEST_SKIP or a missing
# executable is reported as not run, which ctest's own status does not count as a failure).
run_ctest() {
  local out rc=0
  out=$(mktemp)
  "$@" 2>&1 | tee "$out" || rc=$?
  if grep -q 'The following tests did not run' "$out"; then
    echo "test.sh: tests that did not run fail the step (docs/testing.md)" >&2
    ((rc)) || rc=1
  fi
  rm -f "$out"
  return "$rc"
}
release_ctest() { run_ctest ctest --test-dir "$build" --output-on-failure -j "$jobs"; }

sanitizer_build() {  # TREE SANITIZER "TARGET..." [WRAPPER...]
  local tree=$1 sanitizer=$2 targets
  read -ra targets <<<"$3"
  shift 3
  cmake -S "$root" -B "$tree" "${sanitizer_cmake_args[@]}" "-DPDR_SANITIZER=$sanitizer" >/dev/null &&
    "$@" cmake --build "$tree" -j "$jobs" --target "${targets[@]}"
}
sanitizer_ctest() {  # TREE LABEL-REGEX [WRAPPER...]
  local tree=$1 labels=$2
  shift 2
  # --timeout: the default for tests without their own TIMEOUT (ctest's is 1500 s); the slowest
  # sanitized test takes about 6 min on a loaded 2-core host.
  run_ctest "$@" ctest --test-dir "$tree" --output-on-failure -j "$jobs" -L "$labels" --no-tests=error --timeout 900
}

# The sanitizers' options (they only affect sanitizer builds, so they are set for the whole script;
# the build steps need them too: gtest discovery runs the test executables). A report ends the
# process with its own exit status (ASan 86, UBSan 87, TSan 66), never one of pdr's (0, 1, 2), and is
# written to the tree's sanitizer-logs/ (mode 1777: a test runs pdrd as nobody).
asan_logs="$build_asan/sanitizer-logs"
tsan_logs="$build_tsan/sanitizer-logs"
export ASAN_OPTIONS="halt_on_error=1:exitcode=86:detect_leaks=1:detect_stack_use_after_return=1:check_initialization_order=1:strict_init_order=1:log_path=$asan_logs/asan"
export UBSAN_OPTIONS="halt_on_error=1:exitcode=87:print_stacktrace=1:log_path=$asan_logs/ubsan"
export TSAN_OPTIONS="halt_on_error=1:exitcode=66:second_deadlock_stack=1:suppressions=$supp/tsan.supp:log_path=$tsan_logs/tsan"

# GCC 12's TSan maps its shadow at fixed addresses and dies with "unexpected memory mapping" when
# the kernel puts the executable or a library elsewhere, which high ASLR entropy
# (vm.mmap_rnd_bits > 28) makes likely. The TSan steps run with ASLR off for their own processes
# only (setarch -R: the personality flag is inherited by every child, so pdrd run by a test has it
# too); the host's sysctl is left alone.
no_aslr=(setarch "$(uname -m)" -R)

for s in "${stages[@]}"; do
  case "$s" in
    release)
      step "release build" release_build
      if last_failed; then skip "release ctest"; else step "release ctest" release_ctest; fi
      ;;
    asan)
      rm -rf "$asan_logs" && mkdir -p -m 1777 "$asan_logs"
      step "asan build" sanitizer_build "$build_asan" "address;undefined" "tests_unit tests_threaded"
      if last_failed; then skip "asan tests"; else step "asan tests" sanitizer_ctest "$build_asan" '^(unit|threaded)$'; fi
      step "asan reports" no_reports "$asan_logs"
      ;;
    tsan)
      rm -rf "$tsan_logs" && mkdir -p -m 1777 "$tsan_logs"
      step "tsan build" sanitizer_build "$build_tsan" thread tests_threaded "${no_aslr[@]}"
      if last_failed; then skip "tsan tests"; else step "tsan tests" sanitizer_ctest "$build_tsan" '^threaded$' "${no_aslr[@]}"; fi
      step "tsan reports" no_reports "$tsan_logs"
      ;;
    fuzz)
      step "fuzz" "$root/tools/fuzz.sh" "${PDR_FUZZ_SECONDS:-30}"
      ;;
  esac
done

echo
echo "=== test.sh: summary (wall and user+sys CPU seconds; $jobs jobs; load average now $(cut -d' ' -f1-3 /proc/loadavg))"
failed=()
total_wall=0
total_cpu=0
for i in "${!step_names[@]}"; do
  st=${step_status[$i]}
  case "$st" in
    0) verdict=passed ;;
    skipped) verdict="skipped (an earlier step of the stage failed)" ;;
    *) verdict="FAILED (status $st)"; failed+=("${step_names[$i]}") ;;
  esac
  printf '  %-14s wall %6s s   cpu %6s s   %s\n' "${step_names[$i]}" "${step_wall[$i]}" "${step_cpu[$i]}" "$verdict"
  if [[ ${step_wall[$i]} != - ]]; then
    total_wall=$((total_wall + step_wall[i]))
    total_cpu=$((total_cpu + step_cpu[i]))
  fi
done
printf '  %-14s wall %6s s   cpu %6s s\n' total "$total_wall" "$total_cpu"
if [[ " ${stages[*]} " == *" release "* ]]; then
  echo "  release build: $(grep -c 'warning:' "$release_log" || true) compiler warning(s) in what it compiled"
fi
if ((${#failed[@]})); then
  echo "test.sh: FAILED: ${failed[*]}" >&2
  exit 1
fi
echo "test.sh: all stages passed (${stages[*]})"
