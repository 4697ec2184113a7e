#!/usr/bin/env bash
# Interop: pdrd as the CANopen master of tools/e2e/py_canopen_slave.py (an encoder and a valve written
# from CiA 301/406/408 in Python on python3-can, sharing nothing with pdr) on IFACE, for 16 s:
# pdrd boots both, walks the valve up and controls the Python axis; pdrctl --json status at 13 s.
# With TURNS the Python encoder has no speed object and its position wraps at 4096 * TURNS steps;
# the rest of the arguments go to pdrd (e.g. --set canopen.nodes.encoder.speed=position ...).
#   tools/e2e/canopen_py.sh BUILD IFACE RATE_HZ OUT_PREFIX [TURNS [PDRD_ARG...]]
set -u
build=$1 iface=$2 rate=$3 prefix=$4
turns=${5:-}
shift $(( $# < 5 ? $# : 5 ))
root=$(cd "$(dirname "$0")/../.." && pwd)
# Debian's python3 (python3-can), not whatever python3 comes first on PATH.
/usr/bin/python3 "$root/tools/e2e/py_canopen_slave.py" "$iface" "$rate" 18 $turns >"$prefix.slave.log" 2>&1 &
slave=$!
# Its start (python3 and python-can read over the guest's 9p share) takes seconds of guest time:
# pdrd starts once both nodes have sent their boot-up.
for _ in $(seq 600); do grep -q ready "$prefix.slave.log" 2>/dev/null && break; sleep 0.1; done
grep -q ready "$prefix.slave.log" || { echo "canopen_py.sh: the Python slave did not start:"; cat "$prefix.slave.log"; exit 1; }
"$build/src/app/pdrd" --config "$root/config/examples/pdrd_canopen.yaml" --set bus.interface="$iface" \
  --set loop.rate_hz="$rate" --set realtime.require_realtime=false --set "control.socket=$prefix.sock" \
  --trace "$prefix.trace.csv" --duration-s 16 "$@" >"$prefix.pdrd.log" 2>&1 &
pdrd=$!
sleep 13
"$build/tools/pdrctl/pdrctl" --socket "$prefix.sock" --json status >"$prefix.status.json" 2>&1
wait "$pdrd"
rc=$?
wait "$slave"
rm -f "$prefix.sock"
exit $rc
