"""Fig. 14's GFINS curve from the running GFINS: the paper's 12-accelerometer array at rest with a 5 mg bias.

The array is the paper's (section 5.2): four body-aligned triads, one at the reference point and three at 1 m on
the body x, y and z axes (the paper gives no distance; eq. 16's ``g t^4 / 96 dB_aN`` is a length only with a
1 m arm). The 5 mg bias is on the accelerometer along body x (north) of the centre triad: the least-squares
solve of eq. 4-6 maps it (:data:`BIAS_ACCELEROMETER`) into a specific-force bias ``0.35 dB`` on x and an
angular-acceleration bias ``-0.2 dB / (1 m)`` on y (plus ``-0.05 dB`` on f_y, f_z and ``0.2 dB / m`` on
alpha_z, which do not move the north position to first order).

Eq. 16's GFINS line, ``t^2 / 8 dB + g t^4 / 96 dB``, says the bias reaches f with 1/4 and alpha with 1/4 per
metre. No bias pattern of the 12 accelerometers does that through the least-squares ``H^+`` of this geometry
(searched over every pattern of 0 and +-dB on the 12: none gives 1/4 and 1/4 with no other component), so the
paper's reduction is another estimator than eq. 4-6's. The running GFINS is therefore compared, within 2 %, with
eq. 16's structure with the biases ``H^+`` actually gives, ``t^2 / 2 b_fN + g t^4 / 24 b_alphaE`` (the AINS
line of eq. 16: a GFINS is an AINS with derived inputs, eq. 7), and shown next to the paper's GFINS curve.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from alphanav.estimator import earth
from alphanav.estimator.accel_array import AccelArray, paper_12
from alphanav.estimator.config import CovarianceConfig, EstimatorConfig
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import AccelArraySample
from alphanav.estimator.state import Mode
from alphanav.tools.sim import SensorErrors
from alphanav.tools.sim.accel_array import ideal_measurements

from .stationary import (
    PURE_INERTIAL_DECIMATION,
    Array,
    InitialErrors,
    NorthTrace,
    attitude_error_rad,
    initial_state,
    north_error_m,
    simulator,
)

#: The biased accelerometer: index 0 of :func:`estimator.accel_array.paper_12`, the centre triad's x.
BIAS_ACCELEROMETER = 0


def derived_biases(arr: AccelArray, bias_mps2: Array) -> tuple[Array, Array]:
    """``(H_alpha^+ b, H_f^+ b)``: the derived angular-acceleration (rad/s^2) and specific-force (m/s^2) biases."""
    return arr.H_pinv_alpha @ bias_mps2, arr.H_pinv_f @ bias_mps2


def analytic_north(t: Array, arr: AccelArray, bias_mps2: Array, g: float) -> Array:
    """Eq. 16's structure with the derived biases: ``t^2 / 2 b_fN - g t^4 / 24 b_alpha,y`` (north = body x,
    east = body y at rest heading north; a negative alpha_y bias tilts the vehicle so that gravity's
    component adds to the positive f_x bias, the signs of :mod:`tools.paper.fig14`'s AINS runs)."""
    b_alpha, b_f = derived_biases(arr, bias_mps2)
    return t**2 / 2 * b_f[0] - g * t**4 / 24 * b_alpha[1]


def run_north_gfins(
    bias_mps2: Array,
    *,
    arm_m: float = 1.0,
    duration_s: float,
    rate_hz: float = 1000.0,
    record_every_s: float = 0.1,
    record_from_s: float = 0.0,
    chunk_s: float = 10.0,
) -> tuple[NorthTrace, AccelArray]:
    """North error of the GFINS estimator at rest, pure inertial, with per-accelerometer biases ``bias_mps2``
    (12 values, m/s^2) on the paper's array with ``arm_m`` arms; the array's samples are eq. 2 of the truth."""
    cfg_arr = paper_12(arm_m)
    arr = AccelArray(cfg_arr)
    sim = simulator(SensorErrors(), duration_s=duration_s, rate_hz=rate_hz)
    every = max(1, round(record_every_s * rate_hz))
    cfg = EstimatorConfig(
        mode=Mode.GFINS,
        use_gps=False,
        accel_array=cfg_arr,
        covariance=CovarianceConfig(propagation_decimation=PURE_INERTIAL_DECIMATION),
    )
    est: Estimator | None = None
    lat0 = h0 = t0 = 0.0
    q_true: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
    times: list[float] = []
    north: list[float] = []
    att: list[float] = []
    b = np.asarray(bias_mps2, dtype=float)
    for chunk in sim.chunks(chunk_s):
        y = ideal_measurements(chunk, arr) + b[None, :]
        if est is None:
            init = initial_state(chunk, Mode.AINS, InitialErrors())
            # the first step starts from the array's epoch 0 as measured (derived with its bias)
            alpha0, f0 = arr.solve(tuple(y[0].tolist()), init.omega_ib_b)
            est = Estimator(cfg, initial=dataclasses.replace(init, f_ib_b=f0, alpha_ib_b=alpha0))
            lat0, h0, t0 = float(chunk.truth.lat[0]), float(chunk.truth.h[0]), float(chunk.truth.time[0])
            q_true = tuple(chunk.truth.q_nb[0].tolist())
        for t, yk in zip(chunk.imu.time_sensor.tolist(), y.tolist(), strict=True):
            if t <= t0:
                continue
            state = est.step(AccelArraySample(t, tuple(yk), t))
            if state is None or round((state.time - t0) * rate_hz) % every or state.time < record_from_s - 1e-9:
                continue
            nom = est.nom
            assert nom is not None
            times.append(state.time)
            north.append(north_error_m(nom, lat0, h0))
            att.append(attitude_error_rad(nom.q_nb, q_true))
    trace = NorthTrace(
        time_s=np.array(times),
        north_m=np.array(north),
        attitude_error_rad=np.array(att),
        lat0=lat0,
        h0=h0,
        g=earth.gravity_magnitude(lat0, h0),
    )
    return trace, arr
