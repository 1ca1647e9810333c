"""NavSubscriber with real Zenoh sessions: restarts, undecodable samples, foreign clocks, failing callbacks."""

from __future__ import annotations

import time

import zenoh

from alphanav.bridge.client import NavSubscriber, ReceivedState
from alphanav.bridge.keys import KeySpace
from alphanav.bridge.publisher import NavPublisher
from alphanav.bridge.schema import SCHEMA_NAV_STATE, encode_state, encoding, state_message
from alphanav.bridge.testing import distinct_nav_state, wait_until
from alphanav.bridge.tracking import SeqVerdict

Sessions = tuple[zenoh.Session, zenoh.Session]


def test_a_publisher_restart_is_detected(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    got: list[ReceivedState] = []
    with NavSubscriber(sub_session, on_state=got.append, fetch_latest=False) as sub:
        for run in range(2):
            with NavPublisher(pub_session) as pub:
                assert wait_until(lambda: pub.matching)
                for seq in range(5):
                    pub.publish(distinct_nav_state(seq))
                assert wait_until(lambda: len(got) == 5 * (run + 1))  # noqa: B023
        stats = sub.stats()
    verdicts = [r.check.verdict for r in got]
    assert verdicts == [SeqVerdict.FIRST] + [SeqVerdict.NEXT] * 4 + [SeqVerdict.RESTART] + [SeqVerdict.NEXT] * 4
    assert got[0].message.run_id != got[5].message.run_id
    # The new run was seen from its first state: a restart, and nothing lost.
    assert (stats.restarts, stats.gaps, stats.lost) == (1, 0, 0)
    assert [r.to_nav_state() for r in got] == [distinct_nav_state(seq) for seq in range(5)] * 2


def test_restart_seen_mid_run_reports_the_states_missed(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    got: list[ReceivedState] = []
    keys = KeySpace()
    with NavSubscriber(sub_session, on_state=got.append, fetch_latest=False) as sub:
        with NavPublisher(pub_session) as first:
            assert wait_until(lambda: first.matching)
            for seq in range(5):
                first.publish(distinct_nav_state(seq))
            assert wait_until(lambda: len(got) == 5)
        # A second run whose first 7 states never reached us: put its 8th (pub_seq 7) directly.
        run_id = "feedfacefeedfacefeedfacefeedface"
        msg = state_message(
            distinct_nav_state(100), run_id=run_id, pub_seq=7, t_pub_mono=time.monotonic(), t_pub_unix=time.time()
        )
        pub_session.put(keys.state, encode_state(msg), encoding=encoding(SCHEMA_NAV_STATE))
        assert wait_until(lambda: len(got) == 6)
        stats = sub.stats()
    assert (got[-1].check.verdict, got[-1].check.missed) == (SeqVerdict.RESTART, 7)
    assert (stats.restarts, stats.gaps, stats.lost, stats.run_id, stats.last_pub_seq) == (1, 1, 7, run_id, 7)


def test_undecodable_samples_are_counted_by_reason_and_not_delivered(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    got: list[ReceivedState] = []
    keys = KeySpace()
    with NavSubscriber(sub_session, on_state=got.append, fetch_latest=False) as sub:
        with NavPublisher(pub_session) as pub:  # the publisher declares the route; we put beside it
            assert wait_until(lambda: pub.matching)
            pub_session.put(keys.state, b"{}", encoding="application/json;alphanav.nav_state.v1")
            pub_session.put(keys.state, b"{}", encoding="text/plain")
            pub_session.put(keys.state, b"{}", encoding="application/json;alphanav.nav_state.v2")
            pub.publish(distinct_nav_state(0))
            assert wait_until(lambda: len(got) == 1)
        assert sub.stats().decode_errors == {"malformed": 1, "unknown_encoding": 1, "schema_mismatch": 1}
    assert got[0].to_nav_state() == distinct_nav_state(0)


def test_a_state_from_another_host_is_timed_with_the_wall_clock(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    got: list[ReceivedState] = []
    keys = KeySpace()
    with NavSubscriber(sub_session, on_state=got.append, fetch_latest=False), NavPublisher(pub_session) as pub:
        assert wait_until(lambda: pub.matching)
        # Monotonic times of a foreign clock are meaningless here; the publisher's own delay still counts.
        msg = state_message(
            distinct_nav_state(0),
            run_id="r",
            pub_seq=0,
            t_pub_mono=1.0e6 + 0.004,
            t_pub_unix=time.time(),
            t_recv_mono=1.0e6,
            mono_clock_id="another-host-boot-id",
        )
        pub_session.put(keys.state, encode_state(msg), encoding=encoding(SCHEMA_NAV_STATE))
        assert wait_until(lambda: len(got) == 1)
    received = got[0]
    assert received.clock == "unix"
    assert 0 < received.latency_s < 5.0
    assert received.frame_latency_s is not None
    assert abs(received.frame_latency_s - (received.latency_s + 0.004)) < 1e-6


def test_a_failing_callback_is_counted_and_the_subscription_goes_on(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    seen: list[int] = []

    def on_state(received: ReceivedState) -> None:
        seen.append(received.message.seq)
        if received.message.seq == 1:
            raise ValueError("consumer bug")

    with NavPublisher(pub_session) as pub, NavSubscriber(sub_session, on_state=on_state, fetch_latest=False) as sub:
        assert wait_until(lambda: pub.matching)
        for seq in range(3):
            pub.publish(distinct_nav_state(seq))
        assert wait_until(lambda: len(seen) == 3)
        assert sub.stats().callback_errors == 1
        assert sub.stats().received == 3


def test_the_callback_may_read_the_stats(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    counts: list[int] = []
    holder: list[NavSubscriber] = []

    def on_state(received: ReceivedState) -> None:
        counts.append(holder[0].stats().received)

    with NavPublisher(pub_session) as pub, NavSubscriber(sub_session, on_state=on_state, fetch_latest=False) as sub:
        holder.append(sub)
        assert wait_until(lambda: pub.matching)
        for seq in range(3):
            pub.publish(distinct_nav_state(seq))
        assert wait_until(lambda: len(counts) == 3)
    assert counts == [1, 2, 3]
