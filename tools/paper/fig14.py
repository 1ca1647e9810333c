"""Fig. 14 and eq. 16 (section 5.2): TINS, GFINS and AINS position errors with the paper's sensor biases.

Biases: accelerometer 5 mg, gyro 10 deg/h, angular accelerometer 50, 5 and 0.5 mrad/s^2, at rest, level,
heading north. The analytic curves are eq. 16. The GFINS curve of the estimator is a run of the GFINS mode with
the paper's 12-accelerometer array and 5 mg on its centre x accelerometer (:mod:`tools.paper.gfins_run`),
checked against eq. 16's structure with the biases the array's ``H^+`` gives (eq. 16's own GFINS line assumes
another reduction, see there). The TINS and AINS curves of the real estimator are runs with the biases on
body x (accelerometer, +) and body y (gyro and angular accelerometer, -): with these signs the two terms of each
line of eq. 16 add, as eq. 16 writes them (see :data:`tools.paper.table1.SIGN_NOTE`).

The paper's three statements, checked on the curves (:func:`statements`), with these definitions:

1. "Up to 1 s, all architecture position errors have the same order of magnitude": at every t <= 1 s the
   largest of the five curves is less than 10 times the smallest.
2. "After 2 s, the TINS produced the lowest position error": TINS is below every other curve at every
   t >= 2 s of the span (and the time after which it stays lowest is reported).
3. "At the end of the simulation time, only the AINS with bias value of 0.5 mrad/s^2 has the same order of
   error": at the end of the span, the 0.5 mrad/s^2 AINS is less than 10 times TINS, and every other curve is at
   least 10 times TINS (the spans for which this holds are reported too).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alphanav.estimator import analysis
from alphanav.estimator.accel_array import AccelArray, paper_12
from alphanav.estimator.state import Mode
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GyroErrors, SensorErrors

from .gfins_run import BIAS_ACCELEROMETER, analytic_north, run_north_gfins
from .stationary import Array, NorthTrace, run_north
from .table1 import DPH, G0, relative_difference

ACCEL_BIAS_MG = 5.0
GYRO_BIAS_DPH = 10.0
ANGULAR_ACCEL_BIASES_MRADPS2 = (50.0, 5.0, 0.5)
#: Below this ratio two curves are "of the same order of magnitude".
ORDER = 10.0


def curve_names() -> list[str]:
    """Curve names, in the order of the figure's legend."""
    return ["TINS", "GFINS", *(ains_name(b) for b in ANGULAR_ACCEL_BIASES_MRADPS2)]


def ains_name(bias_mradps2: float) -> str:
    return f"AINS {bias_mradps2:g} mrad/s^2"


def analytic_curves(t: Array, g: float) -> dict[str, Array]:
    """Eq. 16 at times ``t`` (s) with gravity ``g`` (m/s^2), m."""
    b_a, b_g = ACCEL_BIAS_MG * 1e-3 * G0, GYRO_BIAS_DPH * DPH
    out: dict[str, Array] = {}
    for b in ANGULAR_ACCEL_BIASES_MRADPS2:
        e = analysis.eq16(t, b_a, b_g, b * 1e-3, g)
        out.setdefault("TINS", e["TINS"])
        out.setdefault("GFINS", e["GFINS"])
        out[ains_name(b)] = e["AINS"]
    return {k: out[k] for k in curve_names()}


def simulated_runs(
    *, span_s: float, rate_hz: float = 1000.0, record_every_s: float = 0.01, log: Callable[[str], None] | None = None
) -> dict[str, NorthTrace]:
    """Runs of the real estimator: TINS and the three AINS, north error from ``record_every_s`` to ``span_s``."""
    accel = AccelErrors(bias_mg=(ACCEL_BIAS_MG, 0.0, 0.0))
    runs: dict[str, tuple[Mode, SensorErrors]] = {
        "TINS": (Mode.TINS, SensorErrors(accel=accel, gyro=GyroErrors(bias_dph=(0.0, -GYRO_BIAS_DPH, 0.0))))
    }
    for b in ANGULAR_ACCEL_BIASES_MRADPS2:
        ang = AngularAccelErrors(bias_mradps2=(0.0, -b, 0.0))
        runs[ains_name(b)] = (Mode.AINS, SensorErrors(accel=accel, angular_accel=ang))
    out = {}
    if log:
        log("fig. 14: GFINS (paper-12 array, 1 m arms)")
    out["GFINS"], _ = run_north_gfins(
        _gfins_bias(), duration_s=span_s, rate_hz=rate_hz, record_every_s=record_every_s, record_from_s=record_every_s
    )
    for name, (mode, errors) in runs.items():
        if log:
            log(f"fig. 14: {name}")
        out[name] = run_north(
            mode,
            errors=errors,
            duration_s=span_s,
            rate_hz=rate_hz,
            record_every_s=record_every_s,
            record_from_s=record_every_s,
        )
    return out


def _gfins_bias() -> Array:
    """The 12 accelerometers' biases of the GFINS run, m/s^2: 5 mg on :data:`BIAS_ACCELEROMETER`."""
    b = np.zeros(12)
    b[BIAS_ACCELEROMETER] = ACCEL_BIAS_MG * 1e-3 * G0
    return b


def _first_time_from_which(t: Array, ok: NDArray[np.bool_]) -> float | None:
    """The earliest time after which ``ok`` holds at every later sample (None if not at the last one)."""
    if not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    return float(t[0]) if bad.size == 0 else float(t[bad[-1] + 1])


def statements(t: Array, curves: dict[str, Array], *, up_to_s: float = 1.0, after_s: float = 2.0) -> dict[str, Any]:
    """The paper's three statements on ``curves`` (positive, m) at times ``t`` (module docstring)."""
    names = list(curves)
    Y = np.abs(np.vstack([curves[n] for n in names]))
    tins = Y[names.index("TINS")]
    others = [n for n in names if n != "TINS"]

    early = t <= up_to_s + 1e-9
    ratio = Y[:, early].max(axis=0) / Y[:, early].min(axis=0)
    k = int(np.argmax(ratio))
    s1 = {
        "statement": "up to 1 s all architectures have the same order of magnitude",
        "definition": f"max/min of the five curves < {ORDER:g} at every t <= {up_to_s:g} s",
        "holds": bool(np.all(ratio < ORDER)),
        "max_ratio": float(ratio[k]),
        "max_ratio_at_s": float(t[early][k]),
        "ratio_at_1s": float(ratio[-1]),
    }

    lowest = np.all(tins[None, :] < Y[[names.index(n) for n in others]], axis=0)
    late = t >= after_s - 1e-9
    s2 = {
        "statement": "after 2 s TINS has the lowest position error",
        "definition": f"TINS below every other curve at every t >= {after_s:g} s",
        "holds": bool(np.all(lowest[late])),
        "tins_lowest_from_s": _first_time_from_which(t, lowest),
    }

    end = {n: float(curves[n][-1] / tins[-1]) for n in others}
    small = ains_name(min(ANGULAR_ACCEL_BIASES_MRADPS2))
    holds3 = end[small] < ORDER and all(v >= ORDER for n, v in end.items() if n != small)
    s3 = {
        "statement": "at the end only the 0.5 mrad/s^2 AINS is of the order of TINS",
        "definition": (
            f"at the end ({t[-1]:g} s): 0.5 mrad/s^2 AINS < {ORDER:g} x TINS, every other >= {ORDER:g} x TINS"
        ),
        "holds": bool(holds3),
        "ratios_to_tins_at_end": end,
        "within_an_order": [n for n, v in end.items() if v < ORDER],
    }
    return {"same_order_up_to_1s": s1, "tins_lowest_after_2s": s2, "only_smallest_ains_near_tins_at_end": s3}


def statement3_spans(g: float, *, t_max_s: float = 100.0, step_s: float = 0.01) -> list[tuple[float, float]]:
    """Span ends (s) for which statement 3 holds on the analytic curves: intervals ``[from, to]``."""
    t = np.arange(1, round(t_max_s / step_s) + 1, dtype=np.float64) * step_s
    c = analytic_curves(t, g)
    small = ains_name(min(ANGULAR_ACCEL_BIASES_MRADPS2))
    ok = c[small] / c["TINS"] < ORDER
    for n in c:
        if n not in ("TINS", small):
            ok &= c[n] / c["TINS"] >= ORDER
    spans, start = [], None
    for ti, o in zip(t.tolist(), ok.tolist(), strict=True):
        if o and start is None:
            start = ti
        if not o and start is not None:
            spans.append((start, round(ti - step_s, 6)))
            start = None
    if start is not None:
        spans.append((start, float(t[-1])))
    return spans


@dataclass
class Fig14Result:
    t: Array
    analytic: dict[str, Array]
    simulated: dict[str, NorthTrace]
    g: float
    #: Eq. 16's structure with the biases H^+ gives the GFINS run (what that run is checked against), m.
    gfins_reference: Array | None = None

    def simulated_curves(self) -> dict[str, Array]:
        """The runs (the GFINS curve the analytic one where no GFINS run is given)."""
        out = {n: np.abs(tr.north_m) for n, tr in self.simulated.items()}
        out.setdefault("GFINS", self.analytic["GFINS"])
        return {n: out[n] for n in curve_names()}

    def to_dict(self) -> dict[str, Any]:
        sim: dict[str, Any] = {}
        for name, tr in self.simulated.items():
            gf = name == "GFINS" and self.gfins_reference is not None
            ref = self.gfins_reference if gf and self.gfins_reference is not None else self.analytic[name]
            rd = relative_difference(tr.north_m, ref)
            over = np.nonzero(rd > 0.02)[0]
            if gf:
                sim[name] = {
                    "reference": "eq. 16 structure, t^2/2 b_fN + g t^4/24 b_alphaE, with the H^+ biases",
                    "reference_at_end_m": float(abs(ref[-1])),
                    "run_over_eq16_at_end": float(abs(tr.north_m[-1]) / self.analytic[name][-1]),
                }
            sim[name] = sim.get(name, {}) | {
                "run_at_end_m": float(abs(tr.north_m[-1])),
                "eq16_at_end_m": float(self.analytic[name][-1]),
                "rel_diff_at_end": float(rd[-1]),
                "worst_rel_diff": float(np.max(rd)),
                "rel_diff_exceeds_2pct_at_s": float(tr.time_s[over[0]]) if over.size else None,
                "attitude_error_at_end_rad": float(tr.attitude_error_rad[-1]),
            }
        checkpoints = [t for t in (0.1, 1.0, 2.0, 5.0, 10.0) if t <= self.t[-1] + 1e-9]
        idx = [int(np.argmin(np.abs(self.t - c))) for c in checkpoints]
        return {
            "biases": {
                "accel_mg": ACCEL_BIAS_MG,
                "gyro_dph": GYRO_BIAS_DPH,
                "angular_accel_mradps2": list(ANGULAR_ACCEL_BIASES_MRADPS2),
            },
            "span_s": [float(self.t[0]), float(self.t[-1])],
            "g_mps2": self.g,
            "eq16_m": {
                f"{c:g}s": {n: float(v[i]) for n, v in self.analytic.items()}
                for c, i in zip(checkpoints, idx, strict=True)
            },
            "simulated_vs_eq16": sim,
            "statements_eq16": statements(self.t, self.analytic),
            "statements_simulated": statements(self.t, self.simulated_curves()),
            "statement3_holds_for_span_ends_s": statement3_spans(self.g),
        }


def reproduce_fig14(
    *,
    span_s: float = 10.0,
    rate_hz: float = 1000.0,
    record_every_s: float = 0.01,
    log: Callable[[str], None] | None = None,
) -> Fig14Result:
    """Eq. 16 and the runs on the same time grid (``record_every_s`` to ``span_s``)."""
    sim = simulated_runs(span_s=span_s, rate_hz=rate_hz, record_every_s=record_every_s, log=log)
    tins = sim["TINS"]
    t = tins.time_s
    if any(tr.time_s.shape != t.shape or not np.allclose(tr.time_s, t) for tr in sim.values()):
        raise RuntimeError("the runs of fig. 14 did not record at the same times")
    if not math.isclose(float(t[-1]), span_s, abs_tol=1e-6):
        raise RuntimeError(f"the runs of fig. 14 end at {t[-1]} s, not {span_s} s")
    ref = analytic_north(t, AccelArray(paper_12(1.0)), _gfins_bias(), tins.g)
    return Fig14Result(t=t, analytic=analytic_curves(t, tins.g), simulated=sim, g=tins.g, gfins_reference=ref)
