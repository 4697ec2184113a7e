#!/usr/bin/env bash
# What runs where vcan exists (natively or in the qemu guest of tools/vcan/run.sh):
#   tools/e2e/guest_runs.sh demo BUILD OUT DURATION_S RATE_HZ    astrom on vcan0 and proposed on vcan1, at once
#   tools/e2e/guest_runs.sh e2e  BUILD OUT DURATION_S RATE_HZ    the demo runs, then tau_s: auto on vcan2 in
#                                                                parallel with the fault script on vcan3,
#                                                                then one loop alone with candump on vcan0
# Only processes run here; tests/e2e/check_e2e.sh judges the results on the host.
set -u
mode=$1 build=$2 out=$3 duration=$4 rate=$5
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
"$here/pair.sh" "$build" vcan0 astrom "$duration" "$rate" "$out/astrom" &
a=$!
"$here/pair.sh" "$build" vcan1 proposed "$duration" "$rate" "$out/proposed" &
p=$!
wait $a; echo "astrom: pdrd exit $?" | tee "$out/astrom.rc"
wait $p; echo "proposed: pdrd exit $?" | tee "$out/proposed.rc"
[[ $mode == demo ]] && exit 0
"$here/pair.sh" "$build" vcan2 proposed "$((duration - 10))" "$rate" "$out/auto" \
  --set controller.tau_s=auto --set 'controller.retuner={window_s: 60}' &
u=$!
"$here/faults.sh" "$build" vcan3 "$rate" "$out/faults" >"$out/faults.steps.log" 2>&1
echo "faults: script exit $?" | tee "$out/faults.rc"
wait $u; echo "auto: pdrd exit $?" | tee "$out/auto.rc"
# An independent peer on the bus: candump timestamps every frame of one loop, running alone (so the
# emulated guest keeps the configured rate).
"$here/pair.sh" "$build" vcan0 proposed 14 "$rate" "$out/rate" &
r=$!
sleep 4
timeout 8 candump -t a -L vcan0 >"$out/candump.log" 2>/dev/null
wait $r; echo "rate: pdrd exit $?" | tee "$out/rate.rc"
exit 0
