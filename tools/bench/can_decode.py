"""CAN decode + validation throughput of the driver, against plain cantools decoding of the same frames.

``python -m alphanav.tools.bench.can_decode [--frames N] [--repeats R]`` prints JSON. The stream is alphanav's reference
sensor at 1 kHz: the six IMU frames of every epoch and the five GPS frames of every 100th, values drawn from a
seeded generator and encoded through the shipped DBC. Measured, each as the median over the repeats (taking turns, after
one warm-up run each), in frames per second on one core:

``decoder_frames_per_s``
    :meth:`drivers.can.CanDecoder.feed` on every frame: the frame checks, the precompiled extraction with the
    declared ranges, epoch assembly by counter, sequence and time checks, units, and the samples built; the
    samples are handed on every ``BATCH`` frames, as a reader thread's ``poll`` hands them to the estimator.
``cantools_frames_per_s``
    ``db.decode_message(frame_id, data)`` on every frame: cantools' own per-frame decoding into a dict of all
    signals, with no validation, no pairing and no samples.
``extract_frames_per_s``
    Only the driver's identifier lookup, length check and precompiled extraction (the part that replaces
    cantools' decoding on the hot path).

``ratio`` is ``decoder / cantools``; ``extract_ratio`` is ``extract / cantools``.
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

from alphanav.drivers.can import CanConfig, CanDecoder, load_dbc
from alphanav.drivers.can.config import DEFAULT_DBC
from alphanav.estimator.samples import Sample

_IMU = (
    ("ANG_ACCEL_XY", {"AngAccelX": 50.0, "AngAccelY": 50.0}),
    ("ANG_ACCEL_Z", {"AngAccelZ": 50.0}),
    ("ACCEL_XY", {"SpecForceX": 20.0, "SpecForceY": 20.0}),
    ("ACCEL_Z", {"SpecForceZ": 20.0}),
    ("GYRO_XY", {"AngRateX": 3.0, "AngRateY": 3.0}),
    ("GYRO_Z", {"AngRateZ": 3.0}),
)


def make_frames(n_frames: int, *, seed: int = 0) -> list[can.Message]:
    """``n_frames`` frames of the 1 kHz reference stream (IMU every epoch, GPS every 100th), random values."""
    db = load_dbc(DEFAULT_DBC)
    rng = np.random.default_rng(seed)
    frames: list[can.Message] = []
    epoch = 0
    while len(frames) < n_frames:
        counter, t_us = epoch % 256, (1000 * epoch) % 2**32
        batch: list[tuple[str, dict[str, float]]] = []
        for name, spans in _IMU:
            values: dict[str, float] = {s: float(rng.uniform(-v, v)) for s, v in spans.items()}
            values.update({"Counter": counter, "Status": 0} if name.endswith("XY") else {"Counter": counter})
            if name.endswith("_Z"):
                values["TimeStamp"] = t_us
            batch.append((name, values))
        if epoch % 100 == 0:
            c = (epoch // 100) % 256
            batch += [
                ("GPS_TIME", {"Counter": c, "TimeStamp": t_us, "FixType": 3, "NumSats": 12}),
                ("GPS_LAT", {"Counter": c, "Latitude": float(rng.uniform(-80, 80)), "HorizAcc": 1.5}),
                ("GPS_LON", {"Counter": c, "Longitude": float(rng.uniform(-179, 179)), "VertAcc": 3.0}),
                ("GPS_ALT", {"Counter": c, "Height": float(rng.uniform(0, 3000)), "SpeedAcc": 0.2}),
                ("GPS_VEL", {"Counter": c, "VelN": 5.0, "VelE": -1.0, "VelD": 0.5, "VelValid": 1}),
            ]
        for name, values in batch:
            m = db.get_message_by_name(name)
            frames.append(can.Message(arbitration_id=m.frame_id, is_extended_id=False, data=m.encode(values)))
        epoch += 1
    return frames[:n_frames]


#: Frames per hand-over of samples (a poll's batch); keeping all samples of a run alive would measure the
#: garbage collector walking them instead.
BATCH = 100


def _median_rates(runs: dict[str, Callable[[], None]], n_frames: int, repeats: int) -> dict[str, float]:
    """Median frames/s of each run after one warm-up run each; the runs take turns, so that a change of the
    machine's load hits all of them alike."""
    for run in runs.values():
        run()
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            t0 = time.perf_counter()
            run()
            rates[name].append(n_frames / (time.perf_counter() - t0))
    return {name: statistics.median(r) for name, r in rates.items()}


def bench_can_decode(*, n_frames: int, repeats: int) -> dict[str, Any]:
    """Frames per second of the driver's decode + validation and of plain cantools, medians over ``repeats``.

    Returns
    -------
    dict
        ``decoder_frames_per_s``, ``cantools_frames_per_s``, ``extract_frames_per_s``, ``ratio``,
        ``extract_ratio``, and what one run produced (``samples``, ``rejections``, which must be empty).
    """
    frames = make_frames(n_frames)
    db = load_dbc(DEFAULT_DBC)
    decoders: list[CanDecoder] = []
    produced: list[int] = []
    batches = [frames[i : i + BATCH] for i in range(0, len(frames), BATCH)]

    def driver() -> None:
        decoder = CanDecoder(CanConfig(source="bench"), database=db)  # a fresh state per run
        decoders.append(decoder)
        feed = decoder.feed
        n_samples = 0
        for batch in batches:
            out: list[Sample] = []
            for msg in batch:
                feed(msg, 0.0, out)
            n_samples += len(out)
        produced.append(n_samples)

    def plain_cantools() -> None:
        decode = db.decode_message
        for msg in frames:
            decode(msg.arbitration_id, msg.data)  # type: ignore[arg-type]  # cantools takes a bytearray too

    codecs = CanDecoder(CanConfig(source="bench"), database=db).binding.codecs.values()
    by_id = {c.frame_id: c for c in codecs}  # the decoder's own compiled extraction, by identifier

    def extract_only() -> None:
        get = by_id.get
        for msg in frames:
            codec = get(msg.arbitration_id)
            if codec is not None and len(msg.data) == codec.length:
                codec.extract(msg.data)

    rates = _median_rates({"driver": driver, "cantools": plain_cantools, "extract": extract_only}, n_frames, repeats)
    decoder_rate, cantools_rate, extract_rate = rates["driver"], rates["cantools"], rates["extract"]
    return {
        "n_frames": n_frames,
        "repeats": repeats,
        "decoder_frames_per_s": round(decoder_rate),
        "cantools_frames_per_s": round(cantools_rate),
        "extract_frames_per_s": round(extract_rate),
        "ratio": round(decoder_rate / cantools_rate, 3),
        "extract_ratio": round(extract_rate / cantools_rate, 3),
        "samples": produced[-1],
        "rejections": decoders[-1].rejections.snapshot(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.bench.can_decode", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--frames", type=int, default=60_000, help="frames per run (60000: 10 s of the stream)")
    parser.add_argument("--repeats", type=int, default=5, help="runs; the median is reported (5)")
    args = parser.parse_args(argv)
    print(json.dumps(bench_can_decode(n_frames=args.frames, repeats=args.repeats), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
