"""The two rate-noise settings of ``[estimator.noise]``: the rate state's integration error and the gyro's scale
factor. Off by default (the paper's model); on, they widen what they say and nothing else."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alphanav.estimator.config import EstimatorConfig, NoiseConfig
from alphanav.estimator.indices import DOMEGA
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.state import Mode

from .helpers import LAT, LON, H, at_rest_inputs, epoch

Q0 = (1.0, 0.0, 0.0, 0.0)


def _run(
    noise: NoiseConfig,
    alphas: list[tuple[float, float, float]],
    w0: tuple[float, float, float] = (0.0, 0.0, 0.0),
    on_update=None,
) -> Estimator:
    """AAINS fed the angular accelerations ``alphas`` at 100 Hz from the rate ``w0`` over the Earth rate (the gyro
    reads the rate they integrate to by the trapezoid); no GPS."""
    cfg = EstimatorConfig(mode=Mode.AAINS, noise=noise, use_gps=False, kernel="numpy")
    f_b, w_b = at_rest_inputs(Q0)
    w = np.array(w_b) + np.array(w0)
    initial = InitialState(time=0.0, lat=LAT, lon=LON, height=H, q_nb=Q0, omega_ib_b=tuple(w.tolist()))
    est = Estimator(cfg, initial=initial, on_update=on_update)
    a_prev = np.zeros(3)
    for k, a in enumerate(alphas, start=1):
        w = w + 0.5 * (a_prev + np.array(a)) * 0.01
        a_prev = np.array(a)
        for s in epoch(k * 0.01, f_b, a, tuple(w.tolist())):
            est.step(s)
    return est


def _oscillation(n: int) -> list[tuple[float, float, float]]:
    """A 12 Hz angular acceleration of 200 rad/s^2 about x, sampled at 100 Hz (a racing drone's)."""
    return [(200.0 * math.sin(2.0 * math.pi * 12.0 * k * 0.01), 0.0, 0.0) for k in range(1, n + 1)]


def test_rate_integration_error_widens_the_rate_variance_by_the_second_difference() -> None:
    alphas = _oscillation(3)
    off = _run(NoiseConfig(gyro_rate_hz=100.0), alphas)
    on = _run(NoiseConfig(gyro_rate_hz=100.0, rate_integration_error_gain=1.0), alphas)
    assert off.kf is not None and on.kf is not None
    d_off, d_on = np.diagonal(off.kf.P)[DOMEGA], np.diagonal(on.kf.P)[DOMEGA]
    assert d_on[0] > 2.0 * d_off[0]  # x oscillates: its variance grew
    np.testing.assert_allclose(d_on[1:], d_off[1:], rtol=1e-9)  # y and z did not move: unchanged
    # a constant angular acceleration has no second difference: no change at all
    const = [(5.0, 0.0, 0.0)] * 3
    a = _run(NoiseConfig(gyro_rate_hz=100.0), const)
    b = _run(NoiseConfig(gyro_rate_hz=100.0, rate_integration_error_gain=1.0), const)
    assert a.kf is not None and b.kf is not None
    np.testing.assert_array_equal(a.kf.P, b.kf.P)


def test_the_gyro_scale_factor_error_adds_k_omega_squared_to_the_gyro_variance() -> None:
    # a steady 5 rad/s roll: every gyro update's innovation covariance S is larger by (k |omega|)^2 on each axis
    seen: dict[float, list[np.ndarray]] = {0.0: [], 0.01: []}
    for k, found in seen.items():
        noise = NoiseConfig(gyro_rate_hz=100.0, gyro_scale_factor_std=k)
        hook = lambda name, _t, _z, S, _r, found=found: found.append(S) if name == "gyro" else None  # noqa: E731
        _run(noise, [(0.0, 0.0, 0.0)] * 4, w0=(5.0, 0.0, 0.0), on_update=hook)
    assert len(seen[0.0]) == len(seen[0.01]) >= 2
    _, w_b = at_rest_inputs(Q0)
    w2 = (5.0 + w_b[0]) ** 2 + w_b[1] ** 2 + w_b[2] ** 2
    # the first update (same P before it): S differs by exactly the added variance
    np.testing.assert_allclose(seen[0.01][0] - seen[0.0][0], np.eye(3) * 1e-4 * w2, rtol=1e-6, atol=1e-15)


@pytest.mark.parametrize("field", ["gyro_scale_factor_std", "rate_integration_error_gain"])
def test_the_kernel_runs_them(field: str) -> None:
    # the compiled kernel implements both (its parity with this numpy path: tests/estimator/test_kernel_estimator.py)
    from alphanav.estimator import kernel

    assert kernel.unsupported(EstimatorConfig(mode=Mode.AAINS, noise=NoiseConfig(**{field: 0.5}))) == ""
