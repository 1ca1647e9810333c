"""AAINS estimates and removes the angular-accelerometer bias (section 5.3): a seeded Monte Carlo at rest.

Each run simulates the sensors at rest (the ``paper-fig14`` scene) with realistic noise and feeds the same
samples to two estimators: AAINS with gyro updates (eq. 13) and AINS alone. The error of AAINS's
angular-accelerometer bias estimate is followed against the filter's own covariance; its normalized estimation
error squared (NEES, 3 degrees of freedom) averaged over N runs is N^-1 chi^2(3N) for a consistent filter, so it
must lie within ``[chi2.ppf(0.025, 3N), chi2.ppf(0.975, 3N)] / N`` (Bar-Shalom's Monte Carlo test).

Sensors (:func:`sensor_errors`): the simulator's industrial grade (ADIS16465-2 accelerometers and gyros, the
grade's assumed angular accelerometer) reduced to what the 18-state filter models, so that the test judges the
filter and not unmodelled errors: white noise of all three triads at the grade's densities, the accelerometer's
turn-on and Gauss-Markov biases, and an angular-accelerometer turn-on bias of the grade's 5 mrad/s^2 drawn per
run (its 1-sigma is the filter's prior, as consistency requires). Off: gyro biases (the 18-state AAINS has no
gyro-bias state), scale factors, misalignments, quantization, timing errors. The filter's noise model comes from
:mod:`tools.sim.tuning`. Each run starts at the true position, velocity and attitude, with an angular-rate
error drawn from the filter's prior (``INITIAL_RATE_STD_RPS``, about one gyro sample's noise).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import chi2

from alphanav.estimator import earth
from alphanav.estimator.config import CovarianceConfig, EstimatorConfig, InitConfig
from alphanav.estimator.indices import BALPHA
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.state import Mode
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.presets import industrial
from alphanav.tools.sim.tuning import init_config, noise_config

from .stationary import PURE_INERTIAL_DECIMATION, Array, InitialErrors, initial_state, simulator

ANGULAR_ACCEL_BIAS_STD_MRADPS2 = 5.0
INITIAL_RATE_STD_RPS = 1.5e-3
CHECKPOINTS_S = (0.1, 0.5, 1.0, 2.0, 5.0, 10.0)


def sensor_errors() -> SensorErrors:
    """The Monte Carlo's sensors (module docstring)."""
    base = industrial()
    a = base.accel
    return SensorErrors(
        accel=AccelErrors(
            bias_turn_on_std_mg=a.bias_turn_on_std_mg,
            bias_gauss_markov_std_mg=a.bias_gauss_markov_std_mg,
            bias_gauss_markov_tau_s=a.bias_gauss_markov_tau_s,
            noise_density_ug_rthz=a.noise_density_ug_rthz,
        ),
        gyro=GyroErrors(noise_density_dps_rthz=base.gyro.noise_density_dps_rthz),
        angular_accel=AngularAccelErrors(
            bias_turn_on_std_mradps2=ANGULAR_ACCEL_BIAS_STD_MRADPS2,
            noise_density_radps2_rthz=base.angular_accel.noise_density_radps2_rthz,
        ),
    )


def estimator_config(errors: SensorErrors, mode: Mode, rate_hz: float) -> EstimatorConfig:
    """The filter matched to ``errors``; AINS (pure inertial) skips covariance work it never uses."""
    init = init_config(
        errors,
        InitConfig(
            position_std_m=1e-3,
            velocity_std_mps=1e-4,
            level_std_deg=1e-3,
            heading_std_deg=1e-3,
            angular_rate_std_rps=INITIAL_RATE_STD_RPS,
        ),
    )
    cov = CovarianceConfig(propagation_decimation=1 if mode is Mode.AAINS else PURE_INERTIAL_DECIMATION)
    return EstimatorConfig(mode=mode, use_gps=False, noise=noise_config(errors, rate_hz), init=init, covariance=cov)


def nees_band(runs: int, dof: int = 3, level: float = 0.95) -> tuple[float, float]:
    """Two-sided ``level`` band of the NEES averaged over ``runs`` runs."""
    lo, hi = chi2.ppf([(1 - level) / 2, (1 + level) / 2], dof * runs)
    return float(lo / runs), float(hi / runs)


@dataclass
class MonteCarloResult:
    """Recorded at ``n`` times of every run (``runs`` of them).

    Attributes
    ----------
    time_s : ndarray, shape (n,)
    error : ndarray, shape (runs, n, 3)
        Angular-accelerometer bias estimate minus truth, rad/s^2, body.
    cov : ndarray, shape (runs, n, 3, 3)
        The filter's covariance of that estimate, (rad/s^2)^2.
    prior_std : float
        The filter's initial 1-sigma of each axis, rad/s^2.
    horizontal_error_m : dict
        ``{"AAINS": (runs,), "AINS": (runs,)}``: horizontal position error at the end, m.
    """

    time_s: Array
    error: Array
    cov: Array
    prior_std: float
    horizontal_error_m: dict[str, Array]
    settings: dict[str, Any]

    @property
    def runs(self) -> int:
        return int(self.error.shape[0])

    def nees(self) -> Array:
        """NEES of each run at each time, shape (runs, n)."""
        x = np.linalg.solve(self.cov, self.error[..., None])[..., 0]
        return np.asarray(np.einsum("rni,rni->rn", self.error, x))

    def summary(self) -> dict[str, Any]:
        mean = self.error.mean(axis=0)
        spread = self.error.std(axis=0, ddof=1)
        sigma = np.sqrt(np.mean(np.diagonal(self.cov, axis1=2, axis2=3), axis=0))
        avg = self.nees().mean(axis=0)
        lo, hi = nees_band(self.runs)
        inside = (avg >= lo) & (avg <= hi)
        rows = []
        for c in (*(c for c in CHECKPOINTS_S if c < self.time_s[-1] - 1e-9), float(self.time_s[-1])):
            i = int(np.argmin(np.abs(self.time_s - c)))
            rows.append(
                {
                    "t_s": float(self.time_s[i]),
                    "mean_error_mradps2": (mean[i] * 1e3).tolist(),
                    "spread_mradps2": (spread[i] * 1e3).tolist(),
                    "filter_sigma_mradps2": (sigma[i] * 1e3).tolist(),
                    "spread_over_sigma": (spread[i] / sigma[i]).tolist(),
                    "nees_mean": float(avg[i]),
                }
            )
        pos = {k: v for k, v in self.horizontal_error_m.items()}
        rms = {k: float(np.sqrt(np.mean(v**2))) for k, v in pos.items()}
        return {
            "settings": self.settings,
            "runs": self.runs,
            "prior_sigma_mradps2": self.prior_std * 1e3,
            "checkpoints": rows,
            "nees_band_95": [lo, hi],
            "nees_mean_at_end": float(avg[-1]),
            "nees_at_end_inside_band": bool(inside[-1]),
            "nees_inside_band_fraction_of_times": float(np.mean(inside)),
            "nees_min_max_over_time": [float(avg.min()), float(avg.max())],
            "nees_below_band_at_s": self.time_s[avg < lo].tolist(),
            "nees_above_band_at_s": self.time_s[avg > hi].tolist(),
            "rms_error_at_end_mradps2": float(np.sqrt(np.mean(self.error[:, -1] ** 2)) * 1e3),
            "sigma_at_end_over_prior": (sigma[-1] / self.prior_std).tolist(),
            "horizontal_error_at_end_m": {
                k: {"rms": rms[k], "median": float(np.median(v)), "max": float(np.max(v))} for k, v in pos.items()
            },
            "ains_over_aains_rms": rms["AINS"] / rms["AAINS"],
        }


def monte_carlo(
    *,
    runs: int = 50,
    duration_s: float = 10.0,
    rate_hz: float = 1000.0,
    record_every_s: float = 0.01,
    seed: int = 1,
    log: Callable[[str], None] | None = None,
) -> MonteCarloResult:
    """``runs`` seeded runs of ``duration_s`` (run ``i`` uses simulator seed ``seed + i``)."""
    errors = sensor_errors()
    cfg_aains = estimator_config(errors, Mode.AAINS, rate_hz)
    cfg_ains = estimator_config(errors, Mode.AINS, rate_hz)
    every = max(1, round(record_every_s * rate_hz))
    n_rec = round(duration_s * rate_hz) // every
    err = np.zeros((runs, n_rec, 3))
    cov = np.zeros((runs, n_rec, 3, 3))
    horiz: dict[str, Array] = {"AAINS": np.zeros(runs), "AINS": np.zeros(runs)}
    times = np.arange(1, n_rec + 1, dtype=np.float64) * (every / rate_hz)
    for r in range(runs):
        if log and (r % 10 == 0 or r == runs - 1):
            log(f"bias estimation: run {r + 1}/{runs}")
        rng = np.random.default_rng(np.random.SeedSequence((seed, r)))
        initial = InitialErrors(angular_rate_b_rps=tuple(rng.normal(0.0, INITIAL_RATE_STD_RPS, 3).tolist()))
        sim = simulator(errors, duration_s=duration_s, rate_hz=rate_hz, seed=seed + r)
        aains = ains = None
        lat0 = lon0 = h0 = t0 = 0.0
        j = 0
        for chunk in sim.chunks(10.0):
            if aains is None:
                aains = Estimator(cfg_aains, initial=initial_state(chunk, Mode.AAINS, initial))
                ains = Estimator(cfg_ains, initial=initial_state(chunk, Mode.AINS, initial))
                tr = chunk.truth
                lat0, lon0, h0, t0 = float(tr.lat[0]), float(tr.lon[0]), float(tr.h[0]), float(tr.time[0])
            assert ains is not None
            true_bias = chunk.imu.angular_accel.bias
            k0 = int(chunk.imu.seq[0])
            for s in chunk.samples():
                if s.time <= t0:
                    continue
                ains.step(s)
                state = aains.step(s)
                if state is None:
                    continue
                k = round((state.time - t0) * rate_hz)
                if k % every or j >= n_rec:
                    continue
                err[r, j] = np.array(state.angular_accel_bias_b) - true_bias[k - k0]
                assert aains.kf is not None
                cov[r, j] = aains.kf.P[BALPHA, BALPHA]
                j += 1
        if j != n_rec:
            raise RuntimeError(f"run {r}: recorded {j} of {n_rec} epochs")
        for name, est in (("AAINS", aains), ("AINS", ains)):
            assert est is not None and est.nom is not None
            n = est.nom
            d = earth.ned_offset(lat0, lon0, h0, n.lat + n.lat_c, n.lon + n.lon_c, n.h + n.h_c)
            horiz[name][r] = float(np.hypot(d[0], d[1]))
    prior = cfg_aains.init.angular_accel_bias_std_rps2
    settings = {
        "runs": runs,
        "duration_s": duration_s,
        "rate_hz": rate_hz,
        "seed": seed,
        "grade": "industrial (noise densities), reduced to the filter's model (module docstring)",
        "angular_accel_bias_std_mradps2": ANGULAR_ACCEL_BIAS_STD_MRADPS2,
        "initial_rate_std_rps": INITIAL_RATE_STD_RPS,
        "noise": {
            "accel_noise_density": cfg_aains.noise.accel_noise_density,
            "gyro_noise_density": cfg_aains.noise.gyro_noise_density,
            "angular_accel_noise_density": cfg_aains.noise.angular_accel_noise_density,
        },
    }
    return MonteCarloResult(times, err, cov, prior, horiz, settings)
