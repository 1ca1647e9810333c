"""The CAN decode benchmark runs and measures what it says (its figures come from the command, not tests)."""

from __future__ import annotations

from alphanav.tools.bench.can_decode import bench_can_decode, make_frames


def test_bench_can_decode_reports_both_rates_on_a_clean_stream() -> None:
    result = bench_can_decode(n_frames=201 * 6 + 3 * 5, repeats=1)  # IMU epochs 0..200, GPS at 0, 100, 200
    assert result["rejections"] == {}  # the benchmark's stream is valid: every frame ends in a sample
    assert result["samples"] == 201 * 3 + 3
    for key in ("decoder_frames_per_s", "cantools_frames_per_s", "extract_frames_per_s"):
        assert result[key] > 0
    ratio = result["decoder_frames_per_s"] / result["cantools_frames_per_s"]
    assert abs(result["ratio"] - ratio) < 1e-2 * ratio


def test_the_stream_is_the_1khz_reference_sensor() -> None:
    frames = make_frames(101 * 6 + 2 * 5)  # epochs 0..100
    ids = [m.arbitration_id for m in frames]
    assert ids[:11] == [0x100, 0x101, 0x102, 0x103, 0x104, 0x105, 0x120, 0x121, 0x122, 0x123, 0x124]
    assert ids.count(0x120) == 2  # GPS every 100th epoch: epochs 0 and 100
