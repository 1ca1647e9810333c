"""Heading from GPS velocity in motion: a Gaussian sum of small yaw EKFs, for alignment and recovery in motion.

The idea is PX4 EKF2's emergency yaw estimator (``EKFGSF_yaw``): a bank of ``n_models`` small filters, each with
its own attitude reference (a complementary-filter AHRS: angular rate integrated, tilt pulled towards the
accelerometer's gravity direction) and a 3-state EKF ``[v_N, v_E, yaw]`` that integrates the horizontal specific
force rotated by its own attitude and fuses GPS velocity. The models start with yaws spread evenly over 360 deg;
each one's weight is multiplied by the Gaussian likelihood of its velocity innovation, so the models whose yaw
makes the integrated accelerations agree with the GPS velocity win. The composite yaw is the weighted circular
mean, its variance the weighted spread plus the models' own variances.

Written from the published description, with two changes for a vehicle that may start (and tilt) while it
accelerates: the accelerometer's tilt reference is corrected by the GPS acceleration (along and across the
track, taken into each model's body axes through its tilt only, the vehicle assumed to head along its track),
where PX4 corrects the centripetal acceleration only, from the airspeed of a fixed wing; and the tilt is levelled
once the GPS acceleration is known, with that acceleration taken out (PX4 waits for a specific force near 1 g).

Measured (tests/estimator/test_yaw_gsf.py): a car started mid-figure-eight at any heading, industrial sensors:
converged within 20 s, heading error below 6 deg after it; a racing drone with flips (consumer sensors): converged
79 % of the time after 10 s, median error 5.9 deg (its tilt is 5-10 deg off in 3 g turns). Good enough to reset
an estimator that then refines the heading itself, which is what it is for.

Why this and not ArduPilot EKF3's in-flight yaw alignment: EKF3 takes the yaw from the GPS course over ground
(``realignYawGPS``), which assumes the vehicle moves along its nose: true for a plane or a car without slip, false
for a multirotor, which moves in any direction. The Gaussian sum needs no such assumption, only accelerations
(any turn or change of speed); it is blind at constant velocity, where the estimator keeps its own heading.

All inputs SI, frames as in the package docstring: ``omega_ib_b`` (rad/s, body), ``f_ib_b`` (m/s^2, body),
``v_eb_n`` (m/s, NED). numpy only; deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .rotation import dcm_to_quat, euler_to_dcm

Array = NDArray[np.float64]

G0 = 9.80665


@dataclass(frozen=True, slots=True)
class YawGsfConfig:
    """Tuning of :class:`YawGsf` (PX4's defaults where it has one)."""

    #: Number of models in the bank (PX4: 5).
    n_models: int = 5
    #: AHRS tilt correction gain, 1/s (PX4: 0.2): the tilt converges with a time constant of about 5 s.
    tilt_gain: float = 0.2
    #: AHRS gyro bias learning gain, 1/s^2 (PX4: 0.04), used below ``bias_learn_below_rps`` of turn rate.
    gyro_bias_gain: float = 0.04
    bias_learn_below_rps: float = math.radians(10.0)
    gyro_bias_limit_rps: float = 0.05
    #: Horizontal specific-force noise of the velocity prediction, m/s^2 (PX4: 2, doubled on the ground).
    accel_noise_mps2: float = 2.0
    #: Angular-rate noise of the yaw prediction, rad/s (PX4: 0.1).
    gyro_noise_rps: float = 0.1
    #: Take the GPS acceleration out of the accelerometer's tilt reference assuming the vehicle heads along its
    #: track (see :meth:`YawGsf.predict`); false: no correction (PX4's multirotor behaviour).
    forward_motion: bool = True
    #: Time constant of the low-pass filter of the GPS acceleration, s.
    accel_filter_s: float = 0.5
    #: GPS velocity accuracy floor, m/s.
    min_vel_std_mps: float = 0.01
    #: Innovations are clipped to this many sigma before the correction (PX4: 5).
    innovation_clip_sigma: float = 5.0
    #: The yaw counts as known below this 1-sigma, rad (PX4's EKFGSF_YAW_ERR_MAX: 15 deg).
    converged_std_rad: float = math.radians(15.0)

    def __post_init__(self) -> None:
        if self.n_models < 2:
            raise ValueError("YawGsfConfig.n_models must be >= 2")


def _wrap(a: Array | float) -> Array:
    return np.asarray((np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi)


def _yaw_of(C: Array) -> Array:
    """Yaw (rad) of each rotation ``C_nb`` (shape (n, 3, 3)) as the heading of its body x axis, falling back to
    the body y axis near +-90 deg pitch (a projection that has no gimbal lock)."""
    yaw_x = np.arctan2(C[:, 1, 0], C[:, 0, 0])
    yaw_y = np.arctan2(-C[:, 0, 1], C[:, 1, 1])
    steep = np.abs(C[:, 2, 0]) > 0.9
    return np.where(steep, yaw_y, yaw_x)


def _rotate_yaw(C: Array, dyaw: Array) -> Array:
    """``Rz(dyaw) @ C`` for each model: a rotation about the navigation frame's down axis."""
    c, s = np.cos(dyaw), np.sin(dyaw)
    out = C.copy()
    out[:, 0, :] = c[:, None] * C[:, 0, :] - s[:, None] * C[:, 1, :]
    out[:, 1, :] = s[:, None] * C[:, 0, :] + c[:, None] * C[:, 1, :]
    return out


def _renormalize(C: Array) -> Array:
    """Orthonormalize each rotation through its polar decomposition (SVD), deterministic and exact."""
    U, _, Vt = np.linalg.svd(C)
    return np.asarray(U @ Vt)


class YawGsf:
    """The Gaussian sum of yaw EKFs.

    Feed :meth:`predict` every IMU step (or accumulated steps, 100 Hz is plenty) and :meth:`fuse_velocity` every
    GPS velocity; read :attr:`yaw`, :attr:`yaw_std` and :meth:`attitude` once :attr:`converged`.

    The models' AHRSs differ by a rotation about the navigation frame's down axis only: they start with one tilt,
    their tilt corrections see the same down axis and (with the kinematic acceleration taken out through the tilt
    alone) the same gravity, and every yaw update turns one about the down axis. So one AHRS ``C0`` is integrated
    and model i's attitude is ``Rz(psi_i) C0`` (what PX4 integrates five times is the same to rounding).

    Parameters
    ----------
    config : YawGsfConfig, optional
    """

    def __init__(self, config: YawGsfConfig | None = None) -> None:
        self.config = config or YawGsfConfig()
        n = self.config.n_models
        self._n = n
        self._C0 = np.eye(3)  # the reference AHRS attitude C_nb
        self._psi = np.zeros(n)  # model i: Rz(psi_i) C0
        self.gyro_bias_b = np.zeros(3)  # the AHRS's gyro bias estimate, rad/s
        self.X = np.zeros((n, 3))  # v_N, v_E, yaw
        self.P = np.zeros((n, 3, 3))
        self.weights = np.full(n, 1.0 / n)
        self._accel_model = np.zeros((n, 2))  # each model's latest horizontal acceleration, m/s^2
        self._f_lpf: Array | None = None
        self._tilt_aligned = False
        self._vel_started = False
        self._steps = 0
        self._t_prev: float | None = None
        self._v_prev: Array | None = None
        # the GPS acceleration over the Earth along the track, across it (to the right) and down, m/s^2, low-pass
        self._accel_track = np.zeros(3)
        self._track_valid = False
        self.yaw = 0.0
        self.yaw_var = math.inf
        #: Times the bank collapsed (every weight at its floor) and started again.
        self.resets = 0

    # ------------------------------------------------------------------ state
    @property
    def C_nb(self) -> Array:
        """Each model's AHRS attitude, shape (n, 3, 3)."""
        return _rotate_yaw(np.broadcast_to(self._C0, (self._n, 3, 3)), self._psi)

    @property
    def yaw_std(self) -> float:
        """1-sigma of the composite yaw, rad (inf before the velocity fusion started)."""
        return math.sqrt(self.yaw_var)

    @property
    def converged(self) -> bool:
        """The composite yaw is known to ``converged_std_rad``."""
        return self._vel_started and self.yaw_var < self.config.converged_std_rad**2

    def attitude(self) -> tuple[float, float, float, float]:
        """``q_nb`` of the AHRS with its yaw replaced by the composite yaw."""
        C = self._C0[None]
        C = _rotate_yaw(C, _wrap(np.array([self.yaw]) - _yaw_of(C)))[0]
        w, x, y, z = dcm_to_quat(C)
        return (w, x, y, z)

    def reset(self) -> None:
        """Forget the yaw (the tilt stays): the velocity fusion starts again from evenly spread yaws."""
        self._vel_started = False
        self.yaw_var = math.inf

    # ------------------------------------------------------------------ prediction
    def predict(
        self, omega_ib_b: Array | tuple[float, float, float], f_ib_b: Array | tuple[float, float, float], dt: float
    ) -> None:
        """Propagate every model over ``dt`` (s) with the mean angular rate (rad/s) and specific force (m/s^2)
        of the step, body frame."""
        if not dt > 0.0:
            return
        cfg = self.config
        w = np.asarray(omega_ib_b, dtype=float)
        f = np.asarray(f_ib_b, dtype=float)
        k_lpf = min(10.0 * dt * cfg.tilt_gain, 1.0)  # vibration filter, 1/10 of the tilt time constant
        self._f_lpf = f.copy() if self._f_lpf is None else self._f_lpf + k_lpf * (f - self._f_lpf)
        if not self._tilt_aligned:
            if not self._track_valid:
                return  # wait for the GPS acceleration: a level start in a turn can be tens of degrees off
            self._align_tilt(self._f_lpf)
        # the gravity direction the accelerometer sees, once the kinematic acceleration is taken out. GPS gives
        # that acceleration in a level frame along the track (along, across, down); a vehicle heading along its
        # track (a car, a plane, a racing drone) has it in body axes as C_bn Rz(yaw) a_track: it depends on the
        # tilt only, not on the yaw. (Rotating the GPS acceleration by each model's full attitude instead lets the
        # tilt absorb the model's yaw error, and every model's velocity then agrees with GPS: the bank could no
        # longer tell the yaws apart.)
        C = self._C0
        grav_b = self._f_lpf
        if cfg.forward_motion:
            yaw0 = math.atan2(C[1, 0], C[0, 0]) if abs(C[2, 0]) <= 0.9 else math.atan2(-C[0, 1], C[1, 1])
            at = self._accel_track
            cy, sy = math.cos(yaw0), math.sin(yaw0)
            a_n = np.array([cy * at[0] - sy * at[1], sy * at[0] + cy * at[1], at[2]])
            grav_b = grav_b - C.T @ a_n  # points up (minus gravity), body
        gx, gy, gz = grav_b.tolist()
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        dx, dy, dz = C[2].tolist()  # the navigation down axis in body: the third row of C_nb
        gain = cfg.tilt_gain * (1.0 - min(2.0 * abs(norm - G0) / G0, 1.0)) ** 2 / max(norm, 1e-6)
        # a rate correction that turns the predicted down axis onto the measured one, -grav_b / |grav_b|: the
        # body-frame down axis moves as d(down_b)/dt = down_b x omega, so omega = down_b x grav_b turns it there
        corr = np.array([dy * gz - dz * gy, dz * gx - dx * gz, dx * gy - dy * gx]) * gain
        if float(np.linalg.norm(w)) < cfg.bias_learn_below_rps:
            lim = cfg.gyro_bias_limit_rps
            self.gyro_bias_b = np.clip(self.gyro_bias_b - corr * (cfg.gyro_bias_gain * dt), -lim, lim)
        tx, ty, tz = ((w - self.gyro_bias_b + corr) * dt).tolist()
        C = C @ _rotation(tx, ty, tz)  # exact for a flip's 0.3 rad per 10 ms step
        self._steps += 1
        if self._steps % 64 == 0:  # only rounding to remove: the steps are exact rotations
            C = _renormalize(C[None])[0]
        self._C0 = C
        if not self._vel_started:
            return
        # the EKFs: velocity integrates the horizontal specific force in each model's frame; yaw follows the AHRS
        v0 = C @ (f * dt)  # the reference AHRS's NED delta velocity; model i's is Rz(psi_i) of it
        c, s = np.cos(self._psi), np.sin(self._psi)
        dvn = c * v0[0] - s * v0[1]
        dve = s * v0[0] + c * v0[1]
        self.X[:, 0] += dvn
        self.X[:, 1] += dve
        self._accel_model = np.stack([dvn, dve], axis=1) / dt
        yaw_c0 = float(_yaw_of(C[None])[0])
        self.X[:, 2] = _wrap(self._psi + yaw_c0)
        # P <- F P F^T + Q with F = I except F[0, 2] = -dv_E, F[1, 2] = dv_N
        P = self.P
        a, b = -dve, dvn
        r0 = P[:, 0, :] + a[:, None] * P[:, 2, :]
        r1 = P[:, 1, :] + b[:, None] * P[:, 2, :]
        Pn = np.empty_like(P)
        Pn[:, 0, :], Pn[:, 1, :], Pn[:, 2, :] = r0, r1, P[:, 2, :]
        c0 = Pn[:, :, 0] + a[:, None] * Pn[:, :, 2]
        c1 = Pn[:, :, 1] + b[:, None] * Pn[:, :, 2]
        Pn[:, :, 0], Pn[:, :, 1] = c0, c1
        q_v = (cfg.accel_noise_mps2 * dt) ** 2
        Pn[:, 0, 0] += q_v
        Pn[:, 1, 1] += q_v
        Pn[:, 2, 2] += (cfg.gyro_noise_rps * dt) ** 2
        self.P = Pn

    def _align_tilt(self, f_b: Array) -> None:
        """Roll and pitch from the specific force with the GPS acceleration taken out, yaw zero.

        ``f_b = C_bl (a_track - g_l)`` in the level track frame l, with ``C_bl`` of roll and pitch alone: solved by
        fixed-point iteration from the uncorrected levelling (it contracts while the acceleration is below g, and
        is only the start of the AHRS's own correction otherwise)."""
        a = self._accel_track if self.config.forward_motion else np.zeros(3)
        up = f_b.copy()
        roll = pitch = 0.0
        for _ in range(20):
            roll = math.atan2(-up[1], -up[2])
            pitch = math.atan2(up[0], math.hypot(up[1], up[2]))
            C_lb = euler_to_dcm(roll, pitch, 0.0)
            up = f_b - C_lb.T @ a
        self._C0 = euler_to_dcm(roll, pitch, 0.0)
        self._psi[:] = 0.0
        self._tilt_aligned = True

    # ------------------------------------------------------------------ GPS velocity
    def fuse_velocity(
        self, time: float, v_eb_n: tuple[float, float, float], vel_std: float, delay_s: float = 0.0
    ) -> None:
        """Fuse a GPS velocity (m/s, NED) of 1-sigma ``vel_std`` (m/s) valid at ``time`` (s), ``delay_s`` (s) older
        than the bank's state (propagated to the latest :meth:`predict`): each model's velocity is moved back by its
        own latest acceleration times the delay."""
        cfg = self.config
        v = np.asarray(v_eb_n, dtype=float)
        if self._v_prev is not None and self._t_prev is not None and time > self._t_prev:
            dt = time - self._t_prev
            vm = 0.5 * (v + self._v_prev)
            dv = (v - self._v_prev) / dt
            u = math.hypot(vm[0], vm[1])
            if u > 1.0:  # below walking pace the track direction means little: no correction
                along = (vm[0] * dv[0] + vm[1] * dv[1]) / u
                across = (vm[0] * dv[1] - vm[1] * dv[0]) / u
                a_track = np.array([along, across, dv[2]])
            else:
                a_track = np.zeros(3)
            k = min(dt / cfg.accel_filter_s, 1.0) if self._track_valid else 1.0
            self._accel_track = self._accel_track + k * (a_track - self._accel_track)
            self._track_valid = True
        self._v_prev, self._t_prev = v, time
        std = max(vel_std, cfg.min_vel_std_mps)
        if not self._vel_started:
            if self._tilt_aligned and math.hypot(v[0], v[1]) > std:  # yaw means nothing before the vehicle moves
                self._start_velocity_fusion(v, std)
            return
        r = std * std
        innov = self.X[:, 0:2] - self._accel_model * delay_s - v[None, 0:2]
        S = self.P[:, 0:2, 0:2] + r * np.eye(2)[None]
        det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
        if not np.all(det > 0.0):
            self.reset()
            self.resets += 1
            return
        S_inv = np.empty_like(S)
        S_inv[:, 0, 0] = S[:, 1, 1] / det
        S_inv[:, 1, 1] = S[:, 0, 0] / det
        S_inv[:, 0, 1] = S_inv[:, 1, 0] = -S[:, 0, 1] / det
        nis = np.einsum("ni,nij,nj->n", innov, S_inv, innov)
        K = self.P[:, :, 0:2] @ S_inv  # (n, 3, 2)
        clip = cfg.innovation_clip_sigma**2
        scale = np.where(nis > clip, np.sqrt(clip / np.maximum(nis, 1e-300)), 1.0)
        dx = np.einsum("nij,nj->ni", K, innov) * scale[:, None]
        yaw_old = self.X[:, 2].copy()
        self.X -= dx
        self.X[:, 2] = _wrap(self.X[:, 2])
        P = self.P - K @ self.P[:, 0:2, :]
        self.P = 0.5 * (P + np.transpose(P, (0, 2, 1)))
        for i in range(3):
            self.P[:, i, i] = np.maximum(self.P[:, i, i], 1e-6)
        self._psi = _wrap(self._psi + _wrap(self.X[:, 2] - yaw_old))
        # weights: the Gaussian likelihood of each model's innovation (of the prior, before clipping)
        density = np.exp(-0.5 * nis) / (2.0 * math.pi * np.sqrt(det))
        w = np.maximum(self.weights * density, 1e-5)
        if np.all(w <= 1e-5):  # every model far off (a collapse): start again from spread yaws
            self.reset()
            self.resets += 1
            return
        self.weights = w / w.sum()
        sw = float(np.dot(self.weights, np.sin(self.X[:, 2])))
        cw = float(np.dot(self.weights, np.cos(self.X[:, 2])))
        self.yaw = math.atan2(sw, cw)
        d = _wrap(self.X[:, 2] - self.yaw)
        self.yaw_var = float(np.dot(self.weights, self.P[:, 2, 2] + d * d))

    def _start_velocity_fusion(self, v: Array, std: float) -> None:
        n = self._n
        step = 2.0 * math.pi / n
        self.X[:, 0], self.X[:, 1] = v[0], v[1]
        self.X[:, 2] = -math.pi + 0.5 * step + step * np.arange(n)
        self.P[:] = 0.0
        self.P[:, 0, 0] = self.P[:, 1, 1] = std * std
        self.P[:, 2, 2] = (0.5 * step) ** 2
        self.weights = np.full(n, 1.0 / n)
        self._psi = _wrap(self.X[:, 2] - float(_yaw_of(self._C0[None])[0]))
        self.yaw, self.yaw_var = 0.0, (math.pi / 2.0) ** 2
        self._vel_started = True


def _rotation(x: float, y: float, z: float) -> Array:
    """``exp([theta x])`` of one rotation vector (rad), Rodrigues' formula in floats."""
    a2 = x * x + y * y + z * z
    if a2 < 1e-16:
        s, c = 1.0 - a2 / 6.0, 0.5 - a2 / 24.0
    else:
        a = math.sqrt(a2)
        s, c = math.sin(a) / a, (1.0 - math.cos(a)) / a2
    return np.array(
        [
            [1.0 - c * (y * y + z * z), -s * z + c * x * y, s * y + c * x * z],
            [s * z + c * x * y, 1.0 - c * (x * x + z * z), -s * x + c * y * z],
            [-s * y + c * x * z, s * x + c * y * z, 1.0 - c * (x * x + y * y)],
        ]
    )
