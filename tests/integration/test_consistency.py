"""Reduced Monte Carlo consistency check (``alphanav bench`` runs the full one: 50 runs of 20 s per case).

Bound in CI: ANEES inside its 95 % band at >= 75 % of epochs with 16 runs of 8 s (the full check asks >= 90 % over
>= 50 runs; a run's errors are strongly correlated in time, so few runs make a noisy ANEES). The initial errors are
moment-matched over the 16 runs (their covariance is P0 exactly: docs/estimator-hardware.md, "Consistency: the
initial draw"); the sensor errors are drawn per run, so one turn-on bias at 3 sigma still weighs on a whole run.
Innovations: mean within 4 sampling sigmas of 0, variance within 4 sampling sigmas of 1, plus 0.05 (a margin for
the GPS model's 1 cm accuracy floor).
"""

from __future__ import annotations

import pytest

from alphanav.estimator.state import Mode
from alphanav.tools.bench.consistency import consistency

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick


@pytest.mark.parametrize(
    ("mode", "scenario", "biased_gyros"),
    [
        (Mode.AAINS, "car-figure8", False),
        (Mode.TINS, "drone-race", False),
        # gyros with 30 deg/h turn-on biases: AAINS with its 21-state model (docs/estimator-hardware.md)
        (Mode.AAINS, "car-figure8", True),
    ],
)
def test_filter_is_consistent(mode: Mode, scenario: str, biased_gyros: bool) -> None:
    r = consistency(mode, scenario, runs=16, duration_s=8.0, seed0=500, processes=2, biased_gyros=biased_gyros)
    assert r["initial_errors"] == "matched"
    for block in ("position", "velocity", "attitude"):
        assert r[block]["fraction_in_band"] >= 0.75, (block, r[block])
    for kind, s in r["innovations"].items():
        for m in s["mean"]:
            assert abs(m) < 4 * s["mean_sampling_sigma"], (kind, s)
        for v in s["variance"]:
            assert abs(v - 1.0) < 4 * s["variance_sampling_sigma"] + 0.05, (kind, s)
