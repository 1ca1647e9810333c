"""The processing core shared by ``alphanav run`` and ``alphanav replay``: merge, estimate, emit.

Samples of all sources arrive in batches (one source's poll at a time) and go, one at a time, through

1. the :class:`Merger`, which releases them as one stream in time order, and
2. the estimator (:meth:`estimator.navigator.Estimator.step`), whose states are handed to an ``emit`` callback
   with the receive time of the sample that completed the epoch, with ``IMU_TIMEOUT`` added while an IMU source
   is timed out, and ``INPUT_DROPPED`` while input was lost unseen within ``input_dropped_hold_s``
   (:meth:`Pipeline.note_input_dropped`: the daemon calls it, live; a replay never does, its log lost nothing
   on the way in). These are the health bits only the pipeline can know; every other bit is the estimator's.

The merger holds a sample (in a heap by ``time``) only while an earlier one may still come: it is released as
soon as every source that delivers IMU samples has delivered one at or after its time (so with a single IMU
source nothing waits), or once a sample ``window_s`` newer has arrived, or once it has been held ``max_hold_s``
of host time (a source that stopped holds nothing back for long). A sample older than one already released
("late", beyond the window) is passed on at once, never dropped: the estimator decides (a late GPS fix is
delay-compensated, a late IMU sample is refused and counted); the merger counts it per source.

Everything here is a function of the input sequence (samples in arrival order, and the host times given with
them), processed one sample at a time: the batches a live source happens to deliver do not change the output,
and a replay, which gives the recorded receive times as host times, is deterministic.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections import deque
from collections.abc import Callable, Sequence

from alphanav.estimator.health import Health
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import (
    AccelArraySample,
    AngularAcceleration,
    AngularRate,
    GpsFix,
    Sample,
    SpecificForce,
)
from alphanav.estimator.state import NavState

from .config import IMU_KINDS, DaemonConfig, sources

#: Sample kinds by class, in the order of the per-source counters.
KIND_NAMES = ("specific_force", "angular_acceleration", "angular_rate", "gps", "accel_array")
_KIND_INDEX: dict[type, int] = {
    SpecificForce: 0,
    AngularAcceleration: 1,
    AngularRate: 2,
    GpsFix: 3,
    AccelArraySample: 4,
}

_IMU_TIMEOUT = Health.IMU_TIMEOUT.value
#: fewest samples a replay hands the estimator as one run (Pipeline.feed_replay); shorter ones go sample by sample
_MIN_RUN = 12
_INPUT_DROPPED = Health.INPUT_DROPPED.value

Released = tuple[int, Sample]  # (reader index, sample)
Emit = Callable[[NavState, float], None]


class Merger:
    """Time-ordered merging of several sources' samples with a small reorder window (see the module docstring).

    Parameters
    ----------
    n_sources : int
    imu_sources : sequence of int
        Indices of the sources that deliver IMU samples (their progress releases held samples).
    window_s : float
        Reorder window in sample time, s.
    max_hold_s : float
        Longest hold in host time, s (applied by :meth:`expire`).
    """

    def __init__(self, n_sources: int, imu_sources: Sequence[int], *, window_s: float, max_hold_s: float) -> None:
        self._heap: list[tuple[float, int, int, Sample, float]] = []  # (time, arrival no., source, sample, host t)
        self._count = 0
        self._window = window_s
        self._max_hold = max_hold_s
        self._imu = tuple(imu_sources)
        self._single = self._imu[0] if len(self._imu) == 1 else None
        self._progress = [-math.inf] * n_sources  # the latest IMU sample time of each source
        self._newest = -math.inf
        self._last_out = -math.inf
        #: Samples passed on at once because they were older than one already released, per source.
        self.late = [0] * n_sources
        #: Most samples held at once.
        self.high_water = 0

    @property
    def held(self) -> int:
        """Samples held now."""
        return len(self._heap)

    def push(self, source: int, sample: Sample, host_time: float, out: list[Released]) -> None:
        """Take one sample (arrived at ``host_time``); append what is released to ``out``, in order."""
        t = sample.time
        if t < self._last_out:
            self.late[source] += 1
            out.append((source, sample))
            return
        if not self._heap and self._single == source and type(sample) is not GpsFix:
            # the usual case of one IMU source: nothing held, and this sample is the floor, so it would be pushed
            # and released at once (as _release below: its time is not above the floor): the same, without the heap
            self._count += 1
            if t > self._progress[source]:  # noqa: PLR1730 (per sample: a comparison costs less than max)
                self._progress[source] = t
            if t > self._newest:  # noqa: PLR1730 (as above)
                self._newest = t
            if self.high_water < 1:  # noqa: PLR1730 (as above)
                self.high_water = 1
            self._last_out = t
            out.append((source, sample))
            return
        heapq.heappush(self._heap, (t, self._count, source, sample, host_time))
        self._count += 1
        if type(sample) is not GpsFix and t > self._progress[source]:
            self._progress[source] = t
        if t > self._newest:  # noqa: PLR1730 (per sample: a comparison costs less than a call to max)
            self._newest = t
        n = len(self._heap)
        if n > self.high_water:  # noqa: PLR1730 (as above)
            self.high_water = n
        self._release(out, -math.inf)

    def pass_run(self, source: int, samples: Sequence[Sample], i: int) -> int:
        """:meth:`push` of ``samples[i], samples[i + 1], ...`` while each would be passed on at once by its usual
        case of one IMU source (nothing held, an IMU sample not older than the last one released); returns the end
        of that run (the merger's state moved as those pushes move it: the caller takes them as released)."""
        if self._heap or self._single != source:
            return i
        last = self._last_out
        j, n = i, len(samples)
        while j < n:
            s = samples[j]
            t = s.time
            if t < last or type(s) is GpsFix:
                break
            last = t
            j += 1
        if j > i:
            self._count += j - i
            self._progress[source] = max(self._progress[source], last)
            self._newest = max(self._newest, last)
            self.high_water = max(self.high_water, 1)
            self._last_out = last
        return j

    def _floor(self) -> float:
        """Every IMU source has delivered up to this time."""
        if self._single is not None:
            return self._progress[self._single]
        return min((self._progress[i] for i in self._imu), default=math.inf)

    def _release(self, out: list[Released], hold_limit: float) -> None:
        heap = self._heap
        window_limit = self._newest - self._window
        floor = self._floor()
        while heap:
            top = heap[0]
            t = top[0]
            if t > floor and t > window_limit and top[4] > hold_limit:
                return
            heapq.heappop(heap)
            self._last_out = t
            out.append((top[2], top[3]))

    def expire(self, host_time: float, out: list[Released]) -> None:
        """Release what has been held ``max_hold_s`` or longer at ``host_time`` (and what follows it in order)."""
        if self._heap:
            self._release(out, host_time - self._max_hold)

    def flush(self, out: list[Released]) -> None:
        """Release everything held, in order (the end of the input)."""
        self._release(out, math.inf)


class Pipeline:
    """Merger + estimator + emit, with the counters status reports need.

    Parameters
    ----------
    estimator : Estimator
    source_names : sequence of str
        Names of the sources, by index (what :meth:`feed` is called with).
    imu_sources : sequence of int
        The sources that deliver IMU samples.
    emit : callable(NavState, float)
        Called with every state and the receive time of the sample that completed its epoch. The states carry
        the estimator's health bits plus ``IMU_TIMEOUT`` (see ``source_timeout_s``), set here for live runs and
        replays alike.
    window_s, max_hold_s : float
        Merger settings (:class:`Merger`).
    source_timeout_s : float
        An IMU source with no sample for this long sets ``imu_timeout`` in the states emitted meanwhile.
    input_dropped_hold_s : float
        After :meth:`note_input_dropped`, the states emitted within this much host time carry ``input_dropped``.
    latency_window : int
        Number of (emit time - receive time) figures kept for the latency percentiles (live runs).
    """

    def __init__(
        self,
        estimator: Estimator,
        source_names: Sequence[str],
        imu_sources: Sequence[int],
        emit: Emit,
        *,
        window_s: float,
        max_hold_s: float,
        source_timeout_s: float,
        input_dropped_hold_s: float = 1.0,
        latency_window: int = 2048,
    ) -> None:
        self.estimator = estimator
        self.names = tuple(source_names)
        n = len(self.names)
        self.merger = Merger(n, imu_sources, window_s=window_s, max_hold_s=max_hold_s)
        self._emit = emit
        self._imu = tuple(imu_sources)
        self._timeout = source_timeout_s
        self._dropped_hold = input_dropped_hold_s
        self._dropped_at = -math.inf  # host time of the latest input lost unseen (any source)
        #: Times each source's input was reported lost unseen (:meth:`note_input_dropped`).
        self.input_dropped = [0] * n
        self._out: list[Released] = []
        #: Samples received per source and kind (:data:`KIND_NAMES` order).
        self.samples = [[0] * len(KIND_NAMES) for _ in range(n)]
        #: Host time of each source's latest sample (None before the first).
        self.last_sample: list[float | None] = [None] * n
        self._started: float | None = None
        #: States emitted, and the latest.
        self.states = 0
        self.latest: NavState | None = None
        #: Receive-to-emit latencies of the latest states, s (filled by :meth:`note_latency`).
        self.latency_s: deque[float] = deque(maxlen=latency_window)
        self._now = 0.0

    @classmethod
    def for_config(cls, config: DaemonConfig, estimator: Estimator, emit: Emit) -> Pipeline:
        """The pipeline of a daemon configuration: its sources in order, its ``[pipeline]`` settings (what
        ``alphanav run`` and ``alphanav replay`` both build)."""
        infos = sources(config)
        pc = config.pipeline
        return cls(
            estimator,
            [info.name for info in infos],
            [i for i, info in enumerate(infos) if info.kinds & IMU_KINDS],
            emit,
            window_s=pc.reorder_window_s,
            max_hold_s=pc.max_hold_s,
            source_timeout_s=pc.source_timeout_s,
            input_dropped_hold_s=pc.input_dropped_hold_s,
            latency_window=pc.latency_window,
        )

    # -- input ---------------------------------------------------------------------------------------------

    def feed(self, source: int, samples: Sequence[Sample], host_time: float) -> None:
        """One batch of ``source``'s samples, received by ``host_time``."""
        if not samples:
            return
        if self._started is None:
            self._started = host_time
        self._now = host_time
        self.last_sample[source] = host_time
        counts = self.samples[source]
        push = self.merger.push
        out = self._out
        for s in samples:
            counts[_KIND_INDEX[type(s)]] += 1
            push(source, s, host_time, out)
            if out:
                self._step(out)

    def feed_one(self, source: int, sample: Sample, host_time: float) -> None:
        """One sample of ``source``, received at ``host_time`` (a replay's step; as :meth:`feed` of one)."""
        if self._started is None:
            self._started = host_time
        self._now = host_time
        self.last_sample[source] = host_time
        self.samples[source][_KIND_INDEX[type(sample)]] += 1
        out = self._out
        self.merger.push(source, sample, host_time, out)
        if out:
            self._step(out)

    def feed_replay(self, source: int, samples: Sequence[Sample]) -> None:
        """Samples of ``source`` in the order a replay received them, each at its own ``time_receive``: as
        :meth:`feed_one` of each, followed by :meth:`expire` at its receive time while samples are held (what
        ``alphanav replay`` does per sample), in one loop."""
        if not samples:
            return
        if self._started is None:
            self._started = samples[0].time_receive
        counts = self.samples[source]
        last_sample = self.last_sample
        merger = self.merger
        push, expire, heap = merger.push, merger.expire, merger._heap
        out = self._out
        step = self._step
        kinds = _KIND_INDEX
        # runs the merger passes on unheld go to the estimator as one list (Estimator.step_run: whole epochs by
        # blocks), unless the estimator's step was replaced (a bench playing recorded outputs back)
        est = self.estimator
        by_runs = merger._single == source and "step" not in vars(est)
        i, n = 0, len(samples)
        while i < n:
            if by_runs and not heap:
                j = merger.pass_run(source, samples, i)
                if j - i >= _MIN_RUN:
                    self._run(source, samples, i, j)
                    i = j
                    continue
            s = samples[i]
            i += 1
            t = s.time_receive
            self._now = t
            last_sample[source] = t
            counts[kinds[type(s)]] += 1
            push(source, s, t, out)
            if out:
                step(out)
            if heap:
                expire(t, out)
                step(out)

    def _run(self, source: int, samples: Sequence[Sample], i: int, j: int) -> None:
        """``samples[i:j]`` of ``source``, which the merger passed on as they are (:meth:`Merger.pass_run`), through
        the estimator in one call; each state emitted as :meth:`_step` emits it, at its sample's receive time."""
        counts, kinds = self.samples[source], _KIND_INDEX
        run = samples[i:j]
        for s in run:
            counts[kinds[type(s)]] += 1
        last_sample = self.last_sample
        for k, state in self.estimator.step_run(run):
            t = run[k].time_receive
            self._now = t
            last_sample[source] = t
            self._deliver(state, t)
        t = run[-1].time_receive
        self._now = t
        last_sample[source] = t

    def note_input_dropped(self, source: int, host_time: float) -> None:
        """Input of ``source`` was lost unseen by ``host_time`` (the kernel's or the daemon's queue dropped some):
        the states emitted from now until ``input_dropped_hold_s`` later carry ``INPUT_DROPPED``."""
        self.input_dropped[source] += 1
        self._now = max(self._now, host_time)
        self._dropped_at = host_time

    def expire(self, host_time: float) -> None:
        """Let held samples go after ``max_hold_s`` (called when no input came for a while)."""
        self._now = host_time
        self.merger.expire(host_time, self._out)
        self._step(self._out)

    def flush(self) -> None:
        """The input ended: everything held goes to the estimator now."""
        self.merger.flush(self._out)
        self._step(self._out)

    def _step(self, out: list[Released]) -> None:
        step = self.estimator.step
        for _, sample in out:
            state = step(sample)
            if state is not None:
                self._deliver(state, sample.time_receive)
        out.clear()

    def _deliver(self, state: NavState, t_receive: float) -> None:
        # the health bits the estimator cannot know, set here so that live and replay agree (a replay
        # reports no losses: its log lost nothing on the way in)
        extra = (_IMU_TIMEOUT if self.imu_timed_out() else 0) | (
            _INPUT_DROPPED if self._now - self._dropped_at <= self._dropped_hold else 0
        )
        if extra:
            state = dataclasses.replace(state, health=state.health | extra)
        self.states += 1
        self.latest = state
        self._emit(state, t_receive)

    # -- health ---------------------------------------------------------------------------------------------

    def timed_out(self, host_time: float) -> list[int]:
        """Sources with no sample for longer than the timeout at ``host_time`` (since the first input, if none)."""
        if self._started is None:
            return []
        out = []
        for i, last in enumerate(self.last_sample):
            since = self._started if last is None else last
            if host_time - since > self._timeout:
                out.append(i)
        return out

    def imu_timed_out(self) -> bool:
        """Whether an IMU source is timed out now (at the host time of the input being processed)."""
        now, limit = self._now, self._timeout
        started = self._started if self._started is not None else now
        for i in self._imu:
            last = self.last_sample[i]
            if now - (started if last is None else last) > limit:
                return True
        return False

    def note_latency(self, latency_s: float) -> None:
        """Record one receive-to-emit latency (live runs)."""
        self.latency_s.append(latency_s)

    def counters(self) -> dict[str, dict[str, int]]:
        """Samples per source and kind, late samples, and the merger's high water."""
        out: dict[str, dict[str, int]] = {}
        for i, name in enumerate(self.names):
            c = {f"samples.{k}": n for k, n in zip(KIND_NAMES, self.samples[i], strict=True) if n}
            c["samples"] = sum(self.samples[i])
            if self.merger.late[i]:
                c["late"] = self.merger.late[i]
            if self.input_dropped[i]:
                c["input_dropped"] = self.input_dropped[i]
            out[name] = c
        return out


def percentile(values: Sequence[float], q: float) -> float | None:
    """The ``q``-quantile (0..1) of ``values`` by the nearest-rank method; None when empty."""
    if not values:
        return None
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))
    return ordered[k]
