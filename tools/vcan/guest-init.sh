#!/bin/busybox sh
# /init of the vcan harness's qemu guest (busybox sh, PID 1). tools/vcan/run.sh packs it into the
# initramfs with /bin/busybox, the kernel modules in /lib/modules and their load order in /modules
# ("NAME.ko required|optional" a line, dependencies first). It
#   1. loads the modules (virtio + 9p, CAN, vcan, qdiscs),
#   2. mounts the run's share `xfer` at /xfer (params, command script, stdout/stderr/status) and the
#      host's root, read-only, at /host; inside /host: proc, sysfs, /dev, tmpfs on /run and /dev/shm,
#      and on /tmp a tmpfs over the host's /tmp (overlayfs: the host's files visible, writes private),
#      and each writable share at its own absolute path (/xfer/writable: "TAG PATH" a line),
#   3. brings up lo and creates the vcan interfaces of /xfer/params (IFACES="vcan0 vcan1"),
#   4. runs /xfer/cmd.sh with the host's bash in `chroot /host`, stdout/stderr into /xfer, and writes
#      its exit status to /xfer/status; meanwhile it writes a heartbeat (a counter) to /xfer/heartbeat
#      once per guest second, which run.sh watches to tell a hung guest from a slow one, and stops
#      the command after TIMEOUT_S seconds of guest time (--timeout-s; the guest's clock is virtual
#      under -icount, so this limit does not depend on the host's load),
#   5. powers off. Any harness failure writes /xfer/harness_error and powers off without a status.
# Everything printed here goes to the guest console (ttyS0), which run.sh keeps in console.log.

PATH=/bin
export PATH
/bin/busybox mkdir -p /bin /proc /sys /dev /host /xfer
/bin/busybox --install -s /bin

mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev

stop() {
  sync
  poweroff -f
  sleep 5  # poweroff -f does not return; panic=-1 + -no-reboot end qemu if it ever does
  exit 1
}
xfer_mounted=
fail() {
  echo "PDR-VCAN-HARNESS-ERROR: $*"
  if [ -n "$xfer_mounted" ]; then echo "$*" > /xfer/harness_error; fi
  stop
}

while read -r module need; do
  [ -n "$module" ] || continue
  if ! insmod "/lib/modules/$module"; then
    [ "$need" = required ] && fail "insmod $module failed"
    echo "vcan guest: optional module $module not loaded"
  fi
done < /modules

p9="trans=virtio,version=9p2000.L,msize=262144"
mount -t 9p -o "$p9" xfer /xfer || fail "mount of the xfer share failed"
xfer_mounted=1
mount -t 9p -o "$p9,ro,cache=loose" host /host || fail "mount of the host's root (9p) failed"
[ -r /xfer/params ] || fail "no /xfer/params"
. /xfer/params

mount -t proc proc /host/proc || fail "mount /host/proc"
mount -t sysfs sysfs /host/sys || fail "mount /host/sys"
mkdir -p /dev/pts /dev/shm
mount -o bind /dev /host/dev || fail "bind /dev"
mount -t devpts -o newinstance,ptmxmode=0666 devpts /host/dev/pts || fail "mount devpts"
mount -t tmpfs -o mode=1777 tmpfs /host/dev/shm || fail "mount /dev/shm"
# /tmp: the host's /tmp, read-only, under a tmpfs that takes the writes (overlay), so a checkout or
# build tree under the host's /tmp stays visible; a plain tmpfs if overlayfs is not there.
mkdir -p /ovl
mount -t tmpfs -o mode=0755 tmpfs /ovl && mkdir -p /ovl/upper /ovl/work && chmod 1777 /ovl/upper
if ! mount -t overlay -o lowerdir=/host/tmp,upperdir=/ovl/upper,workdir=/ovl/work overlay /host/tmp; then
  echo "vcan guest: no overlay on /tmp; a plain tmpfs instead"
  mount -t tmpfs -o mode=1777 tmpfs /host/tmp || fail "mount tmpfs on /tmp"
fi
mount -t tmpfs -o mode=0755 tmpfs /host/run || fail "mount tmpfs on /run"

# Shallower paths first (run.sh sorts them), so a nested writable share is mounted over its parent.
while read -r tag path; do
  [ -n "$tag" ] || continue
  [ -d "/host$path" ] || mkdir -p "/host$path" || fail "no mount point for $path"
  mount -t 9p -o "$p9,cache=mmap" "$tag" "/host$path" || fail "mount of writable share $path failed"
done < /xfer/writable

chroot /host /usr/sbin/ip link set up dev lo || fail "ip link set up lo"
for iface in $IFACES; do
  chroot /host /usr/sbin/ip link add dev "$iface" type vcan || fail "ip link add dev $iface type vcan"
  chroot /host /usr/sbin/ip link set up dev "$iface" || fail "ip link set up $iface"
done

cp /xfer/cmd.sh /host/tmp/.pdr-vcan-cmd.sh || fail "copy of the command script"
echo "PDR-VCAN-READY"
chroot /host /usr/bin/env -i /bin/bash /tmp/.pdr-vcan-cmd.sh < /dev/null > /xfer/stdout 2> /xfer/stderr &
cmd=$!
( n=0; while :; do n=$((n + 1)); echo "$n" > /xfer/heartbeat; sleep 1; done ) &
# SCHED_IDLE (the host's chrt; busybox has none): the heartbeat never delays the command's processes.
chroot /host /usr/bin/chrt --idle -p 0 $! > /dev/null 2>&1 || echo "vcan guest: heartbeat not SCHED_IDLE"
( sleep "${TIMEOUT_S:-600}"; : > /timed-out; kill -KILL "$cmd" ) &
wait "$cmd"
rc=$?
if [ -e /timed-out ]; then
  fail "COMMAND did not finish within --timeout-s ${TIMEOUT_S:-600} s of guest time: stopped"
fi
echo "$rc" > /xfer/status
echo "PDR-VCAN-EXIT: $rc"
stop
