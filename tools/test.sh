#!/usr/bin/env bash
# The whole test suite: installs missing packages, builds Release, runs every test with ctest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PDR_BUILD_DIR:-$root/build}"
# --vcan: also what the vcan harness needs (the tests labelled vcan run through tools/vcan/run.sh:
# natively where the kernel has vcan, else in a qemu guest; docs/vcan_harness.md).
PDR_BUILD_DIR="$build" "$root/tools/build.sh" --vcan
ctest --test-dir "$build" --output-on-failure -j "$(nproc)"
