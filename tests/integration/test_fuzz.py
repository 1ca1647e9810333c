"""Random frames and bytes through the drivers into the estimator (the bench runs 10^6 of each; CI fewer)."""

from __future__ import annotations

from alphanav.tools.bench.fuzz import fuzz_can, fuzz_mavlink


def test_random_can_frames_are_all_counted_and_never_raise() -> None:
    r = fuzz_can(n_frames=30_000, seed=2)
    assert r["exceptions"] == 0 and r["internal_errors"] == 0, r
    assert r["accounted"] and r["discarding_counted"], r
    assert r["rejected_total"] > 10_000 and r["samples"] > 1_000
    assert r["estimator_states"] > 1_000 and r["estimator_finite"]


def test_random_mavlink_bytes_are_all_counted_and_never_raise() -> None:
    r = fuzz_mavlink(n_bytes=150_000, seed=2)
    assert r["exceptions"] == 0 and r["internal_errors"] == 0, r
    assert r["bytes_discarded"] > 100_000
    assert r["samples"] > 100
    assert r["rejected_total"] + sum(r["ignored"].values()) > 0
    assert r["estimator_finite"]
