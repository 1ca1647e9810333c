"""The slow-CPU frame-rate measurement's log pacing (tools/bench/vcan_rate.py; its runs need vcan0: the VM)."""

from __future__ import annotations

from collections import Counter

import pytest

from alphanav.tools.bench.vcan_rate import paced
from tests.integration.make_daemon_vcan_log import LOG


def _stamp(line: str) -> float:
    return float(line[1 : line.index(")")])


def test_a_paced_log_is_stretched_and_cut_between_epochs() -> None:
    lines = LOG.read_text().splitlines()
    span = _stamp(lines[-1]) - _stamp(lines[0])
    out = paced(lines, 3.0, play_s=span)  # a third of the log, played three times slower
    assert 0 < len(out) < len(lines) // 2
    t0 = _stamp(lines[0])
    for a, b in zip(lines, out, strict=False):
        assert b[b.index(")") :] == a[a.index(")") :]  # the frames themselves unchanged
        assert _stamp(b) - t0 == pytest.approx(3.0 * (_stamp(a) - t0), abs=2e-6)
    assert _stamp(out[-1]) - t0 < span
    # every time stamp kept has all its frames (an epoch's six share one): nothing cut in two
    kept, whole = Counter(map(_stamp, lines[: len(out)])), Counter(map(_stamp, lines))
    assert all(kept[t] == whole[t] for t in kept)
