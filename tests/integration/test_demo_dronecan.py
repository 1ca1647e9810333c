"""``alphanav run --demo dronecan-gps``: the demo with its GNSS receiver a DroneCAN node on the IMU's CAN bus; a
race of fixed length, so what the daemon reads and fuses does not depend on how fast this machine runs it."""

from __future__ import annotations

from collections import Counter

import pytest

from alphanav.drivers.dronecan.types import FIX2, message_type
from alphanav.tools.daemon.demo import CAN_SOURCE, DRONECAN_SOURCE, Demo
from alphanav.tools.sim.dronecan_out import DroneCanEncoder

from .daemon_process import daemon_process

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick

RACE_S = 3.0


def _expected() -> tuple[Counter[str], int]:
    """The DroneCAN frames of the race by the source that reads them, and its Fix2 transfers (the fixes sent)."""
    demo = Demo(race_s=RACE_S, variant="dronecan-gps")
    encoder = DroneCanEncoder(include_imu=False, auxiliary=True)
    frames = [it.item for chunk in demo.simulator.chunks(1.0) for it in encoder.encode(chunk)]
    fix2 = message_type(FIX2).data_type_id
    # a transfer's last frame has the end bit of its tail byte
    fixes = sum(1 for f in frames if (f.arbitration_id >> 8) & 0xFFFF == fix2 and f.data[-1] & 0x40)
    return Counter(demo.reader_of(f) for f in frames), fixes


def test_the_dronecan_gps_demo_reads_every_frame_and_fuses_the_fixes() -> None:
    by_reader, fixes = _expected()
    assert by_reader["-"] > 0 and fixes == 30  # Auxiliary frames go out too (nobody reads them); 10 Hz for 3 s
    # the --duration is only a hang guard: the race's end ends the run, once the sources have read all it sent
    with daemon_process("--demo", "dronecan-gps", "--race", str(RACE_S), "--duration", "300") as daemon:
        assert daemon.wait(300.0) == 0
    assert daemon.events_named("stopping")[0]["reason"] == "the simulated race is over"
    assert not daemon.events_named("demo_unread")
    final = {e["group"]: e for e in daemon.events_named("final_counters")}
    assert set(final) >= {CAN_SOURCE, DRONECAN_SOURCE, "estimator"} and "demo-mavlink" not in final
    gnss = final[DRONECAN_SOURCE]
    # every frame of the node the source reads (Fix2, NodeStatus: its kernel filters pass no Auxiliary) is read,
    # and every fix sent becomes a sample; nothing rejected, nothing left in an unfinished transfer
    assert int(gnss["frames"]) == by_reader[DRONECAN_SOURCE]
    assert int(gnss["samples.gps"]) == fixes
    assert int(gnss["rejected"]) == 0 and int(gnss["frames_pending"]) == 0
    # the only GPS of this run is the DroneCAN node's: its fixes are fused (a fix more than max_gps_delay_s late
    # would be refused, counted; here they come within the simulated receiver's latency)
    est = final["estimator"]
    assert int(est["updates.gps_position.accepted"]) >= fixes // 2
    assert int(est["updates.gps_velocity.accepted"]) >= fixes // 2
    screen = "".join(daemon.stdout)
    assert "alphanav demo: drone-race (race 3 s, dronecan-gps)" in screen and DRONECAN_SOURCE in screen
    errors = [float(x.split(" m (")[0]) for x in screen.split("vs truth    position ")[1:]]
    assert errors and max(errors) < 5.0  # metres from the simulated truth, on every screen shown
