"""The simulator's truth satisfies the mechanization's derivative relations (paper eq. 1 and 9) on every scenario.

Checks use the estimator's own earth model and rotations, and the five-point central difference with step
d = 1e-4 s; its truncation error is d^4/30 times the fifth derivative (1e-6 relative for the 113 Hz vibration),
so tolerances are relative (1e-5) plus a small absolute floor. The relations hold exactly by construction
(analytic derivatives); the differences only test that.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from alphanav.estimator import earth, rotation
from alphanav.tools.sim import Start, Trajectory, get_scenario
from alphanav.tools.sim.curves import Polynomial, Sine, SmoothStep, Waypoints, channel_jet
from alphanav.tools.sim.jet import Jet, atan2, sin_cos, sqrt

D = 1e-4  # s, central-difference step
EXAMPLE = Path(__file__).resolve().parents[2] / "tools" / "scenarios" / "harbour-patrol.toml"
SCENARIOS = ["static", "paper-fig14", "car-figure8", "drone-race", "vibration", str(EXAMPLE)]
START = Start(lat_deg=47.3, lon_deg=8.5, height_m=420.0)


def _truths(name: str, n: int = 25):
    sc = get_scenario(name)
    tr = Trajectory(sc.motion, START)
    # times spread over the run, including the drone's flips and away from the ends (differences need +-D)
    t = np.linspace(0.01, sc.duration_s - 0.01, n)
    if name == "drone-race":
        t = np.concatenate([t, np.linspace(2.0, 2.55, 12)])
    return tr.evaluate(t), _Stencil(tr, t), None


class _Stencil:
    """The truth at t +- D and t +- 2 D, for five-point derivatives."""

    def __init__(self, tr: Trajectory, t: np.ndarray) -> None:
        self.p1, self.m1 = tr.evaluate(t + D), tr.evaluate(t - D)
        self.p2, self.m2 = tr.evaluate(t + 2 * D), tr.evaluate(t - 2 * D)


def _fd(st: _Stencil, _unused: None, attr: str) -> np.ndarray:
    g = lambda x: getattr(x, attr)  # noqa: E731
    return (8.0 * (g(st.p1) - g(st.m1)) - (g(st.p2) - g(st.m2))) / (12.0 * D)


def _close(actual: np.ndarray, expected: np.ndarray, rel: float, floor: float) -> None:
    scale = max(float(np.max(np.abs(expected))), 1.0)
    err = float(np.max(np.abs(actual - expected)))
    assert err <= rel * scale + floor, f"max error {err:.3g} > {rel:g} * {scale:.3g} + {floor:g}"


@pytest.mark.parametrize("name", SCENARIOS)
def test_angular_acceleration_is_the_derivative_of_angular_rate(name: str) -> None:
    t0, tp, tm = _truths(name)
    _close(t0.alpha_ib_b, _fd(tp, tm, "omega_ib_b"), rel=1e-5, floor=1e-9)


@pytest.mark.parametrize("name", SCENARIOS)
def test_position_rates_follow_llh_rates_of_the_velocity(name: str) -> None:
    t0, tp, tm = _truths(name)
    fd = np.stack([_fd(tp, tm, "lat"), _fd(tp, tm, "lon"), _fd(tp, tm, "h")], axis=1)
    rates = np.array([earth.llh_rates(la, h, v) for la, h, v in zip(t0.lat, t0.h, t0.v_eb_n, strict=True)])
    # lat/lon rates are ~1e-6 rad/s: compare them in metres per second
    r = earth.A
    _close(fd[:, :2] * r, rates[:, :2] * r, rel=1e-6, floor=1e-7)
    _close(fd[:, 2], rates[:, 2], rel=1e-6, floor=1e-7)


@pytest.mark.parametrize("name", SCENARIOS)
def test_specific_force_closes_the_velocity_equation(name: str) -> None:
    """dv/dt = C_nb f + g_n - (2 omega_ie + omega_en) x v (eq. 1), with estimator.earth's functions."""
    t0, tp, tm = _truths(name)
    dv = _fd(tp, tm, "v_eb_n")
    model = np.array(
        [
            C @ f + earth.gravity_n(la, h) - np.cross(2 * earth.omega_ie_n(la) + earth.omega_en_n(la, h, v), v)
            for C, f, la, h, v in zip(t0.C_nb, t0.f_ib_b, t0.lat, t0.h, t0.v_eb_n, strict=True)
        ]
    )
    _close(model, dv, rel=1e-5, floor=1e-8)
    _close(t0.a_eb_n, dv, rel=1e-5, floor=1e-8)


@pytest.mark.parametrize("name", SCENARIOS)
def test_angular_rate_closes_the_attitude_equation(name: str) -> None:
    """dC_nb/dt = C_nb [omega_ib_b x] - [(omega_ie + omega_en) x] C_nb (eq. 1) and = C_nb [omega_nb_b x]."""
    t0, tp, tm = _truths(name)
    dC = _fd(tp, tm, "C_nb")
    model = np.array(
        [
            C @ rotation.skew(w) - rotation.skew(earth.omega_ie_n(la) + earth.omega_en_n(la, h, v)) @ C
            for C, w, la, h, v in zip(t0.C_nb, t0.omega_ib_b, t0.lat, t0.h, t0.v_eb_n, strict=True)
        ]
    )
    _close(model, dC, rel=1e-5, floor=1e-9)
    _close(np.array([C @ rotation.skew(w) for C, w in zip(t0.C_nb, t0.omega_nb_b, strict=True)]), dC, 1e-5, 1e-9)


@pytest.mark.parametrize("name", SCENARIOS)
def test_attitude_representations_agree(name: str) -> None:
    t0, _, _ = _truths(name, n=10)
    for q, C, (r, p, y) in zip(t0.q_nb, t0.C_nb, t0.euler, strict=True):
        assert q[0] >= 0.0
        np.testing.assert_allclose(rotation.quat_to_dcm(q), C, atol=1e-13)
        np.testing.assert_allclose(rotation.euler_to_dcm(r, p, y), C, atol=1e-13)
        np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-13)


def test_alpha_equals_the_analytic_formula() -> None:
    """alpha = d(omega_nb_b)/dt + C_bn dw_n/dt - omega_nb_b x (C_bn w_n), w_n = omega_ie_n + omega_en_n."""
    t0, tp, tm = _truths("car-figure8")
    w_n = [earth.omega_ie_n(la) + earth.omega_en_n(la, h, v) for la, h, v in zip(t0.lat, t0.h, t0.v_eb_n, strict=True)]
    wp = [
        earth.omega_ie_n(la) + earth.omega_en_n(la, h, v)
        for la, h, v in zip(tp.p1.lat, tp.p1.h, tp.p1.v_eb_n, strict=True)
    ]
    wm = [
        earth.omega_ie_n(la) + earth.omega_en_n(la, h, v)
        for la, h, v in zip(tp.m1.lat, tp.m1.h, tp.m1.v_eb_n, strict=True)
    ]
    d_omega_nb = _fd(tp, tm, "omega_nb_b")
    for i in range(t0.time.size):
        C_bn = t0.C_nb[i].T
        dw = (wp[i] - wm[i]) / (2 * D)
        expected = d_omega_nb[i] + C_bn @ dw - np.cross(t0.omega_nb_b[i], C_bn @ w_n[i])
        np.testing.assert_allclose(t0.alpha_ib_b[i], expected, rtol=1e-5, atol=1e-10)
        np.testing.assert_allclose(t0.omega_ib_b[i], t0.omega_nb_b[i] + C_bn @ w_n[i], rtol=0, atol=1e-15)


def test_static_sensors_see_gravity_and_earth_rate_only() -> None:
    sc = get_scenario("static", roll_deg=10.0, pitch_deg=-20.0, heading_deg=135.0)
    t = Trajectory(sc.motion, START).evaluate(np.array([0.0, 30.0]))
    for C, f, w, a in zip(t.C_nb, t.f_ib_b, t.omega_ib_b, t.alpha_ib_b, strict=True):
        np.testing.assert_allclose(C @ f, -earth.gravity_n(START.lat, START.height_m), atol=1e-12)
        np.testing.assert_allclose(C @ w, earth.omega_ie_n(START.lat), atol=1e-18)
        np.testing.assert_array_equal(a, 0.0)
    np.testing.assert_allclose(np.degrees(t.euler[0]), [10.0, -20.0, 135.0], atol=1e-12)


def test_position_matches_an_independent_integration_of_the_velocity() -> None:
    """Integrating eq. 1's position rates from the truth's velocity (DOP853, rtol 1e-12) reproduces lat/lon/h."""
    sc = get_scenario("car-figure8")
    tr = Trajectory(sc.motion, START)

    def rates(t: float, y: np.ndarray) -> list[float]:
        v = tr.evaluate(np.array([t])).v_eb_n[0]
        return list(earth.llh_rates(y[0], y[2], v))

    t_end = 30.0
    sol = solve_ivp(
        rates, (0.0, t_end), [START.lat, START.lon, START.height_m], method="DOP853", rtol=1e-12, atol=1e-14
    )
    truth = tr.evaluate(np.array([t_end]))
    r = earth.A
    # within 10 um over 30 s and ~300 m travelled (the integration's own error dominates)
    assert abs(sol.y[0, -1] - truth.lat[0]) * r < 1e-5
    assert abs(sol.y[1, -1] - truth.lon[0]) * r * math.cos(START.lat) < 1e-5
    assert abs(sol.y[2, -1] - truth.h[0]) < 1e-5


def test_drone_race_is_highly_maneuvering() -> None:
    sc = get_scenario("drone-race")
    t = Trajectory(sc.motion, START).evaluate(np.arange(0.0, sc.duration_s, 1e-3))
    alpha = np.linalg.norm(t.alpha_ib_b, axis=1)
    assert alpha.max() > 300.0  # rad/s^2
    # rapid changes: the angular acceleration swings by more than 100 rad/s^2 within 50 ms somewhere
    assert np.max(np.abs(alpha[50:] - alpha[:-50])) > 100.0
    assert np.abs(t.omega_ib_b).max() < math.radians(2000.0)  # within a consumer gyro's range


def test_jet_rules_match_analytic_derivatives() -> None:
    t = np.linspace(-1.0, 2.0, 7)
    u = Jet(np.stack([t**3, 3 * t**2, 6 * t, 6 + 0 * t]))
    s, c = sin_cos(u)
    # d/dt sin(t^3) = 3t^2 cos(t^3); second: 6t cos - 9t^4 sin
    np.testing.assert_allclose(s.data[1], 3 * t**2 * np.cos(t**3), atol=1e-12)
    np.testing.assert_allclose(s.data[2], 6 * t * np.cos(t**3) - 9 * t**4 * np.sin(t**3), atol=1e-10)
    x = Jet(np.stack([2 + t, 1 + 0 * t, 0 * t]))
    y = Jet(np.stack([t**2, 2 * t, 2 + 0 * t]))
    a = atan2(y, x)
    np.testing.assert_allclose(a.data[1], (x.value * 2 * t - y.value) / (x.value**2 + y.value**2), atol=1e-12)
    r = sqrt(x)
    np.testing.assert_allclose(r.data[2], -0.25 * (2 + t) ** -1.5, atol=1e-12)
    q = y / x
    np.testing.assert_allclose(q.data[1], (2 * t * (2 + t) - t**2) / (2 + t) ** 2, atol=1e-12)
    np.testing.assert_allclose((1.0 / x).data[2], 2 * (2 + t) ** -3, atol=1e-12)
    assert c.order == 3 and (s * x).order == 2


@pytest.mark.parametrize(
    "term",
    [
        Polynomial((1.0, -2.0, 0.5, 0.1)),
        Sine(2.0, 0.7, 0.3),
        SmoothStep(0.2, 1.1, 3.0, integrations=1),
        SmoothStep(0.2, 1.1, -2.0, integrations=2),
        Waypoints((0.0, 0.5, 1.2, 2.0), (0.0, 1.0, -1.0, 0.5)),
        Waypoints((0.0, 0.5, 1.2, 2.0), (0.0, 1.0, -1.0, 0.5), ends="natural"),
    ],
)
def test_curve_terms_are_c4_with_consistent_derivatives(term: object) -> None:
    t = np.linspace(0.01, 1.99, 41)
    j = channel_jet((term,), t, 4)  # type: ignore[arg-type]
    jp, jm = channel_jet((term,), t + 1e-5, 4), channel_jet((term,), t - 1e-5, 4)  # type: ignore[arg-type]
    for k in range(4):
        fd = (jp.data[k] - jm.data[k]) / 2e-5
        np.testing.assert_allclose(j.data[k + 1], fd, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(j.data[k + 1]).max()))
    # continuity across the step's ends and the spline's knots: no jump in derivatives 0..4
    for edge in (0.2, 1.3, 0.5, 1.2):
        a = channel_jet((term,), np.array([edge - 1e-9]), 4).data[:, 0]  # type: ignore[arg-type]
        b = channel_jet((term,), np.array([edge + 1e-9]), 4).data[:, 0]  # type: ignore[arg-type]
        np.testing.assert_allclose(a, b, atol=1e-5 * max(1.0, float(np.abs(a).max())))
