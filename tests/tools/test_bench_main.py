"""``alphanav bench --quick --json``, with tiny sizes: one JSON object, every figure present and numeric."""

from __future__ import annotations

import json
import math

import pytest

from alphanav.tools import cli
from alphanav.tools.bench import main as bench_main

#: Every part, as small as it still measures something (CI time).
TINY = bench_main.Sizes(
    can_frames=2_000,
    can_repeats=1,
    dronecan_frames=1_000,
    dronecan_repeats=1,
    mavlink_messages=2_000,
    mavlink_repeats=1,
    estimator_duration_s=2.0,
    estimator_repeats=1,
    e2e_duration_s=4.0,
    e2e_skip_s=1.0,
    memory_warmup_s=1.0,
    memory_period_s=0.25,
    replay_log_s=2.0,
    replay_repeats=1,
    consistency_runs=2,
    consistency_duration_s=2.0,
    consistency_cases=(("AAINS", "car-figure8"),),
    consistency_processes=1,
    gyro_bias_outage_s=2.0,
    gyro_bias_outage_start_s=2.0,
    gyro_bias_biases_dph=(1000.0,),
    gyro_bias_rate_hz=50.0,
    fault_scenarios=("accel_clipping",),
    fuzz_can_frames=3_000,
    fuzz_mavlink_bytes=20_000,
    ros2_states=200,
    damaged_log_s=1.5,
)


@pytest.mark.slow
def test_quick_json_reports_every_figure_as_a_number(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(bench_main, "QUICK", TINY)
    assert cli.main(["bench", "--quick", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)  # one JSON object, nothing else on stdout
    assert report["command"] == "alphanav bench --quick --json"
    assert report["sizes"]["can_frames"] == 2_000
    m = report["machine"]
    assert m["cpu_model"] and m["cores"] >= 1 and m["python"] and m["numpy"]
    assert len(m["load_avg_before"]) == len(m["load_avg_after"]) == 3
    assert set(report["parts"]) == {name for name, _ in bench_main.PARTS} == set(report["details"])
    sections = {f["section"].split(" ")[0] for f in report["figures"]}
    assert sections >= {
        "CAN",
        "MAVLink",
        "Estimator",
        "End",
        "Memory",
        "Replay",
        "Consistency",
        "Gyro",
        "Faults",
        "Fuzz",
    }
    for f in report["figures"]:
        assert isinstance(f["value"], int | float) and math.isfinite(f["value"]), f
        assert f["verdict"] in ("pass", "miss", "") and (f["verdict"] == "") == (f["target"] == ""), f
    labels = {f["label"] for f in report["figures"]}
    assert "frame received -> state in a subscriber, p99" in labels and "states lost" in labels
    assert any(label.startswith("AAINS epoch") and label.endswith("median") for label in labels)
    s = report["summary"]
    assert s["pass"] + s["miss"] + s["info"] == len(report["figures"])
    assert report["details"]["end_to_end"]["memory"]["samples"] >= 4
    assert report["details"]["faults"][0]["passed"]  # accel_clipping
    # the same report as tables
    text = bench_main.table_text(report)
    assert "decode + validation (driver)" in text and "pass" in text
    assert bench_main.table_markdown(report).count("\n| ") == len(report["figures"]) + 2  # and its two header rows


def test_memory_summary_fits_the_slope_after_the_warm_up() -> None:
    samples = [(0.0, 100), (1.0, 50_000)] + [(float(t), 60_000 + 2 * t) for t in range(2, 62)]
    m = bench_main.memory_summary(samples, 70_000, warmup_s=2.0)
    assert m["slope_kib_per_min"] == pytest.approx(120.0)  # 2 KiB/s
    assert m["rss_after_warmup_kib"] == 60_004 and m["rss_end_kib"] == 60_122 and m["rss_peak_kib"] == 70_000
    assert m["growth_after_warmup_kib"] == 118 and m["window_s"] == 59.0
