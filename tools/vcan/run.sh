#!/usr/bin/env bash
# The vcan harness: runs COMMAND where the vcan interfaces exist and are up. Natively when the host
# kernel has SocketCAN (and the interfaces exist or can be made), otherwise in a qemu guest (TCG) that
# boots Debian's own kernel and chroots into the host's root, shared read-only over 9p, so the guest
# runs the host's binaries as they are. docs/vcan_harness.md describes it.
#
#   tools/vcan/run.sh [--mode auto|native|qemu] [--ifaces vcan0[,vcan1...]] [--writable DIR]...
#                     [--timeout-s N] -- COMMAND [ARGS...]
#
#   --mode       auto (default, or $PDR_VCAN_MODE): native if possible, else qemu
#   --ifaces     vcan interfaces to create and bring up (default vcan0)
#   --writable   qemu: share DIR (absolute, existing) read-write at the same path; repeatable.
#                Everything else is read-only in the guest, but /run and /dev/shm are tmpfs and
#                /tmp is a tmpfs over the host's /tmp (the host's files visible, writes private).
#   --timeout-s  limit of COMMAND's run: qemu: in guest time (default 600; the guest's clock is
#                virtual, so host load does not bring it closer); native: wall time, only if given
#
# COMMAND runs in the caller's working directory (same absolute path), stdin from /dev/null in the
# guest, with PATH, HOME and every PDR_* and GTEST_* variable of the caller, plus
# PDR_VCAN_HARNESS=native|qemu. Its stdout and stderr come back on ours (live) and its exit status is
# ours. A failure of the harness itself (no kernel package, qemu failed, timeout, ...) prints
# "vcan harness: error: ..." and exits 125.
#
# Environment: PDR_VCAN_CACHE (default ~/.cache/pdr-vcan: kernel + initramfs, built once),
# PDR_VCAN_KERNEL_PKG (default: what linux-image-amd64 depends on; e.g. linux-image-rt-amd64),
# PDR_VCAN_EXTRA_MODULES (more kernel modules for the guest, e.g. "sch_netem can-isotp"),
# PDR_VCAN_KEEP=1 (keep the run folder with console.log), PDR_VCAN_STALL_S (qemu: the guest is
# declared hung when its heartbeat, one per guest second, has not advanced for this many wall
# seconds; default 600).
#
# The guest runs single-threaded TCG with -icount shift=3,sleep=off: its clock advances 8 ns per
# guest instruction and jumps over idle time, so guest time does not depend on the host's load (a
# loaded host makes a run take longer, not miss its deadlines). Figures measured in the guest are
# virtual time, never latency figures of the host.
set -Eeuo pipefail

readonly kHarnessFailure=125
# Anything that fails unexpectedly is a harness failure too, never a stray status.
trap 'echo "vcan harness: error: unexpected failure (status $?) at line $LINENO: $BASH_COMMAND" >&2; exit 125' ERR
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)

note() { echo "vcan harness: $*" >&2; }
die() {
  echo "vcan harness: error: $*" >&2
  exit "$kHarnessFailure"
}
usage() {
  sed -n '7,8p' "${BASH_SOURCE[0]}" | sed 's/^# *//' >&2
  exit "$kHarnessFailure"
}

# ---------------------------------------------------------------------------------------- arguments
mode="${PDR_VCAN_MODE:-auto}"
ifaces_csv="vcan0"
writable=()
timeout_s=""
while (($# > 0)); do
  case "$1" in
    --mode) (($# >= 2)) || usage; mode="$2"; shift 2 ;;
    --mode=*) mode="${1#*=}"; shift ;;
    --ifaces) (($# >= 2)) || usage; ifaces_csv="$2"; shift 2 ;;
    --ifaces=*) ifaces_csv="${1#*=}"; shift ;;
    --writable) (($# >= 2)) || usage; writable+=("$2"); shift 2 ;;
    --writable=*) writable+=("${1#*=}"); shift ;;
    --timeout-s) (($# >= 2)) || usage; timeout_s="$2"; shift 2 ;;
    --timeout-s=*) timeout_s="${1#*=}"; shift ;;
    --) shift; break ;;
    -h|--help) usage ;;
    *) echo "vcan harness: error: unknown argument '$1' (COMMAND goes after --)" >&2; usage ;;
  esac
done
(($# > 0)) || { echo "vcan harness: error: no COMMAND" >&2; usage; }
case "$mode" in auto|native|qemu) ;; *) die "--mode must be auto, native or qemu, not '$mode'" ;; esac
[[ -z "$timeout_s" || "$timeout_s" =~ ^[1-9][0-9]*$ ]] || die "--timeout-s must be a positive integer, not '$timeout_s'"
IFS=',' read -r -a ifaces <<< "$ifaces_csv"
((${#ifaces[@]} > 0)) || die "--ifaces is empty"
for i in "${ifaces[@]}"; do
  [[ "$i" =~ ^[A-Za-z0-9_.-]{1,15}$ ]] || die "bad interface name '$i'"
done
writable_real=()
for d in "${writable[@]}"; do
  [[ "$d" == /* ]] || die "--writable $d: must be an absolute path"
  [[ -d "$d" ]] || die "--writable $d: no such directory on the host"
  r=$(realpath -e -- "$d")
  [[ "$r" != "/" ]] || die "--writable /: the host's root stays read-only"
  [[ "$r" != *$'\n'* ]] || die "--writable: a path with a newline is not supported"
  writable_real+=("$r")
done
cwd=$(pwd)

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

# ------------------------------------------------------------------------------------------- native
caller_path="${PATH:-/usr/bin:/bin}"
PATH="$PATH:/usr/sbin:/sbin"  # ip, modprobe; COMMAND gets caller_path
have_ip() { command -v ip >/dev/null 2>&1; }

# True when a raw CAN socket can be opened (loads can/can-raw on demand where possible).
af_can_works() {
  if command -v modprobe >/dev/null 2>&1 && [[ $(id -u) -eq 0 ]]; then
    modprobe -q can-raw 2>/dev/null || true
  fi
  if command -v python3 >/dev/null 2>&1; then
    python3 -c 'import socket; socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()' 2>/dev/null
    return
  fi
  grep -q '^CAN_RAW ' /proc/net/protocols 2>/dev/null
}

iface_up() { ip -o link show dev "$1" 2>/dev/null | grep -q '[<,]UP[,>]'; }

# Makes every interface exist and be up; prints why not on failure (quiet in auto mode).
native_setup() {
  local quiet="$1" i
  have_ip || { [[ $quiet == 1 ]] || note "no 'ip' (iproute2) on this host"; return 1; }
  if ! af_can_works; then
    [[ $quiet == 1 ]] || note "this host's kernel cannot open a raw CAN socket (no AF_CAN / can-raw)"
    return 1
  fi
  for i in "${ifaces[@]}"; do
    if ! ip link show dev "$i" >/dev/null 2>&1; then
      if command -v modprobe >/dev/null 2>&1; then modprobe -q vcan 2>/dev/null || true; fi
      if ! ip link add dev "$i" type vcan 2>/dev/null; then
        [[ $quiet == 1 ]] || note "cannot create $i (ip link add dev $i type vcan: needs root and the vcan module)"
        return 1
      fi
    fi
    if ! iface_up "$i" && ! ip link set up dev "$i" 2>/dev/null; then
      [[ $quiet == 1 ]] || note "cannot bring $i up (ip link set up dev $i: needs root)"
      return 1
    fi
  done
}

run_native() {
  note "native (${ifaces_csv})"
  export PDR_VCAN_HARNESS=native
  PATH="$caller_path"
  if [[ -z "$timeout_s" ]]; then
    exec "$@"
  fi
  local t0 rc=0
  t0=$(now)
  timeout --foreground -k 10 "$timeout_s" "$@" || rc=$?
  if ((rc == 124)) && awk -v a="$t0" -v b="$(now)" -v t="$timeout_s" 'BEGIN { exit !(b - a >= t) }'; then
    die "COMMAND timed out after ${timeout_s} s"
  fi
  exit "$rc"
}

if [[ "$mode" == native ]]; then
  native_setup 0 || die "native mode: vcan is not usable on this host (see above); try --mode qemu"
  run_native "$@"
fi
if [[ "$mode" == auto ]] && native_setup 1; then
  run_native "$@"
fi

# --------------------------------------------------------------------------------- qemu: the cache
t_start=$(now)
cache="${PDR_VCAN_CACHE:-${HOME:-/root}/.cache/pdr-vcan}"
mkdir -p "$cache" || die "cannot create the cache folder $cache"
exec 9> "$cache/.lock" || die "cannot open $cache/.lock"
flock -w 900 9 || die "timed out waiting for the cache lock $cache/.lock"

"$root/tools/install-deps.sh" --vcan >&2 || die "tools/install-deps.sh --vcan failed: cannot install the harness's packages"
ldd /bin/busybox >/dev/null 2>&1 && die "/bin/busybox is dynamically linked: the guest needs busybox-static"

as_root_apt=()
[[ $(id -u) -eq 0 ]] && as_root_apt=(-o APT::Sandbox::User=root)

# The linux-image-6.1.0-NN-amd64 package to boot: PDR_VCAN_KERNEL_PKG, or what the metapackage names.
resolve_kernel_pkg() {
  local want="${PDR_VCAN_KERNEL_PKG:-linux-image-amd64}"
  if [[ "$want" =~ ^linux-image-[0-9] ]]; then
    echo "$want"
    return
  fi
  { apt-cache depends "$want" 2>/dev/null || true; } | awk '$1 == "Depends:" && $2 ~ /^linux-image-[0-9]/ { print $2; exit }'
}
# apt-cache takes a second or so: its answer is kept until the package lists change.
lists_stamp() {
  stat -c %Y /var/lib/apt/lists/*_Packages* 2>/dev/null | sort -n | tail -1
}
pkg_key="${PDR_VCAN_KERNEL_PKG:-linux-image-amd64} $(lists_stamp)"
kpkg=""
if [[ -r "$cache/kernel-pkg" ]] && [[ "$(head -1 "$cache/kernel-pkg")" == "$pkg_key" ]]; then
  kpkg=$(sed -n 2p "$cache/kernel-pkg")
fi
if [[ -z "$kpkg" ]]; then
  kpkg=$(resolve_kernel_pkg)
  if [[ -z "$kpkg" && $(id -u) -eq 0 ]]; then
    note "apt-cache knows no kernel package: running apt-get update"
    apt-get update -qq >&2 || true
    kpkg=$(resolve_kernel_pkg)
    pkg_key="${PDR_VCAN_KERNEL_PKG:-linux-image-amd64} $(lists_stamp)"
  fi
  [[ -z "$kpkg" ]] || printf '%s\n%s\n' "$pkg_key" "$kpkg" > "$cache/kernel-pkg"
fi
if [[ -n "$kpkg" ]]; then
  kver="${kpkg#linux-image-}"
elif cached=$(ls -1d "$cache"/kernel-*/.complete 2>/dev/null | sort -V | tail -1) && [[ -n "$cached" ]]; then
  kver=$(basename "$(dirname "$cached")")
  kver="${kver#kernel-}"
  note "apt-cache names no kernel package; using the cached kernel $kver"
else
  die "no kernel package: 'apt-cache depends ${PDR_VCAN_KERNEL_PKG:-linux-image-amd64}' names no linux-image-6.1.0-*-amd64 (run apt-get update)"
fi
kdir="$cache/kernel-$kver"

# Module folders kept from the kernel package (the rest of its 400 MB is dropped).
readonly kModuleDirs=(kernel/net/can kernel/net/sched kernel/drivers/net/can kernel/drivers/virtio
                      kernel/net/9p kernel/fs/9p kernel/fs/netfs kernel/fs/fscache kernel/fs/overlayfs)
# The uncompressed ELF kernel inside a bzImage: the first stream of a known compression that
# decompresses to an ELF file.
extract_vmlinux() {
  local bz="$1" out="$2" magic_tool magic tool off
  for magic_tool in '\xfd7zXZ\x00:xz -dcq' '\x28\xb5\x2f\xfd:zstd -dcq' '\x1f\x8b\x08:gzip -dcq'; do
    magic="${magic_tool%%:*}"
    tool="${magic_tool#*:}"
    command -v "${tool%% *}" >/dev/null 2>&1 || continue
    for off in $(LC_ALL=C grep -obUaP "$magic" "$bz" 2>/dev/null | head -3 | cut -d: -f1); do
      tail -c +$((off + 1)) "$bz" | $tool > "$out" 2>/dev/null
      if [[ "$(head -c 4 "$out" | od -An -c | tr -d ' ')" == '177ELF' ]]; then
        return 0
      fi
    done
  done
  rm -f "$out"
  return 1
}

readonly kKernelCacheFormat="pdr-vcan kernel cache 3"  # bump when what is kept changes
if [[ "$(cat "$kdir/.complete" 2>/dev/null)" != "$kKernelCacheFormat" ]]; then
  t0=$(now)
  note "fetching kernel $kpkg into $kdir (once)"
  tmp=$(mktemp -d "$cache/.tmp.XXXXXX")
  trap 'rm -rf "$tmp"' EXIT
  (cd "$tmp" && apt-get "${as_root_apt[@]}" download -qq "$kpkg" >&2) || die "apt-get download $kpkg failed"
  dpkg -x "$tmp"/*.deb "$tmp/x" || die "dpkg -x of $kpkg failed"
  mkdir -p "$tmp/k/modules"
  cp "$tmp/x/boot/vmlinuz-$kver" "$tmp/k/vmlinuz" || die "$kpkg has no boot/vmlinuz-$kver"
  cp "$tmp/x/boot/config-$kver" "$tmp/k/config" 2>/dev/null || true
  mdir="$tmp/x/lib/modules/$kver"
  cp "$mdir/modules.builtin" "$tmp/k/modules/" || die "$kpkg has no lib/modules/$kver/modules.builtin"
  for d in "${kModuleDirs[@]}"; do
    if [[ -d "$mdir/$d" ]]; then
      mkdir -p "$tmp/k/modules/$(dirname "$d")"
      cp -a "$mdir/$d" "$tmp/k/modules/$d"
    fi
  done
  # busybox insmod needs plain .ko files (newer Debian kernels compress them).
  while IFS= read -r -d '' f; do
    case "$f" in
      *.ko.xz) xz -dc "$f" > "${f%.xz}" && rm -f "$f" ;;
      *.ko.zst) zstd -qdc "$f" > "${f%.zst}" && rm -f "$f" ;;
      *.ko.gz) gzip -dc "$f" > "${f%.gz}" && rm -f "$f" ;;
    esac || die "cannot decompress $f"
  done < <(find "$tmp/k/modules" \( -name '*.ko.xz' -o -name '*.ko.zst' -o -name '*.ko.gz' \) -print0)
  # TCG spends seconds on the real-mode setup and the XZ decompression of a bzImage. A kernel with
  # CONFIG_PVH boots straight from its uncompressed ELF: extract it once (qemu loads it via PVH).
  if grep -q '^CONFIG_PVH=y' "$tmp/k/config" 2>/dev/null; then
    extract_vmlinux "$tmp/k/vmlinuz" "$tmp/k/vmlinux" || note "no uncompressed kernel extracted; booting the bzImage"
  fi
  echo "$kKernelCacheFormat" > "$tmp/k/.complete"
  rm -rf "$cache"/kernel-*  # one kernel in the cache
  rm -f "$cache"/initrd-*.cpio.gz
  mv "$tmp/k" "$kdir"
  rm -rf "$tmp"
  trap - EXIT
  note "kernel $kver cached in $(elapsed "$t0") s"
fi

# Modules for the guest: required, then optional (a missing optional one is left out).
readonly kRequiredModules=(virtio_pci 9pnet_virtio 9p can can-raw can-dev vcan)
read -r -a extra_modules <<< "${PDR_VCAN_EXTRA_MODULES:-}"
readonly kOptionalModules=(overlay vxcan can-bcm can-gw sch_tbf sch_netem "${extra_modules[@]}")

init_script="$here/guest-init.sh"
key=$( {
  cat "$init_script"
  echo "kernel=$kver required=${kRequiredModules[*]} optional=${kOptionalModules[*]}"
  stat -L -c 'busybox %s %Y' /bin/busybox
} | sha256sum | cut -c1-16)
initrd="$cache/initrd-$kver-$key.cpio.gz"

declare -A mod_file=()   # module name, '-' spelled '_' -> path under $kdir/modules
declare -A mod_state=()  # name -> ok|failed
mod_order=()             # "FILE.ko required|optional", dependencies first
index_modules() {
  local f n
  while IFS= read -r f; do
    n=$(basename "$f" .ko)
    mod_file[${n//-/_}]="$f"
  done < <(cd "$kdir/modules" && find kernel -name '*.ko')
}
is_builtin() {
  local n="${1//-/_}"
  sed 's/-/_/g' "$kdir/modules/modules.builtin" | grep -q "/$n\.ko\$"
}
add_module() {  # NAME required|optional: adds NAME after what it depends on (modinfo depends=)
  local n="${1//-/_}" need="$2" f dep deps
  case "${mod_state[$n]:-}" in ok) return 0 ;; failed) return 1 ;; esac
  f="${mod_file[$n]:-}"
  if [[ -z "$f" ]]; then
    if is_builtin "$n"; then mod_state[$n]=ok; return 0; fi
    mod_state[$n]=failed
    [[ "$need" == required ]] && die "kernel $kver has no module $1 (not in ${kModuleDirs[*]}, not built in)"
    note "kernel $kver has no module $1; left out"
    return 1
  fi
  deps=$(tr '\0' '\n' < "$kdir/modules/$f" | sed -n 's/^depends=//p' | head -1)
  IFS=',' read -r -a deps <<< "$deps"
  for dep in "${deps[@]}"; do
    [[ -n "$dep" ]] || continue
    add_module "$dep" "$need" || { mod_state[$n]=failed; return 1; }
  done
  mod_state[$n]=ok
  mod_order+=("$(basename "$f") $need")
}

if [[ ! -e "$initrd" ]]; then
  t0=$(now)
  index_modules
  for m in "${kRequiredModules[@]}"; do add_module "$m" required; done
  for m in "${kOptionalModules[@]}"; do add_module "$m" optional || true; done
  tmp=$(mktemp -d "$cache/.tmp.XXXXXX")
  trap 'rm -rf "$tmp"' EXIT
  ird="$tmp/root"
  mkdir -p "$ird/bin" "$ird/lib/modules" "$ird/proc" "$ird/sys" "$ird/dev" "$ird/host" "$ird/xfer" "$ird/tmp"
  cp /bin/busybox "$ird/bin/busybox"
  cp "$init_script" "$ird/init"
  chmod 755 "$ird/init"
  : > "$ird/modules"
  for line in "${mod_order[@]}"; do
    file="${line%% *}"
    cp "$kdir/modules/${mod_file[$(basename "${file//-/_}" .ko)]}" "$ird/lib/modules/$file"
    echo "$line" >> "$ird/modules"
  done
  (cd "$ird" && find . -print0 | cpio --null -o -H newc -R 0:0 --quiet | gzip -1) > "$tmp/initrd" \
    || die "packing the initramfs failed"
  # Other initramfs of this kernel (another checkout's init script) stay: a concurrent run may be
  # about to boot one. Those nobody used for a week go.
  find "$cache" -maxdepth 1 -name "initrd-$kver-*.cpio.gz" -mtime +7 -delete 2>/dev/null || true
  mv "$tmp/initrd" "$initrd"
  rm -rf "$tmp"
  trap - EXIT
  note "initramfs built in $(elapsed "$t0") s: ${#mod_order[@]} modules, $initrd"
fi
touch "$initrd"  # used: kept (see above)
flock -u 9
exec 9>&-

# ------------------------------------------------------------------------------------ qemu: the run
run_dir=$(mktemp -d "${TMPDIR:-/tmp}/pdr-vcan.XXXXXX")
qemu_pid=""
tail_pids=()
cleanup() {
  if [[ -n "$qemu_pid" ]]; then kill "$qemu_pid" 2>/dev/null || true; fi
  for p in "${tail_pids[@]}"; do kill "$p" 2>/dev/null || true; done
  if [[ "${PDR_VCAN_KEEP:-0}" == 1 ]]; then
    note "run folder kept: $run_dir"
  else
    rm -rf "$run_dir"
  fi
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

timeout_s="${timeout_s:-600}"
stall_s="${PDR_VCAN_STALL_S:-600}"
[[ "$stall_s" =~ ^[1-9][0-9]*$ ]] || die "PDR_VCAN_STALL_S must be a positive integer, not '$stall_s'"
{
  echo "IFACES=\"${ifaces[*]}\""
  echo "TIMEOUT_S=$timeout_s"
} > "$run_dir/params"
virtfs=(-virtfs "local,path=/,mount_tag=host,security_model=none,readonly=on,multidevs=remap"
        -virtfs "local,path=$run_dir,mount_tag=xfer,security_model=none")
: > "$run_dir/writable"
n=0
while IFS= read -r d; do
  [[ -n "$d" ]] || continue
  [[ "$d" != *,* ]] || die "--writable $d: qemu cannot share a path with a comma"
  virtfs+=(-virtfs "local,path=$d,mount_tag=w$n,security_model=none,multidevs=remap")
  echo "w$n $d" >> "$run_dir/writable"
  n=$((n + 1))
done < <(printf '%s\n' "${writable_real[@]}" | awk '{ print gsub("/", "/"), $0 }' | sort -n -s -k1,1 | cut -d' ' -f2- | uniq)

{
  echo "# generated by tools/vcan/run.sh"
  while IFS= read -r name; do
    [[ "$name" =~ ^(PATH|HOME|PDR_[A-Za-z0-9_]*|GTEST_[A-Za-z0-9_]*)$ ]] || continue
    [[ "$name" == PDR_VCAN_HARNESS ]] && continue
    if [[ "$name" == PATH ]]; then
      printf 'export PATH=%q\n' "$caller_path"
    else
      printf 'export %s=%q\n' "$name" "${!name}"
    fi
  done < <(compgen -e)
  echo "export PDR_VCAN_HARNESS=qemu"
  printf 'cd -- %q || { echo "vcan harness: error: the working directory %q does not exist in the guest (pass it with --writable)" >&2; exit %d; }\n' \
    "$cwd" "$cwd" "$kHarnessFailure"
  printf 'exec'
  printf ' %q' "$@"
  printf '\n'
} > "$run_dir/cmd.sh"

boot=(-kernel "$kdir/vmlinuz")
if [[ -s "$kdir/vmlinux" ]]; then
  boot=(-kernel "$kdir/vmlinux")                                        # PVH entry
  [[ -r /usr/share/qemu/qboot.rom ]] && boot+=(-bios /usr/share/qemu/qboot.rom)  # a faster firmware than SeaBIOS
fi

note "qemu guest, kernel $kver (${ifaces_csv}); one vCPU, -icount shift=3,sleep=off: guest time is virtual (8 ns per guest instruction, independent of host load), so figures from this guest are never latency figures of the host"
t_boot=$(now)
# Single-threaded TCG (icount requires it), one vCPU. COMMAND's limit (--timeout-s) is kept by the
# guest's init in guest time; the host only watches for a guest that stopped making progress.
qemu-system-x86_64 -machine pc -accel tcg,thread=single -cpu max -m 1024 -smp 1 \
    -icount shift=3,sleep=off \
    -nographic -nodefaults -no-user-config -no-reboot -net none \
    -serial "file:$run_dir/console.log" -monitor none \
    "${boot[@]}" -initrd "$initrd" \
    -append "console=ttyS0 quiet panic=-1 mitigations=off preempt=full transparent_hugepage=never ${PDR_VCAN_APPEND:-}" \
    "${virtfs[@]}" < /dev/null > "$run_dir/qemu.log" 2>&1 &
qemu_pid=$!
# Hang detection in wall time, but on progress only: the guest writes a heartbeat once per guest
# second; when it has not advanced for stall_s wall seconds (boot included), qemu is stopped. A slow,
# loaded host makes guest seconds longer, not the limit closer (default 600 s per guest second).
: > "$run_dir/heartbeat"
(
  last="" since=$SECONDS
  while kill -0 "$qemu_pid" 2>/dev/null; do
    sleep 2
    beat=$(cat "$run_dir/heartbeat" 2>/dev/null || true)
    if [[ "$beat" != "$last" ]]; then
      last="$beat" since=$SECONDS
    elif ((SECONDS - since >= stall_s)); then
      echo "$((SECONDS - since))" > "$run_dir/stalled"
      kill "$qemu_pid" 2>/dev/null || true
      sleep 5
      kill -KILL "$qemu_pid" 2>/dev/null || true
      break
    fi
  done
) &
tail_pids+=($!)
# COMMAND's output, live: the guest writes it straight into the shared files.
tail -n +1 -F -s 0.2 --pid="$qemu_pid" "$run_dir/stdout" 2>/dev/null &
tail_pids+=($!)
tail -n +1 -F -s 0.2 --pid="$qemu_pid" "$run_dir/stderr" >&2 2>/dev/null &
tail_pids+=($!)
qemu_rc=0
wait "$qemu_pid" || qemu_rc=$?
qemu_pid=""
for p in "${tail_pids[@]}"; do wait "$p" 2>/dev/null || true; done
tail_pids=()

show_console() {
  if [[ -s "$run_dir/qemu.log" ]]; then
    echo "--- qemu:" >&2
    tail -n 20 "$run_dir/qemu.log" >&2
  fi
  if [[ -s "$run_dir/console.log" ]]; then
    echo "--- guest console (last lines):" >&2
    tr -d '\r' < "$run_dir/console.log" | tail -n 30 >&2
  fi
}
if [[ -s "$run_dir/status" ]]; then
  rc=$(tr -dc '0-9' < "$run_dir/status")
  note "guest run took $(elapsed "$t_boot") s (harness total $(elapsed "$t_start") s), COMMAND exited $rc"
  exit "${rc:-$kHarnessFailure}"
fi
show_console
if [[ -s "$run_dir/stalled" ]]; then
  die "the guest made no progress for $(cat "$run_dir/stalled") s of wall time (heartbeat stalled; PDR_VCAN_STALL_S=$stall_s): qemu stopped"
elif [[ -s "$run_dir/harness_error" ]]; then
  die "in the guest: $(cat "$run_dir/harness_error")"
fi
die "qemu ended (status $qemu_rc) without COMMAND's exit status"
