"""Which estimator path runs: the setting, the environment variable, and the fallback when the compiled module
cannot be imported."""

from __future__ import annotations

import re
import sys

import pytest

from alphanav.estimator import kernel
from alphanav.estimator.kernel import ENV_VAR, load

MODULE = "alphanav.estimator.kernel._ckernel"


@pytest.fixture
def fresh(monkeypatch: pytest.MonkeyPatch):
    """A clean import cache and no environment override, restored afterwards."""
    monkeypatch.delenv(ENV_VAR, raising=False)
    kernel._import.cache_clear()
    yield monkeypatch
    kernel._import.cache_clear()


def test_numpy_setting_and_environment_force_the_reference(fresh: pytest.MonkeyPatch) -> None:
    mod, status = load("numpy")
    assert mod is None and status.backend == "numpy" and "estimator.kernel = numpy" in status.reason
    fresh.setenv(ENV_VAR, "numpy")
    mod, status = load("auto")
    assert mod is None and status.reason == f"{ENV_VAR} = numpy"


def test_bad_values_are_refused_by_name(fresh: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match=re.escape("estimator.kernel = 'fast'")):
        load("fast")
    fresh.setenv(ENV_VAR, "gpu")
    with pytest.raises(ValueError, match=f"{ENV_VAR}='gpu'"):
        load("auto")


def test_a_module_that_cannot_be_imported_falls_back_with_the_reason(fresh: pytest.MonkeyPatch) -> None:
    fresh.setitem(sys.modules, MODULE, None)  # what the import system does for a module it must not import
    mod, status = load("auto")
    assert mod is None and status.backend == "numpy"
    assert status.reason.startswith("compiled kernel not available") and "_ckernel" in status.reason
    with pytest.raises(RuntimeError, match=re.escape("estimator.kernel = c, but compiled kernel not available")):
        load("c")


def test_a_module_built_from_older_sources_falls_back_with_the_reason(fresh: pytest.MonkeyPatch) -> None:
    """A checkout updated without a rebuild: a module without the yaw filters' functions is not used."""
    import types

    real = kernel._import()[0]
    assert real is not None
    ffi, lib = real
    kernel._import.cache_clear()
    old_lib = types.SimpleNamespace(an_epoch=lib.an_epoch)  # the first kernel's functions, not the yaw filters'
    fresh.setitem(sys.modules, MODULE, types.SimpleNamespace(ffi=ffi, lib=old_lib))
    mod, status = load("auto")
    assert mod is None and status.backend == "numpy"
    assert status.reason.startswith("compiled kernel out of date (no an_gsf_flush") and "kernel.build" in status.reason


def test_the_built_kernel_loads_here(fresh: pytest.MonkeyPatch) -> None:
    """The development install builds the kernel (setup.py, or python -m alphanav.estimator.kernel.build); with
    ALPHANAV_KERNEL cleared, so that a run under ALPHANAV_KERNEL=numpy checks the build too."""
    mod, status = load("c")
    assert mod is not None and status.backend == "c" and status.text() == "c"


def test_an_estimator_without_the_kernel_runs_the_reference_and_says_why(fresh: pytest.MonkeyPatch) -> None:
    from alphanav.estimator.config import EstimatorConfig
    from alphanav.estimator.navigator import Estimator, InitialState
    from alphanav.estimator.samples import AngularAcceleration, AngularRate, SpecificForce

    fresh.setitem(sys.modules, MODULE, None)
    est = Estimator(EstimatorConfig(), initial=InitialState(time=0.0, lat=0.6, lon=0.2, height=100.0))
    assert est.kernel_status.backend == "numpy" and "not available" in est.kernel_status.text()
    assert est._kernel is None
    states = []
    for i in range(1, 4):
        t = i * 1e-3
        for s in (
            AngularAcceleration(t, (0.0, 0.0, 0.0)),
            SpecificForce(t, (0.0, 0.0, -9.8)),
            AngularRate(t, (0.0,) * 3),
        ):
            if (st := est.step(s)) is not None:
                states.append(st)
    assert [s.seq for s in states] == [0, 1, 2]
    with pytest.raises(RuntimeError, match="compiled kernel not available"):
        Estimator(EstimatorConfig(kernel="c"))


def test_the_21_state_model_runs_the_reference_and_says_why(fresh: pytest.MonkeyPatch) -> None:
    """The kernel implements the 18-state model only: gyro_bias_states falls back to numpy under auto (the
    reason in kernel_status) and is refused under c, by the setting or the environment."""
    from alphanav.estimator.config import EstimatorConfig
    from alphanav.estimator.navigator import Estimator, InitialState

    start = InitialState(time=0.0, lat=0.6, lon=0.2, height=100.0)
    est = Estimator(EstimatorConfig(gyro_bias_states=True), initial=start)
    assert est._kernel is None and est.kernel_status.backend == "numpy"
    assert "gyro_bias_states" in est.kernel_status.reason and "18-state" in est.kernel_status.reason
    assert Estimator(EstimatorConfig(), initial=start).kernel_status.backend == "c"  # 18 states: the kernel
    with pytest.raises(RuntimeError, match=re.escape("estimator.kernel = c, but estimator.gyro_bias_states")):
        Estimator(EstimatorConfig(gyro_bias_states=True, kernel="c"))
    fresh.setenv(ENV_VAR, "c")
    with pytest.raises(RuntimeError, match=re.escape("ALPHANAV_KERNEL = c, but estimator.gyro_bias_states")):
        Estimator(EstimatorConfig(gyro_bias_states=True))
