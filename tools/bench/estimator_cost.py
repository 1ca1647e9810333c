"""Cost of one estimator epoch (mechanization + covariance propagation + gyro update in AAINS) and of one GPS
update, per mode, for the compiled kernel (``c``) and the numpy reference (``numpy``) in the same run, their repeats
interleaved. ``python -m alphanav.tools.bench.estimator_cost [--quick]`` prints the figures as JSON.

The samples come from the simulator (``car-figure8`` with noisy sensors and GPS at 10 Hz, so that updates are
accepted and corrections are real) and are made before timing starts. Each IMU epoch's samples are timed together
with ``perf_counter_ns``, and each GPS fix on its own; the thread's CPU time of each epoch (``thread_time_ns``,
read around that window) is reported as a median too: it leaves out preemption on a loaded machine, but holds about
one read of that clock (a system call, 1-2 us on a loaded machine). With the covariance propagated every second
epoch (the default), epochs alternate between cheap and dear: the mean is the figure that matters for throughput,
the median and p99 are reported beside it.

GFINS runs on the paper's 12-accelerometer array (``paper_12(1.0)``, each accelerometer of :data:`ERRORS`'s
accelerometer grade, eq. 2 of the same truth) and on the numpy path only (the compiled kernel has no array input):
its figures are ``numpy/GFINS/...``, with the numpy AINS of the same run the comparison (GFINS is AINS plus the
eq. 4-6 solve and the rate error's coupling through ``M`` in ``F``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from typing import Any

from alphanav.estimator.accel_array import AccelArray, paper_12
from alphanav.estimator.config import CovarianceConfig, EstimatorConfig, InitConfig, RecoveryConfig
from alphanav.estimator.kernel import load
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import GpsFix, Sample
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.accel_array import ArraySimulator, array_samples
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GpsErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.tuning import init_config, noise_config

ERRORS = SensorErrors(
    accel=AccelErrors(bias_turn_on_std_mg=2.0, noise_density_ug_rthz=60.0),
    gyro=GyroErrors(noise_density_dps_rthz=0.005),
    angular_accel=AngularAccelErrors(bias_turn_on_std_mradps2=5.0, noise_density_radps2_rthz=0.003),
    gps=GpsErrors(position_noise_ne_m=1.0, position_noise_d_m=2.0, velocity_noise_mps=0.05, latency_ms=50.0),
)
#: The accelerometer array of the GFINS figures.
GFINS_ARRAY = paper_12(1.0)


def _groups(samples: list[Sample], mode: Mode) -> list[list[Sample]]:
    """The samples of each IMU epoch as one group (what one epoch costs), and each GPS fix as its own group right
    after the epoch it belongs to, so that its update runs (and is timed) on its own."""
    wanted = {
        Mode.TINS: ("SpecificForce", "AngularRate"),
        Mode.AINS: ("AngularAcceleration", "SpecificForce"),
        Mode.AAINS: ("AngularAcceleration", "SpecificForce", "AngularRate"),
        Mode.GFINS: ("AccelArraySample",),
    }[mode]
    groups: list[list[Sample]] = []
    current: list[Sample] = []
    fixes: list[GpsFix] = []
    t_current = None

    def close_epoch() -> None:
        groups.append(current)
        while fixes and fixes[0].time <= current[0].time + 1e-4:
            groups.append([fixes.pop(0)])

    for s in samples:
        if isinstance(s, GpsFix):
            fixes.append(s)
            continue
        if type(s).__name__ not in wanted:
            continue
        if s.time != t_current and current:
            close_epoch()
            current = []
        t_current = s.time
        current.append(s)
    if current:
        close_epoch()
    return groups


def _percentile(sorted_ns: list[int], q: float) -> float:
    return sorted_ns[int(q * (len(sorted_ns) - 1))] / 1e3


def bench_estimator(
    *, duration_s: float = 20.0, repeats: int = 3, decimations: tuple[int, ...] = (1, 2)
) -> dict[str, Any]:
    """Per-epoch and per-GPS-update cost (us) for TINS, AINS, AAINS and GFINS at each covariance decimation, for
    each backend: ``out["c/AAINS/decimation=2"]``, ``out["numpy/AAINS/decimation=2"]``, ... (GFINS: numpy only).

    Figures are over all epochs of all repeats after the first second of each (warm-up): mean, median, p99. The
    backends' repeats alternate, so that both see the same machine load. Without the compiled kernel only the numpy
    figures are there, and ``out["kernel"]`` says why.
    """
    res = simulate("car-figure8", duration_s=duration_s, seed=7, errors=ERRORS, rate_hz=1000.0)
    tr = res.truth
    samples = [s for s in res.samples() if s.time > tr.time[0]]
    arr = AccelArray(GFINS_ARRAY)
    asim = ArraySimulator(arr, ERRORS.accel.to_si(), 7, 1000.0)
    array = [s for s in array_samples(res, arr, sim=asim) if s.time > tr.time[0]]
    start = res.initial_state()
    init = init_config(ERRORS, InitConfig(position_std_m=3.0, velocity_std_mps=0.2, level_std_deg=0.2))
    mod, status = load("auto")
    backends = ("c", "numpy") if mod is not None else ("numpy",)
    out: dict[str, Any] = {
        "scenario": "car-figure8",
        "duration_s": duration_s,
        "repeats": repeats,
        "rate_hz": 1000,
        "kernel": status.text(),
        "backends": list(backends),
    }
    # (mode, decimation, recovery): every mode at every decimation as configured by default (the recovery's yaw
    # filters on), and AAINS at the default decimation without them, which shows their share; GFINS on its array
    # epochs and the numpy path only
    cases = [(m, n, True) for m in (Mode.TINS, Mode.AINS, Mode.AAINS, Mode.GFINS) for n in decimations]
    if 2 in decimations:
        cases.append((Mode.AAINS, 2, False))
    for mode, n, recovery in cases:
        groups = _groups(array if mode is Mode.GFINS else samples, mode)
        mode_backends = ("numpy",) if mode is Mode.GFINS else backends
        epoch_ns: dict[str, list[int]] = {b: [] for b in mode_backends}
        epoch_cpu_ns: dict[str, list[int]] = {b: [] for b in mode_backends}
        gps_ns: dict[str, list[int]] = {b: [] for b in mode_backends}
        for _ in range(repeats):
            for backend in mode_backends:
                cfg = EstimatorConfig(
                    mode=mode,
                    noise=noise_config(ERRORS, 1000.0),
                    init=init,
                    covariance=CovarianceConfig(propagation_decimation=n, gyro_update_decimation=n),
                    recovery=RecoveryConfig(enabled=recovery),
                    kernel=backend,
                    accel_array=GFINS_ARRAY if mode is Mode.GFINS else None,
                )
                est = Estimator(cfg, initial=start)
                for group in groups:
                    # the CPU clock is a system call (1-2 us on a loaded machine): read outside the wall-clock window
                    c0 = time.thread_time_ns()
                    t0 = time.perf_counter_ns()
                    for s in group:
                        est.step(s)
                    dt = time.perf_counter_ns() - t0
                    c1 = time.thread_time_ns()
                    if isinstance(group[0], GpsFix):
                        gps_ns[backend].append(dt)
                    elif group[0].time > tr.time[0] + 1.0:
                        epoch_ns[backend].append(dt)
                        epoch_cpu_ns[backend].append(c1 - c0)
        for backend in mode_backends:
            e, g = sorted(epoch_ns[backend]), sorted(gps_ns[backend])
            mean_us = statistics.fmean(e) / 1e3
            key = f"{backend}/{mode.value}/decimation={n}" + ("" if recovery else "/no_recovery")
            out[key] = {
                "epoch_mean_us": round(mean_us, 2),
                "epoch_median_us": round(_percentile(e, 0.5), 2),
                "epoch_p99_us": round(_percentile(e, 0.99), 2),
                # this thread's CPU time per epoch: what a loaded machine's preemption leaves out of the wall time
                "epoch_cpu_median_us": round(_percentile(sorted(epoch_cpu_ns[backend]), 0.5), 2),
                "epochs_per_s": round(1e6 / mean_us),
                "gps_update_median_us": round(_percentile(g, 0.5), 2),
                "gps_update_p99_us": round(_percentile(g, 0.99), 2),
                "gps_updates": len(g),
            }
    out["startup"] = startup(backends)
    return out


#: A process that makes an estimator and feeds it until its first state (the start-up figure's child).
_FIRST_STATE = """
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.samples import AngularAcceleration, AngularRate, SpecificForce
est = Estimator(EstimatorConfig(kernel={backend!r}), initial=InitialState(time=0.0, lat=0.6, lon=0.2, height=100.0))
t, state = 0.0, None
while state is None:
    t += 0.001
    zero = (0.0, 0.0, 0.0)
    for s in (AngularAcceleration(t, zero), SpecificForce(t, (0.0, 0.0, -9.8)), AngularRate(t, zero)):
        state = est.step(s) or state
assert est.kernel_status.backend == {backend!r}
"""


def startup(backends: tuple[str, ...], runs: int = 4) -> dict[str, dict[str, float]]:
    """Process start to first state (s), per backend: the first run (``cold``: the first process after the
    bench's own imports; the page cache is not dropped) and the median of the others (``warm``). Python's start
    and the imports of numpy and scipy are in both; the difference between the backends is the kernel's."""
    out: dict[str, dict[str, float]] = {}
    for backend in backends:
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", _FIRST_STATE.format(backend=backend)], check=True)
            times.append(time.perf_counter() - t0)
        out[backend] = {"cold_s": round(times[0], 3), "warm_s": round(statistics.median(times[1:]), 3)}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="5 s of data, one repeat")
    args = parser.parse_args(argv)
    figures = bench_estimator(duration_s=5.0, repeats=1) if args.quick else bench_estimator()
    print(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
