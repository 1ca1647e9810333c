"""What the daemon reports: the status snapshot (``alphanav.status.v1``'s ``daemon`` part), the systemd STATUS line,
the summary and final log lines.

The daemon part of the status schema has integer counters by group and rates by name; the daemon fills them so:

- ``counters[<source>]``: the driver's (:meth:`drivers.base.SourceHealth.counters`, the same keys for every
  driver: ``frames``, ``rejected``, ``ignored``, ``link_opens``, ``link_failures``, ``link_stalls``,
  ``rejected.<reason>``, ``ignored.<reason>``, and the driver's own such as ``lost_epochs``), the pipeline's
  (``samples``, ``samples.<kind>``, ``late``), the queue's (``queue_depth``, ``queue_high_water``,
  ``queue_dropped``) and the timeout (``timed_out`` 0 or 1, ``timeouts``);
- ``counters["estimator"]``: :attr:`estimator.navigator.Estimator.counters` (epochs, ``refused.<reason>``,
  ``updates.<kind>.accepted`` / ``.rejected``, resets, repairs);
- ``counters["pipeline"]``: ``states``, ``held``, ``held_high_water``, ``ready`` (0/1) and the frame-receipt to
  publication latency over the latest states, ``latency_p50_us``, ``latency_p99_us``, ``latency_max_us``;
- ``rates_hz``: ``<source>`` (samples/s), ``<source>.<kind>``, ``estimator`` (states/s), ``published``.

Snapshots are built by the daemon's supervising thread every ``pipeline.status_period_s`` and swapped in whole;
the status provider, which Zenoh calls on its own thread, only returns the latest one (thread-safe, no locks
on the data path).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from .pipeline import KIND_NAMES, Pipeline, percentile


@dataclass
class RateMeter:
    """Rates from counters sampled at intervals: ``update(now, {name: count})`` -> ``{name: per second}``."""

    _last: dict[str, int] = field(default_factory=dict)
    _t: float | None = None
    rates: dict[str, float] = field(default_factory=dict)

    def update(self, now: float, counts: Mapping[str, int]) -> dict[str, float]:
        if self._t is not None and now > self._t:
            dt = now - self._t
            self.rates = {k: (v - self._last.get(k, 0)) / dt for k, v in counts.items()}
        self._last, self._t = dict(counts), now
        return self.rates


def pipeline_counts(pipe: Pipeline) -> dict[str, int]:
    """Counts whose rates are reported: samples per source and kind, and states."""
    counts: dict[str, int] = {"estimator": pipe.states}
    for name, per_kind in zip(pipe.names, pipe.samples, strict=True):
        counts[name] = sum(per_kind)
        for kind, n in zip(KIND_NAMES, per_kind, strict=True):
            if n:
                counts[f"{name}.{kind}"] = n
    return counts


def latency_counters(latencies_s: Sequence[float]) -> dict[str, int]:
    """p50, p99 and max of the frame-to-publish latencies, integer microseconds (absent without data)."""
    values = list(latencies_s)
    out: dict[str, int] = {}
    for name, q in (("latency_p50_us", 0.5), ("latency_p99_us", 0.99), ("latency_max_us", 1.0)):
        v = percentile(values, q)
        if v is not None and math.isfinite(v):
            out[name] = round(v * 1e6)
    return out


def status_line(
    *,
    mode: str,
    states: int,
    rates: Mapping[str, float],
    sources: Sequence[tuple[str, str]],
    health_names: Sequence[str],
    latency: Mapping[str, int],
) -> str:
    """The one-line summary (systemd STATUS=, the summary log line): mode, rate, sources, health, latency."""
    parts = [f"{mode} {rates.get('estimator', 0.0):.0f} Hz, {states} states"]
    for name, state in sources:
        parts.append(f"{name} {rates.get(name, 0.0):.0f}/s {state}")
    parts.append("health " + (",".join(health_names) if health_names else "ok"))
    if "latency_p50_us" in latency:
        parts.append(
            f"latency p50 {latency['latency_p50_us'] / 1e3:.2f} ms p99 {latency['latency_p99_us'] / 1e3:.2f} ms"
        )
    return "; ".join(parts)
