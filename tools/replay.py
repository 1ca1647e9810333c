"""``alphanav replay``: the daemon's pipeline on recorded logs, deterministically.

::

    alphanav replay --can drive.log --mavlink drive.tlog --out states.jsonl
    alphanav replay --can imu=drive.log --mavlink px4=drive.tlog --config /etc/alphanav/uav1.toml --speed real
    alphanav replay --can run.blf --speed 5 --publish

The samples of the logs go through the same code as a live run (:mod:`tools.daemon.pipeline`: the merger with
its reorder window, the estimator, the same counters), in the order they were received: the sources' samples
are merged by their recorded receive time, which is also the host time the merger's hold uses. No wall-clock
value enters the states, so the same logs give the same ``--out`` file byte for byte, at any ``--speed``.

Sources: with ``--config``, each configured source reads the log given for it (``--can NAME=FILE``,
``--mavlink NAME=FILE``; without ``NAME=`` the only source of that kind); every configured source needs one.
Without ``--config``, the demo's estimator settings (AAINS, the simulator's industrial sensors, levelling at the
start) with the shipped maps: ``--can`` and ``--mavlink`` together read the IMU from CAN and GPS_RAW_INT fixes
from MAVLink; ``--can`` alone reads IMU and GPS from alphanav.dbc's frames; ``--mavlink`` alone reads
HIGHRES_IMU, ANGULAR_ACCELERATION and GPS_RAW_INT; all on the sensors' clock, as ``alphanav sim`` writes them.

``--speed``: ``max`` (default, as fast as it goes), ``real`` (the recorded pace) or a factor (``5``: five times
the recorded pace). ``--publish`` also publishes the states over Zenoh (the configuration's session and output;
without ``--config`` a peer on ``tcp/127.0.0.1:7447``, or a free port, vehicle ``replay``); at ``max`` speed the
publisher's queue may overflow (counted drops): use a finite speed or ``output.max_rate_hz`` when subscribers
must see every state. The summary at the end gives samples and rejections by reason per source, the
estimator's refusals and updates fused and rejected, states per health flag, the wall time and the speed
against real time; ``--json`` gives it as one JSON object.

``--batch`` decodes and assembles CAN logs by blocks of frames as arrays wherever every check of the per-frame
path passes (a candump ``.log`` also parsed by blocks of lines), and frame by frame around damage, reordering,
gaps and clock steps; a tlog is read by runs of records, the messages the configuration ignores counted in bulk:
the same states, byte for byte, and the same counts, in less time (docs/replay-batch.md).

A line or part of a log that is no record (a bad candump or ASC line, a damaged BLF container, garbage in a
tlog) is counted (``bad_line``, ``damaged_log``, ``resyncs``) with the position of the first few, and the replay
goes on after it; frames the signal map filters, and tlog record time stamps that jump (``record_time_jump``,
frames kept) are shown too. Exit status: 0 when every record of every log was read and states were produced;
3 when a log was damaged or truncated but states were produced from the rest; 2 when nothing usable came out
(a log from which no frame could be read, named on stderr with why, or no state at all) and for usage or
configuration errors.
"""

from __future__ import annotations

import argparse
import dataclasses
import heapq
import json
import math
import socket
import sys
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

# Only what the arguments need at the top: the functions import the pipeline, so that --help answers at once.
from .daemon import logs
from .daemon.errors import ConfigError
from .replay_checks import EXIT_UNUSABLE, LogCheck, as_json, check_log, exit_code, no_state_lines, source_lines

if TYPE_CHECKING:
    from alphanav.estimator.navigator import Estimator
    from alphanav.estimator.samples import Sample
    from alphanav.estimator.state import NavState

    from .daemon.config import DaemonConfig, LoadedConfig, SourceInfo
    from .daemon.pipeline import Pipeline
    from .daemon.sources import Source

#: Vehicle name of ``--publish`` without a configuration.
REPLAY_VEHICLE = "replay"


class ReplayError(RuntimeError):
    """The replay could not start: a log that cannot be read, or logs that do not match the configuration."""


def default_config(*, can: bool, mavlink: bool) -> DaemonConfig:
    """The configuration of a replay without ``--config`` (see the module docstring)."""
    from alphanav.bridge.publisher import PublisherConfig
    from alphanav.bridge.session import SessionConfig
    from alphanav.drivers.can.config import ALPHANAV_SIGNALS, CanConfig
    from alphanav.drivers.mavlink.config import GpsConfig, MavlinkConfig, TimeConfig

    from .daemon.config import DaemonConfig, PipelineConfig
    from .daemon.demo import demo_errors, estimator_config, imu_signals

    errors = demo_errors()
    cans = (CanConfig(source="can", signals=imu_signals() if mavlink else ALPHANAV_SIGNALS),) if can else ()
    mavs: tuple[MavlinkConfig, ...] = ()
    if mavlink:
        gps = (GpsConfig(message="GPS_RAW_INT"),)
        only_gps = {"imus": (), "angular_accels": ()} if can else {}
        mavs = (MavlinkConfig(name="mavlink", gps=gps, time=TimeConfig(offset_s=0.0), **only_gps),)  # type: ignore[arg-type]
    return DaemonConfig(
        can=cans,
        mavlink=mavs,
        estimator=estimator_config(errors, aligned=False),
        zenoh=SessionConfig(mode="peer", connect=(), multicast_scouting=False),
        output=PublisherConfig(vehicle=REPLAY_VEHICLE),
        pipeline=PipelineConfig(sensor_clocks_shared=True),
    )


def _assign(infos: list[SourceInfo], kind: str, files: Sequence[str]) -> dict[str, Path]:
    """``[NAME=]FILE`` arguments onto the configured sources of one type."""
    mine = [i for i in infos if i.type == kind]
    out: dict[str, Path] = {}
    for arg in files:
        name, sep, path = arg.partition("=")
        if not sep:
            if len(mine) != 1:
                names = ", ".join(i.name for i in mine) or "none"
                raise ReplayError(f"--{kind} {arg}: say which {kind} source reads it, NAME={arg} (configured: {names})")
            name, path = mine[0].name, arg
        elif name not in {i.name for i in mine}:
            raise ReplayError(f"--{kind} {arg}: no {kind} source {name!r} in the configuration")
        if name in out:
            raise ReplayError(f"--{kind}: two logs for the source {name!r}")
        out[name] = Path(path)
    return out


@dataclass
class ReplayResult:
    """What a replay did (the summary is made from it)."""

    sources: list[Source]
    pipeline: Pipeline
    wall_s: float
    log_span_s: float
    states_by_health: Counter[int]
    out_lines: int
    published: dict[str, Any] | None
    checks: list[LogCheck] = dataclasses.field(default_factory=list)
    configured: bool = True

    @property
    def exit_code(self) -> int:
        """0: every record read; 3: a log damaged, states produced; 2: nothing usable (:mod:`tools.replay_checks`)."""
        return exit_code(self.checks, self.pipeline.states)

    @property
    def speed(self) -> float:
        """Log time per wall time."""
        return self.log_span_s / self.wall_s if self.wall_s > 0 else float("inf")


def _samples(index: int, src: Source) -> Iterator[tuple[float, int, Sample]]:
    while True:
        batch = src.poll(0.0)
        if batch:
            for s in batch:
                yield (s.time_receive, index, s)
        elif src.ended:
            return


def arrivals(srcs: Sequence[Source]) -> Iterator[tuple[float, int, Sample]]:
    """``(receive time, source index, sample)`` of replayed sources in the order they were received."""
    streams = [_samples(k, s) for k, s in enumerate(srcs)]
    return heapq.merge(*streams) if len(streams) > 1 else streams[0]


def arrival_runs(srcs: Sequence[Source]) -> Iterator[tuple[int, list[Sample]]]:
    """``(source index, samples)``: runs of one source's samples, in the order of :func:`arrivals` (merged by
    receive time, a tie to the lower index), taken from each poll's list by comparing receive times only.

    As :func:`arrivals`, it takes a source's next sample while it is not later than the other sources' next ones,
    so a source whose samples are not in receive-time order is merged the same way.
    """
    n = len(srcs)
    batches: list[list[Sample]] = [[] for _ in range(n)]
    times: list[list[float]] = [[] for _ in range(n)]
    pos = [0] * n

    def refill(i: int) -> bool:
        while True:
            batch = srcs[i].poll(0.0)
            if batch:
                batches[i], times[i], pos[i] = batch, [s.time_receive for s in batch], 0
                return True
            if srcs[i].ended:
                return False

    active = [i for i in range(n) if refill(i)]
    while len(active) > 1:
        i = min(active, key=lambda k: (times[k][pos[k]], k))
        bound, j = min((times[k][pos[k]], k) for k in active if k != i)
        ts, p = times[i], pos[i]
        q, end = p, len(ts)
        if i < j:  # a tie goes to the lower index
            while q < end and ts[q] <= bound:
                q += 1
        else:
            while q < end and ts[q] < bound:
                q += 1
        yield i, batches[i][p:q] if p or q < end else batches[i]
        pos[i] = q
        if q == end and not refill(i):
            active.remove(i)
    for i in active:  # the last source: the rest of its batches as they come
        yield i, batches[i][pos[i] :]
        while refill(i):
            yield i, batches[i]


def _log_span(path: Path) -> float | None:
    """First to last time stamp of a candump ``.log`` (read from both ends), else None."""
    if path.suffix.lower() != ".log":
        return None
    try:
        with path.open("rb") as f:
            first = f.readline()
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - 512))
            last = f.read().splitlines()[-1]
        return float(last.split(b")")[0][1:]) - float(first.split(b")")[0][1:])
    except (OSError, ValueError, IndexError):
        return None


def replay(
    loaded: LoadedConfig,
    files: dict[str, Path],
    *,
    speed: float | None = None,
    out: Path | None = None,
    publish: bool = False,
    progress: bool | None = None,
    batch: bool = False,
) -> ReplayResult:
    """Replay ``files`` (source name -> log) through the pipeline of ``loaded``.

    Parameters
    ----------
    speed : float or None
        Pace relative to the recorded one (1.0: real time); None: as fast as possible.
    progress : bool or None
        A tqdm progress bar on stderr (None: only on a terminal).
    batch : bool
        Read CAN logs by blocks (:mod:`drivers.can.batch`) and tlogs by runs of records
        (:mod:`drivers.mavlink.tlog_batch`): the same states and counts, faster.

    Raises
    ------
    ReplayError
    """
    from alphanav.drivers.base import DriverError
    from alphanav.estimator.navigator import Estimator

    from .daemon.config import sources
    from .daemon.output import StatesFile
    from .daemon.pipeline import Pipeline
    from .daemon.sources import open_replay

    cfg = loaded.config
    infos = sources(cfg)
    missing = [i.name for i in infos if i.name not in files]
    if missing:
        raise ReplayError(f"no log for the source(s) {', '.join(missing)}: give --can/--mavlink NAME=FILE")
    try:
        srcs = [open_replay(info, files[info.name], batch=batch) for info in infos]
    except DriverError as exc:
        raise ReplayError(str(exc)) from exc
    states_out = StatesFile(out) if out is not None else None
    publisher = session = None
    if publish:
        from alphanav.bridge.publisher import NavPublisher
        from alphanav.bridge.session import open_session

        from .daemon.consumers import clock_for

        session = open_session(cfg.zenoh)
        publisher = NavPublisher(session, cfg.output, clock=clock_for(infos, replay=True))
    by_health: Counter[int] = Counter()

    def emit(state: NavState, t_recv: float) -> None:
        by_health[state.health] += 1
        if states_out is not None:
            states_out.write(state)
        if publisher is not None:
            publisher.publish(state)  # no receive time: the log's clock is not this host's

    pipe = Pipeline.for_config(cfg, Estimator(cfg.estimator), emit)
    spans = [s for s in (_log_span(files[i.name]) for i in infos) if s is not None]
    from tqdm import tqdm

    bar = tqdm(
        total=round(max(spans), 1) if spans else None,
        unit="s",
        desc="replay",
        disable=None if progress is None else not progress,
        file=sys.stderr,
        bar_format="{l_bar}{bar}| {n:.1f}/{total_fmt} s of log [{elapsed}<{remaining}, {rate_fmt}]",
    )
    t0_wall = time.monotonic()
    first = last = None
    shown = 0.0
    feed, expire, merger = pipe.feed_one, pipe.expire, pipe.merger
    try:
        if batch and speed is None:  # by runs of one source's samples: the same steps, fewer calls per sample
            for index, run in arrival_runs(srcs):
                if not run:
                    continue
                if first is None:
                    first = run[0].time_receive
                last = run[-1].time_receive
                pipe.feed_replay(index, run)
                if last - first - shown >= 0.5:
                    bar.update(round(last - first - shown, 1))
                    shown = round(last - first, 1)
        else:
            for t_rx, index, sample in arrivals(srcs):
                if first is None:
                    first = t_rx
                last = t_rx
                if speed is not None:
                    delay = t0_wall + (t_rx - first) / speed - time.monotonic()
                    if delay > 0.001:
                        time.sleep(delay)
                feed(index, sample, t_rx)
                if merger.held:  # what the live loop does after each batch, at the recorded time
                    expire(t_rx)
                if t_rx - first - shown >= 0.5:
                    bar.update(round(t_rx - first - shown, 1))
                    shown = round(t_rx - first, 1)
        pipe.flush()
    finally:
        bar.close()
        wall = time.monotonic() - t0_wall
        for s in srcs:
            s.close()
        published = None
        if publisher is not None:
            publisher.close()
            stats = publisher.stats()
            published = {"published": stats.published, "dropped": {k: v for k, v in stats.dropped.items() if v}}
        if session is not None:
            session.close()
        if states_out is not None:
            states_out.close()
    span = (last - first) if first is not None and last is not None else 0.0
    checks = [check_log(i.name, i.type, files[i.name], s.health()) for i, s in zip(infos, srcs, strict=True)]
    return ReplayResult(
        checks=checks,
        sources=srcs,
        pipeline=pipe,
        wall_s=wall,
        log_span_s=span,
        states_by_health=by_health,
        out_lines=states_out.written if states_out is not None else 0,
        published=published,
    )


def _kinds_text(per_kind: list[int]) -> str:
    from .daemon.pipeline import KIND_NAMES

    return ", ".join(f"{k} {n}" for k, n in zip(KIND_NAMES, per_kind, strict=True) if n) or "none"


def summary(result: ReplayResult, *, out: Path | None) -> list[str]:
    """The lines of the final summary."""
    from alphanav.estimator.health import health_names

    pipe = result.pipeline
    lines = [
        f"replay: {result.log_span_s:.2f} s of log in {result.wall_s:.2f} s wall time: {result.speed:.1f}x real time"
    ]
    for k, src in enumerate(result.sources):
        c = src.counters()
        rejected = {key[9:]: n for key, n in c.items() if key.startswith("rejected.")}
        ignored = {key[8:]: n for key, n in c.items() if key.startswith("ignored.")}
        lines.append(f"  {src.name} ({src.info.type}, {c['frames']} frames): samples {_kinds_text(pipe.samples[k])}")
        lines.append("    rejected: " + (", ".join(f"{r} {n}" for r, n in sorted(rejected.items())) or "none"))
        if ignored:
            lines.append("    ignored: " + ", ".join(f"{r} {n}" for r, n in sorted(ignored.items())))
        if pipe.merger.late[k]:
            lines.append(f"    late (older than the merged stream, passed on at once): {pipe.merger.late[k]}")
        if k < len(result.checks):
            lines.extend(source_lines(result.checks[k]))
    est = pipe.estimator
    c = est.counters
    lines.append(f"  estimator ({est.mode.value}): {pipe.states} states, {c.get('epochs', 0)} epochs")
    updates = sorted({k.split(".")[1] for k in c if k.startswith("updates.")})
    for kind in updates:
        lines.append(
            f"    updates {kind}: {c.get(f'updates.{kind}.accepted', 0)} fused, "
            f"{c.get(f'updates.{kind}.rejected', 0)} rejected"
        )
    refused = {k[8:]: n for k, n in c.items() if k.startswith("refused.")}
    lines.append("    refused: " + (", ".join(f"{r} {n}" for r, n in sorted(refused.items())) or "none"))
    resets = {k: c[k] for k in ("gps_resets", "gyro_resets", "covariance_repairs", "held_inputs") if c.get(k)}
    if resets:
        lines.append("    " + ", ".join(f"{k} {n}" for k, n in resets.items()))
    flags: Counter[str] = Counter()
    for bits, n in result.states_by_health.items():
        for name in health_names(bits):
            flags[name] += n
    lines.append("    states with health flags: " + (", ".join(f"{k} {n}" for k, n in flags.most_common()) or "none"))
    lines += [f"    likely cause: {text}" for text in _likely_causes(est)]
    if pipe.states == 0:
        lines.extend(no_state_lines(result.checks, configured=result.configured))
    if out is not None:
        lines.append(f"  out: {out} ({result.out_lines} states)")
    if result.published is not None:
        lines.append(f"  published: {result.published['published']}, dropped: {result.published['dropped'] or 'none'}")
    return lines


def _likely_causes(est: Estimator) -> list[str]:
    """What the counters say went wrong, in words (docs/estimator-hardware.md)."""
    c = est.counters
    out = []
    fused, rejected = c.get("updates.gps_velocity.accepted", 0), c.get("updates.gps_velocity.rejected", 0)
    if rejected and rejected >= 0.2 * (fused + rejected):
        out.append(
            f"GPS velocity rejected in {rejected / (fused + rejected):.0%} of its updates: the attitude (level or "
            "heading), not the velocity, is the likely cause; a start in motion needs recovery.* (on by default) or "
            "wider init.level_std_deg / init.heading_std_deg"
        )
    if c.get("gyro_bias_unmodelled"):
        b = est.unmodelled_gyro_bias_b
        size = "" if b is None else f" of about {max(abs(x) for x in b) * 180.0 / math.pi * 3600.0:.0f} deg/h"
        out.append(
            f"a gyro bias{size} that the 18-state AAINS cannot hold: set estimator.gyro_bias_states = true (21 states)"
        )
    return out


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``alphanav replay``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("\n\n", 1)[1] if __doc__ else None
    parser.add_argument("--can", action="append", default=[], metavar="[NAME=]LOG", help=".log, .asc or .blf CAN log")
    parser.add_argument("--mavlink", action="append", default=[], metavar="[NAME=]TLOG", help="MAVLink .tlog")
    parser.add_argument("--config", "-c", type=Path, help="a daemon configuration (default: the demo's settings)")
    parser.add_argument("--speed", default="max", help="max (default), real, or a factor of the recorded pace")
    parser.add_argument("--out", type=Path, help="write every state to this JSON-lines file")
    parser.add_argument("--publish", action="store_true", help="also publish the states over Zenoh")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="the summary as one JSON object on stdout")
    parser.add_argument(
        "--batch",
        action="store_true",
        help="decode CAN logs by blocks, tlogs by runs of records (same states, faster; docs/replay-batch.md)",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log lines")


def _speed(text: str) -> float | None:
    if text == "max":
        return None
    if text == "real":
        return 1.0
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0.0:
        raise ReplayError(f"--speed {text!r}: expected max, real or a factor > 0")
    return value


def run(args: argparse.Namespace) -> int:
    """Replay and print the summary; the exit code of :mod:`tools.replay_checks` (0, 3 damaged, 2 unusable)."""
    from .daemon.config import builtin, load_config, sources

    logs.setup(logs.level_name("notice", args.verbose))
    if not args.can and not args.mavlink:
        print("alphanav replay: give at least one log: --can LOG and/or --mavlink TLOG", file=sys.stderr)
        return 2
    try:
        speed = _speed(args.speed)
        if args.config is not None:
            loaded = load_config(args.config)
        else:
            if any("=" in a for a in args.can + args.mavlink):
                raise ReplayError("NAME=FILE needs a --config that names the sources")
            cfg = default_config(can=bool(args.can), mavlink=bool(args.mavlink))
            if len(args.can) > 1 or len(args.mavlink) > 1:
                raise ReplayError("without --config, one --can and one --mavlink log at most")
            if args.publish:
                from .daemon.demo import DEFAULT_PORT, free_port

                listen = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM, DEFAULT_PORT)}"
                cfg = dataclasses.replace(cfg, zenoh=dataclasses.replace(cfg.zenoh, listen=(listen,)))
                print(f"replay: publishing on {listen} as vehicle {REPLAY_VEHICLE}", file=sys.stderr)
            loaded = builtin(cfg)
        infos = sources(loaded.config)
        files = {**_assign(infos, "can", args.can), **_assign(infos, "mavlink", args.mavlink)}
        result = replay(
            loaded,
            files,
            speed=speed,
            out=args.out,
            publish=args.publish,
            progress=False if args.no_progress else None,
            batch=args.batch,
        )
    except (ConfigError, ReplayError) as exc:
        print(f"alphanav replay: {exc}", file=sys.stderr)
        return EXIT_UNUSABLE
    result.configured = args.config is not None
    if args.json:
        print(json.dumps(summary_json(result, out=args.out), sort_keys=True))
    else:
        print("\n".join(summary(result, out=args.out)))
    for check in result.checks:
        if check.empty:
            print(f"alphanav replay: {check.why_empty()}", file=sys.stderr)
    return result.exit_code


def summary_json(result: ReplayResult, *, out: Path | None) -> dict[str, Any]:
    """The summary as data: per source its counters and log checks, the estimator's counters, the exit code."""
    from alphanav.estimator.health import health_names

    from .daemon.pipeline import KIND_NAMES

    pipe = result.pipeline
    flags: Counter[str] = Counter()
    for bits, n in result.states_by_health.items():
        for name in health_names(bits):
            flags[name] += n
    return {
        "log_span_s": result.log_span_s,
        "wall_s": result.wall_s,
        "sources": {
            src.name: {
                "type": src.info.type,
                "counters": src.counters(),
                "samples": dict(zip(KIND_NAMES, pipe.samples[k], strict=True)),
                "log": as_json(result.checks[k]) if k < len(result.checks) else None,
            }
            for k, src in enumerate(result.sources)
        },
        "estimator": {
            "mode": pipe.estimator.mode.value,
            "states": pipe.states,
            "counters": dict(pipe.estimator.counters),
        },
        "states_by_health_flag": dict(flags),
        "out": None if out is None else {"path": str(out), "states": result.out_lines},
        "published": result.published,
        "exit_code": result.exit_code,
    }
