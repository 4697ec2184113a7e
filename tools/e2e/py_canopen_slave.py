#!/usr/bin/python3
"""An independent CANopen slave pair for pdrd's interop test: a CiA 406 encoder (node 0x10) and a
CiA 408 valve (node 0x20) on one bus, with the axis between them, written from CiA 301/406/408 in
Python on Debian's python3-can. It shares no code or table with pdr (not its codecs, not its
emulator): frames are parsed here byte by byte.

What it does, per node: boot-up at start and after NMT reset node / reset communication (which
restore the defaults); NMT start/stop/pre-operational; an expedited SDO server (upload and download
of 1, 2 or 4 bytes, aborts for a missing object 0x06020000, a missing sub-index 0x06090011, a
read-only object 0x06010002, a size mismatch 0x06070010, a mapping written while its PDO is valid
0x06010000); a heartbeat producer (0x1017); TPDOs of transmission type 1..240 on SYNC and RPDOs,
both as the master mapped them and only while OPERATIONAL. The valve follows CiA 408's control word
(D, H, M; ACTIVE only from HOLD; the spool follows 0x6300:01 only in ACTIVE with device mode 1).
The axis: y(k+1) = a y(k) + K (1 - a) u(k - d), a = exp(-Ts/T), d = round(L/Ts), one step per SYNC,
u = spool % / 100 * 10 (valve units); the encoder reports the angle in steps and the speed in
steps/s at 4096 steps per revolution.

With TURNS the encoder is one without a speed object (as many CiA 406 encoders are): no 0x6030, a
total measuring range 0x6002 of 4096 * TURNS steps, and its position 0x6004 counts 0..range-1 and
wraps there (TURNS 1: a single-turn encoder, wrapping once per revolution).

   py_canopen_slave.py IFACE RATE_HZ DURATION_S [TURNS]
Prints one summary line at the end."""
import math
import struct
import sys
import time

import can

iface, rate, duration = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
turns = int(sys.argv[4]) if len(sys.argv) > 4 else 0
K, T, L = 0.3103, 0.8681, 0.8342
RES = 4096
ts = 1.0 / rate
bus = can.interface.Bus(channel=iface, interface="socketcan")


def send(cob, data):
    bus.send(can.Message(arbitration_id=cob, data=bytes(data), is_extended_id=False))


class Node:
    def __init__(self, node_id, device_type, objects, rpdo, tpdo):
        self.id = node_id
        # (index, sub) -> [value, size, writable, mappable]; communication objects first.
        base = {(0x1000, 0): [device_type, 4, False, False], (0x1001, 0): [0, 1, False, False],
                (0x1016, 1): [0, 4, True, False], (0x1017, 0): [0, 2, True, False],
                (0x1018, 1): [0x5059, 4, False, False]}
        for n in range(4):
            base[(0x1400 + n, 1)] = [0x80000000 | (0x200 + 0x100 * n + node_id), 4, True, False]
            base[(0x1400 + n, 2)] = [255, 1, True, False]
            base[(0x1800 + n, 1)] = [0x80000000 | (0x180 + 0x100 * n + node_id), 4, True, False]
            base[(0x1800 + n, 2)] = [254, 1, True, False]
            for m in (0x1600 + n, 0x1A00 + n):
                base[(m, 0)] = [0, 1, True, False]
                for s in range(1, 9):
                    base[(m, s)] = [0, 4, True, False]
        base.update(objects)
        for (i, s), v in rpdo.items():
            base[(i, s)][0] = v
        for (i, s), v in tpdo.items():
            base[(i, s)][0] = v
        self.defaults = {k: list(v) for k, v in base.items()}
        self.od = {k: list(v) for k, v in base.items()}
        self.state = 0x7F
        self.syncs = [0] * 4
        self.next_hb = 0.0

    def get(self, i, s=0):
        return self.od[(i, s)][0]

    def boot(self, communication_only):
        for k, v in self.defaults.items():
            if not communication_only or 0x1000 <= k[0] <= 0x1FFF:
                self.od[k] = list(v)
        self.state = 0x7F
        send(0x700 + self.id, [0x00])
        self.next_hb = time.monotonic()

    def nmt(self, cs):
        if cs == 0x01:
            self.state = 0x05
        elif cs == 0x02:
            self.state = 0x04
        elif cs == 0x80:
            self.state = 0x7F
        elif cs in (0x81, 0x82):
            self.boot(cs == 0x82)

    def sdo(self, d):
        cs, index, sub = d[0], d[1] | d[2] << 8, d[3]
        reply = lambda b0, payload=b"\0\0\0\0": send(0x580 + self.id, bytes([b0, d[1], d[2], d[3]]) + payload)
        abort = lambda code: reply(0x80, struct.pack("<I", code))
        if (index, sub) not in self.od:
            return abort(0x06090011 if any(k[0] == index for k in self.od) else 0x06020000)
        entry = self.od[(index, sub)]
        ccs = cs >> 5
        if ccs == 2:  # upload
            n = entry[1]
            return reply(0x43 | (4 - n) << 2, struct.pack("<I", entry[0]))
        if ccs != 1 or not cs & 0x02:
            return abort(0x05040001)  # only expedited transfers
        n = 4 - (cs >> 2 & 3) if cs & 0x01 else entry[1]
        value = int.from_bytes(d[4:4 + n], "little")
        if not entry[2]:
            return abort(0x06010002)
        if n != entry[1]:
            return abort(0x06070010)
        if 0x1600 <= index <= 0x1603 or 0x1A00 <= index <= 0x1A03:
            comm = index - 0x200
            if not self.get(comm, 1) & 0x80000000 or (sub != 0 and self.get(index, 0) != 0):
                return abort(0x06010000)
        entry[0] = value
        reply(0x60)

    def mapped(self, m):
        return [self.get(m, s) for s in range(1, self.get(m, 0) + 1)]

    def on_sync(self):
        if self.state != 0x05:
            return
        for n in range(4):
            cob, ttype = self.get(0x1800 + n, 1), self.get(0x1800 + n, 2)
            if cob & 0x80000000 or not 1 <= ttype <= 240:
                continue
            self.syncs[n] += 1
            if self.syncs[n] < ttype:
                continue
            self.syncs[n] = 0
            data = b""
            for e in self.mapped(0x1A00 + n):
                i, s, bits = e >> 16, e >> 8 & 0xFF, e & 0xFF
                data += (self.od[(i, s)][0] if (i, s) in self.od else 0).to_bytes(bits // 8, "little", signed=False)
            send(cob & 0x7FF, data[:8])

    def on_rpdo(self, cob, d):
        """True when the frame was one of this node's valid RPDOs (and it was applied)."""
        if self.state != 0x05:
            return False
        for n in range(4):
            c = self.get(0x1400 + n, 1)
            if c & 0x80000000 or c & 0x7FF != cob:
                continue
            entries = self.mapped(0x1600 + n)
            if len(d) < sum(e & 0xFF for e in entries) // 8:
                send(0x80 + self.id, [0x10, 0x82, 0x11, 0, 0, 0, 0, 0])  # EMCY 0x8210: too short
                return False
            at = 0
            for e in entries:
                i, s, size = e >> 16, e >> 8 & 0xFF, (e & 0xFF) // 8
                if (i, s) in self.od:
                    self.od[(i, s)][0] = int.from_bytes(d[at:at + size], "little")
                at += size
            return True
        return False

    def heartbeat(self, now):
        period = self.get(0x1017)
        if period and now >= self.next_hb:
            send(0x700 + self.id, [self.state])
            self.next_hb = now + period / 1000.0


def s16(v):
    return v - 0x10000 if v & 0x8000 else v


encoder_objects = {(0x6001, 0): [RES, 4, False, False], (0x6004, 0): [0, 4, False, True]}
if turns:
    encoder_objects[(0x6002, 0)] = [RES * turns, 4, False, False]
else:
    encoder_objects[(0x6030, 1)] = [0, 4, False, True]
position_range = RES * turns if turns else 1 << 32
encoder = Node(0x10, 0x00020196, encoder_objects,
               {}, {(0x1800, 1): 0x190, (0x1A00, 0): 1, (0x1A00, 1): 0x60040020})
valve = Node(0x20, 0x00000198,
             {(0x6040, 0): [0, 2, True, True], (0x6041, 0): [0x8, 2, False, True],
              (0x6042, 0): [0, 1, True, False], (0x6300, 1): [0, 2, True, True],
              (0x6301, 1): [0, 2, False, True], (0x6311, 1): [16384, 2, False, False],
              (0x6320, 1): [16384, 2, True, False], (0x6321, 1): [0xC000, 2, True, False]},
             {(0x1400, 1): 0x220, (0x1600, 0): 1, (0x1600, 1): 0x60400010},
             {(0x1800, 1): 0x1A0, (0x1A00, 0): 1, (0x1A00, 1): 0x60410010})
status = 0x8  # the valve's state nibble: INIT
a = math.exp(-ts / T)
delay = [0.0] * max(1, round(L / ts))
y = angle = 0.0
steps = boots = wraps = 0
last_position = 0

encoder.boot(False)
valve.boot(False)
print("py_canopen_slave: ready: nodes 0x10 and 0x20 pre-operational", flush=True)
end = time.monotonic() + duration
while time.monotonic() < end:
    msg = bus.recv(timeout=0.005)
    now = time.monotonic()
    encoder.heartbeat(now)
    valve.heartbeat(now)
    if msg is None or msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
        continue
    cob, d = msg.arbitration_id, bytes(msg.data)
    if cob == 0x000 and len(d) == 2:
        for node in (encoder, valve):
            if d[1] in (0, node.id):
                node.nmt(d[0])
                if d[0] in (0x81, 0x82):
                    boots += 1
                    if node is valve:
                        status = 0x8
    elif cob in (0x610, 0x620) and len(d) == 8:
        (encoder if cob == 0x610 else valve).sdo(d)
    elif cob == 0x080 and len(d) == 0:
        # One plant step per SYNC; the valve's spool from its state machine.
        sp = 100.0 * s16(valve.get(0x6300, 1)) / 16384.0 if status == 0xF and valve.get(0x6042) == 1 else 0.0
        delay.append(sp / 100.0 * 10.0)
        u = delay.pop(0)
        y = a * y + K * (1 - a) * u
        angle += y * ts
        steps += 1
        position = int(round(angle * RES / (2 * math.pi))) % position_range
        if abs(position - last_position) > position_range // 2:
            wraps += 1
        last_position = position
        encoder.od[(0x6004, 0)][0] = position
        if not turns:
            encoder.od[(0x6030, 1)][0] = int(round(y * RES / (2 * math.pi))) & 0xFFFFFFFF
        valve.od[(0x6041, 0)][0] = status
        valve.od[(0x6301, 1)][0] = int(round(sp / 100.0 * 16384)) & 0xFFFF
        encoder.on_sync()
        valve.on_sync()
    elif valve.on_rpdo(cob, d):
        cw = valve.get(0x6040)
        if not cw & 1:
            status = 0x8
        elif not cw & 2:
            status = 0x9
        elif not cw & 4:
            status = 0xB
        else:
            status = 0xF if status in (0xB, 0xF) else 0xB
print(f"py_canopen_slave: {steps} SYNCs, {boots} NMT resets, final speed {y:.4f} rad/s, valve state 0x{status:X}, "
      f"encoder NMT 0x{encoder.state:02X}, valve NMT 0x{valve.state:02X}, "
      f"encoder position wrapped {wraps} times at {position_range} steps")
