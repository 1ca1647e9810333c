"""An array of N >= 6 single-axis accelerometers: the gyro-free INS's sensor (paper eq. 2-6).

Accelerometer ``k`` sits at ``rho_k_b`` (m, from the reference point, body frame) with the unit sensitivity axis
``e_k_b`` and measures (eq. 2, the rigid-body acceleration of its point)::

    f_k = e_k . (f_ib_b + alpha_ib_b x rho_k + omega x (omega x rho_k))

so that with ``Y = (f_1 .. f_N)`` (eq. 3)::

    Y = H [alpha_ib_b; f_ib_b] + M(omega),  H_k = [(rho_k x e_k)^T, e_k^T],  M_k = e_k . (omega x (omega x rho_k))

(``e . (alpha x rho) = alpha . (rho x e)``). Eq. 4-6 solve it by least squares with the pseudo-inverse
``H^+ = (H^T H)^-1 H^T``, computed once, its first three rows ``H_alpha^+`` and last three ``H_f^+``.

Geometry checks (at load): H must have rank 6 and a condition number (largest over smallest singular value, both
in SI with positions in m) at most :data:`MAX_CONDITION`; otherwise the array is refused with the number and the
bound. The noise amplification of a geometry is ``sqrt(diag((H^T H)^-1))``: with independent accelerometers of
equal white noise ``sigma`` (m/s^2) the derived angular acceleration has ``sigma * amp_alpha`` (rad/s^2, amp in
1/m) and the derived specific force ``sigma * amp_f`` per axis.

Errors of the derived inputs. A bias vector ``b`` of the accelerometers (m/s^2, N values) becomes the biases
``H_alpha^+ b`` and ``H_f^+ b`` of the derived angular acceleration and specific force; these are the 18-state
layout's ``b_alpha`` and ``b_a`` (the filter estimates the derived biases, not the N per-sensor ones: 6 of the N
bias combinations are all that reach the navigation solution, the other N - 6 are in the null space of
``H^+`` and never matter). The derived noise and bias covariances are ``sigma^2 (H^T H)^-1``; the filter takes
their diagonals (exact for the symmetric geometries shipped, whose ``(H^T H)^-1`` is diagonal; for others
:attr:`AccelArray.max_correlation` states what is dropped). An error ``domega`` of the rate estimate enters
through ``M``: ``d[alpha; f] = -H^+ D domega`` with ``D = dM/domega`` (:meth:`AccelArray.centripetal_jacobian`),
which the GFINS error model adds to ``F``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .domain import check_domains, within
from .samples import Vector3

Array = NDArray[np.float64]

#: The largest condition number of H accepted (with positions in m). The paper's 12-accelerometer array with
#: 0.1 m arms has about 23, a 6-accelerometer cube of 0.05 m half side about 40; 1e4 is where a millimetre of
#: position error or a 1e-4 misalignment changes the derived angular acceleration by its own size.
MAX_CONDITION = 1.0e4


class ArrayGeometryError(ValueError):
    """An accelerometer array that cannot give angular acceleration and specific force (rank, conditioning)."""


@dataclass(frozen=True, slots=True)
class ArrayConfig:
    """The accelerometer array, from configuration.

    Attributes
    ----------
    positions_b_m : tuple of (x, y, z)
        ``rho_k_b`` of each accelerometer, m, body frame, from the reference point (the IMU point navigated).
    axes_b : tuple of (x, y, z)
        ``e_k_b`` of each accelerometer, body frame; normalized at load (a norm off 1 by more than 1e-3, or
        zero, is refused: it is a typing error, not a direction).
    name : str
        A label for reports ("paper-12", "cube-6", "user").
    """

    positions_b_m: tuple[Vector3, ...] = field(metadata={"domain": within(-100.0, 100.0, "m")})
    axes_b: tuple[Vector3, ...] = field(metadata={"domain": within(-1.001, 1.001, note="unit vectors")})
    name: str = "user"

    def __post_init__(self) -> None:
        check_domains(self)
        n, m = len(self.positions_b_m), len(self.axes_b)
        if n != m:
            raise ArrayGeometryError(f"accelerometer array: {n} positions but {m} sensitivity axes")
        if n < 6:
            raise ArrayGeometryError(f"accelerometer array: {n} accelerometers, a gyro-free INS needs at least 6")
        for k, (p, e) in enumerate(zip(self.positions_b_m, self.axes_b, strict=True)):
            if len(p) != 3 or len(e) != 3 or not all(math.isfinite(x) for x in (*p, *e)):
                raise ArrayGeometryError(
                    f"accelerometer array: accelerometer {k}: position and axis need 3 finite values"
                )
            norm = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            if abs(norm - 1.0) > 1e-3:
                raise ArrayGeometryError(f"accelerometer array: accelerometer {k}: axis {e} has norm {norm:.6g}, not 1")

    @classmethod
    def from_triads(cls, triad_positions_b_m: list[Vector3], name: str = "user") -> ArrayConfig:
        """Triads aligned with the body axes at the given positions, each counted as three accelerometers."""
        pos: list[Vector3] = []
        axes: list[Vector3] = []
        for p in triad_positions_b_m:
            for e in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
                pos.append(tuple(float(x) for x in p))  # type: ignore[arg-type]
                axes.append(e)
        return cls(tuple(pos), tuple(axes), name)


def paper_12(arm_m: float = 1.0) -> ArrayConfig:
    """The paper's 12-accelerometer configuration (section 5.2): four body-aligned triads, one at the centre and
    three at ``arm_m`` on the body x, y and z axes (equal distance, same orientation)."""
    return ArrayConfig.from_triads(
        [(0.0, 0.0, 0.0), (arm_m, 0.0, 0.0), (0.0, arm_m, 0.0), (0.0, 0.0, arm_m)], name=f"paper-12 ({arm_m:g} m)"
    )


def cube_6(half_side_m: float = 0.05) -> ArrayConfig:
    """Six accelerometers at the centres of the faces of a cube (Chen, Lee and DeBra's 1994 configuration): on each
    face centre, the axis along a face diagonal, so that each pair of opposite faces senses a rotation about one
    body axis and the six together the specific force."""
    s = half_side_m
    r2 = 1.0 / math.sqrt(2.0)
    pos: list[Vector3] = [(s, 0, 0), (-s, 0, 0), (0, s, 0), (0, -s, 0), (0, 0, s), (0, 0, -s)]
    axes: list[Vector3] = [
        (0.0, r2, r2),
        (0.0, r2, -r2),
        (r2, 0.0, r2),
        (-r2, 0.0, r2),
        (r2, r2, 0.0),
        (r2, -r2, 0.0),
    ]
    return ArrayConfig(tuple((float(a), float(b), float(c)) for a, b, c in pos), tuple(axes), name=f"cube-6 ({s:g} m)")


class AccelArray:
    """The array's configuration matrix, its pseudo-inverse and the eq. 4-6 solve.

    Parameters
    ----------
    config : ArrayConfig
    max_condition : float
        Refuse geometries whose H has a larger condition number (:data:`MAX_CONDITION`).

    Raises
    ------
    ArrayGeometryError
        Rank below 6 or a condition number above ``max_condition`` (the message states both numbers).
    """

    def __init__(self, config: ArrayConfig, max_condition: float = MAX_CONDITION) -> None:
        self.config = config
        rho = np.array(config.positions_b_m, dtype=float)
        e = np.array(config.axes_b, dtype=float)
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        self.rho: Array = rho  # (N, 3)
        self.e: Array = e  # (N, 3)
        self.n = rho.shape[0]
        #: H of eq. 3, shape (N, 6): columns alpha (rad/s^2) then f (m/s^2).
        self.H: Array = np.hstack([np.cross(rho, e), e])
        sv = np.linalg.svd(self.H, compute_uv=False)
        rank = int(np.sum(sv > sv[0] * 1e-12)) if sv[0] > 0.0 else 0
        self.condition = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf
        if rank < 6:
            raise ArrayGeometryError(
                f"accelerometer array {config.name!r}: H has rank {rank} < 6 (condition number {self.condition:.3g},"
                f" bound {max_condition:.3g}): its {self.n} accelerometers cannot separate angular acceleration"
                " from specific force"
            )
        if self.condition > max_condition:
            raise ArrayGeometryError(
                f"accelerometer array {config.name!r}: H is badly conditioned: condition number"
                f" {self.condition:.4g} > bound {max_condition:.4g}"
            )
        HtH = self.H.T @ self.H
        #: (H^T H)^-1, shape (6, 6): the derived inputs' covariance per unit accelerometer variance.
        self.HtH_inv: Array = np.asarray(np.linalg.solve(HtH, np.eye(6)), dtype=np.float64)
        #: H^+ of eq. 4-5, shape (6, N), through a solve (never an explicit inverse of H^T H applied to data).
        self.H_pinv: Array = np.asarray(np.linalg.solve(HtH, self.H.T), dtype=np.float64)
        self.H_pinv_alpha: Array = self.H_pinv[:3]
        self.H_pinv_f: Array = self.H_pinv[3:]
        d = np.sqrt(np.diagonal(self.HtH_inv))
        #: Noise amplification per axis: derived alpha noise / accelerometer noise (1/m), and f noise (1).
        self.amp_alpha: Array = d[:3]
        self.amp_f: Array = d[3:]
        corr = self.HtH_inv / np.outer(d, d)
        #: The largest correlation between two derived axes, dropped by the filter's diagonal noise model.
        self.max_correlation = float(np.max(np.abs(corr - np.eye(6))))
        # M is a quadratic form of the rate: M_k(w) = w^T A_k w with A_k = sym(e_k rho_k^T) - (e_k . rho_k) I, so
        # M(w_est - dw) = M(w_est) - D(w_est) dw + M(dw) exactly; the derived inputs' error from the last term is
        # dw^T Abar_i dw with Abar_i = sum_k H^+_ik A_k (one 3x3 form per derived axis, built once)
        er = np.einsum("ij,ij->i", e, rho)
        A = 0.5 * (e[:, :, None] * rho[:, None, :] + rho[:, :, None] * e[:, None, :]) - er[:, None, None] * np.eye(3)
        #: The quadratic forms of the derived inputs' centripetal error (6, 3, 3): alpha x, y, z, then f x, y, z.
        self.quadratic_forms: Array = np.asarray(np.einsum("ik,kab->iab", self.H_pinv, A), dtype=np.float64)
        self._rows = [tuple(r) for r in self.H_pinv.tolist()]
        self._rho_t = [tuple(r) for r in rho.tolist()]
        self._e_t = [tuple(r) for r in e.tolist()]

    def describe(self) -> str:
        """One line: N, condition number, noise amplification (what the configuration loader reports)."""
        a, f = self.amp_alpha, self.amp_f
        return (
            f"{self.config.name}: {self.n} accelerometers, cond(H) {self.condition:.3g} (bound {MAX_CONDITION:g}),"
            f" noise amplification alpha {a[0]:.3g}/{a[1]:.3g}/{a[2]:.3g} 1/m, f {f[0]:.3g}/{f[1]:.3g}/{f[2]:.3g},"
            f" largest dropped correlation {self.max_correlation:.2g}"
        )

    def centripetal(self, omega_b: Vector3) -> list[float]:
        """``M(omega)`` of eq. 3 (N values, m/s^2): ``e_k . (omega x (omega x rho_k))``."""
        wx, wy, wz = omega_b
        w2 = wx * wx + wy * wy + wz * wz
        out = []
        for (rx, ry, rz), (ex, ey, ez) in zip(self._rho_t, self._e_t, strict=True):
            wr = wx * rx + wy * ry + wz * rz
            we = wx * ex + wy * ey + wz * ez
            out.append(we * wr - w2 * (ex * rx + ey * ry + ez * rz))
        return out

    def solve(self, y: tuple[float, ...] | list[float], omega_b: Vector3) -> tuple[Vector3, Vector3]:
        """Eq. 4-6: ``(alpha_ib_b, f_ib_b)`` from the measurements ``y`` (N values, m/s^2) and the rate ``omega_b``
        (rad/s) of the centripetal term."""
        m = self.centripetal(omega_b)
        r = [yk - mk for yk, mk in zip(y, m, strict=True)]
        v = [sum(h * x for h, x in zip(row, r, strict=True)) for row in self._rows]
        return (v[0], v[1], v[2]), (v[3], v[4], v[5])

    def measure(self, alpha_b: Array, f_b: Array, omega_b: Array) -> Array:
        """Eq. 2 for many epochs: ``Y`` (K, N) from ``alpha``, ``f``, ``omega`` of shape (K, 3) (the simulator's
        ideal array, written from eq. 2 directly rather than through H, so that the two check each other)."""
        rho, e = self.rho, self.e
        out = np.empty((alpha_b.shape[0], self.n))
        for k in range(self.n):
            wr = np.cross(omega_b, np.cross(omega_b, rho[k]))
            ar = np.cross(alpha_b, rho[k])
            out[:, k] = (f_b + wr + ar) @ e[k]
        return out

    def centripetal_error_cov(self, P_omega: Array) -> Array:
        """The covariance (6, 6) of the derived inputs' error ``H^+ M(domega)`` that a rate error ``domega ~ N(0,
        P_omega)`` (rad/s, body, 3x3) leaves beyond the linear term ``-H^+ D domega``: ``2 tr(Abar_i P Abar_j P)``
        (Gaussian moments of quadratic forms; the mean is ``tr(Abar_i P)``), alpha (rad/s^2) then f (m/s^2)."""
        G = self.quadratic_forms @ np.asarray(P_omega, dtype=float)  # (6, 3, 3): Abar_i P
        return np.asarray(2.0 * np.einsum("iab,jba->ij", G, G), dtype=np.float64)

    def centripetal_jacobian(self, omega_b: Vector3) -> Array:
        """``D = dM/domega`` (N, 3) at ``omega_b``: row k is ``e_k (omega . rho_k) + rho_k (omega . e_k) - 2 (e_k .
        rho_k) omega``."""
        w = np.asarray(omega_b, dtype=float)
        wr = self.rho @ w
        we = self.e @ w
        er = np.einsum("ij,ij->i", self.e, self.rho)
        return self.e * wr[:, None] + self.rho * we[:, None] - 2.0 * er[:, None] * w[None, :]

    def coupling(self, omega_b: Vector3) -> tuple[Array, Array]:
        """``(H_alpha^+ D, H_f^+ D)`` (3x3 each) at ``omega_b``: how a rate error moves the derived inputs."""
        D = self.centripetal_jacobian(omega_b)
        return self.H_pinv_alpha @ D, self.H_pinv_f @ D
