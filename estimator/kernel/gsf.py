"""The recovery's yaw filters on the compiled kernel: :class:`~alphanav.estimator.yaw_gsf.YawGsf` in C (yaw_gsf.c).

:class:`KernelYawGsf` has YawGsf's interface (``predict``, ``fuse_velocity``, ``attitude``, ``reset``, ``yaw``,
``yaw_std``, ``converged``, ``resets``, and numpy views ``X``, ``P``, ``weights``, ``C_nb``) over one C ``an_gsf``;
yaw_gsf.py stays the reference (tests/estimator/test_kernel_yaw_gsf.py runs both side by side).
:class:`KernelAttitudeRecovery` is :class:`~alphanav.estimator.recovery.AttitudeRecovery` with that bank, fed from
the kernel's own input sums (``an_state.rec_sw``, ``rec_sf``, ``rec_sdt``): the kernel flags ``AN_RECOVERY_DUE``
when they span the filter period and :meth:`KernelAttitudeRecovery.flush` runs the bank's step in C (``an_gsf_flush``);
the policy (``velocity_result``, the reset) is the reference's, unchanged.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..config import RecoveryConfig
from ..recovery import AttitudeRecovery
from ..samples import GpsFix
from ..yaw_gsf import YawGsfConfig, _renormalize, _rotate_yaw

Array = NDArray[np.float64]

MAX_MODELS = 16  # yaw_gsf.h: AN_GSF_MAX_MODELS
RENORM = 1  # AN_GSF_RENORM
RESET = 2  # AN_GSF_RESET
FUSE_PENDING = 4  # AN_GSF_FUSE_PENDING


class KernelYawGsf:
    """YawGsf in C. Parameters: ``ffi``, ``lib`` (the compiled module), ``config`` (:class:`YawGsfConfig`)."""

    def __init__(self, ffi: Any, lib: Any, config: YawGsfConfig | None = None) -> None:
        self.config = cfg = config or YawGsfConfig()
        n = self._n = cfg.n_models
        if n > MAX_MODELS:
            raise ValueError(f"YawGsfConfig.n_models = {n}: the compiled yaw filters hold at most {MAX_MODELS}")
        self._ffi, self._lib = ffi, lib
        g = self.g = ffi.new("an_gsf *")
        g.n = n
        g.tilt_gain, g.gyro_bias_gain = cfg.tilt_gain, cfg.gyro_bias_gain
        g.bias_learn_below_rps, g.gyro_bias_limit_rps = cfg.bias_learn_below_rps, cfg.gyro_bias_limit_rps
        g.accel_noise_mps2, g.gyro_noise_rps = cfg.accel_noise_mps2, cfg.gyro_noise_rps
        g.forward_motion = cfg.forward_motion
        g.accel_filter_s, g.min_vel_std_mps = cfg.accel_filter_s, cfg.min_vel_std_mps
        g.innovation_clip_sigma = cfg.innovation_clip_sigma
        g.weights = [1.0 / n] * n
        g.yaw_var = math.inf
        #: Times the bank collapsed (every weight at its floor) and started again.
        self.resets = 0

        def view(field: str, shape: tuple[int, ...]) -> Array:
            size = int(np.prod(shape))
            return np.frombuffer(ffi.buffer(getattr(g, field)), dtype=np.float64)[:size].reshape(shape)

        # numpy views of the C memory (what YawGsf names the same)
        self._C0 = view("C0", (3, 3))
        self._C0[...] = np.eye(3)
        self._psi = view("psi", (n,))
        self.gyro_bias_b = view("gyro_bias_b", (3,))
        self.X = view("X", (n, 3))
        self.P = view("P", (n, 3, 3))
        self.weights = view("weights", (n,))
        self._q = ffi.new("double[4]")

    # ------------------------------------------------------------------ state
    @property
    def yaw(self) -> float:
        return float(self.g.yaw)

    @property
    def yaw_var(self) -> float:
        return float(self.g.yaw_var)

    @property
    def _steps(self) -> int:
        return int(self.g.steps)

    @property
    def C_nb(self) -> Array:
        """Each model's AHRS attitude, shape (n, 3, 3)."""
        return _rotate_yaw(np.broadcast_to(self._C0, (self._n, 3, 3)), self._psi)

    @property
    def yaw_std(self) -> float:
        return math.sqrt(self.g.yaw_var)

    @property
    def converged(self) -> bool:
        g = self.g
        return bool(g.vel_started) and g.yaw_var < self.config.converged_std_rad**2

    def attitude(self) -> tuple[float, float, float, float]:
        """``q_nb`` of the AHRS with its yaw replaced by the composite yaw."""
        q = self._q
        self._lib.an_gsf_attitude(self.g, q)
        return (q[0], q[1], q[2], q[3])

    def reset(self) -> None:
        g = self.g
        g.vel_started = False
        g.yaw_var = math.inf

    # ------------------------------------------------------------------ the steps
    def finish(self, status: int) -> None:
        """After a step in C that returned ``status``: the renormalization it left to numpy, the reset count."""
        if status & RENORM:
            # YawGsf's SVD on the same numbers (a fresh array, as the reference's), then the rest of the step
            self._C0[...] = _renormalize(self._C0.copy()[None])[0]
            self._lib.an_gsf_predict_ekf(self.g)
        if status & RESET:
            self.resets += 1

    def predict(
        self, omega_ib_b: Array | tuple[float, float, float], f_ib_b: Array | tuple[float, float, float], dt: float
    ) -> None:
        """YawGsf.predict."""
        w = [float(x) for x in omega_ib_b]
        f = [float(x) for x in f_ib_b]
        self.finish(self._lib.an_gsf_predict(self.g, w, f, dt))

    def fuse_velocity(
        self, time: float, v_eb_n: tuple[float, float, float], vel_std: float, delay_s: float = 0.0
    ) -> None:
        """YawGsf.fuse_velocity."""
        status = self._lib.an_gsf_fuse(self.g, time, v_eb_n, vel_std, delay_s)
        if status:
            self.finish(status)


class KernelAttitudeRecovery(AttitudeRecovery):
    """:class:`AttitudeRecovery` with the bank in C, fed from the kernel's sums (``st``: the kernel's ``an_state``).

    The kernel sums every epoch's inputs (the reference's :meth:`AttitudeRecovery.imu`) in ``st``; this object's
    :meth:`flush` is the reference's ``_flush`` on those sums, called when the kernel says they span the period and
    before every GPS velocity (``gps_velocity``, inherited)."""

    def __init__(self, config: RecoveryConfig, ffi: Any, lib: Any, st: Any) -> None:
        super().__init__(config)
        self._kgsf = KernelYawGsf(ffi, lib)
        self.gsf = self._kgsf  # type: ignore[assignment]  # YawGsf's interface
        self._g, self._st = self._kgsf.g, st
        self._lib_flush, self._lib_fuse, self._lib_gps = lib.an_gsf_flush, lib.an_gsf_fuse, lib.an_gsf_gps

    def gps_velocity(self, fix: GpsFix, delay_s: float) -> None:
        """:meth:`AttitudeRecovery.gps_velocity`: the kernel's sums into the bank, then the fix's velocity."""
        v, std = fix.v_eb_n, fix.vel_std
        if v is None or std is None:
            return
        status = self._lib_gps(self._g, self._st, fix.time, v, std, delay_s)  # the flush and the fusion
        if status:
            gsf = self._kgsf
            gsf.finish(status)
            if status & FUSE_PENDING:  # the flush's renormalization ran in numpy (finish): now the fusion
                gsf.finish(self._lib_fuse(self._g, fix.time, v, std, delay_s))

    def imu(self, omega_ib_b: Any, f_ib_b: Any, dt: float) -> None:
        raise RuntimeError("the kernel sums the recovery's inputs itself (an_state.rec_sw): nothing to feed here")

    def flush(self) -> None:
        """The kernel's sums into the bank (when their span is positive), zeroed in the kernel."""
        status = self._lib_flush(self._g, self._st)
        if status:
            self._kgsf.finish(status)

    def _flush(self) -> None:
        self.flush()
