"""A user's DBC (tests/drivers/data/user_motorola.dbc) mapped through configuration alone, and its frames."""

from __future__ import annotations

import math
from pathlib import Path

import can

from alphanav.drivers.can import CanConfig, CanDecoder, SignalMap, SignalRef, TriadMap
from alphanav.drivers.can.decoder import load_dbc

USER_DBC = Path(__file__).with_name("data") / "user_motorola.dbc"
USER_DB = load_dbc(USER_DBC)

#: The sensor is mounted rotated 90 deg about z (its x is the body's y): C_bs maps s to b.
C_BS_YAW90 = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))


def user_signal_map() -> SignalMap:
    """Gyro in deg/s with its y axis reversed, accelerometer as floats in an FD frame, angular acceleration in
    mrad/s^2 with an offset; 4-bit counters, 12-bit millisecond clocks; single-message epochs."""

    def triad(msg: str, x: str, y: str, z: str, **kw: object) -> TriadMap:
        return TriadMap(
            x=SignalRef(message=msg, signal=x),
            y=SignalRef(message=msg, signal=y, sign=kw.pop("y_sign", 1)),  # type: ignore[arg-type]
            z=SignalRef(message=msg, signal=z),
            counter_signal="Seq",
            time_message=msg,
            time_signal="TimeMs",
            **kw,  # type: ignore[arg-type]
        )

    return SignalMap(
        angular_rate=triad("IMU_RATE", "RateX", "RateY", "RateZ", y_sign=-1, C_bs=C_BS_YAW90),
        specific_force=triad("IMU_ACC", "AccX", "AccY", "AccZ", status_message="IMU_ACC", status_signal="Health"),
        angular_acceleration=triad("ALPHA", "AlphaX", "AlphaY", "AlphaZ"),
    )


def user_config(**kwargs: object) -> CanConfig:
    return CanConfig(source="user", dbc_path=str(USER_DBC), signals=user_signal_map(), **kwargs)  # type: ignore[arg-type]


def _msg(name: str, values: dict[str, float]) -> can.Message:
    m = USER_DB.get_message_by_name(name)
    return can.Message(
        arbitration_id=m.frame_id,
        is_extended_id=m.is_extended_frame,
        is_fd=m.is_fd,
        data=m.encode(values, strict=False),
    )


def rate_frame(seq: int, time_ms: int, rate_dps: tuple[float, float, float]) -> list[can.Message]:
    x, y, z = rate_dps
    return [_msg("IMU_RATE", {"Seq": seq % 16, "TimeMs": time_ms % 4096, "RateX": x, "RateY": y, "RateZ": z})]


def acc_frame(seq: int, time_ms: int, f: tuple[float, float, float], health: int = 0) -> list[can.Message]:
    values = {"Seq": seq % 16, "Health": health, "TimeMs": time_ms % 4096, "AccX": f[0], "AccY": f[1], "AccZ": f[2]}
    return [_msg("IMU_ACC", values)]


def alpha_frame(seq: int, time_ms: int, alpha_mrad: tuple[float, float, float]) -> list[can.Message]:
    x, y, z = alpha_mrad
    return [_msg("ALPHA", {"Seq": seq % 16, "TimeMs": time_ms % 4096, "AlphaX": x, "AlphaY": y, "AlphaZ": z})]


def user_decoder() -> CanDecoder:
    """A decoder of the user's DBC through :func:`user_signal_map`."""
    return CanDecoder(user_config())


DEG = math.pi / 180.0
