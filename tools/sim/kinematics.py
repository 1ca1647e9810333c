"""The truth: a trajectory on the WGS84 Earth and what ideal sensors on it measure, all exact derivatives.

The scenario gives smooth curves of position in local metres (north, east, down from the start) and of the
attitude (roll, pitch, yaw, or a heading that follows the velocity with roll and pitch from the dynamics).
Position maps onto the ellipsoid *linearly* (a local-level mapping)::

    lat = lat0 + north / (R_M(lat0) + h0),   lon = lon0 + east / ((R_N(lat0) + h0) cos lat0),   h = h0 - down

and the velocity is then *defined* from the exact derivatives of lat, lon, h (eq. 1 of the paper, inverted)::

    v_N = (R_M(lat) + h) dlat/dt,   v_E = (R_N(lat) + h) cos(lat) dlon/dt,   v_D = -dh/dt

so the position derivative relations hold to rounding error (not to an integration tolerance). Every other
quantity follows from exact time derivatives (:mod:`.jet`), with the estimator's earth model
(:mod:`estimator.earth`: radii, normal gravity pointing down, Earth rate) and conventions (NED, FRD, ``C_nb``
maps body to NED, ``q_nb`` scalar first):

- specific force ``f_ib_b = C_bn (dv_eb_n/dt - g_n + (2 omega_ie_n + omega_en_n) x v_eb_n)``
- angular rate ``omega_ib_b = omega_nb_b + C_bn (omega_ie_n + omega_en_n)``, with ``dC_nb/dt = C_nb [omega_nb_b x]``
- angular acceleration ``alpha_ib_b = d(omega_ib_b)/dt``, the derivative of the body-frame components
  (the same in b and i since ``omega x omega = 0``), from the jets, not by differencing.

The transport rate is written ``omega_en_n = [dlon/dt cos lat, -dlat/dt, -dlon/dt sin lat]``, which is
:func:`estimator.earth.omega_en_n` with the velocity substituted (identical in exact arithmetic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from alphanav.estimator import earth

from . import jet as J  # noqa: N812 (J for jet functions, as np for numpy)
from .curves import Channel, channel_jet, channel_span_s
from .jet import Array, Jet

#: Derivatives of the position channels carried: four (jerk's derivative) feed the angular acceleration of a
#: vehicle whose roll follows its lateral acceleration.
_POSITION_ORDER = 4
#: Pitch beyond this (rad) makes the roll-pitch-yaw attitude curves singular; scenarios must stay below it.
MAX_PITCH = math.radians(85.0)


@dataclass(frozen=True)
class Start:
    """Start position of a trajectory (configuration units at the edge; properties in rad).

    The default is the Technion, Haifa (the paper's authors), 200 m above the ellipsoid.
    """

    lat_deg: float = 32.7767
    lon_deg: float = 35.0231
    height_m: float = 200.0

    def __post_init__(self) -> None:
        if not -89.0 <= self.lat_deg <= 89.0:
            raise ValueError(
                f"Start.lat_deg must be within +-89 deg (NED is singular at the poles), got {self.lat_deg}"
            )
        if not -180.0 <= self.lon_deg <= 360.0:
            raise ValueError(f"Start.lon_deg must be within -180..360 deg, got {self.lon_deg}")
        if not -1000.0 <= self.height_m <= 100_000.0:
            raise ValueError(f"Start.height_m must be within -1000..100000 m, got {self.height_m}")

    @property
    def lat(self) -> float:
        return math.radians(self.lat_deg)

    @property
    def lon(self) -> float:
        return math.radians(self.lon_deg)


@dataclass(frozen=True)
class Motion:
    """The curves of a scenario: position in metres from the start, attitude in rad.

    Attributes
    ----------
    north_m, east_m, down_m : Channel
        Position offset from the start along the start's NED axes, m (mapped onto the ellipsoid linearly).
    roll, pitch, yaw : Channel
        Attitude curves, rad (z-y-x Euler angles of ``C_nb``). With ``heading_from_velocity`` these are *added*
        to the attitude the vehicle model gives.
    heading_from_velocity : bool
        Yaw follows the horizontal velocity (``atan2(v_E, v_N)``): a car. The horizontal speed must never be 0.
    roll_rad_per_lateral_mps2, pitch_rad_per_longitudinal_mps2 : float
        Body roll per lateral acceleration and pitch per longitudinal acceleration, rad per m/s^2 (a car leans
        out of a turn: negative roll gain; dives when braking: positive pitch gain). Only with
        ``heading_from_velocity``.
    pitch_from_grade : bool
        Pitch follows the slope of the path (``atan2(-v_D, horizontal speed)``). Only with
        ``heading_from_velocity``.
    """

    north_m: Channel = ()
    east_m: Channel = ()
    down_m: Channel = ()
    roll: Channel = ()
    pitch: Channel = ()
    yaw: Channel = ()
    heading_from_velocity: bool = False
    roll_rad_per_lateral_mps2: float = 0.0
    pitch_rad_per_longitudinal_mps2: float = 0.0
    pitch_from_grade: bool = False

    def span_s(self) -> tuple[float, float]:
        """Time span over which every channel is defined."""
        lo, hi = -math.inf, math.inf
        for ch in (self.north_m, self.east_m, self.down_m, self.roll, self.pitch, self.yaw):
            a, b = channel_span_s(ch)
            lo, hi = max(lo, a), min(hi, b)
        return lo, hi


@dataclass(frozen=True)
class Truth:
    """The true state and the ideal sensor outputs at N times (arrays, SI units, conventions of the estimator).

    Attributes
    ----------
    time : ndarray, shape (N,)
        s from the start of the simulation.
    lat, lon, h : ndarray, shape (N,)
        rad, rad, m above the ellipsoid.
    v_eb_n, a_eb_n : ndarray, shape (N, 3)
        Velocity over the Earth and its time derivative, NED, m/s and m/s^2.
    q_nb : ndarray, shape (N, 4)
        Attitude, scalar first, ``w >= 0``.
    C_nb : ndarray, shape (N, 3, 3)
    euler : ndarray, shape (N, 3)
        Roll, pitch, yaw, rad (roll and yaw wrapped to (-pi, pi]).
    omega_nb_b, omega_ib_b : ndarray, shape (N, 3)
        Body rate relative to NED and to inertial space, rad/s, body.
    alpha_ib_b : ndarray, shape (N, 3)
        Angular acceleration, rad/s^2, body.
    f_ib_b : ndarray, shape (N, 3)
        Specific force, m/s^2, body.
    gravity : ndarray, shape (N,)
        Normal gravity magnitude used (down), m/s^2.
    """

    time: Array
    lat: Array
    lon: Array
    h: Array
    v_eb_n: Array
    a_eb_n: Array
    q_nb: Array
    C_nb: Array
    euler: Array
    omega_nb_b: Array
    omega_ib_b: Array
    alpha_ib_b: Array
    f_ib_b: Array
    gravity: Array


class Trajectory:
    """A scenario's motion placed at a start position: evaluates the truth at any times.

    Parameters
    ----------
    motion : Motion
    start : Start
    """

    def __init__(self, motion: Motion, start: Start) -> None:
        self.motion = motion
        self.start = start
        r_m0, r_n0 = earth.radii(start.lat)
        self._rad_per_m_north = 1.0 / (r_m0 + start.height_m)
        self._rad_per_m_east = 1.0 / ((r_n0 + start.height_m) * math.cos(start.lat))

    def evaluate(self, t: Array) -> Truth:
        """The truth at times ``t`` (s, shape (N,)); see the module docstring for the relations it satisfies."""
        t = np.asarray(t, dtype=float)
        lo, hi = self.motion.span_s()
        if t.size and (t.min() < lo - 1e-9 or t.max() > hi + 1e-9):
            raise ValueError(f"the scenario is defined for {lo}..{hi} s only, asked for {t.min()}..{t.max()} s")
        m = self.motion
        K = _POSITION_ORDER
        lat = self.start.lat + channel_jet(m.north_m, t, K) * self._rad_per_m_north
        lon = self.start.lon + channel_jet(m.east_m, t, K) * self._rad_per_m_east
        h = self.start.height_m - channel_jet(m.down_m, t, K)

        slat, clat = J.sin_cos(lat)
        # WGS84 radii of curvature as jets (the same formulas as estimator.earth.radii)
        w = J.sqrt(1.0 - earth.E2 * slat * slat)
        r_n = earth.A / w
        r_m = r_n * r_n * r_n * ((1.0 - earth.E2) / (earth.A * earth.A))
        dlat, dlon, dh = lat.derivative(), lon.derivative(), h.derivative()
        v_n = J.stack([(r_m + h) * dlat, (r_n + h) * clat * dlon, -dh])  # order 3
        a_n = v_n.derivative()  # order 2

        zero = Jet.constant(np.zeros(t.shape), K)
        omega_ie_n = J.stack([earth.OMEGA_IE * clat, zero, -earth.OMEGA_IE * slat])
        omega_en_n = J.stack([dlon * clat, -dlat, -dlon * slat])

        roll, pitch, yaw = self._attitude(t, v_n, a_n)
        if t.size and np.max(np.abs(pitch.value)) > MAX_PITCH:
            i = int(np.argmax(np.abs(pitch.value)))
            raise ValueError(
                f"pitch reaches {math.degrees(pitch.value[i]):.1f} deg at t={t[i]:.3f} s; "
                f"the roll-pitch-yaw attitude is only allowed within +-{math.degrees(MAX_PITCH):.0f} deg"
            )
        C_nb = _euler_dcm(roll, pitch, yaw)  # order 2
        sr, cr = J.sin_cos(roll.truncate(1))
        sp, cp = J.sin_cos(pitch.truncate(1))
        dr, dp, dy = roll.derivative(), pitch.derivative(), yaw.derivative()
        # body rate relative to NED from the Euler-angle rates (z-y-x), so that dC_nb/dt = C_nb [omega_nb_b x]
        omega_nb_b = J.stack([dr - dy * sp, dp * cr + dy * sr * cp, dy * cr * cp - dp * sr])
        C_bn = J.transpose(C_nb)
        omega_ib_b = omega_nb_b + J.matvec(C_bn, omega_ie_n + omega_en_n)  # order 1: value and derivative

        gravity = np.fromiter(
            (earth.gravity_magnitude(a, b) for a, b in zip(lat.value, h.value, strict=True)), float, t.size
        )
        g_n = np.zeros((3, t.size))
        g_n[2] = gravity
        coriolis = J.cross(2.0 * omega_ie_n + omega_en_n, v_n).value
        f_n = a_n.value - g_n + coriolis
        f_ib_b = np.einsum("ij...,j...->i...", C_bn.value, f_n)

        euler = np.stack([roll.value, pitch.value, yaw.value], axis=1)
        euler[:, 0::2] = np.angle(np.exp(1j * euler[:, 0::2]))  # roll and yaw wrapped to (-pi, pi]
        q = Rotation.from_euler("ZYX", euler[:, ::-1]).as_quat(scalar_first=True)
        q[q[:, 0] < 0.0] *= -1.0
        return Truth(
            time=t,
            lat=lat.value.copy(),
            lon=lon.value.copy(),
            h=h.value.copy(),
            v_eb_n=v_n.value.T.copy(),
            a_eb_n=a_n.value.T.copy(),
            q_nb=q,
            C_nb=np.moveaxis(C_nb.value, -1, 0).copy(),
            euler=euler,
            omega_nb_b=omega_nb_b.value.T.copy(),
            omega_ib_b=omega_ib_b.value.T.copy(),
            alpha_ib_b=omega_ib_b.data[1].T.copy(),
            f_ib_b=f_ib_b.T.copy(),
            gravity=gravity,
        )

    def _attitude(self, t: Array, v_n: Jet, a_n: Jet) -> tuple[Jet, Jet, Jet]:
        """Roll, pitch, yaw jets of order 2 (the angular acceleration needs their second derivatives)."""
        m = self.motion
        roll, pitch, yaw = (channel_jet(ch, t, 2) for ch in (m.roll, m.pitch, m.yaw))
        if not m.heading_from_velocity:
            return roll, pitch, yaw
        vn, ve, vd = v_n[0], v_n[1], v_n[2]
        speed_h = np.hypot(vn.value, ve.value)
        if t.size and speed_h.min() < 1e-3:
            i = int(np.argmin(speed_h))
            raise ValueError(
                f"the heading follows the velocity, but the horizontal speed is {speed_h[i]:.2g} m/s at "
                f"t={t[i]:.3f} s (it must stay above 1 mm/s)"
            )
        course = J.atan2(ve, vn).truncate(2)
        yaw = yaw + course
        if m.roll_rad_per_lateral_mps2 or m.pitch_rad_per_longitudinal_mps2:
            sc, cc = J.sin_cos(course)
            an, ae = a_n[0].truncate(2), a_n[1].truncate(2)
            lateral = ae * cc - an * sc  # towards the right of the course (centripetal in a right turn)
            longitudinal = an * cc + ae * sc
            roll = roll + m.roll_rad_per_lateral_mps2 * lateral
            pitch = pitch + m.pitch_rad_per_longitudinal_mps2 * longitudinal
        if m.pitch_from_grade:
            pitch = pitch + J.atan2(-vd, J.sqrt(vn * vn + ve * ve)).truncate(2)
        return roll, pitch, yaw


def _euler_dcm(roll: Jet, pitch: Jet, yaw: Jet) -> Jet:
    """``C_nb`` of z-y-x Euler angles as a matrix jet (the formula of :func:`estimator.rotation.euler_to_dcm`)."""
    sr, cr = J.sin_cos(roll)
    sp, cp = J.sin_cos(pitch)
    sy, cy = J.sin_cos(yaw)
    rows = [
        J.stack([cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy]),
        J.stack([cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy]),
        J.stack([-sp, sr * cp, cr * cp]),
    ]
    return J.stack(rows)
