"""A ROS 2 subscriber of rmw_zenoh's wire format in its own process, written without alphanav's ROS code.

``python -m tests.integration.ros2_listener --listen ENDPOINT [--domain 0]``: a Zenoh peer listening on ENDPOINT
that subscribes to every data key of the domain (``<domain>/**``) and to the liveliness tokens
(``@ros2_lv/<domain>/**``), decodes every sample with rosbags' CDR deserializer (the type named by the key) and
its attachment with zenoh-ext's deserializer, and prints JSON lines: ``{"event": "ready"}`` once subscribed,
then, after the line ``expect N T`` on stdin, ``{"event": "summary", ...}`` once N samples arrived and T
tokens were undeclared (or after ``--timeout-s``).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from typing import Any

import numpy as np
import zenoh
import zenoh.ext
from rosbags.typesys import Stores, get_typestore


def flatten(msg: Any, prefix: str = "") -> dict[str, Any]:
    """A rosbags message as ``{"pose.pose.position.x": 1.0, ...}`` (arrays as lists)."""
    out: dict[str, Any] = {}
    fields = getattr(msg, "__dataclass_fields__", None)
    if fields is None:
        if isinstance(msg, np.ndarray):
            out[prefix] = msg.tolist()
        elif isinstance(msg, list):
            for i, item in enumerate(msg):
                out.update(flatten(item, f"{prefix}[{i}]"))
        else:
            out[prefix] = msg
        return out
    for name in fields:
        if name == "__msgtype__":
            continue
        out.update(flatten(getattr(msg, name), f"{prefix}.{name}" if prefix else name))
    return out


def ros_type(dds_name: str) -> str:
    """``nav_msgs::msg::dds_::Odometry_`` -> ``nav_msgs/msg/Odometry``."""
    pkg, kind, _dds, name = dds_name.split("::")
    return f"{pkg}/{kind}/{name.rstrip('_')}"


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--listen", required=True)
    parser.add_argument("--domain", type=int, default=0)
    parser.add_argument("--timeout-s", type=float, default=30.0)
    args = parser.parse_args()
    store = get_typestore(Stores.ROS2_JAZZY)
    conf = zenoh.Config()
    conf.insert_json5("listen/endpoints", json.dumps([args.listen]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    lock = threading.Lock()
    samples: list[dict[str, Any]] = []
    tokens: dict[str, list[str]] = {}  # key -> "put" / "delete" events in order
    errors: list[str] = []

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            parts = key.split("/")
            msgtype = ros_type(parts[-2])
            msg = store.deserialize_cdr(sample.payload.to_bytes(), msgtype)
            att = sample.attachment
            if att is None:
                raise ValueError("no attachment")
            seq, ts, gid = zenoh.ext.z_deserialize(tuple[zenoh.ext.Int64, zenoh.ext.Int64, bytes], att)
            record = {
                "key": key,
                "type": msgtype,
                "seq": int(seq),
                "source_timestamp_ns": int(ts),
                "gid": bytes(gid).hex(),
                "payload_header": sample.payload.to_bytes()[:4].hex(),
                "fields": flatten(msg),
            }
        except Exception as exc:  # reported to the test, which fails on any
            with lock:
                errors.append(f"{key}: {type(exc).__name__}: {exc}")
            return
        with lock:
            samples.append(record)

    def on_token(sample: zenoh.Sample) -> None:
        with lock:
            kind = "put" if sample.kind == zenoh.SampleKind.PUT else "delete"
            tokens.setdefault(str(sample.key_expr), []).append(kind)

    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(f"{args.domain}/**", on_sample)
        live = session.liveliness().declare_subscriber(f"@ros2_lv/{args.domain}/**", on_token, history=True)
        print(json.dumps({"event": "ready"}), flush=True)
        expect = None
        for line in sys.stdin:
            if line.startswith("expect "):
                expect, gone = (int(v) for v in line.split()[1:3])
                break
        deadline = time.monotonic() + args.timeout_s
        while expect is not None and time.monotonic() < deadline:
            with lock:
                deleted = sum(events[-1:] == ["delete"] for events in tokens.values())
                if len(samples) + len(errors) >= expect and deleted >= gone:
                    break
            time.sleep(0.01)
        with lock:
            summary = {"event": "summary", "samples": samples, "tokens": tokens, "errors": errors}
        print(json.dumps(summary), flush=True)
        sub.undeclare()
        live.undeclare()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
