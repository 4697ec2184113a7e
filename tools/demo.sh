#!/usr/bin/env bash
# The demo: the forging manipulator's rotation axis (Shen & Li 2014, example (c)) emulated by
# pdr-plant on vcan0/vcan1, controlled by pdrd over real SocketCAN — natively where vcan exists, else
# in a qemu guest booting Debian's kernel (tools/vcan/run.sh says which) — once with Åström's
# modified Smith predictor and once with the proposed periodic-disturbance rejection, at the same
# time, with the gear disturbance (0.23 Hz and harmonics) and noise. Then the Table-1 comparison of
# the two runs (ISE/IAE/ITAE, steady ripple, ratios to astrom) next to what pdr-sim predicts, and a plot.
#   PDR_DEMO_DURATION_S (default 90), PDR_DEMO_RATE_HZ (default 250)
# Exit status: 0 when both runs were clean and the measured ripple factor is at least 0.9 of the
# prediction; 3 when a run was spoiled by timing (tools/e2e/judge_run.sh: the run was not the system
# the prediction is for, and its table is not shown as a result); 1 for anything else.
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
rm -rf "$runs" "$out/demo.png" "$out/demo.json" "$out/demo.spoiled.txt"
mkdir -p "$runs"
echo "demo: pdr-plant + pdrd over vcan, astrom (vcan0) and proposed (vcan1), $duration s each at $rate Hz ..."
t0=$SECONDS
# --timeout-s bounds a hang in guest time (qemu) or wall time (native), far above the run's length.
"$root/tools/vcan/run.sh" --ifaces vcan0,vcan1 --writable "$runs" --timeout-s $((duration * 3 + 300)) -- \
  "$root/tools/e2e/guest_runs.sh" demo "$build" "$runs" "$duration" "$rate"
wall=$((SECONDS - t0))
where=$(cat "$runs/harness" 2>/dev/null || echo "?")
for k in astrom proposed; do
  grep -q "exit 0" "$runs/$k.rc" || { echo "demo: the $k run failed:" >&2; tail -n 20 "$runs/$k.pdrd.log" >&2; exit 1; }
done
echo "demo: the runs took $wall s of wall time ($where)."
if [[ $where == qemu ]]; then
  echo "      In the qemu guest time is virtual (-icount: 8 ns per guest instruction); the figures below are"
  echo "      guest time, not latency figures of this host, and a loaded host only makes the run take longer."
fi

# Was each run the discrete system pdr-sim predicts? Only then is its table a result.
spoiled=0
for k in astrom proposed; do
  "$root/tools/e2e/judge_run.sh" "$runs/$k" "$rate" "$duration" "  $k" || spoiled=1
done
report=("$build/tools/offline_sim/pdr-report" "$root/config/scenarios/c_manipulator.yaml"
        --set sample_rate_hz="$rate" --set duration_s="$duration" --set metrics.steady_from_s=$((duration / 2))
        --run astrom="$runs/astrom.trace.csv" --run proposed="$runs/proposed.trace.csv" --predict)
if ((spoiled)); then
  "${report[@]}" >"$out/demo.spoiled.txt" 2>&1 || true
  cat >&2 <<EOF

demo: SPOILED: at least one run was not the loop pdr-sim predicts (see above: cycles missed, encoder
answers late or the safe state after start-up), so the comparison says nothing about the controller
and is not shown as the result. Its numbers are in out/demo.spoiled.txt for diagnosis only.
Run the demo again (natively: on a quieter host, or with real-time priority for pdrd and pdr-plant).
EOF
  exit 3
fi
echo
"${report[@]}" --plot "$out/demo.png" --json "$out/demo.json"
echo "traces, daemon statistics and logs: $runs/"
fm=$(grep -o '"ripple_factor": {"measured": [0-9.e+-]*' "$out/demo.json" | awk '{print $NF}')
fp=$(grep -o '"predicted": [0-9.e+-]*}}' "$out/demo.json" | tr -d '}' | awk '{print $NF}')
if ! awk -v m="$fm" -v p="$fp" 'BEGIN { exit !(m != "" && p != "" && m >= 0.9 * p) }'; then
  echo "demo: the measured ripple factor ${fm}x is below 0.9 of the predicted ${fp}x on clean runs: the product does not do what pdr-sim predicts" >&2
  exit 1
fi
echo "demo: measured ripple factor ${fm}x, predicted ${fp}x: both runs clean, the measurement reproduces the prediction."
