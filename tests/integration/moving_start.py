"""A start in motion: the estimator, at its default configuration, fed a simulated run from a point mid-manoeuvre.

The simulator runs from 0 s; the estimator sees only the samples from ``t0`` on (a daemon started, or restarted,
while the vehicle moves), aligns by itself (levelling window, position from the first GPS fix) with the heading of
its configuration set ``heading_error_deg`` off the true heading at ``t0``. Errors are recorded once a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate


@dataclass(frozen=True)
class MovingStart:
    times_s: np.ndarray  # since t0
    horizontal_m: np.ndarray
    heading_deg: np.ndarray  # absolute heading error
    heading_std_deg: np.ndarray  # the estimator's 1-sigma of its heading (eps_D)
    counters: dict[str, int]
    health_seen: int


def _yaw(q: np.ndarray) -> float:
    w, x, y, z = q.tolist()
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def run(
    mode: Mode,
    scenario: str,
    t0: float,
    heading_error_deg: float,
    *,
    duration_s: float = 30.0,
    rate_hz: float = 100.0,
    grade: str | None = None,
    config: EstimatorConfig | None = None,
    seed: int = 3,
) -> MovingStart:
    res = simulate(scenario, duration_s=t0 + duration_s, seed=seed, grade=grade, rate_hz=rate_hz)
    tr = res.truth
    k0 = int(np.searchsorted(tr.time, t0))
    base = config or EstimatorConfig()
    heading = math.degrees(_yaw(tr.q_nb[k0])) + heading_error_deg
    cfg = replace(base, mode=mode, init=replace(base.init, heading_deg=heading))
    cfg = replace(cfg, noise=replace(cfg.noise, gyro_rate_hz=rate_hz))
    est = Estimator(cfg)
    times, hor, head, head_sd = [], [], [], []
    seen = 0
    next_t = t0
    for s in res.samples():
        if s.time < t0:
            continue
        st = est.step(s)
        if st is None:
            continue
        seen |= st.health
        if st.time < next_t:
            continue
        next_t += 1.0
        i = min(int(np.searchsorted(tr.time, st.time)), tr.time.size - 1)  # the truth at the state's time
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st.lat, st.lon, st.height)
        times.append(st.time - t0)
        hor.append(math.hypot(dp[0], dp[1]))
        d = math.degrees(st.euler()[2] - _yaw(tr.q_nb[i]))
        head.append(abs((d + 180.0) % 360.0 - 180.0))
        head_sd.append(math.degrees(st.std_of("eps_n")[2]))
    return MovingStart(np.array(times), np.array(hor), np.array(head), np.array(head_sd), est.counters, seen)
