"""MAVLink parse + conversion throughput of the driver, against plain pymavlink parsing of the same bytes.

``python -m alphanav.tools.bench.mavlink_parse [--messages N] [--repeats R]`` prints JSON. The stream is a HIL
simulator's at 1 kHz: HIGHRES_IMU and ANGULAR_ACCELERATION every epoch, GPS_RAW_INT every 100th, HEARTBEAT and
SYSTEM_TIME once a second. Measured, each as the median over the repeats, in messages per second:

``driver_datagram``
    :class:`drivers.mavlink.MavlinkDecoder` fed one datagram per message (as from UDP): framing, CRC, filters,
    sequence, units, mounting, times and clock offsets, and the samples built.
``driver_stream``
    The same bytes fed in reads of 4096 bytes (as from TCP or serial).
``framer_only``
    Only the driver's framing and CRC checks (:class:`drivers.mavlink.framing.Framer`).
``driver_datagram_gps_only`` / ``driver_datagram_gps_only_checked``
    The same datagrams into a decoder configured for the GPS alone (the IMU on CAN, as in
    ``tools/examples/can-imu-mavlink-gps.toml``): 99 % of the messages are ignored. The first as the driver runs
    (datagrams of ignored ids pass framing without their CRC, issue 18), the second with
    ``check_ignored_crc=True`` (every CRC computed, as before); their ratio is ``ignored_skip_crc_speedup``.
``pymavlink_parse_buffer`` / ``pymavlink_parse_char``
    pymavlink's generated parser of the same dialect (``robust_parsing`` on): ``parse_buffer`` on the same
    4096-byte reads, ``parse_char`` per datagram; framing, CRC and a message object per frame, no conversion.

``ratio`` is ``driver_datagram / pymavlink_parse_char`` (both per datagram), ``ratio_stream`` is
``driver_stream / pymavlink_parse_buffer``. ``sample_objects_share`` is the part of the driver's time spent
building the frozen sample dataclasses; ``profile_driver`` and ``profile_pymavlink`` split each one's own time
(cProfile, one run) by part and name the functions that take most of it.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import json
import pstats
import statistics
import time
from collections.abc import Callable
from typing import Any

from alphanav.drivers.base import RejectionCounter
from alphanav.drivers.mavlink import AngularAccelConfig, GpsConfig, ImuConfig, MavlinkConfig, MavlinkDecoder, TimeConfig
from alphanav.drivers.mavlink.dialect import mavlink, new_mavlink
from alphanav.drivers.mavlink.framing import Framer

CONFIG = MavlinkConfig(
    name="bench",
    imus=(ImuConfig(),),
    angular_accels=(AngularAccelConfig(),),
    gps=(GpsConfig(),),
    time=TimeConfig(policy="sensor"),
)
#: MAVLink for the GPS only: the HIL stream's IMU messages are ignored.
GPS_ONLY = MavlinkConfig(name="bench", imus=(), angular_accels=(), gps=(GpsConfig(),), time=TimeConfig(policy="sensor"))


class _Collect:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


def hil_stream(n_messages: int) -> list[bytes]:
    """``n_messages`` frames of a 1 kHz HIL stream (see the module docstring)."""
    out = _Collect()
    mav = new_mavlink(out, system_id=1, component_id=1)
    k = 0
    while len(out.frames) < n_messages:
        t = 10_000_000 + 1000 * k
        a = 1e-3 * (k % 1000)
        mav.highres_imu_send(
            t, 0.1 + a, -0.2, -9.80665, 0.01, -0.02 + a, 0.03, 0.2, 0.0, 0.4, 1013.0, 0, 0, 25.0, 0x3F, 0
        )
        mav.angular_acceleration_send(t, 1.0 + a, -2.0, 0.5, 0, 0)
        if k % 100 == 0:
            mav.gps_raw_int_send(
                t, 3, 473977420 + k, 85455940, 488000, 90, 150, 200, 9000, 14, 535500, 900, 1500, 200, 0, 0
            )
        if k % 1000 == 0:
            mav.heartbeat_send(2, 12, 0, 0, 4)
            mav.system_time_send(1_700_000_000_000_000 + t, t // 1000)
        k += 1
    return out.frames[:n_messages]


def _rates(runs: dict[str, Callable[[], Any]], n: int, repeats: int) -> dict[str, float]:
    """Median messages/s of each run; the runs take turns, so that a change of machine load hits all alike."""
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            gc.collect()
            t0 = time.perf_counter()
            run()
            rates[name].append(n / (time.perf_counter() - t0))
    return {name: statistics.median(r) for name, r in rates.items()}


def _driver_datagrams(
    frames: list[bytes], config: MavlinkConfig = CONFIG, *, check_ignored_crc: bool = False
) -> Callable[[], int]:
    def run() -> int:
        dec = MavlinkDecoder(config, check_ignored_crc=check_ignored_crc)
        n = 0
        t = 1000.0
        for frame in frames:
            t += 0.0005
            n += len(dec.feed(frame, t, final=True))
        return n

    return run


#: Bytes per read of a stream link in the benchmark (a TCP or serial read).
STREAM_CHUNK = 4096


def _chunks(data: bytes) -> list[bytes]:
    return [data[i : i + STREAM_CHUNK] for i in range(0, len(data), STREAM_CHUNK)]


def _driver_stream(data: bytes) -> Callable[[], int]:
    chunks = _chunks(data)

    def run() -> int:
        dec = MavlinkDecoder(CONFIG)
        return sum(len(dec.feed(chunk, 1000.0 + 1e-3 * k, final=False)) for k, chunk in enumerate(chunks))

    return run


def _framer_only(frames: list[bytes]) -> Callable[[], int]:
    def run() -> int:
        framer = Framer(RejectionCounter("bench"))
        return sum(len(framer.feed(frame, 0.0, final=True)) for frame in frames)

    return run


def _pymavlink_buffer(data: bytes) -> Callable[[], int]:
    chunks = _chunks(data)

    def run() -> int:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        return sum(len(parser.parse_buffer(chunk) or []) for chunk in chunks)

    return run


def _pymavlink_char(frames: list[bytes]) -> Callable[[], int]:
    def run() -> int:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        return sum(parser.parse_char(frame) is not None for frame in frames)

    return run


_PROFILE_GROUPS = {  # first match wins
    "pymavlink": ("drivers/mavlink/generated/", "/pymavlink/"),
    "framing": ("drivers/mavlink/framing.py",),
    "decode_convert_time": ("drivers/mavlink/", "drivers/base.py"),
}


def _profile(run: Callable[[], Any], top: int = 4) -> dict[str, Any]:
    """Shares of own time (cProfile tottime) of the driver's parts, and the functions that take most of it."""
    profiler = cProfile.Profile()
    profiler.runcall(run)
    stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
    totals = dict.fromkeys([*_PROFILE_GROUPS, "other"], 0.0)
    functions = []
    for (filename, line, name), (_, _, tottime, _, _) in stats.items():
        group = next((g for g, parts in _PROFILE_GROUPS.items() if any(p in filename for p in parts)), "other")
        totals[group] += tottime
        functions.append((tottime, f"{filename.rsplit('/', 1)[-1]}:{line}({name})"))
    whole = sum(totals.values()) or 1.0
    functions.sort(reverse=True)
    return {
        "shares": {group: round(t / whole, 3) for group, t in totals.items()},
        "top": {name: round(t / whole, 3) for t, name in functions[:top]},
    }


def _sample_construction_s(n_samples: int) -> float:
    """Seconds to build ``n_samples`` sample objects (frozen dataclasses) like the decoder builds them."""
    from alphanav.estimator.samples import SpecificForce

    v = (0.1, -0.2, -9.80665)
    t0 = time.perf_counter()
    for k in range(n_samples):
        SpecificForce(float(k), v, float(k), float(k), "bench", k)
    return time.perf_counter() - t0


def bench_mavlink_parse(*, n_messages: int, repeats: int) -> dict[str, Any]:
    """Throughputs (messages/s, medians of ``repeats`` runs over ``n_messages`` messages) and their ratio."""
    frames = hil_stream(n_messages)
    data = b"".join(frames)
    n_samples = _driver_datagrams(frames)()
    for check in (_driver_stream(data), _pymavlink_buffer(data)):
        check()  # warm-up
    runs = {
        "driver_datagram": _driver_datagrams(frames),
        "driver_stream": _driver_stream(data),
        "framer_only": _framer_only(frames),
        "pymavlink_parse_buffer": _pymavlink_buffer(data),
        "pymavlink_parse_char": _pymavlink_char(frames),
        "driver_datagram_gps_only": _driver_datagrams(frames, GPS_ONLY),
        "driver_datagram_gps_only_checked": _driver_datagrams(frames, GPS_ONLY, check_ignored_crc=True),
    }
    rates = _rates(runs, n_messages, repeats)
    return {
        "benchmark": "mavlink_parse",
        "n_messages": n_messages,
        "repeats": repeats,
        "bytes": len(data),
        "samples": n_samples,
        "messages_per_s": {k: round(v) for k, v in rates.items()},
        "ratio": round(rates["driver_datagram"] / rates["pymavlink_parse_char"], 3),
        "ratio_stream": round(rates["driver_stream"] / rates["pymavlink_parse_buffer"], 3),
        "ignored_skip_crc_speedup": round(
            rates["driver_datagram_gps_only"] / rates["driver_datagram_gps_only_checked"], 3
        ),
        # the share of the driver's time spent building the sample objects (estimator.samples)
        "sample_objects_share": round(_sample_construction_s(n_samples) * rates["driver_datagram"] / n_messages, 3),
        "profile_driver": _profile(_driver_datagrams(frames)),
        "profile_pymavlink": _profile(_pymavlink_char(frames)),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its JSON report."""
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.bench.mavlink_parse", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--messages", type=int, default=50_000, help="messages per run (default 50000)")
    parser.add_argument("--repeats", type=int, default=7, help="runs; medians are reported (default 7)")
    args = parser.parse_args(argv)
    print(json.dumps(bench_mavlink_parse(n_messages=args.messages, repeats=args.repeats), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
