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


def test_bench_batch_against_per_frame_writes_the_same_states(tmp_path: Path) -> None:
    from alphanav.tools.bench.replay_speed import batch_vs_per_frame

    can, mav = simulated_logs(2.0, tmp_path)
    result = batch_vs_per_frame(can, mav, repeats=1)
    w, d = result["with_out"], result["can_read_decode"]
    assert w["states_identical"] and w["blf_states_identical"] and w["states"] > 500
    assert w["batch_x_real_time"] > 0 and w["per_frame_x_real_time"] > 0 and w["batch_blf_x_real_time"] > 0
    assert d["frames"] == 6 * 2000 + 5 * 20 and d["batch_frames_per_s"] > 0  # IMU, and GPS frames filtered
    assert d["blf_batch_frames_per_s"] > 0 and d["blf_per_frame_frames_per_s"] > 0


def test_bench_batch_split_names_every_piece(tmp_path: Path) -> None:
    from alphanav.tools.bench.replay_speed import batch_split

    can, mav = simulated_logs(2.0, tmp_path)
    split = batch_split(can, mav, repeats=1)
    pieces = split["cpu_us_per_epoch"]
    assert set(pieces) == {
        "read_decode_can",
        "read_decode_mavlink",
        "merge_by_runs",
        "estimator",
        "pipeline",
        "out_writer",
    }
    assert split["epochs"] > 500 and pieces["estimator"] > 0 and pieces["out_writer"] > 0
    assert abs(sum(pieces.values()) - split["cpu_us_per_epoch_total"]) < 0.1
