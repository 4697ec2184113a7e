#!/usr/bin/env bash
# The whole test suite: installs missing packages, builds Release, runs every test with ctest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PDR_BUILD_DIR:-$root/build}"
PDR_BUILD_DIR="$build" "$root/tools/build.sh"
ctest --test-dir "$build" --output-on-failure -j "$(nproc)"
