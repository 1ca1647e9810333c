"""The MAVLink source on real links: UDP and TCP sockets on loopback, a pseudo-terminal as a serial device, and
a tlog written through pymavlink; a pymavlink sender on the other end in another thread."""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import closing, contextmanager
from pathlib import Path

import pytest
from pymavlink import mavutil

from alphanav.drivers.base import LinkState
from alphanav.drivers.mavlink import (
    AngularAccelConfig,
    GpsConfig,
    ImuConfig,
    LinkConfig,
    MavlinkConfig,
    MavlinkSource,
    SigningConfig,
    TimeConfig,
)
from alphanav.drivers.mavlink.dialect import mavlink, new_mavlink
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce
from tests.drivers.mavlink.mavsend import KEY

N_EPOCHS = 200
GPS_EVERY = 20


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with closing(socket.socket(socket.AF_INET, kind)) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def sensors(**kw: object) -> MavlinkConfig:
    fields: dict[str, object] = {
        "imus": (ImuConfig(),),
        "angular_accels": (AngularAccelConfig(),),
        "gps": (GpsConfig(message="HIL_GPS", lever_arm_b=(0.5, 0.0, -0.2)),),
        "time": TimeConfig(offset_s=0.0),
    }
    fields.update(kw)
    return MavlinkConfig(**fields)  # type: ignore[arg-type]


def epoch_values(k: int) -> tuple[int, tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """What the simulator sends at epoch k: time_usec, specific force, angular rate, angular acceleration."""
    t = 1_000_000 + 5000 * k
    acc = (0.01 * k, -0.5 + 0.001 * k, -9.80665)
    gyro = (0.1 * math.sin(k / 10), 0.05, -0.002 * k)
    alpha = (1.0 + 0.01 * k, -2.0, 0.125 * math.cos(k / 7))
    return t, acc, gyro, alpha


def send_epochs(mav: object, n: int = N_EPOCHS, pause_s: float = 0.0005) -> None:
    """A HIL simulator: HIGHRES_IMU and ANGULAR_ACCELERATION with the same stamp, HIL_GPS now and then."""
    for k in range(n):
        t, acc, gyro, alpha = epoch_values(k)
        mav.highres_imu_send(t, *acc, *gyro, 0, 0, 0, 1013.0, 0, 0, 20.0, 0x3F, 0)  # type: ignore[attr-defined]
        mav.angular_acceleration_send(t, *alpha, 0, 0)  # type: ignore[attr-defined]
        if k % GPS_EVERY == 0:
            mav.hil_gps_send(t, 3, 473977420 + k, 85455940, 488_000, 120, 200, 0, 150, -200, 30, 0, 10, 0, 0)  # type: ignore[attr-defined]
        if pause_s:
            time.sleep(pause_s)


def check_epochs(samples: list[Sample], n: int = N_EPOCHS) -> None:
    """The samples are exactly what send_epochs sent, in SI units (float32 resolution)."""
    forces = [s for s in samples if isinstance(s, SpecificForce)]
    rates = [s for s in samples if isinstance(s, AngularRate)]
    alphas = [s for s in samples if isinstance(s, AngularAcceleration)]
    fixes = [s for s in samples if isinstance(s, GpsFix)]
    assert (len(forces), len(rates), len(alphas), len(fixes)) == (n, n, n, (n + GPS_EVERY - 1) // GPS_EVERY)
    for k in range(n):
        t, acc, gyro, alpha = epoch_values(k)
        assert forces[k].f_ib_b == tuple(map(f32, acc))
        assert rates[k].omega_ib_b == tuple(map(f32, gyro))
        assert alphas[k].alpha_ib_b == tuple(map(f32, alpha))
        assert forces[k].time_sensor == rates[k].time_sensor == alphas[k].time_sensor == pytest.approx(t * 1e-6)
        assert forces[k].time == pytest.approx(t * 1e-6)
    for j, fix in enumerate(fixes):
        assert fix.lat == pytest.approx(math.radians((473977420 + GPS_EVERY * j) * 1e-7), abs=1e-13)
        assert fix.v_eb_n == pytest.approx((1.5, -2.0, 0.3))
        assert fix.lever_arm_b == (0.5, 0.0, -0.2)


def poll_until(src: MavlinkSource, done: Callable[[list[Sample]], bool], timeout_s: float = 10.0) -> list[Sample]:
    samples: list[Sample] = []
    deadline = time.monotonic() + timeout_s
    while not done(samples) and time.monotonic() < deadline:
        samples += src.poll(0.05)
    return samples


def n_samples(n: int) -> Callable[[list[Sample]], bool]:
    return lambda samples: len(samples) >= n


EXPECTED = 3 * N_EPOCHS + N_EPOCHS // GPS_EVERY


@contextmanager
def sender_thread(target: Callable[[], None]) -> Iterator[None]:
    errors: list[BaseException] = []

    def run() -> None:
        try:
            target()
        except BaseException as exc:  # reported in the test thread below
            errors.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        thread.join(10.0)
    assert not errors, errors


def pymavlink_connection(url: str, **kw: object) -> object:
    """A pymavlink connection sending with the project dialect (its own parser object is of mavutil's dialect)."""
    conn = mavutil.mavlink_connection(url, source_system=1, source_component=1, **kw)
    conn.mav = new_mavlink(conn, system_id=1, component_id=1)
    return conn


# -- UDP and a tlog of the same stream -----------------------------------------------------------------------


def test_udp_live_link_and_the_tlog_of_the_same_stream_give_the_same_samples(tmp_path: Path) -> None:
    port = free_port()
    tlog = tmp_path / "sim.tlog"
    cfg = sensors(link=LinkConfig(url=f"udpin:127.0.0.1:{port}"))
    with MavlinkSource(cfg) as src:
        conn = pymavlink_connection(f"udpout:127.0.0.1:{port}")
        log = mavutil.mavlogfile(str(tlog), write=True)  # pymavlink's own tlog writer: >Q microseconds + frame

        def write(buf: bytes) -> None:  # the simulator sends each frame and logs it, as MAVProxy does
            conn.port.sendto(buf, conn.destination_addr)  # type: ignore[attr-defined]
            log.write(struct.pack(">Q", int(time.time() * 1e6)) + bytes(buf))

        mav = new_mavlink(type("W", (), {"write": staticmethod(write)})(), system_id=1, component_id=1)
        try:
            with sender_thread(lambda: send_epochs(mav)):
                live = poll_until(src, n_samples(EXPECTED))
        finally:
            log.close()
            conn.close()  # type: ignore[attr-defined]
        health = src.health()
    check_epochs(live)
    assert health.rejected == {} and health.detail["senders"]["1/1"]["lost"] == 0
    assert health.link is LinkState.UP and health.failures == 0

    replay_cfg = dataclasses.replace(cfg, link=LinkConfig(url=str(tlog)))
    with MavlinkSource(replay_cfg) as replay:
        replayed: list[Sample] = []
        while not replay.ended:
            replayed += replay.poll(0.0)
    check_epochs(replayed)

    def strip(samples: list[Sample]) -> list[Sample]:  # receive times differ: host clock vs recorded stamps
        return [dataclasses.replace(s, time_receive=0.0) for s in samples]

    assert strip(replayed) == strip(live)
    with MavlinkSource(replay_cfg) as again:  # replay is deterministic, receive times included
        twice: list[Sample] = []
        while not again.ended:
            twice += again.poll(0.0)
    assert twice == replayed


def test_udpout_link_heartbeats_tell_the_peer_where_to_send() -> None:
    with closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as peer:
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(5.0)
        port = peer.getsockname()[1]
        with MavlinkSource(sensors(link=LinkConfig(url=f"udpout:127.0.0.1:{port}"))) as src:
            src.poll(0.0)  # sends the first heartbeat and TIMESYNC request
            data, address = peer.recvfrom(1000)
            parser = mavlink.MAVLink(None)
            heard = {m.get_type() for m in parser.parse_buffer(data) or []}
            assert heard <= {"HEARTBEAT", "TIMESYNC"} and heard

            class Reply:
                @staticmethod
                def write(buf: bytes) -> None:
                    peer.sendto(buf, address)

            with sender_thread(lambda: send_epochs(new_mavlink(Reply, system_id=1, component_id=1), n=40)):
                samples = poll_until(src, n_samples(3 * 40 + 2))
    check_epochs(samples, n=40)


# -- TCP ----------------------------------------------------------------------------------------------------


def test_tcpin_link_serves_a_pymavlink_tcp_client() -> None:
    port = free_port(socket.SOCK_STREAM)
    with MavlinkSource(sensors(link=LinkConfig(url=f"tcpin:127.0.0.1:{port}"))) as src:
        conn = pymavlink_connection(f"tcp:127.0.0.1:{port}", retries=5, reconnect_delay=0.1)
        try:
            with sender_thread(lambda: send_epochs(conn.mav, pause_s=0.0002)):  # type: ignore[attr-defined]
                samples = poll_until(src, n_samples(EXPECTED))
        finally:
            conn.close()  # type: ignore[attr-defined]
        check_epochs(samples)
        # the client left: a link failure, and the listener is opened again for the next client
        poll_until(src, lambda _: src.health().failures >= 1, timeout_s=5.0)
        health = src.health()
    # a close with our heartbeats unread in its buffer reaches us as a reset
    assert "closed the connection" in health.last_error or "reset" in health.last_error


@pytest.mark.slow
def test_tcp_client_link_retries_with_back_off_until_the_server_is_up() -> None:
    port = free_port(socket.SOCK_STREAM)
    cfg = sensors(link=LinkConfig(url=f"tcp:127.0.0.1:{port}", reopen_initial_s=0.05, reopen_max_s=0.2))
    with MavlinkSource(cfg) as src:
        poll_until(src, lambda _: src.health().failures >= 3, timeout_s=5.0)
        down = src.health()
        assert down.link is LinkState.DOWN and down.opens == 0 and "refused" in down.last_error.lower()
        with closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as server:
            server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            server.bind(("127.0.0.1", port))
            server.listen(1)
            server.settimeout(5.0)
            poll_until(src, lambda _: src.health().opens >= 1, timeout_s=5.0)
            client, _ = server.accept()
            with closing(client):

                class Out:
                    @staticmethod
                    def write(buf: bytes) -> None:
                        client.sendall(buf)

                mav = new_mavlink(Out, system_id=1, component_id=1)
                send_epochs(mav, n=30, pause_s=0.0)
                samples = poll_until(src, n_samples(3 * 30 + 2))
                mav.heartbeat_send(2, 12, 0, 0, 4)
                client.sendall(b"\xfd\x09\x00\x00")  # the server dies in the middle of a frame
                poll_until(src, lambda _: src.health().detail["messages"] >= 3 * 30 + 2 + 1, timeout_s=5.0)
            poll_until(src, lambda _: src.health().link is LinkState.DOWN, timeout_s=5.0)
        health = src.health()
    check_epochs(samples, n=30)
    assert health.rejected == {"truncated": 1}  # the cut frame, counted when the connection ended
    assert health.opens == 1
    assert "closed by the peer" in health.last_error or "reset" in health.last_error


# -- serial -------------------------------------------------------------------------------------------------


def test_serial_link_on_a_pseudo_terminal() -> None:
    master, slave = os.openpty()
    try:
        cfg = sensors(link=LinkConfig(url=os.ttyname(slave), baud=921600, heartbeat_interval_s=None))
        with MavlinkSource(cfg) as src:

            class Pty:
                @staticmethod
                def write(buf: bytes) -> None:
                    os.write(master, buf)

            send_epochs(new_mavlink(Pty, system_id=1, component_id=1), n=20, pause_s=0.001)
            samples = poll_until(src, n_samples(3 * 20 + 1))
            assert src.health().link is LinkState.UP
            os.close(master)
            master = -1
            poll_until(src, lambda _: src.health().failures >= 1, timeout_s=5.0)
            health = src.health()
    finally:
        if master >= 0:
            os.close(master)
        os.close(slave)
    check_epochs(samples, n=20)
    assert health.failures >= 1 and health.last_error


def test_a_regular_file_is_not_taken_for_a_serial_device(tmp_path: Path) -> None:
    path = tmp_path / "capture.bin"
    path.write_bytes(b"\x00")
    with MavlinkSource(sensors(link=LinkConfig(url=str(path)))) as src:
        health = src.health()
    assert health.link is LinkState.DOWN and "not a serial device" in health.last_error


# -- stall, signing, time sync ------------------------------------------------------------------------------


def test_a_silent_link_is_reported_stalled_and_recovers() -> None:
    port = free_port()
    cfg = sensors(link=LinkConfig(url=f"udpin:127.0.0.1:{port}", stall_timeout_s=0.2))
    with MavlinkSource(cfg) as src, closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as tx:

        class Out:
            @staticmethod
            def write(buf: bytes) -> None:
                tx.sendto(buf, ("127.0.0.1", port))

        mav = new_mavlink(Out, system_id=1, component_id=1)
        mav.heartbeat_send(2, 12, 0, 0, 4)
        poll_until(src, lambda _: src.health().detail["messages"] >= 1, timeout_s=5.0)
        assert src.health().link is not LinkState.STALLED
        poll_until(src, lambda _: src.health().link is LinkState.STALLED, timeout_s=5.0)
        assert src.health().stalls == 1
        mav.heartbeat_send(2, 12, 0, 0, 4)
        poll_until(src, lambda _: src.health().link is not LinkState.STALLED, timeout_s=5.0)
        health = src.health()
    assert health.stalls == 1 and health.link is not LinkState.STALLED


def test_signed_live_link_accepts_the_signed_sender_and_signs_its_own_messages() -> None:
    port = free_port()
    cfg = sensors(link=LinkConfig(url=f"udpin:127.0.0.1:{port}"), signing=SigningConfig(key_hex=KEY.hex(), link_id=3))
    with MavlinkSource(cfg) as src:
        conn = pymavlink_connection(f"udpout:127.0.0.1:{port}")
        conn.setup_signing(KEY, sign_outgoing=True, link_id=1)  # type: ignore[attr-defined]
        intruder = pymavlink_connection(f"udpout:127.0.0.1:{port}")  # sends unsigned
        try:
            with sender_thread(lambda: send_epochs(conn.mav, n=50)):  # type: ignore[attr-defined]
                intruder.mav.heartbeat_send(2, 12, 0, 0, 4)  # type: ignore[attr-defined]
                samples = poll_until(src, n_samples(3 * 50 + 3))
            # what the source sent back to the sender: signed with our key, link id 3
            deadline = time.monotonic() + 5.0
            received = b""
            while time.monotonic() < deadline and not received:
                src.poll(0.05)
                received = bytes(conn.recv() or b"")  # type: ignore[attr-defined]
        finally:
            conn.close()  # type: ignore[attr-defined]
            intruder.close()  # type: ignore[attr-defined]
        health = src.health()
    check_epochs(samples, n=50)
    assert health.rejected == {"unsigned": 1}
    assert health.detail["signing"]["streams"].keys() == {"1/1/1"}
    checker = mavlink.MAVLink(None)
    checker.signing.secret_key = KEY
    msgs = checker.parse_buffer(received) or []
    assert msgs and all(m.get_signed() and m._link_id == 3 for m in msgs)


def test_timesync_round_trips_with_a_responding_autopilot() -> None:
    with closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as autopilot:
        autopilot.bind(("127.0.0.1", 0))
        autopilot.settimeout(0.05)
        port = autopilot.getsockname()[1]
        boot = time.monotonic() - 1000.0  # the autopilot clock: seconds since "boot", 1000 s ago on the host clock
        link = LinkConfig(url=f"udpout:127.0.0.1:{port}", timesync_interval_s=0.05, heartbeat_interval_s=None)
        with MavlinkSource(sensors(link=link)) as src:

            class Out:
                address: tuple[str, int] | None = None

                @staticmethod
                def write(buf: bytes) -> None:
                    assert Out.address is not None
                    autopilot.sendto(buf, Out.address)

            mav = new_mavlink(Out, system_id=1, component_id=1)
            parser = mavlink.MAVLink(None)
            deadline = time.monotonic() + 10.0
            answered = 0
            while answered < 5 and time.monotonic() < deadline:
                src.poll(0.01)
                try:
                    data, Out.address = autopilot.recvfrom(2000)
                except TimeoutError:
                    continue
                for m in parser.parse_buffer(data) or []:
                    if m.get_type() == "TIMESYNC" and m.tc1 == 0:  # answer as PX4 does: tc1 = own clock, ns
                        mav.timesync_send(int((time.monotonic() - boot) * 1e9), m.ts1)
                        answered += 1
            poll_until(src, lambda _: src.health().detail["events"].get("timesync_round_trip", 0) >= 5, timeout_s=5.0)
            clock = src.health().detail["clocks"]["1/1"]["boot"]
    assert clock["method"] == "timesync"
    assert clock["offset_s"] == pytest.approx(boot, abs=0.05)
    assert 0.0 <= clock["round_trip_s"] < 0.05
