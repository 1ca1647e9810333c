"""TINS, GFINS, AINS and AAINS side by side: the same trajectory, the same sensor errors, GPS and an outage.

Each architecture runs on the same simulated truth with the sensor errors of :func:`tools.bench.consistency.
sensor_errors` (industrial-grade noise and turn-on biases, the same accelerometer grade for the triad and for
each of GFINS's 12 accelerometers on :data:`tools.bench.consistency.GFINS_ARRAY`), GPS at the scenario's rate
with an outage from ``outage_start_s`` for ``outage_s``. Reported per architecture: the RMS position, velocity
and attitude errors with GPS (from 5 s to the outage), the errors at the end of the outage, and the angular
acceleration output against the truth (RMS error, and the delay that best aligns it with the truth, from the
cross-correlation of the two over the GPS span).

``python -m alphanav.tools.bench.architectures [--duration S] [--scenarios a,b] [--markdown]``
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from alphanav.estimator import earth
from alphanav.estimator.accel_array import AccelArray
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.rotation import quat_to_dcm
from alphanav.estimator.samples import GpsFix
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.accel_array import ArraySimulator, array_samples
from alphanav.tools.sim.tuning import init_config, noise_config

from .consistency import GFINS_ARRAY, INIT, sensor_errors

MODES = (Mode.TINS, Mode.GFINS, Mode.AINS, Mode.AAINS)


def one(mode: Mode, scenario: str, *, duration_s: float, outage_start_s: float, outage_s: float, seed: int) -> dict:
    errors = sensor_errors(mode)
    res = simulate(scenario, duration_s=duration_s, seed=seed, errors=errors, rate_hz=1000.0)
    tr = res.truth
    cfg = EstimatorConfig(
        mode=mode,
        noise=noise_config(errors, 1000.0),
        init=init_config(errors, INIT),
        accel_array=GFINS_ARRAY if mode is Mode.GFINS else None,
    )
    est = Estimator(
        cfg,
        initial=res.initial_state(),
    )
    if mode is Mode.GFINS:
        arr = AccelArray(GFINS_ARRAY)
        samples = array_samples(res, arr, sim=ArraySimulator(arr, errors.accel.to_si(), seed, 1000.0))
    else:
        samples = res.samples()
    t_out, t_back = outage_start_s, outage_start_s + outage_s
    index = {round(t * 1e6): i for i, t in enumerate(tr.time.tolist())}
    rows: list[tuple[float, float, float, float]] = []
    alpha_est: list[np.ndarray] = []
    alpha_true: list[np.ndarray] = []
    at_end: dict[str, float] = {}
    for s in samples:
        if s.time <= tr.time[0] or (isinstance(s, GpsFix) and t_out <= s.time < t_back):
            continue
        st = est.step(s)
        if st is None:
            continue
        i = index[round(st.time * 1e6)]
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st.lat, st.lon, st.height)
        dv = np.array(st.v_eb_n) - tr.v_eb_n[i]
        E = quat_to_dcm(np.array(st.q_nb)) @ quat_to_dcm(tr.q_nb[i]).T
        att = float(np.arccos(np.clip((np.trace(E) - 1.0) / 2.0, -1.0, 1.0)))
        rows.append((st.time, float(np.linalg.norm(dp)), float(np.linalg.norm(dv)), att))
        if 5.0 <= st.time < t_out:
            alpha_est.append(np.array(st.alpha_ib_b))
            alpha_true.append(tr.alpha_ib_b[i])
        if abs(st.time - (t_back - 1e-3)) < 5e-4:
            at_end = {"position_m": rows[-1][1], "velocity_mps": rows[-1][2], "attitude_deg": np.degrees(att)}
    r = np.array(rows)
    gps = (r[:, 0] >= 5.0) & (r[:, 0] < t_out)
    ae, at = np.array(alpha_est), np.array(alpha_true)
    err = ae - at
    # delay: the lag (ms) maximizing the correlation of the estimate with the truth, summed over the axes
    lags = range(-20, 21)
    score = [sum(float(np.dot(np.roll(ae[:, j], -k)[50:-50], at[50:-50, j])) for j in range(3)) for k in lags]
    return {
        "mode": mode.value,
        "scenario": scenario,
        "gps_rms": {
            "position_m": float(np.sqrt(np.mean(r[gps, 1] ** 2))),
            "velocity_mps": float(np.sqrt(np.mean(r[gps, 2] ** 2))),
            "attitude_deg": float(np.degrees(np.sqrt(np.mean(r[gps, 3] ** 2)))),
        },
        f"after_{outage_s:g}s_outage": at_end,
        "angular_acceleration": {
            "rms_error_rps2": float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
            "truth_rms_rps2": float(np.sqrt(np.mean(np.sum(at**2, axis=1)))),
            "delay_ms": int(list(lags)[int(np.argmax(score))]),
        },
    }


def markdown(rows: list[dict[str, Any]], outage_s: float) -> str:
    key = f"after_{outage_s:g}s_outage"
    out = [
        "| scenario | mode | pos RMS, GPS (m) | vel RMS (m/s) | att RMS (deg) | pos after outage (m) | vel (m/s) "
        "| att (deg) | alpha RMS error (rad/s²) | alpha delay (ms) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    nan = float("nan")
    for r in rows:
        g, o, a = r["gps_rms"], r[key], r["angular_acceleration"]
        out.append(
            f"| {r['scenario']} | {r['mode']} | {g['position_m']:.2f} | {g['velocity_mps']:.3f} | "
            f"{g['attitude_deg']:.3f} | {o.get('position_m', nan):.1f} | {o.get('velocity_mps', nan):.2f} | "
            f"{o.get('attitude_deg', nan):.2f} | {a['rms_error_rps2']:.3f} | {a['delay_ms']} |"
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--outage-start", type=float, default=15.0)
    p.add_argument("--outage", type=float, default=10.0)
    p.add_argument("--scenarios", default="car-figure8,drone-race")
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    rows = [
        one(m, sc, duration_s=a.duration, outage_start_s=a.outage_start, outage_s=a.outage, seed=a.seed)
        for sc in a.scenarios.split(",")
        for m in MODES
    ]
    print(markdown(rows, a.outage) if a.markdown else json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
