"""Runs of the real estimator at rest, pure inertial or gyro-aided, with chosen errors injected.

The scene is the simulator's ``paper-fig14`` scenario: at rest on the rotating Earth, level, heading north, so
body x, y, z are north, east, down and the frames of the paper's eq. 14-16 coincide. Sensor biases and noise
enter through the samples (measured = true + bias + noise, :class:`tools.sim.SensorErrors`), fed to the
estimator directly; errors of the initial state through :class:`InitialErrors`.

Position resolution. The estimator keeps its latitude as a compensated sum ``lat + lat_c`` (rad). A double
latitude near 0.57 rad resolves only 7e-10 m, and the smallest terms of Table 1 are below that at t = 1 s, so the
north error is read as ``((lat - lat0) + lat_c) (R_M + h0)``: ``lat - lat0`` is exact (the two are close) and
``lat_c`` carries what the rounded sum lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alphanav.estimator import earth
from alphanav.estimator.config import CovarianceConfig, EstimatorConfig
from alphanav.estimator.mechanization import Nominal
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.rotation import qexp, qmul
from alphanav.estimator.samples import Vector3
from alphanav.estimator.state import Mode
from alphanav.tools.sim import SensorErrors, SimResult, Simulator, Start

Array = NDArray[np.float64]
ZERO3: Vector3 = (0.0, 0.0, 0.0)

#: The simulator scenario of every run here: at rest, level, heading north, no GPS.
SCENARIO = "paper-fig14"
#: Covariance propagation every this many epochs in pure-inertial runs: without updates the covariance never
#: touches the solution, so propagating it once a second (at 1 kHz) only saves time.
PURE_INERTIAL_DECIMATION = 1000


@dataclass(frozen=True, slots=True)
class InitialErrors:
    """Errors of the initial state, estimated minus true.

    Attributes
    ----------
    position_n_m : Vector3
        NED, m.
    velocity_n_mps : Vector3
        NED, m/s.
    attitude_n_rad : Vector3
        Rotation vector ``eps_n`` of the package's convention, ``C_nb_est = exp([eps_n x]) C_nb_true``, rad.
    angular_rate_b_rps : Vector3
        Body, rad/s. AINS and AAINS: an error of the angular-rate state. TINS has no such state (the gyro gives
        the rate at every epoch); there it is an error of the gyro rate at the start, which only the first step
        uses.
    """

    position_n_m: Vector3 = ZERO3
    velocity_n_mps: Vector3 = ZERO3
    attitude_n_rad: Vector3 = ZERO3
    angular_rate_b_rps: Vector3 = ZERO3


@dataclass(frozen=True, slots=True)
class NorthTrace:
    """North position error of one run at its recorded epochs (n of them).

    Attributes
    ----------
    time_s : ndarray, shape (n,)
    north_m : ndarray, shape (n,)
        Estimated minus true north position, m, at full resolution (module docstring).
    attitude_error_rad : ndarray, shape (n,)
        Angle of the rotation between the estimated and the true attitude, rad.
    lat0, h0 : float
        True latitude (rad) and height (m) of the scene.
    g : float
        Normal gravity there, m/s^2.
    """

    time_s: Array
    north_m: Array
    attitude_error_rad: Array
    lat0: float
    h0: float
    g: float


def simulator(
    errors: SensorErrors, *, duration_s: float, rate_hz: float, seed: int = 0, start: Start | None = None
) -> Simulator:
    """The simulator of the scene, with its last epoch at ``duration_s`` (epochs at ``k / rate_hz``)."""
    return Simulator(
        SCENARIO,
        duration_s=duration_s + 0.5 / rate_hz,
        errors=errors,
        rate_hz=rate_hz,
        gps_rate_hz=0.0,
        seed=seed,
        start=start,
    )


def initial_state(first: SimResult, mode: Mode, errors: InitialErrors, std: tuple[float, ...] | None = None):
    """The estimator's initial state at the first epoch of ``first``: the truth plus ``errors``.

    The step from epoch 0 starts from the samples of epoch 0 as measured (the estimator's bias estimates are
    zero, so measured values are what it would have read), so that a bias acts from the first step on.
    """
    tr, imu = first.truth, first.imu
    lat, lon, h = earth.displace(float(tr.lat[0]), float(tr.lon[0]), float(tr.h[0]), np.array(errors.position_n_m))
    q_true = tuple(tr.q_nb[0].tolist())
    q_est = qmul(qexp(errors.attitude_n_rad), q_true)
    v = tuple((tr.v_eb_n[0] + np.array(errors.velocity_n_mps)).tolist())
    omega = tuple((tr.omega_ib_b[0] + np.array(errors.angular_rate_b_rps)).tolist())
    gyro0 = tuple(imu.gyro.measured[0].tolist())
    if mode is Mode.TINS:
        gyro0 = tuple((imu.gyro.measured[0] + np.array(errors.angular_rate_b_rps)).tolist())
    return InitialState(
        time=float(tr.time[0]),
        lat=lat,
        lon=lon,
        height=h,
        v_eb_n=v,
        q_nb=q_est,
        omega_ib_b=omega,
        std=std,
        f_ib_b=tuple(imu.accel.measured[0].tolist()),
        alpha_ib_b=tuple(imu.angular_accel.measured[0].tolist()),
        omega_gyro_b=gyro0,
    )


def north_error_m(nom: Nominal, lat0: float, h0: float) -> float:
    """Estimated minus true north position (m), at the resolution of the compensated latitude sum."""
    r_m, _ = earth.radii(lat0)
    return ((nom.lat - lat0) + nom.lat_c) * (r_m + h0)


def attitude_error_rad(q_est: tuple[float, ...], q_true: tuple[float, ...]) -> float:
    """Angle (rad) of the rotation ``q_est * conj(q_true)``."""
    w, x, y, z = qmul(q_est, (q_true[0], -q_true[1], -q_true[2], -q_true[3]))  # type: ignore[arg-type]
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def run_north(
    mode: Mode,
    *,
    errors: SensorErrors | None = None,
    initial: InitialErrors | None = None,
    duration_s: float,
    rate_hz: float = 1000.0,
    record_every_s: float = 0.1,
    record_from_s: float = 0.0,
    chunk_s: float = 10.0,
) -> NorthTrace:
    """North position error of a pure-inertial run at rest with ``errors`` and ``initial`` injected.

    Parameters
    ----------
    mode : Mode
        TINS or AINS (pure inertial; AAINS would need its gyro, which these runs do not model as aiding).
    errors : SensorErrors, optional
        Sensor errors of the samples (default none).
    initial : InitialErrors, optional
        Initial-state errors (default none).
    duration_s : float
        The last epoch, s.
    rate_hz : float
        IMU rate, Hz.
    record_every_s, record_from_s : float
        Record every this long (a whole number of epochs), from this time on, s.
    """
    sim = simulator(errors or SensorErrors(), duration_s=duration_s, rate_hz=rate_hz)
    every = max(1, round(record_every_s * rate_hz))
    cfg = EstimatorConfig(
        mode=mode, use_gps=False, covariance=CovarianceConfig(propagation_decimation=PURE_INERTIAL_DECIMATION)
    )
    est: Estimator | None = None
    lat0 = h0 = t0 = 0.0
    q_true: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
    times: list[float] = []
    north: list[float] = []
    att: list[float] = []
    for chunk in sim.chunks(chunk_s):
        if est is None:
            est = Estimator(cfg, initial=initial_state(chunk, mode, initial or InitialErrors()))
            lat0, h0, t0 = float(chunk.truth.lat[0]), float(chunk.truth.h[0]), float(chunk.truth.time[0])
            q_true = tuple(chunk.truth.q_nb[0].tolist())
        for s in chunk.samples():
            if s.time <= t0:
                continue
            state = est.step(s)
            if state is None or round((state.time - t0) * rate_hz) % every or state.time < record_from_s - 1e-9:
                continue
            nom = est.nom
            assert nom is not None
            times.append(state.time)
            north.append(north_error_m(nom, lat0, h0))
            att.append(attitude_error_rad(nom.q_nb, q_true))
    return NorthTrace(
        time_s=np.array(times),
        north_m=np.array(north),
        attitude_error_rad=np.array(att),
        lat0=lat0,
        h0=h0,
        g=earth.gravity_magnitude(lat0, h0),
    )
