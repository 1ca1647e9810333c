"""Shared by the daemon's integration tests: simulated runs, their truth, and the judgement of states against it."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from alphanav.estimator import earth
from alphanav.estimator.indices import DP
from alphanav.tools.daemon.demo import demo_errors
from alphanav.tools.sim import SimResult, Simulator, simulate
from alphanav.tools.sim.files import write_run


def simulator(scenario: str, duration_s: float, seed: int) -> Simulator:
    """A run with the demo's sensors (what the default estimator settings are tuned to)."""
    return Simulator(scenario, duration_s=duration_s, seed=seed, errors=demo_errors(), rate_hz=1000.0)


def truth(scenario: str, duration_s: float, seed: int) -> SimResult:
    """The same run in one piece: the same seed gives the same numbers as the simulator that was sent."""
    return simulate(scenario, duration_s=duration_s, seed=seed, errors=demo_errors(), rate_hz=1000.0)


def write_logs(out_dir: Path, scenario: str, duration_s: float, seed: int, formats: Iterable[str]) -> Path:
    """``sim.log`` / ``sim.tlog`` of the run into ``out_dir``."""
    write_run(simulator(scenario, duration_s, seed), out_dir, formats=tuple(formats))
    return out_dir


@dataclass(frozen=True)
class Judgement:
    """States against the truth at their times."""

    n: int
    inside_3sigma: float  # fraction of states with every position axis within 3 sigma
    max_error_m: float
    mean_error_m: float


def judge(states: Iterable[Mapping[str, Any]], result: SimResult, *, settle_s: float) -> Judgement:
    """Position error of ``states`` (dicts of NavState fields) against ``result``'s truth, after ``settle_s``."""
    tr = result.truth
    rate = result.config.rate_hz
    errors, inside = [], 0
    for st in states:
        t = float(st["time"])
        if t < settle_s:
            continue
        i = round(t * rate) - int(result.imu.seq[0])
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st["lat"], st["lon"], st["height"])
        sd = np.array(st["std"][DP])
        inside += bool(np.all(np.abs(dp) <= 3.0 * sd))
        errors.append(float(np.linalg.norm(dp)))
    n = len(errors)
    return Judgement(n, inside / n if n else 0.0, max(errors, default=0.0), float(np.mean(errors)) if n else 0.0)
