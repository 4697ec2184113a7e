#!/usr/bin/env bash
# The demo: the forging manipulator's rotation axis (Shen & Li 2014, example (c)) emulated by
# pdr-plant on vcan0/vcan1, controlled by pdrd over real SocketCAN — natively where vcan exists, else
# in a qemu guest booting Debian's kernel (tools/vcan/run.sh says which) — once with Åström's
# modified Smith predictor and once with the proposed periodic-disturbance rejection, at the same
# time, with the gear disturbance (0.23 Hz and harmonics) and noise. Then the Table-1 comparison of
# the two runs (ISE/IAE/ITAE, steady ripple, ratios to astrom) next to what pdr-sim predicts, and a plot.
#   PDR_DEMO_DURATION_S (default 90), PDR_DEMO_RATE_HZ (default 250)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PDR_BUILD_DIR:-$root/build}"
duration="${PDR_DEMO_DURATION_S:-90}"
rate="${PDR_DEMO_RATE_HZ:-250}"
out="$root/out"
mkdir -p "$out"
echo "demo: building pdr (Release, $build; log: out/build.log) ..."
if ! PDR_BUILD_DIR="$build" "$root/tools/build.sh" --vcan >"$out/build.log" 2>&1; then
  tail -n 40 "$out/build.log"
  echo "demo: the build failed (full log: out/build.log)" >&2
  exit 1
fi
runs="$out/demo"
rm -rf "$runs"
mkdir -p "$runs"
echo "demo: pdr-plant + pdrd over vcan, astrom (vcan0) and proposed (vcan1), $duration s each at $rate Hz ..."
"$root/tools/vcan/run.sh" --ifaces vcan0,vcan1 --writable "$runs" --timeout-s $((duration * 4 + 120)) -- \
  "$root/tools/e2e/guest_runs.sh" demo "$build" "$runs" "$duration" "$rate"
for k in astrom proposed; do
  grep -q "exit 0" "$runs/$k.rc" || { echo "demo: the $k run failed:" >&2; tail -n 20 "$runs/$k.pdrd.log" >&2; exit 1; }
  echo "  $k: $(grep -o 'pdrd: [0-9]* cycles.*' "$runs/$k.pdrd.log")"
done
echo
"$build/tools/offline_sim/pdr-report" "$root/config/scenarios/c_manipulator.yaml" \
  --set sample_rate_hz="$rate" --set duration_s="$duration" --set metrics.steady_from_s=$((duration / 2)) \
  --run astrom="$runs/astrom.trace.csv" --run proposed="$runs/proposed.trace.csv" --predict \
  --plot "$out/demo.png" --json "$out/demo.json"
echo "traces, daemon statistics and logs: $runs/"
