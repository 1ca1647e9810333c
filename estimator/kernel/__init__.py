"""The compiled per-epoch estimator kernel (C through cffi) and its fallback to the numpy reference.

:class:`~alphanav.estimator.navigator.Estimator` runs the hot path of every IMU epoch (mechanization, covariance
propagation, gyro update, correction, sigmas) in one C call when the kernel is available, and in the numpy/Python
reference otherwise; both give the same states to within rounding (``tests/estimator/test_kernel*.py``).

Which path runs (:func:`load`): ``EstimatorConfig.kernel`` (``"auto"``, ``"numpy"`` or ``"c"``), overridden by the
environment variable ``ALPHANAV_KERNEL`` (same values). ``"auto"`` takes the kernel when its compiled module loads
and the numpy path otherwise, with the reason in :class:`KernelStatus` (the daemon logs it and shows it in its
status); ``"c"`` raises when the kernel cannot be loaded; ``"numpy"`` always runs the reference. A configuration
the kernel does not implement (:func:`unsupported`: the 21-state AAINS of ``gyro_bias_states``) runs the reference
under ``"auto"``, with that reason, and is refused under ``"c"``.

Why C and not numba (measured for issue 18): the same kernel compiled by numba is 30 % faster per call, but numba
and llvmlite install ~210 MB, JIT-compile that kernel in 6-7 s of CPU at every cold start (several times that on a
small ARM board) or need a writable cache tied to the CPU, have no armv7 wheels and cap numpy. The C kernel is
~40 kB of source built once at install time in about 2 s, needs only cffi's 0.2 MB runtime (wheels for x86_64 and
aarch64), starts in milliseconds, and with ``-ffp-contract=off`` gives the same bits run to run and machine to
machine (same libm).
"""

from __future__ import annotations

import functools
import importlib
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..config import EstimatorConfig

ENV_VAR = "ALPHANAV_KERNEL"
#: Functions a usable module has beyond the first kernel's (the recovery's yaw filters, kernel/yaw_gsf.c; the
#: GPS updates in one call each, with the watched correction).
REQUIRED = (
    "an_epoch", "an_gsf_flush", "an_gsf_fuse", "an_gsf_gps", "an_gsf_predict_ekf", "an_gsf_attitude",
    "an_correct_watched", "an_fuse_gps_position", "an_fuse_gps_velocity",
)  # fmt: skip
SETTINGS = ("auto", "numpy", "c")


@dataclass(frozen=True, slots=True)
class KernelStatus:
    """Which estimator path runs: ``backend`` is ``"c"`` or ``"numpy"``; ``reason`` says why numpy ("" for c)."""

    backend: str
    reason: str = ""

    def text(self) -> str:
        return self.backend if not self.reason else f"{self.backend} ({self.reason})"


@functools.cache
def _import() -> tuple[tuple[Any, Any] | None, str]:
    """The compiled module's (ffi, lib), imported once, or None and the reason it cannot be."""
    try:
        mod = importlib.import_module(f"{__name__}._ckernel")
    except ImportError as exc:  # not built (no compiler at install time) or built for another Python
        return None, f"compiled kernel not available: {exc}"
    missing = [name for name in REQUIRED if not hasattr(mod.lib, name)]
    if missing:  # a module built from older sources (a checkout updated without a rebuild)
        return None, (
            f"compiled kernel out of date (no {', '.join(missing)}): "
            "rebuild it with python -m alphanav.estimator.kernel.build"
        )
    return (mod.ffi, mod.lib), ""


def unsupported(config: EstimatorConfig) -> str:
    """Why the kernel cannot run ``config`` ("" when it can): it implements the 18-state model of eq. 10 only."""
    if config.gyro_bias_states:
        return "estimator.gyro_bias_states = true: the kernel runs the 18-state model only"
    if config.accel_array is not None and config.mode.value in ("GFINS", "AAINS"):
        return "the accelerometer array runs on numpy"
    return ""


def load(setting: str = "auto", needs_numpy: str = "") -> tuple[tuple[Any, Any] | None, KernelStatus]:
    """The kernel's (ffi, lib) to run, or None for the numpy path, and the status saying which and why;
    ``needs_numpy`` is why the configuration needs the numpy path (:func:`unsupported`), "" when it does not."""
    env = os.environ.get(ENV_VAR, "").strip().lower()
    if env:
        if env not in SETTINGS:
            raise ValueError(f"{ENV_VAR}={env!r}: expected one of {', '.join(SETTINGS)}")
        setting, source = env, ENV_VAR
    else:
        source = "estimator.kernel"
        if setting not in SETTINGS:
            raise ValueError(f"estimator.kernel = {setting!r}: expected one of {', '.join(SETTINGS)}")
    if setting == "numpy":
        return None, KernelStatus("numpy", f"{source} = numpy")
    if needs_numpy:
        if setting == "c":
            raise RuntimeError(f"{source} = c, but {needs_numpy}")
        return None, KernelStatus("numpy", needs_numpy)
    mod, error = _import()
    if mod is None:
        if setting == "c":
            raise RuntimeError(f"{source} = c, but {error}")
        return None, KernelStatus("numpy", error)
    return mod, KernelStatus("c")
