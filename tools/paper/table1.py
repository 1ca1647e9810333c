"""Table 1 (section 5.1): every short-term error term next to a run of the real estimator.

For TINS and AINS and each row of :data:`estimator.analysis.TABLE1`, one pure-inertial run at rest with only
that error injected and no noise; its north position error is compared with the term derived from eq. 14
(TINS) or eq. 15 (AINS) over the window ``1 s <= t <= 60 s``. A cell whose term is 0 (a source the architecture
does not have, or one that does not reach the north position) passes when the run stays below 2 % of the other
architecture's term for the same error.

Sizes (:data:`INJECTIONS`). Each error is small enough for the run to stay linear and large enough to be
resolved:

- linear: the attitude error it causes stays at or below 2e-3 rad over the 60 s window, so the neglected
  second-order terms (relative size about ``eps^2 / 6``) stay below 1e-6; velocity errors stay below 1 m/s.
- resolved: the north error is read at the resolution of the estimator's compensated latitude sum (see
  :mod:`.stationary`), far below 1e-12 m; at rest with no error the estimator's position stays exactly constant
  (every rounding error scales with the injected error). :func:`linearity_check` measures both: a run at a
  thousandth of the size, scaled back, matches the run at the size.

Long times (:func:`long_run`). The terms omit the Schuler loop and the Earth-rate couplings. A term growing as
``t^n`` is, with the Schuler loop, ``term (1 - (w_s t)^2 / ((n + 1)(n + 2)) + ...)``, ``w_s^2 = g / (R_M + h)``;
the Earth-rate and Coriolis corrections are smaller by ``(w_ie / w_s)^2 ~ 3e-3``. A long run at a low IMU rate
(with the size scaled down so that the attitude error stays as small as over 60 s) finds when 2 % is exceeded,
next to that prediction.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alphanav.estimator import analysis, earth
from alphanav.estimator.state import Mode
from alphanav.tools.sim.errors import G0, AccelErrors, AngularAccelErrors, GyroErrors, SensorErrors

from .stationary import Array, InitialErrors, NorthTrace, run_north

DPH = math.radians(1.0) / 3600.0  # 1 deg/h in rad/s
MODES = (Mode.TINS, Mode.AINS)
TOLERANCE = 0.02


@dataclass(frozen=True, slots=True)
class Injection:
    """How one row of Table 1 is run.

    Attributes
    ----------
    key : str
        The :class:`estimator.analysis.ErrorSource` key.
    size : float
        The injected error, in the row's SI unit.
    power : int
        The power of t of the row's term (0 for the initial position).
    attitude_power : int
        The power of t by which the attitude error it causes grows (0: it stays of the order of the error itself,
        1: a rate error, 2: an angular-acceleration error); the long run divides the size by
        ``(T_long / 60 s) ** attitude_power``.
    """

    key: str
    size: float
    power: int
    attitude_power: int


INJECTIONS: dict[str, Injection] = {
    i.key: i
    for i in (
        Injection("initial_position_n", 10.0, 0, 0),
        Injection("initial_velocity_n", 0.01, 1, 0),
        Injection("initial_attitude_e", 1e-4, 2, 0),
        Injection("initial_attitude_d", 1e-3, 3, 0),
        Injection("initial_angular_rate_e", 1e-6, 3, 1),  # attitude error 6e-5 rad at 60 s
        Injection("initial_angular_rate_d", 1e-5, 4, 1),  # heading error 6e-4 rad at 60 s
        Injection("gyro_bias_e", 1e-6, 3, 1),  # 0.2 deg/h
        Injection("gyro_bias_d", 1e-5, 4, 1),  # 2 deg/h
        Injection("accel_bias_n", 1e-3, 2, 0),  # 0.1 mg
        Injection("angular_accel_bias_e", 1e-7, 4, 2),  # attitude error 1.8e-4 rad at 60 s
        Injection("angular_accel_bias_d", 5e-7, 5, 2),  # heading error 9e-4 rad at 60 s
    )
}

#: The DESIGN's example sizes (estimator/analysis terms at 60 s: about 530 m, 35.3 m and 1.8 m).
DESIGN_EXAMPLES: tuple[tuple[str, Mode, float], ...] = (
    ("angular_accel_bias_e", Mode.AINS, 1e-4),
    ("gyro_bias_e", Mode.TINS, 1e-4),
    ("accel_bias_n", Mode.TINS, 1e-3),
)

#: Disagreements found here in addition to :data:`estimator.analysis.TABLE1_DISAGREEMENTS`.
MORE_DISAGREEMENTS: tuple[str, ...] = (
    "The GFINS accelerometer-bias cell reads t^2/2 dB_aN, while eq. 16 gives t^2/8 dB_aN + g t^4/96 dB_aN for "
    "the 12-accelerometer configuration: the cell omits the configuration's factor (e1 H_f^+ B_l, 1/4 here) and "
    "the path through the derived angular acceleration (the garbled cells' e2 H_a B_l term). Eq. 16 is used.",
    "The GFINS column gives N/A for eps_D0 (eps_E0 as extracted) and dw_D0, exactly the cells whose TINS and "
    "AINS terms come from the Earth-rate coupling w_ie cos(lat) eps_D. A GFINS integrates its angular rate as a "
    "state (eq. 7), the AINS structure, so eq. 15 gives it the AINS terms; the GFINS column here uses them.",
    "Eq. 16's GFINS term g t^4/96 dB_aN is not dimensionally a length unless dB_aN is divided by a length: the "
    "accelerometers' distance from the centre (1 m implied) is not stated, nor which accelerometers carry the "
    "bias, so its coefficients are taken as printed, not re-derived from eq. 3-6.",
    "Citations: the text says the TINS and GFINS terms were 'previously derived in Titterton and Weston (2)', "
    "while Table 1's GFINS header and eq. 16 cite ref. 22 (Ovaska and Valiviita, a review of angular "
    "acceleration measurement); the gyro-free error analysis the text relies on elsewhere is Klein's (ref. 21).",
)

#: Conventions that change signs, not magnitudes (not disagreements of the table).
SIGN_NOTE = (
    "Signs: eq. 14 writes d(dv_N)/dt = g eps_E + b_a,N; with this package's estimated-minus-true errors and "
    "left attitude perturbation it is -g eps_E - b_a,N (package docstring). Every term is compared in magnitude. "
    "In body axes (x north, y east) a gyro or angular-accelerometer bias on +y moves the north error the other "
    "way from an accelerometer bias on +x, so eq. 16's sums are the case of opposite signs on those axes."
)


def inject(key: str, size: float) -> tuple[SensorErrors, InitialErrors, float]:
    """The sensor and initial errors that inject ``size`` of the row ``key``, and the exact size in SI.

    Biases go through the simulator's datasheet units (mg, deg/h, mrad/s^2); the returned size is the value it
    applies, so the analytic term uses exactly what was injected.
    """
    none = SensorErrors()
    axis = {"n": 0, "e": 1, "d": 2}[key[-1]]
    vec = tuple(size if i == axis else 0.0 for i in range(3))
    if key == "initial_position_n":
        return none, InitialErrors(position_n_m=vec), size  # type: ignore[arg-type]
    if key == "initial_velocity_n":
        return none, InitialErrors(velocity_n_mps=vec), size  # type: ignore[arg-type]
    if key.startswith("initial_attitude"):
        return none, InitialErrors(attitude_n_rad=vec), size  # type: ignore[arg-type]
    if key.startswith("initial_angular_rate"):
        # level and heading north: body y is east and body z is down
        return none, InitialErrors(angular_rate_b_rps=vec), size  # type: ignore[arg-type]
    if key.startswith("gyro_bias"):
        e = SensorErrors(gyro=GyroErrors(bias_dph=tuple(v / DPH for v in vec)))  # type: ignore[arg-type]
        return e, InitialErrors(), float(e.gyro.to_si().bias[axis])
    if key == "accel_bias_n":
        e = SensorErrors(accel=AccelErrors(bias_mg=tuple(v / (G0 * 1e-3) for v in vec)))  # type: ignore[arg-type]
        return e, InitialErrors(), float(e.accel.to_si().bias[axis])
    if key.startswith("angular_accel_bias"):
        e = SensorErrors(angular_accel=AngularAccelErrors(bias_mradps2=tuple(v * 1e3 for v in vec)))  # type: ignore[arg-type]
        return e, InitialErrors(), float(e.angular_accel.to_si().bias[axis])
    raise KeyError(f"no injection for {key!r}")


def gfins_term(key: str) -> tuple[str, Callable[[Array, float, float, float], Array] | None]:
    """The GFINS cell of a row: its text and ``term(t, size, lat, g)`` (None where the source does not exist)."""
    if key.startswith("gyro_bias"):
        return "N/A (no gyros)", None
    if key.startswith("angular_accel_bias"):
        return "N/A (no angular accelerometers; accelerometer biases act through H_w^+, accel row)", None
    if key == "accel_bias_n":
        return "t^2/8 B_aN + g t^4/96 B_aN (eq. 16, 12 accelerometers)", lambda t, s, _lat, g: analysis.eq16(
            t, s, 0.0, 0.0, g
        )["GFINS"]
    row = next(r for r in analysis.TABLE1 if r.key == key)
    return f"{row.ains} (eq. 15, as AINS)", lambda t, s, lat, g: analysis.north_error(key, "AINS", t, s, lat, g)


def schuler_rate(lat: float, h: float) -> float:
    """Schuler frequency of the north channel, ``sqrt(g / (R_M + h))``, rad/s."""
    r_m, _ = earth.radii(lat)
    return math.sqrt(earth.gravity_magnitude(lat, h) / (r_m + h))


def schuler_relative(power: int, t: float, w_s: float) -> float:
    """Leading relative change of a ``t^power`` term by the Schuler loop, ``(w_s t)^2 / ((n + 1)(n + 2))``."""
    return 0.0 if power == 0 else (w_s * t) ** 2 / ((power + 1) * (power + 2))


def schuler_exceeds_s(power: int, w_s: float, tolerance: float = TOLERANCE) -> float | None:
    """When the Schuler change of a ``t^power`` term reaches ``tolerance`` (None: never, for the position)."""
    return None if power == 0 else math.sqrt(tolerance * (power + 1) * (power + 2)) / w_s


def relative_difference(run_m: Array, term_m: Array) -> Array:
    """``| |run| - |term| | / |term|`` (magnitudes: the signs follow conventions, see :data:`SIGN_NOTE`)."""
    return np.abs(np.abs(run_m) - np.abs(term_m)) / np.abs(term_m)


@dataclass
class LongRun:
    """A long run of one cell at a low IMU rate."""

    duration_s: float
    rate_hz: float
    size: float
    time_s: Array
    rel_diff: Array
    exceeds_s: float | None
    predicted_s: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "duration_s": self.duration_s,
            "rate_hz": self.rate_hz,
            "size": self.size,
            "exceeds_2pct_at_s": self.exceeds_s,
            "schuler_predicts_s": self.predicted_s,
            "rel_diff_at_end": float(self.rel_diff[-1]),
        }


@dataclass
class Cell:
    """One row and architecture: the term, the run, and how well they agree over the window."""

    key: str
    mode: Mode
    term: str
    size: float
    trace: NorthTrace
    term_m: Array
    window: NDArray[np.bool_]  # the samples inside the window
    reference_m: Array | None = None  # the other architecture's term, for a cell whose term is 0
    long: LongRun | None = None
    linearity: float | None = None

    @property
    def is_zero(self) -> bool:
        return self.term == "0"

    @property
    def rel_diff(self) -> Array:
        return relative_difference(self.trace.north_m[self.window], self.term_m[self.window])

    @property
    def worst(self) -> float:
        """Worst relative difference over the window; for a zero term, the run's worst ratio to the reference."""
        if self.is_zero:
            assert self.reference_m is not None
            w = self.window
            return float(np.max(np.abs(self.trace.north_m[w]) / np.abs(self.reference_m[w])))
        return float(np.max(self.rel_diff))

    def to_dict(self, w_s: float) -> dict[str, Any]:
        w, tr = self.window, self.trace
        t = tr.time_s[w]
        out: dict[str, Any] = {
            "term": self.term,
            "size": self.size,
            "run_at_end_m": float(tr.north_m[w][-1]),
            "term_at_end_m": float(self.term_m[w][-1]),
            "north_at_start_of_window_m": float(tr.north_m[w][0]),
            "max_attitude_error_rad": float(np.max(tr.attitude_error_rad)),
            "ok": self.worst <= TOLERANCE,
        }
        if self.is_zero:
            out["worst_ratio_to_other_architecture"] = self.worst
            out["other_architecture_term_at_end_m"] = (
                float(self.reference_m[w][-1]) if self.reference_m is not None else None
            )
        else:
            rd = self.rel_diff
            k = int(np.argmax(rd))
            power = INJECTIONS[self.key].power
            out |= {
                "worst_rel_diff": float(rd[k]),
                "worst_at_s": float(t[k]),
                "rel_diff_at_end": float(rd[-1]),
                "schuler_rel_at_end": schuler_relative(power, float(t[-1]), w_s),
            }
        if self.long is not None:
            out["long_run"] = self.long.to_dict()
        if self.linearity is not None:
            out["linearity_check"] = self.linearity
        return out


@dataclass
class Table1Result:
    window_s: tuple[float, float]
    rate_hz: float
    cells: dict[tuple[str, Mode], Cell]
    lat: float
    h: float
    g: float
    nonlinear_example: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def all_ok(self) -> bool:
        return all(c.worst <= TOLERANCE for c in self.cells.values())

    def to_dict(self) -> dict[str, Any]:
        w_s = schuler_rate(self.lat, self.h)
        rows = []
        for row in analysis.TABLE1:
            if (row.key, Mode.TINS) not in self.cells:
                continue  # a partial table (check_table1 with keys)
            inj = INJECTIONS[row.key]
            gf_text, gf = gfins_term(row.key)
            t_end = self.window_s[1]
            rows.append(
                {
                    "key": row.key,
                    "description": row.description,
                    "symbol": row.symbol,
                    "unit": row.unit,
                    "size": inj.size,
                    "power_of_t": inj.power,
                    "TINS": self.cells[(row.key, Mode.TINS)].to_dict(w_s),
                    "AINS": self.cells[(row.key, Mode.AINS)].to_dict(w_s),
                    "GFINS": {
                        "term": gf_text,
                        "at_end_m": None if gf is None else float(gf(np.array(t_end), inj.size, self.lat, self.g)),
                    },
                }
            )
        return {
            "window_s": list(self.window_s),
            "rate_hz": self.rate_hz,
            "lat_deg": math.degrees(self.lat),
            "height_m": self.h,
            "g_mps2": self.g,
            "schuler_rate_rps": w_s,
            "tolerance": TOLERANCE,
            "all_within_tolerance": self.all_ok,
            "rows": rows,
            "design_examples_at_60s": [
                {
                    "key": k,
                    "mode": m.value,
                    "size": s,
                    "term_m": float(analysis.north_error(k, m.value, 60.0, s, self.lat, self.g)),
                }
                for k, m, s in DESIGN_EXAMPLES
            ],
            "nonlinear_example": self.nonlinear_example,
            "disagreements": list(analysis.TABLE1_DISAGREEMENTS) + list(MORE_DISAGREEMENTS),
            "sign_note": SIGN_NOTE,
        }


def run_cell(
    key: str, mode: Mode, size: float, *, duration_s: float, rate_hz: float, record_every_s: float, from_s: float
) -> tuple[NorthTrace, Array, float]:
    """One run: the trace, the analytic term at its times, and the exact injected size."""
    errors, initial, exact = inject(key, size)
    tr = run_north(
        mode,
        errors=errors,
        initial=initial,
        duration_s=duration_s,
        rate_hz=rate_hz,
        record_every_s=record_every_s,
        record_from_s=from_s,
    )
    return tr, analysis.north_error(key, mode.value, tr.time_s, exact, tr.lat0, tr.g), exact


def long_run(key: str, mode: Mode, *, duration_s: float, rate_hz: float, record_every_s: float) -> LongRun:
    """The cell over ``duration_s`` at ``rate_hz``, the size scaled to keep the attitude error small."""
    inj = INJECTIONS[key]
    size = inj.size * (60.0 / duration_s) ** inj.attitude_power
    tr, term, exact = run_cell(
        key, mode, size, duration_s=duration_s, rate_hz=rate_hz, record_every_s=record_every_s, from_s=10.0
    )
    rd = relative_difference(tr.north_m, term)
    over = np.nonzero(rd > TOLERANCE)[0]
    w_s = schuler_rate(tr.lat0, tr.h0)
    return LongRun(
        duration_s=duration_s,
        rate_hz=rate_hz,
        size=exact,
        time_s=tr.time_s,
        rel_diff=rd,
        exceeds_s=float(tr.time_s[over[0]]) if over.size else None,
        predicted_s=schuler_exceeds_s(inj.power, w_s),
    )


def linearity_check(cell: Cell, *, factor: float = 1e-3, duration_s: float = 10.0, rate_hz: float = 1000.0) -> float:
    """Worst relative difference between the cell's run and a run at ``factor`` times its size, scaled back,
    over the window's first ``duration_s``: small when the run is linear and resolved at both sizes."""
    tr, _, exact = run_cell(
        cell.key,
        cell.mode,
        cell.size * factor,
        duration_s=duration_s,
        rate_hz=rate_hz,
        record_every_s=float(cell.trace.time_s[1] - cell.trace.time_s[0]),
        from_s=float(cell.trace.time_s[0]),
    )
    n = tr.time_s.size
    ref = cell.trace.north_m[:n]
    return float(np.max(np.abs(tr.north_m * (cell.size / exact) - ref) / np.abs(ref)))


def check_table1(
    *,
    duration_s: float = 60.0,
    window_start_s: float = 1.0,
    rate_hz: float = 1000.0,
    record_every_s: float = 0.1,
    long_duration_s: float | None = 1200.0,
    long_rate_hz: float = 20.0,
    linearity: bool = True,
    nonlinear_example: bool = True,
    keys: tuple[str, ...] | None = None,
    log: Callable[[str], None] | None = None,
) -> Table1Result:
    """Run every cell of Table 1 (or of ``keys``) and compare it with its term (module docstring)."""
    cells: dict[tuple[str, Mode], Cell] = {}
    rows = [r for r in analysis.TABLE1 if keys is None or r.key in keys]
    lat = h = g = 0.0
    for row in rows:
        inj = INJECTIONS[row.key]
        for mode in MODES:
            if log:
                log(f"table 1: {row.key} {mode.value}")
            tr, term, exact = run_cell(
                row.key,
                mode,
                inj.size,
                duration_s=duration_s,
                rate_hz=rate_hz,
                record_every_s=record_every_s,
                from_s=min(window_start_s, 0.1),
            )
            lat, h, g = tr.lat0, tr.h0, tr.g
            text = row.tins if mode is Mode.TINS else row.ains
            window = tr.time_s >= window_start_s - 1e-9
            cell = Cell(row.key, mode, text, exact, tr, term, window)
            if cell.is_zero:
                other = Mode.AINS if mode is Mode.TINS else Mode.TINS
                cell.reference_m = analysis.north_error(row.key, other.value, tr.time_s, exact, lat, g)
            else:
                if long_duration_s:
                    cell.long = long_run(
                        row.key, mode, duration_s=long_duration_s, rate_hz=long_rate_hz, record_every_s=2.0
                    )
                if linearity:
                    cell.linearity = linearity_check(cell, duration_s=min(10.0, duration_s), rate_hz=rate_hz)
            cells[(row.key, mode)] = cell
    result = Table1Result((window_start_s, duration_s), rate_hz, cells, lat, h, g)
    if nonlinear_example:
        key, mode, size = DESIGN_EXAMPLES[0]
        if log:
            log(f"table 1: {key} {mode.value} at the DESIGN's size {size}")
        tr, term, _ = run_cell(
            key, mode, size, duration_s=duration_s, rate_hz=rate_hz, record_every_s=1.0, from_s=window_start_s
        )
        result.nonlinear_example = {
            "key": key,
            "mode": mode.value,
            "size": size,
            "run_at_end_m": float(tr.north_m[-1]),
            "term_at_end_m": float(term[-1]),
            "rel_diff_at_end": float(relative_difference(tr.north_m, term)[-1]),
            "max_attitude_error_rad": float(np.max(tr.attitude_error_rad)),
        }
    return result
