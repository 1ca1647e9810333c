"""The consistency bench's outage option and per-axis attitude figures (tools/bench/consistency.py), tiny."""

from __future__ import annotations

import math

from alphanav.estimator.state import Mode
from alphanav.tools.bench.consistency import consistency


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
