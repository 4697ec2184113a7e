#!/usr/bin/env bash
# One closed loop on a CAN interface: pdr-plant (the manipulator, lockstep with SYNC) + pdrd.
#   tools/e2e/pair.sh BUILD IFACE KIND DURATION_S RATE_HZ OUT_PREFIX [pdrd --set key=value ...]
# Writes OUT_PREFIX.{trace.csv,stats.json,pdrd.log,plant.csv,plant.log}; exits with pdrd's status.
# The plant runs `timing: sync` at the daemon's rate: one plant step of the daemon's period per SYNC
# (sample_rate_hz = RATE_HZ). The loop is then the discrete system pdr-sim simulates at RATE_HZ,
# whatever the wall-clock timing, and the disturbance — its random part included — is the very
# realization pdr-sim generates for the same seed and rate (a plant at another rate draws another
# realization of the noise, and the steady ripple of one 45 s window depends on it by tens of %).
set -u
build=$1 iface=$2 kind=$3 duration=$4 rate=$5 prefix=$6
shift 6
root=$(cd "$(dirname "$0")/../.." && pwd)
. "$root/tools/e2e/plant.sh"
start_plant "$build" "$iface" "$rate" "$prefix" --csv "$prefix.plant.csv" || exit 1
"$build/src/app/pdrd" --config "$root/config/examples/pdrd_vcan.yaml" \
  --set bus.interface="$iface" --set controller.kind="$kind" --set loop.rate_hz="$rate" \
  --set realtime.require_realtime=false "$@" \
  --duration-s "$duration" --trace "$prefix.trace.csv" --stats-json "$prefix.stats.json" >"$prefix.pdrd.log" 2>&1
rc=$?
stop_plant
exit $rc
