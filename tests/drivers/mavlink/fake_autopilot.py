"""A fake autopilot in its own process: pymavlink on a real UDP socket, answering TIMESYNC on a clock of its own.

``python -m tests.drivers.mavlink.fake_autopilot --port PORT --clock-offset-s OFFSET``: listens on
``udpin:127.0.0.1:PORT``, answers every TIMESYNC request (``tc1 == 0``) with ``tc1`` = its boot clock in ns,
which is this host's ``time.monotonic()`` minus OFFSET (an autopilot that booted OFFSET s after the host's clock
started), ``ts1`` mirrored, and prints every ODOMETRY it receives as a JSON line (``{"event": "odometry", ...}``,
all fields). Prints ``{"event": "ready"}`` first; exits at the end of stdin (or after ``--timeout-s``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time

os.environ["MAVLINK20"] = "1"  # before pymavlink: MAVLink 2 (ODOMETRY's extension fields)

from pymavlink import mavutil


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--clock-offset-s", type=float, default=0.0)
    parser.add_argument("--timeout-s", type=float, default=60.0, help="exit after this long whatever happens")
    args = parser.parse_args()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{args.port}", dialect="common", source_system=1)
    offset_ns = round(args.clock_offset_s * 1e9)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    print(json.dumps({"event": "ready"}), flush=True)
    answered = 0
    deadline = time.monotonic() + args.timeout_s
    while not stop.is_set() and time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.05)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "TIMESYNC" and msg.tc1 == 0:
            conn.mav.timesync_send(time.monotonic_ns() - offset_ns, msg.ts1)
            answered += 1
        elif kind == "ODOMETRY":
            fields = msg.to_dict()
            fields.pop("mavpackettype", None)
            print(json.dumps({"event": "odometry", "answered": answered, **fields}), flush=True)
    conn.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
