"""Time of validity: the optional v1 fields, their compatibility with first-v1 decoders, the clock mapping."""

from __future__ import annotations

import time
from pathlib import Path

import msgspec
import pytest

from alphanav.bridge import publisher as publisher_mod
from alphanav.bridge.schema import (
    SCHEMA_NAV_STATE,
    NavStateMessage,
    PayloadFormat,
    decode_state,
    encode_state,
    encoding,
    state_message,
)
from alphanav.bridge.testing import distinct_nav_state
from alphanav.bridge.timeref import ClockReference, TimeBase

GOLDEN = Path(__file__).parent / "golden"
#: the optional fields added in v1, in their order (gyro_bias_std_b: the 21-state AAINS, issue 14)
_NEW_FIELDS = ("time_base", "time_unix", "gyro_bias_std_b")


def _first_v1_struct() -> type[msgspec.Struct]:
    """NavStateMessage as the first v1 publishers defined it: every field before the optional ones added later."""
    fields = [(name, object) for name in NavStateMessage.__struct_fields__ if name not in _NEW_FIELDS]
    return msgspec.defstruct("FirstV1NavState", fields, kw_only=True)


def _message(seq: int, **extra: object) -> NavStateMessage:
    return state_message(
        distinct_nav_state(seq),
        run_id="r" * 32,
        pub_seq=seq,
        t_pub_mono=10.0,
        t_pub_unix=1767225600.5,
        **extra,  # type: ignore[arg-type]
    )


def test_new_fields_are_the_last_ones_and_have_defaults() -> None:
    assert NavStateMessage.__struct_fields__[-len(_NEW_FIELDS) :] == _NEW_FIELDS
    defaults = NavStateMessage.__struct_defaults__
    assert len(defaults) == len(_NEW_FIELDS) and defaults == ("", None, None)


def test_without_time_fields_the_payload_is_what_first_v1_publishers_wrote() -> None:
    # the committed golden payload predates the new fields: the code still writes it byte for byte
    golden = (GOLDEN / "nav_state.v1.json").read_bytes()
    msg = decode_state(golden, encoding(SCHEMA_NAV_STATE))
    assert msg.time_base == "" and msg.time_unix is None
    assert encode_state(msg) == golden
    assert b"time_unix" not in golden and b"time_base" not in golden


@pytest.mark.parametrize("fmt", [PayloadFormat.JSON, PayloadFormat.MSGPACK])
def test_a_first_v1_decoder_reads_a_state_with_time_fields(fmt: PayloadFormat) -> None:
    msg = _message(7, time_base="host_monotonic", time_unix=1767225600.25)
    payload = encode_state(msg, fmt)
    assert b"time_unix" in payload
    decoder = msgspec.json.Decoder if fmt is PayloadFormat.JSON else msgspec.msgpack.Decoder
    old = decoder(_first_v1_struct()).decode(payload)
    assert old.seq == 7 and old.time == msg.time  # type: ignore[attr-defined]
    back = decode_state(payload, encoding(SCHEMA_NAV_STATE, fmt))
    assert back.time_base == "host_monotonic" and back.time_unix == 1767225600.25


@pytest.mark.parametrize("fmt", [PayloadFormat.JSON, PayloadFormat.MSGPACK])
def test_a_first_v1_decoder_reads_a_state_with_the_gyro_bias_sigma(fmt: PayloadFormat) -> None:
    from dataclasses import replace

    state = replace(distinct_nav_state(8), gyro_bias_std_b=(1e-4, 2e-4, 3e-4))
    msg = state_message(state, run_id="r" * 32, pub_seq=8, t_pub_mono=10.0, t_pub_unix=1767225600.5)
    payload = encode_state(msg, fmt)
    assert b"gyro_bias_std_b" in payload
    decoder = msgspec.json.Decoder if fmt is PayloadFormat.JSON else msgspec.msgpack.Decoder
    old = decoder(_first_v1_struct()).decode(payload)
    assert old.seq == 8 and old.gyro_bias_b == list(msg.gyro_bias_b)  # type: ignore[attr-defined]


def test_host_monotonic_maps_through_the_host_clocks() -> None:
    clock = ClockReference(TimeBase.HOST_MONOTONIC)
    before = time.time() - time.monotonic()
    unix = clock.to_unix(1000.0)
    after = time.time() - time.monotonic()
    assert unix is not None and clock.unix_offset_s is not None
    # the offset was read between the two reads of the test (both clocks move together; NTP slews slowly)
    assert min(before, after) - 1e-3 <= unix - 1000.0 <= max(before, after) + 1e-3


def test_sensor_base_takes_the_smallest_receive_delay_of_the_window() -> None:
    clock = ClockReference(TimeBase.SENSOR, window_s=1.0)
    assert clock.to_unix(5.0) is None  # no receive time seen yet: no mapping
    host = time.time() - time.monotonic()
    # sensor clock 100 s behind the host clock, receive delays 3 ms, 1 ms, 2 ms
    for t, delay in ((5.0, 0.003), (5.1, 0.001), (5.2, 0.002)):
        unix = clock.to_unix(t, t_recv_mono=t + 100.0 + delay)
    assert unix is not None
    assert abs((unix - 5.2) - (100.001 + host)) < 1e-3
    # 1 s later the 1 ms observation has left the window: the minimum of what is left
    unix = clock.to_unix(6.15, t_recv_mono=6.15 + 100.0 + 0.004)
    assert unix is not None
    assert abs((unix - 6.15) - (100.002 + host)) < 1e-3


def test_replay_declares_no_unix_time() -> None:
    clock = ClockReference(TimeBase.REPLAY)
    assert clock.to_unix(12.0, 12.0) is None
    assert "no Unix time" in clock.how


def test_publisher_stamps_states_and_states_the_mapping(sessions) -> None:  # type: ignore[no-untyped-def]
    pub_session, sub_session = sessions
    got: list[NavStateMessage] = []
    cfg = publisher_mod.PublisherConfig(vehicle="tov")
    sub = sub_session.declare_subscriber(
        cfg.keys.state, lambda s: got.append(decode_state(s.payload.to_bytes(), str(s.encoding)))
    )
    try:
        with publisher_mod.NavPublisher(pub_session, cfg, clock=ClockReference("host_monotonic", detail="test")) as p:
            from alphanav.bridge.testing import wait_until

            assert wait_until(lambda: p.matching)
            state = distinct_nav_state(3)
            before = time.time() - time.monotonic()
            p.publish(state)
            assert p.flush()
            assert wait_until(lambda: len(got) == 1)
            status = p.status()
    finally:
        sub.undeclare()
    msg = got[0]
    assert msg.time_base == "host_monotonic"
    assert msg.time_unix is not None and abs(msg.time_unix - (state.time + before)) < 0.05
    ref = status.time_reference
    assert ref is not None and ref.time_base == "host_monotonic" and ref.detail == "test"
    assert ref.unix_offset_s == pytest.approx(msg.time_unix - state.time)


def test_status_reply_carries_the_other_outputs_counters(sessions) -> None:  # type: ignore[no-untyped-def]
    import json

    import jsonschema

    from alphanav.bridge import jsonschema as shipped
    from alphanav.bridge.schema import SCHEMA_STATUS, encode

    pub_session, _ = sessions
    counters = {"ros2": {"published.odom": 3, "dropped.queue_full": 0}, "mavlink_out": {"sent": 2}}
    cfg = publisher_mod.PublisherConfig(vehicle="outs")
    with publisher_mod.NavPublisher(pub_session, cfg, outputs_provider=lambda: counters) as p:
        status = p.status()
    assert status.outputs == counters and status.time_reference is None  # no clock given: no mapping stated
    doc = json.loads(encode(status))
    jsonschema.Draft202012Validator(json.loads(shipped.path_of(SCHEMA_STATUS).read_text())).validate(doc)
