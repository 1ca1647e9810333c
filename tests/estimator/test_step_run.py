"""``Estimator.step_run`` (issue 18's block path: whole epochs through the kernel's ``an_epochs`` in one C call)
against ``Estimator.step`` sample by sample: bit-identical states (``repr``), counters, covariance, gyro status and
sequence, on clean and damaged runs (a gap, a duplicate, a late and a non-finite sample, a GPS outlier, shuffled
epochs, clipping), with the loop's stops (recovery flushes, the unmodelled-gyro-bias watch's short windows) and
lists cut anywhere."""

from __future__ import annotations

import dataclasses
import random

import pytest

from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.kernel import load
from alphanav.estimator.kernel.gsf import KernelAttitudeRecovery
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import Sample
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.presets import industrial
from alphanav.tools.sim.tuning import init_config, noise_config

from .test_kernel_estimator import _with_faults

MOD, STATUS = load("auto")
pytestmark = pytest.mark.skipif(MOD is None, reason=STATUS.reason)


def _config(rate_hz: float = 1000.0, **gates: float) -> EstimatorConfig:
    errors = industrial()
    base = EstimatorConfig(
        mode=Mode.AAINS,
        noise=noise_config(errors, rate_hz),
        init=dataclasses.replace(init_config(errors), levelling_window_s=0.5),
        kernel="c",
    )
    return dataclasses.replace(base, gates=dataclasses.replace(base.gates, **gates)) if gates else base


def _samples(scenario: str, duration_s: float = 3.0, rate_hz: float = 1000.0) -> list[Sample]:
    res = simulate(scenario, duration_s=duration_s, seed=11, errors=industrial(), rate_hz=rate_hz, gps_rate_hz=10.0)
    return list(res.samples())


def _both(cfg: EstimatorConfig, samples: list[Sample], cuts: list[int]) -> tuple[Estimator, Estimator, list, list]:
    ref, got = Estimator(cfg), Estimator(cfg)
    a = [(i, st) for i, s in enumerate(samples) if (st := ref.step(s)) is not None]
    b = []
    start = 0
    for end in [*cuts, len(samples)]:
        b += [(start + i, st) for i, st in got.step_run(samples[start:end])]
        start = end
    return ref, got, a, b


def _assert_same(ref: Estimator, got: Estimator, a: list, b: list) -> None:
    assert len(a) == len(b) > 100
    assert [i for i, _ in a] == [i for i, _ in b]
    assert [repr(s) for _, s in a] == [repr(s) for _, s in b]
    assert ref.counters == got.counters
    assert ref.kf is not None and got.kf is not None
    assert ref.kf.P.tobytes() == got.kf.P.tobytes()
    assert repr(ref.gyro.status) == repr(got.gyro.status)
    assert list(ref._eps_sum_b) == list(got._eps_sum_b) and ref._eps_t0 == got._eps_t0
    assert ref.unmodelled_gyro_bias_b == got.unmodelled_gyro_bias_b
    # the recovery's yaw filters (flushed in the C loop on the block path): the same memory, byte for byte
    assert isinstance(ref.recovery, KernelAttitudeRecovery) and isinstance(got.recovery, KernelAttitudeRecovery)
    ffi = MOD[0]  # type: ignore[index]
    assert bytes(ffi.buffer(ref.recovery._g)) == bytes(ffi.buffer(got.recovery._g))
    assert ref.recovery.gsf._steps == got.recovery.gsf._steps > 10


def _cuts(n: int, seed: int) -> list[int]:
    rng = random.Random(seed)
    return sorted(rng.sample(range(1, n), 40))


@pytest.mark.parametrize("scenario", ["car-figure8", "drone-race"])
def test_step_run_gives_steps_states(scenario: str) -> None:
    samples = _with_faults(_samples(scenario))
    cfg = _config(unmodelled_gyro_bias_window_s=0.2)  # many window ends: the C loop stops at each
    ref, got, a, b = _both(cfg, samples, _cuts(len(samples), 1))
    _assert_same(ref, got, a, b)
    assert got._block is not None and got._block.epochs > 0.8 * got.counters["epochs"]
    assert ref.counters["refused.time_jump"] >= 1 and ref.counters["refused.not_finite"] >= 1
    assert ref.counters["gyro_bias_unmodelled"] >= 0 and ref.unmodelled_gyro_bias_b is not None


def test_step_run_with_shuffled_and_clipped_epochs() -> None:
    """Samples swapped across epochs, a sample dropped, an epoch's samples in another order, clipped inputs: the
    per-sample path's refusals, held inputs and flags."""
    samples = _samples("car-figure8", 2.0)
    rng = random.Random(5)
    for _ in range(30):
        k = rng.randrange(1000, len(samples) - 2)
        samples[k], samples[k + 1] = samples[k + 1], samples[k]
    for _ in range(10):
        del samples[rng.randrange(1000, len(samples))]
    base = _config()
    cfg = dataclasses.replace(base, limits=dataclasses.replace(base.limits, accel_range_mps2=9.77))
    ref, got, a, b = _both(cfg, samples, _cuts(len(samples), 2))
    _assert_same(ref, got, a, b)
    assert ref.counters.get("clipped_epochs", 0) > 0 and ref.counters["held_inputs"] > 0
    assert got._block is not None and got._block.epochs > 0


def test_step_run_whole_list_at_100_hz() -> None:
    samples = _with_faults(_samples("drone-race", 3.0, rate_hz=100.0))
    ref, got, a, b = _both(_config(100.0), samples, [])
    _assert_same(ref, got, a, b)
    assert got._block is not None and got._block.calls > 0


def test_step_run_with_the_full_covariance_published() -> None:
    """``covariance.publish_full``: each state carries its epoch's covariance, which only the per-epoch path has."""
    base = _config()
    cfg = dataclasses.replace(base, covariance=dataclasses.replace(base.covariance, publish_full=True))
    samples = _samples("car-figure8", 1.5)
    ref, got, a, b = _both(cfg, samples, _cuts(len(samples), 3))
    _assert_same(ref, got, a, b)
    assert all(s.covariance is not None for _, s in b)
