"""``alphanav echo``: print the navigation states a daemon publishes over Zenoh, live.

By default one compact line per refresh period (rate, latency, gaps, position, velocity, attitude, health);
``--json`` prints every state as one JSON line (the ``alphanav.nav_state.v1`` payload) on stdout, with the
status lines on stderr; ``--status`` prints the daemon's status reply as JSON and exits.

Examples::

    alphanav echo --vehicle uav1                                  # a peer on the local network (multicast)
    alphanav echo --vehicle uav1 --mode client --connect tcp/10.0.0.2:7447
    alphanav echo --vehicle uav1 --json --count 1000 > states.jsonl
    alphanav echo --vehicle uav1 --status
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from typing import IO, TYPE_CHECKING

# Zenoh and the schema are imported where they are used, so that --help answers at once.
from alphanav.bridge.keys import DEFAULT_PREFIX, DEFAULT_VEHICLE, KeyExprError

if TYPE_CHECKING:
    from alphanav.bridge.client import NavSubscriber, ReceivedState, SubscriberStats
    from alphanav.bridge.schema import NavStateMessage
    from alphanav.bridge.session import SessionConfig


def add_session_arguments(parser: argparse.ArgumentParser) -> None:
    """The Zenoh session options of a command (mode, endpoints, scouting, JSON5 file)."""
    group = parser.add_argument_group("Zenoh session")
    group.add_argument("--mode", choices=["peer", "client"], help="session mode (Zenoh's default: peer)")
    group.add_argument(
        "--connect", "-e", metavar="ENDPOINT", action="append", help="endpoint to connect to, e.g. tcp/10.0.0.2:7447"
    )
    group.add_argument("--listen", "-l", metavar="ENDPOINT", action="append", help="endpoint to listen on")
    group.add_argument(
        "--no-multicast-scouting", action="store_true", help="do not discover peers and routers by UDP multicast"
    )
    group.add_argument("--zenoh-config", metavar="FILE", help="Zenoh JSON5 configuration file (TLS, ACL, ...)")


def session_config_from_args(args: argparse.Namespace) -> SessionConfig:
    """The SessionConfig of the options of :func:`add_session_arguments`."""
    from alphanav.bridge.session import SessionConfig

    return SessionConfig(
        mode=args.mode,
        connect=tuple(args.connect) if args.connect else None,
        listen=tuple(args.listen) if args.listen else None,
        multicast_scouting=False if args.no_multicast_scouting else None,
        zenoh_config_file=args.zenoh_config,
    )


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``alphanav echo``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "examples:" + __doc__.split("Examples::", 1)[1] if __doc__ else None
    parser.add_argument("--vehicle", default=DEFAULT_VEHICLE, help=f"vehicle name (default {DEFAULT_VEHICLE})")
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"key prefix (default {DEFAULT_PREFIX})")
    parser.add_argument("--json", action="store_true", help="every state as one JSON line on stdout")
    parser.add_argument("--status", action="store_true", help="print the status reply as JSON and exit")
    parser.add_argument("--refresh-hz", type=float, default=2.0, help="human view: lines per second (default 2)")
    parser.add_argument("--count", type=int, default=0, help="exit after this many states (default: run until ^C)")
    parser.add_argument("--duration", type=float, default=0.0, help="exit after this many seconds")
    parser.add_argument("--no-latest", action="store_true", help="do not ask for the latest state on start")
    parser.add_argument(
        "--timeout",
        type=float,
        default=2.0,
        help="how long to wait for the publisher (exit status 1 when none is reached) and for the status and latest "
        "queries, s (default 2)",
    )
    parser.add_argument("--ros", action="store_true", help="the ROS 2 topics (rmw_zenoh keys) instead, decoded")
    parser.add_argument("--domain", type=int, default=0, help="--ros: the ROS domain id (default 0)")
    add_session_arguments(parser)


def _signed(values: tuple[float, ...], fmt: str) -> str:
    return " ".join(format(v, fmt) for v in values)


def human_line(received: ReceivedState, stats: SubscriberStats) -> str:
    """One line: the state (degrees for humans) and the stream's rate, latency and losses."""
    msg: NavStateMessage = received.message
    lat, lon = msg.lat_deg, msg.lon_deg
    rpy_deg = tuple(math.degrees(a) for a in (msg.roll, msg.pitch, msg.yaw))
    latency = stats.latency
    lat_text = (
        "latency -"
        if latency.count == 0
        else f"latency p50 {latency.p50 * 1e3:.2f} p99 {latency.p99 * 1e3:.2f} ms ({received.clock})"
    )
    health = ",".join(msg.health_names) or "ok"
    return (
        f"seq {msg.seq} {msg.mode} t {msg.time:.3f} s | "
        f"{abs(lat):.7f}°{'N' if lat >= 0 else 'S'} {abs(lon):.7f}°{'E' if lon >= 0 else 'W'} {msg.height:.2f} m | "
        f"v_n {_signed(msg.v_eb_n, '+.2f')} m/s | rpy {_signed(rpy_deg, '+.1f')} ° | "
        f"{stats.rate_hz:.0f} Hz, {lat_text}, gaps {stats.gaps} lost {stats.lost} | {health}"
    )


def summary_line(stats: SubscriberStats) -> str:
    """The closing line: counts and latency over the run."""
    lat = stats.latency
    text = (
        f"received {stats.received}, gaps {stats.gaps}, lost {stats.lost}, restarts {stats.restarts}, "
        f"undecodable {sum(stats.decode_errors.values())}"
    )
    if lat.count:
        text += f", latency p50 {lat.p50 * 1e3:.3f} ms p99 {lat.p99 * 1e3:.3f} ms (last {lat.count})"
    return text


class _JsonWriter:
    """Writes each state as a JSON line from Zenoh's thread (at most ``limit``; 0: no limit); the main loop
    flushes."""

    def __init__(self, out: IO[bytes], limit: int) -> None:
        self._out = out
        self._limit = limit
        self._lock = threading.Lock()
        self.written = 0
        self.broken = False

    def __call__(self, received: ReceivedState) -> None:
        from alphanav.bridge.schema import to_json

        with self._lock:
            if self.broken or (self._limit and self.written >= self._limit):
                return
            try:
                self._out.write(to_json(received.message) + b"\n")
                self.written += 1
            except BrokenPipeError:  # `alphanav echo --json | head`
                self.broken = True

    def flush(self) -> None:
        with self._lock:
            if not self.broken:
                try:
                    self._out.flush()
                except BrokenPipeError:
                    self.broken = True


def run(args: argparse.Namespace) -> int:
    """Run ``alphanav echo``; returns the exit status (2 for configuration or session errors, 1 when no publisher
    was reached within ``--timeout``)."""
    if getattr(args, "ros", False):
        from .echo_ros import run as run_ros

        return run_ros(args, session_config_from_args(args))
    from alphanav.bridge.client import NavSubscriber
    from alphanav.bridge.session import SessionConfigError, SessionError, open_session

    info: IO[str] = sys.stderr if args.json or args.status else sys.stdout
    writer = _JsonWriter(sys.stdout.buffer, args.count) if args.json else None
    received = [0]

    def on_state(state: ReceivedState) -> None:
        received[0] += 1
        if writer is not None:
            writer(state)

    def on_liveliness(alive: bool) -> None:
        print(f"# publisher {'alive' if alive else 'gone'}", file=info, flush=True)

    try:
        session = open_session(session_config_from_args(args))
    except (SessionConfigError, SessionError) as exc:
        print(f"alphanav echo: {exc}", file=sys.stderr)
        return 2
    try:
        sub = NavSubscriber(
            session,
            prefix=args.prefix,
            vehicle=args.vehicle,
            on_state=on_state,
            on_liveliness=on_liveliness,
            fetch_latest=not (args.no_latest or args.status),
            timeout_s=args.timeout,
        )
    except KeyExprError as exc:
        session.close()
        print(f"alphanav echo: {exc}", file=sys.stderr)
        return 2
    try:
        if args.status:
            return _print_status(sub, args.timeout)
        print(f"# listening on {sub.keys.state}", file=info, flush=True)
        if not sub.wait_alive(True, args.timeout) and received[0] == 0:
            print(f"alphanav echo: {_no_route(session, sub.keys.state, args.timeout)}", file=sys.stderr)
            return NO_PUBLISHER_STATUS
        _loop(sub, args, writer, received)
        print(f"# {summary_line(sub.stats())}", file=sys.stderr, flush=True)
        return 0
    finally:
        sub.close()
        session.close()


#: Exit status when no publisher could be reached within ``--timeout``.
NO_PUBLISHER_STATUS = 1


def _no_route(session: object, key: str, timeout_s: float) -> str:
    """Why nothing was heard: no Zenoh node reached at all (endpoint, TLS), or nodes but no publisher."""
    info = getattr(session, "info", None)
    routers = list(info.routers_zid()) if info is not None else []
    peers = list(info.peers_zid()) if info is not None else []
    if not routers and not peers:
        return (
            f"no Zenoh router or peer reached within {timeout_s:g} s, so no route to a publisher of {key}: check "
            "the endpoint (--connect), that the far end listens there, and the TLS settings (a plain client "
            "against a TLS endpoint, or a CA that did not sign its certificate, never connects)"
        )
    return (
        f"connected ({len(routers)} router(s), {len(peers)} peer(s)), but no publisher of {key} within "
        f"{timeout_s:g} s: is the daemon running with that --vehicle and --prefix, and may this client read it "
        "(access control)?"
    )


def _loop(sub: NavSubscriber, args: argparse.Namespace, writer: _JsonWriter | None, received: list[int]) -> None:
    """Until ^C, ``--count`` states or ``--duration`` s: flush the JSON lines, or print the human view."""
    period = 1.0 / args.refresh_hz if args.refresh_hz > 0 else 0.5
    t_end = time.monotonic() + args.duration if args.duration > 0 else math.inf
    t_line = time.monotonic()
    shown = None
    try:
        while time.monotonic() < t_end and not (args.count and received[0] >= args.count):
            time.sleep(0.02)
            if writer is not None:
                writer.flush()
                if writer.broken:
                    return
                continue
            latest = sub.latest
            if time.monotonic() >= t_line and latest is not None and latest.message.pub_seq != shown:
                t_line = time.monotonic() + period
                shown = latest.message.pub_seq
                print(human_line(latest, sub.stats()), flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        if writer is not None:
            writer.flush()


def _print_status(sub: NavSubscriber, timeout_s: float) -> int:
    from alphanav.bridge.client import QueryError
    from alphanav.bridge.schema import SchemaError, to_json

    try:
        status = sub.fetch_status(timeout_s)
    except (QueryError, SchemaError) as exc:
        print(f"alphanav echo: {exc}", file=sys.stderr)
        return 1
    if status is None:
        print(f"alphanav echo: no answer on {sub.keys.status} within {timeout_s} s", file=sys.stderr)
        return 1
    sys.stdout.buffer.write(to_json(status) + b"\n")
    sys.stdout.flush()
    return 0
