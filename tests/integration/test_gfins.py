"""GFINS end to end on the simulator: the ideal array reproduces the truth (eq. 2-7), eq. 4-6 recover alpha and f
to rounding, bad geometries are refused at load (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.estimator import earth
from alphanav.estimator.accel_array import AccelArray, ArrayConfig, ArrayGeometryError, cube_6, paper_12
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.samples import AngularRate
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.accel_array import array_samples, geometry, ideal_measurements
from alphanav.tools.sim.scenarios import SCENARIOS


def _initial(res) -> InitialState:
    tr = res.truth
    return InitialState(
        time=float(tr.time[0]),
        lat=float(tr.lat[0]),
        lon=float(tr.lon[0]),
        height=float(tr.h[0]),
        v_eb_n=tuple(tr.v_eb_n[0].tolist()),
        q_nb=tuple(tr.q_nb[0].tolist()),
        omega_ib_b=tuple(tr.omega_ib_b[0].tolist()),
        f_ib_b=tuple(tr.f_ib_b[0].tolist()),
        alpha_ib_b=tuple(tr.alpha_ib_b[0].tolist()),
    )


@pytest.mark.parametrize(
    ("geom", "scenario", "duration", "limit_m"),
    [("paper-12", "car-figure8", 30.0, 1.0), ("cube-6", "drone-race", 20.0, 1.0)],
)
def test_ideal_array_integrates_to_the_truth(geom: str, scenario: str, duration: float, limit_m: float) -> None:
    """The AINS bounds of tests/integration/test_sim_mechanization.py."""
    res = simulate(scenario, duration_s=duration, seed=1, grade="ideal", rate_hz=1000.0)
    cfg = geometry(geom)
    arr = AccelArray(cfg)
    t0 = float(res.truth.time[0])
    est = Estimator(EstimatorConfig(mode=Mode.GFINS, use_gps=False, accel_array=cfg), initial=_initial(res))
    last = None
    for s in array_samples(res, arr, ideal=True, gps=False):
        if s.time <= t0:
            continue
        last = est.step(s) or last
    assert last is not None
    tr = res.truth
    err = earth.ned_offset(float(tr.lat[-1]), float(tr.lon[-1]), float(tr.h[-1]), last.lat, last.lon, last.height)
    assert last.time == pytest.approx(float(tr.time[-1]))
    assert np.linalg.norm(err) < limit_m, f"{geom} {scenario}: {np.linalg.norm(err):.3f} m after {duration} s"
    # the rate of the centripetal term is predicted over each step: its error stays below 1e-3 rad/s (measured
    # 1e-4 on drone-race's 10 rad/s turns after 20 s)
    assert np.allclose(last.omega_ib_b, tr.omega_ib_b[-1], atol=1e-3)


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
@pytest.mark.parametrize("geom", [paper_12(1.0), paper_12(0.1), cube_6(0.05)], ids=lambda g: g.name)
def test_eq4_to_6_recover_alpha_and_f_to_rounding(scenario: str, geom: ArrayConfig) -> None:
    res = simulate(scenario, duration_s=5.0, seed=2, grade="ideal", rate_hz=50.0)
    arr = AccelArray(geom)
    tr = res.truth
    y = ideal_measurements(res, arr)
    for k in range(y.shape[0]):
        alpha, f = arr.solve(tuple(y[k].tolist()), tuple(tr.omega_ib_b[k].tolist()))
        scale = 1.0 + float(np.max(np.abs(y[k])))
        np.testing.assert_allclose(alpha, tr.alpha_ib_b[k], rtol=0, atol=1e-13 * scale * arr.amp_alpha.max() * 10)
        np.testing.assert_allclose(f, tr.f_ib_b[k], rtol=0, atol=1e-13 * scale * 10)


def test_a_rank_deficient_geometry_is_refused_at_load() -> None:
    # six accelerometers at one point: no lever arm, no angular acceleration
    one_point = ArrayConfig.from_triads([(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)], name="one point")
    with pytest.raises(ArrayGeometryError, match=r"rank 3 < 6"):
        EstimatorConfig(mode=Mode.GFINS, accel_array=one_point)
    # all axes along x in the plane z = 1: alpha_y and f_x give the same column, alpha_z another: rank 2
    flat = ArrayConfig(tuple((float(k), float(k * k), 1.0) for k in range(6)), ((1.0, 0.0, 0.0),) * 6)  # type: ignore[arg-type]
    with pytest.raises(ArrayGeometryError, match=r"rank 2 < 6"):
        AccelArray(flat)


def test_a_badly_conditioned_geometry_is_refused_with_its_number_and_the_bound() -> None:
    tiny = paper_12(1e-5)  # a 10 um arm: cond(H) about 2e5
    with pytest.raises(ArrayGeometryError, match=r"condition number \d.*> bound 1e\+04"):
        AccelArray(tiny)
    with pytest.raises(ArrayGeometryError, match="at least 6"):
        ArrayConfig(((0.0, 0.0, 0.0),) * 5, ((1.0, 0.0, 0.0),) * 5)
    with pytest.raises(ValueError, match="needs accel_array"):
        EstimatorConfig(mode=Mode.GFINS)


def test_each_geometry_states_its_noise_amplification() -> None:
    a = AccelArray(paper_12(1.0))
    # four triads: f from the four x-accelerometers and the arm terms, alpha from arm differences of 1 m
    assert a.amp_alpha == pytest.approx([np.sqrt(0.7)] * 3)
    assert "cond(H) 2.24" in a.describe() and "noise amplification" in a.describe()
    c = AccelArray(cube_6(0.05))
    assert c.amp_alpha == pytest.approx([1.0 / 0.05 / np.sqrt(2.0)] * 3)
    assert c.max_correlation < 1e-12


def test_gfins_plus_gyro_is_aains_with_the_derived_angular_acceleration() -> None:
    """AAINS with an array: the derived alpha and f drive it, the gyro is its eq. 13 measurement (ideal: truth)."""
    res = simulate("drone-race", duration_s=10.0, seed=1, grade="ideal", rate_hz=1000.0)
    cfg = geometry("paper-12")
    arr = AccelArray(cfg)
    t0 = float(res.truth.time[0])
    est = Estimator(EstimatorConfig(mode=Mode.AAINS, use_gps=False, accel_array=cfg), initial=_initial(res))
    gyro = [s for s in res.samples(ideal=True) if isinstance(s, AngularRate)]
    samples = sorted(
        array_samples(res, arr, ideal=True, gps=False) + gyro, key=lambda s: (s.time, isinstance(s, AngularRate))
    )
    last = None
    for s in samples:
        if s.time > t0:
            last = est.step(s) or last
    assert last is not None
    c = est.counters
    assert c["updates.gyro.accepted"] > 4000 and c.get("updates.gyro.rejected", 0) == 0
    tr = res.truth
    err = earth.ned_offset(float(tr.lat[-1]), float(tr.lon[-1]), float(tr.h[-1]), last.lat, last.lon, last.height)
    assert np.linalg.norm(err) < 0.1
    assert np.allclose(last.omega_ib_b, tr.omega_ib_b[-1], atol=1e-5)


def test_the_array_runs_on_the_numpy_path_and_kernel_c_is_refused() -> None:
    cfg = paper_12(1.0)
    est = Estimator(EstimatorConfig(mode=Mode.GFINS, accel_array=cfg))
    assert est.kernel_status.backend == "numpy" and "accelerometer array" in est.kernel_status.reason
    with pytest.raises(ValueError, match="no accelerometer-array"):
        Estimator(EstimatorConfig(mode=Mode.GFINS, accel_array=cfg, kernel="c"))


def test_a_large_gyro_free_rate_error_stays_consistent_through_the_turn() -> None:
    """The run that broke the Monte Carlo consistency (docs/gfins.md, "Consistency"): 2 mg accelerometers on the
    paper's array, seed 1001, whose derived angular-acceleration bias builds a 0.2 rad/s rate error and a 50 deg
    heading error by 8 s on car-figure8. Without the centripetal term's second-order spread the turn after
    8 s overshot the heading to -44 deg with the rate error at 9.7 sigma (attitude NEES peak 122); with its spread
    the peak is 10.5 (a 3-dof chi-square is above 16.3 one time in 1000)."""
    from alphanav.tools.bench.consistency import one_run

    r = one_run(Mode.GFINS, "car-figure8", 10.0, 1001, accel=(2.0, 60.0))
    peak = r.nees.max(axis=0)
    assert peak[2] < 20.0, f"attitude NEES peak {peak[2]:.3g}"
    assert peak[0] < 20.0 and peak[1] < 20.0, f"position, velocity NEES peaks {peak[:2]}"
    assert np.max(np.abs(r.attitude_z)) < 4.0, f"attitude error up to {np.max(np.abs(r.attitude_z)):.3g} sigma"
