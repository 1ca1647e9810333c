"""The daemon's configuration: one TOML file mapped onto the parts' frozen dataclasses, checked as a whole.

Tables (every key is a field of the dataclass named; units are in the field names):

- ``[[can]]`` (any number): :class:`drivers.can.CanConfig` (``[can.bus]``, ``[can.signals.<kind>]``,
  ``array_channels`` for the shipped DBC's accelerometer array), plus the daemon's ``read = ["specific_force",
  ...]``: which quantities of the signal map to read (default: all mapped; a ``[can.signals]`` table replaces the
  shipped map as a whole). ``protocol = "dronecan"`` reads the bus as
  DroneCAN instead: :class:`drivers.dronecan.DroneCanConfig` (``[can.bus]``, ``[can.gps]``, ``[can.specific_force]``,
  ... naming the DSDL message and node of each input; ``read`` restricts the inputs alike); ``protocol = "dbc"``
  is the default;
- ``[[mavlink]]`` (any number): :class:`drivers.mavlink.MavlinkConfig` (``link``, ``imus``, ``angular_accels``,
  ``gps``, ``time``, ``signing``);
- ``[estimator]``: :class:`estimator.config.EstimatorConfig` (``[estimator.noise]``, ``.init``, ``.gates``, ...);
- ``[zenoh]``: :class:`bridge.session.SessionConfig`; ``[output]``: :class:`bridge.publisher.PublisherConfig`;
- ``[pipeline]``: :class:`PipelineConfig`; ``[realtime]``: :class:`RealtimeConfig`; ``[log]``: :class:`LogConfig`;
- ``[ros2]``, ``[[ros2.topics]]``, ``[ros2.zenoh]``: :class:`bridge.ros2.publisher.RosConfig` (off by default);
- ``[mavlink_out]`` (``link``, ``signing``): :class:`drivers.mavlink.odometry.OdometryOutConfig` (off by default).

:func:`load_config` reads, maps (:mod:`tools.daemon.tomlmap`) and validates; every mistake is one
:class:`~tools.daemon.tomlmap.ConfigError` naming the file, the line, the key and what was expected. Beyond the
types, :func:`validate` refuses what cannot work together: no source, no IMU, an estimator mode without the
inputs it needs (AAINS needs angular accelerometers and gyros, GFINS an accelerometer array of as many channels as
``[estimator.accel_array]`` has accelerometers), GPS aiding without a GPS source, a sample kind
from two sources, two sources with one name or one link, sources on different time bases, a DBC or signal map
that does not fit, a CPU that is not there.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

from alphanav.bridge.publisher import PublisherConfig
from alphanav.bridge.ros2.publisher import RosConfig
from alphanav.bridge.session import SessionConfig
from alphanav.drivers.can.config import CanConfig, SignalMap
from alphanav.drivers.dronecan.config import DroneCanConfig
from alphanav.drivers.mavlink.config import MavlinkConfig
from alphanav.drivers.mavlink.odometry import OdometryOutConfig
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.domain import above, at_least, check_domains, count, setting, within
from alphanav.estimator.state import Mode

from . import DEFAULT_CONFIG_PATH  # noqa: F401 (still importable from here, where it always was)
from .tomlmap import ConfigError, SourceText, build

#: Log levels of ``[log] level`` (``notice``: start, readiness, stop and the final counters; the default).
LOG_LEVELS = ("debug", "info", "notice", "warning", "error")

#: The sample kinds, in the estimator's words.
KINDS = ("specific_force", "angular_acceleration", "angular_rate", "gps", "accel_array")
#: The kinds that step the estimator (the merger waits for the sources delivering them).
IMU_KINDS = frozenset((*KINDS[:3], "accel_array"))
#: The kinds a DroneCAN source may deliver (no DSDL message carries an accelerometer array).
DRONECAN_KINDS = KINDS[:4]


@dataclass(frozen=True, kw_only=True)
class PipelineConfig:
    """How samples flow from the sources to the estimator and out.

    Attributes
    ----------
    reorder_window_s : float
        Merging the sources: a sample is held until every IMU source has delivered a sample at or after its time
        (with one IMU source: not at all), or until a sample this much newer has arrived, s of sample time.
    max_hold_s : float
        ... or until it has been held this long, s of host time (a source that stopped holds nothing back).
    queue_depth : int
        Samples of one source waiting for the processing thread; beyond this the newest are dropped (counted).
        Several sources only: a single source's reader runs the pipeline itself, with no queue.
    poll_timeout_s : float
        How long one poll of a source waits for data, s (the readers' and the processing loop's tick).
    source_timeout_s : float
        A source that delivered nothing for this long is timed out (status, log, health bit ``imu_timeout``).
    input_dropped_hold_s : float
        After input of a source was lost unseen (the kernel dropped frames: ``kernel_overflow``; the queue dropped
        samples: ``queue_dropped``), the states carry the health bit ``input_dropped`` for this long, s of host
        time, and for kernel drops the source's status says ``kernel_overflow`` as long.
    sensor_clocks_shared : bool
        Several sources timed on their sensor clocks (CAN ``time_policy = "sensor"``, MAVLink ``time.offset_s``
        set) are on one clock (a simulator, a sensor unit that stamps everything): the statement that makes
        such a configuration valid.
    publish : bool
        Publish over Zenoh (false: no Zenoh session at all; states only to ``--out``).
    status_period_s : float
        Period of the status snapshot, the systemd STATUS line and the rates, s.
    latency_window : int
        States over which the frame-to-publish latency percentiles are taken.
    """

    reorder_window_s: float = setting(0.002, within(0.0, 1.0, "s"))
    max_hold_s: float = setting(0.05, above(0.0, "s"))
    queue_depth: int = setting(8192, count(1))
    poll_timeout_s: float = setting(0.05, within(0.0, 1.0, "s", lo_open=True))
    source_timeout_s: float = setting(0.5, above(0.0, "s"))
    input_dropped_hold_s: float = setting(1.0, above(0.0, "s"))
    sensor_clocks_shared: bool = False
    publish: bool = True
    status_period_s: float = setting(0.5, above(0.0, "s"))
    latency_window: int = setting(2048, count(1))

    def __post_init__(self) -> None:
        check_domains(self)


@dataclass(frozen=True, kw_only=True)
class RealtimeConfig:
    """Real-time scheduling of the daemon's reader and processing threads.

    Attributes
    ----------
    sched_fifo_priority : int
        1..99: SCHED_FIFO at this priority (needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO of at least it);
        0: normal scheduling.
    cpu_affinity : tuple of int
        CPUs the daemon runs on (all its threads, Zenoh's included); empty: any.
    required : bool
        Refuse to start when the settings cannot be applied (default: warn and go on).
    """

    sched_fifo_priority: int = setting(0, count(0, 99, note="0: normal scheduling"))
    cpu_affinity: tuple[int, ...] = setting((), count(0, 4095))
    required: bool = False

    def __post_init__(self) -> None:
        check_domains(self)
        if any(c < 0 for c in self.cpu_affinity) or len(set(self.cpu_affinity)) != len(self.cpu_affinity):
            raise ValueError(f"cpu_affinity must list distinct CPU numbers >= 0, got {list(self.cpu_affinity)}")


@dataclass(frozen=True, kw_only=True)
class LogConfig:
    """Logging: structured ``key=value`` lines on stderr.

    Attributes
    ----------
    level : str
        ``debug``, ``info``, ``notice`` (default: start, readiness, warnings, stop, final counters),
        ``warning`` or ``error``. ``-v`` on the command line lowers it by one step, ``-vv`` by two.
    summary_period_s : float
        At level ``info``, a summary line (rates, latency, counters) this often, s (0: none).
    """

    level: str = "notice"
    summary_period_s: float = setting(10.0, at_least(0.0, "s", note="0: none"))

    def __post_init__(self) -> None:
        if self.level not in LOG_LEVELS:
            raise ValueError(f"level must be one of {', '.join(LOG_LEVELS)}, got {self.level!r}")
        check_domains(self)


@dataclass(frozen=True, kw_only=True)
class DaemonConfig:
    """The whole daemon: sources, estimator, Zenoh session and output, pipeline, real time, logs."""

    can: tuple[CanConfig | DroneCanConfig, ...] = ()
    mavlink: tuple[MavlinkConfig, ...] = ()
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    zenoh: SessionConfig = field(default_factory=SessionConfig)
    output: PublisherConfig = field(default_factory=PublisherConfig)
    pipeline: PipelineConfig = field(default_factory=PipelineConfig)
    realtime: RealtimeConfig = field(default_factory=RealtimeConfig)
    log: LogConfig = field(default_factory=LogConfig)
    #: ROS 2 topics over Zenoh, as rmw_zenoh publishes them (off by default; docs/consumers.md).
    ros2: RosConfig = field(default_factory=RosConfig)
    #: MAVLink ODOMETRY to an autopilot (off by default; drivers/mavlink/odometry.py, docs/consumers.md).
    mavlink_out: OdometryOutConfig = field(default_factory=OdometryOutConfig)


@dataclass(frozen=True)
class SourceInfo:
    """What the pipeline and the checks need to know of one configured source."""

    name: str
    #: ``"can"`` or ``"mavlink"``, and the index among the sources of that type (``can[1]``).
    type: str
    index: int
    config: CanConfig | DroneCanConfig | MavlinkConfig
    #: The sample kinds it delivers.
    kinds: frozenset[str]
    #: ``"host"`` or ``"sensor"``, and the setting that says so (for messages).
    time_base: str
    time_setting: str
    #: How a CAN source's frames are read: ``"dbc"`` or ``"dronecan"`` (``""`` for MAVLink).
    protocol: str = ""

    @property
    def key(self) -> str:
        """``can[0]``, ``mavlink[1]``: the source's key path in the file."""
        return f"{self.type}[{self.index}]"


def _can_info(i: int, c: CanConfig | DroneCanConfig) -> SourceInfo:
    if isinstance(c, DroneCanConfig):
        kinds, protocol = frozenset(c.inputs()), "dronecan"
    else:
        kinds, protocol = frozenset(k for k in KINDS if getattr(c.signals, k) is not None), "dbc"
    base = "sensor" if c.time_policy == "sensor" else "host"
    return SourceInfo(c.source, "can", i, c, kinds, base, f'time_policy = "{c.time_policy}"', protocol)


def _mavlink_info(i: int, m: MavlinkConfig) -> SourceInfo:
    kinds: set[str] = set()
    for imu in m.imus:
        kinds |= {"specific_force"} if imu.specific_force else set()
        kinds |= {"angular_rate"} if imu.angular_rate else set()
    kinds |= {"angular_acceleration"} if m.angular_accels else set()
    kinds |= {"gps"} if m.gps else set()
    kinds |= {"accel_array"} if m.accel_arrays else set()
    if m.time.policy == "receive":
        base, setting = "host", 'time.policy = "receive"'
    elif m.time.offset_s is None:
        base, setting = "host", "time.offset_s unset: the estimated offset to the host clock"
    else:
        base, setting = "sensor", f"time.offset_s = {m.time.offset_s}"
    return SourceInfo(m.name, "mavlink", i, m, frozenset(kinds), base, setting)


def sources(cfg: DaemonConfig) -> list[SourceInfo]:
    """Every configured source, CAN first, in file order."""
    return [_can_info(i, c) for i, c in enumerate(cfg.can)] + [_mavlink_info(i, m) for i, m in enumerate(cfg.mavlink)]


def kind_counts(info: SourceInfo) -> dict[str, int]:
    """How many configured sensors of the source deliver each kind (a MAVLink source may list two IMUs)."""
    if isinstance(info.config, CanConfig | DroneCanConfig):
        return dict.fromkeys(info.kinds, 1)
    m = info.config
    counts = {
        "specific_force": sum(imu.specific_force for imu in m.imus),
        "angular_rate": sum(imu.angular_rate for imu in m.imus),
        "angular_acceleration": len(m.angular_accels),
        "gps": len(m.gps),
        "accel_array": len(m.accel_arrays),
    }
    return {k: n for k, n in counts.items() if n}


NEEDS: dict[Mode, tuple[str, ...]] = {
    Mode.TINS: ("specific_force", "angular_rate"),
    Mode.AINS: ("specific_force", "angular_acceleration"),
    Mode.AAINS: ("specific_force", "angular_acceleration", "angular_rate"),
    Mode.GFINS: ("accel_array",),
}
#: AAINS with ``[estimator.accel_array]`` is "GFINS + gyro": the array's derived alpha and f, the gyro measured.
NEEDS_AAINS_ARRAY = ("accel_array", "angular_rate")


def needs(est: EstimatorConfig) -> tuple[str, ...]:
    """The sample kinds the estimator configuration ``est`` needs from the sources."""
    if est.mode is Mode.AAINS and est.accel_array is not None:
        return NEEDS_AAINS_ARRAY
    return NEEDS[est.mode]


_KIND_WORDS = {
    "specific_force": "the specific force (accelerometers)",
    "angular_acceleration": "the angular acceleration (angular accelerometers)",
    "angular_rate": "the angular rate (gyros)",
    "gps": "GPS fixes",
    "accel_array": "accelerometer-array epochs",
}


class _Checker:
    """Raises the first problem as a ConfigError with the file and line of the key it names."""

    def __init__(self, src: SourceText | None) -> None:
        self.src = src

    def fail(self, key: str, message: str) -> ConfigError:
        where = self.src.where(key) if self.src is not None else "built-in configuration"
        return ConfigError(message, key=key, where=where)


def validate(cfg: DaemonConfig, src: SourceText | None = None, *, deep: bool = True) -> None:
    """Refuse combinations that cannot work (see the module docstring).

    ``deep`` also loads each CAN source's DBC and binds its signal map, builds each MAVLink decoder (signing keys
    are read) and resolves the Zenoh configuration file, without opening any bus, link or session.

    Raises
    ------
    ConfigError
    """
    check = _Checker(src)
    infos = sources(cfg)
    if not infos:
        raise check.fail("", "no source: add a [[can]] or a [[mavlink]] table")
    _check_names(infos, check)
    _check_inputs(cfg, infos, check)
    _check_time_bases(cfg, infos, check)
    _check_realtime(cfg.realtime, check)
    if deep:
        _check_parts(cfg, infos, check)


def _check_names(infos: list[SourceInfo], check: _Checker) -> None:
    seen: dict[str, SourceInfo] = {}
    for info in infos:
        field_name = "source" if info.type == "can" else "name"
        first = seen.get(info.name)
        if first is not None:
            raise check.fail(
                f"{info.key}.{field_name}",
                f"the source name {info.name!r} is used by {first.key} already: every source needs its own name",
            )
        seen[info.name] = info
    urls: dict[str, SourceInfo] = {}
    for info in infos:
        if isinstance(info.config, MavlinkConfig) and not info.config.link.is_tlog:
            url = info.config.link.url
            if url in urls:
                raise check.fail(f"{info.key}.link.url", f"link {url!r} is opened by {urls[url].name} already")
            urls[url] = info


def _check_inputs(cfg: DaemonConfig, infos: list[SourceInfo], check: _Checker) -> None:
    providers: dict[str, list[str]] = {k: [] for k in KINDS}
    for info in infos:
        for kind, n in kind_counts(info).items():
            providers[kind] += [info.name] * n
    est = cfg.estimator
    for kind in needs(est):
        if not providers[kind]:
            aains_array = est.mode is Mode.AAINS and est.accel_array is not None
            mode = f"{est.mode.value} with [estimator.accel_array]" if aains_array else est.mode.value
            what = "no IMU" if kind == "specific_force" else f"{mode} needs {_KIND_WORDS[kind]}"
            raise check.fail(
                "estimator.mode",
                f"{what}: no source delivers {_KIND_WORDS[kind]} "
                f"({_WHERE_MAPPED.get(kind, _WHERE_DEFAULT).format(kind)})",
            )
    _check_array_size(cfg, infos, check)
    if est.use_gps and not providers["gps"]:
        raise check.fail(
            "estimator.use_gps",
            "GPS aiding is on but no source delivers GPS fixes (add one, or set estimator.use_gps = false)",
        )
    for kind, names in providers.items():
        if len(names) > 1:
            raise check.fail(
                _provider_key(infos, names[-1], kind),
                f"{_KIND_WORDS[kind]} comes from more than one sensor ({', '.join(names)}): the estimator takes "
                "one stream of each kind; keep one (CAN: read = [...] lists the quantities to read; MAVLink "
                "reads imus, angular_accels and gps by default: list only what it should read, e.g. imus = [])",
            )


_WHERE_DEFAULT = "CAN: [can.signals.{0}], MAVLink: imus"
_WHERE_MAPPED = {
    "angular_acceleration": "CAN: [can.signals.angular_acceleration], MAVLink: angular_accels",
    "accel_array": "CAN: array_channels = N with the shipped DBC, or [can.signals.accel_array] with a user's DBC; "
    "MAVLink: accel_arrays",
}


def _check_array_size(cfg: DaemonConfig, infos: list[SourceInfo], check: _Checker) -> None:
    """A CAN array map must carry exactly the configured array's accelerometers, in its order."""
    arr = cfg.estimator.accel_array
    for info in infos:
        c = info.config
        if isinstance(c, MavlinkConfig) and c.accel_arrays:
            n_map, key = c.accel_arrays[0].channels, f"{info.key}.accel_arrays"
        elif isinstance(c, CanConfig) and c.signals.accel_array is not None:
            n_map = len(c.signals.accel_array.channels)
            key = f"{info.key}.array_channels" if c.array_channels else f"{info.key}.signals.accel_array.channels"
        else:
            continue
        if arr is None:
            if cfg.estimator.mode is Mode.GFINS:  # the estimator refuses this itself; say it here too
                raise check.fail("estimator.accel_array", "mode GFINS needs [estimator.accel_array]")
            continue
        n_arr = len(arr.positions_b_m)
        if n_map != n_arr:
            raise check.fail(
                key,
                f"{info.name} reads {n_map} accelerometer-array channels, but [estimator.accel_array] configures"
                f" {n_arr} accelerometers: they must be the same accelerometers, in the same order",
            )


def _provider_key(infos: list[SourceInfo], name: str, kind: str) -> str:
    info = next(i for i in reversed(infos) if i.name == name)
    if info.protocol == "dronecan":
        return f"{info.key}.{kind}"
    if info.type == "can":
        return f"{info.key}.signals.{kind}"
    mav_keys = {"gps": "gps", "angular_acceleration": "angular_accels", "accel_array": "accel_arrays"}
    return f"{info.key}.{mav_keys.get(kind, 'imus')}"


def _check_time_bases(cfg: DaemonConfig, infos: list[SourceInfo], check: _Checker) -> None:
    if len(infos) < 2:
        return
    on_sensor = [i for i in infos if i.time_base == "sensor"]
    on_host = [i for i in infos if i.time_base == "host"]
    if not on_sensor:
        return
    fix = (
        'put every source on the host clock (CAN: time_policy = "host"; MAVLink: leave time.offset_s unset), '
        "or, when their sensor clocks are one clock (a simulator, a sensor unit that stamps everything), give "
        "every source a fixed offset and set pipeline.sensor_clocks_shared = true"
    )
    if on_host:
        s, h = on_sensor[0], on_host[0]
        raise check.fail(
            _time_key(s),
            f"sources on different time bases: {s.name} ({s.key}) on its sensor clock ({s.time_setting}), "
            f"{h.name} ({h.key}) on the host clock ({h.time_setting}); the estimator needs one time base: {fix}",
        )
    if not cfg.pipeline.sensor_clocks_shared:
        names = ", ".join(f"{i.name} ({i.time_setting})" for i in on_sensor)
        raise check.fail(
            _time_key(on_sensor[-1]),
            f"{names} are each timed on a sensor clock: the estimator needs one time base: {fix}",
        )


def _time_key(info: SourceInfo) -> str:
    return f"{info.key}.time_policy" if info.type == "can" else f"{info.key}.time.offset_s"


def _check_realtime(rt: RealtimeConfig, check: _Checker) -> None:
    available = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    missing = [c for c in rt.cpu_affinity if available and c not in available]
    if missing:
        raise check.fail(
            "realtime.cpu_affinity",
            f"CPU {', '.join(map(str, missing))} not available here (this process may run on {available})",
        )


def _check_parts(cfg: DaemonConfig, infos: list[SourceInfo], check: _Checker) -> None:
    for info in infos:
        if isinstance(info.config, DroneCanConfig):
            _check_dronecan(info, info.config, check)
        elif isinstance(info.config, CanConfig):
            import can

            from alphanav.drivers.can.decoder import CanDecoder

            if info.config.bus.interface not in can.VALID_INTERFACES:
                raise check.fail(
                    f"{info.key}.bus.interface",
                    f"{info.config.bus.interface!r} is not a python-can interface; known: "
                    f"{', '.join(sorted(can.VALID_INTERFACES))}",
                )
            try:
                CanDecoder(info.config)
            except ValueError as exc:
                named = re.search(r"signals(\.\w+)+", str(exc))  # the binding names the map field at fault
                raise check.fail(f"{info.key}.{named[0]}" if named else f"{info.key}.dbc_path", str(exc)) from exc
        else:
            from alphanav.drivers.mavlink.decoder import MavlinkDecoder
            from alphanav.drivers.mavlink.links import link_kind

            try:
                link_kind(info.config.link.url)
            except ValueError as exc:
                raise check.fail(f"{info.key}.link.url", str(exc)) from exc
            try:
                MavlinkDecoder(info.config)
            except ValueError as exc:
                raise check.fail(info.key, str(exc)) from exc
    if cfg.pipeline.publish:
        from alphanav.bridge.session import SessionConfigError, resolve_config

        try:
            resolve_config(cfg.zenoh)
        except SessionConfigError as exc:
            raise check.fail("zenoh", str(exc)) from exc
    _check_ros2(cfg, check)
    _check_mavlink_out(cfg, infos, check)


def _check_mavlink_out(cfg: DaemonConfig, infos: list[SourceInfo], check: _Checker) -> None:
    out = cfg.mavlink_out
    if not out.enabled:
        return
    from alphanav.drivers.mavlink.links import link_kind

    try:
        link_kind(out.link.url)
    except ValueError as exc:
        raise check.fail("mavlink_out.link.url", str(exc)) from exc
    for info in infos:
        if isinstance(info.config, MavlinkConfig) and info.config.link.url == out.link.url:
            raise check.fail(
                "mavlink_out.link.url", f"link {out.link.url!r} is opened by the source {info.name} already"
            )
    if out.signing is not None:
        try:
            out.signing.secret_key()
        except (OSError, ValueError) as exc:
            raise check.fail("mavlink_out.signing", str(exc)) from exc


def _check_ros2(cfg: DaemonConfig, check: _Checker) -> None:
    ros = cfg.ros2
    if not ros.enabled:
        return
    if ros.session == "shared" and not cfg.pipeline.publish:
        raise check.fail(
            "ros2.session", 'session = "shared" needs the native Zenoh session (pipeline.publish = true); use "own"'
        )
    if ros.session == "own":
        from alphanav.bridge.session import SessionConfigError, resolve_config

        try:
            resolve_config(ros.zenoh)
        except SessionConfigError as exc:
            raise check.fail("ros2.zenoh", str(exc)) from exc


def _check_dronecan(info: SourceInfo, cfg: DroneCanConfig, check: _Checker) -> None:
    import can

    from alphanav.drivers.dronecan.decoder import DroneCanDecoder

    if cfg.bus.interface not in can.VALID_INTERFACES:
        raise check.fail(
            f"{info.key}.bus.interface",
            f"{cfg.bus.interface!r} is not a python-can interface; known: {', '.join(sorted(can.VALID_INTERFACES))}",
        )
    if cfg.bus.fd:
        raise check.fail(f"{info.key}.bus.fd", "DroneCAN over CAN FD is not read: use a classic CAN bus")
    try:
        DroneCanDecoder(cfg)  # the DSDL of every mapped message loads
    except ValueError as exc:
        raise check.fail(info.key, str(exc)) from exc


@dataclass(frozen=True)
class LoadedConfig:
    """A configuration as loaded: the dataclasses, where they came from, and a digest of the text."""

    config: DaemonConfig
    path: Path | None
    digest: str
    source: SourceText | None


def _can_read_lists(doc: dict[str, Any], src: SourceText) -> list[tuple[str, ...] | None]:
    """Take the daemon's own ``read = [...]`` key out of each ``[[can]]`` table (checked here)."""
    out: list[tuple[str, ...] | None] = []
    tables = doc.get("can", [])
    for i, table in enumerate(tables if isinstance(tables, list) else []):
        read = table.pop("read", None) if isinstance(table, dict) else None
        if read is not None and (not isinstance(read, list) or any(k not in KINDS for k in read) or not read):
            key = f"can[{i}].read"
            raise ConfigError(
                f"expected a non-empty array of {', '.join(map(repr, KINDS))}, got {read!r}",
                key=key,
                where=src.where(key),
            )
        out.append(None if read is None else tuple(read))
    return out


#: The protocols of a ``[[can]]`` table's ``protocol`` key.
CAN_PROTOCOLS = ("dbc", "dronecan")


def _build_cans(doc: dict[str, Any], src: SourceText) -> list[CanConfig | DroneCanConfig]:
    """Build each ``[[can]]`` table by its ``protocol`` (taken out of the table), in file order.

    The tables leave ``doc``: the daemon's own mapping cannot tell the two kinds apart.
    """
    if "dronecan" in doc:
        raise ConfigError(
            'unknown table: a DroneCAN bus is a [[can]] table with protocol = "dronecan"',
            key="dronecan",
            where=src.where("dronecan"),
        )
    tables = doc.pop("can", [])
    if not isinstance(tables, list):
        raise ConfigError("expected [[can]] tables (an array of tables)", key="can", where=src.where("can"))
    out: list[CanConfig | DroneCanConfig] = []
    for i, given in enumerate(tables):
        key = f"can[{i}]"
        if not isinstance(given, dict):
            raise ConfigError("expected a table", key=key, where=src.where(key))
        table = dict(given)
        protocol = table.pop("protocol", "dbc")
        if protocol not in CAN_PROTOCOLS:
            raise ConfigError(
                f"expected one of {', '.join(map(repr, CAN_PROTOCOLS))}, got {protocol!r}",
                key=f"{key}.protocol",
                where=src.where(f"{key}.protocol"),
            )
        if protocol == "dronecan":
            out.append(build(DroneCanConfig, table, src, prefix=key))
        else:
            out.append(build(CanConfig, table, src, prefix=key))
    return out


@functools.cache
def _daemon_tables() -> type:
    """DaemonConfig without its ``can`` sources (built by :func:`_build_cans`, by protocol): the TOML mapping
    (msgspec) cannot convert a union of two dataclasses, CanConfig | DroneCanConfig, by itself."""
    hints = get_type_hints(DaemonConfig)
    specs: list[tuple[str, Any, Any]] = []
    for f in dataclasses.fields(DaemonConfig):
        if f.name == "can":  # named among the known keys; its tables never reach this class
            specs.append((f.name, tuple[Any, ...], dataclasses.field(default=())))
            continue
        default = (
            dataclasses.field(default_factory=f.default_factory)
            if f.default_factory is not dataclasses.MISSING
            else dataclasses.field(default=f.default)
        )
        specs.append((f.name, hints[f.name], default))
    return dataclasses.make_dataclass("DaemonTables", specs, frozen=True, kw_only=True)


def _apply_read(cfg: DaemonConfig, reads: list[tuple[str, ...] | None], src: SourceText) -> DaemonConfig:
    """Each CAN source's signal map (DroneCAN: its inputs) restricted to the quantities its ``read`` lists."""
    cans = list(cfg.can)
    for i, read in enumerate(reads):
        if read is None:
            continue
        c = cans[i]
        if isinstance(c, DroneCanConfig):
            unmapped = [k for k in read if k not in DRONECAN_KINDS or getattr(c, k) is None]
            if unmapped:
                key = f"can[{i}].read"
                raise ConfigError(f"no input mapped for {', '.join(unmapped)}", key=key, where=src.where(key))
            dropped: dict[str, Any] = {k: None for k in DRONECAN_KINDS if k not in read}
            cans[i] = dataclasses.replace(c, **dropped)
            continue
        signals = c.signals
        unmapped = [k for k in read if getattr(signals, k) is None]
        if unmapped:
            key = f"can[{i}].read"
            raise ConfigError(f"the signal map has no {', '.join(unmapped)}", key=key, where=src.where(key))
        kept = {k: (getattr(signals, k) if k in read else None) for k in KINDS}
        channels = c.array_channels if "accel_array" in read else 0  # else the shipped array would join again
        cans[i] = dataclasses.replace(c, signals=SignalMap(**kept), array_channels=channels)
    return dataclasses.replace(cfg, can=tuple(cans))


def parse_config(text: str, path: Path | str | None = None, *, deep: bool = True) -> LoadedConfig:
    """Map and validate the TOML ``text`` (of ``path``, for messages)."""
    src = SourceText(path, text)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        line = re.search(r"at line (\d+)", str(exc))
        raise ConfigError(f"not valid TOML: {exc}", where=f"{src.path}:{line[1]}" if line else src.path) from exc
    reads = _can_read_lists(doc, src)
    cans = _build_cans(doc, src)
    tables: Any = build(_daemon_tables(), doc, src)
    rest = {f.name: getattr(tables, f.name) for f in dataclasses.fields(tables) if f.name != "can"}
    cfg = DaemonConfig(can=tuple(cans), **rest)
    cfg = _apply_read(cfg, reads, src)
    validate(cfg, src, deep=deep)
    digest = "sha256:" + hashlib.sha256(text.encode()).hexdigest()[:16]
    return LoadedConfig(cfg, Path(path) if path is not None else None, digest, src)


def load_config(path: Path | str, *, deep: bool = True) -> LoadedConfig:
    """Read, map and validate a configuration file.

    Raises
    ------
    ConfigError
        The file cannot be read, is not TOML, or holds a mistake (one message: file, line, key, what).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the configuration: {exc}", where=str(p)) from exc
    return parse_config(text, p, deep=deep)


def builtin(cfg: DaemonConfig, *, deep: bool = True) -> LoadedConfig:
    """A configuration built in code (the demo, replay defaults), validated like a file."""
    validate(cfg, None, deep=deep)
    digest = "sha256:" + hashlib.sha256(repr(cfg).encode()).hexdigest()[:16]
    return LoadedConfig(cfg, None, digest, None)
