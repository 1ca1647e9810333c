"""The replay change indicator, as PX4's ``change_indication`` files: ``alphanav replay`` of a fixed simulated log,
its states rounded to a stated precision, committed as CSV; a test replays and compares.

Any change of the estimator's numbers (or of the drivers', the merger's, the replay's) shows as a failing test and
a diff of the CSV until the new file is committed on purpose, with the reason in the commit message.

Files (``tests/integration/change_indication/``):

``car_figure8.blf``
    6 s of the simulator's ``car-figure8`` at 1 kHz with the demo's sensors (:func:`tools.daemon.demo.demo_errors`,
    seed ``SEED``): the IMU as alphanav.dbc frames (BLF: compressed, 0.35 MB).
``car_figure8.tlog``
    The GPS of the same run as MAVLink GPS_RAW_INT at 10 Hz.
``car_figure8.csv``
    ``alphanav replay --can car_figure8.blf --mavlink car_figure8.tlog --out ...`` (the demo's estimator settings,
    levelling at the start), every ``EVERY``-th state by ``seq`` (50 Hz) and the last one, one row each (250 rows).

Commands::

    python -m alphanav.tools.bench.change_indication             # replay and compare; exit 1 with the differences
    python -m alphanav.tools.bench.change_indication --write     # rewrite the CSV (after a deliberate change)
    python -m alphanav.tools.bench.change_indication --make-log --write   # new log and CSV (the simulator changed)

Precision of the columns (``COLUMNS``): ``time_s`` 1 us; ``lat_rad``/``lon_rad`` 1e-11 rad (0.06 mm);
``height_m`` 0.1 mm; velocity 1e-5 m/s; the quaternion 1e-9 (about 2e-9 rad); rates 1e-7 rad/s, angular
acceleration 1e-6 rad/s^2, biases 1e-7 (1e-9 rad/s for the gyro's); the 18 sigmas and the test ratios 7
significant digits; ``health`` exact.

What would flap. The estimator is deterministic: on one machine with one numpy the file is reproduced bit for bit.
Across numpy, BLAS (OpenBLAS picks its kernels by CPU; MKL), LAPACK, scipy and libm versions the last bits of
matrix products, Cholesky factors, ``expm`` and ``sin``/``cos`` may differ. Measured here by replaying with
OpenBLAS's Haswell, SkylakeX and Prescott kernels (``OPENBLAS_CORETYPE``): the states differ by at most 3e-14 m in
height, 5e-14 m/s in velocity, 2e-16 in the quaternion and 2e-14 relative in the sigmas, and no printed value
changed. A printed value lands on another rounding step only when it lies that close to a boundary: with the
12,000 numbers of the file, the chance of one flip is about 1e-3 per platform change (mostly in the sigmas), unless
a library changes an algorithm (a summation order) rather than its rounding. Signs of values that round to zero are
dropped (``-0.0000`` is ``0.0000``), the usual flap. A real change (a tuning, a model, a gate) moves values by many
steps and many values at once. :func:`differences` reports, per column, how many values changed and by how many
steps at most: one value off by one step points to floating-point noise of another platform.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import shutil
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
DIRECTORY = ROOT / "tests" / "integration" / "change_indication"
NAME = "car_figure8"
SCENARIO, DURATION_S, SEED = "car-figure8", 6.0, 20261212
#: Every EVERY-th state (by seq) goes into the file, and the last one.
EVERY = 20

Getter = Callable[[dict[str, Any]], Any]


def _item(key: str, i: int) -> Getter:
    return lambda s: s[key][i]


def _ratio(key: str) -> Getter:
    return lambda s: s["test_ratios"][key]


def _columns() -> list[tuple[str, Getter, str]]:
    """(name with unit, value of a state read from ``--out``, format) of each column."""
    xyz = ("x", "y", "z")
    cols: list[tuple[str, Getter, str]] = [
        ("seq", lambda s: s["seq"], "d"),
        ("time_s", lambda s: s["time"], ".6f"),
        ("lat_rad", lambda s: s["lat"], ".11f"),
        ("lon_rad", lambda s: s["lon"], ".11f"),
        ("height_m", lambda s: s["height"], ".4f"),
    ]
    cols += [(f"v_{a}_mps", _item("v_eb_n", i), ".5f") for i, a in enumerate("ned")]
    cols += [(f"q_nb_{a}", _item("q_nb", i), ".9f") for i, a in enumerate("wxyz")]
    cols += [(f"omega_ib_{a}_rps", _item("omega_ib_b", i), ".7f") for i, a in enumerate(xyz)]
    cols += [(f"alpha_ib_{a}_rps2", _item("alpha_ib_b", i), ".6f") for i, a in enumerate(xyz)]
    cols += [(f"accel_bias_{a}_mps2", _item("accel_bias_b", i), ".7f") for i, a in enumerate(xyz)]
    cols += [(f"angular_accel_bias_{a}_rps2", _item("angular_accel_bias_b", i), ".7f") for i, a in enumerate(xyz)]
    cols += [(f"gyro_bias_{a}_rps", _item("gyro_bias_b", i), ".9f") for i, a in enumerate(xyz)]
    # the error-state order of estimator.indices: dp_n, dv_n, eps_n, domega_b, b_a, b_alpha
    sigma_names = [f"{block}_{a}" for block in ("dp", "dv", "eps") for a in "ned"]
    sigma_names += [f"{block}_{a}" for block in ("domega", "b_a", "b_alpha") for a in xyz]
    cols += [(f"std_{name}", _item("std", i), ".6e") for i, name in enumerate(sigma_names)]
    cols += [(f"test_ratio_{k}", _ratio(k), ".6e") for k in ("gyro", "gps_position", "gps_velocity")]
    cols.append(("health", lambda s: s["health"], "d"))
    return cols


COLUMNS = _columns()


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return ""
    text = format(value, fmt)
    return "0" + text[2:] if text.startswith("-0") and float(text) == 0.0 else text  # no "-0.000" flapping sign


def states_csv(states: list[dict[str, Any]], *, every: int = EVERY) -> str:
    """The CSV text of the states (dicts as ``--out`` writes them): a header and every ``every``-th state."""
    kept = [s for s in states if s["seq"] % every == 0]
    if states and states[-1]["seq"] % every:
        kept.append(states[-1])
    lines = [",".join(name for name, _, _ in COLUMNS)]
    lines += [",".join(_cell(get(s), fmt) for _, get, fmt in COLUMNS) for s in kept]
    return "\n".join(lines) + "\n"


def paths(directory: Path = DIRECTORY) -> tuple[Path, Path, Path]:
    """The CAN log, the tlog and the CSV."""
    return directory / f"{NAME}.blf", directory / f"{NAME}.tlog", directory / f"{NAME}.csv"


def replay_csv(can_log: Path, tlog: Path, *, batch: bool = False) -> str:
    """``alphanav replay --can CAN_LOG --mavlink TLOG --out FILE [--batch]`` (its command line, here) as CSV."""
    from alphanav.tools import cli
    from alphanav.tools.daemon.output import read_states

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "states.jsonl"
        argv = ["replay", "--can", str(can_log), "--mavlink", str(tlog), "--out", str(out), "--no-progress"]
        argv += ["--batch"] if batch else []
        with contextlib.redirect_stdout(io.StringIO()) as summary:
            status = cli.main(argv)
        if status != 0:
            raise RuntimeError(f"alphanav {' '.join(argv)} failed ({status}): {summary.getvalue()}")
        return states_csv(read_states(out))


def make_log(directory: Path = DIRECTORY) -> tuple[Path, Path]:
    """Simulate the run and write its CAN log and tlog into ``directory`` (see the module docstring)."""
    from alphanav.tools.daemon.demo import demo_errors
    from alphanav.tools.sim import Simulator
    from alphanav.tools.sim.files import write_run
    from alphanav.tools.sim.mavlink_out import MavlinkEncoder

    sim = Simulator(SCENARIO, duration_s=DURATION_S, seed=SEED, errors=demo_errors(), rate_hz=1000.0)
    can_log, tlog, _ = paths(directory)
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        write_run(sim, Path(tmp), formats=("blf", "tlog"), mavlink_encoder=MavlinkEncoder(include_imu=False))
        shutil.copyfile(Path(tmp) / "sim.blf", can_log)
        shutil.copyfile(Path(tmp) / "sim.tlog", tlog)
    return can_log, tlog


@dataclass(frozen=True)
class ColumnChange:
    """How one column differs: values changed, and the largest change in rounding steps of its format."""

    column: str
    changed: int
    max_steps: float


def differences(expected: str, actual: str) -> list[str]:
    """What differs between two CSV texts of :func:`states_csv`, as readable lines (empty: identical)."""
    if expected == actual:
        return []
    exp = [line.split(",") for line in expected.splitlines()]
    act = [line.split(",") for line in actual.splitlines()]
    out = []
    if exp[:1] != act[:1]:
        out.append(f"columns differ: {exp[:1]} != {act[:1]}")
        return out
    if len(exp) != len(act):
        out.append(f"{len(exp) - 1} rows expected, {len(act) - 1} replayed")
    changes: list[ColumnChange] = []
    for j, (name, _, fmt) in enumerate(COLUMNS):
        n, worst = 0, 0.0
        for row_e, row_a in zip(exp[1:], act[1:], strict=False):
            a, b = row_e[j], row_a[j]
            if a != b:
                n += 1
                worst = max(worst, _steps(a, b, fmt))
        if n:
            changes.append(ColumnChange(name, n, worst))
    first = next((k for k, (e, a) in enumerate(zip(exp[1:], act[1:], strict=False)) if e != a), None)
    if first is not None:
        out.append(f"first changed row: seq {exp[first + 1][0]} (row {first + 1})")
    out += [f"{c.column}: {c.changed} value(s) changed, by up to {c.max_steps:.3g} rounding step(s)" for c in changes]
    return out


def _steps(a: str, b: str, fmt: str) -> float:
    """|a - b| in rounding steps of ``fmt`` (relative steps for the ``e`` formats)."""
    if not a or not b:
        return math.inf
    x, y = float(a), float(b)
    if fmt.endswith("e"):
        digits = int(fmt[1:-1])
        scale = max(abs(x), abs(y)) or 1.0
        return abs(x - y) / (scale * 10.0**-digits)
    if fmt == "d":
        return abs(x - y)
    return abs(x - y) / 10.0 ** -int(fmt[1:-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.bench.change_indication", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--write", action="store_true", help="rewrite the committed CSV with the replay's")
    parser.add_argument("--make-log", action="store_true", help="simulate and write the logs first")
    args = parser.parse_args(argv)
    if args.make_log:
        for path in make_log():
            print(f"wrote {path} ({path.stat().st_size} bytes)")
    can_log, tlog, csv = paths()
    text = replay_csv(can_log, tlog)
    if args.write:
        csv.write_text(text)
        print(f"wrote {csv} ({text.count(chr(10)) - 1} states)")
        return 0
    diff = differences(csv.read_text() if csv.is_file() else "", text)
    if diff:
        print(f"{csv}: the replay differs:\n  " + "\n  ".join(diff), file=sys.stderr)
        return 1
    print(f"{csv}: identical")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
