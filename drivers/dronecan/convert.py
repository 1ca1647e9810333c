"""Decoded DSDL messages -> the values of alphanav's samples, or the reason they are refused.

Each function takes the library's decoded value (``dronecan.transport.CompoundValue``) and returns a plain tuple
of SI values in the sensor's axes (the decoder rotates and times them), or a ``(reason, detail)`` pair: a node
sending nonsense (a negative or non-finite covariance, no fix, NaN, a latitude beyond the pole) is a counted
rejection, never a sample.

Fix2's ``covariance`` (float16[<=36], NED position m^2 then velocity (m/s)^2) comes in the lengths the DSDL
describes: 0 (unknown: refused, the estimator needs an uncertainty), 1 (one variance for everything), 2 (position,
velocity), 6 (the diagonal) or 36 (the full 6x6 matrix, of which the diagonal is read).
"""

from __future__ import annotations

import math
from typing import Any

from alphanav.estimator.samples import Vector3

DEG = math.pi / 180.0

#: Fix2.status values below a 3D fix (3).
STATUS_NO_FIX, STATUS_TIME_ONLY, STATUS_2D_FIX = 0, 1, 2
#: Fix2.mode values that change the sample's fix_type (MAVLink GPS_FIX_TYPE numbering; single and PPP: 3).
MODE_DGPS, MODE_RTK = 1, 2
SUB_MODE_RTK_FIXED = 1

Refusal = tuple[str, str]

#: A GNSS velocity component beyond this is nonsense (float32 fields saturate there when a sender packs infinity).
MAX_SPEED = 2000.0


def _finite3(v: Any) -> Vector3 | None:
    if len(v) != 3:
        return None
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
        return (x, y, z)
    return None


def _variances(cov: Any, n_axes: int) -> list[float] | str:
    """The diagonal of a float16[<=n*n] covariance (lengths 1, n, n*n), or a reason (``""`` when empty)."""
    n = len(cov)
    if n == 0:
        return ""
    if n == 1:
        diag = [float(cov[0])] * n_axes
    elif n == n_axes:
        diag = [float(c) for c in cov]
    elif n == n_axes * n_axes:
        diag = [float(cov[i * (n_axes + 1)]) for i in range(n_axes)]
    else:
        return f"{n} covariance elements (expected 1, {n_axes} or {n_axes * n_axes})"
    for d in diag:
        if not math.isfinite(d):
            return f"covariance element {d}"
        if d < 0.0:
            return f"negative variance {d}"
    return diag


def fix2(
    value: Any, *, min_status: int
) -> tuple[float, float, float, Vector3, float, float, float, int, int] | Refusal:
    """``(lat, lon, height, v_eb_n, pos_std_ne, pos_std_d, vel_std, fix_type, num_sats)`` (rad, m, m/s)."""
    status = int(value.status)
    if status < min_status:
        what = {STATUS_NO_FIX: "no fix", STATUS_TIME_ONLY: "time only", STATUS_2D_FIX: "2D fix"}[status]
        return ("no_fix", f"status {status} ({what})")
    lat_deg = value.latitude_deg_1e8 * 1e-8
    lon_deg = value.longitude_deg_1e8 * 1e-8
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        return ("out_of_range", f"latitude {lat_deg} deg, longitude {lon_deg} deg")
    v_n = _finite3(value.ned_velocity)
    if v_n is None:
        return ("not_finite", f"ned_velocity {list(value.ned_velocity)}")
    if max(abs(v_n[0]), abs(v_n[1]), abs(v_n[2])) > MAX_SPEED:
        return ("out_of_range", f"ned_velocity {list(v_n)} m/s")
    cov = value.covariance
    n = len(cov)
    if n == 2:  # one position and one velocity variance
        diag: list[float] | str = _variances([cov[0]] * 3 + [cov[1]] * 3, 6)
    else:
        diag = _variances(cov, 6)
    if isinstance(diag, str):
        return ("bad_covariance", diag or "no covariance (empty): the fix has no uncertainty")
    mode, sub_mode = int(value.mode), int(value.sub_mode)
    if status == STATUS_2D_FIX:
        fix_type = 2
    elif mode == MODE_DGPS:
        fix_type = 4
    elif mode == MODE_RTK:
        fix_type = 6 if sub_mode == SUB_MODE_RTK_FIXED else 5
    else:
        fix_type = 3
    return (
        lat_deg * DEG,
        lon_deg * DEG,
        value.height_ellipsoid_mm * 1e-3,
        v_n,
        math.sqrt(max(diag[0], diag[1])),
        math.sqrt(diag[2]),
        math.sqrt(max(diag[3], diag[4], diag[5])),
        fix_type,
        int(value.sats_used),
    )


def raw_imu(value: Any, *, integral: bool) -> tuple[Vector3, Vector3] | Refusal:
    """``(omega_ib_s rad/s, f_ib_s m/s^2)`` of a RawIMU: the integrals over the interval, or the latest samples."""
    dt = float(value.integration_interval)
    if integral and math.isfinite(dt) and dt > 0.0:
        w = _finite3(value.rate_gyro_integral)
        f = _finite3(value.accelerometer_integral)
        if w is not None:
            w = (w[0] / dt, w[1] / dt, w[2] / dt)
        if f is not None:
            f = (f[0] / dt, f[1] / dt, f[2] / dt)
    else:
        w = _finite3(value.rate_gyro_latest)
        f = _finite3(value.accelerometer_latest)
    if w is None or f is None:
        field = "rate_gyro" if w is None else "accelerometer"
        return ("not_finite", f"{field} not finite (integration_interval {dt})")
    cov = value.covariance
    if len(cov):  # the DSDL leaves the layout open; only negative or non-finite variances are refused
        bad = [float(c) for c in cov if not math.isfinite(float(c))]
        if bad:
            return ("bad_covariance", f"covariance element {bad[0]}")
        if len(cov) in (1, 6, 36):
            diag = _variances(cov, 6) if len(cov) != 1 else _variances(cov, 1)
            if isinstance(diag, str):
                return ("bad_covariance", diag)
    return w, f


def angular_acceleration(value: Any, *, version: int) -> Vector3 | Refusal:
    """``alpha_ib_s`` (rad/s^2) of an ``alphanav.ins.AngularAccelerationTriad``."""
    if int(value.version) != version:
        return ("bad_version", f"layout version {int(value.version)}, this receiver reads {version}")
    a = _finite3(value.angular_acceleration)
    if a is None:
        return ("not_finite", f"angular_acceleration {list(value.angular_acceleration)}")
    diag = _variances(value.covariance, 3)
    if isinstance(diag, str) and diag:
        return ("bad_covariance", diag)
    return a
