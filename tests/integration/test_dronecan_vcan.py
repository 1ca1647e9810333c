"""The DroneCAN driver on a real SocketCAN ``vcan0``: a ``dronecan`` library node (its python-can driver on
socketcan, in its own thread) publishes Fix2, RawIMU and NodeStatus; alphanav's live source reads them, with its
kernel receive filters; ``candump -L`` records the same traffic and the replay of that log gives the same samples.

Runs inside the VM of ``tools/vcan_vm.py``:

    python -m alphanav.tools.vcan_vm -- .venv/bin/python -m pytest -m vcan -p no:hypothesispytest \
        tests/integration/test_dronecan_vcan.py
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from alphanav.drivers.can.config import BusConfig
from alphanav.drivers.dronecan import DroneCanConfig, open_replay, open_source
from alphanav.estimator.samples import AngularRate, GpsFix, Sample, SpecificForce
from tests.drivers.dronecan.peer import LibraryNode, fix2, node_status, raw_imu
from tests.integration.test_can_vcan import CHANNEL, vcan0  # noqa: F401 (the fixture: vcan0 up, or skip)

pytestmark = [
    pytest.mark.vcan,
    pytest.mark.filterwarnings("ignore:The .bustype. argument is deprecated:DeprecationWarning"),
]


@pytest.fixture(scope="module", autouse=True)
def candump() -> None:
    """Besides vcan0 (the CAN vcan tests' fixture), candump and stdbuf record the traffic."""
    for tool in ("candump", "stdbuf"):
        if shutil.which(tool) is None:
            pytest.fail(f"{tool} is missing: apt-get install can-utils coreutils")


def _poll_until(src: object, n: int) -> list[Sample]:
    out: list[Sample] = []
    end = time.monotonic() + 30.0
    while len(out) < n and time.monotonic() < end:
        out.extend(src.poll(0.05))  # type: ignore[attr-defined]
    return out


def _until_recorded(log: Path) -> None:
    """Send a marker frame until candump has recorded one: then its socket is bound (standard id: ignored)."""
    end = time.monotonic() + 30.0
    while "7FF#" not in log.read_text() and time.monotonic() < end:
        subprocess.run(["cansend", CHANNEL, "7FF#00"], check=True, timeout=10)
        time.sleep(0.05)
    assert "7FF#" in log.read_text(), "candump recorded nothing"


def _until_recorded_all(log: Path, frames: int) -> None:
    """Until candump has written ``frames`` frames besides its markers (what the live source read): candump is
    another process, which on the loaded emulated CPU may still be behind when the source is done. A hang guard
    only: a recording that lost frames never gets there, and the comparison below fails."""
    end = time.monotonic() + 120.0
    while time.monotonic() < end:
        lines = [line.split() for line in log.read_text().splitlines()]
        if sum(1 for f in lines if len(f) == 3 and not f[2].startswith("7FF#")) >= frames:
            return
        time.sleep(0.05)


def test_library_node_on_vcan0_live_and_candump_replay(tmp_path: Path) -> None:
    # The node sends everything before the source reads (one thread): about 330 frames queue in the socket, more
    # than the kernel's default receive buffer holds (its drops are counted as kernel_overflow): give it room.
    bus = BusConfig(interface="socketcan", channel=CHANNEL, receive_buffer_bytes=4 << 20)
    cfg = DroneCanConfig(source="uav", bus=bus, time_policy="sensor")
    messages: list[object] = [node_status(uptime_sec=1, health=0, mode=0)]
    for k in range(25):
        usec = 3_000_000 + 20_000 * k
        messages.append(
            fix2(
                timestamp_usec=usec,
                latitude_deg_1e8=3_200_000_000 + 1000 * k,
                longitude_deg_1e8=3_480_000_000,
                height_ellipsoid_mm=5000 + k,
                ned_velocity=[1.0, 0.5, -0.25],
                status=3,
                sats_used=14,
                covariance=[1.0, 1.0, 2.25, 0.04, 0.04, 0.09],
            )
        )
        messages.append(
            raw_imu(
                timestamp_usec=usec + 100,
                integration_interval=0.02,
                rate_gyro_integral=[0.001 * k, -0.002, 0.0005],
                accelerometer_integral=[0.0, 0.01, -0.1962],
            )
        )
    log = tmp_path / "dronecan.log"
    with log.open("w") as out:
        # line-buffered: the marker shows in the file as soon as candump has it (stdio buffers a file fully)
        # with a 4 MiB receive buffer too: the node's burst would not fit the default one if candump lags
        dump = subprocess.Popen(["stdbuf", "-oL", "candump", "-L", "-r", str(4 << 20), CHANNEL], stdout=out)
    try:
        _until_recorded(log)
        with open_source(cfg) as src, LibraryNode(interface="socketcan", channel=CHANNEL, node_id=33) as node:
            node.broadcast(messages)
            live = _poll_until(src, 75)
            health = src.health()
        _until_recorded_all(log, health.frames)
    finally:
        dump.send_signal(signal.SIGINT)
        dump.wait(timeout=10)
    assert health.counts["kernel_dropped"] == 0, health.rejected_detail
    assert len(live) == 75
    gps = [s for s in live if isinstance(s, GpsFix)]
    assert [round(s.height * 1000) for s in gps] == [5000 + k for k in range(25)]
    assert all(s.time_sensor == s.time for s in live)
    assert len([s for s in live if isinstance(s, AngularRate)]) == 25
    assert len([s for s in live if isinstance(s, SpecificForce)]) == 25
    assert health.rejected_total == 0 and health.frames == health.detail["frames_consumed"]
    assert health.detail["nodes"]["33"]["statuses"] >= 1  # type: ignore[index]
    with open_replay(log, cfg) as replay:
        replayed = list(replay)
    assert [(type(s), s.time, s.seq) for s in replayed] == [(type(s), s.time, s.seq) for s in live]
