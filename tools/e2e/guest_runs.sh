#!/usr/bin/env bash
# What runs where vcan exists (natively or in the qemu guest of tools/vcan/run.sh):
#   tools/e2e/guest_runs.sh demo BUILD OUT DURATION_S RATE_HZ    astrom on vcan0 and proposed on vcan1, at once,
#                                                                then the commanded run (commanded.sh) on vcan0
#   tools/e2e/guest_runs.sh e2e  BUILD OUT DURATION_S RATE_HZ    the demo runs, then tau_s: auto on vcan2, then
#                                                                the fault script on vcan3, then the PLC's
#                                                                set-point on vcan1 (plc.sh), then one loop
#                                                                with candump on vcan0, each alone
# Only processes run here; tests/e2e/check_e2e.sh and tools/demo.sh judge the results on the host
# (tools/e2e/judge_run.sh first: was each run the discrete system it is compared with?).
# In the qemu guest the processes write to the guest's own tmpfs and the results are copied to OUT
# (a 9p share) at the end: a write to the share waits for the host, and while the guest waits for
# the host its virtual clock (-icount, sleep=off) runs on, so a loop writing there could miss cycles.
set -u
mode=$1 build=$2 out=$3 duration=$4 rate=$5
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
work=$out
if [[ ${PDR_VCAN_HARNESS:-} == qemu ]]; then
  work=$(mktemp -d /dev/shm/pdr-runs.XXXXXX)
  trap 'cp -a "$work"/. "$out"/' EXIT
fi
echo "${PDR_VCAN_HARNESS:-none}" >"$work/harness"
if [[ ${PDR_VCAN_HARNESS:-} == qemu ]]; then
  # Into the guest's page cache before any run: the binaries, their libraries and the tools the
  # fault script starts, so no loop process pages code in over 9p mid-run (a 9p read waits for the
  # host, and how much guest time passes meanwhile depends on the host's load).
  bins=("$build/src/app/pdrd" "$build/tools/plant_emulator/pdr-plant" "$build/tools/pdrctl/pdrctl" "$(command -v candump)"
        "$(command -v cansend)")
  cat "${bins[@]}" $(ldd "${bins[@]}" 2>/dev/null | awk '$(NF - 1) ~ /^\// { print $(NF - 1) } $1 ~ /^\// { print $1 }' | sort -u) >/dev/null 2>&1
fi
"$here/pair.sh" "$build" vcan0 astrom "$duration" "$rate" "$work/astrom" &
a=$!
"$here/pair.sh" "$build" vcan1 proposed "$duration" "$rate" "$work/proposed" &
p=$!
wait $a; echo "astrom: pdrd exit $?" | tee "$work/astrom.rc"
wait $p; echo "proposed: pdrd exit $?" | tee "$work/proposed.rc"
if [[ $mode == demo ]]; then
  # The demo's third run, alone: an operator's set-point change through the control socket.
  "$here/commanded.sh" "$build" vcan0 "$rate" "$((duration * 2 / 3))" "$work/commanded"
  echo "commanded: pdrd exit $?" | tee "$work/commanded.rc"
  exit 0
fi
# One after the other, not side by side: on the guest's one vCPU the start and the exit of a pdrd
# (mlockall, and the teardown of its locked memory) hold off another loop's RT thread for ~2 ms of
# guest time, enough to miss an encoder answer in a judged run.
"$here/pair.sh" "$build" vcan2 proposed "$((duration - 10))" "$rate" "$work/auto" \
  --set controller.tau_s=auto --set 'controller.retuner={window_s: 60}'
echo "auto: pdrd exit $?" | tee "$work/auto.rc"
"$here/faults.sh" "$build" vcan3 "$rate" "$work/faults" >"$work/faults.steps.log" 2>&1
echo "faults: script exit $?" | tee "$work/faults.rc"
"$here/plc.sh" "$build" vcan1 "$rate" "$work/plc" >"$work/plc.steps.log" 2>&1
echo "plc: script exit $?" | tee "$work/plc.rc"
# An independent peer on the bus: candump timestamps every frame of one loop, running alone.
"$here/pair.sh" "$build" vcan0 proposed 14 "$rate" "$work/rate" &
r=$!
sleep 4
timeout 8 candump -t a -L vcan0 >"$work/candump.log" 2>/dev/null
wait $r; echo "rate: pdrd exit $?" | tee "$work/rate.rc"
exit 0
