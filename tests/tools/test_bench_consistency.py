"""The consistency bench's outage option and per-axis attitude figures (tools/bench/consistency.py), tiny."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from alphanav.estimator.state import Mode
from alphanav.tools.bench.consistency import consistency, initial_errors


def test_an_outage_gets_its_own_block_figures_and_the_attitude_its_axes() -> None:
    r = consistency(Mode.TINS, "static", runs=2, duration_s=3.0, seed0=11, processes=1, outage=(1.0, 1.5))
    assert r["outage"]["start_s"] == 1.0 and r["outage"]["duration_s"] == 1.5
    for block in ("position", "velocity", "attitude"):
        for figures in (r[block], r["outage"][block]):
            assert 0.0 <= figures["fraction_in_band"] <= 1.0
            # the RMS of error over sigma is sqrt(ANEES / 3) by definition
            assert math.isclose(figures["rms_error_over_sigma"], math.sqrt(figures["anees_mean"] / 3.0), rel_tol=1e-3)
    axes = r["attitude_axes"]
    assert len(axes["fraction_within_3_sigma"]) == len(axes["rms_error_over_sigma"]) == 3
    assert all(0.0 <= f <= 1.0 for f in axes["fraction_within_3_sigma"])
    assert all(v > 0.0 for v in axes["rms_error_over_sigma"])
    # without an outage there is no outage section
    assert "outage" not in consistency(Mode.TINS, "static", runs=2, duration_s=1.0, seed0=11, processes=1)


def test_matched_initial_errors_have_the_spread_of_p0_and_drawn_ones_do_not() -> None:
    seeds = list(range(1000, 1050))
    drawn = initial_errors(seeds)
    matched = initial_errors(seeds, matched=True)
    # each run's own draw is what one_run draws alone from its seed
    assert np.array_equal(drawn[3], initial_errors([1003])[0])
    assert drawn.shape == (50, 27)
    for b in range(9):
        blk = matched[:, 3 * b : 3 * b + 3]
        assert np.allclose(blk.mean(axis=0), 0.0, atol=1e-12)
        assert np.allclose(blk.T @ blk / len(seeds), np.eye(3), atol=1e-12)
    # the drawn attitude errors of these 50 seeds: heading variance 0.70 of P0, the 3-dof ANEES at the start 2.34,
    # under the 95 % band's 2.36 before any filter runs (docs/estimator-hardware.md, "Consistency: the initial draw")
    att = drawn[:, 6:9]
    assert abs(float(np.mean(att[:, 2] ** 2)) - 0.701) < 1e-3
    assert float(np.mean(np.sum(att**2, axis=1))) < chi2.ppf(0.025, 150) / 50
    with pytest.raises(ValueError, match="at least 4 runs"):
        initial_errors([1, 2, 3], matched=True)


def test_few_runs_fall_back_to_drawn_initial_errors_and_say_so() -> None:
    assert consistency(Mode.TINS, "static", runs=2, duration_s=0.5, seed0=11, processes=1)["initial_errors"] == "drawn"
    r = consistency(Mode.TINS, "static", runs=4, duration_s=0.5, seed0=11, processes=1)
    assert r["initial_errors"] == "matched"
    # the per-axis 1-dof figures and the fifths of the run
    assert len(r["attitude_axes"]["fraction_in_band"]) == 3
    assert len(r["attitude_by_fifth"]) == 5
    assert len(r["velocity_axes"]["rms_error_over_sigma"]) == 3
