"""Live mode over python-can's virtual bus and a real UDP socket: every frame and packet arrives, in order."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator
from pathlib import Path

import can
import cantools
import pytest

from alphanav.drivers.mavlink.generated import alphanav as mavlink
from alphanav.tools.sim import SimResult, Simulator, get_scenario, simulate
from alphanav.tools.sim.can_out import DBC_PATH, CanEncoder
from alphanav.tools.sim.live import CanLink, LiveSender, UdpLink, timed_items
from alphanav.tools.sim.mavlink_out import MavlinkEncoder
from alphanav.tools.sim.scenario_file import ScenarioFileError, load_scenario_file


def test_live_can_on_the_virtual_bus_delivers_every_frame_in_order() -> None:
    result = simulate("car-figure8", duration_s=0.5, seed=3, grade="industrial", gps_rate_hz=10.0)
    expected = [t.item for t in timed_items([result], can_encoder=CanEncoder())]
    with can.Bus(interface="virtual", channel="sim-live-test", ignore_config=True) as rx:
        sender = LiveSender(result, can_link=CanLink(channel="sim-live-test"), speed=1.0)
        t0 = time.monotonic()
        sender.start()
        assert sender.join(timeout=120.0)  # a hang guard: the frames wait in the virtual bus's unbounded queue
        elapsed = time.monotonic() - t0
        got = list(iter(lambda: rx.recv(timeout=0.0), None))
    assert sender.sent_can == len(expected) == len(got) == 3000 + 25
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(m.arbitration_id, bytes(m.data)) for m in expected]
    assert elapsed > 0.3  # paced, not dumped (0.5 s of data; loose bound for a loaded machine)
    db = cantools.database.load_file(str(DBC_PATH))
    z = [db.decode_message(m.arbitration_id, m.data) for m in got if m.arbitration_id == 259]
    assert [d["TimeStamp"] for d in z] == [k * 1000 for k in range(500)]


def test_scheduled_stamps_are_the_due_times_whatever_the_sender_thread_did() -> None:
    """With ``scheduled_stamps`` a sender that stalls (here: 0.4 s inside its simulation, on its own thread)
    changes no frame's stamp: each is the wall-clock time it was due, so receive times follow the schedule."""
    sim = Simulator("car-figure8", duration_s=0.3, seed=3, grade="industrial", gps_rate_hz=10.0)
    chunks = list(sim.chunks(0.1))
    expected = list(timed_items(chunks, can_encoder=CanEncoder()))

    def stalling() -> Iterator[SimResult]:
        for i, chunk in enumerate(chunks):
            if i == 1:
                time.sleep(0.4)  # the sender falls 0.4 s behind its schedule here
            yield chunk

    with can.Bus(interface="virtual", channel="sim-live-stamps", ignore_config=True) as rx:
        link = CanLink(channel="sim-live-stamps", scheduled_stamps=True)
        sender = LiveSender(stalling(), can_link=link, speed=2.0).start()
        assert sender.join(timeout=120.0)
        got = list(iter(lambda: rx.recv(timeout=0.0), None))
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
        (e.item.arbitration_id, bytes(e.item.data)) for e in expected
    ]
    due = [(e.time_s - expected[0].time_s) / 2.0 for e in expected]
    stamps = [m.timestamp - got[0].timestamp for m in got]
    assert max(abs(a - b) for a, b in zip(stamps, due, strict=True)) < 1e-6
    with pytest.raises(ValueError, match="scheduled_stamps needs the virtual interface"):
        LiveSender(sim, can_link=CanLink(interface="socketcan", channel="vcan0", scheduled_stamps=True))


def test_live_mavlink_over_udp_delivers_every_packet_in_order() -> None:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        # a loaded machine may read late: room for the whole burst, so the kernel drops nothing
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        rx.bind(("127.0.0.1", 0))
        rx.settimeout(10.0)
        port = rx.getsockname()[1]
        sim = Simulator("drone-race", duration_s=0.3, seed=1, grade="consumer", gps_rate_hz=10.0)
        with LiveSender(sim, udp=UdpLink(port=port), speed=1.0, chunk_s=0.1) as sender:
            parser = mavlink.MAVLink(None)
            msgs = []
            while len(msgs) < 2 * 300 + 3:
                msgs.extend(parser.parse_buffer(rx.recv(2048)) or [])
            assert sender.join(timeout=5.0)
        assert sender.sent_mavlink == len(msgs) == 603
        kinds = [m.get_type() for m in msgs]
        assert kinds.count("HIGHRES_IMU") == 300 and kinds.count("ANGULAR_ACCELERATION") == 300
        assert kinds.count("GPS_RAW_INT") == 3
        t = [m.time_usec for m in msgs if m.get_type() == "HIGHRES_IMU"]
        assert t == sorted(t) and t[:3] == [0, 1000, 2000]
    finally:
        rx.close()


def test_live_sender_stops_early_and_checks_its_arguments() -> None:
    sim = Simulator("static", duration_s=30.0, seed=0)
    sender = LiveSender(sim, can_link=CanLink(channel="sim-live-stop")).start()
    deadline = time.monotonic() + 10.0
    while sender.sent_can == 0 and time.monotonic() < deadline:  # the first chunk is being simulated
        time.sleep(0.01)
    sender.stop(timeout=5.0)
    assert not sender.running and 0 < sender.sent_can < 30 * 6000
    with pytest.raises(ValueError, match="needs a CAN link"):
        LiveSender(sim)
    with pytest.raises(ValueError, match="speed"):
        LiveSender(sim, can_link=CanLink(), speed=0.0)


def test_timed_items_merge_can_and_mavlink_in_time_order() -> None:
    sim = Simulator("car-figure8", duration_s=1.0, seed=2, grade="consumer")
    items = list(timed_items(sim.chunks(0.3), can_encoder=CanEncoder(), mavlink_encoder=MavlinkEncoder()))
    times = [it.time_s for it in items]
    assert times == sorted(times)
    n_can = sum(isinstance(it.item, can.Message) for it in items)
    assert n_can == 6 * 1000 + 5 * 10 and len(items) - n_can == 2 * 1000 + 10


EXAMPLE = Path(__file__).resolve().parents[2] / "tools" / "scenarios" / "harbour-patrol.toml"


def test_example_scenario_file_loads_and_runs() -> None:
    sc = get_scenario(str(EXAMPLE), duration_s=20.0)
    assert sc.name == "harbour-patrol" and sc.duration_s == 20.0 and sc.gps_rate_hz == 5.0
    r = simulate(sc, seed=1, grade="ideal")
    assert r.gps.time_sensor.size == 100 and r.imu.seq.size == 20_000


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('name="a"\ndescription="b"\n', "missing 'duration_s'"),
        ('name="a"\ndescription="b"\nduration_s=1\ncolour=1\n', "unknown key"),
        ('name="a"\ndescription="b"\nduration_s=1\n[[north_m]]\ntype="spiral"\n', "unknown term type"),
        ('name="a"\ndescription="b"\nduration_s=1\n[[north_m]]\ntype="sine"\namplitude=1\n', "needs 'frequency_hz'"),
        ('name="a"\ndescription="b"\nduration_s=1\n[motion]\nheading_from_velocity=true\n', "horizontal speed"),
        ('name="a"\ndescription="b"\nduration_s=1\n[[pitch_deg]]\ntype="polynomial"\ncoefficients=[89]\n', "pitch"),
        ('name="a"\ndescription="b"\nduration_s=1\ndefault_grade="military"\n', "default_grade"),
    ],
)
def test_bad_scenario_files_are_rejected_with_the_reason(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioFileError, match=message) as info:
        load_scenario_file(path)
    assert str(path) in str(info.value)
