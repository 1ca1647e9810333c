"""``alphanav sim``: simulate a scenario and write its logs and truth, or send it live.

Examples::

    alphanav sim --list
    alphanav sim car-figure8 --duration 60 --seed 1 --grade industrial --out runs/car
    alphanav sim paper-fig14 --param angular_accel_bias_mradps2=0.5 --out runs/fig14 --formats log,tlog
    alphanav sim tools/scenarios/harbour-patrol.toml --out runs/boat
    alphanav sim drone-race --live --can-interface socketcan --can-channel vcan0 --udp 127.0.0.1:14550
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .sim.live import UdpLink
    from .sim.simulate import SimResult, Simulator

# This module lives beside the simulator's package, not in it: importing anything of alphanav.tools.sim runs its
# __init__, which imports numpy and scipy, and ``--help`` and ``--list`` should answer at once. So what they show
# is written here; tests/tools/test_cli_help.py checks it against the simulator's own tables.

#: The built-in scenarios and their one-line descriptions (tools.sim.scenarios.describe_scenarios()).
SCENARIOS = (
    ("static", "At rest on the Earth at any attitude: the sensors see gravity and Earth rate only."),
    ("paper-fig14", "The stationary case of the paper's section 5.2: level, heading north, the paper's sensor biases."),
    (
        "car-figure8",
        "A car driving a figure eight (lemniscate of Gerono), leaning out of the turns, over gentle hills.",
    ),
    (
        "drone-race",
        "A racing drone: fast laps, banked turns, shaking and flips (angular acceleration of hundreds of rad/s^2).",
    ),
    (
        "vibration",
        "A platform that speeds up along a straight line, rocking slowly, with engine vibration of 37 to 113 Hz.",
    ),
)
#: The sensor grades and their descriptions (tools.sim.presets.GRADES).
GRADES = (
    ("ideal", "no errors: the exact truth at the nominal sample times"),
    ("consumer", "consumer MEMS (Bosch BMI088), NEO-M8 class GNSS"),
    ("industrial", "industrial MEMS (ADIS16465-2), ZED-F9P class GNSS"),
    ("tactical", "tactical MEMS (Honeywell HG4930)"),
    ("paper-fig14", "the paper's Fig. 14 biases: 5 mg, 10 deg/h, 50 mrad/s^2"),
)
#: The file formats (tools.sim.files.FORMATS), and those written only when asked for (tools.sim.files.EXTRA_FORMATS).
FORMATS = ("log", "asc", "blf", "tlog")
EXTRA_FORMATS = ("dronecan", "dronecan-blf")
#: The default start (tools.sim.kinematics.Start()): the Technion, Haifa, 200 m above the ellipsoid.
START_LAT_DEG, START_LON_DEG, START_HEIGHT_M = 32.7767, 35.0231, 200.0


def configure(parser: argparse.ArgumentParser) -> None:
    """Declare the arguments of ``alphanav sim``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("\n\n", 1)[1] if __doc__ else None
    parser.add_argument("scenario", nargs="?", help="a scenario name (see --list) or a scenario .toml file")
    parser.add_argument("--list", action="store_true", help="name the scenarios and grades, one line each, and exit")
    parser.add_argument("--duration", type=float, metavar="S", help="length of the run, s (default: the scenario's)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random error (default 0)")
    parser.add_argument(
        "--grade", choices=sorted(name for name, _ in GRADES), help="sensor error preset (default: the scenario's)"
    )
    parser.add_argument("--errors", type=Path, metavar="TOML", help="error overrides: tables [accel] [gyro] ...")
    parser.add_argument("--out", type=Path, metavar="DIR", help="directory to write the files into")
    parser.add_argument("--stem", default="sim", help="file name stem (default 'sim')")
    parser.add_argument(
        "--formats",
        default=",".join(FORMATS),
        help=f"comma-separated subset of {','.join(FORMATS + EXTRA_FORMATS)} (default {','.join(FORMATS)}; "
        "dronecan, dronecan-blf: <stem>_dronecan.log, .blf, the IMU and GPS as DroneCAN nodes)",
    )
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="IMU rate, Hz (default 1000)")
    parser.add_argument("--gps-rate-hz", type=float, help="GPS rate, Hz, 0 for none (default: the scenario's)")
    parser.add_argument("--lat-deg", type=float, default=START_LAT_DEG, help="start latitude, deg")
    parser.add_argument("--lon-deg", type=float, default=START_LON_DEG, help="start longitude, deg")
    parser.add_argument("--height-m", type=float, default=START_HEIGHT_M, help="start height above WGS84, m")
    parser.add_argument("--heading-deg", type=float, help="initial heading, deg (scenarios that take it)")
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="a scenario parameter (repeatable)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--array",
        metavar="NAME|TOML",
        help="also the accelerometer-array epochs (GFINS): paper-12, cube-6 or a .toml file; written to "
        "STEM_array.csv, in alphanav.dbc's ACCEL_ARRAY_* frames into the CAN logs and as ACCEL_ARRAY into the "
        "tlog (and sent, with --live)",
    )
    live = parser.add_argument_group("live mode")
    live.add_argument("--live", action="store_true", help="send at real-time pace instead of writing files")
    live.add_argument("--can-interface", default="virtual", help="python-can interface (default virtual)")
    live.add_argument("--can-channel", default="alphanav", help="python-can channel (default alphanav)")
    live.add_argument("--no-can", action="store_true", help="send no CAN frames")
    live.add_argument("--udp", metavar="HOST:PORT", help="also send MAVLink to this UDP address (udpout)")
    live.add_argument("--speed", type=float, default=1.0, help="pace relative to real time (default 1)")


def _params(args: argparse.Namespace) -> dict[str, float]:
    params: dict[str, float] = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--param {item!r}: expected NAME=VALUE")
        try:
            params[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--param {item!r}: {value!r} is not a number") from None
    if args.duration is not None:
        params["duration_s"] = args.duration
    if args.heading_deg is not None:
        params["heading_deg"] = args.heading_deg
    return params


def _simulator(args: argparse.Namespace) -> Simulator:
    from .sim.errors import errors_with_overrides
    from .sim.kinematics import Start
    from .sim.presets import grade_errors
    from .sim.scenarios import get_scenario
    from .sim.simulate import Simulator

    scenario = get_scenario(args.scenario, **_params(args))
    errors = None
    if args.errors is not None:
        try:
            overrides = tomllib.loads(args.errors.read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ValueError(f"{args.errors}: {exc}") from exc
        base = scenario.default_errors if args.grade is None and scenario.default_errors else None
        base = base or grade_errors(args.grade or scenario.default_grade)
        errors = errors_with_overrides(base, overrides, where=str(args.errors))
    return Simulator(
        scenario,
        duration_s=args.duration,
        seed=args.seed,
        grade=args.grade,
        errors=errors,
        start=Start(lat_deg=args.lat_deg, lon_deg=args.lon_deg, height_m=args.height_m),
        rate_hz=args.rate_hz,
        gps_rate_hz=args.gps_rate_hz,
    )


def _udp(text: str) -> UdpLink:
    from .sim.live import UdpLink

    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--udp {text!r}: expected HOST:PORT")
    return UdpLink(host=host or "127.0.0.1", port=int(port))


def run(args: argparse.Namespace) -> int:
    """Run ``alphanav sim``; returns the exit status (2 for a bad argument)."""
    if args.list:
        print("scenarios:")
        for name, desc in SCENARIOS:
            print(f"  {name:<13} {desc}")
        print("grades:")
        for name, desc in GRADES:
            print(f"  {name:<13} {desc}")
        return 0
    if not args.scenario:
        print("alphanav sim: name a scenario (see --list)", file=sys.stderr)
        return 2
    try:
        sim = _simulator(args)
        if args.live:
            return _live(args, sim)
        if args.out is None:
            raise ValueError("--out DIR is needed to write files (or --live to send)")
        formats = [f.strip() for f in args.formats.split(",") if f.strip()]
        return _write(args, sim, formats)
    except ValueError as exc:
        print(f"alphanav sim: {exc}", file=sys.stderr)
        return 2


def _write(args: argparse.Namespace, sim: Simulator, formats: list[str]) -> int:
    from tqdm import tqdm

    from .sim.files import write_run

    array_out = _array_writer(args, sim) if args.array else None
    with tqdm(total=sim.n_epochs, unit="epoch", disable=args.no_progress or None, desc=sim.config.scenario) as bar:

        def on_chunk(c: SimResult) -> None:
            bar.update(c.imu.seq.size)
            if array_out is not None:
                array_out[1](c)

        enc, mav = (_array_can_encoder(args, sim), _array_mavlink_encoder(args, sim)) if args.array else (None, None)
        paths = write_run(
            sim, args.out, formats=formats, stem=args.stem, on_chunk=on_chunk, can_encoder=enc, mavlink_encoder=mav
        )
    if array_out is not None:
        array_out[2].close()
        paths.append(array_out[0])
    for p in paths:
        print(p)
    return 0


def _array_writer(args: argparse.Namespace, sim: Simulator) -> tuple[Path, Callable[[SimResult], None], IO[str]]:
    """The array's CSV: ``time_sensor_s, seq, f_1 .. f_N`` (m/s^2), eq. 2 of the truth with the grade's errors."""
    from alphanav.estimator.accel_array import AccelArray

    from .sim.accel_array import ArraySimulator, geometry, ideal_measurements

    arr = AccelArray(geometry(args.array))  # a bad geometry raises ValueError: exit status 2 with the reason
    asim = ArraySimulator(arr, sim.config.errors.accel.to_si(), sim.config.seed, sim.config.rate_hz)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{args.stem}_array.csv"
    fh = path.open("w")
    fh.write(f"# {arr.describe()}\n")
    fh.write("time_sensor_s,seq," + ",".join(f"f_{k + 1}_mps2" for k in range(arr.n)) + "\n")

    def write(c: SimResult) -> None:
        y, _ = asim.step(ideal_measurements(c, arr))
        for t, q, row in zip(c.imu.time_sensor.tolist(), c.imu.seq.tolist(), y.tolist(), strict=True):
            fh.write(f"{t:.6f},{q}," + ",".join(repr(v) for v in row) + "\n")

    return path, write, fh


def _array_can_encoder(args: argparse.Namespace, sim: Simulator) -> Any:
    """A CAN encoder that also writes the array's frames (its own ArraySimulator: the same seeded streams as the
    CSV's, so both carry the same values, the CAN logs at the DBC's resolution)."""
    from alphanav.estimator.accel_array import AccelArray

    from .sim.accel_array import ArraySimulator, geometry
    from .sim.can_out import CanEncoder

    arr = AccelArray(geometry(args.array))
    return CanEncoder(array=ArraySimulator(arr, sim.config.errors.accel.to_si(), sim.config.seed, sim.config.rate_hz))


def _array_mavlink_encoder(args: argparse.Namespace, sim: Simulator) -> Any:
    """A MAVLink encoder that also sends the array's ACCEL_ARRAY (its own ArraySimulator, as the CAN encoder's)."""
    from alphanav.estimator.accel_array import AccelArray

    from .sim.accel_array import ArraySimulator, geometry
    from .sim.mavlink_out import MavlinkEncoder

    arr = AccelArray(geometry(args.array))
    asim = ArraySimulator(arr, sim.config.errors.accel.to_si(), sim.config.seed, sim.config.rate_hz)
    return MavlinkEncoder(array=asim)


def _live(args: argparse.Namespace, sim: Simulator) -> int:
    from .sim.live import CanLink, LiveSender

    can_link = None if args.no_can else CanLink(interface=args.can_interface, channel=args.can_channel)
    udp = _udp(args.udp) if args.udp else None
    enc, mav = (_array_can_encoder(args, sim), _array_mavlink_encoder(args, sim)) if args.array else (None, None)
    sender = LiveSender(sim, can_link=can_link, udp=udp, speed=args.speed, can_encoder=enc, mavlink_encoder=mav)
    print(f"sending {sim.config.scenario} for {sim.config.duration_s:g} s (Ctrl-C stops)", file=sys.stderr)
    sender.start()
    try:
        while not sender.join(timeout=0.5):
            pass
    except KeyboardInterrupt:
        sender.stop()
    print(f"sent {sender.sent_can} CAN frames, {sender.sent_mavlink} MAVLink packets", file=sys.stderr)
    return 0
