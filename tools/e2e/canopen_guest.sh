#!/usr/bin/env bash
# In the vcan harness (natively or in the qemu guest): tools/e2e/canopen.sh on vcan0, writing to the
# guest's own tmpfs and copied to OUT at the end (as guest_runs.sh does, for the same reason: a
# write to the 9p share waits for the host while the guest's virtual clock runs on).
#   tools/e2e/canopen_guest.sh BUILD OUT RATE_HZ
set -u
build=$1 out=$2 rate=$3
here=$(cd "$(dirname "$0")" && pwd)
work=$out
if [[ ${PDR_VCAN_HARNESS:-} == qemu ]]; then
  work=$(mktemp -d /dev/shm/pdr-canopen.XXXXXX)
  trap 'cp -a "$work"/. "$out"/' EXIT
  bins=("$build/src/app/pdrd" "$build/tools/plant_emulator/pdr-plant" "$build/tools/pdrctl/pdrctl" "$(command -v candump)"
        /usr/bin/python3)
  cat "${bins[@]}" $(ldd "${bins[@]}" 2>/dev/null | awk '$(NF - 1) ~ /^\// { print $(NF - 1) } $1 ~ /^\// { print $1 }' | sort -u) >/dev/null 2>&1
fi
echo "${PDR_VCAN_HARNESS:-none}" >"$work/harness"
"$here/canopen.sh" "$build" vcan0 "$rate" "$work/canopen" >"$work/canopen.steps.log" 2>&1
echo "canopen: script exit $?" | tee "$work/canopen.rc"
"$here/canopen_py.sh" "$build" vcan0 "$rate" "$work/interop" >"$work/interop.steps.log" 2>&1
echo "interop: pdrd exit $?" | tee "$work/interop.rc"
# The same with a single-turn Python encoder without a speed object: pdrd differentiates 0x6004.
"$here/canopen_py.sh" "$build" vcan0 "$rate" "$work/position" 1 --set canopen.nodes.encoder.speed=position \
  --set canopen.nodes.encoder.total_range=4096 --set canopen.nodes.encoder.speed_filter_ms=20 \
  --set canopen.nodes.encoder.max_speed_rad_s=20 >"$work/position.steps.log" 2>&1
echo "position: pdrd exit $?" | tee "$work/position.rc"
