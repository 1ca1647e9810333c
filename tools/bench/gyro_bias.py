"""AAINS-21 / AAINS-18 / TINS on the same biased-gyro data, aided and through a GPS outage (issue 14's figures).

``python -m alphanav.tools.bench.gyro_bias [--outage-s 30] [--biases 0,10,1000]`` prints one table row per mode and
gyro bias. The data: car-figure8 at 250 Hz, industrial noise and turn-on biases the filter models, GPS 1 m / 0.05
m/s, plus a constant gyro bias of ``(b, -b, -b)`` deg/h (1,000 deg/h is 0.28 deg/s, a consumer gyro; the issue's
independent-data case). The estimator starts on the truth with the initial sigmas of its configuration, its bias
1-sigma values those that cover the simulated biases (:func:`alphanav.tools.sim.tuning.init_config`: a gyro bias
1-sigma of ``b``). Each row gives:

- the horizontal and attitude RMS while aided, from ``settle_s`` to the outage;
- in the outage (GPS off from ``outage_start_s`` for ``outage_s``): the horizontal and attitude error at its end,
  the horizontal 3-sigma the estimator claims there, and the error over its 1-sigma (a consistent filter is near
  1-2; far above 3 it is over-confident, far below 1 pessimistic).

The same function serves the tests (tests/integration/gyro_bias_runs.py, tests/integration/test_gyro_bias_states.py).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig, InitConfig
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.rotation import quat_to_dcm
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GpsErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.tuning import init_config, noise_config


@dataclass(frozen=True)
class BiasRun:
    """One run; the outage fields are None without an outage."""

    horizontal_rms_m: float
    attitude_rms_deg: float
    gyro_bias_b: tuple[float, float, float]
    gyro_bias_std_b: tuple[float, float, float] | None
    health_seen: int
    counters: dict[str, int]
    outage_horizontal_m: float | None = None  # at the end of the outage
    outage_horizontal_std_m: float | None = None  # the estimator's horizontal 1-sigma there, sqrt(P_NN + P_EE)
    outage_attitude_deg: float | None = None  # at the end of the outage


def errors_with_gyro_bias(bias_dph: float, outages: tuple[tuple[float, float], ...] = ()) -> SensorErrors:
    return SensorErrors(
        accel=AccelErrors(bias_turn_on_std_mg=2.0, noise_density_ug_rthz=60.0),
        gyro=GyroErrors(noise_density_dps_rthz=0.005, bias_dph=(bias_dph, -bias_dph, -bias_dph)),
        angular_accel=AngularAccelErrors(bias_turn_on_std_mradps2=5.0, noise_density_radps2_rthz=0.003),
        gps=GpsErrors(
            position_noise_ne_m=1.0, position_noise_d_m=2.0, velocity_noise_mps=0.05, latency_ms=50.0, outages=outages
        ),
    )


def _attitude_error(q_est: tuple[float, ...], q_true: np.ndarray) -> float:
    """Angle of the attitude error, rad."""
    E = quat_to_dcm(np.array(q_est)) @ quat_to_dcm(q_true).T
    return math.acos(max(-1.0, min(1.0, (float(np.trace(E)) - 1.0) / 2.0)))


def run(
    mode: Mode,
    bias_dph: float,
    *,
    gyro_bias_states: bool = False,
    duration_s: float = 30.0,
    rate_hz: float = 250.0,
    settle_s: float = 10.0,
    seed: int = 4,
    init: InitConfig | None = None,
    outage: tuple[float, float] | None = None,
) -> BiasRun:
    """``outage = (start_s, duration_s)`` turns GPS off then; the aided RMS is taken before it, and the run must
    last past its end."""
    errors = errors_with_gyro_bias(bias_dph, (outage,) if outage is not None else ())
    res = simulate("car-figure8", duration_s=duration_s, seed=seed, errors=errors, rate_hz=rate_hz)
    tr = res.truth
    base = InitConfig(position_std_m=3.0, velocity_std_mps=0.2, level_std_deg=0.2, heading_std_deg=1.0)
    cfg = EstimatorConfig(
        mode=mode,
        noise=noise_config(errors, rate_hz),
        init=init or init_config(errors, base),
        gyro_bias_states=gyro_bias_states,
    )
    est = Estimator(
        cfg,
        initial=res.initial_state(),
    )
    aided_until = outage[0] if outage is not None else math.inf
    outage_end = outage[0] + outage[1] if outage is not None else math.inf
    if outage is not None and outage_end >= duration_s:
        raise ValueError(f"the outage {outage} must end before the run's {duration_s} s")
    index = {round(t * 1e6): i for i, t in enumerate(tr.time.tolist())}
    h2: list[float] = []
    a2: list[float] = []
    seen = 0
    st = None
    at_end: tuple[float, float, float] | None = None
    for s in res.samples():
        if s.time <= tr.time[0]:
            continue
        out = est.step(s)
        if out is None:
            continue
        st = out
        seen |= st.health
        if st.time < settle_s or (aided_until <= st.time and at_end is not None):
            continue
        i = index[round(st.time * 1e6)]
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st.lat, st.lon, st.height)
        if st.time < aided_until:
            h2.append(dp[0] ** 2 + dp[1] ** 2)
            a2.append(_attitude_error(st.q_nb, tr.q_nb[i]) ** 2)
        elif st.time >= outage_end:  # the last epoch before the first fix after the outage is fused
            sn, se, _ = st.std_of("dp_n")
            at_end = (math.hypot(dp[0], dp[1]), math.hypot(sn, se), _attitude_error(st.q_nb, tr.q_nb[i]))
    assert st is not None
    return BiasRun(
        horizontal_rms_m=math.sqrt(float(np.mean(h2))),
        attitude_rms_deg=math.degrees(math.sqrt(float(np.mean(a2)))),
        gyro_bias_b=st.gyro_bias_b,
        gyro_bias_std_b=st.gyro_bias_std_b,
        health_seen=seen,
        counters=est.counters,
        outage_horizontal_m=at_end[0] if at_end else None,
        outage_horizontal_std_m=at_end[1] if at_end else None,
        outage_attitude_deg=math.degrees(at_end[2]) if at_end else None,
    )


#: (label, mode, gyro_bias_states) of the table's rows
MODELS = (("AAINS-21", Mode.AAINS, True), ("AAINS-18", Mode.AAINS, False), ("TINS", Mode.TINS, False))


def outage_rows(
    biases_dph: tuple[float, ...], outage_s: float, *, outage_start_s: float = 30.0, rate_hz: float = 250.0
) -> list[dict[str, Any]]:
    """Every model at every bias with a GPS outage of ``outage_s`` (s) from ``outage_start_s``: one dict per run
    (``bias_dph``, ``model``, the aided RMS, the outage figures; see the module docstring)."""
    out: list[dict[str, Any]] = []
    for b in biases_dph:
        for label, mode, gbs in MODELS:
            r = run(
                mode,
                b,
                gyro_bias_states=gbs,
                duration_s=outage_start_s + outage_s + 1.0,
                rate_hz=rate_hz,
                settle_s=min(10.0, outage_start_s / 2.0),
                outage=(outage_start_s, outage_s),
            )
            assert r.outage_horizontal_m is not None and r.outage_horizontal_std_m is not None
            out.append(
                {
                    "bias_dph": b,
                    "model": label,
                    "horizontal_rms_m": r.horizontal_rms_m,
                    "attitude_rms_deg": r.attitude_rms_deg,
                    "outage_s": outage_s,
                    "outage_horizontal_m": r.outage_horizontal_m,
                    "outage_horizontal_3sigma_m": 3.0 * r.outage_horizontal_std_m,
                    "outage_error_over_sigma": r.outage_horizontal_m / r.outage_horizontal_std_m,
                    "outage_attitude_deg": r.outage_attitude_deg,
                }
            )
    return out


def table(rows: list[dict[str, Any]]) -> list[str]:
    """The Markdown table of :func:`outage_rows`."""
    outage_s = rows[0]["outage_s"] if rows else 0.0
    lines = [
        f"| gyro bias | model | aided horizontal / attitude RMS | after {outage_s:g} s outage: horizontal (3-sigma) "
        "| error / sigma | attitude |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['bias_dph']:,.0f} deg/h | {r['model']} "
            f"| {r['horizontal_rms_m']:.3f} m / {r['attitude_rms_deg']:.3f} deg "
            f"| {r['outage_horizontal_m']:.2f} m ({r['outage_horizontal_3sigma_m']:.2f} m) "
            f"| {r['outage_error_over_sigma']:.2f} | {r['outage_attitude_deg']:.3f} deg |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m alphanav.tools.bench.gyro_bias", description=__doc__.split("\n")[0])
    p.add_argument("--outage-s", type=float, default=30.0, help="GPS outage length, s (from 30 s)")
    p.add_argument("--biases", default="0,10,1000", help="comma-separated constant gyro biases, deg/h")
    a = p.parse_args(argv)
    biases = tuple(float(x) for x in a.biases.split(","))
    print("\n".join(table(outage_rows(biases, a.outage_s))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
