#!/usr/bin/env bash
# CANopen end to end over real SocketCAN (issue 11): pdrd as the master of pdr-plant's CiA 406
# encoder and CiA 408 valve (tools/e2e/canopen.sh, run by the vcan harness: natively where vcan
# exists, else in the qemu guest, where every time below is guest time). Judged from candump's log
# (an independent witness of every frame), pdrd's log and status, and the plant's CSV
# (tests/e2e/judge_canopen.py):
#   1. cold boot: both nodes reset, checked, remapped (the boot script's frames in order), started,
#      the valve walked DISABLED → HOLD → ACTIVE, within 2 s of pdrd's first frame;
#   2. the valve's power cycle: pdrd's safe command in the cycle after its boot-up frame, the valve
#      booted again, control resumed;
#   3. the encoder's heartbeat stopped: the safe command within the consumer time (150 ms) + one
#      cycle of its last heartbeat; booted again once heard;
#   4. an EMCY: in pdrd's log by name, and in `pdrctl status`;
#   5. pdrd killed: the valve's EMCY 0x8130 and fault reaction (spool to the hold set-point) within
#      its consumer time of pdrd's last heartbeat;
#   6. interop (tools/e2e/canopen_py.sh): pdrd boots and controls an encoder and a valve written in
#      Python from CiA 301/406/408 (tools/e2e/py_canopen_slave.py), sharing nothing with pdr: both
#      booted, the valve ACTIVE, the axis at the reference;
#   7. the same with the Python encoder single-turn and without a speed object: pdrd maps 0x6004
#      alone, differentiates it across the wraps without a rejected frame, y's spread within twice
#      what the rounding to 4096 steps predicts, the axis at the reference.
#   tests/e2e/check_canopen.sh BUILD [RATE_HZ]
set -u
build=$(cd "$1" && pwd) || { echo "FAIL: no build directory '$1'"; exit 1; }
rate=${2:-250}
root=$(cd "$(dirname "$0")/../.." && pwd)
out="$build/e2e-canopen"
rm -rf "$out"
mkdir -p "$out"
t0=$SECONDS
if ! "$root/tools/vcan/run.sh" --ifaces vcan0 --writable "$out" --timeout-s 300 -- \
  "$root/tools/e2e/canopen_guest.sh" "$build" "$out" "$rate"; then
  echo "FAIL: the vcan harness did not run the processes"
  exit 1
fi
echo "canopen e2e: the run took $((SECONDS - t0)) s of wall time ($(cat "$out/harness" 2>/dev/null || echo '?'))"
/usr/bin/python3 "$root/tests/e2e/judge_canopen.py" "$out/canopen" "$rate"
rc=$?
/usr/bin/python3 "$root/tests/e2e/judge_canopen.py" --interop "$out/interop" "$rate" || rc=1
/usr/bin/python3 "$root/tests/e2e/judge_canopen.py" --interop --position "$out/position" "$rate" || rc=1
exit $rc
