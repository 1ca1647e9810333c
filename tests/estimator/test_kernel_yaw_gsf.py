"""The recovery's yaw filters in C (estimator/kernel/yaw_gsf.c) against the numpy reference (estimator/yaw_gsf.py).

Side by side on the same inputs (the simulator's sensor outputs, stepped at 100 Hz with every GPS velocity fused,
as tests/estimator/test_yaw_gsf.py feeds the bank): after every step, each model's state ``X``, covariance ``P``
and weight, the AHRS (``C0``, the models' yaw offsets, the gyro bias), the composite yaw and its variance, the
attitude, ``converged`` and the reset count. Stated tolerance: 1e-12 absolute on every number (a BLAS other than
the one the C follows, e.g. aarch64's, sums its 2- and 3-term products in another order, one unit in the last
place); measured here (numpy 2.4 x86_64 wheels, OpenBLAS): identical, every bit.
Scenarios: a car started mid-figure-eight at a 135 deg heading (converges), a racing drone with flips (the bank
collapses and starts again, many times), inconsistent velocities (the collapse path) and the AHRS's 64-step
renormalization (in numpy on both sides) in all of them.

In the estimator (both paths, ``ALPHANAV_KERNEL``), a start in motion with a 180 deg heading error: the recovery's
decisions (attitude resets and their times, every counter, the health bits of every state) are equal; the banks at
every fix within 1e-9 of each other (their inputs are the two paths' states, which differ by the kernel's rounding:
measured 9e-14 at most, TINS drone-race).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from alphanav.estimator import kernel
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.health import Health
from alphanav.estimator.kernel import ENV_VAR
from alphanav.estimator.kernel.gsf import KernelAttitudeRecovery, KernelYawGsf
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.recovery import AttitudeRecovery
from alphanav.estimator.samples import GpsFix
from alphanav.estimator.state import Mode
from alphanav.estimator.yaw_gsf import YawGsf
from alphanav.tools.sim import simulate

MOD, REASON = kernel._import()
pytestmark = pytest.mark.skipif(MOD is None, reason=REASON)

TOL = 1e-12
RATE_HZ = 200.0


def _compare(a: YawGsf, b: KernelYawGsf, where: str) -> float:
    """Every number of both banks within TOL (inf and NaN where the reference has them); returns the largest
    difference."""
    worst = 0.0
    pairs = {
        "X": (a.X, b.X),
        "P": (a.P, b.P),
        "weights": (a.weights, b.weights),
        "C0": (a._C0, b._C0),
        "psi": (a._psi, b._psi),
        "gyro_bias_b": (a.gyro_bias_b, b.gyro_bias_b),
        "yaw": (a.yaw, b.yaw),
        "yaw_var": (a.yaw_var, b.yaw_var),
    }
    for name, (ref, got) in pairs.items():
        x, y = np.asarray(ref, dtype=float), np.asarray(got, dtype=float)
        finite = np.isfinite(x)
        assert np.array_equal(finite, np.isfinite(y)), f"{name} at {where}: {x} vs {y}"
        d = float(np.max(np.abs(x[finite] - y[finite]), initial=0.0))
        assert d <= TOL, f"{name} at {where}: differs by {d}"
        worst = max(worst, d)
    assert a.converged == b.converged and a.resets == b.resets and a._steps == b._steps, where
    if a.converged:
        d = float(np.max(np.abs(np.subtract(a.attitude(), b.attitude()))))
        assert d <= TOL, f"attitude at {where}: differs by {d}"
        worst = max(worst, d)
    return worst


def _side_by_side(scenario: str, grade: str, t0: float, duration: float, **params: float) -> tuple[YawGsf, float]:
    assert MOD is not None
    r = simulate(scenario, duration_s=t0 + duration, seed=3, grade=grade, rate_hz=RATE_HZ, scenario_params=params)
    imu, gps = r.imu, r.gps
    t = imu.time_sensor
    gt, gv, vstd = gps.time_sensor, gps.fixes.v_eb_n, gps.fixes.vel_std
    a, b = YawGsf(), KernelYawGsf(*MOD)
    i0, j = int(np.searchsorted(t, t0)), int(np.searchsorted(gt, t0))
    sw, sf, sdt = np.zeros(3), np.zeros(3), 0.0
    worst = 0.0
    for k in range(i0 + 1, t.size):
        dt = float(t[k] - t[k - 1])
        sw += imu.gyro.measured[k] * dt
        sf += imu.accel.measured[k] * dt
        sdt += dt
        due = j < gt.size and gt[j] <= t[k]
        if sdt > 0.0 and ((k - i0) % 2 == 0 or due):
            for bank in (a, b):
                bank.predict(sw / sdt, sf / sdt, sdt)
            sw, sf, sdt = np.zeros(3), np.zeros(3), 0.0
            worst = max(worst, _compare(a, b, f"predict at {t[k]:.3f} s"))
        while j < gt.size and gt[j] <= t[k]:
            for bank in (a, b):
                bank.fuse_velocity(float(gt[j]), tuple(gv[j].tolist()), vstd, delay_s=float(t[k] - gt[j]))
            worst = max(worst, _compare(a, b, f"fix {gt[j]:.3f} s"))
            j += 1
    return a, worst


def test_a_car_started_mid_figure_eight_at_135_deg() -> None:
    a, worst = _side_by_side("car-figure8", "industrial", 20.0, 15.0, heading_deg=135.0)
    assert a.converged and a._steps > 64 * 10
    assert worst <= TOL  # measured here: 0.0, every bit (the tolerance is for other BLAS builds)


def test_a_racing_drone_with_flips_collapses_and_restarts_alike() -> None:
    a, worst = _side_by_side("drone-race", "consumer", 5.0, 12.0)
    assert a.resets > 0
    assert worst <= TOL  # measured here: 0.0


def test_inconsistent_velocities_collapse_both_banks_alike() -> None:
    assert MOD is not None
    a, b = YawGsf(), KernelYawGsf(*MOD)
    f = (0.0, 0.0, -9.80665)
    for k in range(400):
        for bank in (a, b):
            bank.predict((0.0, 0.0, 0.0), f, 0.01)
        if k % 10 == 0:
            v = (10.0 if (k // 10) % 2 else -10.0, 0.0, 0.0)  # +-10 m/s in 0.1 s: no model can follow
            for bank in (a, b):
                bank.fuse_velocity(k * 0.01, v, 0.05)
        _compare(a, b, f"step {k}")
    assert a.resets > 0
    b.reset()
    assert not b.converged and b.yaw_std == math.inf


def test_the_kernel_path_runs_the_c_bank_and_numpy_the_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_VAR, "c")
    assert isinstance(Estimator(EstimatorConfig()).recovery, KernelAttitudeRecovery)
    monkeypatch.setenv(ENV_VAR, "numpy")  # also where the extension cannot be loaded (test_kernel_loading.py)
    rec = Estimator(EstimatorConfig()).recovery
    assert type(rec) is AttitudeRecovery and type(rec.gsf) is YawGsf
    with pytest.raises(RuntimeError, match="kernel sums"):
        KernelAttitudeRecovery(EstimatorConfig().recovery, *MOD, None).imu((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01)


def _moving_start(mode: Mode, scenario: str, t0: float, heading_error_deg: float, duration_s: float) -> dict:
    """An estimator at its defaults started mid-run with its heading ``heading_error_deg`` off (as
    tests/integration/moving_start.py): the states' times and health, the counters, the bank at every fix."""
    res = simulate(scenario, duration_s=t0 + duration_s, seed=3, rate_hz=100.0)
    tr = res.truth
    k0 = int(np.searchsorted(tr.time, t0))
    w, x, y, z = tr.q_nb[k0].tolist()
    heading = math.degrees(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))) + heading_error_deg
    base = EstimatorConfig()
    cfg = replace(base, mode=mode, init=replace(base.init, heading_deg=heading))
    est = Estimator(replace(cfg, noise=replace(cfg.noise, gyro_rate_hz=100.0)))
    health, banks = [], []
    for s in res.samples():
        if s.time < t0:
            continue
        st = est.step(s)
        if st is not None:
            health.append((st.time, st.health))
        if isinstance(s, GpsFix) and est.recovery is not None:
            g = est.recovery.gsf
            banks.append([g.yaw, g.yaw_var, *g.weights, *g.X.ravel()])
    return {"health": health, "counters": est.counters, "banks": np.array(banks)}


@pytest.mark.parametrize(
    ("mode", "scenario", "t0", "resets"),
    [
        # levelled in a 3 g turn: GPS velocity rejected until the attitude is reset from the bank (4 times, AAINS)
        (Mode.AAINS, "drone-race", 5.0, True),
        (Mode.TINS, "drone-race", 5.0, True),
        # the car's estimator finds its heading itself: the bank converges, its heading check must not fire
        (Mode.AAINS, "car-figure8", 20.0, False),
    ],
)
def test_a_moving_start_180_deg_off_takes_the_same_decisions(
    monkeypatch: pytest.MonkeyPatch, mode: Mode, scenario: str, t0: float, resets: bool
) -> None:
    runs = {}
    for path in ("numpy", "c"):
        monkeypatch.setenv(ENV_VAR, path)
        runs[path] = _moving_start(mode, scenario, t0, 180.0, 12.0 if resets else 25.0)
    ref, got = runs["numpy"], runs["c"]
    assert got["counters"] == ref["counters"]
    assert got["health"] == ref["health"]  # every state's bits, attitude resets included, at the same times
    reset_seen = any(h & Health.ATTITUDE_RESET for _, h in ref["health"])
    assert reset_seen == resets and (ref["counters"].get("realigns.attitude", 0) >= 1) == resets
    if not resets:
        assert ref["banks"][-1, 1] < math.radians(15.0) ** 2  # converged: the heading check ran
    a, b = ref["banks"], got["banks"]
    assert a.shape == b.shape
    finite = np.isfinite(a)
    assert np.array_equal(finite, np.isfinite(b))
    np.testing.assert_allclose(b[finite], a[finite], rtol=0.0, atol=1e-9)
