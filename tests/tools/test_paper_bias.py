"""The Monte Carlo of ``alphanav paper``: its band, its determinism (the full check runs in test_paper_cli)."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.tools.paper import bias_estimation


def test_nees_band_is_the_chi_square_band_of_the_run_average() -> None:
    lo, hi = bias_estimation.nees_band(1)
    assert (lo, hi) == pytest.approx((0.2158, 9.3484), abs=1e-4)  # chi-square, 3 dof, 2.5 % and 97.5 %
    lo50, hi50 = bias_estimation.nees_band(50)
    assert lo < lo50 < 3.0 < hi50 < hi
    # the width of a normal approximation of chi2(150) / 50: 2 * 1.96 * sqrt(2 * 150) / 50
    assert hi50 - lo50 == pytest.approx(2 * 1.96 * np.sqrt(300) / 50, rel=0.01)


def test_the_same_seed_gives_the_same_numbers() -> None:
    a = bias_estimation.monte_carlo(runs=2, duration_s=0.3, record_every_s=0.05, seed=7)
    b = bias_estimation.monte_carlo(runs=2, duration_s=0.3, record_every_s=0.05, seed=7)
    c = bias_estimation.monte_carlo(runs=2, duration_s=0.3, record_every_s=0.05, seed=8)
    assert not np.array_equal(a.error, c.error)
    assert a.error.shape == (2, 6, 3) and a.cov.shape == (2, 6, 3, 3)
    np.testing.assert_array_equal(a.error, b.error)
    np.testing.assert_array_equal(a.horizontal_error_m["AINS"], b.horizontal_error_m["AINS"])
    assert np.all(np.diff(np.sqrt(a.cov[0, :, 1, 1])) < 0)  # the filter's sigma only shrinks
