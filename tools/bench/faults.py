"""Fault injection: named scenarios, each with the outcome it must have, run through the real estimator.

Every scenario simulates ``car-figure8`` with industrial-grade noise and biases the filter models (as
:mod:`tools.bench.consistency`), injects one fault, runs GPS-aided AAINS from the truth, and checks what the
estimator did: what it refused or rejected and counted, what it flagged, and that its solution stayed finite
and within its own 3 sigma. ``python -m alphanav.tools.bench.faults`` prints every outcome as JSON;
``tests/integration`` asserts them.

Faults of the buses and links, seen from the daemon (a CAN bus that goes down, a MAVLink link that stalls), are
in :mod:`tools.bench.link_faults`; random frames and bytes in :mod:`tools.bench.fuzz`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig, InitConfig, LimitsConfig
from alphanav.estimator.health import Health
from alphanav.estimator.indices import BALPHA, DP
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import AngularAcceleration, GpsFix, Sample, SpecificForce
from alphanav.estimator.state import Mode, NavState
from alphanav.tools.sim import simulate
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GpsErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.tuning import init_config, noise_config

BASE_ERRORS = SensorErrors(
    accel=AccelErrors(bias_turn_on_std_mg=2.0, noise_density_ug_rthz=60.0),
    gyro=GyroErrors(noise_density_dps_rthz=0.005),
    angular_accel=AngularAccelErrors(bias_turn_on_std_mradps2=5.0, noise_density_radps2_rthz=0.003),
    gps=GpsErrors(position_noise_ne_m=1.0, position_noise_d_m=2.0, velocity_noise_mps=0.05, latency_ms=50.0),
)
INIT = InitConfig(position_std_m=2.0, velocity_std_mps=0.1, level_std_deg=0.1, heading_std_deg=0.5)


@dataclass
class Outcome:
    """What a scenario checked: each check is (what, passed, the numbers behind it)."""

    name: str
    checks: list[tuple[str, bool, str]] = field(default_factory=list)
    figures: dict[str, Any] = field(default_factory=dict)

    def check(self, what: str, passed: bool, detail: str = "") -> None:
        self.checks.append((what, bool(passed), detail))

    @property
    def passed(self) -> bool:
        return all(ok for _, ok, _ in self.checks)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "passed": self.passed,
            "checks": [{"check": w, "passed": ok, "detail": d} for w, ok, d in self.checks],
            "figures": self.figures,
        }


@dataclass
class Run:
    """A filtered run: the states, their errors against the truth, and the estimator (for its counters)."""

    states: list[NavState]
    pos_err: np.ndarray  # (n, 3) NED, m
    pos_std: np.ndarray  # (n, 3)
    est: Estimator

    @property
    def times(self) -> np.ndarray:
        return np.array([s.time for s in self.states])

    def inside_3_sigma(self, mask: np.ndarray | None = None) -> float:
        inside = np.all(np.abs(self.pos_err) <= 3.0 * self.pos_std, axis=1)
        return float(np.mean(inside if mask is None else inside[mask]))

    def flagged(self, flag: Health) -> np.ndarray:
        return np.array([bool(s.health & flag) for s in self.states])

    def finite(self) -> bool:
        return all(math.isfinite(s.lat + s.lon + s.height + sum(s.v_eb_n) + sum(s.q_nb)) for s in self.states)


def run(
    *,
    duration_s: float = 20.0,
    seed: int = 3,
    errors: SensorErrors = BASE_ERRORS,
    mutate: Callable[[list[Sample]], list[Sample]] | None = None,
    limits: LimitsConfig | None = None,
    scenario: str = "car-figure8",
    include_saturated: bool = False,
) -> Run:
    """Simulate, optionally change the sample stream, and filter it with GPS-aided AAINS."""
    res = simulate(scenario, duration_s=duration_s, seed=seed, errors=errors, rate_hz=1000.0)
    tr = res.truth
    samples = [s for s in res.samples(include_saturated=include_saturated) if s.time > tr.time[0]]
    if mutate is not None:
        samples = mutate(samples)
    cfg = EstimatorConfig(
        mode=Mode.AAINS,
        noise=noise_config(errors, 1000.0),
        init=init_config(errors, INIT),
        limits=limits or LimitsConfig(),
    )
    est = Estimator(
        cfg,
        initial=res.initial_state(),
    )
    states = [st for s in samples if (st := est.step(s)) is not None]
    t_truth = tr.time
    err = np.zeros((len(states), 3))
    std = np.zeros((len(states), 3))
    for k, st in enumerate(states):
        i = min(int(np.searchsorted(t_truth, st.time - 1e-7)), len(t_truth) - 1)
        err[k] = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st.lat, st.lon, st.height)
        std[k] = st.std[DP]
    return Run(states, err, std, est)


def _between(times: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return (times >= t0) & (times < t1)


def gps_glitch() -> Outcome:
    """A 50 m step of the reported position for 2 s: every fix in it rejected by the gate and flagged, the
    position within its 3 sigma throughout, no reset."""
    out = Outcome("gps_glitch_50m_2s")
    errors = replace(BASE_ERRORS, gps=replace(BASE_ERRORS.gps, glitches=((10.0, 2.0, 50.0, 0.0, 0.0),)))
    r = run(errors=errors)
    t = r.times
    c = r.est.counters
    during = _between(t, 10.1, 12.0)
    out.figures = {
        "gps_position_rejected": c.get("updates.gps_position.rejected", 0),
        "inside_3_sigma_during": r.inside_3_sigma(during),
        "max_pos_error_during_m": float(np.abs(r.pos_err[during]).max()),
    }
    out.check("the ~20 fixes of the glitch are rejected", 18 <= c.get("updates.gps_position.rejected", 0) <= 22)
    out.check(
        "rejection flagged during the glitch", bool(np.mean(r.flagged(Health.GPS_POSITION_REJECTED)[during]) > 0.9)
    )
    out.check("position within 3 sigma during the glitch", r.inside_3_sigma(during) == 1.0)
    out.check("no reset", c.get("gps_resets", 0) == 0)
    out.check("state finite", r.finite())
    return out


def gps_persistent_offset() -> Outcome:
    """A 50 m offset that persists: rejected for ``gates.gps_reset_after_s`` (5 s), then a counted reset to
    GPS, after which the fixes are accepted again."""
    out = Outcome("gps_persistent_offset_50m")
    errors = replace(BASE_ERRORS, gps=replace(BASE_ERRORS.gps, glitches=((8.0, 100.0, 50.0, 0.0, 0.0),)))
    r = run(errors=errors, duration_s=20.0)
    t = r.times
    resets = r.flagged(Health.GPS_RESET)
    t_reset = float(t[resets][0]) if resets.any() else math.nan
    c = r.est.counters
    after = _between(t, t_reset + 1.0, 20.0)
    out.figures = {"reset_at_s": t_reset, "gps_resets": c.get("gps_resets", 0)}
    out.check("reset 5 s after the offset began (+- one fix)", abs(t_reset - 13.1) < 0.25, f"reset at {t_reset:.2f} s")
    out.check("exactly one reset", c.get("gps_resets", 0) == 1)
    out.check("accepted again after the reset", not r.flagged(Health.GPS_POSITION_REJECTED)[after].any())
    out.check("state finite", r.finite())
    return out


def gps_outage() -> Outcome:
    """10 s without GPS: dead reckoning flagged within 1 s, no reset when GPS returns, errors within 3 sigma."""
    out = Outcome("gps_outage_10s")
    errors = replace(BASE_ERRORS, gps=replace(BASE_ERRORS.gps, outages=((5.0, 10.0),)))
    r = run(errors=errors, duration_s=22.0)
    t = r.times
    dr = r.flagged(Health.DEAD_RECKONING)
    t_dr = float(t[dr][0]) if dr.any() else math.nan
    c = r.est.counters
    out.figures = {
        "dead_reckoning_flag_at_s": t_dr,
        "inside_3_sigma_during_outage": r.inside_3_sigma(_between(t, 5.0, 15.0)),
        "pos_error_at_outage_end_m": float(np.linalg.norm(r.pos_err[np.searchsorted(t, 15.0) - 1])),
        "pos_std_at_outage_end_m": float(np.linalg.norm(r.pos_std[np.searchsorted(t, 15.0) - 1])),
    }
    # the last fix before the outage is at 4.9 s: the flag is due at 5.9 s
    out.check("dead reckoning flagged within 1 s", 5.0 < t_dr <= 6.0, f"flag at {t_dr:.3f} s")
    out.check("flag cleared once GPS is back", not dr[_between(t, 15.5, 22.0)].any())
    out.check("no reset when GPS returns", c.get("gps_resets", 0) == 0)
    out.check("position within 3 sigma during the outage", r.inside_3_sigma(_between(t, 5.0, 15.0)) >= 0.99)
    out.check("state finite", r.finite())
    return out


def imu_dropouts() -> Outcome:
    """1 % of every triad's samples lost: the missing input held and flagged, the solution consistent."""
    out = Outcome("imu_dropouts_1pct")
    errors = replace(
        BASE_ERRORS,
        accel=replace(BASE_ERRORS.accel, drop_probability=0.01),
        angular_accel=replace(BASE_ERRORS.angular_accel, drop_probability=0.01),
        gyro=replace(BASE_ERRORS.gyro, drop_probability=0.01),
    )
    r = run(errors=errors)
    c = r.est.counters
    out.figures = {"held_inputs": c["held_inputs"], "inside_3_sigma": r.inside_3_sigma()}
    out.check("held inputs counted (about 2 % of epochs)", 200 <= c["held_inputs"] <= 600, str(c["held_inputs"]))
    out.check("held inputs flagged", int(r.flagged(Health.INPUT_HELD).sum()) == c["held_inputs"])
    out.check("position within 3 sigma at >= 95 % of epochs", r.inside_3_sigma() >= 0.95)
    out.check("state finite", r.finite())
    return out


def duplicated_and_reordered() -> Outcome:
    """Every 97th sample sent twice, every 89th pair of epochs swapped: duplicates and late samples refused and
    counted, never integrated twice; the solution consistent."""
    out = Outcome("duplicated_and_reordered_samples")

    def mutate(samples: list[Sample]) -> list[Sample]:
        groups: list[list[Sample]] = []  # the samples of one time, in arrival order
        for s in samples:
            if groups and groups[-1][0].time == s.time:
                groups[-1].append(s)
            else:
                groups.append([s])
        for g in range(88, len(groups) - 1, 89):  # the later epoch first
            groups[g], groups[g + 1] = groups[g + 1], groups[g]
        stream = [s for group in groups for s in group]
        doubled: list[Sample] = []
        for i, s in enumerate(stream):
            doubled.append(s)
            if i % 97 == 0 and not isinstance(s, GpsFix):
                doubled.append(s)
        return doubled

    r = run(mutate=mutate)
    c = r.est.counters
    out.figures = {k: v for k, v in c.items() if k.startswith("refused")} | {"inside_3_sigma": r.inside_3_sigma()}
    out.check("duplicates refused and counted", c.get("refused.duplicate", 0) >= 150, str(c.get("refused.duplicate")))
    out.check("late samples refused and counted", c.get("refused.out_of_order", 0) >= 150)
    out.check("refusals flagged", bool(r.flagged(Health.SAMPLE_REFUSED).any()))
    out.check("position within 3 sigma at >= 95 % of epochs", r.inside_3_sigma() >= 0.95)
    out.check("state finite", r.finite())
    return out


def time_jumps() -> Outcome:
    """The IMU's time stamps jump 0.5 s ahead once (a gap), and one sample goes 10 ms back: both refused and
    counted; the estimator continues after the gap and stays consistent."""
    out = Outcome("time_jump_and_step_back")
    jumped: list[Sample] = []  # the IMU samples of the epoch that lands after the gap

    def mutate(samples: list[Sample]) -> list[Sample]:
        kept = [s for s in samples if not (8.0 <= s.time < 8.5) or isinstance(s, GpsFix)]
        t_after = min(s.time for s in kept if s.time >= 8.5 and not isinstance(s, GpsFix))
        jumped.extend(s for s in kept if s.time == t_after and isinstance(s, SpecificForce | AngularAcceleration))
        i = next(k for k, s in enumerate(kept) if s.time >= 12.0 and isinstance(s, SpecificForce))
        back = replace(kept[i], time=kept[i].time - 0.010)
        return [*kept[: i + 1], back, *kept[i + 1 :]]

    r = run(mutate=mutate)
    c = r.est.counters
    t = r.times
    out.figures = {k: v for k, v in c.items() if k.startswith("refused")}
    # the whole epoch that jumped is refused (its gyro sample, in AAINS, still serves as a measurement)
    out.check("the jump refused and counted", c.get("refused.time_jump", 0) == len(jumped) > 0)
    out.check("the step back refused and counted", c.get("refused.out_of_order", 0) == 1)
    out.check("no epoch integrated inside the gap", not _between(t, 8.0, 8.5).any())
    out.check("consistent again 2 s after the gap", r.inside_3_sigma(_between(t, 10.5, 20.0)) >= 0.95)
    out.check("state finite", r.finite())
    return out


def accel_clipping() -> Outcome:
    """An accelerometer with a 2 g range on the racing drone: clipped epochs counted and flagged (the filter
    knows the range from ``limits.accel_range_mps2``), the state finite."""
    out = Outcome("accel_clipping_2g")
    rng_mps2 = 2.0 * 9.80665
    errors = replace(BASE_ERRORS, accel=replace(BASE_ERRORS.accel, range_mps2=rng_mps2))
    r = run(
        errors=errors,
        scenario="drone-race",
        duration_s=10.0,
        include_saturated=True,
        limits=LimitsConfig(accel_range_mps2=rng_mps2),
    )
    c = r.est.counters
    flagged = int(r.flagged(Health.IMU_CLIPPING).sum())
    out.figures = {"clipped_epochs": c.get("clipped_epochs", 0), "flagged_states": flagged}
    out.check("clipped epochs counted", c.get("clipped_epochs", 0) > 100, str(c.get("clipped_epochs", 0)))
    out.check("each clipped epoch flagged", flagged == c.get("clipped_epochs", 0))
    out.check("state finite", r.finite())
    return out


def angular_accel_bias_step() -> Outcome:
    """The angular accelerometer's y bias steps by 0.2 rad/s^2 at 10 s: the gyro innovations show it (their
    mean moves: the bias is let loose to re-learn, flagged and counted), the bias estimate follows it to within
    3 sigma, the state stays finite."""
    out = Outcome("angular_accel_bias_step_0.2")
    step = 0.2

    def mutate(samples: list[Sample]) -> list[Sample]:
        def stepped(s: Sample) -> Sample:
            if isinstance(s, AngularAcceleration) and s.time >= 10.0:
                a = s.alpha_ib_b
                return replace(s, alpha_ib_b=(a[0], a[1] + step, a[2]))
            return s

        return [stepped(s) for s in samples]

    res_bias = simulate("car-figure8", duration_s=20.0, seed=3, errors=BASE_ERRORS, rate_hz=1000.0).imu
    true_bias_y = float(res_bias.angular_accel.bias[-1, 1]) + step
    r = run(mutate=mutate)
    t = r.times
    c = r.est.counters
    last = r.states[-1]
    err = last.angular_accel_bias_b[1] - true_bias_y
    sigma = last.std[BALPHA][1]
    detected = (
        r.flagged(Health.GYRO_REJECTED) | r.flagged(Health.GYRO_RESET) | r.flagged(Health.ANGULAR_ACCEL_BIAS_RELEARN)
    )
    t_detect = float(t[detected & (t >= 10.0)][0]) if (detected & (t >= 10.0)).any() else math.nan
    out.figures = {
        "detected_at_s": t_detect,
        "gyro_resets": c.get("gyro_resets", 0),
        "relearns": c.get("angular_accel_bias_relearns", 0),
        "bias_error_end_rps2": err,
        "bias_sigma_end_rps2": sigma,
    }
    out.check("detected within 0.5 s", 10.0 <= t_detect < 10.5, f"at {t_detect:.3f} s")
    out.check("counted", c.get("angular_accel_bias_relearns", 0) >= 1)
    out.check(
        "bias estimate within 3 sigma of the new bias at the end", abs(err) <= 3 * sigma, f"{err:.4g} vs {sigma:.3g}"
    )
    out.check("state finite", r.finite())
    return out


SCENARIOS: dict[str, Callable[[], Outcome]] = {
    "gps_glitch": gps_glitch,
    "gps_persistent_offset": gps_persistent_offset,
    "gps_outage": gps_outage,
    "imu_dropouts": imu_dropouts,
    "duplicated_and_reordered": duplicated_and_reordered,
    "time_jumps": time_jumps,
    "accel_clipping": accel_clipping,
    "angular_accel_bias_step": angular_accel_bias_step,
}


def main(scenarios: dict[str, Callable[[], Outcome]] | None = None) -> int:
    """Run ``scenarios`` (these by default) and print their outcomes as JSON; 1 when one failed."""
    outcomes = [fn().to_dict() for fn in (SCENARIOS if scenarios is None else scenarios).values()]
    print(json.dumps(outcomes, indent=2, default=float))
    return 0 if all(o["passed"] for o in outcomes) else 1


if __name__ == "__main__":
    raise SystemExit(main())
