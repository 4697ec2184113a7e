#!/usr/bin/env python3
"""The cell PLC of tools/e2e/plc.sh: one process sending a set-point PDO on a fixed grid.

    plc_sender.py IFACE CAN_ID PERIOD_MS STEP...

STEP is hold:SECONDS:DATA (DATA, hex as cansend writes it, every PERIOD_MS for SECONDS) or
once:DATA (one frame right after the previous grid slot's, outside the grid: a bad frame between
two good ones). After the last step the PLC falls silent and the program exits.

The frames keep to the grid t0 + k * PERIOD_MS of CLOCK_MONOTONIC whatever a send costs, and a
late wake-up sends the frame at once and skips the slots it missed (never a burst): a `cansend`
per frame (fork, exec, dynamic linking) costs tens of ms of guest time in the qemu guest, more on
a loaded host, which stretched the schedule and could leave a gap longer than pdrd's set-point
timeout. Prints what it sent, and how late it was at worst, on stdout.
"""
import socket
import struct
import sys
import time


def frame(can_id: int, data_hex: str) -> bytes:
    data = bytes.fromhex(data_hex)
    if len(data) > 8:
        raise ValueError(f"{data_hex}: more than 8 bytes")
    return struct.pack("=IB3x8s", can_id, len(data), data.ljust(8, b"\0"))


def parse_steps(args, period_s):
    steps = []
    for a in args:
        kind, _, rest = a.partition(":")
        if kind == "hold":
            seconds, _, data = rest.partition(":")
            steps.append(("hold", round(float(seconds) / period_s), data))
        elif kind == "once":
            steps.append(("once", 1, rest))
        else:
            raise ValueError(f"step {a}: expected hold:SECONDS:DATA or once:DATA")
    return steps


def main(argv):
    if len(argv) < 5:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    iface, can_id, period_s = argv[1], int(argv[2], 0), float(argv[3]) / 1000.0
    try:
        steps = [(kind, n, frame(can_id, data)) for kind, n, data in parse_steps(argv[4:], period_s)]
    except ValueError as e:
        print(f"plc_sender: {e}", file=sys.stderr)
        return 2
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.bind((iface,))
    except OSError as e:
        print(f"plc_sender: CAN_RAW socket on {iface}: {e.strerror}", file=sys.stderr)
        return 1
    t0 = time.monotonic()
    slot = 0  # the next grid slot
    sent = skipped = 0
    worst_late = 0.0
    for kind, n, f in steps:
        if kind == "once":
            s.send(f)
            sent += 1
            continue
        end = slot + n  # the hold's slots: its duration is the grid's, late or not
        while slot < end:
            due = t0 + slot * period_s
            now = time.monotonic()
            if now < due:
                time.sleep(due - now)
            else:
                late = now - due
                worst_late = max(worst_late, late)
                missed = min(int(late / period_s), end - 1 - slot)
                skipped += missed
                slot += missed
            s.send(f)
            sent += 1
            slot += 1
    print(f"plc_sender: {sent} frames on {iface} id {can_id:#x} over {time.monotonic() - t0:.3f} s, "
          f"{skipped} grid slots skipped, worst lateness {worst_late * 1000:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
