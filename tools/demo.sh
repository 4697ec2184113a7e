#!/usr/bin/env bash
# The demo: the forging manipulator's rotation axis (Shen & Li 2014, example (c)) emulated by
# pdr-plant on vcan0/vcan1, controlled by pdrd over real SocketCAN — natively where vcan exists, else
# in a qemu guest booting Debian's kernel (tools/vcan/run.sh says which) — once with Åström's
# modified Smith predictor and once with the proposed periodic-disturbance rejection, at the same
# time, with the gear disturbance (0.23 Hz and harmonics) and noise. Then the Table-1 comparison of
# the two runs (ISE/IAE/ITAE, steady ripple, ratios to astrom) next to what pdr-sim predicts, and a plot.
# Then a third run commanded as an operator would, through pdrd's control socket with pdrctl
# (tools/e2e/commanded.sh): set-reference 0.8, `pdrctl status` halfway, set-reference 0.5; its table
# next to pdr-sim's prediction for the same command times, and a plot of the set-point change.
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
rm -rf "$runs" "$out/demo.png" "$out/demo.json" "$out/demo.spoiled.txt" "$out/demo_setpoint.png" "$out/demo_setpoint.json"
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

# The third run: the operator's set-point change through the control socket (pdrctl), 0.8 -> 0.5
# rad/s halfway, r limited to 0.5 rad/s per s; pdr-sim predicts it from the times the loop applied
# the two commands (its log: "[t=…s] command #N set-reference V applied").
echo
c="$runs/commanded"
if ! grep -q "exit 0" "$runs/commanded.rc" 2>/dev/null; then
  echo "demo: the commanded run failed:" >&2
  tail -n 20 "$c.pdrd.log" "$c.pdrctl.log" >&2
  exit 1
fi
applied() { sed -n "s/.*\[t=\([0-9.]*\)s\] command #[0-9]* set-reference $1 applied.*/\1/p" "$c.pdrd.log" | head -1; }
t1=$(applied 0.8) t2=$(applied 0.5)
if [[ -z $t1 || -z $t2 ]]; then
  echo "demo: the commanded run's log does not show both set-reference commands applied" >&2
  exit 1
fi
dc=$((duration * 2 / 3))
echo "demo: commanded run, $dc s: pdrctl set-reference 0.8 (applied at t = $t1 s), then 0.5 (at t = $t2 s);"
echo "      pdrctl status halfway through:"
sed 's/^/        /' "$c.status.txt"
"$root/tools/e2e/judge_run.sh" "$c" "$rate" "$dc" "  commanded" || echo "demo: the commanded run missed cycles: its comparison below is for diagnosis only"
"$build/tools/offline_sim/pdr-report" "$root/config/scenarios/c_manipulator.yaml" \
  --set sample_rate_hz="$rate" --set duration_s="$dc" --set metrics.steady_from_s="$(awk -v t="$t2" 'BEGIN { printf "%d", t + 10 }')" \
  --set "reference={steps: [{at_s: $t1, value: 0.8}, {at_s: $t2, value: 0.5}], rate_limit_per_s: 0.5}" \
  --run proposed="$c.trace.csv" --predict --plot "$out/demo_setpoint.png" --json "$out/demo_setpoint.json"
echo "plots: out/demo.png (astrom vs proposed), out/demo_setpoint.png (the set-point change)"
