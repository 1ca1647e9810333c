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
