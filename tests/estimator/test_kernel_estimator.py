"""The estimator on the compiled kernel against the numpy reference, state by state, over every built-in scenario
and every mode, from levelling with GPS aiding, with faults mixed in (a gap in the IMU data, duplicated and
out-of-order samples, a non-finite sample, a GPS outlier).

Stated tolerance: the two paths sum the covariance's products in different orders, so they are not bit-identical;
over these runs every state's position must agree to 1e-9 m (one unit in the last place of a latitude near
0.6 rad is 7.1e-10 m; with the moving start of issue 14, drone-race AAINS, the paths' latitudes differ by that one
unit, as measured), velocity to 1e-11 m/s, the quaternion to 1e-13, rates, angular acceleration and biases to
1e-11 (SI), every sigma to 1e-11 relative, the final covariance to 1e-11 of ``sqrt(P_ii P_jj)`` in every entry,
and the test ratios to 1e-6 relative. Counters, health flags, sequence numbers and times are equal. Measured here
(3 s of each): at most 7.1e-10 m (drone-race AAINS; 6e-14 m with ``recovery.enabled = false``), 1e-12 m/s,
2e-14, 4e-13 rad/s (drone-race AAINS), 6e-14 of a sigma.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.kernel import load
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import AngularRate, GpsFix, Sample, SpecificForce
from alphanav.estimator.state import Mode, NavState
from alphanav.tools.sim import SCENARIOS, simulate
from alphanav.tools.sim.presets import industrial
from alphanav.tools.sim.tuning import init_config, noise_config

#: The modes the compiled kernel runs (GFINS, the accelerometer array, stays on the numpy path).
KERNEL_MODES = [m for m in Mode if m is not Mode.GFINS]

MOD, STATUS = load("auto")
pytestmark = pytest.mark.skipif(MOD is None, reason=STATUS.reason)

DURATION_S = 3.0
TOL = {"pos_m": 1e-9, "vel": 1e-11, "q": 1e-13, "rate": 1e-11, "std": 1e-11, "P": 1e-11}


def _with_faults(samples: list[Sample]) -> list[Sample]:
    """A 0.15 s gap (a time jump), a duplicated and a late sample, a non-finite one, a GPS fix 60 m off."""
    out: list[Sample] = []
    outlier_done = False
    for s in samples:
        if 1.8 < s.time < 1.95:
            continue
        if isinstance(s, GpsFix) and s.time > 2.3 and not outlier_done:
            out.append(dataclasses.replace(s, lat=s.lat + 60.0 / earth.A))
            outlier_done = True
            continue
        out.append(s)
        if isinstance(s, SpecificForce) and abs(s.time - 2.5) < 5e-4:
            out.append(s)  # duplicate
            out.append(dataclasses.replace(s, time=s.time - 0.01))  # out of order
            out.append(dataclasses.replace(s, f_ib_b=(math.nan, 0.0, 0.0)))
        if isinstance(s, AngularRate) and abs(s.time - 2.6) < 5e-4:
            out.append(dataclasses.replace(s, time=s.time - 0.002))  # a late gyro of an integrated epoch
    return out


def _run(cfg: EstimatorConfig, samples: list[Sample]) -> tuple[list[NavState], dict[str, int], np.ndarray]:
    """The states, the counters and the final covariance."""
    est = Estimator(cfg)
    assert est.kernel_status.backend == cfg.kernel
    states = [st for s in samples if (st := est.step(s)) is not None]
    assert est.kf is not None
    return states, est.counters, est.kf.P.copy()


def _arrays(states: list[NavState]) -> dict[str, np.ndarray]:
    return {
        "exact": np.array([(x.seq, x.time, x.health) for x in states]),
        "pos": np.array([(x.lat, x.lon, x.height) for x in states]),
        "vel": np.array([x.v_eb_n for x in states]),
        "q": np.array([x.q_nb for x in states]),
        "rate": np.array(
            [(*x.omega_ib_b, *x.alpha_ib_b, *x.accel_bias_b, *x.angular_accel_bias_b, *x.gyro_bias_b) for x in states]
        ),
        "std": np.array([x.std for x in states]),
        "ratios": np.array(
            [[math.nan if r is None else r for r in dataclasses.astuple(x.test_ratios)] for x in states]
        ),
    }


def _compare(ref: list[NavState], got: list[NavState]) -> dict[str, float]:
    """The largest difference of each kind over all states (position in m, covariance relative)."""
    assert len(ref) == len(got) and len(ref) > 100
    a, b = _arrays(ref), _arrays(got)
    assert np.array_equal(a["exact"], b["exact"])
    np.testing.assert_allclose(b["ratios"], a["ratios"], rtol=1e-6, atol=1e-9, equal_nan=True)
    dpos = np.abs(a["pos"] - b["pos"]) * np.array([earth.A, earth.A, 1.0])  # rad -> m (to 0.7 %, enough here)
    return {
        "pos_m": float(dpos.max()),
        "vel": float(np.abs(a["vel"] - b["vel"]).max()),
        "q": float(np.abs(a["q"] - b["q"]).max()),
        "rate": float(np.abs(a["rate"] - b["rate"]).max()),
        "std": float((np.abs(a["std"] - b["std"]) / np.maximum(a["std"], 1e-300)).max()),  # 0 / tiny for 0
    }


@pytest.mark.parametrize("mode", KERNEL_MODES)
@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_kernel_gives_the_references_states(scenario: str, mode: Mode) -> None:
    errors = industrial()
    res = simulate(scenario, duration_s=DURATION_S, seed=11, errors=errors, rate_hz=1000.0, gps_rate_hz=10.0)
    samples = _with_faults(list(res.samples()))
    base = EstimatorConfig(
        mode=mode,
        noise=noise_config(errors, 1000.0),
        init=dataclasses.replace(init_config(errors), levelling_window_s=0.5),
    )
    ref, ref_counters, P_ref = _run(dataclasses.replace(base, kernel="numpy"), samples)
    got, got_counters, P_got = _run(dataclasses.replace(base, kernel="c"), samples)
    assert got_counters == ref_counters
    assert ref_counters["refused.time_jump"] >= 1 and ref_counters["refused.duplicate"] >= 1
    assert ref_counters["refused.not_finite"] >= 1 and ref_counters["updates.gps_position.rejected"] >= 1
    worst = _compare(ref, got)
    d = np.sqrt(np.diag(P_ref))
    scale, diff = np.outer(d, d), np.abs(P_got - P_ref)
    assert not diff[scale == 0.0].any()  # the inactive states (b_alpha in TINS) stay exactly zero
    worst["P"] = float(np.max(np.divide(diff, scale, out=np.zeros_like(diff), where=scale > 0.0)))
    assert all(worst[k] <= TOL[k] for k in TOL), worst


def test_the_kernel_is_deterministic_run_to_run() -> None:
    """The determinism promise holds on the kernel path: the same samples give bit-identical states."""
    errors = industrial()
    res = simulate("drone-race", duration_s=1.5, seed=3, errors=errors, rate_hz=1000.0, gps_rate_hz=10.0)
    samples = list(res.samples())
    cfg = EstimatorConfig(mode=Mode.AAINS, noise=noise_config(errors, 1000.0), init=init_config(errors), kernel="c")
    first, _, P1 = _run(cfg, samples)
    second, _, P2 = _run(cfg, samples)
    assert first == second and len(first) > 100
    assert P1.tobytes() == P2.tobytes()


@pytest.mark.parametrize("mode", KERNEL_MODES)
def test_issue14_hooks_see_the_references_inputs(mode: Mode) -> None:
    """The recovery's input sums and the gyro updates' share of the unmodelled-gyro-bias watch are summed in the
    kernel (issue 18): the yaw filters and the watch end where the reference's do (to the states' rounding)."""
    errors = industrial()
    res = simulate("car-figure8", duration_s=6.0, seed=5, errors=errors, rate_hz=1000.0, gps_rate_hz=10.0)
    samples = list(res.samples())
    base = EstimatorConfig(
        mode=mode,
        noise=noise_config(errors, 1000.0),
        init=dataclasses.replace(init_config(errors), levelling_window_s=0.5),
    )
    base = dataclasses.replace(base, gates=dataclasses.replace(base.gates, unmodelled_gyro_bias_window_s=1.0))
    ests = {}
    for path in ("numpy", "c"):
        est = ests[path] = Estimator(dataclasses.replace(base, kernel=path))
        for s in samples:
            est.step(s)
    ref, got = ests["numpy"], ests["c"]
    assert ref.recovery is not None and got.recovery is not None
    a, b = ref.recovery.gsf, got.recovery.gsf
    assert a._steps == b._steps > 200  # the same flushes (50 Hz over the run)
    np.testing.assert_allclose(b._C0, a._C0, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(b.X, a.X, rtol=1e-9, atol=1e-9)
    assert b.yaw == pytest.approx(a.yaw, abs=1e-9) and b.yaw_var == pytest.approx(a.yaw_var, rel=1e-9)
    if mode is Mode.AAINS:
        assert ref.unmodelled_gyro_bias_b is not None and got.unmodelled_gyro_bias_b is not None
        np.testing.assert_allclose(got.unmodelled_gyro_bias_b, ref.unmodelled_gyro_bias_b, rtol=1e-6, atol=1e-15)
        np.testing.assert_allclose(list(got._eps_sum_b), ref._eps_sum_b, rtol=1e-6, atol=1e-15)


@pytest.mark.parametrize("mode", [Mode.AINS, Mode.AAINS])
def test_kernel_gives_the_references_states_with_the_rate_noise_settings(mode: Mode) -> None:
    """``noise.rate_integration_error_gain`` and ``noise.gyro_scale_factor_std`` in the kernel: a racing drone
    (angular accelerations of hundreds of rad/s^2, 28 rad/s flips) at 100 Hz, where both widen what they say."""
    errors = industrial()
    res = simulate("drone-race", duration_s=DURATION_S, seed=11, errors=errors, rate_hz=100.0, gps_rate_hz=10.0)
    samples = _with_faults(list(res.samples()))
    base = EstimatorConfig(
        mode=mode,
        noise=noise_config(errors, 100.0),
        init=dataclasses.replace(init_config(errors), levelling_window_s=0.5),
    )
    on = dataclasses.replace(
        base, noise=dataclasses.replace(base.noise, rate_integration_error_gain=1.0, gyro_scale_factor_std=0.01)
    )
    ref, ref_counters, P_ref = _run(dataclasses.replace(on, kernel="numpy"), samples)
    got, got_counters, P_got = _run(dataclasses.replace(on, kernel="c"), samples)
    assert got_counters == ref_counters
    worst = _compare(ref, got)
    d = np.sqrt(np.diag(P_ref))
    scale, diff = np.outer(d, d), np.abs(P_got - P_ref)
    worst["P"] = float(np.max(np.divide(diff, scale, out=np.zeros_like(diff), where=scale > 0.0)))
    assert all(worst[k] <= TOL[k] for k in TOL), worst
    # the settings did act: the rate sigmas differ from the run without them (by far more than the tolerance)
    off, _, _ = _run(dataclasses.replace(base, kernel="c"), samples)
    rate_sd = np.array([x.std[9:12] for x in got]), np.array([x.std[9:12] for x in off])
    assert np.max(np.abs(rate_sd[0] / rate_sd[1] - 1.0)) > 0.1
