"""``alphanav replay --batch`` merges its sources by runs (tools/replay.py ``arrival_runs``): the same order as the
per-sample merge (``arrivals``), with ties, empty polls, sources out of receive-time order and sources that end."""

from __future__ import annotations

import random
from typing import Any, cast

import pytest

from alphanav.estimator.samples import Sample, SpecificForce
from alphanav.tools.replay import arrival_runs, arrivals


class _Polled:
    """A replayed source: its polls give the batches it was made with (empty ones too), then it has ended."""

    def __init__(self, batches: list[list[Sample]]) -> None:
        self._batches = list(batches)

    def poll(self, timeout: float) -> list[Sample]:
        return self._batches.pop(0) if self._batches else []

    @property
    def ended(self) -> bool:
        return not self._batches


def _sources(seed: int, n: int) -> list[list[list[Sample]]]:
    rng = random.Random(seed)
    out = []
    for k in range(n):
        t, batches = 0.0, []
        for _ in range(rng.randrange(0, 12)):
            batch: list[Sample] = []
            for _ in range(rng.choice([0, 0, 1, 3, 20])):
                t += rng.choice([0.0, 0.001, 0.002, 0.005, -0.003])  # ties and steps back too
                batch.append(SpecificForce(t, (0.0, 0.0, 0.0), time_receive=round(t, 3), source=f"s{k}"))
            batches.append(batch)
        out.append(batches)
    return out


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("seed", range(40))
def test_runs_come_in_the_per_sample_order(seed: int, n: int) -> None:
    data = _sources(seed, n)
    want = [(i, s) for _, i, s in arrivals(cast(Any, [_Polled(b) for b in data]))]
    got = [(i, s) for i, run in arrival_runs(cast(Any, [_Polled(b) for b in data])) for s in run]
    assert [(i, id(s)) for i, s in got] == [(i, id(s)) for i, s in want]  # the very same sample objects
