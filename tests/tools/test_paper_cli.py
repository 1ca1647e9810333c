"""``alphanav paper --quick``: the reduced reproduction CI runs, with the paper's tolerances asserted."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from alphanav.tools.cli import main

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict, Path]:
    cwd = tmp_path_factory.mktemp("paper")
    buf = io.StringIO()
    with contextlib.chdir(cwd), contextlib.redirect_stdout(buf):
        rc = main(["paper", "--quick", "--json", "--quiet", "--out", "figures"])
    assert sorted(p.name for p in cwd.iterdir()) == ["figures"]  # files only where --out says
    return rc, json.loads(buf.getvalue()), cwd / "figures"


def test_quick_run_passes_every_check_and_prints_one_json_object(quick: tuple[int, dict, Path]) -> None:
    rc, result, out = quick
    assert rc == 0
    assert result["all_checks_pass"], result["checks"]
    assert json.loads((out / "results.json").read_text()) == result
    for name in ("fig14", "table1", "bias_estimation"):
        png = out.parent / result["figures"][name]  # relative to the directory the command ran in
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_table1_row_within_2_percent_over_the_reduced_window(quick: tuple[int, dict, Path]) -> None:
    table = quick[1]["table1"]
    assert table["window_s"] == [1.0, 10.0]
    assert len(table["rows"]) == 11
    for row in table["rows"]:
        for mode in ("TINS", "AINS"):
            cell = row[mode]
            if cell["term"] == "0":
                assert cell["worst_ratio_to_other_architecture"] <= 0.02, (row["key"], mode)
            else:
                assert cell["worst_rel_diff"] <= 0.02, (row["key"], mode, cell)
                assert cell["max_attitude_error_rad"] <= 2e-3  # the linear regime the sizes were chosen for


def test_fig14_runs_follow_eq16_and_the_verdicts_are_reported(quick: tuple[int, dict, Path]) -> None:
    fig = quick[1]["fig14"]
    assert fig["span_s"][1] == pytest.approx(10.0)
    sim = fig["simulated_vs_eq16"]
    assert sim["TINS"]["worst_rel_diff"] < 1e-3
    assert sim["AINS 0.5 mrad/s^2"]["worst_rel_diff"] < 1e-3
    # the GFINS run (paper-12 array, 5 mg on the centre x accelerometer) follows eq. 16's structure with its H^+
    # biases within 2 % (1.6 % at 10 s) and ends at 0.79 of eq. 16's own GFINS line
    gf = sim["GFINS"]
    assert gf["worst_rel_diff"] < 0.02
    assert gf["run_over_eq16_at_end"] == pytest.approx(0.794, abs=0.005)
    for key in ("statements_eq16", "statements_simulated"):
        s = fig[key]
        assert s["same_order_up_to_1s"]["holds"] is True
        if key == "statements_eq16":
            assert s["tins_lowest_after_2s"]["holds"] is True
        else:  # the GFINS run is 0.3 % below TINS at 2.00 s: TINS is lowest from 2.01 s on
            assert s["tins_lowest_after_2s"]["tins_lowest_from_s"] == pytest.approx(2.01, abs=0.011)
        # with the paper's biases and a 10 s span the 5 mrad/s^2 AINS is also within 10x TINS (9.0): false
        assert s["only_smallest_ains_near_tins_at_end"]["holds"] is False
        assert "AINS 5 mrad/s^2" in s["only_smallest_ains_near_tins_at_end"]["within_an_order"]


def test_observability_rank_6_spanned_by_rate_error_and_angular_accel_bias(quick: tuple[int, dict, Path]) -> None:
    obs = quick[1]["observability"]
    assert obs["rank"] == 6
    assert obs["max_principal_angle_rad"] < 1e-12
    assert obs["observable_states"] == [f"domega_b[{i}]" for i in range(3)] + [f"b_alpha[{i}]" for i in range(3)]


def test_bias_estimate_converges_with_a_consistent_covariance(quick: tuple[int, dict, Path]) -> None:
    mc = quick[1]["bias_estimation"]
    lo, hi = mc["nees_band_95"]
    assert lo < mc["nees_mean_at_end"] < hi
    assert max(mc["sigma_at_end_over_prior"]) < 0.5
    assert mc["rms_error_at_end_mradps2"] < 0.5 * mc["prior_sigma_mradps2"]
    h = mc["horizontal_error_at_end_m"]
    assert h["AAINS"]["rms"] < h["AINS"]["rms"]


def test_runs_below_two_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["paper", "--runs", "1"]) == 2
    assert "--runs" in capsys.readouterr().err


def test_without_out_nothing_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # The runs are the fixture's (minutes at full size); here only where the command puts its output matters.
    from alphanav.tools.paper import main as paper_main

    seen: list[Path | None] = []

    def reproduce(settings: object, out: Path | None, log: object = None) -> dict:
        seen.append(out)
        return {"all_checks_pass": True, "checks": {}}

    monkeypatch.setattr(paper_main, "reproduce", reproduce)
    monkeypatch.chdir(tmp_path)
    assert main(["paper", "--quick", "--json", "--quiet"]) == 0
    assert seen == [None]
    assert json.loads(capsys.readouterr().out) == {"all_checks_pass": True, "checks": {}}
    assert list(tmp_path.iterdir()) == []
