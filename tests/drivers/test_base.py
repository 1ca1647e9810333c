"""Shared driver helpers: rejection counting, wrapping sequence counters, wrapping clocks, the source contract."""

from __future__ import annotations

import pytest

from alphanav.drivers.base import (
    ClockUnwrapper,
    LinkState,
    Reconnect,
    RejectionCounter,
    SequenceTracker,
    SeqVerdict,
    SourceHealth,
)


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


def test_reconnect_backs_off_doubling_to_the_maximum_and_starts_over_once_data_flows() -> None:
    r = Reconnect(0.1, 0.5, now=0.0)
    assert r.state is LinkState.OPENING and r.due(0.0)
    now, delays = 0.0, []
    for _ in range(5):
        r.failed("refused", now)
        delays.append(round(r.next_attempt - now, 9))
        assert r.state is LinkState.DOWN and not r.due(now) and r.reopen_in_s(now) == pytest.approx(delays[-1])
        now = r.next_attempt
        assert r.due(now)
    assert delays == [0.1, 0.2, 0.4, 0.5, 0.5] and r.failures == 5 and r.last_error == "refused"
    r.opened()
    assert r.state is LinkState.UP and r.opens == 1 and r.reopen_in_s(now) is None
    r.failed("reset", now)  # no data came through since the last failure: the doubling goes on
    assert r.next_attempt - now == pytest.approx(0.5)
    r.opened()
    r.data_flowed()
    r.failed("reset again", now)
    assert r.next_attempt - now == pytest.approx(0.1)
    r.closed()
    r.failed("late", now)  # a failure seen while closing does not reopen a closed link
    assert r.state is LinkState.CLOSED


def test_source_health_counters_are_the_same_keys_for_every_driver() -> None:
    h = SourceHealth(
        source="x",
        link=LinkState.UP,
        frames=10,
        rejected={"bad_length": 2, "sequence_gap": 1},
        rejected_total=2,
        ignored={"unmapped": 3},
        opens=1,
        failures=0,
        stalls=0,
        counts={"lost_epochs": 4},
    )
    assert h.counters() == {
        "frames": 10,
        "rejected": 2,
        "ignored": 3,
        "lost_epochs": 4,
        "link_opens": 1,
        "link_failures": 0,
        "link_stalls": 0,
        "rejected.bad_length": 2,
        "rejected.sequence_gap": 1,
        "ignored.unmapped": 3,
    }
    assert not h.finished and SourceHealth(source="x", link=LinkState.ENDED, frames=0).finished
