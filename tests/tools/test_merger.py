"""The pipeline's merger: time order across sources, the reorder window, the hold limit, late samples, and an
output that depends on the input sequence only (never on how it was cut into batches)."""

from __future__ import annotations

import heapq
import math

import numpy as np

from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce
from alphanav.tools.daemon.pipeline import Merger, Released

Z = (0.0, 0.0, 0.0)


def _f(t: float, src: str = "a") -> SpecificForce:
    return SpecificForce(t, Z, source=src)


def _w(t: float, src: str = "b") -> AngularRate:
    return AngularRate(t, Z, source=src)


def _gps(t: float) -> GpsFix:
    return GpsFix(t, 0.5, 0.6, 10.0, 1.0, 2.0, source="g")


def _run(m: Merger, items: list[tuple[int, Sample, float]]) -> list[Released]:
    out: list[Released] = []
    for src, s, host in items:
        m.push(src, s, host, out)
    return out


def test_one_imu_source_passes_through_at_once() -> None:
    m = Merger(1, [0], window_s=0.005, max_hold_s=0.05)
    out: list[Released] = []
    for k in range(5):
        m.push(0, _f(k * 1e-3), 0.0, out)
        assert len(out) == k + 1  # released by the push that brought it: no added latency
    assert m.held == 0 and m.late == [0]


def test_two_imu_sources_are_interleaved_in_time_order() -> None:
    m = Merger(2, [0, 1], window_s=0.010, max_hold_s=1.0)
    # source 1 runs 3 ms behind source 0 (a slower link); everything comes out in time order
    items = []
    for k in range(10):
        items.append((0, _f(k * 1e-3), k * 1e-3))
        if k >= 3:
            items.append((1, _w((k - 3) * 1e-3), k * 1e-3))
    out = _run(m, items)
    times = [s.time for _, s in out]
    assert times == sorted(times)
    # held until source 1 passes them: 0..6 ms of both released, 7..9 ms of source 0 still held
    assert len(out) == 7 + 7 and m.held == 3
    assert m.late == [0, 0]


def test_the_window_releases_what_a_silent_source_holds_back() -> None:
    m = Merger(2, [0, 1], window_s=0.002, max_hold_s=10.0)
    out = _run(m, [(0, _f(k * 1e-3), 0.0) for k in range(6)])  # source 1 never speaks
    # released once a sample 2 ms newer has arrived: 0..3 ms out, 4 and 5 ms held
    assert [round(s.time, 6) for _, s in out] == [0.0, 0.001, 0.002, 0.003]
    assert m.held == 2


def test_the_hold_limit_releases_in_host_time() -> None:
    m = Merger(2, [0, 1], window_s=1.0, max_hold_s=0.05)
    out = _run(m, [(0, _f(0.0), 100.0), (0, _f(0.001), 100.01)])
    assert out == [] and m.held == 2
    m.expire(100.04, out)
    assert out == []
    m.expire(100.05, out)  # the first has been held 50 ms: it goes, the second is still within its hold
    assert [s.time for _, s in out] == [0.0]
    m.flush(out)
    assert [s.time for _, s in out] == [0.0, 0.001] and m.held == 0


def test_a_late_sample_is_passed_on_at_once_and_counted() -> None:
    m = Merger(2, [0, 1], window_s=0.002, max_hold_s=1.0)
    out = _run(m, [(0, _f(k * 1e-3), 0.0) for k in range(6)])
    late = _w(0.0005)  # older than samples already released: passed on, the estimator decides
    m.push(1, late, 0.0, out)
    assert out[-1] == (1, late)
    assert m.late == [0, 1]


def test_gps_does_not_hold_imu_and_waits_for_the_imu_to_pass_its_time() -> None:
    m = Merger(2, [0], window_s=0.005, max_hold_s=1.0)  # source 1 is a GPS-only source
    out: list[Released] = []
    m.push(1, _gps(0.002), 0.0, out)  # a fix newer than any IMU sample so far
    assert out == []
    for k in range(4):
        m.push(0, AngularAcceleration(k * 1e-3, Z), 0.0, out)
    kinds = [type(s).__name__ for _, s in out]
    # the fix goes when the IMU reaches its time: before the IMU sample of the same time (it came first)
    assert kinds == [
        "AngularAcceleration",
        "AngularAcceleration",
        "GpsFix",
        "AngularAcceleration",
        "AngularAcceleration",
    ]
    m.push(1, _gps(0.001), 0.0, out)  # the usual case: a fix arrives after the IMU passed its time
    assert isinstance(out[-1][1], GpsFix) and m.late == [0, 1]


def test_the_output_depends_on_the_sequence_only() -> None:
    rng = np.random.default_rng(7)
    items: list[tuple[int, Sample, float]] = []
    for k in range(300):
        t = k * 1e-3
        items.append((0, _f(t), t))
        jitter = float(rng.uniform(0.0, 0.004))  # source 1 arrives late by up to 4 ms, reordered within it
        items.append((1, _w(max(0.0, t - jitter)), t))
    items.sort(key=lambda it: it[2])
    reference = _run(Merger(2, [0, 1], window_s=0.003, max_hold_s=1.0), items)
    # cutting the same sequence into batches (as reader threads do) changes nothing: push is per sample
    again = Merger(2, [0, 1], window_s=0.003, max_hold_s=1.0)
    out: list[Released] = []
    cuts = np.sort(rng.choice(len(items), 40, replace=False))
    for batch in np.split(np.arange(len(items)), cuts):
        for i in batch:
            src, s, host = items[i]
            again.push(src, s, host, out)
    assert [(i, id(s)) for i, s in out] == [(i, id(s)) for i, s in reference]
    assert sum(again.late) > 0  # the test does exercise late samples


def test_the_single_source_shortcut_releases_as_the_heap_does() -> None:
    """One IMU source (and a GPS source): the push that skips the heap when nothing is held gives what the heap
    gives: the same releases, late counts, high water and state after (the reference: the same source listed
    twice, which takes the general path with the same floor)."""
    rng = np.random.default_rng(4)
    fast = Merger(2, [0], window_s=0.004, max_hold_s=0.02)
    ref = Merger(2, [0, 0], window_s=0.004, max_hold_s=0.02)
    assert fast._single == 0 and ref._single is None
    got: list[Released] = []
    want: list[Released] = []
    t = 0.0
    for k in range(3000):
        t += float(rng.choice([0.0, 1e-3, 1e-3, 2e-3, -3e-3]))  # ties, steps, and steps back (late samples)
        r = rng.random()
        src, s = (1, _gps(t + float(rng.uniform(-0.01, 0.01)))) if r < 0.1 else (0, _f(t) if r < 0.55 else _w(t))
        host = k * 1e-3
        fast.push(src, s, host, got)
        ref.push(src, s, host, want)
        if rng.random() < 0.05:
            fast.expire(host, got)
            ref.expire(host, want)
        assert [x[1] for x in got] == [x[1] for x in want] and [x[0] for x in got] == [x[0] for x in want]
    fast.flush(got)
    ref.flush(want)
    assert got == want and len(got) == 3000
    assert (fast.late, fast.high_water, fast.held) == (ref.late, ref.high_water, ref.held)
    assert fast.late[0] > 0 and fast.high_water > 1  # both ways were taken


class _HeapOnly(Merger):
    """The merger as it was before its empty-heap shortcut: every sample through the heap (the reference)."""

    def push(self, source: int, sample: Sample, host_time: float, out: list[Released]) -> None:
        t = sample.time
        if t < self._last_out:
            self.late[source] += 1
            out.append((source, sample))
            return
        heapq.heappush(self._heap, (t, self._count, source, sample, host_time))
        self._count += 1
        if type(sample) is not GpsFix and t > self._progress[source]:
            self._progress[source] = t
        self._newest = max(self._newest, t)
        self.high_water = max(self.high_water, len(self._heap))
        self._release(out, -math.inf)


def test_the_empty_heap_shortcut_releases_and_counts_as_the_heap_does() -> None:
    rng = np.random.default_rng(11)
    for imus, n_sources in (([0], 2), ([0, 1], 3)):  # one IMU source (the shortcut's case) and two
        items: list[tuple[int, Sample, float]] = []
        for k in range(400):
            t = k * 1e-3
            items.append((0, _f(t), t))
            if len(imus) == 2 and rng.uniform() < 0.8:  # a second IMU source, jittered, sometimes silent
                items.append((1, _w(max(0.0, t - float(rng.uniform(0.0, 0.004)))), t))
            if k % 50 == 7:  # fixes ahead of the IMU (held), behind it (late) and with it
                items.append((n_sources - 1, _gps(t + float(rng.choice([-0.003, 0.0, 0.002]))), t))
        merged = (
            Merger(n_sources, imus, window_s=0.003, max_hold_s=0.01),
            _HeapOnly(n_sources, imus, window_s=0.003, max_hold_s=0.01),
        )
        outs: tuple[list[Released], list[Released]] = ([], [])
        for i, (src, s, host) in enumerate(items):
            for m, out in zip(merged, outs, strict=True):
                m.push(src, s, host, out)
                if i % 97 == 0:
                    m.expire(host + 0.02, out)  # the hold limit, now and then
        for m, out in zip(merged, outs, strict=True):
            m.flush(out)
        fast, ref = merged
        assert [(i, id(s)) for i, s in outs[0]] == [(i, id(s)) for i, s in outs[1]]
        assert (fast.late, fast.high_water, fast.held) == (ref.late, ref.high_water, ref.held)
        assert sum(ref.late) > 0 and ref.high_water > 1  # late samples and held ones were exercised
