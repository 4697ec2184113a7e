#!/usr/bin/env bash
# Fault injection on a live loop (pdr-plant + pdrd on IFACE):
#   t = 8 s   a burst of garbage on the encoder id: short DLC, out-of-range velocity, remote frames
#             (from cansend, an independent writer; all counted by reason, RemoteFrame included),
#             and an error frame (CAN_ERR_FLAG | CAN_ERR_CRTL)
#   t = 12 s  ip link set IFACE down; 1 s later up again (both processes must rebind)
#   t = 20 s  pdr-plant killed (SIGKILL): pdrd must go to the safe command within its timeout
#   t = 23 s  pdr-plant restarted: pdrd must recover
#   t = 32 s  pdrd stopped by SIGTERM
# candump logs the whole run (restarted after the link test); each step's time is written to
# OUT.steps (CLOCK_REALTIME, s).
set -u
build=$1 iface=$2 rate=$3 prefix=$4
root=$(cd "$(dirname "$0")/../.." && pwd)
. "$root/tools/e2e/plant.sh"
stamp() { echo "$1 $(date +%s.%N)" >>"$prefix.steps"; }
: >"$prefix.steps"
: >"$prefix.plant.log"
# candump exits when the link goes down: keep restarting it (3 s pieces) until the end.
: >"$prefix.candump.log"
( while [[ ! -e $prefix.done ]]; do timeout 3 candump -t a -L "$iface" >>"$prefix.candump.log" 2>/dev/null; sleep 0.1; done ) &
dump=$!
start_plant "$build" "$iface" "$rate" "$prefix" || exit 1
"$build/src/app/pdrd" --config "$root/config/examples/pdrd_vcan.yaml" --set bus.interface="$iface" \
  --set loop.rate_hz="$rate" --set realtime.require_realtime=false --set safety.encoder_timeout_ms=100 \
  --trace "$prefix.trace.csv" --stats-json "$prefix.stats.json" >"$prefix.pdrd.log" 2>&1 &
pdrd=$!
sleep 8
stamp garbage
for i in 1 2 3 4 5; do
  cansend "$iface" 190#0011                       # DLC 2: does not cover the velocity
  cansend "$iface" 190#00000000FFFFFF7F           # velocity 0x7FFFFFFF x 1e-4 rad/s: out of range
  cansend "$iface" 190#                           # DLC 0
  cansend "$iface" 190#R                          # remote request on the encoder id: pdrd's filter lets
                                                  # it through and pdrd rejects it as RemoteFrame
done
cansend "$iface" 20000004#0004000000000000        # error frame: controller problem, RX warning
sleep 4
stamp link_down
ip link set "$iface" down
sleep 1
ip link set "$iface" up
stamp link_up
sleep 7
stamp plant_killed
demote_plant
kill -KILL "$plant"
wait "$plant" 2>/dev/null
sleep 3
stamp plant_restarted
start_plant "$build" "$iface" "$rate" "$prefix" || { kill -TERM "$pdrd"; wait "$pdrd"; exit 1; }
sleep 9
stamp stop
kill -TERM "$pdrd"
wait "$pdrd"
rc=$?
touch "$prefix.done"
kill "$plant" 2>/dev/null
wait 2>/dev/null
exit $rc
