"""Eq. 17-19 from the estimator's own F and H; the short-term terms of Table 1 against the real mechanization."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from helpers import LAT, LON, H, at_rest_inputs, epoch

from alphanav.estimator import analysis, earth
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.indices import BALPHA, DOMEGA
from alphanav.estimator.measurements import H_GYRO
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.state import Mode


def test_stationary_aains_with_gyro_updates_observes_exactly_rate_error_and_angular_accel_bias() -> None:
    f_b, w_b = at_rest_inputs((1.0, 0.0, 0.0, 0.0))
    est = Estimator(
        EstimatorConfig(mode=Mode.AAINS, use_gps=False),
        initial=InitialState(time=0.0, lat=LAT, lon=LON, height=H, omega_ib_b=w_b),
    )
    for s in epoch(0.001, f_b, (0.0, 0.0, 0.0), w_b):
        est.step(s)
    obs = analysis.observability(est.dynamics_matrix(), H_GYRO)
    assert obs.rank == 6
    assert obs.singular_values[5] > 1e6 * obs.tolerance  # a clear gap, not a borderline rank
    angles = obs.principal_angles_to(list(range(DOMEGA.start, DOMEGA.stop)) + list(range(BALPHA.start, BALPHA.stop)))
    assert np.max(angles) < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize(
    ("key", "mode", "size"),
    [
        ("angular_accel_bias_e", Mode.AINS, 1e-4),
        ("angular_accel_bias_d", Mode.AINS, 1e-4),
        ("accel_bias_n", Mode.AINS, 1e-3),
    ],
)
def test_short_term_terms_match_the_mechanization(key: str, mode: Mode, size: float) -> None:
    """A reduced version of the paper check (``alphanav paper`` runs every row over 60 s): 10 s here."""
    f_b, w_b = at_rest_inputs((1.0, 0.0, 0.0, 0.0))
    alpha = (0.0, 0.0, 0.0)
    if key == "angular_accel_bias_e":
        alpha = (0.0, size, 0.0)  # body y is east at heading 0
    elif key == "angular_accel_bias_d":
        alpha = (0.0, 0.0, size)
    elif key == "accel_bias_n":
        f_b = (f_b[0] + size, f_b[1], f_b[2])
    est = Estimator(
        EstimatorConfig(mode=mode, use_gps=False),
        initial=InitialState(time=0.0, lat=LAT, lon=LON, height=H, omega_ib_b=w_b),
    )
    r_m, _ = earth.radii(LAT)
    g = earth.gravity_magnitude(LAT, H)
    worst = 0.0
    for k in range(1, 10_001):
        t = k * 1e-3
        for s in epoch(t, f_b, alpha, None):
            est.step(s)
        if k % 500 == 0:
            n = est.nom
            assert n is not None
            dn = abs(((n.lat - LAT) + n.lat_c) * (r_m + H))
            ref = float(analysis.north_error(key, mode.value, t, size, LAT, g))
            worst = max(worst, abs(dn - ref) / ref)
    assert worst < 0.02
