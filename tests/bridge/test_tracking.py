"""Gap tracking by (run_id, pub_seq) and latency percentiles."""

from __future__ import annotations

import math

from alphanav.bridge.tracking import GapTracker, LatencyWindow, SeqVerdict, percentiles


def test_in_order_stream_has_no_gap_and_a_late_join_is_not_a_loss() -> None:
    tracker = GapTracker()
    verdicts = [tracker.check("run-a", seq).verdict for seq in range(500, 505)]
    assert verdicts == [SeqVerdict.FIRST] + [SeqVerdict.NEXT] * 4
    assert (tracker.gaps, tracker.lost, tracker.last_seq, tracker.run_id) == (0, 0, 504, "run-a")


def test_a_jump_is_one_gap_with_the_missing_count() -> None:
    tracker = GapTracker()
    tracker.check("r", 0)
    check = tracker.check("r", 5)
    assert (check.verdict, check.missed) == (SeqVerdict.GAP, 4)
    tracker.check("r", 6)
    tracker.check("r", 9)
    assert (tracker.gaps, tracker.lost) == (2, 6)


def test_duplicates_and_late_states_do_not_move_the_baseline() -> None:
    tracker = GapTracker()
    for seq in (0, 1, 2):
        tracker.check("r", seq)
    assert tracker.check("r", 2).verdict is SeqVerdict.DUPLICATE
    assert tracker.check("r", 1).verdict is SeqVerdict.OLD
    assert tracker.check("r", 3).verdict is SeqVerdict.NEXT
    assert (tracker.duplicates, tracker.out_of_order, tracker.gaps) == (1, 1, 0)


def test_a_publisher_restart_counts_the_states_of_the_new_run_not_seen() -> None:
    tracker = GapTracker()
    for seq in range(10):
        tracker.check("old", seq)
    check = tracker.check("new", 3)  # 0, 1, 2 of the new run were lost
    assert (check.verdict, check.missed) == (SeqVerdict.RESTART, 3)
    assert (tracker.restarts, tracker.gaps, tracker.lost, tracker.run_id) == (1, 1, 3, "new")
    again = tracker.check("newer", 0)  # a restart seen from its first state loses nothing
    assert (again.verdict, again.missed, tracker.lost) == (SeqVerdict.RESTART, 0, 3)
    assert tracker.restarts == 2


def test_percentiles_are_nearest_rank() -> None:
    values = [float(v) for v in range(1, 101)]  # 1..100
    summary = percentiles(reversed(values))
    assert (summary.count, summary.p50, summary.p99, summary.max) == (100, 50.0, 99.0, 100.0)
    empty = percentiles([])
    assert empty.count == 0 and math.isnan(empty.p50)


def test_latency_window_keeps_the_latest_values_only() -> None:
    window = LatencyWindow(size=3)
    for v in (10.0, 1.0, 2.0, 3.0):
        window.add(v)
    summary = window.summary()
    assert (summary.count, summary.max) == (3, 3.0)
