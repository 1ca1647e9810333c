"""Random input through the drivers and on into the estimator: no exception, every rejection counted, a finite state.

``fuzz_can`` mixes random frames (any identifier, biased towards the DBC's; any length, remote, error,
extended and FD flags; random payloads) with the valid frames of a simulated run, feeds them to the CAN driver's
decoder, and every sample it lets through to a GPS-aided AAINS estimator. ``fuzz_mavlink`` does the same with
random bytes and valid MAVLink packets, some of them corrupted. Both check the drivers' own accounting (every
frame part in a sample or in a counted rejection), that no internal error was counted, and that the estimator's
states stayed finite. ``python -m alphanav.tools.bench.fuzz [--frames N] [--bytes N]`` prints the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass
from typing import Any

import can
import numpy as np

from alphanav.drivers.can.config import CanConfig
from alphanav.drivers.can.decoder import CanDecoder
from alphanav.drivers.can.reasons import NON_DISCARDING
from alphanav.drivers.mavlink.config import (
    AngularAccelConfig,
    GpsConfig,
    ImuConfig,
    LinkConfig,
    MavlinkConfig,
    TimeConfig,
)
from alphanav.drivers.mavlink.decoder import MavlinkDecoder
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.health import Health
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import GpsFix, Sample
from alphanav.estimator.state import Mode
from alphanav.tools.sim import Simulator, simulate
from alphanav.tools.sim.can_out import CanEncoder
from alphanav.tools.sim.mavlink_out import MavlinkEncoder

_RNG_KEY = 20261212


def _estimator(res: Any) -> Estimator:
    return Estimator(
        EstimatorConfig(mode=Mode.AAINS),
        initial=res.initial_state(),
    )


@dataclass
class _Fed:
    """What the estimator made of the fuzzed samples: states, non-finite ones, and those flagged as numerical
    faults (the estimator reports a non-finite solution once, flagged, and realigns)."""

    states: int = 0
    nonfinite: int = 0
    nonfinite_flagged: int = 0

    @property
    def finite(self) -> bool:
        return self.nonfinite == 0

    def figures(self) -> dict[str, Any]:
        return {
            "estimator_states": self.states,
            "estimator_finite": self.finite,
            "estimator_nonfinite_states": self.nonfinite,
            "estimator_nonfinite_flagged": self.nonfinite_flagged,
        }


def _feed_estimator(est: Estimator, samples: list[Sample]) -> _Fed:
    fed = _Fed()
    for s in samples:
        st = est.step(s)
        if st is not None:
            fed.states += 1
            if not all(math.isfinite(x) for x in (st.lat, st.lon, st.height, *st.v_eb_n, *st.q_nb)):
                fed.nonfinite += 1
                fed.nonfinite_flagged += bool(st.health & Health.NUMERICAL_FAULT)
    return fed


def fuzz_can(*, n_frames: int = 1_000_000, seed: int = 1) -> dict[str, Any]:
    """``n_frames`` frames, about a third of them valid (a simulated run), through the CAN decoder."""
    rng = np.random.default_rng([_RNG_KEY, seed])
    n_valid_epochs = max(1, n_frames // 3 // 6)
    res = simulate("car-figure8", duration_s=n_valid_epochs / 1000.0, seed=seed, grade="industrial")
    valid = [it.item for it in CanEncoder().encode(res)]
    ids = np.array(sorted({m.arbitration_id for m in valid}))
    n_random = max(0, n_frames - len(valid))
    # random frames, made in bulk
    pick_known = rng.random(n_random) < 0.6
    extended = rng.random(n_random) < 0.1
    frame_ids = np.where(
        pick_known,
        rng.choice(ids, n_random),
        np.where(extended, rng.integers(0, 0x20000000, n_random), rng.integers(0, 0x800, n_random)),
    )
    lengths = np.where(rng.random(n_random) < 0.7, 8, rng.integers(0, 65, n_random))
    remote = rng.random(n_random) < 0.05
    error = rng.random(n_random) < 0.03
    fd = rng.random(n_random) < 0.05
    payload = rng.integers(0, 256, (n_random, 64), dtype=np.uint8)
    randoms = [
        can.Message(
            arbitration_id=int(frame_ids[k]),
            is_extended_id=bool(extended[k] and not pick_known[k]),
            is_remote_frame=bool(remote[k]),
            is_error_frame=bool(error[k]),
            is_fd=bool(fd[k]),
            data=payload[k, : lengths[k]].tobytes(),
            check=False,
        )
        for k in range(n_random)
    ]
    # interleave: valid frames keep their order, random ones fall between them
    slots = np.sort(rng.integers(0, len(valid) + 1, n_random))
    stream: list[can.Message] = []
    j = 0
    for i, m in enumerate(valid):
        while j < n_random and slots[j] <= i:
            stream.append(randoms[j])
            j += 1
        stream.append(m)
    stream.extend(randoms[j:])

    dec = CanDecoder(CanConfig(source="fuzz"), decode_error_frames=True)
    out: list[Sample] = []
    exceptions = 0
    t0 = time.perf_counter()
    for k, m in enumerate(stream):
        try:
            dec.feed(m, 1e-4 * k, out)
        except Exception:  # the property under test: this must stay at 0
            exceptions += 1
    dec.flush()
    wall = time.perf_counter() - t0
    counts = dec.rejections.snapshot()
    used = sum(5 if isinstance(s, GpsFix) else 2 for s in out)
    discarding = sum(n for r, n in counts.items() if r not in NON_DISCARDING)
    fed = _feed_estimator(_estimator(res), sorted(out, key=lambda s: s.time))
    return {
        "frames": len(stream),
        "valid_frames": len(valid),
        "exceptions": exceptions,
        "internal_errors": counts.get("internal_error", 0),
        "samples": len(out),
        "rejections": counts,
        "rejected_total": sum(counts.values()),
        "accounted": dec.parts_pending == 0 and dec.parts_received == used + dec.parts_discarded,
        "discarding_counted": (discarding == 0) == (dec.parts_discarded == 0),
        **fed.figures(),
        "decode_frames_per_s": round(len(stream) / wall),
    }


def fuzz_mavlink(*, n_bytes: int = 1_000_000, seed: int = 1) -> dict[str, Any]:
    """Random bytes and valid MAVLink packets (a fifth of them with a flipped byte) through the decoder."""
    rng = np.random.default_rng([_RNG_KEY, seed, 2])
    sim = Simulator("car-figure8", duration_s=max(0.05, n_bytes / 2_000_000), seed=seed, grade="industrial")
    res = sim.next_chunk(sim.n_epochs)
    packets = [bytes(it.item) for it in MavlinkEncoder().encode(res)]
    cfg = MavlinkConfig(
        name="fuzz",
        link=LinkConfig(url="fuzz.tlog"),
        imus=(ImuConfig(message="HIGHRES_IMU"),),
        angular_accels=(AngularAccelConfig(),),
        gps=(GpsConfig(message="GPS_RAW_INT"),),
        time=TimeConfig(offset_s=0.0),
    )
    dec = MavlinkDecoder(cfg, replay=True)
    out: list[Sample] = []
    exceptions = 0
    fed = 0
    corrupted = 0
    t0 = time.perf_counter()
    i = 0
    t = 0.0
    while fed < n_bytes:
        if i < len(packets) and rng.random() < 0.5:
            pkt = bytearray(packets[i])
            i += 1
            if rng.random() < 0.2:
                pkt[rng.integers(0, len(pkt))] ^= 1 << int(rng.integers(0, 8))
                corrupted += 1
            chunk = bytes(pkt)
        else:
            chunk = rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes()
        t += 1e-4
        try:
            out.extend(dec.feed(chunk, t, final=False))
        except Exception:  # must stay at 0
            exceptions += 1
        fed += len(chunk)
    try:
        out.extend(dec.finish(t))
    except Exception:
        exceptions += 1
    wall = time.perf_counter() - t0
    health = dec.health()
    estimated = _feed_estimator(_estimator(res), sorted(out, key=lambda s: s.time))
    return {
        "bytes": fed,
        "valid_packets": i,
        "corrupted_packets": corrupted,
        "exceptions": exceptions,
        "samples": len(out),
        "rejections": health["rejected"],
        "rejected_total": health["rejected_total"],
        "ignored": health["ignored"],
        "internal_errors": health["rejected"].get("internal_error", 0),
        "bytes_discarded": health["bytes_discarded"],
        **estimated.figures(),
        "decode_bytes_per_s": round(fed / wall),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--bytes", type=int, default=1_000_000)
    args = parser.parse_args(argv)
    report = {"can": fuzz_can(n_frames=args.frames), "mavlink": fuzz_mavlink(n_bytes=args.bytes)}
    print(json.dumps(report, indent=2))
    ok = all(r["exceptions"] == 0 and r["estimator_finite"] for r in report.values())
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
