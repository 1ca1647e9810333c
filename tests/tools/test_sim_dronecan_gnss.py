"""The simulated DroneCAN GNSS receiver of the ``dronecan-gps`` demo: its frames as the ``dronecan`` library's own
receive path reads them, as alphanav's driver decodes them, and the live sender counting them by reader."""

from __future__ import annotations

import math
import uuid

import can
import dronecan
import numpy as np

from alphanav.drivers.dronecan import DroneCanConfig, DroneCanDecoder, InputMap
from alphanav.drivers.dronecan.types import FIX2
from alphanav.estimator.samples import GpsFix
from alphanav.tools.sim import simulate
from alphanav.tools.sim.can_out import CanEncoder
from alphanav.tools.sim.dronecan_out import GNSS_NODE, NODE_CLOCK_OFFSET_US, DroneCanEncoder
from alphanav.tools.sim.live import CanLink, Frames, LiveSender


def _result():  # type: ignore[no-untyped-def]
    return simulate("car-figure8", duration_s=0.5, seed=2, grade="ideal", gps_rate_hz=10.0)


def test_the_gnss_node_sends_fix2_auxiliary_and_node_status_as_the_library_reads_them() -> None:
    result = _result()
    frames = [it.item for it in DroneCanEncoder(include_imu=False, auxiliary=True).encode(result)]
    manager = dronecan.transport.TransferManager()
    got = []
    for f in frames:
        done = manager.receive_frame(dronecan.transport.Frame(f.arbitration_id, bytes(f.data)))
        if done is not None:
            t = dronecan.transport.Transfer()
            t.from_frames(done)  # tail bytes, toggles, the multi-frame CRC: the library's checks
            got.append(t)
    names = [dronecan.get_dronecan_data_type(t.payload).full_name for t in got]
    assert names == [
        "uavcan.protocol.NodeStatus",
        *["uavcan.equipment.gnss.Fix2", "uavcan.equipment.gnss.Auxiliary"] * 5,
    ]
    assert {t.source_node_id for t in got} == {GNSS_NODE}
    aux = [t.payload for t in got if dronecan.get_dronecan_data_type(t.payload).full_name.endswith("Auxiliary")]
    assert all(a.sats_used == a.sats_visible == result.gps.num_sats and math.isnan(a.hdop) for a in aux)
    # alphanav's driver on the same frames: the simulated fixes, to Fix2's quantization (1e-8 deg, 1 mm)
    cfg = DroneCanConfig(
        gps=InputMap(message=FIX2, node_id=GNSS_NODE), specific_force=None, angular_rate=None,
        angular_acceleration=None, time_policy="sensor", time_offset_s=-NODE_CLOCK_OFFSET_US * 1e-6,
    )  # fmt: skip
    decoder = DroneCanDecoder(cfg)
    samples = decoder.decode((f, i * 1e-4) for i, f in enumerate(frames))
    assert all(isinstance(s, GpsFix) for s in samples) and len(samples) == 5
    fx = result.gps.fixes
    assert np.allclose([s.lat for s in samples], fx.lat, atol=math.radians(1e-8))
    assert np.allclose([s.height for s in samples], fx.height, atol=1e-3)
    assert np.allclose([s.time for s in samples], result.gps.time_us * 1e-6, atol=1e-9)
    health = decoder.health()
    aux_id = dronecan.TYPENAMES["uavcan.equipment.gnss.Auxiliary"].default_dtid
    aux_frames = sum(1 for f in frames if (f.arbitration_id >> 8) & 0xFFFF == aux_id)
    assert aux_frames >= 5 and health["rejected"] == 0
    assert health["ignored"] == {"unmapped_type": aux_frames}  # the Auxiliary: not read, every frame counted
    assert health["frames_consumed"] + aux_frames == len(frames)


def test_the_live_sender_counts_the_frames_of_two_encoders_by_reader() -> None:
    result = _result()
    channel = f"sim-dronecan-{uuid.uuid4().hex[:8]}"
    encoder = Frames(CanEncoder(include_gps=False), DroneCanEncoder(include_imu=False, auxiliary=True))
    n_frames = len(encoder.encode(result))
    encoder = Frames(CanEncoder(include_gps=False), DroneCanEncoder(include_imu=False, auxiliary=True))
    rx = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    try:
        sender = LiveSender(
            result, can_link=CanLink(channel=channel), speed=50.0, can_encoder=encoder,
            can_key=lambda m: "dronecan" if m.is_extended_id else "dbc",
        )  # fmt: skip
        with sender:
            assert sender.join(timeout=60.0)  # a hang guard
        seen = []
        while (m := rx.recv(0.0)) is not None:
            seen.append(m)
    finally:
        rx.shutdown()
    assert len(seen) == sender.sent_can == n_frames
    assert sender.sent_can_by["dronecan"] == sum(m.is_extended_id for m in seen) > 0
    assert sender.sent_can_by["dbc"] == sum(not m.is_extended_id for m in seen) > 0
