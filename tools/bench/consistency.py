"""Filter consistency by seeded Monte Carlo: NEES of position, velocity and attitude, and normalized innovations.

For each run the simulator draws new sensor noise and turn-on biases (seed ``seed0 + run``), and the estimator
starts from the truth displaced by an error with the spread of its own initial covariance (a filter started exactly
on the truth would look pessimistic until its initial uncertainty is forgotten). Those initial errors are
moment-matched over the runs (:func:`initial_errors`): unit normals from each run's seed, each 3-state block then
centred and whitened so that over the runs its mean is 0 and its covariance exactly P0. Drawn independently, 50
draws have a per-axis variance within +-20 % (1 sigma) of P0, and along a direction the aiding hardly observes
(the heading of a ground vehicle) that sampling error stays in every epoch of the run, so the fraction of epochs
in the band measured the seeds rather than the filter (docs/estimator-hardware.md, "Consistency: the initial
draw"). The sensor errors the simulator draws are not matched. At each epoch the normalized estimation
error squared of each 3-state block, ``e^T P_block^-1 e`` with ``P_block`` the full 3x3 covariance block, is
averaged over the runs (ANEES); with N runs, ``N * ANEES`` is chi-square with ``3 N`` degrees of freedom for a
consistent filter, so the two-sided 95 % band of the ANEES is ``[chi2.ppf(0.025, 3N), chi2.ppf(0.975, 3N)] / N``.
The fraction of epochs inside that band is the figure of merit (DESIGN.md asks for >= 90 %). Innovations of every
update, normalized by their own ``S`` (whitened with its Cholesky factor), should have zero mean and unit variance.

Sensor errors are those the 18-state filter models: white noise and constant (turn-on) biases of the
accelerometers and angular accelerometers, and in TINS of the gyros. AAINS and AINS get unbiased gyros (the
18-state AAINS has no gyro-bias state; see docs/estimator.md), and no scale factors or misalignments. With
``biased_gyros`` (``--biased-gyros``) every gyro gets a turn-on bias of 30 deg/h (1-sigma) and AAINS runs its
21-state model (``gyro_bias_states``; docs/estimator-hardware.md). GFINS
runs on :data:`GFINS_ARRAY` (the paper's four triads with 1 m arms), each of its 12 accelerometers with the
accelerometer figures (its own turn-on bias and noise), the samples eq. 2 of the same truth.

``python -m alphanav.tools.bench.consistency [--runs N] [--duration S] [--quick]`` prints the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.stats import chi2

from alphanav.estimator import earth
from alphanav.estimator.accel_array import AccelArray, paper_12
from alphanav.estimator.config import CovarianceConfig, EstimatorConfig, InitConfig
from alphanav.estimator.indices import DP, DV, EPS
from alphanav.estimator.initialization import initial_std
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.rotation import qexp, qmul, quat_to_dcm
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.accel_array import ArraySimulator, array_samples
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GpsErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.tuning import init_config, noise_config

#: Initial uncertainty of the runs; the start is the truth, so any P0 is consistent with a zero initial error.
INIT = InitConfig(position_std_m=2.0, velocity_std_mps=0.1, level_std_deg=0.1, heading_std_deg=0.5)
#: The accelerometer array of the GFINS runs.
GFINS_ARRAY = paper_12(1.0)


def sensor_errors(
    mode: Mode,
    biased_gyros: bool = False,
    outage: tuple[float, float] | None = None,
    *,
    accel_bias_mg: float = 2.0,
    accel_noise_ug_rthz: float = 60.0,
) -> SensorErrors:
    """Industrial-grade noise and turn-on biases that the filter models (see the module docstring); GPS off for
    ``outage = (start_s, duration_s)``; the accelerometers' turn-on bias (1 sigma, mg) and white noise
    (ug/sqrt(Hz)) may be changed (the GFINS study)."""
    return SensorErrors(
        accel=AccelErrors(bias_turn_on_std_mg=accel_bias_mg, noise_density_ug_rthz=accel_noise_ug_rthz),
        gyro=GyroErrors(
            noise_density_dps_rthz=0.005,
            bias_turn_on_std_dph=30.0 if mode is Mode.TINS or biased_gyros else 0.0,
        ),
        angular_accel=AngularAccelErrors(bias_turn_on_std_mradps2=5.0, noise_density_radps2_rthz=0.003),
        gps=GpsErrors(
            position_noise_ne_m=1.0,
            position_noise_d_m=2.0,
            velocity_noise_mps=0.05,
            latency_ms=50.0,
            outages=(outage,) if outage is not None else (),
        ),
    )


@dataclass(frozen=True)
class RunResult:
    """One run: per-epoch NEES of each block (n_epochs, 3), the attitude and the velocity error over their 1-sigma
    per axis (n_epochs, 3 each: N, E, D), and the whitened innovations of each update kind."""

    times: np.ndarray
    nees: np.ndarray
    innovations: dict[str, np.ndarray]
    attitude_z: np.ndarray
    velocity_z: np.ndarray


def one_run(
    mode: Mode,
    scenario: str,
    duration_s: float,
    seed: int,
    every: int = 10,
    biased_gyros: bool = False,
    outage: tuple[float, float] | None = None,
    accel: tuple[float, float] = (2.0, 60.0),
    initial_z: np.ndarray | None = None,
) -> RunResult:
    """Simulate and filter one run; NEES every ``every``-th epoch (to keep the cost of the analysis small).
    ``accel``: the accelerometers' turn-on bias (mg, 1 sigma) and noise density (ug/sqrt(Hz)). ``initial_z``: the
    initial error in units of its 1-sigma, from :func:`initial_errors`: (18,) the states (the simulator draws the
    turn-on biases), (27,) the states and the triads' turn-on biases (accelerometer, gyro, angular accelerometer;
    GFINS's array draws its own); None: the 18 drawn from this run's seed."""
    errors = sensor_errors(mode, biased_gyros, outage, accel_bias_mg=accel[0], accel_noise_ug_rthz=accel[1])
    sim_errors = errors
    if initial_z is not None and initial_z.shape[0] == 27:
        # the turn-on biases given (in units of their 1-sigma) as fixed biases; the filter's P0 stays the spread
        zb = initial_z[18:]
        sim_errors = replace(
            errors,
            accel=replace(
                errors.accel, bias_mg=_v3(zb[0:3] * errors.accel.bias_turn_on_std_mg), bias_turn_on_std_mg=0.0
            ),
            gyro=replace(
                errors.gyro, bias_dph=_v3(zb[3:6] * errors.gyro.bias_turn_on_std_dph), bias_turn_on_std_dph=0.0
            ),
            angular_accel=replace(
                errors.angular_accel,
                bias_mradps2=_v3(zb[6:9] * errors.angular_accel.bias_turn_on_std_mradps2),
                bias_turn_on_std_mradps2=0.0,
            ),
        )
    res = simulate(scenario, duration_s=duration_s, seed=seed, errors=sim_errors, rate_hz=1000.0)
    tr = res.truth
    whitened: dict[str, list[np.ndarray]] = {}

    def on_update(name: str, _t: float, z: np.ndarray, S: np.ndarray | None, _r: object) -> None:
        if S is not None:
            whitened.setdefault(name, []).append(np.linalg.solve(np.linalg.cholesky(S), z))

    cfg = EstimatorConfig(
        mode=mode,
        noise=noise_config(errors, 1000.0),
        init=init_config(errors, INIT),
        covariance=CovarianceConfig(publish_full=True),
        gyro_bias_states=biased_gyros and mode is Mode.AAINS,
        accel_array=GFINS_ARRAY if mode is Mode.GFINS else None,
    )
    # the initial error, drawn from P0 (biases are drawn by the simulator with the same spread)
    sd = initial_std(cfg.init, mode)  # the 18 states: the gyro bias starts at zero, its error is the drawn bias
    d = (initial_errors([seed])[0, :18] if initial_z is None else initial_z[:18]) * sd
    lat, lon, h = earth.displace(float(tr.lat[0]), float(tr.lon[0]), float(tr.h[0]), d[DP])
    q_true = tuple(tr.q_nb[0].tolist())
    w, x, y, z = qmul(qexp(tuple(d[EPS].tolist())), q_true)  # C_est = Exp(eps) C_true
    omega = tr.omega_ib_b[0] + (d[9:12] if mode is not Mode.TINS else 0.0)
    est = Estimator(
        cfg,
        initial=InitialState(
            time=float(tr.time[0]),
            lat=lat,
            lon=lon,
            height=h,
            v_eb_n=tuple((tr.v_eb_n[0] + d[DV]).tolist()),
            q_nb=(w, x, y, z),
            omega_ib_b=tuple(omega.tolist()),
        ),
        on_update=on_update,
    )
    index = {round(t * 1e6): i for i, t in enumerate(tr.time.tolist())}
    times: list[float] = []
    nees: list[list[float]] = []
    att_z: list[np.ndarray] = []
    vel_z: list[np.ndarray] = []
    k = 0
    if mode is Mode.GFINS:
        arr = AccelArray(GFINS_ARRAY)
        samples = array_samples(res, arr, sim=ArraySimulator(arr, errors.accel.to_si(), seed, 1000.0))
    else:
        samples = res.samples()
    for s in samples:
        if s.time <= tr.time[0]:
            continue
        st = est.step(s)
        if st is None:
            continue
        k += 1
        if k % every:
            continue
        i = index[round(st.time * 1e6)]
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st.lat, st.lon, st.height)
        dv = np.array(st.v_eb_n) - tr.v_eb_n[i]
        # eps: C_est C_true^T = I + [eps x] to first order
        E = quat_to_dcm(np.array(st.q_nb)) @ quat_to_dcm(tr.q_nb[i]).T
        eps = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        assert st.covariance is not None
        P = np.array(st.covariance).reshape(18, 18)
        row = []
        for e, sl in ((dp, DP), (dv, DV), (eps, EPS)):
            row.append(float(e @ np.linalg.solve(P[sl, sl], e)))
        times.append(st.time)
        nees.append(row)
        att_z.append(eps / np.sqrt(np.diagonal(P[EPS, EPS])))
        vel_z.append(dv / np.sqrt(np.diagonal(P[DV, DV])))
    innovations = {k: np.array(v) for k, v in whitened.items()}
    return RunResult(np.array(times), np.array(nees), innovations, np.array(att_z), np.array(vel_z))


def _v3(a: np.ndarray) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


def initial_errors(seeds: list[int], matched: bool = False) -> np.ndarray:
    """The initial errors of the runs ``seeds`` in units of their 1-sigma (runs, 27): the 18 error states, then the
    turn-on biases of the accelerometer, gyro and angular-accelerometer triads (the filter's initial bias errors);
    unit normals from each run's seed. With ``matched`` each 3-vector block is centred and whitened over the runs,
    so that its sample mean is 0 and its sample covariance the identity: the runs' initial errors have exactly the
    spread of P0 (moment matching, a variance reduction; it needs at least 4 runs)."""
    z = np.array(
        [
            np.concatenate(
                [np.random.default_rng([s, 7]).normal(0.0, 1.0, 18), np.random.default_rng([s, 8]).normal(0.0, 1.0, 9)]
            )
            for s in seeds
        ]
    )
    if not matched:
        return z
    if len(seeds) < 4:
        raise ValueError(f"moment-matched initial errors need at least 4 runs, got {len(seeds)}")
    for b in range(9):
        blk = z[:, 3 * b : 3 * b + 3] - z[:, 3 * b : 3 * b + 3].mean(axis=0)
        L = np.linalg.cholesky(blk.T @ blk / len(seeds))
        z[:, 3 * b : 3 * b + 3] = np.linalg.solve(L, blk.T).T
    return z


def _job(
    args: tuple[Mode, str, float, int, bool, tuple[float, float] | None, tuple[float, float], np.ndarray | None],
) -> RunResult:
    mode, scenario, duration_s, seed, biased, outage, accel, z0 = args
    return one_run(mode, scenario, duration_s, seed, biased_gyros=biased, outage=outage, accel=accel, initial_z=z0)


def _block_figures(anees: np.ndarray, lo: float, hi: float) -> dict[str, Any]:
    """The ANEES figures of one 3-state block over some epochs; ``rms_error_over_sigma`` is ``sqrt(ANEES / 3)``
    over them (1 when consistent, far above over-confident, far below pessimistic)."""
    return {
        "fraction_in_band": round(float(np.mean((anees >= lo) & (anees <= hi))), 4),
        "fraction_above_band": round(float(np.mean(anees > hi)), 4),
        "anees_median": round(float(np.median(anees)), 4),
        "anees_mean": round(float(np.mean(anees)), 4),
        "rms_error_over_sigma": round(math.sqrt(float(np.mean(anees)) / 3.0), 4),
    }


def consistency(
    mode: Mode,
    scenario: str,
    *,
    runs: int = 50,
    duration_s: float = 20.0,
    seed0: int = 1000,
    processes: int = 2,
    biased_gyros: bool = False,
    outage: tuple[float, float] | None = None,
    accel: tuple[float, float] = (2.0, 60.0),
    matched_initial: bool = True,
) -> dict[str, Any]:
    """ANEES of position, velocity and attitude against the 95 % band, and innovation statistics; the attitude
    per axis (the fraction of epochs of all runs with the error within 3 sigma, and the RMS of error over sigma).
    With ``outage = (start_s, duration_s)`` GPS is off then, and ``"outage"`` holds the block figures over its
    epochs alone. ``accel``: the accelerometers' turn-on bias, mg, and noise density, ug/sqrt(Hz)."""
    seeds = [seed0 + r for r in range(runs)]
    matched = matched_initial and runs >= 4
    # drawn: the states only, the simulator drawing the turn-on biases (as before the matching)
    z0 = initial_errors(seeds, matched) if matched else initial_errors(seeds)[:, :18]
    jobs = [(mode, scenario, duration_s, s, biased_gyros, outage, accel, z0[r]) for r, s in enumerate(seeds)]
    if processes > 1:
        with ProcessPoolExecutor(max_workers=processes) as pool:
            results = list(pool.map(_job, jobs))
    else:
        results = [_job(j) for j in jobs]
    n_epochs = min(len(r.times) for r in results)
    nees = np.stack([r.nees[:n_epochs] for r in results])  # (runs, epochs, 3)
    anees = nees.mean(axis=0)
    lo, hi = chi2.ppf(0.025, 3 * runs) / runs, chi2.ppf(0.975, 3 * runs) / runs
    out: dict[str, Any] = {
        "mode": mode.value,
        "scenario": scenario,
        "runs": runs,
        "duration_s": duration_s,
        "biased_gyros": biased_gyros,
        "accel_bias_mg": accel[0],
        "accel_noise_ug_rthz": accel[1],
        "band_95": [round(lo, 4), round(hi, 4)],
        "initial_errors": "matched" if matched else "drawn",
    }
    names = ("position", "velocity", "attitude")
    for j, name in enumerate(names):
        out[name] = _block_figures(anees[:, j], lo, hi)
    att_z = np.stack([r.attitude_z[:n_epochs] for r in results])  # (runs, epochs, 3)
    # per axis (N, E, D): the 1-dof ANEES (the mean over the runs of (error / sigma)^2) against its own band
    lo1, hi1 = chi2.ppf(0.025, runs) / runs, chi2.ppf(0.975, runs) / runs
    anees_axes = (att_z**2).mean(axis=0)  # (epochs, 3)
    out["attitude_axes"] = {
        "fraction_within_3_sigma": [round(float(np.mean(np.abs(att_z[:, :, j]) <= 3.0)), 4) for j in range(3)],
        "rms_error_over_sigma": [round(float(np.sqrt(np.mean(att_z[:, :, j] ** 2))), 4) for j in range(3)],
        "band_95_1dof": [round(lo1, 4), round(hi1, 4)],
        "fraction_in_band": [round(float(np.mean((a >= lo1) & (a <= hi1))), 4) for a in anees_axes.T],
        "fraction_above_band": [round(float(np.mean(a > hi1)), 4) for a in anees_axes.T],
    }
    vel_z = np.stack([r.velocity_z[:n_epochs] for r in results])
    anees_vel_axes = (vel_z**2).mean(axis=0)
    out["velocity_axes"] = {
        "rms_error_over_sigma": [round(float(np.sqrt(np.mean(vel_z[:, :, j] ** 2))), 4) for j in range(3)],
        "fraction_in_band": [round(float(np.mean((a >= lo1) & (a <= hi1))), 4) for a in anees_vel_axes.T],
        "fraction_above_band": [round(float(np.mean(a > hi1)), 4) for a in anees_vel_axes.T],
    }
    # the attitude block over each fifth of the run: when the epochs outside the band come
    fifths = np.array_split(np.arange(n_epochs), 5)
    out["attitude_by_fifth"] = [
        {
            "from_s": round(float(results[0].times[ix[0]]), 2),
            "fraction_in_band": round(float(np.mean((anees[ix, 2] >= lo) & (anees[ix, 2] <= hi))), 4),
            "fraction_above_band": round(float(np.mean(anees[ix, 2] > hi)), 4),
            "anees_mean_axes": [round(float(anees_axes[ix, j].mean()), 4) for j in range(3)],
        }
        for ix in fifths
        if len(ix)
    ]
    if outage is not None:
        t = results[0].times[:n_epochs]
        inside = (t >= outage[0]) & (t < outage[0] + outage[1])
        out["outage"] = {"start_s": outage[0], "duration_s": outage[1]}
        if inside.any():
            for j, name in enumerate(names):
                out["outage"][name] = _block_figures(anees[inside, j], lo, hi)
    innov: dict[str, Any] = {}
    for kind in sorted({k for r in results for k in r.innovations}):
        z = np.concatenate([r.innovations[kind] for r in results if kind in r.innovations])
        n = z.shape[0]
        innov[kind] = {
            "count": int(n),
            "mean": [round(float(m), 4) for m in z.mean(axis=0)],
            "variance": [round(float(v), 4) for v in z.var(axis=0, ddof=1)],
            # sampling error of a mean and of a variance of n unit normals (1 sigma)
            "mean_sampling_sigma": round(1.0 / math.sqrt(n), 5),
            "variance_sampling_sigma": round(math.sqrt(2.0 / (n - 1)), 5),
        }
    out["innovations"] = innov
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--duration", type=float, default=20.0, help="seconds per run")
    parser.add_argument("--quick", action="store_true", help="8 runs of 10 s")
    parser.add_argument("--modes", default="TINS,AINS,AAINS,GFINS")
    parser.add_argument("--scenarios", default="car-figure8,drone-race")
    parser.add_argument(
        "--biased-gyros", action="store_true", help="30 deg/h gyro turn-on biases in every mode; AAINS with 21 states"
    )
    parser.add_argument("--accel-bias-mg", type=float, default=2.0, help="accelerometer turn-on bias, mg (1 sigma)")
    parser.add_argument("--accel-noise-ug", type=float, default=60.0, help="accelerometer noise, ug/sqrt(Hz)")
    parser.add_argument("--outage", metavar="START,DURATION", help="a GPS outage, s (figures over it apart)")
    parser.add_argument(
        "--drawn-initial",
        action="store_true",
        help="initial errors drawn independently per run (default: moment-matched over the runs)",
    )
    args = parser.parse_args(argv)
    runs, duration = (8, 10.0) if args.quick else (args.runs, args.duration)
    accel = (args.accel_bias_mg, args.accel_noise_ug)
    outage = None
    if args.outage:
        a, b = (float(x) for x in args.outage.split(","))
        outage = (a, b)
    report = [
        consistency(
            Mode(m),
            sc,
            runs=runs,
            duration_s=duration,
            biased_gyros=args.biased_gyros,
            outage=outage,
            accel=accel,
            matched_initial=not args.drawn_initial,
        )
        for sc in args.scenarios.split(",")
        for m in args.modes.split(",")
    ]
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
