#!/usr/bin/env bash
# The demo: until pdrd and pdr-plant exist, it simulates the paper's manipulator example (c)
# with every controller, prints the Table-1-style comparison and writes a plot; then runs (c)
# with tau_s: auto, where the controller finds the gear period by itself and retunes online.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PDR_BUILD_DIR:-$root/build}"
mkdir -p "$root/out"
echo "demo: building pdr (Release, $build; log: out/build.log) ..."
if ! PDR_BUILD_DIR="$build" "$root/tools/build.sh" >"$root/out/build.log" 2>&1; then
  tail -n 40 "$root/out/build.log"
  echo "demo: the build failed (full log: out/build.log)" >&2
  exit 1
fi
out="$root/out"
"$build/tools/offline_sim/pdr-sim" "$root/config/scenarios/c_manipulator.yaml" \
  --controller all --plot "$out/c_manipulator.png" --json "$out/c_manipulator.json"
echo "plot: $out/c_manipulator.png"
echo
echo "== the same manipulator with tau_s: auto (online identification of the gear period) =="
"$build/tools/offline_sim/pdr-sim" "$root/config/scenarios/c_auto.yaml" --controller proposed \
  --plot "$out/c_auto.png" --json "$out/c_auto.json" | sed -n '/^controller  *ISE/,$p' | grep -v ' discard '
echo "plot: $out/c_auto.png"
