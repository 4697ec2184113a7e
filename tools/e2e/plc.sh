#!/usr/bin/env bash
# The cell PLC's set-point over the bus (reference.source: can) on a live loop (pdr-plant + pdrd on
# IFACE). tools/e2e/plc_sender.py is the PLC, an independent writer of the set-point PDO (Python's own
# CAN_RAW socket, none of pdr's code; 0x211, int32 LE, 1e-4 rad/s):
#   t = 1 s   r* = 0.8 rad/s, a frame every 50 ms, its command byte's enable bit (bit 0) set
#   t = 8 s   one frame out of range (5.0 rad/s > reference.max) and one too short (DLC 2): both
#             rejected and counted by reason, r* unchanged
#   t = 18 s  r* = 0.5 rad/s with the enable bit clear: the axis disabled, the valve's safe command
#   t = 21 s  the enable bit set again: control resumes from r = y, r follows to 0.5 rad/s
#   t = 51 s  the PLC falls silent: SetpointStale after reference.timeout_ms (200 ms) and r* ramps to
#             reference.timeout_value (0.0) through the profile
#   t = 59 s  pdrd stopped by SIGTERM
# (30 s at 0.5 rad/s: y's mean over its second half, which check_e2e.sh requires within 0.5 +- 0.03,
# varies by 0.005 rms from one 15 s window to the next in a steady run, measured on the proposed run's
# trace; over 10 s, by 0.007 with extremes of +-0.017.) The times are nominal: the PLC's own start
# (python3) adds guest time.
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
  --set 'frames.setpoint={id: 0x211, command: {byte_offset: 4, length_bytes: 1, enable_bit: 0}}' \
  --trace "$prefix.trace.csv" --stats-json "$prefix.stats.json" >"$prefix.pdrd.log" 2>&1 &
pdrd=$!
# The PLC, one process on a 50 ms grid (plc_sender.py; not a cansend per frame, whose fork and exec
# cost tens of ms of guest time each, more on a loaded host, and could leave a gap longer than the
# 200 ms timeout). Value int32 LE, then the command byte: 401F0000 = 8000 counts = 0.8 rad/s;
# 50C30000 = 5.0 rad/s: OutOfRange; 0011: DLC 2, DlcTooShort; 88130000 = 0.5 rad/s; 01 enabled,
# 00 disabled. Then 8 s of silence. Debian's python3 (tools/install-deps.sh), not whatever python3
# comes first on PATH (a pyenv shim is a script that starts more processes).
sleep 1
/usr/bin/python3 "$root/tools/e2e/plc_sender.py" "$iface" 0x211 50 hold:7:401F000001 once:50C3000001 once:0011 \
  hold:10:401F000001 hold:3:8813000000 hold:30:8813000001
plc=$?
sleep 8
kill -TERM "$pdrd"
wait "$pdrd"
rc=$?
stop_plant
((plc == 0)) || { echo "plc.sh: plc_sender.py failed (status $plc)" >&2; ((rc == 0)) && rc=1; }
exit $rc
