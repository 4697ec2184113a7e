#!/usr/bin/python3
"""Judges tools/e2e/canopen.sh's run (see tests/e2e/check_canopen.sh for what is checked).

   judge_canopen.py PREFIX RATE_HZ      reads PREFIX.{candump.log,pdrd.log,status.json,plant.csv}
   judge_canopen.py --interop [--position] PREFIX RATE_HZ
                                        the Python slaves' run (--position: its encoder without a speed
                                        object, single-turn; pdrd differentiates the position)
Prints PASS/FAIL lines; exits 1 if any check failed. Times are candump's (guest time in the qemu
guest)."""
import csv
import json
import re
import sys

args = sys.argv[1:]
interop = "--interop" in args
position = "--position" in args
args = [a for a in args if a not in ("--interop", "--position")]
prefix, rate = args[0], float(args[1])
cycle = 1.0 / rate
fails = 0


def ok(cond, what):
    global fails
    print(("PASS: " if cond else "FAIL: ") + ("position: " if position else "interop: " if interop else "") + what)
    if not cond:
        fails += 1
    return cond


if interop:
    # pdrd against tools/e2e/py_canopen_slave.py: both booted, the valve ACTIVE, the axis on r.
    log = open(prefix + ".pdrd.log", errors="replace").read()
    ok("CANopen: encoder (node 16) booted" in log and "CANopen: valve (node 32) booted" in log,
       "pdrd booted the Python encoder and valve")
    ok("CANopen nodes ready, the valve active" in log, "the Python valve walked up to ACTIVE")
    ok("boot of the" not in log, "no failed boot (the first boots went through)")
    m = re.search(r"valve \(node 32\) booted in ([0-9.]+) ms", log)
    ok(m is not None and float(m.group(1)) < 2000, f"the Python valve's boot took {m.group(1) if m else '?'} ms (< 2 s)")
    try:
        st = json.load(open(prefix + ".status.json"))
        v = st["canopen"].get("valve", {})
        ok(st["state"] == "controlling" and v.get("state") == "active",
           f"pdrctl status at 13 s: {st['state']}, valve {v.get('state')}, spool set-point "
           f"{v.get('spool_set_point_percent')} % actual {v.get('spool_actual_percent')} %")
    except (OSError, ValueError, KeyError) as x:
        ok(False, f"pdrctl status: {x}")
    rows = list(csv.DictReader(open(prefix + ".trace.csv")))
    tail = [float(r["y"]) for r in rows if float(r["t_s"]) >= float(rows[-1]["t_s"]) - 3.0] if rows else []
    mean = sum(tail) / len(tail) if tail else float("nan")
    ok(abs(mean - 0.8) < 0.03, f"the Python axis at the reference: y over the last 3 s {mean:.4f} rad/s (r = 0.8)")
    slave_log = open(prefix + ".slave.log").read().strip()
    if position:
        # 4096 steps per turn at RATE_HZ, through the 20 ms filter: the rounding's noise on y is
        # q/sqrt(12) (1 - a)/Ts sqrt(2/(1 + a)), a = exp(-Ts/Tf) (control/speed_from_position.hpp).
        import math
        ts, tf = 1.0 / rate, 0.02
        a = math.exp(-ts / tf)
        sigma = 2 * math.pi / 4096 / math.sqrt(12) * (1 - a) / ts * math.sqrt(2 / (1 + a))
        sd = math.sqrt(sum((v - mean) ** 2 for v in tail) / len(tail)) if tail else float("nan")
        ok(sd < 2.0 * sigma, f"y's spread over the last 3 s {sd:.4f} rad/s (the rounding alone: {sigma:.4f})")
        m = re.search(r"wrapped (\d+) times", slave_log)
        ok(m is not None and int(m.group(1)) >= 1, f"the single-turn position wrapped {m.group(1) if m else '?'} times")
        ok("encoder frame id" not in log and re.search(r"encoder \d+ valid / 0 rejected", log) is not None,
           "no encoder frame rejected (none across the wraps), by pdrd's log")
        ok("speed from position" in log, "pdrd logged the speed from position and its lag")
        try:
            n = json.load(open(prefix + ".status.json"))["counters"]["encoder_rejected"]
            ok(n == 0, f"pdrctl status at 13 s: {n} encoder frames rejected")
        except (OSError, ValueError, KeyError, TypeError) as x:
            ok(False, f"pdrctl status counters: {x}")
    print(slave_log)
    sys.exit(1 if fails else 0)


frames = []  # (t, id, data bytes)
for line in open(prefix + ".candump.log"):
    m = re.match(r"\((\d+\.\d+)\) \S+ ([0-9A-F]+)#([0-9A-F]*)", line)
    if m:
        frames.append((float(m.group(1)), int(m.group(2), 16), bytes.fromhex(m.group(3))))
if not ok(len(frames) > 1000, f"candump saw {len(frames)} frames"):
    sys.exit(1)
text = lambda f: f"{f[1]:03X}#{f[2].hex().upper()}"
t_first = next(t for t, i, d in frames if i == 0x080)  # pdrd's first SYNC


def after(t0, pred):
    return next((f for f in frames if f[0] > t0 and pred(f)), None)


def cw(f):
    return f[2][0] | f[2][1] << 8


def spool(f):
    return int.from_bytes(f[2][2:4], "little", signed=True)


# 1. Cold boot: the boot scripts' frames in order (read-backs left out), as the hand-written boot
# script of docs/canopen.md lists them.
def script(node):
    req, out = 0x600 + node, []
    for f in frames:
        if f[1] == 0 and f[2] == bytes([0x82, node]) and out:
            break  # the next boot of this node
        if f[1] == 0 and f[2][1:2] == bytes([node]) or f[1] == req:
            t = text(f)
            if f[1] == req and f[2][0] == 0x40 and out and out[-1][4] == "2" and out[-1][6:12] == t[6:12]:
                continue  # the read-back of the write before
            out.append(t)
            if f[1] == 0 and f[2][0] == 0x01:
                break
    return out


enc_expected = ["000#8210", "610#4000100000000000", "610#4001600000000000", "610#2300180190010080",
                "610#2F001A0000000000", "610#23001A0120000460", "610#23001A0220013060", "610#2F001A0002000000",
                "610#2F00180201000000", "610#2300180190010000", "610#2B17100032000000", "000#0110"]
ok(script(0x10) == enc_expected, "encoder boot script on the bus in order: " + " ".join(script(0x10)))
valve = script(0x20)
ok(valve[:2] == ["000#8220", "620#4000100000000000"] and valve[-3:] == ["620#2B17100032000000", "620#2316100196000100", "000#0120"]
   and "620#2F42600001000000" in valve and "620#2300160210010063" in valve,
   f"valve boot script on the bus: reset, device type, …, device mode 1, RPDO1 :=  {{0x6040, 0x6300:01}}, heartbeats, start ({len(valve)} frames)")
words = []
for f in frames:
    if f[1] == 0x220 and len(f[2]) >= 4 and (not words or words[-1] != cw(f)):
        words.append(cw(f))
    if len(words) >= 3 and words[-1] == 7:
        break
ok(words[-3:] == [1, 3, 7], f"the valve walked up: control words {['0x%X' % w for w in words]}")
active = next((f for f in frames if f[1] == 0x1A0 and len(f[2]) >= 2 and (f[2][0] & 0xF) == 0xF), None)
if ok(active is not None, "the valve reported ACTIVE (0x1A0 status nibble 0xF)"):
    boot_s = active[0] - t_first
    ok(boot_s < 2.0, f"cold boot of both nodes to an ACTIVE valve in {boot_s * 1e3:.0f} ms of pdrd's first SYNC (< 2 s)")
    moving = after(active[0], lambda f: f[1] == 0x220 and cw(f) == 7 and spool(f) != 0)
    ok(moving is not None, "control started: spool set-points with the valve ACTIVE")

# 2. The valve's power cycle: a boot-up of node 32 after it was ACTIVE that no NMT reset from pdrd
# asked for (pdrd's own resets come a few ms before theirs).
def asked(t):
    return any(f[1] == 0 and f[2] == bytes([0x82, 0x20]) and t - 0.1 < f[0] <= t for f in frames)


power = [f for f in frames if f[1] == 0x720 and f[2] == b"\x00" and active and f[0] > active[0] and not asked(f[0])]
if ok(len(power) == 1, f"the valve's power cycle seen (a boot-up of node 32 nobody asked for: {len(power)})"):
    t_r = power[0][0]
    first = after(t_r, lambda f: f[1] == 0x220)
    ok(first is not None and cw(first) == 1 and spool(first) == 0 and first[0] - t_r <= cycle + 1e-3,
       f"safe command {(first[0] - t_r) * 1e3:.2f} ms after the boot-up (the next cycle: <= {cycle * 1e3 + 1:.1f} ms)")
    reboot = after(t_r, lambda f: f[1] == 0 and f[2] == bytes([0x82, 0x20]))
    ok(reboot is not None, "the valve booted again (NMT reset communication)")
    resumed = reboot and after(reboot[0], lambda f: f[1] == 0x220 and cw(f) == 7 and spool(f) != 0)
    ok(bool(resumed), "control resumed after the valve's new boot" +
       (f" ({(resumed[0] - t_r) * 1e3:.0f} ms after its boot-up)" if resumed else ""))

# 3. The encoder's heartbeat stopped: the longest gap between its heartbeats after the first boot.
hb = [f[0] for f in frames if f[1] == 0x710 and f[2] != b"\x00" and f[0] > (active[0] if active else 0)]
gaps = [(b - a, a) for a, b in zip(hb, hb[1:])]
if ok(gaps and max(gaps)[0] > 0.5, "the encoder's heartbeat stopped for a while"):
    t_last = max(gaps)[1]
    safe = after(t_last, lambda f: f[1] == 0x220 and cw(f) == 1)
    bound = 0.150 + cycle + 1e-3
    ok(safe is not None and safe[0] - t_last <= bound,
       f"safe command {(safe[0] - t_last) * 1e3:.1f} ms after its last heartbeat (<= 150 ms + one cycle = {bound * 1e3:.1f} ms)")
    reboot = after(t_last, lambda f: f[1] == 0 and f[2] == bytes([0x82, 0x10]))
    ok(reboot is not None, "the encoder booted again once heard")

# 4. EMCY.
log = open(prefix + ".pdrd.log", errors="replace").read()
ok(any(f[1] == 0x0A0 and f[2][:2] == bytes([0x10, 0x23]) for f in frames), "the valve's EMCY 0x2310 on the bus")
ok("CANopen EMCY from the valve (node 32): 0x2310 current, device output side" in log, "pdrd logged the EMCY by name")
try:
    st = json.load(open(prefix + ".status.json"))
    e = st["canopen"]["nodes"][1].get("last_emcy", {})
    ok(e.get("code") == 0x2310, f"pdrctl status shows the valve's last EMCY: {e.get('code')} {e.get('text')}")
    ok(st["canopen"]["nodes"][0]["boots"] >= 2 and st["canopen"]["nodes"][1]["boots"] >= 2,
       f"pdrctl status counts the boots: encoder {st['canopen']['nodes'][0]['boots']}, valve {st['canopen']['nodes'][1]['boots']}")
except (OSError, ValueError, KeyError, IndexError) as x:
    ok(False, f"pdrctl status: {x}")

# 5. pdrd killed: its last heartbeat, then the valve's EMCY 0x8130 and fault reaction.
# The valve's clock is pdr-plant's: after the last SYNC it runs on by itself (a sync period behind
# the wall clock at most) and checks the consumer time once per plant step: the reaction comes within
# 150 ms + one step + that period, plus the plant's nap and the frame handling (2 ms).
t_m = max(f[0] for f in frames if f[1] == 0x701)
emcy = after(t_m, lambda f: f[1] == 0x0A0 and f[2][:2] == bytes([0x30, 0x81]))
bound = 0.150 + 2 * cycle + 2e-3
if ok(emcy is not None, "the valve's EMCY 0x8130 after pdrd's last heartbeat"):
    ok(emcy[0] - t_m <= bound, f"the valve noticed pdrd's death {(emcy[0] - t_m) * 1e3:.1f} ms after its last heartbeat (<= {bound * 1e3:.1f} ms)")
rows = list(csv.DictReader(open(prefix + ".plant.csv")))
last = rows[-1] if rows else {}
ok(rows and float(last["spool_percent"]) == 0.0,
   f"the plant's spool at the hold set-point (0 %, FAULT_HOLD; the fail-safe position of DISABLED is 3 %) after "
   f"the reaction: {last.get('spool_percent')} %")
print(f"canopen e2e: {fails} check(s) failed")
sys.exit(1 if fails else 0)
