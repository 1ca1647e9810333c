"""``alphanav replay`` with a DroneCAN GNSS: the simulated IMU from its DBC log, the fixes from a DroneCAN log
(``alphanav sim --formats dronecan``), both on the simulation's sensor clock; the GNSS fixes are fused."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from alphanav.tools import replay as replay_cmd
from alphanav.tools.daemon.output import read_states
from alphanav.tools.sim.files import write_run
from alphanav.tools.sim.simulate import Simulator

CONFIG = """\
[[can]]
source = "imu"
read = ["specific_force", "angular_acceleration", "angular_rate"]
time_policy = "sensor"

[can.bus]
interface = "virtual"
channel = "imu"

[[can]]
protocol = "dronecan"
source = "gnss"
read = ["gps"]
time_policy = "sensor"
time_offset_s = -1.0           # the simulated nodes' clocks are 1 s ahead of the sensor time

[can.bus]
interface = "virtual"
channel = "gnss"

[estimator]
mode = "AAINS"
use_gps = true

[estimator.noise]
gyro_rate_hz = 100.0

[pipeline]
publish = false
sensor_clocks_shared = true
"""


def test_replay_fuses_the_dronecan_fixes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = Simulator("car-figure8", duration_s=6.0, seed=3, rate_hz=100.0, gps_rate_hz=5.0)
    write_run(sim, tmp_path, formats=["log", "dronecan"], chunk_s=2.0)
    (tmp_path / "cfg.toml").write_text(CONFIG)
    parser = argparse.ArgumentParser()
    replay_cmd.configure(parser)
    out = tmp_path / "states.jsonl"
    args = parser.parse_args(
        ["--config", str(tmp_path / "cfg.toml"), "--can", f"imu={tmp_path / 'sim.log'}",
         "--can", f"gnss={tmp_path / 'sim_dronecan.log'}", "--out", str(out), "--no-progress"]
    )  # fmt: skip
    assert replay_cmd.run(args) == 0
    summary = capsys.readouterr().out
    assert "  gnss (can, " in summary and "samples gps 30" in summary
    gnss = summary.split("  gnss (can, ")[1].split("\n  ")[0:3]
    assert any("rejected: none" in line for line in gnss), summary
    fused = int(summary.split("updates gps_position: ")[1].split(" fused")[0])
    assert fused >= 20, summary  # the fixes after levelling and the first one
    assert len(read_states(out)) > 400
