#!/usr/bin/env bash
# What the control socket costs the loop (docs/control_socket.md): one pdrd (config/examples/
# pdrd_udp.yaml, 1 kHz, SCHED_FIFO where allowed) with pdr-plant over UDP on localhost, in one run:
#   phase "idle"    PHASE_S s with no client
#   phase "loaded"  PHASE_S s with 50 clients hammering `status` (50 connections held open, each
#                   sending the next request as soon as its reply is in: bench/status_hammer.py) and 5
#                   subscriptions at 100 Hz (`pdrctl record - --rate-hz 100`); control.max_clients is
#                   raised to 64 for this (the default 16 would answer most of them "busy")
# For each phase: the loop's wake-up latency and execution time (p50/p99/p99.9/max of that phase's
# cycle records: pdrd's 60 s status window, so PHASE_S must be 60) and the CPU time of pdrd's
# supervisor thread (/proc/PID/task/PID/stat utime + stime) per second of wall time.
# Beside each phase, as a reference for what this machine does to any real-time thread at that
# moment, cyclictest (rt-tests) runs at the loop's period with priority 79 (one below pdrd's RT
# thread, so that it never delays the loop) and its wake-up percentiles are printed under the loop's:
# a latency spike that both show at once comes from the machine (on a VM: the host descheduling
# the vCPU), not from the control socket. Without cyclictest that line says so.
# A benchmark, not a test: it prints figures and judges nothing.
#   bench/control_load.sh BUILD [PHASE_S]
set -euo pipefail
build=$(cd "${1:?usage: bench/control_load.sh BUILD [PHASE_S]}" && pwd)
phase=${2:-60}
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d /tmp/pdr-control-load.XXXXXX)
sock=$work/pdrd.sock
pdrctl=("$build/tools/pdrctl/pdrctl" --socket "$sock")
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
"$build/tools/plant_emulator/pdr-plant" --config "$root/config/plant/manipulator_udp.yaml" >"$work/plant.log" 2>&1 &
pids+=($!)
"$build/src/app/pdrd" --config "$root/config/examples/pdrd_udp.yaml" --set "control={socket: $sock, max_clients: 64}" \
  --stats-json "$work/stats.json" >"$work/pdrd.log" 2>&1 &
pdrd=$!
pids+=($pdrd)
for _ in $(seq 200); do [[ -S $sock ]] && break; sleep 0.05; done
[[ -S $sock ]] || { echo "control_load: pdrd did not open $sock:"; tail "$work/pdrd.log"; exit 1; }
tick=$(getconf CLK_TCK)
cpu() { awk '{ print $14 + $15 }' "/proc/$pdrd/task/$pdrd/stat"; }
report() {  # NAME CPU_TICKS WALL_S
  "${pdrctl[@]}" --json status >"$work/$1.json"
  python3 - "$work/$1.json" "$1" "$2" "$3" "$tick" <<'PY'
import json, sys
st = json.load(open(sys.argv[1])); name = sys.argv[2]
ticks, wall, tick = float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
lat = st["latency"]
for k in ("wake_last_window", "exec_last_window"):
    p = lat[k]
    print(f"{name:7s} {k[:4]:4s} n={p['samples']:6d} p50 {p['p50_us']:7.1f} us  p99 {p['p99_us']:7.1f} us  "
          f"p99.9 {p['p999_us']:7.1f} us  max {p['max_us']:7.1f} us")
c = st["counters"]
print(f"{name:7s} supervisor CPU {100.0 * ticks / tick / wall:.1f} % of one core; overruns {c['overruns']}, "
      f"records dropped {c['records_dropped']}, clients now {st['clients']}")
PY
}
# reference NAME: cyclictest beside the phase (backgrounded; reference_report NAME prints it).
reference() {
  if command -v cyclictest >/dev/null; then
    cyclictest -m -q -t1 -p79 -i1000 -D"${phase}s" -h20000 >"$work/cyclictest-$1.txt" 2>&1 &
    pids+=($!)
  fi
}
reference_report() {
  if [[ ! -s $work/cyclictest-$1.txt ]]; then
    echo "$1 reference: no cyclictest (install rt-tests: tools/install-deps.sh --bench)"
    return
  fi
  python3 - "$work/cyclictest-$1.txt" "$1" <<'PY'
import sys
bins, mx = [], None
for line in open(sys.argv[1]):
    if line.startswith("# Max Latencies:"): mx = int(line.split()[-1])
    elif line and not line.startswith("#"):
        f = line.split()
        if len(f) == 2 and int(f[1]) > 0: bins.append((int(f[0]), int(f[1])))
n = sum(c for _, c in bins)
def pct(q):
    acc = 0
    for us, c in bins:
        acc += c
        if acc >= q * n: return us
    return float("nan")
print(f"{sys.argv[2]:7s} cyclictest (reference, prio 79) n={n:6d} p50 {pct(0.5):7.1f} us  p99 {pct(0.99):7.1f} us  "
      f"p99.9 {pct(0.999):7.1f} us  max {mx} us")
PY
}
sleep 2  # past start-up
reference idle
c0=$(cpu); t0=$(date +%s.%N)
sleep "$phase"
c1=$(cpu); t1=$(date +%s.%N)
report idle "$((c1 - c0))" "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')"
sleep 1; reference_report idle
python3 "$root/bench/status_hammer.py" "$sock" 50 "$work/hammer.json" & hammer=$!
pids+=($hammer)
for i in $(seq 5); do "${pdrctl[@]}" record - --rate-hz 100 >/dev/null 2>&1 & pids+=($!); done
reference loaded
c0=$(cpu); t0=$(date +%s.%N)
sleep "$phase"
c1=$(cpu); t1=$(date +%s.%N)
report loaded "$((c1 - c0))" "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')"
sleep 1; reference_report loaded
kill "$hammer"; wait "$hammer" 2>/dev/null || true  # it prints its replies/s at SIGTERM
echo "control_load: logs in $work"
