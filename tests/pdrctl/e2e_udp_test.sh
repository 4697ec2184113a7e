#!/usr/bin/env bash
# pdrd + pdr-plant over UDP on loopback, driven by pdrctl as an operator would, and `pdrctl watch`
# read back from a tmux pane:
#   1. set-reference 0.6: r follows within the profile (rate limit 0.5 rad/s per s) to 0.6;
#   2. watch in a 100x30 tmux pane: capture-pane shows the state and r, and the view refreshes;
#   3. disable: status says disabled, every record is the safe command, and the plant's valve
#      applied the safe command (its own CSV) for as long as the axis was disabled;
#   4. enable (recorded across it): r restarts from the measured y (held while disabled) and moves
#      no faster than the rate limit.
#   tests/pdrctl/e2e_udp_test.sh BUILD_DIR SOURCE_DIR
# Prints "FAIL: ..." and exits 1 on a failed check (ctest's FAIL_REGULAR_EXPRESSION too).
set -u
build=$1 root=$2
pdrd=$build/src/app/pdrd plant=$build/tools/plant_emulator/pdr-plant ctl=$build/tools/pdrctl/pdrctl
tmp=$(mktemp -d /tmp/pdrctl-e2e.XXXXXX)
session=pdrctl-e2e-$$
plant_pid= pdrd_pid=
cleanup() {
  tmux kill-session -t "$session" 2>/dev/null
  [[ -n $pdrd_pid ]] && kill "$pdrd_pid" 2>/dev/null
  [[ -n $plant_pid ]] && kill "$plant_pid" 2>/dev/null
  wait 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*"
  for f in pdrd.log plant.log; do [[ -s $tmp/$f ]] && { echo "--- $f (last 20 lines)"; tail -n 20 "$tmp/$f"; }; done
  exit 1
}
for tool in tmux python3; do command -v "$tool" >/dev/null || fail "$tool is not installed (tools/install-deps.sh installs it)"; done

# Two free UDP ports on loopback (the kernel's choice, released before the programs bind them).
read -r p_pdrd p_plant < <(python3 -c '
import socket
s = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])')
sock=$tmp/pdrd.sock
rate=250 limit=0.5 target=0.6

"$plant" --config "$root/config/plant/manipulator_udp.yaml" --csv "$tmp/plant.csv" \
  --set bus.udp.local="127.0.0.1:$p_plant" --set bus.udp.peer="127.0.0.1:$p_pdrd" >"$tmp/plant.log" 2>&1 &
plant_pid=$!
"$pdrd" --config "$root/config/examples/pdrd_udp.yaml" \
  --set bus.udp.local="127.0.0.1:$p_pdrd" --set bus.udp.peer="127.0.0.1:$p_plant" \
  --set loop.rate_hz=$rate --set safety.encoder_timeout_ms=200 \
  --set "reference={source: socket, rate_limit_per_s: $limit, min: -1.2, max: 1.2}" \
  --set "control={socket: $sock}" >"$tmp/pdrd.log" 2>&1 &
pdrd_pid=$!

ctl() { "$ctl" --socket "$sock" "$@"; }
# status --json's member NAME (a JSON path such as reference.target), or "" without a reply.
status_of() {
  ctl --json status 2>/dev/null | python3 -c '
import json, sys
v = json.loads(sys.stdin.read())
for k in sys.argv[1].split("."): v = v[k]
print(v)' "$1" 2>/dev/null
}
wait_state() {  # STATE SECONDS
  local i
  for ((i = 0; i < $2 * 10; ++i)); do
    [[ $(status_of state) == "$1" ]] && return 0
    kill -0 "$pdrd_pid" 2>/dev/null || fail "pdrd exited while waiting for state $1"
    sleep 0.1
  done
  fail "state is '$(status_of state)', not $1, after $2 s"
}
# check_csv FILE PYTHON: runs PYTHON with rows (dicts of floats, by the CSV header) and fail(msg).
check_csv() {
  python3 - "$1" "$2" <<'EOF' || fail "$(cat "$tmp/why")"
import csv, sys
rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(open(sys.argv[1]))]
def fail(msg):
    open(sys.argv[1].rsplit("/", 1)[0] + "/why", "w").write(msg)
    sys.exit(1)
if not rows: fail(sys.argv[1] + ": no rows")
exec(sys.argv[2])
EOF
}

wait_state controlling 30
echo "pdrd controlling (ports $p_pdrd/$p_plant)"

# 1. The set-point change, recorded: r goes to 0.6, no faster than the rate limit.
ctl set-reference $target >/dev/null || fail "pdrctl set-reference $target: exit $?"
ctl record 3s "$tmp/ramp.csv" --rate-hz $rate 2>/dev/null || fail "pdrctl record 3s: exit $?"
check_csv "$tmp/ramp.csv" "
for a, b in zip(rows, rows[1:]):
    dt = b['t_s'] - a['t_s']
    if abs(b['r'] - a['r']) > $limit * dt + 2e-6 or abs($target - b['r']) > abs($target - a['r']) + 1e-9:
        fail('r moved from %g to %g in %g s (limit $limit/s, toward $target)' % (a['r'], b['r'], dt))
if abs(rows[-1]['r'] - $target) > 1e-9: fail('r ends at %g, not $target' % rows[-1]['r'])
"
echo "ok: r followed the profile to $target ($(($(wc -l <"$tmp/ramp.csv") - 1)) records)"
[[ $(status_of reference.target) == "$target" ]] || fail "status reference.target is not $target"

# 2. watch in tmux.
tmux new-session -d -s "$session" -x 100 -y 30 "$ctl --socket $sock watch" || fail "tmux new-session"
# Polled, not slept for: how long a (sanitizer-built, loaded) pdrctl takes to draw is no test's
# business; the bounds only end a hang.
pane() { tmux capture-pane -p -t "$session" 2>/dev/null; }
first=
for _ in $(seq 300); do
  first=$(pane)
  [[ $(sed -n 2p <<<"$first") == "r $target "* ]] && break
  sleep 0.1
done
second=$first
for _ in $(seq 300); do
  second=$(pane)
  [[ $(sed -n 2p <<<"$second") != $(sed -n 2p <<<"$first") ]] && break
  sleep 0.1
done
head -n 1 <<<"$first" | grep -Eq '^pdrd controlling  faults: [A-Za-z, ]+  proposed 250 Hz  up ' ||
  fail "watch's first line is not 'pdrd controlling  faults: ...  proposed 250 Hz  up ...':
$first"
sed -n 2p <<<"$first" | grep -Eq "^r $target  y -?[0-9.e-]+  e -?[0-9.e-]+  u -?[0-9.e-]+ \\(" ||
  fail "watch's second line does not show r $target and numbers for y, e and u:
$first"
grep -q -- '-- r (.) and y (o), last 30 s' <<<"$first" || fail "watch shows no r/y plot:
$first"
[[ $(sed -n 2p <<<"$first") != $(sed -n 2p <<<"$second") ]] || fail "watch did not refresh in 30 s:
$(sed -n 2p <<<"$first")"
tmux send-keys -t "$session" q
for _ in $(seq 30); do tmux has-session -t "$session" 2>/dev/null || break; sleep 0.1; done
tmux has-session -t "$session" 2>/dev/null && fail "watch did not quit on q"
echo "ok: watch in tmux: $(head -n 1 <<<"$first" | cut -c1-60) / $(sed -n 2p <<<"$first" | cut -c1-40)"

# 3. disable: the safe command, in pdrd's records and at the plant's valve.
ctl disable >/dev/null || fail "pdrctl disable: exit $?"
wait_state disabled 5
disabled_from=$(date +%s.%N)
ctl record 1s "$tmp/disabled.csv" --rate-hz $rate 2>/dev/null || fail "pdrctl record 1s: exit $?"
check_csv "$tmp/disabled.csv" "
for r in rows:
    flags = int(r['flags'])
    if flags & (32 | 2 | 16) != 32: fail('t_s %g: flags %d: not disabled (32) alone, without safe state (2) or control (16)' % (r['t_s'], flags))
    if r['spool_percent'] != 0.0: fail('t_s %g: spool %g %%, not the safe 0 %%' % (r['t_s'], r['spool_percent']))
    if abs(r['r'] - r['y']) > 1e-9: fail('t_s %g: r %g is not held at y %g' % (r['t_s'], r['r'], r['y']))
"
echo "ok: disabled: $(($(wc -l <"$tmp/disabled.csv") - 1)) records, all the safe command"

# 4. enable, recorded across: r restarts at y (bumpless) and climbs at the rate limit. The record
# runs until stopped; it is stopped once it holds disabled rows and then a second of enabled ones
# (polled in the CSV, which pdrctl flushes every second): no step depends on how fast a loaded
# machine starts pdrctl.
enabled_rows() {  # rows of FILE without the disabled flag (32) that follow a disabled one
  python3 -c '
import csv, sys
f = [int(float(r["flags"])) for r in csv.DictReader(open(sys.argv[1]))]
k = next((i for i, x in enumerate(f) if x & 32), None)
print(0 if k is None else sum(1 for x in f[k:] if not x & 32))' "$1" 2>/dev/null || echo 0
}
"$ctl" --socket "$sock" record "$tmp/enable.csv" --rate-hz $rate 2>/dev/null &  # pdrctl itself: $! is its pid
rec=$!
for _ in $(seq 600); do
  (($(wc -l <"$tmp/enable.csv" 2>/dev/null || echo 0) > 2)) && break
  kill -0 "$rec" 2>/dev/null || break
  sleep 0.1
done
(($(wc -l <"$tmp/enable.csv" 2>/dev/null || echo 0) > 2)) || fail "pdrctl record wrote no rows in 60 s"
disabled_s=$(python3 -c "import time; print(time.time() - $disabled_from)")
ctl enable >/dev/null || fail "pdrctl enable: exit $?"
for _ in $(seq 600); do
  (($(enabled_rows "$tmp/enable.csv") >= rate)) && break
  sleep 0.1
done
kill -TERM "$rec"
wait "$rec" || fail "pdrctl record across enable: exit $?"
check_csv "$tmp/enable.csv" "
k = next((i for i, r in enumerate(rows) if not int(r['flags']) & 32), None)
if k is None or k == 0: fail('the record does not span the enable (first enabled row: %s)' % k)
# The last disabled cycle holds r at its measured y; the profile starts from there, one step per cycle.
h = rows[k - 1]
if abs(h['r'] - h['y']) > 1e-9: fail('last disabled cycle: r %g is not held at y %g' % (h['r'], h['y']))
# A cycle in the safe state (flag 2: here only a stall of the loaded host, an overrun long enough to
# make the encoder stale) holds r at its y, as a disabled one does: no rate limit into it. Out of it,
# and everywhere else, r moves at most at the rate limit — the resumption from the held y included.
safe = 0
for p, q in zip(rows[k - 1:], rows[k:]):
    if int(q['flags']) & 2:
        safe += 1
        continue
    if abs(q['r'] - p['r']) > $limit * (q['t_s'] - p['t_s']) + 2e-6:
        fail('r jumped from %g to %g after the enable (t_s %g)' % (p['r'], q['r'], q['t_s']))
if safe: print('note: %d cycles after the enable were in the safe state (the host stalled pdrd: see its overruns); '
               'r resumed from y after them within the rate limit' % safe)
"
echo "ok: enable resumed bumplessly"

# The plant's valve: a run of the safe command (u applied 0) at least as long as the axis was
# disabled (less 0.2 s: the valve's own clock and the CSV's step), between commands that were not.
kill "$pdrd_pid"
wait "$pdrd_pid" || fail "pdrd exited with status $? on SIGTERM"
pdrd_pid=
kill "$plant_pid"
wait "$plant_pid"
plant_pid=
check_csv "$tmp/plant.csv" "
runs, start = [], None
for i, r in enumerate(rows):
    if r['u_applied'] == 0.0:
        if start is None: start = i
    elif start is not None:
        runs.append(rows[i - 1]['t_s'] - rows[start]['t_s']); start = None
longest = max([x for x in runs[1:]] or [0.0])  # runs[0]: before the first command, if any
if longest < $disabled_s - 0.2:
    fail('the valve applied the safe command for %.3f s at most between commands; disabled for %.3f s' % (longest, $disabled_s))
print('ok: the valve held the safe command %.3f s (disabled %.3f s)' % (longest, $disabled_s))
"
echo "PASS"
