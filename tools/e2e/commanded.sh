#!/usr/bin/env bash
# A loop commanded through pdrd's control socket, as an operator would (the demo's third run):
# pdr-plant + pdrd (proposed) on IFACE with reference.source: socket and a rate limit of
# 0.5 rad/s per s. pdrctl sets r* = 0.8 rad/s at once, watches `status` halfway, then sets
# r* = 0.5 rad/s; pdrd stops after DURATION_S.
#   tools/e2e/commanded.sh BUILD IFACE RATE_HZ DURATION_S OUT_PREFIX
# Writes OUT_PREFIX.{trace.csv,stats.json,pdrd.log,plant.log,status.txt,pdrctl.log}; exits with
# pdrd's status (pdrctl's failures are in OUT_PREFIX.pdrctl.log and fail the run too).
set -u
build=$1 iface=$2 rate=$3 duration=$4 prefix=$5
root=$(cd "$(dirname "$0")/../.." && pwd)
. "$root/tools/e2e/plant.sh"
pdrctl=("$build/tools/pdrctl/pdrctl" --socket "$prefix.sock")
start_plant "$build" "$iface" "$rate" "$prefix" || exit 1
"$build/src/app/pdrd" --config "$root/config/examples/pdrd_vcan.yaml" --set bus.interface="$iface" \
  --set loop.rate_hz="$rate" --set realtime.require_realtime=false \
  --set 'reference={source: socket, rate_limit_per_s: 0.5, min: -1.2, max: 1.2}' \
  --set "control={socket: $prefix.sock}" \
  --duration-s "$duration" --trace "$prefix.trace.csv" --stats-json "$prefix.stats.json" >"$prefix.pdrd.log" 2>&1 &
pdrd=$!
: >"$prefix.pdrctl.log"
ok=1
ctl() { "${pdrctl[@]}" "$@" >>"$prefix.pdrctl.log" 2>&1 || { echo "pdrctl $* failed" >>"$prefix.pdrctl.log"; ok=0; }; }
for _ in $(seq 100); do [[ -S $prefix.sock ]] && break; sleep 0.1; done
ctl set-reference 0.8
sleep "$((duration / 2))"
"${pdrctl[@]}" status >"$prefix.status.txt" 2>&1 || ok=0
ctl set-reference 0.5
wait "$pdrd"
rc=$?
stop_plant
((ok)) || { echo "commanded.sh: a pdrctl command failed (see $prefix.pdrctl.log)" >&2; ((rc == 0)) && rc=1; }
exit $rc
