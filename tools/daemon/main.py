"""``alphanav run``: the daemon, from a configuration file or, with none anywhere, the built-in demo.

::

    alphanav run                                   # /etc/alphanav/alphanav.toml, else the built-in demo
    alphanav run --config /etc/alphanav/uav1.toml  # a configuration (check it first: alphanav check-config)
    alphanav run --demo --duration 30 --out states.jsonl
    alphanav run --demo dronecan-gps               # the demo with its GNSS receiver a DroneCAN node on the CAN bus
    alphanav run --demo --demo-mode GFINS          # the demo gyro-free: an accelerometer array on the bus

Signals: SIGTERM and SIGINT stop cleanly (exit status 0): sources closed, every state already computed
published, Zenoh entities undeclared, final counters logged. SIGHUP re-reads the configuration file and applies
what can change while running: ``[log] level`` and ``[output] every_n`` and ``max_rate_hz``; any other change is
logged as needing a restart (an invalid file is refused, logged, and changes nothing). Under systemd
(``Type=notify``): READY=1 with the first state published, WATCHDOG=1 from the processing loop, STATUS= with a
one-line summary every ``pipeline.status_period_s``, STOPPING=1 when stopping.

Exit status: 0 after a clean stop, 1 when the daemon failed (Zenoh could not be opened, the processing loop
died, real-time settings refused with ``realtime.required``), 2 for a configuration error.
"""

from __future__ import annotations

import argparse
import gc
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

# Only what the arguments need at the top: run() imports the daemon, so that --help answers at once.
from . import DEFAULT_CONFIG_PATH, DEMO_VARIANTS, logs
from .errors import ConfigError
from .logs import NOTICE

if TYPE_CHECKING:
    from .config import LoadedConfig
    from .daemon import Daemon
    from .demo import Demo
    from .screen import Screen


def version() -> str:
    """alphanav's version (the package metadata's, ``alphanav.__version__``), as the status reply gives it."""
    from alphanav import __version__

    return __version__


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``alphanav run``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("\n\n", 1)[1] if __doc__ else None
    parser.add_argument(
        "--config",
        "-c",
        type=Path,
        help=f"the configuration file (default {DEFAULT_CONFIG_PATH}; with none there: the built-in demo)",
    )
    parser.add_argument(
        "--demo",
        nargs="?",
        const=DEMO_VARIANTS[0],
        choices=DEMO_VARIANTS,
        metavar="VARIANT",
        help="the built-in demo, even when a configuration exists; VARIANT: where its GPS comes from, "
        f"{' or '.join(DEMO_VARIANTS)} (default {DEMO_VARIANTS[0]}: MAVLink HIL_GPS over UDP; dronecan-gps: "
        "a DroneCAN node on the IMU's CAN bus; docs/daemon.md)",
    )
    parser.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (default: run on)")
    parser.add_argument(
        "--race",
        type=float,
        metavar="S",
        help="demo: the simulated race's length, s; the demo ends when every frame of it has been read "
        "(default: --duration + 5 s, else an hour)",
    )
    parser.add_argument("--out", type=Path, help="also write every state to this JSON-lines file")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log lines (-vv: debug)")
    parser.add_argument("--no-screen", action="store_true", help="demo: no live status screen")
    parser.add_argument(
        "--demo-mode",
        choices=("AAINS", "GFINS"),
        default="AAINS",
        help="demo: AAINS (angular accelerometers, accelerometers, gyros; the default) or GFINS (six "
        "accelerometers on a 0.2 m cube in alphanav.dbc's ACCEL_ARRAY_* frames, no gyro)",
    )
    parser.add_argument(
        "--outputs",
        action="store_true",
        help="demo: also every consumer output (ROS 2 topics, MAVLink ODOMETRY; docs/consumers.md)",
    )
    parser.add_argument(
        "--listen", metavar="ENDPOINT", help="demo: Zenoh endpoint (default tcp/127.0.0.1:7447, else a free port)"
    )


class _Signals:
    """SIGTERM/SIGINT ask to stop, SIGHUP to reload; the supervisor loop acts on them."""

    def __init__(self) -> None:
        self.wake = threading.Event()
        self.stop_reason: str | None = None
        self.reload = False
        self._previous = {s: signal.signal(s, self._handle) for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if signum == signal.SIGHUP:
            self.reload = True
        elif self.stop_reason is None:
            self.stop_reason = signal.Signals(signum).name
        self.wake.set()

    def restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def _reload(daemon: Daemon, path: Path | None) -> None:
    if path is None:
        logs.event(NOTICE, "reload", result="nothing to reload: the built-in demo has no configuration file")
        return
    from .config import load_config

    try:
        new = load_config(path)
    except ConfigError as exc:
        logs.event(logs.ERROR, "reload", result="refused, nothing changed", error=str(exc))
        return
    restart = daemon.reload(new)
    logs.event(
        NOTICE,
        "reload",
        result="applied log.level, output.every_n, output.max_rate_hz",
        needs_restart=",".join(restart) or "-",
    )


def run(args: argparse.Namespace) -> int:
    """Run the daemon until stopped; returns the exit status."""
    from . import realtime
    from .config import builtin, load_config
    from .daemon import Daemon

    logs.setup(logs.level_name("notice", args.verbose))
    path: Path | None = args.config
    if path is None and not args.demo and DEFAULT_CONFIG_PATH.is_file():
        path = DEFAULT_CONFIG_PATH
    demo: Demo | None = None
    try:
        if path is not None:
            loaded: LoadedConfig = load_config(path)
        else:
            from .demo import DEFAULT_RACE_S, Demo

            demo = Demo(
                race_s=args.race if args.race else args.duration + 5.0 if args.duration > 0 else DEFAULT_RACE_S,
                listen=args.listen,
                variant=args.demo or DEMO_VARIANTS[0],
                outputs=args.outputs,
                mode=args.demo_mode,
            )
            loaded = builtin(demo.config())
    except ConfigError as exc:
        print(f"alphanav: configuration error: {exc}", file=sys.stderr)
        return 2
    cfg = loaded.config
    logs.set_level(logs.level_name(cfg.log.level, args.verbose))
    try:
        problems = realtime.apply(cfg.realtime)
    except realtime.RealtimeError as exc:
        logs.event(logs.ERROR, "realtime", problem=str(exc))
        return 1
    for problem in problems:
        logs.event(logs.WARNING, "realtime", problem=problem, action="continuing with normal scheduling")
    fifo = cfg.realtime.sched_fifo_priority if not any("sched_fifo" in p for p in problems) else 0

    from alphanav.bridge.session import SessionConfigError, SessionError

    from .sdnotify import Notifier

    notifier = Notifier()
    daemon = Daemon(
        loaded,
        notifier=notifier,
        out_path=args.out,
        initial=demo.initial_state() if demo is not None else None,
        version=version(),
        fifo_priority=fifo,
    )
    signals = _Signals()
    try:
        daemon.start()
    except (SessionError, SessionConfigError, ValueError, OSError) as exc:
        logs.event(logs.ERROR, "start_failed", error=f"{type(exc).__name__}: {exc}")
        signals.restore()
        daemon.stop("start failed")
        notifier.close()
        return 1
    # Everything allocated so far (modules, the DBC, the dialect, Zenoh's objects) lives as long as the process:
    # freeze it, so that the collector's full passes scan only what comes later (a full pass over it all held
    # the interpreter for tens of milliseconds, stalling the processing thread).
    gc.collect()
    gc.freeze()
    screen: Screen | None = None
    if demo is not None:
        demo.start_sender()
        logs.event(NOTICE, "demo", zenoh=demo.listen, key=daemon.publisher.keys.state, watch=demo.echo_command())
        if not args.no_screen:
            from .screen import Screen

            screen = Screen()
    status = 1
    try:
        status = _supervise(daemon, demo, screen, signals, path, args.duration, cfg.pipeline.status_period_s)
    finally:
        signals.restore()
        if demo is not None:
            demo.stop()
        daemon.stop(signals.stop_reason or "end")
        notifier.close()
    if screen is not None:
        from .screen import render

        screen.show(render(daemon, demo, time.monotonic()), float("inf"))
    return status


#: Longest wait for the daemon's sources to read what the demo's sender sent, s: a guard against a hang only.
WORK_OFF_GUARD_S = 60.0


def _work_off(daemon: Daemon, demo: Demo, signals: _Signals) -> None:
    """Wait until the sources have read every frame and packet the demo sent: a sender ahead of the readers on a
    loaded machine would otherwise end the race with its last frames unread, and how many depends on scheduling
    (stopping then works off what was read: nothing is lost)."""
    sent = demo.sent()
    deadline = time.monotonic() + WORK_OFF_GUARD_S
    while signals.stop_reason is None and time.monotonic() < deadline:
        read = daemon.frames_read()
        if all(read.get(name, 0) >= n for name, n in sent.items()):
            return
        signals.wake.wait(0.02)
    logs.event(logs.WARNING, "demo_unread", sent=sent, read=daemon.frames_read())


def _supervise(
    daemon: Daemon,
    demo: Demo | None,
    screen: Screen | None,
    signals: _Signals,
    path: Path | None,
    duration_s: float,
    period_s: float,
) -> int:
    """The main thread's loop: ticks, the screen, reloads, and the reasons to stop. Returns the exit status."""
    t_end = time.monotonic() + duration_s if duration_s > 0 else float("inf")
    interval = min(period_s, 0.5) if screen is not None else period_s
    next_tick = 0.0
    while True:
        now = time.monotonic()
        if now >= next_tick:
            daemon.tick(now)
            next_tick = now + period_s
        if screen is not None:
            from .screen import render

            screen.show(render(daemon, demo, now), now)
        if signals.reload:
            signals.reload = False
            _reload(daemon, path)
        if signals.stop_reason is not None:
            return 0
        if now >= t_end:
            signals.stop_reason = "duration"
            never = daemon.never_opened()
            for name, why in never:  # a bounded run that never heard a configured source did not do its job
                logs.event(logs.ERROR, "source_never_opened", source=name, error=why)
            return 1 if never else 0
        if daemon.processing_error is not None:
            signals.stop_reason = "processing failed"
            return 1
        if demo is not None and demo.ended:
            error = demo.sender_error
            if error is None:
                _work_off(daemon, demo, signals)
            signals.stop_reason = (
                "the simulated race is over" if error is None else f"the demo's sender failed: {error}"
            )
            return 0 if error is None else 1
        signals.wake.wait(max(0.0, min(interval, t_end - now)))
        signals.wake.clear()
