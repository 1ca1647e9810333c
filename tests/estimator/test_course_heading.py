"""The GPS course over ground as a heading measurement (``recovery.course_heading_std_deg``,
estimator/aid_sources/course.py): its residual, its 1-sigma, its speed floor, its reset, and its place on the
compiled kernel's path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alphanav.estimator.aid_sources.course import heading_of
from alphanav.estimator.config import EstimatorConfig, InitConfig, RecoveryConfig
from alphanav.estimator.indices import EPS
from alphanav.estimator.kernel import load
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.rotation import qexp
from alphanav.estimator.samples import GpsFix
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate

from .helpers import LAT, LON, H


def _moving(yaw_deg: float, v_n: tuple[float, float, float], rate_z: float = 0.0) -> Estimator:
    """AINS with the course on (2 deg), started level at ``yaw_deg`` with velocity ``v_n`` and yaw rate ``rate_z``."""
    cfg = EstimatorConfig(mode=Mode.AINS, recovery=RecoveryConfig(course_heading_std_deg=2.0), kernel="numpy")
    q = qexp((0.0, 0.0, math.radians(yaw_deg)))
    s = InitialState(time=0.0, lat=LAT, lon=LON, height=H, v_eb_n=v_n, q_nb=q, omega_ib_b=(0.0, 0.0, rate_z))
    return Estimator(cfg, initial=s)


def _fix(v_n: tuple[float, float, float], vel_std: float = 0.1) -> GpsFix:
    return GpsFix(0.0, LAT, LON, H, 1.0, 2.0, v_eb_n=v_n, vel_std=vel_std)


def test_the_residual_is_the_heading_minus_the_course_and_selects_eps_d() -> None:
    est = _moving(40.0, (10.0, 10.0, 0.0))  # heading 40 deg, course 45 deg
    assert est.course is not None and est.nom is not None
    assert math.degrees(heading_of(est.nom)) == pytest.approx(40.0)
    m = est.course.measurement(_fix((10.0, 10.0, 0.0)), 0.0)
    assert m is not None
    assert math.degrees(float(m.z[0])) == pytest.approx(-5.0)
    assert m.H[0, EPS.stop - 1] == 1.0 and np.count_nonzero(m.H) == 1
    # 1-sigma: the configured 2 deg and the fix's velocity 1-sigma over its speed, in quadrature
    speed = math.hypot(10.0, 10.0)
    assert float(m.R[0, 0]) == pytest.approx(math.radians(2.0) ** 2 + (0.1 / speed) ** 2)


def test_the_course_is_moved_to_the_epoch_by_the_heading_rate_and_wraps() -> None:
    est = _moving(179.0, (-10.0, -0.1, 0.0), rate_z=0.5)  # course -179.4 deg: across the +-180 seam
    assert est.course is not None
    m = est.course.measurement(_fix((-10.0, -0.1, 0.0)), 0.1)  # 0.1 s old: the vehicle turned 2.86 deg since
    assert m is not None
    course = math.degrees(math.atan2(-0.1, -10.0)) + math.degrees(0.05)
    expected = (179.0 - course + 180.0) % 360.0 - 180.0
    assert math.degrees(float(m.z[0])) == pytest.approx(expected, abs=1e-6)
    assert abs(expected) < 5.0  # wrapped, not 358 deg


def test_slow_or_velocity_less_fixes_are_not_measured() -> None:
    est = _moving(0.0, (2.0, 0.0, 0.0))
    assert est.course is not None
    assert est.course.measurement(_fix((2.9, 0.0, 0.0)), 0.0) is None  # below course_min_speed_mps (3)
    assert est.course.measurement(GpsFix(0.0, LAT, LON, H, 1.0, 2.0), 0.0) is None
    assert Estimator(EstimatorConfig(mode=Mode.AINS)).course is None  # off by default


def test_persistent_rejection_turns_the_heading_onto_the_course() -> None:
    # a start 180 deg off on car-figure8: the course is rejected until the reset, then accepted
    res = simulate("car-figure8", duration_s=28.0, seed=3, rate_hz=100.0)
    t0 = 20.0
    k0 = int(np.searchsorted(res.truth.time, t0))
    yaw0 = math.degrees(float(res.truth.euler[k0, 2])) + 180.0
    ests = {}
    for path in ["numpy"] + (["c"] if load("auto")[0] is not None else []):
        cfg = EstimatorConfig(
            mode=Mode.AINS,
            init=InitConfig(heading_deg=yaw0),
            recovery=RecoveryConfig(course_heading_std_deg=2.0, enabled=False),  # the course alone resets
            kernel=path,
        )
        est = ests[path] = Estimator(cfg)
        for s in res.samples():
            if s.time >= t0:
                est.step(s)
    ref = ests["numpy"]
    c = ref.counters
    assert c["realigns.attitude.course"] == 1 and c["updates.course_heading.accepted"] > 25, c
    assert ref.nom is not None  # how close it gets: tests/integration/test_moving_start.py (AINS rows)
    if "c" in ests:  # the kernel's path takes the same numpy-side updates and reset
        got = ests["c"]
        assert got.counters == c and got.nom is not None
        np.testing.assert_allclose(got.nom.q_nb, ref.nom.q_nb, atol=1e-9)
