"""Wire schemas of the bridge: the navigation state, the health stream and the status reply, versioned.

Each message carries its schema name in its first field, ``schema`` (``"alphanav.nav_state.v1"``), and the same
name travels in the Zenoh sample's encoding, after the MIME type: ``application/json;alphanav.nav_state.v1``
(the default) or ``application/msgpack;alphanav.nav_state.v1`` (compact, optional). A subscriber therefore knows
what it holds before decoding, and a log of payloads stays self-describing.

Versioning rules, within one version (``v1``): a field is never removed, renamed, retyped or given another
meaning or unit; a health bit never changes meaning. New optional fields may be added at the end of a message
with a default, so a v1 decoder ignores fields it does not know. Anything else is a new version (``v2``), with
its own golden file under ``tests/bridge/golden/``.

Units follow :mod:`estimator` (SI, radians, frames in names): position is geodetic ``lat``, ``lon`` in rad and
``height`` in m above the WGS84 ellipsoid. The degree values that humans want are computed properties of the
decoded message (:attr:`NavStateMessage.lat_deg`), not wire fields, so the wire has one value per quantity.
``roll``, ``pitch``, ``yaw`` (rad, z-y-x) are on the wire as a convenience for consumers without quaternion
code; ``q_nb`` is the attitude, and the Euler angles are derived from it.

Times: ``time`` is the estimator's time of validity (s, the samples' time base). ``time_base`` names that base
(``host_monotonic``, ``sensor`` or ``replay``, :class:`bridge.timeref.TimeBase`) and ``time_unix`` is the same
instant as UTC, Unix seconds (POSIX: no leap seconds), or null where the base has no known mapping; the status
reply's ``time_reference`` states the mapping (both optional v1 fields, added at the end). ``t_pub_mono`` and
``t_recv_mono`` are on the publishing host's ``CLOCK_MONOTONIC`` (``time.monotonic()``), which every process on
that host shares; ``mono_clock_id`` names that clock (the Linux boot id), so a subscriber compares monotonic times
only when its own clock id is equal, and otherwise uses the wall-clock ``t_pub_unix`` (``time.time()``).

JSON cannot carry NaN or infinity (msgspec would write ``null``, which a v1 decoder refuses for a float field),
so :func:`encode_state` refuses a state with a non-finite number (:class:`NonFiniteError`) in either format; the
publisher counts it as a drop with reason ``non_finite``. The health message reports such a number of the latest
state as null and names it in :attr:`HealthMessage.non_finite` (an optional v1 field, on the wire only when not
empty), since its null otherwise means "before the first update".
"""

from __future__ import annotations

import math
import numbers
from enum import StrEnum
from functools import cache, lru_cache
from typing import Any, Final, TypeVar

import msgspec

from alphanav.estimator.health import health_names
from alphanav.estimator.indices import BLOCKS, N_STATES
from alphanav.estimator.state import Mode, NavState, TestRatios

SCHEMA_NAV_STATE: Final = "alphanav.nav_state.v1"
SCHEMA_HEALTH: Final = "alphanav.health.v1"
SCHEMA_STATUS: Final = "alphanav.status.v1"

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]


class PayloadFormat(StrEnum):
    """How a message is serialized; the MIME type in the Zenoh encoding."""

    JSON = "json"
    MSGPACK = "msgpack"


_MIME: Final = {PayloadFormat.JSON: "application/json", PayloadFormat.MSGPACK: "application/msgpack"}
_FORMAT_OF_MIME: Final = {mime: fmt for fmt, mime in _MIME.items()}


class SchemaError(ValueError):
    """A payload that is not a valid message of the expected schema.

    ``reason`` is a stable snake_case word for counters: ``unknown_encoding``, ``schema_mismatch``, ``malformed``.
    """

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


class NonFiniteError(ValueError):
    """A state with a NaN or infinite number, which the v1 schema cannot carry."""


# --------------------------------------------------------------------------------------------------------------
# Navigation state


class ErrorStd(msgspec.Struct, frozen=True, kw_only=True):
    """1-sigma of each error-state block (:mod:`estimator.indices`), each a triple in the block's own frame."""

    #: Position, m, north, east, down.
    dp_n: Vector3
    #: Velocity, m/s, NED.
    dv_n: Vector3
    #: Attitude (misalignment eps_n), rad, NED.
    eps_n: Vector3
    #: Angular rate, rad/s, body (in TINS: the gyro bias).
    domega_b: Vector3
    #: Accelerometer bias, m/s^2, body.
    b_a: Vector3
    #: Angular-accelerometer bias, rad/s^2, body.
    b_alpha: Vector3


class TestRatiosMessage(msgspec.Struct, frozen=True, kw_only=True):
    """Innovation test ratios (NIS over gate threshold) of the latest update of each kind; null before the first."""

    __test__ = False  # not a pytest test class, despite the name

    gyro: float | None = None
    gps_position: float | None = None
    gps_velocity: float | None = None


class NavStateMessage(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    """One navigation state on the wire, schema ``alphanav.nav_state.v1``. Field order is the wire order.

    docs/zenoh.md documents every field with its unit. Only the optional fields added later have defaults, and
    they are left off the wire while at their default, so a payload without them is byte for byte what the first
    v1 publishers wrote.
    """

    #: Always ``"alphanav.nav_state.v1"``.
    schema: str
    #: Random id of the publishing bridge instance; changes when the daemon restarts.
    run_id: str
    #: Publication counter of this run: 0, 1, 2, ... per state accepted for publication (after decimation).
    #: A subscriber that sees it jump lost states (dropped by the publisher's queue or by the network).
    pub_seq: int
    #: The estimator's own sequence number (+1 per epoch; decimation makes it jump).
    seq: int
    #: Estimator time of validity, s.
    time: float
    #: Estimator architecture: ``"TINS"``, ``"AINS"`` or ``"AAINS"``.
    mode: str
    #: Geodetic latitude and longitude, rad; height above the WGS84 ellipsoid, m.
    lat: float
    lon: float
    height: float
    #: Velocity over the Earth, NED, m/s.
    v_eb_n: Vector3
    #: Attitude body -> NED, unit quaternion, scalar first (w, x, y, z).
    q_nb: Quaternion
    #: Roll, pitch, yaw from ``q_nb`` (aerospace z-y-x), rad. A convenience; ``q_nb`` is the attitude.
    roll: float
    pitch: float
    yaw: float
    #: Angular rate, body, rad/s.
    omega_ib_b: Vector3
    #: Angular acceleration, body, rad/s^2.
    alpha_ib_b: Vector3
    #: Estimated accelerometer bias, body, m/s^2.
    accel_bias_b: Vector3
    #: Estimated angular-accelerometer bias, body, rad/s^2 (zero in TINS).
    angular_accel_bias_b: Vector3
    #: Estimated gyro bias, body, rad/s (TINS, and AAINS with its 21-state model; zero otherwise).
    gyro_bias_b: Vector3
    #: 1-sigma per error-state block.
    std: ErrorStd
    #: Full 18x18 error covariance, row major (324 numbers), in the units of the blocks; null unless configured.
    covariance: tuple[float, ...] | None
    #: Health bit set (:class:`estimator.health.Health`) and the names of the bits set, lower case, in bit order.
    health: int
    health_names: tuple[str, ...]
    test_ratios: TestRatiosMessage
    #: Publication time on the publisher's monotonic clock, s.
    t_pub_mono: float
    #: Publication time, Unix wall clock, s.
    t_pub_unix: float
    #: When the daemon received the frame that completed this epoch, same clock as ``t_pub_mono``, s; or null.
    t_recv_mono: float | None
    #: Identifier of the monotonic clock of ``t_pub_mono`` and ``t_recv_mono`` (Linux boot id); "" if unknown.
    mono_clock_id: str
    #: Optional (added in v1): the clock ``time`` is on: ``"host_monotonic"``, ``"sensor"`` or ``"replay"``
    #: (:class:`bridge.timeref.TimeBase`); "" (left off the wire) from publishers that do not say.
    time_base: str = ""
    #: Optional (added in v1): the state's time of validity (not its publication) as UTC, Unix s; null (left
    #: off the wire) when the time base has no known mapping. The status reply's ``time_reference`` says how.
    time_unix: float | None = None
    #: Optional (added in v1): 1-sigma of ``gyro_bias_b``, body, rad/s, in AAINS with its 21-state model
    #: (``estimator.gyro_bias_states``); null (left off the wire) otherwise. TINS's gyro-bias sigma is
    #: ``std.domega_b`` (its rate-error block is the gyro bias). ``std`` and ``covariance`` keep the 18 states.
    gyro_bias_std_b: Vector3 | None = None

    @property
    def lat_deg(self) -> float:
        """Latitude in degrees (computed, not on the wire)."""
        return math.degrees(self.lat)

    @property
    def lon_deg(self) -> float:
        """Longitude in degrees (computed, not on the wire)."""
        return math.degrees(self.lon)

    def to_nav_state(self) -> NavState:
        """The :class:`estimator.state.NavState` this message carries (publication fields dropped).

        Raises
        ------
        SchemaError
            ``malformed`` if ``mode`` is not a known :class:`estimator.state.Mode` or the covariance is not 324 long.
        """
        try:
            mode = Mode(self.mode)
        except ValueError:
            raise SchemaError("malformed", f"unknown mode {self.mode!r}") from None
        cov = self.covariance
        if cov is not None and len(cov) != N_STATES * N_STATES:
            raise SchemaError("malformed", f"covariance has {len(cov)} numbers, expected {N_STATES * N_STATES}")
        std = self.std
        tr = self.test_ratios
        return NavState(
            time=self.time,
            seq=self.seq,
            mode=mode,
            lat=self.lat,
            lon=self.lon,
            height=self.height,
            v_eb_n=self.v_eb_n,
            q_nb=self.q_nb,
            omega_ib_b=self.omega_ib_b,
            alpha_ib_b=self.alpha_ib_b,
            accel_bias_b=self.accel_bias_b,
            angular_accel_bias_b=self.angular_accel_bias_b,
            gyro_bias_b=self.gyro_bias_b,
            std=std.dp_n + std.dv_n + std.eps_n + std.domega_b + std.b_a + std.b_alpha,
            health=self.health,
            test_ratios=TestRatios(gyro=tr.gyro, gps_position=tr.gps_position, gps_velocity=tr.gps_velocity),
            covariance=cov,
            gyro_bias_std_b=self.gyro_bias_std_b,
        )


def ratios_message(ratios: TestRatios) -> TestRatiosMessage:
    """The wire form of the estimator's test ratios."""
    return TestRatiosMessage(gyro=ratios.gyro, gps_position=ratios.gps_position, gps_velocity=ratios.gps_velocity)


def finite_or_none(value: float | None, name: str, non_finite: list[str]) -> float | None:
    """``value`` if it is None or finite; otherwise None, with ``name`` appended to ``non_finite``."""
    if value is None or math.isfinite(value):
        return value
    non_finite.append(name)
    return None


def finite_ratios_message(ratios: TestRatios, non_finite: list[str]) -> TestRatiosMessage:
    """:func:`ratios_message` with non-finite ratios as None, named ``test_ratios.<kind>`` in ``non_finite``."""
    return TestRatiosMessage(
        **{
            kind: finite_or_none(getattr(ratios, kind), f"test_ratios.{kind}", non_finite)
            for kind in TestRatiosMessage.__struct_fields__
        }
    )


@lru_cache(maxsize=1024)
def _health_names(flags: int) -> tuple[str, ...]:
    # Iterating the IntFlag costs about 12 us per state; the few flag combinations in use are cached.
    return tuple(health_names(flags))


def _vec3(values: Any) -> Vector3:
    a, b, c = values
    return (a, b, c)


def _error_std(std: tuple[float, ...]) -> ErrorStd:
    if len(std) != N_STATES:
        raise ValueError(f"NavState.std has {len(std)} values, schema v1 carries {N_STATES}")
    return ErrorStd(**{name: _vec3(std[s]) for name, s in BLOCKS.items()})


def state_message(
    state: NavState,
    *,
    run_id: str,
    pub_seq: int,
    t_pub_mono: float,
    t_pub_unix: float,
    t_recv_mono: float | None = None,
    mono_clock_id: str = "",
    time_base: str = "",
    time_unix: float | None = None,
) -> NavStateMessage:
    """Build the wire message of ``state`` with the publication fields the publisher adds."""
    roll, pitch, yaw = state.euler()
    return NavStateMessage(
        schema=SCHEMA_NAV_STATE,
        run_id=run_id,
        pub_seq=pub_seq,
        seq=state.seq,
        time=state.time,
        mode=str(state.mode),
        lat=state.lat,
        lon=state.lon,
        height=state.height,
        v_eb_n=state.v_eb_n,
        q_nb=state.q_nb,
        roll=roll,
        pitch=pitch,
        yaw=yaw,
        omega_ib_b=state.omega_ib_b,
        alpha_ib_b=state.alpha_ib_b,
        accel_bias_b=state.accel_bias_b,
        angular_accel_bias_b=state.angular_accel_bias_b,
        gyro_bias_b=state.gyro_bias_b,
        std=_error_std(state.std),
        covariance=state.covariance,
        health=state.health,
        health_names=_health_names(state.health),
        test_ratios=ratios_message(state.test_ratios),
        t_pub_mono=t_pub_mono,
        t_pub_unix=t_pub_unix,
        t_recv_mono=t_recv_mono,
        mono_clock_id=mono_clock_id,
        time_base=time_base,
        time_unix=time_unix,
        gyro_bias_std_b=state.gyro_bias_std_b,
    )


def _sum_of_numbers(msg: NavStateMessage) -> float:
    """The sum of every number of ``msg``: finite unless one of them is NaN or infinite (or the sum overflows,
    which only absurd values do; the exact check then decides). One C-level ``sum`` instead of a loop of checks."""
    std, tr = msg.std, msg.test_ratios
    total = sum(
        (
            msg.time, msg.lat, msg.lon, msg.height, msg.roll, msg.pitch, msg.yaw, msg.t_pub_mono, msg.t_pub_unix,
            *msg.v_eb_n, *msg.q_nb, *msg.omega_ib_b, *msg.alpha_ib_b, *msg.accel_bias_b,
            *msg.angular_accel_bias_b, *msg.gyro_bias_b,
            *std.dp_n, *std.dv_n, *std.eps_n, *std.domega_b, *std.b_a, *std.b_alpha,
        )
    )  # fmt: skip
    for optional in (msg.t_recv_mono, tr.gyro, tr.gps_position, tr.gps_velocity, msg.time_unix):
        if optional is not None:
            total += optional
    if msg.covariance is not None:
        total += sum(msg.covariance)
    if msg.gyro_bias_std_b is not None:
        total += sum(msg.gyro_bias_std_b)
    return total


def _nonfinite_field(msg: NavStateMessage) -> str | None:
    """Name of the first field of ``msg`` holding a NaN or infinity, or None when all numbers are finite."""
    isfinite = math.isfinite
    for name in NavStateMessage.__struct_fields__:
        value = getattr(msg, name)
        if isinstance(value, float):
            if not isfinite(value):
                return name
        elif isinstance(value, tuple) and value and not isinstance(value[0], str):
            if not all(map(isfinite, value)):
                return name
        elif isinstance(value, ErrorStd):
            for block in ErrorStd.__struct_fields__:
                if not all(map(isfinite, getattr(value, block))):
                    return f"std.{block}"
        elif isinstance(value, TestRatiosMessage):
            for kind in TestRatiosMessage.__struct_fields__:
                ratio = getattr(value, kind)
                if ratio is not None and not isfinite(ratio):
                    return f"test_ratios.{kind}"
    return None


# --------------------------------------------------------------------------------------------------------------
# Health stream and status reply


class PublisherStats(msgspec.Struct, frozen=True, kw_only=True):
    """The publisher's counters since it opened.

    Invariants: ``states_in == decimated + accepted + dropped["closed"]``, and ``accepted == published + queued +``
    the other drops: a state accepted for publication is published, dropped with a reason, or still queued.
    """

    #: States handed to ``publish()``.
    states_in: int
    #: States skipped by the configured decimation (every Nth, at most R Hz). Not losses.
    decimated: int
    #: States accepted for publication (one ``pub_seq`` each).
    accepted: int
    #: States put on the state key. A put is not a delivery: Zenoh does not say who received it.
    published: int
    #: States lost, by reason: ``queue_full`` (the oldest queued state, to make room), ``non_finite``,
    #: ``encode_error``, ``put_error``, ``closed`` (published after close).
    dropped: dict[str, int]
    #: States waiting in the queue now, and the most ever waiting.
    queued: int
    queue_high_water: int
    #: Configured queue depth, states.
    queue_depth: int
    #: Publication rate over the last health period, Hz.
    rate_hz: float
    #: Status queries answered, and provider failures.
    status_queries: int
    status_errors: int
    #: Whether a subscriber matches the state key now (Zenoh's matching status: its declaration reached this
    #: publisher); false when none does (no consumer, another key, an access control that denies it).
    subscribers_matching: bool = False
    #: States put while no subscriber matched: nobody can have received these.
    published_unmatched: int = 0


class HealthMessage(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    """Health stream, schema ``alphanav.health.v1``, at a low rate (1 Hz by default), also while no state flows.

    A number of the latest state that is NaN or infinite (JSON cannot carry it) is null here and named in
    ``non_finite``, so that null keeps its meaning "before the first update" everywhere else.
    """

    schema: str
    run_id: str
    t_pub_mono: float
    t_pub_unix: float
    mono_clock_id: str
    #: Time since the publisher opened, s.
    uptime_s: float
    #: Of the latest state handed to the publisher, or null before the first.
    seq: int | None
    time: float | None
    mode: str | None
    health: int | None
    health_names: tuple[str, ...]
    test_ratios: TestRatiosMessage | None
    publisher: PublisherStats
    #: Fields of the latest state that were NaN or infinite and are null above (``"time"``,
    #: ``"test_ratios.gyro"``, ...); on the wire only when not empty (an optional v1 field, added at the end).
    non_finite: tuple[str, ...] = ()


class DaemonStatus(msgspec.Struct, frozen=True, kw_only=True):
    """What the daemon reports in the status reply, through the provider callback it gives the publisher."""

    #: alphanav version.
    version: str = ""
    #: Time since the daemon started, s.
    uptime_s: float = 0.0
    #: Digest of the effective configuration (for example ``"sha256:..."``), to tell two runs' settings apart.
    config_digest: str = ""
    #: Counters per source and reason: ``{"can0": {"received": 10234, "bad_length": 2}, ...}``.
    counters: dict[str, dict[str, int]] = {}
    #: Rates by name, Hz: ``{"can0": 1000.0, "estimator": 1000.0}``.
    rates_hz: dict[str, float] = {}
    #: Each source's state (``up``, ``down``, ``reopening``, ``stalled``, ``timeout``, ...) and, when it is not up,
    #: why: ``{"can0": "down: open failed: OSError: [Errno 19] No such device"}``.
    source_states: dict[str, str] = {}


class BridgeSettings(msgspec.Struct, frozen=True, kw_only=True):
    """The publisher's effective settings, as reported in the status reply."""

    payload_format: str
    every_n: int
    max_rate_hz: float
    priority: str
    congestion_control: str
    express: bool
    queue_depth: int
    health_period_s: float


class TimeReference(msgspec.Struct, frozen=True, kw_only=True):
    """How the states' ``time`` maps onto UTC (the status reply's ``time_reference``)."""

    #: ``"host_monotonic"``, ``"sensor"`` or ``"replay"`` (:class:`bridge.timeref.TimeBase`).
    time_base: str
    #: Where the base comes from (the sources' time settings), for humans.
    detail: str
    #: The formula of ``time_unix``.
    how: str
    #: ``time_unix - time`` of the latest state published, s; null before the first or without a mapping.
    unix_offset_s: float | None


class StatusMessage(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    """Status reply, schema ``alphanav.status.v1``."""

    schema: str
    run_id: str
    vehicle: str
    #: Name -> key expression of every key of this vehicle.
    keys: dict[str, str]
    t_pub_mono: float
    t_pub_unix: float
    mono_clock_id: str
    uptime_s: float
    settings: BridgeSettings
    publisher: PublisherStats
    #: From the daemon's provider; null when no provider was given.
    daemon: DaemonStatus | None
    #: Optional (added in v1): the clock of the states' ``time`` and its mapping to UTC.
    time_reference: TimeReference | None = None
    #: Optional (added in v1): the other outputs running beside the native stream, by name (ROS 2 topics,
    #: MAVLink ODOMETRY), each with its counters: ``{"ros2": {"published": 10, ...}}``.
    outputs: dict[str, dict[str, int]] = {}


# --------------------------------------------------------------------------------------------------------------
# Encodings and codecs


def encoding(schema: str, fmt: PayloadFormat | str = PayloadFormat.JSON) -> str:
    """The Zenoh encoding string of ``schema`` in ``fmt``: ``"application/json;alphanav.nav_state.v1"``."""
    return f"{_MIME[PayloadFormat(fmt)]};{schema}"


def parse_encoding(value: str) -> tuple[PayloadFormat, str]:
    """Split a Zenoh encoding string into payload format and schema name.

    Raises
    ------
    SchemaError
        ``unknown_encoding`` for a MIME type other than JSON or msgpack, or no schema after ``;``.
    """
    mime, sep, schema = value.partition(";")
    fmt = _FORMAT_OF_MIME.get(mime)
    if fmt is None or not sep or not schema:
        raise SchemaError(
            "unknown_encoding", f"encoding {value!r} is not application/json or application/msgpack;SCHEMA"
        )
    return fmt, schema


def _enc_hook(obj: Any) -> Any:
    # numpy scalars (np.float64, np.int64) reach here: msgspec encodes only exact Python numbers natively.
    if isinstance(obj, numbers.Integral):
        return int(obj)
    if isinstance(obj, numbers.Real):
        return float(obj)
    raise NotImplementedError(f"cannot encode {type(obj).__name__}")


@cache
def _encoder(fmt: PayloadFormat) -> msgspec.json.Encoder | msgspec.msgpack.Encoder:
    if fmt is PayloadFormat.JSON:
        return msgspec.json.Encoder(enc_hook=_enc_hook)
    return msgspec.msgpack.Encoder(enc_hook=_enc_hook)


@cache
def _decoder(fmt: PayloadFormat, typ: type) -> msgspec.json.Decoder[Any] | msgspec.msgpack.Decoder[Any]:
    if fmt is PayloadFormat.JSON:
        return msgspec.json.Decoder(typ)
    return msgspec.msgpack.Decoder(typ)


def encode(msg: msgspec.Struct, fmt: PayloadFormat | str = PayloadFormat.JSON) -> bytes:
    """Serialize any message of this module."""
    return _encoder(PayloadFormat(fmt)).encode(msg)


def encode_state(msg: NavStateMessage, fmt: PayloadFormat | str = PayloadFormat.JSON) -> bytes:
    """Serialize a state message, refusing non-finite numbers.

    Raises
    ------
    NonFiniteError
        A number of the state is NaN or infinite (JSON cannot carry it; the schema forbids it in every format).
    """
    if not math.isfinite(_sum_of_numbers(msg)):
        bad = _nonfinite_field(msg)
        if bad is not None:
            raise NonFiniteError(f"state seq {msg.seq}: field {bad} is not finite")
    return _encoder(PayloadFormat(fmt)).encode(msg)


_T = TypeVar("_T", NavStateMessage, HealthMessage, StatusMessage)

_SCHEMA_OF_TYPE: Final[dict[type, str]] = {
    NavStateMessage: SCHEMA_NAV_STATE,
    HealthMessage: SCHEMA_HEALTH,
    StatusMessage: SCHEMA_STATUS,
}


def decode(payload: bytes, encoding_str: str, typ: type[_T]) -> _T:
    """Decode ``payload`` of Zenoh encoding ``encoding_str`` into ``typ`` (one of the three messages).

    Raises
    ------
    SchemaError
        ``unknown_encoding``, ``schema_mismatch`` (another schema or version than ``typ``'s, in the encoding or in
        the payload's ``schema`` field) or ``malformed`` (not valid for the schema).
    """
    expected = _SCHEMA_OF_TYPE[typ]
    fmt, schema = parse_encoding(encoding_str)
    if schema != expected:
        raise SchemaError("schema_mismatch", f"encoding says {schema!r}, expected {expected!r}")
    try:
        msg: _T = _decoder(fmt, typ).decode(payload)
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise SchemaError("malformed", str(exc)) from None
    found = getattr(msg, "schema", None)
    if found != expected:
        raise SchemaError("schema_mismatch", f"payload says {found!r}, expected {expected!r}")
    return msg


def decode_state(payload: bytes, encoding_str: str) -> NavStateMessage:
    """Decode a navigation state sample (see :func:`decode`)."""
    return decode(payload, encoding_str, NavStateMessage)


def to_json(msg: msgspec.Struct) -> bytes:
    """A message as compact JSON, whatever format it arrived in (``alphanav echo --json``)."""
    return _encoder(PayloadFormat.JSON).encode(msg)


@cache
def mono_clock_id() -> str:
    """Identifier of this host's ``CLOCK_MONOTONIC``: the Linux boot id, or "" where the system has none.

    Two processes can compare ``time.monotonic()`` values exactly when their ids are equal and not empty.
    """
    try:
        with open("/proc/sys/kernel/random/boot_id", encoding="ascii") as f:
            return f.read().strip()
    except OSError:
        return ""
