"""The live daemon: reader threads, one processing thread, the publisher, and the supervisor's bookkeeping.

Threads, with several sources::

    reader <source> (one per source)  poll(poll_timeout_s) -> bounded hand-off -+
                                                                               v
    processing                        merge -> estimator -> publish / --out; WATCHDOG=1; READY=1 at the first
    publisher (bridge)                serialize -> Zenoh put
    main (supervisor)                 signals, status snapshot every status_period_s, STATUS=, timeouts, logs

With one source (the usual HIL link, one CAN bus) there is nothing to merge across threads, and the hand-off
cost more than the epoch's work (docs/benchmarks.md, "Issue 18: the daemon's threads"), so its reader runs the
processing itself (:meth:`Daemon._read_and_process`): poll -> merge -> estimator -> publish on one thread,
no processing thread, no queue. Each poll's batch goes in as the queue would have delivered it, so the states
are the same.

Readers hand batches to one queue; each source may have at most ``pipeline.queue_depth`` samples in it, beyond
which a batch is dropped and counted (``queue_dropped``): a processing thread that cannot keep up loses the
newest data, visibly, instead of growing without bound (with one source, inline, the bound is the socket's
receive buffer, and what overflows it the kernel's counted drop, ``kernel_overflow``). Each batch carries the
source's input lost so far (frames the kernel dropped, ``kernel_overflow``, plus the queue's drops; a loss with
no batch goes as an empty one), so that the processing thread marks the loss in the pipeline (health bit
``input_dropped``) exactly between the samples before and after it; inline, the reader marks it the same way
between its polls. The watchdog ping comes from the processing loop itself, so a stuck estimator is caught by
systemd; the loop wakes at least every ``poll_timeout_s``.

Stopping (:meth:`Daemon.stop`) loses nothing already received: the readers stop and the sources close (pending
CAN epochs become counted rejections), the processing thread works off the queue and flushes the merger (inline:
the supervisor flushes it once the reader has ended), and
the publisher publishes what it has queued before its Zenoh entities are undeclared and the session closed.
"""

from __future__ import annotations

import dataclasses
import math
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgspec

from alphanav.bridge.schema import DaemonStatus
from alphanav.drivers.base import LinkState, SourceHealth
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.health import Health
from alphanav.estimator.kernel import KernelStatus
from alphanav.estimator.kernel import unsupported as kernel_unsupported
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.samples import Sample
from alphanav.estimator.state import NavState

from . import logs, realtime
from .config import DaemonConfig, LoadedConfig, SourceInfo, sources
from .logs import NOTICE, WARNING
from .output import StatesFile
from .pipeline import Pipeline
from .sdnotify import Notifier
from .sources import Source, open_live
from .status import RateMeter, latency_counters, pipeline_counts, status_line

_GYRO_BIAS_UNMODELLED = Health.GYRO_BIAS_UNMODELLED.value
_ATTITUDE_RESET = Health.ATTITUDE_RESET.value
#: health bits logged as a warning when they rise (docs/estimator-hardware.md)
_WARN_BITS = _GYRO_BIAS_UNMODELLED | _ATTITUDE_RESET

#: While a source stays down (a bus that does not exist, a link that cannot open), the ``source_down`` warning is
#: repeated at most this often, s (the first failure is warned at once): seen, without flooding the log.
DOWN_WARNING_PERIOD_S = 30.0
_DOWN_STATES = frozenset({LinkState.DOWN.value})


_STOP = object()


@dataclasses.dataclass
class _Reader:
    """A source, its thread and its queue accounting (each counter written by one thread only)."""

    index: int
    source: Source
    thread: threading.Thread | None = None
    enqueued: int = 0  # reader thread
    lost_sent: int = 0  # reader thread: input lost (kernel drops + queue drops) as last handed to processing
    lost_seen: int = 0  # processing thread: the same, as last noted in the pipeline
    dequeued: int = 0  # processing thread
    dropped: int = 0  # reader thread
    high_water: int = 0  # reader thread
    errors: int = 0  # reader thread: unexpected exceptions out of poll (bugs), logged and counted
    timed_out: bool = False  # supervisor
    timeouts: int = 0  # supervisor
    last_state: str = ""  # supervisor
    ever_opened: bool = False  # supervisor: the bus or link was open at least once
    down_warned_at: float | None = None  # supervisor: the latest source_down warning
    failures_warned: int = 0  # supervisor: the failures counted up to that warning
    conflict_warned_at: float | None = None  # supervisor: the latest conflicting_stream warning
    overflow_warned_at: float | None = None  # supervisor: the latest kernel_overflow warning
    overflow_warned: int = 0  # supervisor: the kernel's drops counted up to that warning
    node_events: dict[str, int] = dataclasses.field(
        default_factory=dict
    )  # supervisor: DroneCAN node events logged so far
    overflow_ticked: int = 0  # supervisor: the kernel's drops counted at the previous tick
    overflow_seen_at: float | None = None  # supervisor: the tick at which they last rose

    @property
    def depth(self) -> int:
        return self.enqueued - self.dequeued


#: The DroneCAN decoder's node event counts (``SourceHealth.counts``) the supervisor logs as they rise.
NODE_EVENTS = ("node_silent", "node_conflict", "node_restart")


def kernel_fell_back(ks: KernelStatus, config: EstimatorConfig) -> bool:
    """The estimator runs numpy without being asked to (a warning): not when ``kernel = "numpy"`` (or
    ``ALPHANAV_KERNEL``) says so, nor when the configuration chose a model the kernel does not implement (the 21
    states of ``gyro_bias_states``: the started event names the path and its reason)."""
    return ks.backend != "c" and not ks.reason.endswith("= numpy") and not kernel_unsupported(config)


class Daemon:
    """``alphanav run`` without its command line: start, supervise, reload, stop.

    Parameters
    ----------
    loaded : LoadedConfig
    notifier : Notifier
        systemd notifications (a no-op outside systemd).
    out_path : Path, optional
        Also write every state to this JSON-lines file (:mod:`tools.daemon.output`).
    initial : InitialState, optional
        Start the estimator from this state instead of aligning (the demo knows its truth).
    version : str
    fifo_priority : int
        SCHED_FIFO priority of the reader and processing threads (0: normal), already probed.
    open_source : callable(SourceInfo) -> Source
        Opens a configured source at :meth:`start` (:func:`~tools.daemon.sources.open_live`); fault injection
        passes one that builds the driver around a bus it can take down (:mod:`tools.bench.link_faults`).
    """

    def __init__(
        self,
        loaded: LoadedConfig,
        *,
        notifier: Notifier,
        out_path: Path | None = None,
        initial: InitialState | None = None,
        version: str = "",
        fifo_priority: int = 0,
        open_source: Callable[[SourceInfo], Source] = open_live,
    ) -> None:
        self.loaded = loaded
        self.config: DaemonConfig = loaded.config
        self.notifier = notifier
        self.version = version
        self._fifo = fifo_priority
        self._out_path = out_path
        self._open_source = open_source
        self.infos = sources(self.config)
        self.estimator = Estimator(self.config.estimator, initial=initial)
        self.pipeline = Pipeline.for_config(self.config, self.estimator, self._emit)
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        #: One source: its reader thread runs the pipeline (no queue, no processing thread).
        self.inline = len(self.infos) == 1
        self._readers: list[_Reader] = []
        self._stopping = threading.Event()
        self._processor: threading.Thread | None = None
        self._session: Any = None
        self.publisher: Any = None
        self.outputs: Any = None  # tools.daemon.consumers.Outputs, from start()
        self.out: StatesFile | None = None
        self._ready = False
        self._warned_health = 0  # the warning health bits already logged while they stay set
        self._t_start = time.monotonic()
        self._rates = RateMeter()
        self._pub_rate = RateMeter()
        self._kernel_text = self.estimator.kernel_status.text()
        self._status = DaemonStatus(version=version, config_digest=loaded.digest)
        self.status_text = "starting"
        self._next_summary = 0.0
        self.thread_problems: list[str] = []
        self.processing_error: BaseException | None = None

    # ------------------------------------------------------------------------------------------------- start

    def start(self) -> None:
        """Open the output, the sources and Zenoh, and start the threads.

        Raises
        ------
        bridge.session.SessionError, bridge.session.SessionConfigError
            Zenoh could not be opened (a port in use, no router for a client).
        ValueError
            A source's configuration that only shows when it is opened.
        """
        if self._out_path is not None:
            self.out = StatesFile(self._out_path)
        for i, info in enumerate(self.infos):
            self._readers.append(_Reader(i, self._open_source(info)))
        self.tick(time.monotonic())  # a whole status snapshot before the status queryable can be asked
        from .consumers import Outputs, clock_for

        if self.config.pipeline.publish:
            from alphanav.bridge.publisher import NavPublisher
            from alphanav.bridge.session import open_session

            self._session = open_session(self.config.zenoh)
            self.publisher = NavPublisher(
                self._session,
                self.config.output,
                status_provider=self.status,
                clock=clock_for(self.infos),
                outputs_provider=self._output_counters,
            )
        # each output its own clock reference: the sensor base's window is per publishing thread
        self.outputs = Outputs(self.config, self._session, clock_for(self.infos))
        ks = self.estimator.kernel_status
        if kernel_fell_back(ks, self.estimator.config):
            logs.event(logs.WARNING, "estimator_kernel_fallback", reason=ks.reason)
        if self.inline:  # one source: its reader runs the pipeline itself (module docstring)
            r = self._readers[0]
            r.thread = threading.Thread(
                target=self._read_and_process, args=(r,), name=f"alphanav-read-{r.source.name}", daemon=True
            )
            r.thread.start()
        else:
            self._processor = threading.Thread(target=self._process_safely, name="alphanav-process", daemon=True)
            self._processor.start()
            for r in self._readers:
                r.thread = threading.Thread(
                    target=self._read, args=(r,), name=f"alphanav-read-{r.source.name}", daemon=True
                )
                r.thread.start()
        logs.event(
            NOTICE,
            "started",
            config=str(self.loaded.path) if self.loaded.path else "built-in demo",
            digest=self.loaded.digest,
            mode=self.config.estimator.mode.value,
            kernel=self._kernel_text,
            sources=",".join(f"{i.name}:{i.type}" for i in self.infos),
            publish=self.config.pipeline.publish,
            keys=self.publisher.keys.state if self.publisher is not None else "-",
            out=str(self._out_path) if self._out_path else "-",
        )

    # ----------------------------------------------------------------------------------------------- readers

    def _enter_fifo(self) -> None:
        problem = realtime.enter_fifo(self._fifo)
        if problem:
            self.thread_problems.append(problem)

    @staticmethod
    def _poll(r: _Reader, timeout: float) -> list[Sample] | None:
        """One poll of the reader's source; None after a driver bug (logged with its traceback and counted: the
        source goes on after ``timeout``)."""
        try:
            return r.source.poll(timeout)
        except Exception:
            r.errors += 1
            logs.log.exception("source %s: poll failed (a bug; the source goes on)", r.source.name)
            time.sleep(timeout)
            return None

    def _read(self, r: _Reader) -> None:
        self._enter_fifo()
        src, put = r.source, self._queue.put
        timeout = self.config.pipeline.poll_timeout_s
        limit = self.config.pipeline.queue_depth
        while not self._stopping.is_set():
            samples = self._poll(r, timeout)
            if samples is None:
                continue
            n = len(samples)
            depth = r.enqueued - r.dequeued
            if n and depth + n > limit:
                if not r.dropped:
                    logs.event(logs.WARNING, "queue_full", source=src.name, depth=depth, dropped=n)
                r.dropped += n
                samples, n = [], 0
            lost = src.kernel_dropped() + r.dropped
            if not n and lost == r.lost_sent:
                continue
            r.lost_sent = lost
            if n:
                r.enqueued += n
                r.high_water = max(r.high_water, depth + n)
            put((r.index, samples, lost))

    def _read_and_process(self, r: _Reader) -> None:
        """The only source's thread: poll, then the pipeline on the same thread, with no queue between them.

        A thread hand-off per epoch (the reader waking the processing thread, which then waits for the GIL) cost
        more than the epoch's work (docs/benchmarks.md, "Issue 18: the daemon's threads"); with one source there
        is nothing to merge across threads, so the batch goes straight in. What the queue's bound did, the
        socket's receive buffer does: a thread that falls behind leaves datagrams or frames there, and what
        overflows it is the kernel's counted drop (``kernel_overflow``), flagged in the states after it
        (``INPUT_DROPPED``) exactly as the queued path flags a queue drop. The batches are the polls, as queued, so
        the states are the same.
        """
        try:
            self._enter_fifo()
            src, pipe, out, notifier = r.source, self.pipeline, self.out, self.notifier
            timeout = self.config.pipeline.poll_timeout_s
            clock = time.monotonic
            while not self._stopping.is_set():
                samples = self._poll(r, timeout)
                if samples is None:
                    continue
                lost = src.kernel_dropped()
                if lost != r.lost_seen:  # input lost before these samples: flagged from them on
                    r.lost_sent = r.lost_seen = lost
                    pipe.note_input_dropped(r.index, clock())
                if samples:
                    n = len(samples)
                    r.enqueued += n
                    r.dequeued += n
                    pipe.feed(r.index, samples, clock())
                now = clock()
                pipe.expire(now)
                if out is not None:
                    out.flush()
                notifier.watchdog(now)
        except BaseException as exc:  # the loop died: report it; the supervisor stops the daemon
            self.processing_error = exc
            logs.log.exception("the processing loop failed")

    def _finish_inline(self) -> None:
        """The reader that ran the pipeline has ended: what the merger holds goes out now, as the processing
        thread's end does it on the queued path."""
        self.pipeline.flush()
        if self.out is not None:
            self.out.flush()

    # ----------------------------------------------------------------------------------------- processing

    def _process_safely(self) -> None:
        try:
            self._process()
        except BaseException as exc:  # the loop died: report it; the supervisor stops the daemon
            self.processing_error = exc
            logs.log.exception("the processing loop failed")

    def _process(self) -> None:
        self._enter_fifo()
        get, get_nowait = self._queue.get, self._queue.get_nowait
        pipe, readers = self.pipeline, self._readers
        tick = self.config.pipeline.poll_timeout_s
        notifier, out = self.notifier, self.out
        clock = time.monotonic
        running = True
        while running:
            try:
                item = get(timeout=tick)
            except queue.Empty:
                item = None
            for taken in range(256):  # take what is queued, a bounded amount, then do the periodic work
                if item is None:
                    break
                if item is _STOP:
                    running = False
                    break
                index, samples, lost = item
                r = readers[index]
                if lost != r.lost_seen:  # input lost before these samples: flagged from them on
                    r.lost_seen = lost
                    pipe.note_input_dropped(index, clock())
                r.dequeued += len(samples)
                pipe.feed(index, samples, clock())
                if taken == 255:  # not one more get: an item taken here would be lost to the next get()
                    break
                try:
                    item = get_nowait()
                except queue.Empty:
                    item = None
            now = clock()
            pipe.expire(now)
            if out is not None:
                out.flush()
            notifier.watchdog(now)
        pipe.flush()
        if out is not None:
            out.flush()

    def _emit(self, state: NavState, t_recv: float) -> None:
        pipe = self.pipeline
        if self.publisher is not None:
            self.publisher.publish(state, t_recv)
        if self.outputs is not None:
            self.outputs.publish(state, t_recv)
        if self.out is not None:
            self.out.write(state)
        pipe.note_latency(time.monotonic() - t_recv)
        warn = state.health & _WARN_BITS
        if warn & ~self._warned_health:
            self._warn_health(state, warn & ~self._warned_health)
        self._warned_health = warn
        if not self._ready:
            self._ready = True
            self.notifier.ready(f"first state published: {state.mode.value}, time {state.time:.3f} s")
            logs.event(NOTICE, "ready", time=state.time, seq=state.seq, health=",".join(state.health_names()) or "ok")

    def _warn_health(self, state: NavState, bits: int) -> None:
        """A warning when an estimator health bit that needs the operator's attention rises."""
        est = self.pipeline.estimator
        if bits & _GYRO_BIAS_UNMODELLED:
            b = est.unmodelled_gyro_bias_b
            size = max(abs(x) for x in b) * 180.0 / math.pi * 3600.0 if b is not None else float("nan")
            logs.event(
                WARNING,
                "gyro_bias_unmodelled",
                time=state.time,
                bias_dph=round(size),
                advice="the 18-state AAINS assumes a bias-free gyro: set estimator.gyro_bias_states = true",
            )
        if bits & _ATTITUDE_RESET:
            c = est.counters
            logs.event(
                WARNING,
                "attitude_reset",
                time=state.time,
                count=c.get("realigns.attitude", 0),
                reason="GPS velocity rejected persistently: attitude taken from the in-motion yaw filters",
            )

    def _output_counters(self) -> dict[str, dict[str, int]]:
        return self.outputs.counters() if self.outputs is not None else {}

    # ----------------------------------------------------------------------------------------- supervising

    @property
    def ready(self) -> bool:
        return self._ready

    def status(self) -> DaemonStatus:
        """The status provider of the publisher (called on a Zenoh thread): the latest snapshot, whole."""
        return msgspec.structs.replace(self._status, uptime_s=time.monotonic() - self._t_start)

    def tick(self, now: float) -> None:
        """The supervisor's periodic work: timeouts, source states, the status snapshot, STATUS=, summaries."""
        pipe = self.pipeline
        timed_out = set(pipe.timed_out(now))
        counters: dict[str, dict[str, int]] = {}
        source_states: list[tuple[str, str]] = []
        pipeline_counters = pipe.counters()
        for r in self._readers:
            src = r.source
            health = src.health()
            state = src.state(health)
            is_out = r.index in timed_out
            if is_out != r.timed_out:
                r.timed_out = is_out
                if is_out:
                    r.timeouts += 1
                    last = pipe.last_sample[r.index]
                    logs.event(
                        logs.WARNING,
                        "source_timeout",
                        source=src.name,
                        silent_s=round(now - (last if last is not None else self._t_start), 3),
                        state=state,
                    )
                else:
                    logs.event(NOTICE, "source_resumed", source=src.name)
            self._watch_down(r, health, state, now)
            conflicting = bool(health.detail.get("conflicting_stream"))  # MAVLink: a second sender under one id
            if conflicting:
                self._warn_conflict(r, health, now)
            self._watch_overflow(r, health, now)
            self._watch_nodes(r, health)
            overflowing = self._overflowing(r, health, now)
            if state != r.last_state and not self._stopping.is_set():
                if r.last_state and state not in ("up", "replay"):
                    logs.event(logs.WARNING, "source_state", source=src.name, state=state, error=src.last_error(health))
                elif r.last_state:
                    logs.event(NOTICE, "source_state", source=src.name, state=state)
                r.last_state = state
            c = src.counters(health)
            c.update(pipeline_counters[src.name])
            c.update(
                queue_depth=r.depth,
                queue_high_water=r.high_water,
                queue_dropped=r.dropped,
                timed_out=int(is_out),
                timeouts=r.timeouts,
            )
            if r.errors:
                c["poll_errors"] = r.errors
            counters[src.name] = c
            shown = "timeout" if is_out else state
            if state in _DOWN_STATES and src.last_error(health):  # why, after the word the status always had
                reason = f"{state}: {src.last_error(health)}"
                shown = f"timeout ({reason})" if is_out else reason
            elif conflicting:
                shown = f"{shown}: conflicting_stream (another sender uses the sensor's id; use signing)"
            elif overflowing:
                shown = f"{shown}: kernel_overflow (input dropped by the kernel: the receive buffer was full)"
            source_states.append((src.name, shown))
        latency = latency_counters(pipe.latency_s)
        merger = pipe.merger
        counters["pipeline"] = {
            "states": pipe.states,
            "held": merger.held,
            "held_high_water": merger.high_water,
            "ready": int(self._ready),
            **latency,
        }
        counters["estimator"] = self.estimator.counters
        # which path runs the estimator's epochs, in the status schema's shape (a group of counters)
        counters["estimator_path"] = {self.estimator.kernel_status.backend: 1}
        rates = dict(self._rates.update(now, pipeline_counts(pipe)))
        if self.publisher is not None:
            stats = self.publisher.stats()
            rates.update(self._pub_rate.update(now, {"published": stats.published}))
        self._status = DaemonStatus(
            version=self.version,
            uptime_s=now - self._t_start,
            config_digest=self.loaded.digest,
            counters=counters,
            rates_hz={k: round(v, 3) for k, v in rates.items()},
            source_states=dict(source_states),
        )
        latest = pipe.latest
        ks = self.estimator.kernel_status
        self.status_text = status_line(
            # the numpy path is named (the compiled kernel is the normal case)
            mode=self.config.estimator.mode.value + ("" if ks.backend == "c" else " on numpy"),
            states=pipe.states,
            rates=rates,
            sources=source_states,
            health_names=latest.health_names() if latest is not None else ["no state yet"],
            latency=latency,
        )
        self.notifier.status(self.status_text)
        summary = self.config.log.summary_period_s
        if summary > 0 and now >= self._next_summary:
            self._next_summary = now + summary
            logs.event(logs.INFO, "summary", status=self.status_text)
        while self.thread_problems:
            logs.event(logs.WARNING, "realtime", problem=self.thread_problems.pop())

    def _watch_down(self, r: _Reader, health: SourceHealth, state: str, now: float) -> None:
        """Warn of a source whose bus or link is down: at the first failure, then every DOWN_WARNING_PERIOD_S."""
        opens, failures = health.opens, health.failures
        r.ever_opened = r.ever_opened or opens > 0
        if state not in _DOWN_STATES or self._stopping.is_set() or failures <= r.failures_warned:
            return
        if r.down_warned_at is not None and now - r.down_warned_at < DOWN_WARNING_PERIOD_S:
            return
        logs.event(
            logs.WARNING,
            "source_down",
            source=r.source.name,
            state=state,
            failures=failures,
            opened=opens,
            error=r.source.last_error(health),
        )
        r.down_warned_at, r.failures_warned = now, failures

    def _warn_conflict(self, r: _Reader, health: SourceHealth, now: float) -> None:
        """Warn (at most every DOWN_WARNING_PERIOD_S) of a second sender under a followed sender's MAVLink id."""
        if r.conflict_warned_at is not None and now - r.conflict_warned_at < DOWN_WARNING_PERIOD_S:
            return
        r.conflict_warned_at = now
        senders = health.detail.get("senders")
        items = senders.items() if isinstance(senders, dict) else ()
        named = [str(n) for n, s in items if isinstance(s, dict) and s.get("conflicting_stream")]
        logs.event(
            logs.WARNING,
            "conflicting_stream",
            source=r.source.name,
            senders=",".join(named),
            refused=int(health.rejected.get("conflicting_stream", 0)),
            advice="another sender uses the sensor's system and component id: sign the link (mavlink.signing)",
        )

    def _watch_nodes(self, r: _Reader, health: SourceHealth) -> None:
        """Log the DroneCAN node events of a source as they are counted (one line per tick and kind, with the
        latest detail): a node falling silent or sharing its node id with another device (warnings), a node
        restarting (a notice)."""
        for kind in NODE_EVENTS:
            n = health.counts.get(kind, 0)
            seen = r.node_events.get(kind, 0)
            if n <= seen:
                continue
            r.node_events[kind] = n
            if self._stopping.is_set():
                continue
            details = health.detail.get("event_detail")
            detail = details.get(kind, "") if isinstance(details, dict) else ""
            level = logs.WARNING if kind != "node_restart" else NOTICE
            logs.event(
                level, "dronecan_node", source=r.source.name, what=kind[5:], count=n, new=n - seen, detail=detail
            )

    def _watch_overflow(self, r: _Reader, health: SourceHealth, now: float) -> None:
        """Warn when the kernel dropped frames of a source (its socket's receive buffer was full): at the first
        drop, then at most every DOWN_WARNING_PERIOD_S while drops go on."""
        dropped = health.counts.get("kernel_dropped", 0)
        if dropped <= r.overflow_warned or self._stopping.is_set():
            return
        if r.overflow_warned_at is not None and now - r.overflow_warned_at < DOWN_WARNING_PERIOD_S:
            return
        logs.event(
            logs.WARNING,
            "kernel_overflow",
            source=r.source.name,
            dropped=dropped,
            since_last_warning=dropped - r.overflow_warned,
            detail=health.rejected_detail.get("kernel_overflow", ""),
        )
        r.overflow_warned_at, r.overflow_warned = now, dropped

    def _overflowing(self, r: _Reader, health: SourceHealth, now: float) -> bool:
        """The kernel dropped frames of this source within ``input_dropped_hold_s`` (to a tick): its status says so."""
        dropped = health.counts.get("kernel_dropped", 0)
        if dropped > r.overflow_ticked:
            r.overflow_ticked, r.overflow_seen_at = dropped, now
        seen = r.overflow_seen_at
        return seen is not None and now - seen <= self.config.pipeline.input_dropped_hold_s

    def _reader_alive(self) -> bool:
        return any(r.thread is not None and r.thread.is_alive() for r in self._readers)

    def frames_read(self) -> dict[str, int]:
        """Frames (CAN) and packets (MAVLink) each source has taken from its bus or link, by source name."""
        return {r.source.name: r.source.health().frames for r in self._readers}

    def never_opened(self) -> list[tuple[str, str]]:
        """``(source, last error)`` of every live source whose bus or link never opened."""
        out = []
        for r in self._readers:
            health = r.source.health()
            if not r.source.replay and health.opens == 0:
                out.append((r.source.name, r.source.last_error(health)))
        return out

    # ------------------------------------------------------------------------------------------------ reload

    def reload(self, new: LoadedConfig) -> list[str]:
        """Apply what can change while running (log level, output decimation); returns what needs a restart."""
        old, cfg = self.config, new.config
        logs.set_level(cfg.log.level)
        if self.publisher is not None and (
            cfg.output.every_n != old.output.every_n or cfg.output.max_rate_hz != old.output.max_rate_hz
        ):
            self.publisher.set_decimation(every_n=cfg.output.every_n, max_rate_hz=cfg.output.max_rate_hz)
        restart = []
        for f in dataclasses.fields(cfg):
            a, b = getattr(old, f.name), getattr(cfg, f.name)
            if f.name == "log":
                if dataclasses.replace(a, level=b.level) != b:
                    restart.append("log.summary_period_s")
            elif f.name == "output":
                if dataclasses.replace(a, every_n=b.every_n, max_rate_hz=b.max_rate_hz) != b:
                    restart.append("output")
            elif a != b:
                restart.append(f.name)
        self.config = dataclasses.replace(
            old,
            log=dataclasses.replace(old.log, level=cfg.log.level),
            output=dataclasses.replace(old.output, every_n=cfg.output.every_n, max_rate_hz=cfg.output.max_rate_hz),
        )
        return restart

    # -------------------------------------------------------------------------------------------------- stop

    def stop(self, reason: str) -> dict[str, Any]:
        """Stop cleanly (see the module docstring); returns the final counters that were logged."""
        self.notifier.stopping()
        logs.event(NOTICE, "stopping", reason=reason)
        self._stopping.set()
        for r in self._readers:
            if r.thread is not None:
                r.thread.join(10.0)
        for r in self._readers:
            r.source.close()
        if self._processor is not None:
            self._queue.put(_STOP)
            self._processor.join(30.0)
        elif self.inline and self.processing_error is None and not self._reader_alive():
            self._finish_inline()
        self.tick(time.monotonic())
        dropped_out: dict[str, int] = {}
        if self.publisher is not None:
            self.publisher.close()
            stats = self.publisher.stats()
            dropped_out = {k: v for k, v in stats.dropped.items() if v}
            published, queued = stats.published, stats.queued
        else:
            published, queued = 0, 0
        if self.outputs is not None:
            for name, c in self.outputs.counters().items():
                logs.event(NOTICE, "output_counters", output=name, **c)
            self.outputs.close()
        if self._session is not None:
            self._session.close()
        if self.out is not None:
            self.out.close()
        counters = self._status.counters
        for name, c in counters.items():
            logs.event(NOTICE, "final_counters", group=name, **c)
        for r in self._readers:
            for why, detail in r.source.health().rejected_detail.items():
                logs.event(NOTICE, "last_rejection", source=r.source.name, reason=why, detail=detail)
        final = {
            "states": self.pipeline.states,
            "published": published,
            "queued": queued,
            "written": self.out.written if self.out is not None else 0,
        }
        logs.event(NOTICE, "stopped", **final, **{f"dropped.{k}": v for k, v in dropped_out.items()})
        return final
