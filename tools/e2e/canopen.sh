#!/usr/bin/env bash
# pdrd as the CANopen master of pdr-plant's CiA 406 encoder and CiA 408 valve (the plant's
# `canopen:` nodes, with their profiles' default mappings, not pdr's frames) on IFACE, with candump
# as the independent witness of every frame. Guest-time timeline:
#   0 s    candump; pdr-plant (both nodes send their boot-up and wait pre-operational); pdrd: it
#          resets, checks, remaps and starts both nodes and walks the valve up to ACTIVE
#   6 s    `reset valve` (pdr-plant --control): the valve power-cycles → NodeReset → booted again
#   12 s   `heartbeat encoder off`, 13 s `on`: NodeLost → booted again once it is heard
#   18 s   `emcy valve 0x2310`
#   20 s   pdrctl --json status → OUT_PREFIX.status.json
#   22 s   pdrd killed (SIGKILL, after its threads went back to SCHED_OTHER): the valve's consumer of
#          pdrd's heartbeat → its fault reaction
#   24 s   pdr-plant and candump stopped
#   tools/e2e/canopen.sh BUILD IFACE RATE_HZ OUT_PREFIX
# Writes OUT_PREFIX.{candump.log,pdrd.log,plant.log,plant.csv,status.json,trace.csv}; tests/e2e/check_canopen.sh
# judges them. The valve's fail-safe position is 3 % here, so that its fault reaction (FAULT_HOLD:
# the hold set-point, 0) is told apart from DISABLED on the plant's spool.
set -u
build=$1 iface=$2 rate=$3 prefix=$4
root=$(cd "$(dirname "$0")/../.." && pwd)
. "$root/tools/e2e/plant.sh"
fifo="$prefix.control"
rm -f "$fifo"
mkfifo "$fifo"
candump -t a -L "$iface" >"$prefix.candump.log" 2>/dev/null &
dump=$!
sleep 0.5
start_plant "$build" "$iface" "$rate" "$prefix" --csv "$prefix.plant.csv" --control "$fifo" \
  --set 'canopen={encoder: {node_id: 0x10, speed: steps_per_s}, valve: {node_id: 0x20, fault_reaction: hold}}' \
  --set encoder.counts_per_rev=4096 --set valve.fail_safe_percent=3 || exit 1
"$build/src/app/pdrd" --config "$root/config/examples/pdrd_canopen.yaml" --set bus.interface="$iface" \
  --set loop.rate_hz="$rate" --set realtime.require_realtime=false --set "control.socket=$prefix.sock" \
  --trace "$prefix.trace.csv" >"$prefix.pdrd.log" 2>&1 &
pdrd=$!
at() { sleep "$1"; }  # relative steps below
control() { echo "$*" >"$fifo"; }
at 6; control reset valve
at 6; control heartbeat encoder off
at 1; control heartbeat encoder on
at 5; control emcy valve 0x2310
at 2; "$build/tools/pdrctl/pdrctl" --socket "$prefix.sock" --json status >"$prefix.status.json" 2>&1
# Killed without a word (no safe command from pdrd). Its threads go back to SCHED_OTHER first: on
# the guest's one vCPU the teardown of its locked memory runs at its RT thread's priority and would
# hold off the plant — which stands for a valve with a CPU of its own — for ~10 ms.
at 2; chrt -a -o -p 0 "$pdrd" >/dev/null 2>&1; kill -KILL "$pdrd"; wait "$pdrd" 2>/dev/null
at 2
stop_plant
kill "$dump" 2>/dev/null
wait "$dump" 2>/dev/null
rm -f "$fifo" "$prefix.sock"  # a socket cannot be copied out of the guest
exit 0
