#!/usr/bin/env bash
# One closed loop on a CAN interface: pdr-plant (the manipulator, lockstep with SYNC) + pdrd.
#   tools/e2e/pair.sh BUILD IFACE KIND DURATION_S RATE_HZ OUT_PREFIX [pdrd --set key=value ...]
# Writes OUT_PREFIX.{trace.csv,stats.json,pdrd.log,plant.csv,plant.log}; exits with pdrd's status.
# The plant runs `timing: sync` (one plant step of the daemon's period per SYNC), so the loop is the
# same discrete system whatever the wall-clock timing (an emulated guest is slow), and pdr-sim's
# prediction for the same rate applies.
set -u
build=$1 iface=$2 kind=$3 duration=$4 rate=$5 prefix=$6
shift 6
root=$(cd "$(dirname "$0")/../.." && pwd)
period_us=$((1000000 / rate))
"$build/tools/plant_emulator/pdr-plant" --config "$root/config/plant/manipulator.yaml" \
  --set bus.interface="$iface" --set timing=sync --set sync_period_us="$period_us" \
  --csv "$prefix.plant.csv" >"$prefix.plant.log" 2>&1 &
plant=$!
echo "$plant" >"$prefix.plant.pid"
sleep 0.3
"$build/src/app/pdrd" --config "$root/config/examples/pdrd_vcan.yaml" \
  --set bus.interface="$iface" --set controller.kind="$kind" --set loop.rate_hz="$rate" \
  --set realtime.require_realtime=false "$@" \
  --duration-s "$duration" --trace "$prefix.trace.csv" --stats-json "$prefix.stats.json" >"$prefix.pdrd.log" 2>&1
rc=$?
kill "$(cat "$prefix.plant.pid")" 2>/dev/null
wait 2>/dev/null
exit $rc
