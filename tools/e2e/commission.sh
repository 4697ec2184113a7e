#!/usr/bin/env bash
# Commissioning an axis as an engineer would, on the emulated manipulator (docs/commissioning.md):
#   1. pdrd with a rough first controller (a wrong model: K 0.25, T 1.2 s, L 1.0 s; Åström, λ 2 s)
#      holds the axis at r* = 0.8 rad/s, set through the control socket;
#   2. `pdrctl identify step … --wait --yaml` runs the step test through pdrd's own CAN path and
#      writes the model block; pdrd stops;
#   3. `pdrd --check` of the config with the identified model in it, and pdr-sim's prediction of
#      the ripple with it against the true plant;
#   4. the proposed controller with the identified model and, beside it on a second interface, the
#      same controller with the true model (config/examples/pdrd_vcan.yaml's), each DURATION_S.
# τ = 1/f0 − L for both (f0 = 0.23 Hz, the gear's, which the engineer knows from the drive train or
# from `pdrctl retuner`); λ 0.5 s for both, so that the runs differ in the model only.
#   tools/e2e/commission.sh BUILD IFACE IFACE2 RATE_HZ DURATION_S OUT_PREFIX
# Writes OUT_PREFIX.{identify.*,model.yaml,check.log,sim.*,identified.*,true.*}; exits 0 when every step
# ran (the judge, tests/e2e/check_commission.sh, compares the runs).
set -u
build=$1 iface=$2 iface2=$3 rate=$4 duration=$5 prefix=$6
root=$(cd "$(dirname "$0")/../.." && pwd)
. "$root/tools/e2e/plant.sh"
pdrd=("$build/src/app/pdrd" --config "$root/config/examples/pdrd_vcan.yaml" --set loop.rate_hz="$rate"
      --set realtime.require_realtime=false)
pdrctl=("$build/tools/pdrctl/pdrctl" --socket "$prefix.sock")
f0=0.23

# 1. The first controller.
start_plant "$build" "$iface" "$rate" "$prefix.identify" || exit 1
"${pdrd[@]}" --set bus.interface="$iface" \
  --set 'model={kind: fopdt, gain: 0.25, time_constant_s: 1.2, dead_time_s: 1.0}' \
  --set 'controller={kind: astrom, lambda: 2.0, tau_s: 3.5, output_limits: [-10, 10]}' \
  --set 'reference={source: socket, rate_limit_per_s: 0.5, min: -1.2, max: 1.2}' \
  --set "control={socket: $prefix.sock}" --set "identification={record_dir: $(dirname "$prefix")}" \
  --trace "$prefix.identify.trace.csv" >"$prefix.identify.pdrd.log" 2>&1 &
daemon=$!
for _ in $(seq 200); do [[ -S $prefix.sock ]] && break; kill -0 "$daemon" 2>/dev/null || break; sleep 0.1; done
# Controlling before anything is asked of it (the encoder online, recovery_cycles fresh frames).
controlling=0
for _ in $(seq 300); do
  if "${pdrctl[@]}" --json status 2>/dev/null | grep -q '"state":"controlling"'; then controlling=1; break; fi
  kill -0 "$daemon" 2>/dev/null || break  # pdrd exited (a refused config): its log says why
  sleep 0.1
done
fail_identify() {
  echo "commission.sh: $1 ($prefix.identify.pdrctl.log, $prefix.identify.pdrd.log)" >&2
  kill -TERM "$daemon" 2>/dev/null
  wait "$daemon"
  stop_plant
  exit 1
}
((controlling)) || fail_identify "pdrd did not reach the state controlling within 30 s (or exited)"
"${pdrctl[@]}" set-reference 0.8 >"$prefix.identify.pdrctl.log" 2>&1 || fail_identify "set-reference failed"
# The engineer waits for the axis to arrive (the ramp at 0.5 rad/s², then about 5 λ of the slow
# first controller) before asking for the experiment: its steady check only sees a window of y, and
# a slow approach can pass it (the operating point then is not the one the axis settles at).
sleep 25
# 2. The step test: Δu 3 (Δy ≈ 0.93 rad/s, several times the gear disturbance's ripple), 30 s
# (seven periods of it), from an operating point steady within the ripple's band (its peak to peak
# under the first controller is about 0.4 rad/s).
"${pdrctl[@]}" --timeout-s 10 identify step step_u=3 max_excursion=1.6 lead_s=3 duration_s=30 \
  steady_band=0.5 steady_window_s=4 settle_timeout_s=60 --wait --yaml "$prefix.model.yaml" \
  >>"$prefix.identify.pdrctl.log" 2>&1
rc=$?
"${pdrctl[@]}" --json identify result >"$prefix.identify.json" 2>>"$prefix.identify.pdrctl.log"
kill -TERM "$daemon"
wait "$daemon"
stop_plant
if ((rc != 0)); then
  echo "commission.sh: the identification failed (exit $rc; $prefix.identify.pdrctl.log)" >&2
  exit 1
fi
# The model block as pdrctl wrote it: "model: {kind: fopdt, gain: …, time_constant_s: …, dead_time_s: …}".
model=$(sed -n 's/^model: *//p' "$prefix.model.yaml" | sed 's/ *#.*//')
dead_time=$(printf '%s\n' "$model" | sed -n 's/.*dead_time_s: *\([0-9.eE+-]*\).*/\1/p')
if [[ -z $model || -z $dead_time ]]; then
  echo "commission.sh: no model block in $prefix.model.yaml" >&2
  exit 1
fi
tau_identified=$(awk -v f="$f0" -v l="$dead_time" 'BEGIN { printf "%.6f", 1 / f - l }')
tau_true=$(awk -v f="$f0" 'BEGIN { printf "%.6f", 1 / f - 0.8342 }')
# 3. The config with the identified model, checked as pdrd would start it.
if ! "${pdrd[@]}" --set "model=$model" --set controller.tau_s="$tau_identified" --check >"$prefix.check.log" 2>&1; then
  echo "commission.sh: pdrd --check refused the identified model ($prefix.check.log)" >&2
  exit 1
fi
# 3b. What to expect, before the machine runs it: pdr-sim, the identified model against the true
# plant (the scenario's, the emulator's), beside the true model.
scenario=$root/config/scenarios/c_manipulator.yaml
"$build/tools/offline_sim/pdr-sim" "$scenario" --controller proposed --set sample_rate_hz="$rate" --set "model=$model" \
  --set controller.tau_s="$tau_identified" --json "$prefix.sim.identified.json" >"$prefix.sim.log" 2>&1 &&
  "$build/tools/offline_sim/pdr-sim" "$scenario" --controller proposed --set sample_rate_hz="$rate" \
    --set controller.tau_s="$tau_true" --json "$prefix.sim.true.json" >>"$prefix.sim.log" 2>&1 ||
  { echo "commission.sh: pdr-sim could not run the identified model ($prefix.sim.log)" >&2; exit 1; }
# 4. The proposed controller with the identified model, and with the true one.
"$root/tools/e2e/pair.sh" "$build" "$iface" proposed "$duration" "$rate" "$prefix.identified" \
  --set "model=$model" --set controller.tau_s="$tau_identified" &
a=$!
"$root/tools/e2e/pair.sh" "$build" "$iface2" proposed "$duration" "$rate" "$prefix.true" \
  --set controller.tau_s="$tau_true" &
b=$!
wait "$a"
ra=$?
wait "$b"
rb=$?
echo "model: $model" >"$prefix.summary"
echo "tau: identified $tau_identified true $tau_true" >>"$prefix.summary"
((ra == 0 && rb == 0)) || { echo "commission.sh: a run failed (identified $ra, true $rb)" >&2; exit 1; }
exit 0
