"""GFINS from the wire (issue 15): the simulator's accelerometer array in alphanav.dbc's ACCEL_ARRAY_* frames, replayed
with the shipped GFINS example configuration, gives states that follow the truth."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from alphanav.estimator.accel_array import AccelArray, paper_12
from alphanav.tools import replay as replay_cmd
from alphanav.tools.daemon.output import read_states
from alphanav.tools.sim import Simulator, simulate
from alphanav.tools.sim.accel_array import ArraySimulator
from alphanav.tools.sim.can_out import CanEncoder
from alphanav.tools.sim.files import write_run
from tests.integration.daemon_helpers import judge

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick

EXAMPLE = Path(__file__).resolve().parents[2] / "tools" / "examples" / "can-gfins-array.toml"
# at rest for 2 s (the estimator levels over its first second), then along a straight line with engine vibration
SCENARIO, DURATION_S, SEED = "vibration", 8.0, 3


def _attitude_errors_deg(states: list[dict], tr, rate_hz: float, seq0: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """Tilt (north and east axes together) and heading error of each state, deg (small-angle, NED)."""
    tilt, yaw = [], []
    for st in states:
        i = round(st["time"] * rate_hz) - seq0
        w1, x1, y1, z1 = st["q_nb"]
        w2, x2, y2, z2 = tr.q_nb[i] * np.array([1.0, -1.0, -1.0, -1.0])  # q_est * conj(q_true): error in n
        dq = np.array(
            [
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            ]
        )
        e = np.degrees(2.0 * dq[1:] * np.sign(dq[0]))
        tilt.append(float(np.hypot(e[0], e[1])))
        yaw.append(abs(float(e[2])))
    return np.array(tilt), np.array(yaw)


def test_a_simulated_gfins_can_log_replays_to_the_truth(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = Simulator(SCENARIO, duration_s=DURATION_S, seed=SEED, rate_hz=1000.0)
    arr = AccelArray(paper_12(1.0))
    asim = ArraySimulator(arr, sim.config.errors.accel.to_si(), SEED, 1000.0)
    enc = CanEncoder(array=asim, include_triads=False)  # a gyro-free unit: the array and the GNSS only
    write_run(sim, tmp_path, formats=("log",), can_encoder=enc)
    parser = argparse.ArgumentParser()
    replay_cmd.configure(parser)
    out = tmp_path / "states.jsonl"
    args = ["--can", str(tmp_path / "sim.log"), "--config", str(EXAMPLE), "--out", str(out), "--json", "--no-progress"]
    assert replay_cmd.run(parser.parse_args(args)) == 0
    summary = json.loads(capsys.readouterr().out)
    src = summary["sources"]["array"]
    assert src["samples"]["accel_array"] == DURATION_S * 1000 and src["samples"]["gps"] == DURATION_S * 10
    assert src["counters"]["rejected"] == 0 and src["counters"]["filtered_frames"] == 0
    assert summary["estimator"]["mode"] == "GFINS"
    states = read_states(out)
    assert len(states) > 0.85 * DURATION_S * 1000
    res = simulate(SCENARIO, duration_s=DURATION_S, seed=SEED, rate_hz=1000.0)
    verdict = judge(states, res, settle_s=3.0)
    # measured (seed 3): every position inside 3 sigma, mean error 0.42 m, max 0.85 m
    assert verdict.n > 4000 and verdict.inside_3sigma >= 0.95 and verdict.max_error_m < 1.0, verdict
    settled = [s for s in states if s["time"] >= 3.0]
    tilt, yaw = _attitude_errors_deg(settled, res.truth, 1000.0, int(res.imu.seq[0]))
    yaw_std_deg = np.degrees([s["std"][8] for s in settled])
    # measured (seed 3): tilt within 2.9 deg; the heading of a gyro-free INS on a straight line is not observable
    # from GPS (no turns): its error (up to 32 deg) stays within the 3 sigma the filter states (7 to 14 deg)
    assert tilt.max() < 4.0, tilt.max()
    assert np.mean(yaw <= 3.0 * yaw_std_deg) >= 0.99, (yaw.max(), yaw_std_deg.min())
