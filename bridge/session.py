"""Open a Zenoh session from alphanav's configuration.

A :class:`SessionConfig` names the few settings alphanav users change every day (mode, endpoints, multicast
scouting) and may point at a Zenoh JSON5 configuration file, which is loaded unchanged with
``zenoh.Config.from_file``: TLS and mTLS (``transport/link/tls``), user/password (``transport/auth/usrpwd``),
access control (``access_control``) and every other Zenoh setting work exactly as Zenoh documents them.

The explicit settings are applied on top of the file with ``Config.insert_json5``. Where the file already sets a
key to another value, the explicit setting wins and the conflict is reported: returned by :func:`resolve_config`
(``alphanav check-config`` prints them) and logged as a warning by :func:`open_session`. A setting left at None
keeps the file's value, or Zenoh's default.

Every session opened here is tracked until it is closed (:func:`open_sessions`), so that the test suite can fail a
test that leaves one open.
"""

from __future__ import annotations

import json
import logging
import re
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import zenoh

log = logging.getLogger(__name__)

MODES: Final = ("peer", "client", "router")


class SessionConfigError(ValueError):
    """A session configuration that cannot work, with the field and value at fault."""


class SessionError(RuntimeError):
    """Zenoh could not open the session (for example: a client that reaches no router)."""


@dataclass(frozen=True, kw_only=True)
class SessionConfig:
    """How to open the Zenoh session. None means "not set here": the JSON5 file's value, else Zenoh's default.

    Attributes
    ----------
    mode : str or None
        ``"peer"`` (Zenoh's default), ``"client"`` (through one or more routers: how a fleet scales out) or
        ``"router"``.
    connect : tuple of str or None
        Endpoints to connect to, ``"tcp/192.168.1.10:7447"``; for a client, its routers.
    listen : tuple of str or None
        Endpoints to listen on, ``"tcp/0.0.0.0:7447"``. Zenoh's default is ``tcp/[::]:0`` for a peer and
        ``tcp/[::]:7447`` for a router. A peer that should also reach other peers through a router needs a
        listen endpoint those peers can connect to.
    multicast_scouting : bool or None
        UDP multicast discovery of peers and routers (Zenoh's default: on). Off in tests and on networks where
        the endpoints are configured.
    zenoh_config_file : str or None
        A Zenoh configuration file (``.json5``, ``.json`` or ``.yaml``), passed to Zenoh unchanged.
    """

    mode: str | None = None
    connect: tuple[str, ...] | None = None
    listen: tuple[str, ...] | None = None
    multicast_scouting: bool | None = None
    zenoh_config_file: str | None = None

    def __post_init__(self) -> None:
        if self.mode is not None and self.mode not in MODES:
            raise SessionConfigError(f"session mode {self.mode!r} is not one of {', '.join(MODES)}")
        for name in ("connect", "listen"):
            endpoints = getattr(self, name)
            if endpoints is None:
                continue
            if isinstance(endpoints, str) or not all(isinstance(e, str) and e for e in endpoints):
                raise SessionConfigError(f"session {name} must be a list of endpoint strings, got {endpoints!r}")
            for endpoint in endpoints:
                proto, sep, address = endpoint.partition("/")
                if not sep or not proto or not address:
                    raise SessionConfigError(
                        f"session {name} endpoint {endpoint!r} is not of the form <protocol>/<address>, "
                        "for example tcp/127.0.0.1:7447"
                    )
        if self.multicast_scouting is not None and not isinstance(self.multicast_scouting, bool):
            raise SessionConfigError(
                f"session multicast_scouting must be true or false, got {self.multicast_scouting!r}"
            )


@dataclass(frozen=True)
class ResolvedConfig:
    """The Zenoh configuration to open, the effective mode, and the conflicts between file and explicit settings."""

    config: zenoh.Config
    mode: str
    conflicts: tuple[str, ...]


def _get(config: zenoh.Config, key: str) -> Any:
    return json.loads(config.get_json(key))


def resolve_config(cfg: SessionConfig) -> ResolvedConfig:
    """Build the ``zenoh.Config`` of ``cfg``: the file (if any), then the explicit settings on top.

    Raises
    ------
    SessionConfigError
        The file cannot be read or parsed, Zenoh refuses a value, or the result cannot work (a client with no
        router to connect to and no multicast scouting to find one).
    """
    if cfg.zenoh_config_file is not None:
        path = Path(cfg.zenoh_config_file)
        if not path.is_file():
            raise SessionConfigError(f"Zenoh configuration file {str(path)!r} does not exist")
        try:
            config = zenoh.Config.from_file(str(path))
        except zenoh.ZError as exc:
            raise SessionConfigError(f"Zenoh configuration file {str(path)!r}: {zenoh_message(exc)}") from exc
    else:
        config = zenoh.Config()
    default = zenoh.Config()

    explicit: dict[str, Any] = {}
    if cfg.mode is not None:
        explicit["mode"] = cfg.mode
    if cfg.connect is not None:
        explicit["connect/endpoints"] = list(cfg.connect)
    if cfg.listen is not None:
        explicit["listen/endpoints"] = list(cfg.listen)
    if cfg.multicast_scouting is not None:
        explicit["scouting/multicast/enabled"] = cfg.multicast_scouting

    conflicts = []
    for key, value in explicit.items():
        in_file = _get(config, key)
        if cfg.zenoh_config_file is not None and in_file != _get(default, key) and in_file != value:
            conflicts.append(
                f"{key}: {cfg.zenoh_config_file} sets {json.dumps(in_file)}, the alphanav configuration sets "
                f"{json.dumps(value)}; using {json.dumps(value)}"
            )
        try:
            config.insert_json5(key, json.dumps(value))
        except zenoh.ZError as exc:
            raise SessionConfigError(f"Zenoh refuses {key} = {json.dumps(value)}: {zenoh_message(exc)}") from exc

    mode = _get(config, "mode") or "peer"
    for key in ("connect/endpoints", "listen/endpoints"):
        _check_protocols(key, _get(config, key), cfg.zenoh_config_file)
    if mode == "client":
        connect = _get(config, "connect/endpoints")
        endpoints = connect.get("client", []) if isinstance(connect, dict) else connect
        multicast = _get(config, "scouting/multicast/enabled")
        if not endpoints and multicast is False:
            raise SessionConfigError(
                "session mode client needs at least one router endpoint in connect "
                "(multicast scouting, which could find one, is off)"
            )
    return ResolvedConfig(config=config, mode=mode, conflicts=tuple(conflicts))


#: The link protocols of eclipse-zenoh's Python wheel (its default transports: zenoh's ``transport_*`` features).
#: Zenoh's endpoint parser checks only the form ``<protocol>/<address>``: an unknown protocol would pass it and
#: fail when the session opens, so it is refused here, at check time.
ZENOH_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe", "serial", "vsock")


def _check_protocols(key: str, endpoints: Any, file: str | None) -> None:
    """Every endpoint of ``key`` (a list, or per mode a dict of lists) has a protocol Zenoh links."""
    lists = endpoints.values() if isinstance(endpoints, dict) else [endpoints or []]
    for endpoint in (e for group in lists for e in (group or [])):
        protocol = str(endpoint).partition("/")[0]
        if protocol not in ZENOH_PROTOCOLS:
            where = f" (from {file})" if file else ""
            raise SessionConfigError(
                f"{key} {endpoint!r}{where}: unknown protocol {protocol!r}; Zenoh links {', '.join(ZENOH_PROTOCOLS)}"
            )


_RUST_PATH = re.compile(r"\s+at\s+/\S+?\.rs:\d+\.?")
_MESSAGE = re.compile(
    r'(?:JSON error: |Json5Err\()?Message \{ msg: "(.*?)", '
    r"location: (?:Some\(Location \{ line: (\d+), column: (\d+) \}\)|None) \}\)?",
    re.S,
)
_PEST = re.compile(r"-->\s*(\d+):(\d+).*?^\s*=\s*(.+?)\s*$", re.S | re.M)


def zenoh_message(exc: BaseException) -> str:
    """A Zenoh error as one line for an operator: the message and its line and column, without the Rust build
    paths (``at /root/.cargo/.../zenoh-config/src/lib.rs:1486``) and the debug wrappers Zenoh adds."""
    text = _RUST_PATH.sub("", str(exc))
    m = _MESSAGE.search(text)
    if m:
        where = f" (line {m[2]}, column {m[3]})" if m[2] else ""
        return f"{m[1]}{where}"
    m = _PEST.search(text)
    if m:
        return f"line {m[1]}, column {m[2]}: {m[3]}"
    return " ".join(text.split())


_lock = threading.Lock()
_opened: list[zenoh.Session] = []


def open_session(cfg: SessionConfig | None = None) -> zenoh.Session:
    """Open a Zenoh session from ``cfg`` (Zenoh's defaults when None); close it with ``close()`` or ``with``.

    Raises
    ------
    SessionConfigError
        See :func:`resolve_config`.
    SessionError
        Zenoh could not open the session (a client whose routers are unreachable, a port already in use).
    """
    cfg = cfg or SessionConfig()
    resolved = resolve_config(cfg)
    for conflict in resolved.conflicts:
        log.warning("Zenoh configuration conflict: %s", conflict)
    try:
        session = zenoh.open(resolved.config)
    except zenoh.ZError as exc:
        where = f"mode {resolved.mode}, connect {list(cfg.connect or ())}, listen {list(cfg.listen or ())}"
        raise SessionError(f"cannot open the Zenoh session ({where}): {exc}") from exc
    with _lock:
        _opened.append(session)
    return session


def open_sessions() -> list[zenoh.Session]:
    """Sessions opened by :func:`open_session` that are not closed yet."""
    with _lock:
        _opened[:] = [s for s in _opened if not s.is_closed()]
        return list(_opened)
