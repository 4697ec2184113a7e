#!/usr/bin/env bash
# The demo: until pdrd and pdr-plant exist, it simulates the paper's manipulator example (c)
# with every controller, prints the Table-1-style comparison and writes a plot.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PDR_BUILD_DIR:-$root/build}"
PDR_BUILD_DIR="$build" "$root/tools/build.sh" >/dev/null
out="$root/out"
mkdir -p "$out"
"$build/tools/offline_sim/pdr-sim" "$root/config/scenarios/c_manipulator.yaml" \
  --controller all --plot "$out/c_manipulator.png" --json "$out/c_manipulator.json"
echo "plot: $out/c_manipulator.png"
