"""Fig. 14's statements as ``alphanav paper`` checks them, on eq. 16 (the runs are in test_paper_cli)."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.tools.paper import fig14

G = 9.7949  # normal gravity at the simulator's start (32.78 deg, 200 m)


def _grid(span_s: float) -> np.ndarray:
    return np.arange(1, round(span_s / 0.01) + 1) * 0.01


def test_the_three_statements_on_eq16_over_10_s() -> None:
    t = _grid(10.0)
    s = fig14.statements(t, fig14.analytic_curves(t, G))
    s1, s2, s3 = s["same_order_up_to_1s"], s["tins_lowest_after_2s"], s["only_smallest_ains_near_tins_at_end"]
    # GFINS has t^2/8 where the others have t^2/2: a ratio of 4 at small t, 4.04 at 1 s
    assert s1["holds"] and s1["max_ratio"] == pytest.approx(4.035, abs=5e-3)
    # TINS drops below GFINS, the last to cross it, at 1.93 s
    assert s2["holds"] and s2["tins_lowest_from_s"] == pytest.approx(1.93, abs=0.011)
    assert not s3["holds"]
    assert s3["ratios_to_tins_at_end"]["AINS 5 mrad/s^2"] == pytest.approx(9.03, abs=0.01)
    assert s3["within_an_order"] == ["AINS 5 mrad/s^2", "AINS 0.5 mrad/s^2"]


def test_statement_3_holds_for_spans_ending_between_10_6_and_34_9_s() -> None:
    ((start, end),) = fig14.statement3_spans(G)
    assert start == pytest.approx(10.6, abs=0.011)
    assert end == pytest.approx(34.87, abs=0.011)
    t = _grid(12.0)
    assert fig14.statements(t, fig14.analytic_curves(t, G))["only_smallest_ains_near_tins_at_end"]["holds"]


def test_a_statement_fails_when_the_curves_say_otherwise() -> None:
    t = _grid(10.0)
    curves = fig14.analytic_curves(t, G)
    curves["TINS"] = curves["TINS"] * 100.0  # TINS now far above the others at the end
    s = fig14.statements(t, curves)
    assert not s["same_order_up_to_1s"]["holds"]
    assert not s["tins_lowest_after_2s"]["holds"]
    assert s["tins_lowest_after_2s"]["tins_lowest_from_s"] is None
