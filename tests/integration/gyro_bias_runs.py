"""Runs of the estimator on car-figure8 with a constant gyro bias, shared by the gyro-bias tests and the bench.

The sensors are industrial-grade noise and turn-on biases the filter models, plus a constant gyro bias of
``(b, -b, -b)`` deg/h (the issue's independent-data case used +-1000 deg/h, a consumer gyro's 0.28 deg/s). The
estimator starts on the truth with the initial sigmas of its configuration; errors are judged after ``settle_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig, InitConfig
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.rotation import quat_to_dcm
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GpsErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.tuning import init_config, noise_config


@dataclass(frozen=True)
class BiasRun:
    horizontal_rms_m: float
    attitude_rms_deg: float
    gyro_bias_b: tuple[float, float, float]
    gyro_bias_std_b: tuple[float, float, float] | None
    health_seen: int
    counters: dict[str, int]


def errors_with_gyro_bias(bias_dph: float) -> SensorErrors:
    return SensorErrors(
        accel=AccelErrors(bias_turn_on_std_mg=2.0, noise_density_ug_rthz=60.0),
        gyro=GyroErrors(noise_density_dps_rthz=0.005, bias_dph=(bias_dph, -bias_dph, -bias_dph)),
        angular_accel=AngularAccelErrors(bias_turn_on_std_mradps2=5.0, noise_density_radps2_rthz=0.003),
        gps=GpsErrors(position_noise_ne_m=1.0, position_noise_d_m=2.0, velocity_noise_mps=0.05, latency_ms=50.0),
    )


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
) -> BiasRun:
    errors = errors_with_gyro_bias(bias_dph)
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
        initial=InitialState(
            time=float(tr.time[0]),
            lat=float(tr.lat[0]),
            lon=float(tr.lon[0]),
            height=float(tr.h[0]),
            v_eb_n=tuple(tr.v_eb_n[0].tolist()),
            q_nb=tuple(tr.q_nb[0].tolist()),
            omega_ib_b=tuple(tr.omega_ib_b[0].tolist()),
        ),
    )
    index = {round(t * 1e6): i for i, t in enumerate(tr.time.tolist())}
    h2: list[float] = []
    a2: list[float] = []
    seen = 0
    st = None
    for s in res.samples():
        if s.time <= tr.time[0]:
            continue
        out = est.step(s)
        if out is None:
            continue
        st = out
        seen |= st.health
        if st.time < settle_s:
            continue
        i = index[round(st.time * 1e6)]
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st.lat, st.lon, st.height)
        h2.append(dp[0] ** 2 + dp[1] ** 2)
        E = quat_to_dcm(np.array(st.q_nb)) @ quat_to_dcm(tr.q_nb[i]).T
        a2.append(math.acos(max(-1.0, min(1.0, (float(np.trace(E)) - 1.0) / 2.0))) ** 2)
    assert st is not None
    return BiasRun(
        horizontal_rms_m=math.sqrt(float(np.mean(h2))),
        attitude_rms_deg=math.degrees(math.sqrt(float(np.mean(a2)))),
        gyro_bias_b=st.gyro_bias_b,
        gyro_bias_std_b=st.gyro_bias_std_b,
        health_seen=seen,
        counters=est.counters,
    )
