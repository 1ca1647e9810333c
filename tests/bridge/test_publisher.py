"""NavPublisher with real Zenoh sessions on loopback: states, decimation, queryables, health, liveliness, close."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest
import zenoh

from alphanav.bridge.client import NavSubscriber, QueryError, ReceivedState
from alphanav.bridge.keys import KeySpace
from alphanav.bridge.publisher import NavPublisher, PublisherConfig
from alphanav.bridge.schema import (
    SCHEMA_HEALTH,
    SCHEMA_NAV_STATE,
    DaemonStatus,
    HealthMessage,
    decode,
    decode_state,
    encoding,
)
from alphanav.bridge.testing import distinct_nav_state, wait_until
from alphanav.estimator.state import TestRatios

Sessions = tuple[zenoh.Session, zenoh.Session]


def _publish_paced(pub: NavPublisher, seqs: range, period_s: float = 0.0005) -> None:
    for seq in seqs:
        pub.publish(distinct_nav_state(seq), t_recv_mono=time.monotonic())
        time.sleep(period_s)
    assert pub.flush(5.0)


def _subscribe(session: zenoh.Session, got: list[ReceivedState], **kwargs: object) -> NavSubscriber:
    sub = NavSubscriber(session, on_state=got.append, **kwargs)  # type: ignore[arg-type]
    return sub


def _wait_publisher_known(session: zenoh.Session, vehicle: str = "vehicle") -> None:
    """Until ``session`` has seen the publisher's liveliness token: a query sent before that may find no
    queryable (the publisher's declarations are still on their way, slowly on a loaded machine); the publisher
    declares its queryables before its token, and one session's declarations arrive in order."""
    with NavSubscriber(session, vehicle=vehicle, fetch_latest=False) as probe:
        assert probe.wait_alive(timeout_s=15.0), "the publisher's token never reached this session"


def test_states_arrive_in_order_equal_with_declared_encoding(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    raw: list[zenoh.Sample] = []
    got: list[ReceivedState] = []
    with NavPublisher(pub_session) as pub, _subscribe(sub_session, got) as sub:
        plain = sub_session.declare_subscriber(pub.keys.state, raw.append)
        assert wait_until(lambda: pub.matching)
        _publish_paced(pub, range(300))
        assert wait_until(lambda: len(got) == 300 and len(raw) == 300)
        plain.undeclare()
        stats = sub.stats()
    assert [r.to_nav_state() for r in got] == [distinct_nav_state(seq) for seq in range(300)]
    assert [r.message.pub_seq for r in got] == list(range(300))
    assert {r.message.run_id for r in got} == {pub.run_id}
    assert str(raw[0].encoding) == "application/json;alphanav.nav_state.v1"
    assert raw[0].priority == zenoh.Priority.REAL_TIME
    assert raw[0].congestion_control == zenoh.CongestionControl.BLOCK
    assert (stats.gaps, stats.lost, stats.received) == (0, 0, 300)
    assert pub.stats().published == 300 and pub.stats().queued == 0


def test_latency_fields_are_on_the_shared_monotonic_clock(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    got: list[ReceivedState] = []
    with NavPublisher(pub_session) as pub, _subscribe(sub_session, got) as sub:
        assert wait_until(lambda: pub.matching)
        t_frames = []
        for seq in range(50):
            t_frames.append(time.monotonic())
            pub.publish(distinct_nav_state(seq), t_recv_mono=t_frames[-1])
        assert wait_until(lambda: len(got) == 50)
        stats = sub.stats()
    for received, t_frame in zip(got, t_frames, strict=True):
        msg = received.message
        assert received.clock == "monotonic"
        assert msg.t_recv_mono == t_frame
        assert t_frame <= msg.t_pub_mono <= received.t_recv_mono
        assert received.latency_s == pytest.approx(received.t_recv_mono - msg.t_pub_mono)
        assert received.frame_latency_s == pytest.approx(received.t_recv_mono - t_frame)
        assert abs(msg.t_pub_unix - time.time()) < 60.0
    assert stats.latency.count == 50 and 0 < stats.latency.p50 <= stats.latency.p99
    assert stats.frame_latency.p50 >= stats.latency.p50


def test_every_nth_state_is_published_and_no_gap_is_reported(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    got: list[ReceivedState] = []
    with NavPublisher(pub_session, PublisherConfig(every_n=4)) as pub, _subscribe(sub_session, got) as sub:
        assert wait_until(lambda: pub.matching)
        _publish_paced(pub, range(40))
        assert wait_until(lambda: len(got) == 10)
        assert [r.message.seq for r in got] == list(range(0, 40, 4))
        assert [r.message.pub_seq for r in got] == list(range(10))
        assert sub.stats().lost == 0
        stats = pub.stats()
    assert (stats.states_in, stats.decimated, stats.accepted, stats.published) == (40, 30, 10, 10)


def test_rate_limit_runs_on_estimator_time() -> None:
    # No Zenoh traffic needed: the decimation decides before the queue. Estimator time runs at 1 kHz here.
    endpoint_free_session = zenoh.open(_isolated_config())
    try:
        with NavPublisher(endpoint_free_session, PublisherConfig(max_rate_hz=100.0)) as pub:
            accepted = [seq for seq in range(1000) if pub.publish(distinct_nav_state(seq))]
            # Time going back (an estimator reset, a new replay) restarts the grid.
            restarted = pub.publish(replace(distinct_nav_state(0), seq=5000))
    finally:
        endpoint_free_session.close()
    assert accepted == list(range(0, 1000, 10))  # exactly every 10 ms of estimator time, no drift
    assert restarted


def _isolated_config() -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", "[]")
    return config


def test_a_late_joiner_gets_the_latest_state_at_once(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    with NavPublisher(pub_session) as pub:
        for seq in range(20):
            pub.publish(distinct_nav_state(seq))
        assert pub.flush()
        _wait_publisher_known(sub_session)  # a late joiner reaches a publisher its session knows
        got: list[ReceivedState] = []
        with _subscribe(sub_session, got) as sub:
            assert len(got) == 1 and got[0].from_query
            assert got[0].to_nav_state() == distinct_nav_state(19)
            assert got[0].message.pub_seq == 19
            # The stream continues from there without a gap.
            assert wait_until(lambda: pub.matching)
            _publish_paced(pub, range(20, 30))
            assert wait_until(lambda: len(got) == 11)
            assert [r.message.seq for r in got] == list(range(19, 30))
            assert sub.stats().gaps == 0
            # Asking again returns nothing new: the stream already delivered that state.
            assert sub.fetch_latest() is None
            assert sub.stats().duplicates == 1 and len(got) == 11


def test_nothing_published_yet_means_no_latest_reply(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    with NavPublisher(pub_session), NavSubscriber(sub_session) as sub:
        assert sub.latest is None
        assert sub.fetch_latest(0.5) is None


def test_status_reply_holds_publisher_counters_settings_and_daemon_status(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    calls = []

    def provider() -> DaemonStatus:
        calls.append(1)
        return DaemonStatus(
            version="0.1.0",
            uptime_s=12.5,
            config_digest="sha256:abc",
            counters={"can0": {"received": 100, "bad_length": 2}},
            rates_hz={"estimator": 1000.0},
        )

    config = PublisherConfig(vehicle="uav7", every_n=2)
    with NavPublisher(pub_session, config, status_provider=provider) as pub:
        for seq in range(10):
            pub.publish(distinct_nav_state(seq))
        assert pub.flush()
        with NavSubscriber(sub_session, vehicle="uav7", fetch_latest=False) as sub:
            assert sub.wait_alive(timeout_s=15.0)  # this session knows the publisher's queryables (as above)
            status = sub.fetch_status(timeout_s=60.0)  # a hang guard: the answer comes, however slowly
    assert status is not None and calls == [1]
    assert status.run_id == pub.run_id and status.vehicle == "uav7"
    assert status.keys == KeySpace(vehicle="uav7").table()
    assert status.settings.every_n == 2 and status.settings.congestion_control == "block"
    assert (status.publisher.states_in, status.publisher.decimated, status.publisher.published) == (10, 5, 5)
    assert status.publisher.status_queries == 1  # this query included
    assert status.daemon is not None and status.daemon.counters["can0"]["bad_length"] == 2
    assert pub.stats().status_queries == 1


def test_a_failing_status_provider_is_an_error_reply_and_counted(sessions: Sessions) -> None:
    pub_session, sub_session = sessions

    def provider() -> DaemonStatus:
        raise RuntimeError("counters unavailable")

    with NavPublisher(pub_session, status_provider=provider) as pub, NavSubscriber(sub_session) as sub:
        assert sub.wait_alive(timeout_s=15.0)  # this session knows the publisher's queryables (as above)
        with pytest.raises(QueryError, match="counters unavailable"):
            sub.fetch_status()
        assert pub.stats().status_errors == 1


def test_health_stream_runs_at_its_period_even_without_states(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    health: list[HealthMessage] = []
    keys = KeySpace()
    listener = sub_session.declare_subscriber(
        keys.health, lambda s: health.append(decode(s.payload.to_bytes(), str(s.encoding), HealthMessage))
    )
    try:
        with NavPublisher(pub_session, PublisherConfig(health_period_s=0.1)) as pub:
            assert wait_until(lambda: len(health) >= 2, 3.0)
            assert health[0].seq is None and health[0].publisher.states_in == 0
            for seq in range(5):
                pub.publish(distinct_nav_state(seq))
            assert wait_until(lambda: health[-1].seq == 4, 3.0)
    finally:
        listener.undeclare()
    last = health[-1]
    assert last.schema == SCHEMA_HEALTH and last.run_id == pub.run_id
    assert (
        last.health == distinct_nav_state(4).health and list(last.health_names) == distinct_nav_state(4).health_names()
    )
    assert last.publisher.published == 5 and last.uptime_s > 0


def test_health_names_a_non_finite_value_instead_of_showing_it_as_no_update_yet(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    payloads: list[bytes] = []
    listener = sub_session.declare_subscriber(KeySpace().health, lambda s: payloads.append(s.payload.to_bytes()))
    try:
        with NavPublisher(pub_session, PublisherConfig(health_period_s=0.1)) as pub:
            assert wait_until(lambda: len(payloads) >= 1, 3.0)
            assert b'"non_finite":[' not in payloads[-1]  # the flag is only on the wire when a value is not finite
            ratios = TestRatios(gyro=math.nan, gps_position=0.5, gps_velocity=None)
            pub.publish(replace(distinct_nav_state(7), test_ratios=ratios))
            assert wait_until(lambda: b'"seq":7' in payloads[-1], 3.0)
    finally:
        listener.undeclare()
    last = decode(payloads[-1], encoding(SCHEMA_HEALTH), HealthMessage)
    assert last.test_ratios is not None
    assert (last.test_ratios.gyro, last.test_ratios.gps_position, last.test_ratios.gps_velocity) == (None, 0.5, None)
    assert last.non_finite == ("test_ratios.gyro",)  # null here means "not finite", not "no update yet"
    assert last.publisher.dropped["non_finite"] == 1  # the state itself was not published


def test_liveliness_token_is_there_while_open_and_gone_after_close(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    changes: list[bool] = []
    with NavSubscriber(sub_session, on_liveliness=changes.append, fetch_latest=False) as sub:
        assert sub.publisher_alive is None
        pub = NavPublisher(pub_session)
        assert sub.wait_alive(True)
        pub.close()
        assert sub.wait_alive(False)
        pub.close()  # idempotent
    assert changes == [True, False]


def test_close_undeclares_the_queryables(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    pub = NavPublisher(pub_session)
    pub.publish(distinct_nav_state(1))
    assert pub.flush()
    _wait_publisher_known(sub_session)
    assert len(list(sub_session.get(pub.keys.state, timeout=1.0))) == 1
    pub.close()
    assert list(sub_session.get(pub.keys.state, timeout=0.5)) == []
    assert list(sub_session.get(pub.keys.status, timeout=0.5)) == []
    assert not pub.publish(distinct_nav_state(2))
    assert pub.stats().dropped["closed"] == 1


def test_close_publishes_what_was_queued(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    got: list[ReceivedState] = []
    with _subscribe(sub_session, got, fetch_latest=False):
        pub = NavPublisher(pub_session)
        assert wait_until(lambda: pub.matching)
        for seq in range(100):
            pub.publish(distinct_nav_state(seq))
        pub.close()
        assert pub.stats().published == 100
        assert wait_until(lambda: len(got) == 100)


def test_a_non_finite_state_is_dropped_counted_and_seen_as_a_gap(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    got: list[ReceivedState] = []
    with NavPublisher(pub_session) as pub, _subscribe(sub_session, got, fetch_latest=False) as sub:
        assert wait_until(lambda: pub.matching)
        pub.publish(distinct_nav_state(0))
        pub.publish(replace(distinct_nav_state(1), height=math.nan))
        pub.publish(distinct_nav_state(2))
        assert wait_until(lambda: len(got) == 2)
        assert pub.flush()
        assert pub.stats().dropped["non_finite"] == 1
        assert [r.message.seq for r in got] == [0, 2]
        assert (sub.stats().gaps, sub.stats().lost) == (1, 1)


def test_msgpack_payloads_decode_to_the_same_states(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    raw: list[zenoh.Sample] = []
    got: list[ReceivedState] = []
    with NavPublisher(pub_session, PublisherConfig(payload_format="msgpack")) as pub, _subscribe(sub_session, got):
        plain = sub_session.declare_subscriber(pub.keys.state, raw.append)
        assert wait_until(lambda: pub.matching)
        _publish_paced(pub, range(10))
        assert wait_until(lambda: len(got) == 10 and len(raw) == 10)
        plain.undeclare()
    assert str(raw[0].encoding) == encoding(SCHEMA_NAV_STATE, "msgpack")
    assert decode_state(raw[0].payload.to_bytes(), str(raw[0].encoding)).seq == 0
    assert [r.to_nav_state() for r in got] == [distinct_nav_state(seq) for seq in range(10)]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"every_n": 0}, "every_n"),
        ({"max_rate_hz": -1.0}, "max_rate_hz"),
        ({"queue_depth": 0}, "queue_depth"),
        ({"priority": "urgent"}, "priority 'urgent'"),
        ({"congestion_control": "wait"}, "congestion_control 'wait'"),
        ({"payload_format": "cbor"}, "payload_format 'cbor'"),
        ({"health_period_s": 0.0}, "health_period_s"),
        ({"vehicle": "uav/1"}, "single key chunk"),
    ],
)
def test_bad_publisher_settings_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PublisherConfig(**kwargs)


def test_status_says_whether_a_subscriber_matches_and_counts_puts_nobody_could_receive(sessions: Sessions) -> None:
    pub_session, sub_session = sessions
    with NavPublisher(pub_session) as pub:
        _publish_paced(pub, range(20))  # nobody subscribes: put, and counted as unmatched
        first = pub.stats()
        assert (first.published, first.published_unmatched, first.subscribers_matching) == (20, 20, False)
        got: list[ReceivedState] = []
        with _subscribe(sub_session, got, fetch_latest=False):
            assert wait_until(lambda: pub.stats().subscribers_matching)  # the listener saw the declaration
            _publish_paced(pub, range(20, 50))
            assert wait_until(lambda: len(got) == 30), [r.message.seq for r in got]
            during = pub.stats()
        assert (during.published, during.published_unmatched) == (50, 20)
        assert wait_until(lambda: not pub.stats().subscribers_matching)  # the subscriber went away
        assert pub.status().publisher.subscribers_matching is False
