"""DroneCAN decode throughput of the driver, against the ``dronecan`` library's own decode of the same frames.

``python -m alphanav.tools.bench.dronecan_decode [--frames N] [--repeats R]`` prints JSON. The stream is a drone's
bus: every epoch a ``uavcan.equipment.ahrs.RawIMU`` (7 frames) and an ``alphanav.ins.AngularAccelerationTriad``
(4 frames), every 40th epoch a ``uavcan.equipment.gnss.Fix2`` (10 frames), every 400th a NodeStatus, from two
nodes, values from a seeded generator, serialized and framed by the library (``Transfer.to_frames``). Measured,
each as the median over the repeats (taking turns, after one warm-up run each), in frames per second on one core:

``decoder_frames_per_s``
    :meth:`drivers.dronecan.DroneCanDecoder.feed` on every frame: identifier and tail-byte checks, reassembly,
    CRC, transfer ids, the library's payload decode, the value checks, time, and the samples built.
``library_frames_per_s``
    The library's receive path on the same frames (``dronecan.transport.Frame`` objects made beforehand):
    ``TransferManager.receive_frame`` and, for each complete transfer, ``Transfer.from_frames`` (tail-byte
    checks, CRC, the payload decoded), with no value checks and no samples.

``ratio`` is ``decoder / library``. Both spend most of their time in the library's bit-string payload decoder.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

import can
import numpy as np

from alphanav.drivers.dronecan import DroneCanConfig, DroneCanDecoder, load_types
from alphanav.estimator.samples import Sample

BATCH = 64


def make_messages(n_frames: int, *, seed: int = 0) -> list[tuple[Any, int, int]]:
    """``(message, node id, transfer id)`` of the stream, until it holds at least ``n_frames`` frames."""
    load_types()
    import dronecan

    rng = np.random.default_rng(seed)
    eq = dronecan.uavcan.equipment
    triad_type = dronecan.TYPENAMES["alphanav.ins.AngularAccelerationTriad"]
    tids: dict[tuple[int, str], int] = {}
    out: list[tuple[Any, int, int]] = []
    frames = 0

    def add(msg: Any, node: int, n: int) -> None:
        nonlocal frames
        key = (node, str(msg._type))
        tid = tids.get(key, 0)
        tids[key] = tid + 1
        out.append((msg, node, tid % 32))
        frames += n

    epoch = 0
    while frames < n_frames:
        usec = 1_000_000 + 2500 * epoch
        if epoch % 400 == 0:
            add(dronecan.uavcan.protocol.NodeStatus(uptime_sec=epoch // 400), 20, 1)
        imu = eq.ahrs.RawIMU(
            integration_interval=0.0025,
            rate_gyro_latest=[float(v) for v in rng.normal(0, 1, 3)],
            rate_gyro_integral=[float(v) for v in rng.normal(0, 0.0025, 3)],
            accelerometer_latest=[float(v) for v in rng.normal(0, 9.8, 3)],
            accelerometer_integral=[float(v) for v in rng.normal(0, 0.025, 3)],
        )
        imu.timestamp.usec = usec
        add(imu, 20, 7)
        tri = triad_type(version=1, angular_acceleration=[float(v) for v in rng.normal(0, 5, 3)])
        tri.timestamp.usec = usec
        add(tri, 20, 4)
        if epoch % 40 == 0:
            fix = eq.gnss.Fix2(
                latitude_deg_1e8=int(rng.integers(-9_000_000_000, 9_000_000_000)),
                longitude_deg_1e8=int(rng.integers(-18_000_000_000, 18_000_000_000)),
                height_ellipsoid_mm=int(rng.integers(-100_000, 10_000_000)),
                ned_velocity=[float(v) for v in rng.normal(0, 10, 3)],
                status=3,
                sats_used=12,
                covariance=[float(v) for v in rng.uniform(0.1, 4, 6)],
            )
            fix.timestamp.usec = usec
            add(fix, 30, 10)
        epoch += 1
    return out


def make_frames(n_frames: int, *, seed: int = 0) -> tuple[list[can.Message], list[Any]]:
    """The stream's frames as python-can messages and as the library's ``Frame`` objects (same bytes)."""
    import dronecan

    msgs: list[can.Message] = []
    lib: list[Any] = []
    for msg, node, tid in make_messages(n_frames, seed=seed):
        transfer = dronecan.transport.Transfer(transfer_id=tid, source_node_id=node, payload=msg, transfer_priority=16)
        for f in transfer.to_frames():
            msgs.append(can.Message(arbitration_id=f.message_id, data=bytes(f.bytes), is_extended_id=True))
            lib.append(dronecan.transport.Frame(f.message_id, bytes(f.bytes)))
    return msgs, lib


def _median_rates(runs: dict[str, Callable[[], None]], n_frames: int, repeats: int) -> dict[str, float]:
    for run in runs.values():
        run()
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            t0 = time.perf_counter()
            run()
            rates[name].append(n_frames / (time.perf_counter() - t0))
    return {name: statistics.median(r) for name, r in rates.items()}


def bench_dronecan_decode(*, n_frames: int, repeats: int) -> dict[str, Any]:
    """Frames per second of the driver and of the library's receive path, medians over ``repeats``."""
    import dronecan

    msgs, lib_frames = make_frames(n_frames)
    n = len(msgs)
    decoders: list[DroneCanDecoder] = []
    produced: list[int] = []
    transfers: list[int] = []
    batches = [msgs[i : i + BATCH] for i in range(0, n, BATCH)]
    cfg = DroneCanConfig(source="bench", time_policy="host")

    def driver() -> None:
        decoder = DroneCanDecoder(cfg)
        decoders.append(decoder)
        feed = decoder.feed
        n_samples = 0
        t = 0.0
        for batch in batches:
            out: list[Sample] = []
            for msg in batch:
                t += 1e-4
                feed(msg, t, out)
            n_samples += len(out)
        produced.append(n_samples)

    def library() -> None:
        manager = dronecan.transport.TransferManager()
        receive = manager.receive_frame
        done = 0
        for frame in lib_frames:
            frames = receive(frame)
            if frames is not None:
                dronecan.transport.Transfer().from_frames(frames)
                done += 1
        transfers.append(done)

    rates = _median_rates({"driver": driver, "library": library}, n, repeats)
    last = decoders[-1]
    return {
        "n_frames": n,
        "repeats": repeats,
        "decoder_frames_per_s": round(rates["driver"]),
        "library_frames_per_s": round(rates["library"]),
        "ratio": round(rates["driver"] / rates["library"], 3),
        "samples": produced[-1],
        "transfers": last.transfers,
        "library_transfers": transfers[-1],
        "rejections": last.rejections.snapshot(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.bench.dronecan_decode", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--frames", type=int, default=20_000, help="frames per run (20000)")
    parser.add_argument("--repeats", type=int, default=5, help="runs; the median is reported (5)")
    args = parser.parse_args(argv)
    print(json.dumps(bench_dronecan_decode(n_frames=args.frames, repeats=args.repeats), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
