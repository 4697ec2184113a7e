#!/usr/bin/env bash
# Installs the Debian 12 packages pdr needs, and only those that are missing.
# Idempotent; needs root (or sudo) only when something is missing.
#   tools/install-deps.sh            build + test + simulator dependencies
#   tools/install-deps.sh --vcan     also what the vcan-in-qemu harness needs
#   tools/install-deps.sh --bench    also rt-tests (cyclictest, for bench/loop_bench)
#   tools/install-deps.sh --fuzz     also clang 14 and its runtimes (libFuzzer, ASan, UBSan: tools/fuzz.sh)
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev libspdlog-dev libfmt-dev libyaml-cpp-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev libfftw3-dev
  gnuplot-nox
  systemd   # systemd-analyze/systemd-sysusers for tests/systemd (offline: no systemd as PID 1 needed)
  tmux python3   # tests/pdrctl/e2e_udp_test.sh: pdrctl watch in a tmux pane; python3 reads its CSVs
)
for arg in "$@"; do
  case "$arg" in
    --vcan|--bench|--fuzz) ;;
    *) echo "install-deps: unknown option $arg (expected --vcan, --bench, --fuzz)" >&2; exit 2 ;;
  esac
done
if [[ " $* " == *" --bench "* ]]; then
  packages+=(rt-tests python3)   # cyclictest for loop_bench; python3 for bench/control_load.sh
fi
if [[ " $* " == *" --fuzz "* ]]; then
  packages+=(clang-14 libclang-rt-14-dev)   # clang++-14, libFuzzer and the sanitizer runtimes
fi
if [[ " $* " == *" --vcan "* ]]; then
  # tools/vcan/run.sh: vcan natively (ip, modprobe), or the qemu guest (busybox-static + cpio for its
  # initramfs, xz-utils to unpack Debian's kernel image); can-utils is the independent peer in tests.
  packages+=(can-utils iproute2 kmod qemu-system-x86 busybox-static cpio xz-utils)
  packages+=(python3-can)  # tools/e2e/py_canopen_slave.py: an independent CANopen slave (e2e.vcan_canopen)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
sudo=""
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "install-deps: need root to install ${missing[*]}" >&2; exit 1; }
  sudo="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
