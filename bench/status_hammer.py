#!/usr/bin/env python3
"""The "50 clients hammering status" of bench/control_load.sh: N connections to pdrd's control
socket held open, each sending {"cmd":"status"} again as soon as its reply has arrived (a closed
loop per connection, as fast as pdrd answers). A connection that pdrd closes (busy, a timeout) is
opened again. At SIGTERM it writes its counts to OUT as JSON and prints the replies per second.

    status_hammer.py SOCKET N OUT
"""
import json
import selectors
import signal
import socket
import sys
import time

REQUEST = b'{"cmd":"status"}\n'


def main(argv):
    if len(argv) != 4:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    path, n, out = argv[1], int(argv[2]), argv[3]
    sel = selectors.DefaultSelector()
    counts = {"connections": n, "replies": 0, "busy": 0, "errors": 0, "reconnects": 0}
    stop = False

    def on_term(*_):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_term)

    def connect():
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.connect(path)
        s.setblocking(False)
        s.send(REQUEST)
        sel.register(s, selectors.EVENT_READ, bytearray())

    for _ in range(n):
        connect()
    t0 = time.monotonic()
    while not stop:
        for key, _ in sel.select(0.2):
            s, buf = key.fileobj, key.data
            try:
                chunk = s.recv(1 << 16)
            except BlockingIOError:
                continue
            except OSError:
                chunk = b""
            if not chunk:
                sel.unregister(s)
                s.close()
                counts["reconnects"] += 1
                connect()
                continue
            buf += chunk
            while b"\n" in buf:
                line, _, rest = bytes(buf).partition(b"\n")
                buf[:] = rest
                if b'"ok":true' in line:
                    counts["replies"] += 1
                elif b'"busy"' in line:
                    counts["busy"] += 1
                else:
                    counts["errors"] += 1
                try:
                    s.send(REQUEST)
                except OSError:
                    pass  # closed by pdrd: the empty read reconnects
    counts["elapsed_s"] = time.monotonic() - t0
    with open(out, "w") as f:
        json.dump(counts, f)
    print(f"loaded  status hammer: {counts['replies'] / counts['elapsed_s']:.0f} replies/s over {n} connections; "
          f"{counts['busy']} busy, {counts['errors']} other errors, {counts['reconnects']} reconnects")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
