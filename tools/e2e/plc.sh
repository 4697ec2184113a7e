#!/usr/bin/env bash
# The cell PLC's set-point over the bus (reference.source: can) on a live loop (pdr-plant + pdrd on
# IFACE). cansend is the PLC, an independent writer of the set-point PDO (0x211, int32 LE, 1e-4 rad/s):
#   t = 1 s   r* = 0.8 rad/s, a frame every 50 ms
#   t = 8 s   one frame out of range (5.0 rad/s > reference.max) and one too short (DLC 2): both
#             rejected and counted by reason, r* unchanged
#   t = 18 s  r* = 0.5 rad/s
#   t = 30 s  the PLC falls silent: SetpointStale after reference.timeout_ms (200 ms) and r* ramps to
#             reference.timeout_value (0.0) through the profile
#   t = 38 s  pdrd stopped by SIGTERM
# pdrd's profile: 0.5 rad/s per s, so r never moves more than 0.5/RATE per cycle.
#   tools/e2e/plc.sh BUILD IFACE RATE_HZ OUT_PREFIX
set -u
build=$1 iface=$2 rate=$3 prefix=$4
root=$(cd "$(dirname "$0")/../.." && pwd)
. "$root/tools/e2e/plant.sh"
start_plant "$build" "$iface" "$rate" "$prefix" || exit 1
"$build/src/app/pdrd" --config "$root/config/examples/pdrd_vcan.yaml" --set bus.interface="$iface" \
  --set loop.rate_hz="$rate" --set realtime.require_realtime=false \
  --set 'reference={source: can, rate_limit_per_s: 0.5, min: -1.2, max: 1.2, timeout_ms: 200, on_timeout: ramp, timeout_value: 0.0}' \
  --set 'frames.setpoint={id: 0x211}' \
  --trace "$prefix.trace.csv" --stats-json "$prefix.stats.json" >"$prefix.pdrd.log" 2>&1 &
pdrd=$!
# The PLC: `plc VALUE_HEX SECONDS` sends the frame every 50 ms for that long (sleep counts guest time).
plc() {
  local frame=$1 n
  n=$(awk -v s="$2" 'BEGIN { printf "%d", s / 0.05 }')
  for ((i = 0; i < n; ++i)); do
    cansend "$iface" "211#$frame"
    sleep 0.05
  done
}
sleep 1
plc 401F0000 7                 # 8000 counts = 0.8 rad/s
cansend "$iface" 211#50C30000  # 50000 counts = 5.0 rad/s: OutOfRange
cansend "$iface" 211#0011      # DLC 2: DlcTooShort
plc 401F0000 10
plc 88130000 12                # 5000 counts = 0.5 rad/s
sleep 8                        # silent
kill -TERM "$pdrd"
wait "$pdrd"
rc=$?
stop_plant
exit $rc
