#!/usr/bin/env bash
# In the vcan harness (natively or in the qemu guest): tools/e2e/commission.sh on vcan0 and vcan1,
# writing to the guest's own tmpfs and copied to OUT at the end (as canopen_guest.sh does: a write to
# the 9p share waits for the host while the guest's virtual clock runs on).
#   tools/e2e/commission_guest.sh BUILD OUT RATE_HZ DURATION_S
set -u
build=$1 out=$2 rate=$3 duration=$4
here=$(cd "$(dirname "$0")" && pwd)
work=$out
if [[ ${PDR_VCAN_HARNESS:-} == qemu ]]; then
  work=$(mktemp -d /dev/shm/pdr-commission.XXXXXX)
  trap 'cp -a "$work"/. "$out"/' EXIT
  bins=("$build/src/app/pdrd" "$build/tools/plant_emulator/pdr-plant" "$build/tools/pdrctl/pdrctl")
  cat "${bins[@]}" $(ldd "${bins[@]}" 2>/dev/null | awk '$(NF - 1) ~ /^\// { print $(NF - 1) } $1 ~ /^\// { print $1 }' | sort -u) >/dev/null 2>&1
fi
echo "${PDR_VCAN_HARNESS:-none}" >"$work/harness"
"$here/commission.sh" "$build" vcan0 vcan1 "$rate" "$duration" "$work/axis" >"$work/commission.steps.log" 2>&1
echo "commission: script exit $?" | tee "$work/commission.rc"
