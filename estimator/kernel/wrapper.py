"""The kernel's state in preallocated memory, with numpy views for the Python code that shares it.

:class:`KernelState` owns one C ``an_state`` (kernel.h): the nominal solution, the biases, the previous inputs, the
covariance and the schedules of the covariance and the gyro update. ``P`` and ``nom`` are numpy views of that
memory, so the rare paths that stay in numpy (GPS updates, time jumps, resets, covariance repair) work on the same
numbers the kernel integrates.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import earth
from ..mechanization import Nominal
from ..state import Mode

Array = NDArray[np.float64]

MODE_NUMBER = {Mode.TINS: 0, Mode.AINS: 1, Mode.AAINS: 2}

# status bits of kernel.h (AN_PROPAGATED = 1 is not read here)
REPAIR = 2
NOT_FINITE = 4
GYRO_FUSED = 8
GYRO_ACCEPTED = 16
GYRO_S = 32
RELEARN = 64  # with the count of the call's relearns in an_state.relearns
GYRO_RESET = 128
RECOVERY_DUE = 256

#: Layout of the 46 doubles from ``nom`` on (kernel.h): nominal (16), b_a, b_alpha, b_g, alpha_out, std (18).
OUT_LEN = 46


class KernelState:
    """One estimator's kernel state.

    Parameters
    ----------
    ffi, lib : the compiled module's (from :func:`alphanav.estimator.kernel.load`)
    mode : Mode
    q_c, max_var : ndarray (18,)
        Continuous process noise diagonal and variance bounds.
    """

    def __init__(self, ffi: Any, lib: Any, mode: Mode, q_c: Array, max_var: Array) -> None:
        self.ffi, self.lib = ffi, lib
        st = ffi.new("an_state *")
        self.st = st
        st.A, st.E2, st.OMEGA_IE, st.GAMMA_E = earth.A, earth.E2, earth.OMEGA_IE, earth.GAMMA_E
        st.K_SOMIGLIANA, st.F, st.M = earth._K_SOMIGLIANA, earth.F, earth._M
        # the reference evaluates 2.0 / A and 3.0 / A**2 (a pow) inside its expressions: the same values here
        st.TWO_OVER_A, st.THREE_OVER_A2 = 2.0 / earth.A, 3.0 / earth.A**2
        st.mode = MODE_NUMBER[mode]
        self.mode = mode
        st.q_c = list(map(float, q_c))
        st.max_var = list(map(float, max_var))
        st.propagation_decimation = 1
        st.gyro_update_decimation = 1
        self.P: Array = np.frombuffer(ffi.buffer(st.P), dtype=np.float64).reshape(18, 18)
        self.nom: Array = np.frombuffer(ffi.buffer(st.nom), dtype=np.float64)
        # the 46 doubles of OUT_LEN as one numpy view: its tolist() is a third faster than ffi.unpack
        self._out = np.frombuffer(ffi.buffer(ffi.cast("char *", st.nom), OUT_LEN * 8), dtype=np.float64)

    def out(self) -> list[float]:
        """Nominal (16), b_a, b_alpha, b_g, alpha_out (3 each), std (18), as Python floats."""
        return self._out.tolist()

    # ------------------------------------------------------------------ moving the solution in and out
    def set_nominal(self, n: Nominal) -> None:
        self.st.nom = [n.lat, n.lon, n.h, n.lat_c, n.lon_c, n.h_c, *n.v_eb_n, *n.q_nb, *n.omega_ib_b]

    def nominal(self) -> Nominal:
        x = self.ffi.unpack(self.st.nom, 16)
        return Nominal(
            x[0], x[1], x[2], (x[6], x[7], x[8]), (x[9], x[10], x[11], x[12]), (x[13], x[14], x[15]), x[3], x[4], x[5]
        )

    @staticmethod
    def _vec(c: Any) -> tuple[float, float, float]:
        return (c[0], c[1], c[2])

    def biases(self) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
        st = self.st
        return self._vec(st.b_a), self._vec(st.b_alpha), self._vec(st.b_g)

    def set_biases(self, b_a: tuple[float, ...], b_alpha: tuple[float, ...], b_g: tuple[float, ...]) -> None:
        st = self.st
        st.b_a, st.b_alpha, st.b_g = list(b_a), list(b_alpha), list(b_g)

    def set_P(self, P: Array) -> None:
        self.P[...] = P

    # ------------------------------------------------------------------ the kernel's calls
    def epoch(self, t: float, f_raw: tuple[float, ...], drive_raw: tuple[float, ...], gyro_raw: Any, held: bool) -> int:
        return self.lib.an_epoch(self.st, t, f_raw, drive_raw, self.ffi.NULL if gyro_raw is None else gyro_raw, held)
