"""The simulation: truth, IMU and GPS samples of a scenario, in one piece or in chunks, as arrays or samples.

Time base (what other parts rely on)
    The simulation starts at t = 0 s. IMU epoch k is stamped ``time_us = round(k * 1e6 / rate_hz)`` on the
    sensor's clock (exactly the CAN ``TimeStamp`` and the MAVLink ``time_usec``), and ``time_sensor =
    time_us * 1e-6`` s. The truth of epoch k is at its true sampling instant ``time_true = time_sensor +
    jitter`` (equal without jitter). It is sent at ``time_transmit = time_sensor + latency`` (the timestamp of
    the CAN frames and tlog records, on a fixed epoch). GPS fixes are at ``j / gps_rate_hz`` on the same clock
    (time of validity), sent ``latency_ms`` later. As estimator samples: ``time = time_sensor = time_sensor``
    of the epoch, ``time_receive = time_transmit``, ``seq`` the epoch number (IMU) or fix number (GPS).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from alphanav.estimator.navigator import InitialState
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce

from .errors import SensorErrors
from .gps_model import GpsOutput, GpsSimulator
from .imu_model import TriadOutput, TriadSimulator, stream
from .jet import Array
from .kinematics import Start, Trajectory, Truth
from .presets import grade_errors
from .scenarios import Scenario, get_scenario

#: Sort rank of the sample kinds within one time (an IMU epoch before a GPS fix of the same time).
_KIND_RANK = {AngularAcceleration: 0, SpecificForce: 1, AngularRate: 2, GpsFix: 3}


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines a run (with the seed, the same config gives the same numbers)."""

    scenario: str
    description: str
    scenario_params: tuple[tuple[str, float], ...]
    duration_s: float
    seed: int
    grade: str
    errors: SensorErrors
    start: Start
    rate_hz: float
    gps_rate_hz: float

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready form (tuples become lists)."""
        d = asdict(self)
        d["scenario_params"] = dict(self.scenario_params)
        return d


@dataclass(frozen=True)
class ImuRecord:
    """IMU epochs of a chunk (N epochs); per-triad outputs in :class:`~.imu_model.TriadOutput`."""

    seq: np.ndarray
    time_us: np.ndarray
    time_sensor: Array
    time_true: Array
    time_transmit: Array
    accel: TriadOutput
    gyro: TriadOutput
    angular_accel: TriadOutput


@dataclass(frozen=True)
class GpsRecord:
    """GPS fixes of a chunk (M fixes; outages removed): the receiver output and the antenna's truth."""

    fixes: GpsOutput
    time_us: np.ndarray
    time_sensor: Array
    time_transmit: Array
    num_sats: int

    @property
    def seq(self) -> np.ndarray:
        return self.fixes.index


@dataclass(frozen=True)
class SimResult:
    """One chunk (or all) of a run: the config, the truth at the IMU epochs, the IMU and GPS records.

    ``truth`` is evaluated at ``imu.time_true``; ``truth.f_ib_b``, ``omega_ib_b`` and ``alpha_ib_b`` are what ideal
    sensors measure there.
    """

    config: SimConfig
    truth: Truth
    imu: ImuRecord
    gps: GpsRecord
    realized: dict[str, Any]

    def initial_state(self, *, with_inputs: bool = False) -> InitialState:
        """The truth at the first IMU epoch as an estimator's start (what the tests and benches start from).

        ``with_inputs``: also the ideal inputs of that epoch (specific force, angular acceleration, gyro rate),
        so that the first integration step has its previous-epoch inputs, as the mechanization tests need.
        """
        tr = self.truth

        def v3(a: np.ndarray) -> tuple[float, float, float]:
            return (float(a[0][0]), float(a[0][1]), float(a[0][2]))

        q = tr.q_nb[0]
        extra: dict[str, Any] = {}
        if with_inputs:
            extra = {"f_ib_b": v3(tr.f_ib_b), "alpha_ib_b": v3(tr.alpha_ib_b), "omega_gyro_b": v3(tr.omega_ib_b)}
        return InitialState(
            time=float(tr.time[0]),
            lat=float(tr.lat[0]),
            lon=float(tr.lon[0]),
            height=float(tr.h[0]),
            v_eb_n=v3(tr.v_eb_n),
            q_nb=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
            omega_ib_b=v3(tr.omega_ib_b),
            **extra,
        )

    def samples(
        self,
        *,
        ideal: bool = False,
        order: Literal["time", "receive"] = "time",
        include_saturated: bool = False,
        source: str = "sim",
    ) -> list[Sample]:
        """The samples an estimator would get, sorted by ``time`` (or by ``time_receive``).

        Parameters
        ----------
        ideal : bool
            True: every epoch, error free, from the truth at its true instant (``time = time_true``), and the
            antenna's true GPS positions and velocities (with the reported accuracies). False: the simulated
            sensor outputs, without the dropped samples.
        order : "time" or "receive"
            Sort by time of validity or by receive time (what a live receiver sees; GPS arrives late).
        include_saturated : bool
            Keep triads flagged as saturated (a driver rejects them, as the DBC says).
        """
        imu, gps = self.imu, self.gps
        out: list[Sample] = []
        if ideal:
            t_list = imu.time_true.tolist()
            t_rx = imu.time_transmit.tolist()
            seqs = imu.seq.tolist()
            for cls, values in (
                (AngularAcceleration, self.truth.alpha_ib_b),
                (SpecificForce, self.truth.f_ib_b),
                (AngularRate, self.truth.omega_ib_b),
            ):
                for t, v, rx, s in zip(t_list, values.tolist(), t_rx, seqs, strict=True):
                    out.append(cls(t, tuple(v), t, rx, source, s))
        else:
            for cls, triad in (
                (AngularAcceleration, imu.angular_accel),
                (SpecificForce, imu.accel),
                (AngularRate, imu.gyro),
            ):
                keep = ~triad.dropped if include_saturated else ~(triad.dropped | triad.saturated)
                for t, v, rx, s in zip(
                    imu.time_sensor[keep].tolist(),
                    triad.measured[keep].tolist(),
                    imu.time_transmit[keep].tolist(),
                    imu.seq[keep].tolist(),
                    strict=True,
                ):
                    out.append(cls(t, tuple(v), t, rx, source, s))
        f = gps.fixes
        lat, lon, h, v = (
            (f.true_lat, f.true_lon, f.true_height, f.true_v_eb_n) if ideal else (f.lat, f.lon, f.height, f.v_eb_n)
        )
        lever = tuple(self.config.errors.gps.lever_arm_b_m)
        for t, la, lo, hh, vv, rx, s in zip(
            gps.time_sensor.tolist(),
            lat.tolist(),
            lon.tolist(),
            h.tolist(),
            v.tolist(),
            gps.time_transmit.tolist(),
            gps.seq.tolist(),
            strict=True,
        ):
            out.append(
                GpsFix(
                    time=t,
                    lat=la,
                    lon=lo,
                    height=hh,
                    pos_std_ne=f.pos_std_ne,
                    pos_std_d=f.pos_std_d,
                    v_eb_n=tuple(vv),
                    vel_std=f.vel_std,
                    fix_type=3,
                    num_sats=gps.num_sats,
                    lever_arm_b=lever,  # type: ignore[arg-type]
                    time_sensor=t,
                    time_receive=rx,
                    source=source,
                    seq=s,
                )
            )
        if order == "receive":
            out.sort(key=lambda x: (x.time_receive, x.time, _KIND_RANK[type(x)]))
        else:
            out.sort(key=lambda x: (x.time, _KIND_RANK[type(x)]))
        return out


class Simulator:
    """A seeded run of a scenario that produces its results chunk by chunk (memory stays flat).

    Parameters
    ----------
    scenario : Scenario or str
        A :class:`~.scenarios.Scenario`, a built-in name or a ``.toml`` path (with ``scenario_params``).
    duration_s : float or None
        Length of the run, s (None: the scenario's default).
    seed : int
    grade : str or None
        Error preset (:data:`~.presets.GRADES`); None: the scenario's default. Ignored if ``errors`` is given.
    errors : SensorErrors or None
        Explicit error configuration.
    start : Start
    rate_hz : float
        IMU rate, Hz.
    gps_rate_hz : float or None
        GPS rate, Hz (0: no GPS; None: the scenario's default).
    scenario_params : dict
        Builder parameters of a named scenario.
    """

    def __init__(
        self,
        scenario: Scenario | str,
        *,
        duration_s: float | None = None,
        seed: int = 0,
        grade: str | None = None,
        errors: SensorErrors | None = None,
        start: Start | None = None,
        rate_hz: float = 1000.0,
        gps_rate_hz: float | None = None,
        scenario_params: dict[str, float] | None = None,
    ) -> None:
        if isinstance(scenario, str):
            params = dict(scenario_params or {})
            if duration_s is not None and "duration_s" not in params:
                params["duration_s"] = duration_s  # builders that place events (flips) need the duration
            scenario = get_scenario(scenario, **params)
        elif scenario_params:
            raise ValueError("scenario_params only apply to a scenario given by name or path")
        if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 1e6):
            raise ValueError(f"rate_hz must be within (0, 1e6], got {rate_hz}")
        gps_rate = scenario.gps_rate_hz if gps_rate_hz is None else gps_rate_hz
        if not (math.isfinite(gps_rate) and 0.0 <= gps_rate <= rate_hz):
            raise ValueError(f"gps_rate_hz must be within [0, rate_hz], got {gps_rate}")
        duration = scenario.duration_s if duration_s is None else duration_s
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration_s must be finite and > 0, got {duration}")
        if errors is not None:
            grade_name = "custom"
        elif grade is None and scenario.default_errors is not None:
            grade_name, errors = scenario.default_grade, scenario.default_errors
        else:
            grade_name = grade or scenario.default_grade
            errors = grade_errors(grade_name)
        start = start or Start()
        self.scenario = scenario
        self.config = SimConfig(
            scenario=scenario.name,
            description=scenario.description,
            scenario_params=scenario.params,
            duration_s=duration,
            seed=seed,
            grade=grade_name,
            errors=errors,
            start=start,
            rate_hz=rate_hz,
            gps_rate_hz=gps_rate,
        )
        self.trajectory = Trajectory(scenario.motion, start)
        self._accel = TriadSimulator(errors.accel.to_si(), "accel", seed, rate_hz)
        self._gyro = TriadSimulator(errors.gyro.to_si(), "gyro", seed, rate_hz)
        self._ang = TriadSimulator(errors.angular_accel.to_si(), "angular_accel", seed, rate_hz)
        self._gps = GpsSimulator(errors.gps, seed, gps_rate) if gps_rate > 0 else None
        self._jitter = stream(seed, "imu.jitter")
        self._latency = stream(seed, "imu.latency")
        #: IMU epochs in the run: t = k / rate for k = 0 .. n_epochs - 1, all before duration_s.
        self.n_epochs = max(1, math.ceil(duration * rate_hz - 1e-9))
        self.n_fixes = math.ceil(duration * gps_rate - 1e-9) if gps_rate > 0 else 0
        self._next_epoch = 0
        self._next_fix = 0

    @property
    def done(self) -> bool:
        return self._next_epoch >= self.n_epochs

    def realized(self) -> dict[str, Any]:
        """The constants drawn for this run (turn-on biases, sensitivity matrices), SI."""
        return {"accel": self._accel.realized(), "gyro": self._gyro.realized(), "angular_accel": self._ang.realized()}

    def next_chunk(self, max_epochs: int) -> SimResult:
        """The next ``max_epochs`` IMU epochs (fewer at the end) and the GPS fixes of their time span."""
        if self.done:
            raise StopIteration("the run is complete")
        cfg = self.config
        k = np.arange(self._next_epoch, min(self.n_epochs, self._next_epoch + max_epochs), dtype=np.int64)
        self._next_epoch = int(k[-1]) + 1
        time_us = np.rint(k * (1e6 / cfg.rate_hz)).astype(np.int64)
        t_sensor = time_us * 1e-6
        timing = cfg.errors.timing
        jitter = np.zeros(k.size)
        if timing.jitter_std_us > 0.0:
            limit = 0.4 / cfg.rate_hz
            jitter = np.clip(timing.jitter_std_us * 1e-6 * self._jitter.standard_normal(k.size), -limit, limit)
        t_true = np.maximum(t_sensor + jitter, 0.0)
        latency = np.full(k.size, timing.latency_us * 1e-6)
        if timing.latency_jitter_us > 0.0:
            latency += timing.latency_jitter_us * 1e-6 * self._latency.random(k.size)
        truth = self.trajectory.evaluate(t_true)
        imu = ImuRecord(
            seq=k,
            time_us=time_us,
            time_sensor=t_sensor,
            time_true=t_true,
            time_transmit=t_sensor + latency,
            accel=self._accel.step(truth.f_ib_b),
            gyro=self._gyro.step(truth.omega_ib_b),
            angular_accel=self._ang.step(truth.alpha_ib_b),
        )
        return SimResult(cfg, truth, imu, self._gps_chunk(), self.realized())

    def _gps_chunk(self) -> GpsRecord:
        """Fixes up to the end of the IMU epochs done so far (all remaining ones at the end of the run)."""
        cfg = self.config
        if self.done:
            j_end = self.n_fixes
        else:
            t_end = self._next_epoch / cfg.rate_hz
            j_end = min(self.n_fixes, math.ceil(t_end * cfg.gps_rate_hz - 1e-9))
        j = np.arange(self._next_fix, max(self._next_fix, j_end), dtype=np.int64)
        self._next_fix = max(self._next_fix, j_end)
        time_us = np.rint(j * (1e6 / cfg.gps_rate_hz)).astype(np.int64) if j.size else np.zeros(0, np.int64)
        t: Array = time_us.astype(float) * 1e-6
        errors = cfg.errors.gps
        if self._gps is None or j.size == 0:
            fixes = _no_fixes(errors)
        else:
            fixes = self._gps.step(j, self.trajectory.evaluate(t))
        keep = np.isin(j, fixes.index)
        return GpsRecord(
            fixes=fixes,
            time_us=time_us[keep],
            time_sensor=t[keep],
            time_transmit=t[keep] + errors.latency_ms * 1e-3,
            num_sats=errors.num_sats,
        )

    def chunks(self, chunk_s: float = 10.0) -> Iterator[SimResult]:
        """The rest of the run in chunks of ``chunk_s`` seconds of IMU epochs."""
        n = max(1, round(chunk_s * self.config.rate_hz))
        while not self.done:
            yield self.next_chunk(n)


def _no_fixes(errors: Any) -> GpsOutput:
    e = np.zeros(0)
    e3 = np.zeros((0, 3))
    return GpsOutput(np.zeros(0, np.int64), e, e, e, e3, e, e, e, e3, 0.0, 0.0, 0.0)


def simulate(
    scenario: Scenario | str,
    *,
    duration_s: float | None = None,
    seed: int = 0,
    grade: str | None = None,
    errors: SensorErrors | None = None,
    start: Start | None = None,
    rate_hz: float = 1000.0,
    gps_rate_hz: float | None = None,
    scenario_params: dict[str, float] | None = None,
) -> SimResult:
    """Simulate a whole run in one piece (arguments of :class:`Simulator`).

    Examples
    --------
    >>> r = simulate("car-figure8", duration_s=60.0, seed=1, grade="ideal")
    >>> samples = r.samples()            # estimator.samples objects in time order
    >>> r.truth.lat, r.truth.q_nb        # the truth at the IMU epochs
    """
    sim = Simulator(
        scenario,
        duration_s=duration_s,
        seed=seed,
        grade=grade,
        errors=errors,
        start=start,
        rate_hz=rate_hz,
        gps_rate_hz=gps_rate_hz,
        scenario_params=scenario_params,
    )
    return sim.next_chunk(sim.n_epochs)
