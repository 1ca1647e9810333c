"""Accelerometer-array measurements (GFINS) from a simulated truth: eq. 2 at every accelerometer.

``f_k = e_k . (f_ib_b + omega x (omega x rho_k) + alpha x rho_k)`` from the same truth as the triads
(:meth:`estimator.accel_array.AccelArray.measure`), plus per-accelerometer errors from the grade's accelerometer
model (:class:`~.errors.TriadModel`, SI): fixed bias (the triad's x value for every accelerometer, or an explicit
vector of N), turn-on bias, bias random walk, white noise, scale factor, quantization, each accelerometer from its
own seeded streams (``accel_array.<k>.<error>``), so that an array of N draws the same numbers whichever other
sensors are simulated.

Geometries: ``paper-12`` (the paper's four triads, 1 m arms), ``cube-6`` (six accelerometers on the faces of a
0.1 m cube), or a TOML file::

    [accel_array]
    name = "my-array"
    positions_b_m = [[0.1, 0, 0], ...]   # one row per accelerometer, m
    axes_b = [[0, 1, 0], ...]           # unit sensitivity axes
    # or, instead of both: triads_b_m = [[0, 0, 0], [0.1, 0, 0], ...]  (body-aligned triads)
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from alphanav.estimator.accel_array import AccelArray, ArrayConfig, cube_6, paper_12
from alphanav.estimator.samples import AccelArraySample, GpsFix, Sample

from .errors import TriadModel
from .imu_model import stream
from .jet import Array
from .simulate import SimResult

#: Built-in geometries by name.
GEOMETRIES = {"paper-12": lambda: paper_12(1.0), "cube-6": lambda: cube_6(0.05)}


def geometry(name_or_path: str) -> ArrayConfig:
    """A built-in geometry by name, or one from a TOML file (module docstring)."""
    if name_or_path in GEOMETRIES:
        return GEOMETRIES[name_or_path]()
    path = Path(name_or_path)
    if not path.suffix == ".toml":
        raise ValueError(f"unknown accelerometer array {name_or_path!r}: {', '.join(GEOMETRIES)} or a .toml file")
    try:
        table = tomllib.loads(path.read_text()).get("accel_array")
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"accelerometer array file {path}: {e}") from e
    if not isinstance(table, dict):
        raise ValueError(f"{path}: no [accel_array] table")
    name = str(table.get("name", path.stem))
    if "triads_b_m" in table:
        return ArrayConfig.from_triads([tuple(map(float, p)) for p in table["triads_b_m"]], name=name)  # type: ignore[misc]
    try:
        pos = tuple(tuple(float(x) for x in p) for p in table["positions_b_m"])
        axes = tuple(tuple(float(x) for x in e) for e in table["axes_b"])
    except KeyError as e:
        raise ValueError(f"{path}: [accel_array] needs positions_b_m and axes_b, or triads_b_m") from e
    return ArrayConfig(pos, axes, name=name)  # type: ignore[arg-type]


class ArraySimulator:
    """The array's error state across chunks (turn-on biases drawn once, the random walks continued).

    Parameters
    ----------
    array : AccelArray
    model : TriadModel
        The accelerometer grade, SI (each accelerometer takes the triad's x-axis figures).
    seed : int
    rate_hz : float
    bias_mps2 : sequence of N floats, optional
        Fixed per-accelerometer biases, m/s^2, instead of the model's x value for all.
    """

    def __init__(
        self, array: AccelArray, model: TriadModel, seed: int, rate_hz: float, bias_mps2: Array | None = None
    ) -> None:
        n = array.n
        self.array, self.model = array, model
        self.dt_s = 1.0 / rate_hz
        self.noise_std = model.noise_density * math.sqrt(rate_hz)
        self._noise = [stream(seed, f"accel_array.{k}.white_noise") for k in range(n)]
        self._rw = [stream(seed, f"accel_array.{k}.bias_random_walk") for k in range(n)]
        turn_on = [
            model.bias_turn_on_std * stream(seed, f"accel_array.{k}.bias_turn_on").standard_normal() for k in range(n)
        ]
        scale = [
            model.scale_factor[0] + model.scale_factor_std * stream(seed, f"accel_array.{k}.scale").standard_normal()
            for k in range(n)
        ]
        fixed = np.full(n, float(model.bias[0])) if bias_mps2 is None else np.asarray(bias_mps2, dtype=float)
        if fixed.shape != (n,):
            raise ValueError(f"bias_mps2 needs {n} values, got {fixed.shape}")
        #: The constant part of each accelerometer's bias (fixed + turn-on), m/s^2.
        self.bias0 = fixed + np.array(turn_on)
        self.scale = 1.0 + np.array(scale)
        self._walk = np.zeros(n)

    def step(self, y_true: Array) -> tuple[Array, Array]:
        """Measured ``Y`` (K, N) and the true bias (K, N) of the next K epochs of ideal ``y_true``."""
        m, (kn, n) = self.model, y_true.shape
        bias = np.broadcast_to(self.bias0, (kn, n)).copy()
        noise = np.zeros((kn, n))
        for k in range(n):
            if m.bias_random_walk > 0.0:
                w = self._walk[k] + np.cumsum(
                    m.bias_random_walk * math.sqrt(self.dt_s) * self._rw[k].standard_normal(kn)
                )
                self._walk[k] = w[-1] if kn else self._walk[k]
                bias[:, k] += w
            if self.noise_std > 0.0:
                noise[:, k] = self.noise_std * self._noise[k].standard_normal(kn)
        y = y_true * self.scale + bias + noise
        if m.quantization > 0.0:
            y = np.round(y / m.quantization) * m.quantization
        return y, bias


def ideal_measurements(res: SimResult, array: AccelArray) -> Array:
    """Eq. 2 from the truth of ``res`` at its epochs: ``Y`` (K, N), m/s^2."""
    tr = res.truth
    return array.measure(tr.alpha_ib_b, tr.f_ib_b, tr.omega_ib_b)


def array_samples(
    res: SimResult,
    array: AccelArray,
    *,
    ideal: bool = False,
    sim: ArraySimulator | None = None,
    gps: bool = True,
    source: str = "sim",
) -> list[Sample]:
    """GFINS samples of ``res``: one :class:`AccelArraySample` per epoch and the GPS fixes, in time order.

    ``ideal``: error free, at the true instants (as :meth:`SimResult.samples`); otherwise through ``sim`` (the
    array's error state, required) at the sensor time stamps.
    """
    y = ideal_measurements(res, array)
    imu = res.imu
    if ideal:
        times = imu.time_true
    else:
        if sim is None:
            raise ValueError("a non-ideal array needs its ArraySimulator")
        y, _ = sim.step(y)
        times = imu.time_sensor
    out: list[Sample] = [
        AccelArraySample(t, tuple(v), t, rx, source, s)
        for t, v, rx, s in zip(times.tolist(), y.tolist(), imu.time_transmit.tolist(), imu.seq.tolist(), strict=True)
    ]
    if gps:
        out += [s for s in res.samples(ideal=ideal, source=source) if isinstance(s, GpsFix)]
    out.sort(key=lambda x: (x.time, isinstance(x, GpsFix)))
    return out
