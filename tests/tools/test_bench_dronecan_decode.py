"""The DroneCAN decode benchmark measures what it says: the same transfers through both decoders, no rejection."""

from __future__ import annotations

from alphanav.tools.bench.dronecan_decode import bench_dronecan_decode


def test_both_paths_decode_every_transfer() -> None:
    r = bench_dronecan_decode(n_frames=600, repeats=1)
    assert r["n_frames"] >= 600
    assert r["rejections"] == {}
    assert r["transfers"] == r["library_transfers"] > 50
    # every RawIMU gives two samples, every triad and Fix2 one; NodeStatus none
    assert r["samples"] > r["transfers"]
    assert r["decoder_frames_per_s"] > 0 and r["library_frames_per_s"] > 0
    assert abs(r["ratio"] - r["decoder_frames_per_s"] / r["library_frames_per_s"]) < 0.01 * r["ratio"]
