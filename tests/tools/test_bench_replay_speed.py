"""The replay-speed benchmark runs and its split adds up (its figures come from the command, not tests)."""

from __future__ import annotations

from pathlib import Path

from alphanav.tools.bench.replay_speed import bench, simulated_logs


def test_bench_replay_speed_reports_speed_and_a_split(tmp_path: Path) -> None:
    can, mav = simulated_logs(2.0, tmp_path)
    result = bench(can, mav, repeats=1)
    assert result["log_s"] > 1.9 and result["states"] > 500
    assert result["speed_x_real_time"] > 0 and result["samples"] == 3 * 2000 + 20
    split = result["split_s"]
    total = split["read_and_decode"] + split["estimator"] + split["pipeline_and_rest"]
    assert abs(total - result["replay_wall_s"]["median"]) < 2e-3
    assert split["estimator"] > 0 and split["read_and_decode"] > 0
