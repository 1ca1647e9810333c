"""Shared driver helpers: rejection counting, wrapping sequence counters, wrapping clocks."""

from __future__ import annotations

from alphanav.drivers.base import ClockUnwrapper, RejectionCounter, SequenceTracker, SeqVerdict


def test_rejection_counter_counts_by_reason_and_keeps_latest_detail() -> None:
    rc = RejectionCounter("can0")
    rc.reject("bad_length", "id 0x100: 7 bytes, expected 8")
    rc.reject("bad_length", "id 0x101: 3 bytes, expected 8")
    rc.reject("unknown_id")
    assert rc.snapshot() == {"bad_length": 2, "unknown_id": 1}
    assert rc.total == 3
    assert rc.last_detail["bad_length"].startswith("id 0x101")


def test_sequence_tracker_verdicts_across_the_wrap() -> None:
    t = SequenceTracker(256)
    assert t.check(254)[0] is SeqVerdict.FIRST
    assert t.check(255)[0] is SeqVerdict.NEXT
    assert t.check(0)[0] is SeqVerdict.NEXT  # wrap
    assert t.check(0)[0] is SeqVerdict.DUPLICATE
    assert t.check(3) == (SeqVerdict.GAP, 3)
    assert t.lost == 2
    assert t.check(2)[0] is SeqVerdict.OLD
    assert t.check(4)[0] is SeqVerdict.NEXT  # the old value did not move the tracker


def test_clock_unwrapper_unwraps_and_refuses_backwards() -> None:
    c = ClockUnwrapper(2**32, 1e-6)
    assert c.unwrap(2**32 - 1000) == (2**32 - 1000) * 1e-6
    assert c.unwrap(500) == (2**32 + 500) * 1e-6  # wrapped
    assert c.unwrap(400) is None  # 100 us backwards: not a wrap
    assert c.peek(600) == (2**32 + 600) * 1e-6
    assert c.unwrap(600) == (2**32 + 600) * 1e-6


def test_sequence_tracker_half_the_modulus_forward_is_late_and_max_behind_moves_the_border() -> None:
    t = SequenceTracker(256)
    t.check(0)
    assert t.check(127) == (SeqVerdict.GAP, 127)  # less than half forward: a gap
    assert t.check(255) == (SeqVerdict.OLD, -128)  # exactly half: late, as the docstring says
    m = SequenceTracker(256, max_behind=32)
    m.check(0)
    assert m.check(200) == (SeqVerdict.GAP, 200)  # 56 behind is beyond max_behind: a gap of 199 lost
    assert m.check(168)[0] is SeqVerdict.OLD  # 32 behind: late
    assert m.check(167) == (SeqVerdict.GAP, 223) and m.lost == 199 + 222
