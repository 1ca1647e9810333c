"""Wire schema: round trips, golden payloads per schema version, encodings, refusals."""

from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alphanav.bridge import schema
from alphanav.bridge.schema import (
    SCHEMA_HEALTH,
    SCHEMA_NAV_STATE,
    SCHEMA_STATUS,
    ErrorStd,
    HealthMessage,
    NavStateMessage,
    NonFiniteError,
    PayloadFormat,
    SchemaError,
    StatusMessage,
    decode,
    decode_state,
    encode,
    encode_state,
    encoding,
    state_message,
)
from alphanav.bridge.testing import distinct_nav_state
from alphanav.estimator.health import Health
from alphanav.estimator.indices import BLOCKS
from alphanav.estimator.state import Mode, NavState

GOLDEN = Path(__file__).parent / "golden"
FORMATS = [PayloadFormat.JSON, PayloadFormat.MSGPACK]
_PUBLICATION = {
    "run_id": "0123456789abcdef0123456789abcdef",
    "pub_seq": 12000,
    "t_pub_mono": 5000.25,
    "t_pub_unix": 1767225600.125,
    "t_recv_mono": 5000.2495,
    "mono_clock_id": "00000000-0000-4000-8000-000000000000",
}


def _message(state: NavState, **overrides: object) -> NavStateMessage:
    fields: dict[str, object] = {**_PUBLICATION, **overrides}
    return state_message(state, **fields)  # type: ignore[arg-type]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("covariance", [False, True])
def test_state_round_trip_is_exact(fmt: PayloadFormat, covariance: bool) -> None:
    for seq in (0, 1, 2, 999_999):
        state = distinct_nav_state(seq, covariance=covariance)
        msg = _message(state)
        back = decode_state(encode_state(msg, fmt), encoding(SCHEMA_NAV_STATE, fmt))
        assert back == msg
        assert back.to_nav_state() == state


def test_every_mode_round_trips() -> None:
    for mode in Mode:
        state = distinct_nav_state(3, mode=mode)
        assert decode_state(encode_state(_message(state)), encoding(SCHEMA_NAV_STATE)).to_nav_state() == state


def test_message_carries_derived_values_of_the_state() -> None:
    state = distinct_nav_state(5)
    msg = _message(state)
    assert (msg.roll, msg.pitch, msg.yaw) == state.euler()
    assert list(msg.health_names) == state.health_names() and msg.health_names
    assert msg.lat_deg == pytest.approx(math.degrees(state.lat), rel=1e-15)
    assert msg.lon_deg == pytest.approx(math.degrees(state.lon), rel=1e-15)
    for block in BLOCKS:
        assert getattr(msg.std, block) == state.std_of(block)


def test_error_std_blocks_follow_the_estimator_indices() -> None:
    # The schema names the blocks statically; a change of estimator/indices.py must show up here.
    assert ErrorStd.__struct_fields__ == tuple(BLOCKS)


def test_numpy_scalars_from_the_estimator_are_encoded_as_numbers() -> None:
    np = pytest.importorskip("numpy")
    state = distinct_nav_state(1)
    numpy_state = replace(
        state, lat=np.float64(state.lat), seq=np.int64(state.seq), v_eb_n=tuple(np.array(state.v_eb_n))
    )
    for fmt in FORMATS:
        back = decode_state(encode_state(_message(numpy_state), fmt), encoding(SCHEMA_NAV_STATE, fmt))
        assert back.to_nav_state() == state


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"lat": math.nan}, "lat"),
        ({"v_eb_n": (0.0, math.inf, 0.0)}, "v_eb_n"),
        ({"std": (1.0,) * 17 + (math.nan,)}, "std.b_alpha"),
        ({"covariance": (0.0,) * 323 + (-math.inf,)}, "covariance"),
    ],
)
def test_non_finite_numbers_are_refused_naming_the_field(fmt: PayloadFormat, change: dict, field: str) -> None:
    state = replace(distinct_nav_state(2), **change)
    with pytest.raises(NonFiniteError, match=field.replace(".", r"\.")):
        encode_state(_message(state), fmt)


def test_non_finite_optional_numbers_are_refused_too() -> None:
    with pytest.raises(NonFiniteError, match="t_recv_mono"):
        encode_state(_message(distinct_nav_state(2), t_recv_mono=math.nan))
    state = distinct_nav_state(2)
    bad_ratios = replace(state, test_ratios=replace(state.test_ratios, gyro=math.inf))
    with pytest.raises(NonFiniteError, match=r"test_ratios\.gyro"):
        encode_state(_message(bad_ratios))


def test_a_state_without_18_sigmas_is_refused() -> None:
    with pytest.raises(ValueError, match="18"):
        _message(replace(distinct_nav_state(1), std=(1.0,) * 21))


def test_encodings_name_format_and_schema() -> None:
    assert encoding(SCHEMA_NAV_STATE) == "application/json;alphanav.nav_state.v1"
    assert encoding(SCHEMA_NAV_STATE, "msgpack") == "application/msgpack;alphanav.nav_state.v1"
    assert schema.parse_encoding("application/json;alphanav.health.v1") == (PayloadFormat.JSON, SCHEMA_HEALTH)


@pytest.mark.parametrize(
    ("payload", "enc", "reason"),
    [
        (b"{}", "text/plain;alphanav.nav_state.v1", "unknown_encoding"),
        (b"{}", "application/json", "unknown_encoding"),
        (b"{}", "application/json;alphanav.nav_state.v2", "schema_mismatch"),
        (b"{}", "application/json;alphanav.nav_state.v1", "malformed"),
        (b"not json", "application/json;alphanav.nav_state.v1", "malformed"),
        (b"\xc1", "application/msgpack;alphanav.nav_state.v1", "malformed"),
    ],
)
def test_bad_payloads_are_refused_with_a_reason(payload: bytes, enc: str, reason: str) -> None:
    with pytest.raises(SchemaError) as info:
        decode_state(payload, enc)
    assert info.value.reason == reason


def test_a_payload_claiming_another_schema_is_refused() -> None:
    msg = msgspec.structs.replace(_message(distinct_nav_state(1)), schema="alphanav.nav_state.v9")
    with pytest.raises(SchemaError, match="payload says"):
        decode_state(encode(msg), encoding(SCHEMA_NAV_STATE))


def test_unknown_mode_and_short_covariance_are_malformed() -> None:
    msg = _message(distinct_nav_state(1))
    with pytest.raises(SchemaError, match="unknown mode"):
        msgspec.structs.replace(msg, mode="XINS").to_nav_state()
    with pytest.raises(SchemaError, match="covariance has 3"):
        msgspec.structs.replace(msg, covariance=(1.0, 2.0, 3.0)).to_nav_state()


def test_fields_added_later_in_v1_are_ignored_by_this_decoder() -> None:
    payload = encode_state(_message(distinct_nav_state(1)))
    extended = payload[:-1] + b',"some_future_field":[1,2,3]}'
    assert decode_state(extended, encoding(SCHEMA_NAV_STATE)) == decode_state(payload, encoding(SCHEMA_NAV_STATE))


@settings(max_examples=300, deadline=None)
@given(payload=st.binary(max_size=2000), fmt=st.sampled_from(FORMATS))
def test_arbitrary_bytes_never_crash_the_decoder(payload: bytes, fmt: PayloadFormat) -> None:
    with pytest.raises(SchemaError):
        decode_state(payload, encoding(SCHEMA_NAV_STATE, fmt))


# ----------------------------------------------------------------------------------------------------------------
# Golden payloads: one per schema version (and format). A decoder of the version must read them and re-encode them
# byte for byte. Never regenerate one: a schema change is a new version with a new file. Missing files are written
# (review them before committing) when ALPHANAV_WRITE_GOLDEN=1.


def _golden_state_message() -> NavStateMessage:
    state = distinct_nav_state(12345, covariance=False)
    state = replace(state, health=int(Health.GYRO_REJECTED | Health.DEAD_RECKONING))
    return _message(state)


def _golden_health() -> HealthMessage:
    return HealthMessage(
        schema=SCHEMA_HEALTH,
        run_id=_PUBLICATION["run_id"],  # type: ignore[arg-type]
        t_pub_mono=5001.0,
        t_pub_unix=1767225601.0,
        mono_clock_id=_PUBLICATION["mono_clock_id"],  # type: ignore[arg-type]
        uptime_s=61.5,
        seq=12345,
        time=112.345,
        mode="AAINS",
        health=int(Health.GYRO_REJECTED),
        health_names=("gyro_rejected",),
        test_ratios=schema.TestRatiosMessage(gyro=0.5, gps_position=None, gps_velocity=1.25),
        publisher=_golden_publisher_stats(),
    )


def _golden_publisher_stats() -> schema.PublisherStats:
    return schema.PublisherStats(
        states_in=12346,
        decimated=0,
        accepted=12346,
        published=12340,
        dropped={"queue_full": 5, "non_finite": 1, "encode_error": 0, "put_error": 0, "closed": 0},
        queued=0,
        queue_high_water=17,
        queue_depth=256,
        rate_hz=999.5,
        status_queries=3,
        status_errors=0,
    )


def _golden_status() -> StatusMessage:
    return StatusMessage(
        schema=SCHEMA_STATUS,
        run_id=_PUBLICATION["run_id"],  # type: ignore[arg-type]
        vehicle="uav1",
        keys={"state": "alphanav/uav1/nav/state", "health": "alphanav/uav1/nav/health"},
        t_pub_mono=5002.0,
        t_pub_unix=1767225602.0,
        mono_clock_id=_PUBLICATION["mono_clock_id"],  # type: ignore[arg-type]
        uptime_s=62.5,
        settings=schema.BridgeSettings(
            payload_format="json",
            every_n=1,
            max_rate_hz=0.0,
            priority="real_time",
            congestion_control="block",
            express=False,
            queue_depth=256,
            health_period_s=1.0,
        ),
        publisher=_golden_publisher_stats(),
        daemon=schema.DaemonStatus(
            version="0.1.0",
            uptime_s=70.0,
            config_digest="sha256:00ff",
            counters={"can0": {"received": 70000, "bad_length": 2}},
            rates_hz={"can0": 1000.0, "estimator": 1000.0},
        ),
    )


def _golden_state_with_gyro_bias_std() -> NavStateMessage:
    # the optional v1 field of the 21-state AAINS, added after the first v1 goldens (which stay as they were)
    state = replace(distinct_nav_state(12346, covariance=False), gyro_bias_std_b=(1.0 / 7e4, 2.0 / 7e4, 3.0 / 7e4))
    return _message(state)


GOLDENS = [
    ("nav_state.v1.json", _golden_state_message, NavStateMessage, SCHEMA_NAV_STATE, PayloadFormat.JSON),
    (
        "nav_state.v1.gyro_bias_std.json",
        _golden_state_with_gyro_bias_std,
        NavStateMessage,
        SCHEMA_NAV_STATE,
        PayloadFormat.JSON,
    ),
    ("nav_state.v1.msgpack", _golden_state_message, NavStateMessage, SCHEMA_NAV_STATE, PayloadFormat.MSGPACK),
    ("health.v1.json", _golden_health, HealthMessage, SCHEMA_HEALTH, PayloadFormat.JSON),
    ("status.v1.json", _golden_status, StatusMessage, SCHEMA_STATUS, PayloadFormat.JSON),
]


@pytest.mark.parametrize(("name", "build", "typ", "schema_name", "fmt"), GOLDENS, ids=[g[0] for g in GOLDENS])
def test_golden_payload_decodes_and_re_encodes_identically(name, build, typ, schema_name, fmt) -> None:  # type: ignore[no-untyped-def]
    path = GOLDEN / name
    if not path.exists() and os.environ.get("ALPHANAV_WRITE_GOLDEN") == "1":
        path.write_bytes(encode(build(), fmt))
    golden = path.read_bytes()
    msg = decode(golden, encoding(schema_name, fmt), typ)
    assert encode(msg, fmt) == golden


def test_golden_state_goes_through_the_whole_publication_path() -> None:
    golden = (GOLDEN / "nav_state.v1.json").read_bytes()
    msg = decode_state(golden, encoding(SCHEMA_NAV_STATE))
    assert msg.schema == "alphanav.nav_state.v1" and msg.pub_seq == 12000 and msg.seq == 12345
    assert msg.health_names == ("dead_reckoning", "gyro_rejected")
    rebuilt = state_message(
        msg.to_nav_state(),
        run_id=msg.run_id,
        pub_seq=msg.pub_seq,
        t_pub_mono=msg.t_pub_mono,
        t_pub_unix=msg.t_pub_unix,
        t_recv_mono=msg.t_recv_mono,
        mono_clock_id=msg.mono_clock_id,
    )
    assert encode_state(rebuilt) == golden


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_gyro_bias_sigma_of_the_21_state_model_goes_over_the_wire_and_back(fmt: PayloadFormat) -> None:
    sd = (1.0 / 7e4, 2.0 / 7e4, 3.0 / 7e4)
    state = replace(distinct_nav_state(7), gyro_bias_std_b=sd)
    payload = encode_state(_message(state), fmt)
    back = decode_state(payload, encoding(SCHEMA_NAV_STATE, fmt))
    assert back.gyro_bias_std_b == sd and back.to_nav_state().gyro_bias_std_b == sd
    # absent from the 18-state models' payloads: those stay byte for byte what the first v1 publishers wrote
    plain = encode_state(_message(distinct_nav_state(7)), PayloadFormat.JSON)
    assert b"gyro_bias_std_b" not in plain
    assert decode_state(plain, encoding(SCHEMA_NAV_STATE)).gyro_bias_std_b is None
    # a non-finite sigma is refused like any other number
    bad = replace(distinct_nav_state(7), gyro_bias_std_b=(sd[0], math.nan, sd[2]))
    with pytest.raises(NonFiniteError, match="gyro_bias_std_b"):
        encode_state(_message(bad), fmt)
