"""Eq. 17-19 from the estimator's own F and H_gyro, and that the check sees a coupling that would break it."""

from __future__ import annotations

import numpy as np

from alphanav.estimator.indices import DOMEGA, EPS
from alphanav.tools.paper import observability


def test_stationary_aains_observes_exactly_rate_error_and_angular_accel_bias() -> None:
    out = observability.check_observability()
    assert out["rank"] == 6 and out["rank_unscaled"] == 6
    assert out["closed_subsystem"]
    assert out["max_principal_angle_rad"] < 1e-12
    assert out["deciding"]["last_kept"] > 1e6 * out["tolerance"]
    share = out["observable_share_per_state"]
    assert all(abs(v - (1.0 if k.startswith(("domega_b", "b_alpha")) else 0.0)) < 1e-12 for k, v in share.items())


def test_a_coupling_of_the_attitude_into_the_rate_error_would_show() -> None:
    F = observability.stationary_dynamics()
    F[DOMEGA, EPS] = 1e-3 * np.eye(3)  # not the AAINS model: the rate error would see the attitude error
    out = observability.analyse(F)
    assert out["rank"] > 6
    assert not observability._closed(F)
    # the attitude error joins the observable states (the principal angles alone would not show it: the
    # 6-dimensional span lies inside the larger subspace, which is why the rank is checked with them)
    assert {"eps_n[0]", "eps_n[1]", "eps_n[2]"} <= set(out["observable_states"])


def test_21_states_gyro_alone_cannot_tell_the_rate_error_from_the_gyro_bias() -> None:
    out = observability.gyro_bias_observability()
    alone = out["gyro_at_rest"]
    assert alone["rank"] == 6 and alone["deciding"]["first_dropped"] == 0.0
    # only domega_b + b_g is seen: each of the two holds half of its unit vector in the observable subspace,
    # and the subspace makes 45 deg with span(b_g) (0: observable, 90: unobservable)
    share = alone["observable_share_per_state"]
    for i in range(3):
        assert abs(share[f"domega_b[{i}]"] - 0.5) < 1e-12 and abs(share[f"b_g[{i}]"] - 0.5) < 1e-12
        assert abs(share[f"b_alpha[{i}]"] - 1.0) < 1e-12
    np.testing.assert_allclose(alone["principal_angles_to_b_g_rad"], [np.pi / 4] * 3, atol=1e-12)


def test_21_states_gps_separates_the_gyro_bias_and_a_manoeuvre_observes_everything() -> None:
    out = observability.gyro_bias_observability()
    rest = out["gyro_gps_at_rest"]
    # at rest: heading and the two tilt / horizontal accelerometer-bias combinations stay unobservable
    assert rest["rank"] == 18
    assert rest["deciding"]["first_dropped"] < 1e-12 * rest["singular_values"][0]
    assert {f"b_g[{i}]" for i in range(3)} <= set(rest["observable_states"])
    assert "eps_n[2]" not in rest["observable_states"]
    assert max(rest["principal_angles_to_b_g_rad"]) < 1e-3  # b_g[2] through the Earth rate only: 6e-5 rad
    moving = out["gyro_gps_manoeuvre"]
    assert moving["rank"] == 21 and moving["deciding"]["first_dropped"] is None
    assert moving["deciding"]["last_kept"] > 1e3 * moving["tolerance"]
    assert min(moving["observable_share_per_state"].values()) > 1.0 - 1e-9


def test_the_21_state_dynamics_are_the_estimators_own() -> None:
    F21 = observability.extend_with_gyro_bias(observability.stationary_dynamics())
    F18 = observability.stationary_dynamics()
    np.testing.assert_array_equal(F21[:18, :18], F18)
    for F, _ in observability.manoeuvre_segments():
        assert F.shape == (21, 21) and not F[18:, :].any() and not F[:, 18:].any()
        assert np.any(F[EPS, DOMEGA] != 0.0)  # the rate error turns the attitude (eq. 11)
