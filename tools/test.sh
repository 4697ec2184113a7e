#!/usr/bin/env bash
# The whole test suite: installs missing packages, builds Release, runs every test with ctest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PDR_BUILD_DIR:-$root/build}"
PDR_BUILD_DIR="$build" "$root/tools/build.sh"
ctest --test-dir "$build" --output-on-failure -j "$(nproc)"
echo "test.sh: the SocketCanVcanTest.* tests (label vcan) need kernel CAN and were NOT run here;" \
     "they are disabled in this suite, not counted as passed, and run where vcan0 exists (issue 5's harness)."
