"""Table 1 pieces of ``alphanav paper``: injections, resolution and linearity, the long-time Schuler limit,
cells whose source the architecture lacks, the GFINS column (the full table runs in test_paper_cli)."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.estimator import analysis
from alphanav.estimator.state import Mode
from alphanav.tools.paper import table1
from alphanav.tools.paper.stationary import run_north


@pytest.mark.parametrize("key", sorted(table1.INJECTIONS))
def test_each_injection_puts_its_size_on_the_row_axis_only(key: str) -> None:
    size = table1.INJECTIONS[key].size
    errors, initial, exact = table1.inject(key, size)
    assert exact == pytest.approx(size, rel=1e-12)
    axis = {"n": 0, "e": 1, "d": 2}[key[-1]]
    injected = [
        errors.accel.to_si().bias,
        errors.gyro.to_si().bias,
        errors.angular_accel.to_si().bias,
        np.array(initial.position_n_m),
        np.array(initial.velocity_n_mps),
        np.array(initial.attitude_n_rad),
        np.array(initial.angular_rate_b_rps),
    ]
    nonzero = [(i, j) for i, v in enumerate(injected) for j in range(3) if v[j] != 0.0]
    assert len(nonzero) == 1 and nonzero[0][1] == axis


def test_the_smallest_term_is_resolved_and_linear() -> None:
    """Angular-accelerometer bias D in AINS: 5e-12 m at 1 s. A run at a thousandth of the size, scaled back,
    gives the same trace: neither the position resolution nor nonlinearity shows."""
    result = table1.check_table1(
        keys=("angular_accel_bias_d",), duration_s=2.0, long_duration_s=None, nonlinear_example=False
    )
    cell = result.cells[("angular_accel_bias_d", Mode.AINS)]
    assert abs(cell.trace.north_m[cell.window][0]) < 1e-11
    assert cell.worst < 1e-3
    assert cell.linearity is not None and cell.linearity < 1e-6
    assert result.cells[("angular_accel_bias_d", Mode.TINS)].worst == 0.0  # TINS has no angular accelerometer


def test_the_accelerometer_term_leaves_2_percent_where_the_schuler_loop_predicts() -> None:
    lr = table1.long_run("accel_bias_n", Mode.TINS, duration_s=450.0, rate_hz=20.0, record_every_s=2.0)
    assert lr.predicted_s == pytest.approx(395.0, abs=1.0)  # sqrt(0.02 * 12) / w_s
    assert lr.exceeds_s is not None
    assert abs(lr.exceeds_s - lr.predicted_s) < 4.0
    assert lr.rel_diff[lr.time_s.searchsorted(60.0)] < 1e-3


def test_a_tins_initial_rate_error_lives_for_one_step_only() -> None:
    """TINS reads its rate from the gyro at every epoch: a wrong rate at the start turns the attitude by
    dw dt / 2 in the first step, a position error 3 dt / (2 t) of the AINS term g t^3/6 dw (Table 1: 0)."""
    _, initial, size = table1.inject("initial_angular_rate_e", 1e-6)
    tr = run_north(Mode.TINS, initial=initial, duration_s=2.0, record_every_s=0.5, record_from_s=1.0)
    ains_term = analysis.north_error("initial_angular_rate_e", "AINS", tr.time_s, size, tr.lat0, tr.g)
    np.testing.assert_allclose(np.abs(tr.north_m) / ains_term, 1.5e-3 / tr.time_s, rtol=2e-3)


def test_the_gfins_column() -> None:
    text, term = table1.gfins_term("accel_bias_n")
    assert "eq. 16" in text and term is not None
    t = np.array([1.0, 10.0])
    np.testing.assert_allclose(term(t, 1e-3, 0.6, 9.8), 1e-3 * (t**2 / 8 + 9.8 * t**4 / 96))
    for key in ("gyro_bias_e", "gyro_bias_d", "angular_accel_bias_e", "angular_accel_bias_d"):
        assert table1.gfins_term(key)[1] is None
    _, rate = table1.gfins_term("initial_angular_rate_e")
    assert rate is not None and rate(t, 1e-6, 0.6, 9.8) == pytest.approx(9.8 * t**3 / 6 * 1e-6)


def test_the_report_lists_every_disagreement_and_the_gfins_cell() -> None:
    result = table1.check_table1(
        keys=("accel_bias_n",), duration_s=1.5, long_duration_s=None, linearity=False, nonlinear_example=False
    )
    d = result.to_dict()
    assert d["disagreements"][: len(analysis.TABLE1_DISAGREEMENTS)] == list(analysis.TABLE1_DISAGREEMENTS)
    assert d["disagreements"][len(analysis.TABLE1_DISAGREEMENTS) :] == list(table1.MORE_DISAGREEMENTS)
    (row,) = d["rows"]
    assert row["TINS"]["ok"] and row["AINS"]["ok"]
    assert row["GFINS"]["at_end_m"] == pytest.approx(1e-3 * (1.5**2 / 8 + result.g * 1.5**4 / 96), rel=1e-9)
