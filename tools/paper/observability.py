"""Observability of AAINS with gyro updates at rest (section 5.3, eq. 17-19), from the estimator's own model.

``F`` is :meth:`estimator.navigator.Estimator.dynamics_matrix` of an AAINS estimator after one epoch at rest (the
matrix its covariance propagation uses), ``H`` is :data:`estimator.measurements.H_GYRO` (eq. 13, what its gyro
update uses). :func:`estimator.analysis.observability` builds eq. 17 and its numerical rank; the observable
subspace (the image of ``O^T``, the first block of eq. 18's ``T``) is compared with ``span(domega_b, b_alpha)``
of eq. 19 by its principal angles and by how much of each state it contains.

The 21-state model (AAINS with the gyro bias ``b_g``, :func:`gyro_bias_observability`): from the gyro alone the
rank is still 6 and only ``domega_b + b_g`` (and ``b_alpha``) is observable: the gyro cannot tell a rate error from
its own bias. GPS separates them (it sees the attitude that ``domega_b`` turns, which ``b_g`` does not): at rest
the rank is 18, the heading and two tilt/accelerometer-bias combinations staying unobservable, ``b_g``'s vertical
axis only through the Earth rate (a small singular value); over a manoeuvre all 21 states are observable.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import expm

from alphanav.estimator import analysis, earth, error_model
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.indices import BALPHA, BG, BLOCKS, BLOCKS_GYRO_BIAS, DOMEGA, DP, DV, N_STATES_GYRO_BIAS
from alphanav.estimator.measurements import H_GYRO, H_GYRO_BIAS
from alphanav.estimator.mechanization import Nominal
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.rotation import euler_to_quat
from alphanav.estimator.state import Mode
from alphanav.tools.sim import SensorErrors, Start

from .stationary import InitialErrors, initial_state, simulator


def _state_names() -> list[str]:
    names = []
    for block, sl in BLOCKS.items():
        names += [f"{block}[{i}]" for i in range(sl.stop - sl.start)]
    return names


def stationary_dynamics(*, start: Start | None = None, rate_hz: float = 1000.0) -> np.ndarray:
    """``F`` of an AAINS estimator after one epoch at rest at the simulator's start (level, heading north)."""
    sim = simulator(SensorErrors(), duration_s=1.0 / rate_hz, rate_hz=rate_hz, start=start)
    chunk = sim.next_chunk(sim.n_epochs)
    est = Estimator(
        EstimatorConfig(mode=Mode.AAINS, use_gps=False), initial=initial_state(chunk, Mode.AAINS, InitialErrors())
    )
    t0 = float(chunk.truth.time[0])
    stepped = 0
    for s in chunk.samples():
        if s.time > t0 and est.step(s) is not None:
            stepped += 1
    if stepped != 1:
        raise RuntimeError(f"expected one integrated epoch, got {stepped}")
    return est.dynamics_matrix()


def _plain_observability_matrix(F: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Eq. 17 as printed, without the block scaling of :func:`estimator.analysis.observability`."""
    blocks, M = [], np.array(H, dtype=float)
    for _ in range(F.shape[0]):
        blocks.append(M)
        M = M @ F
    return np.vstack(blocks)


def _closed(F: np.ndarray) -> bool:
    """True when ``(domega_b, b_alpha)`` is a closed subsystem of ``F``: ``d(domega_b)/dt`` depends on
    ``b_alpha`` only and ``b_alpha`` is constant. Then ``H F^k = 0`` from ``k = 2`` on and the observable
    subspace is exactly that span: the rank is 6 by structure, not by a tolerance."""
    others = np.ones(F.shape[0], dtype=bool)
    others[BALPHA] = False
    return bool(np.all(F[DOMEGA][:, others] == 0.0) and np.all(F[BALPHA] == 0.0))


def analyse(F: np.ndarray, H: np.ndarray = H_GYRO, rtol: float = 1e-9) -> dict[str, Any]:
    """Rank, singular values, observable subspace and its principal angles to ``span(domega_b, b_alpha)``."""
    obs = analysis.observability(F, H, rtol)
    s = obs.singular_values
    r = obs.rank
    expected = list(range(DOMEGA.start, DOMEGA.stop)) + list(range(BALPHA.start, BALPHA.stop))
    angles = obs.principal_angles_to(expected)
    # how much of each unit state lies in the observable subspace (1: observable, 0: not)
    share = np.sum(obs.observable_basis**2, axis=0)
    names = _state_names()
    return {
        "rank": r,
        "n_states": F.shape[0],
        "tolerance": obs.tolerance,
        "singular_values": s.tolist(),
        "deciding": {
            "last_kept": float(s[r - 1]),
            "first_dropped": float(s[r]) if r < s.size else None,
            # None when the first dropped value is exactly zero (an infinite gap)
            "gap": float(s[r - 1] / s[r]) if r < s.size and s[r] > 0 else None,
        },
        "rank_unscaled": int(np.linalg.matrix_rank(_plain_observability_matrix(F, H))),
        "closed_subsystem": _closed(F),
        "observable_share_per_state": {n: float(v) for n, v in zip(names, share.tolist(), strict=True)},
        "observable_states": [n for n, v in zip(names, share.tolist(), strict=True) if v > 0.5],
        "principal_angles_to_domega_balpha_rad": angles.tolist(),
        "max_principal_angle_rad": float(np.max(angles)),
    }


def check_observability() -> dict[str, Any]:
    """Eq. 17-19 for the stationary AAINS of the paper (level, heading north, the simulator's start)."""
    F = stationary_dynamics()
    out = analyse(F)
    out["paper_rank"] = 6
    out["paper_observable"] = "domega_b, b_alpha (eq. 19)"
    out["F_from"] = "Estimator.dynamics_matrix() of AAINS after one epoch at rest"
    out["H_from"] = "estimator.measurements.H_GYRO (eq. 13)"
    return out


# ---------------------------------------------------------------------------------------------- 21 states (b_g)
def _names_21() -> list[str]:
    return [f"{block}[{i}]" for block, sl in BLOCKS_GYRO_BIAS.items() for i in range(sl.stop - sl.start)]


def extend_with_gyro_bias(F: np.ndarray) -> np.ndarray:
    """The 21-state ``F`` of the 18-state AAINS ``F``: ``b_g`` enters no dynamics (the gyro is a measurement)."""
    F21 = np.zeros((N_STATES_GYRO_BIAS, N_STATES_GYRO_BIAS))
    F21[: F.shape[0], : F.shape[1]] = F
    return F21


def _gps_H(n: int) -> np.ndarray:
    """GPS position and velocity at the IMU (no lever arm): ``[I 0 ...]`` and ``[0 I 0 ...]``."""
    H = np.zeros((6, n))
    H[0:3, DP] = np.eye(3)
    H[3:6, DV] = np.eye(3)
    return H


def manoeuvre_segments(
    *, speed_mps: float = 15.0, accel_mps2: float = 2.0, segment_s: float = 5.0
) -> list[tuple[np.ndarray, float]]:
    """``(F, duration)`` of three constant segments of a ground-vehicle manoeuvre at the simulator's start: heading
    north accelerating forward, heading east turning right (centripetal acceleration), heading south-west braking.

    Each ``F`` is :func:`estimator.error_model.dynamics_matrix` of AAINS (21 states) at that segment's nominal
    solution and specific force; a vehicle whose heading and specific force change is what makes the heading and
    the horizontal accelerometer biases observable in a GPS-aided INS.
    """
    start = Start()
    g = earth.gravity_magnitude(start.lat, start.height_m)
    segments = []
    for yaw_deg, f_fwd, f_right in ((0.0, accel_mps2, 0.0), (90.0, 0.0, accel_mps2), (225.0, -accel_mps2, 0.0)):
        yaw = np.radians(yaw_deg)
        v_n = (speed_mps * np.cos(yaw), speed_mps * np.sin(yaw), 0.0)
        q = euler_to_quat(0.0, 0.0, float(yaw))
        w_z = f_right / speed_mps  # a right turn: centripetal acceleration to the right
        nom = Nominal(start.lat, start.lon, start.height_m, v_n, q, (0.0, 0.0, w_z))
        F = error_model.dynamics_matrix(
            nom, (f_fwd, f_right, -g), Mode.AAINS, out=np.zeros((N_STATES_GYRO_BIAS, N_STATES_GYRO_BIAS))
        )
        segments.append((F, segment_s))
    return segments


def _piecewise_observability(segments: list[tuple[np.ndarray, float]], H: np.ndarray, rtol: float):
    """The total observability matrix of a piecewise-constant system, ``[O_1; O_2 Phi_1; O_3 Phi_2 Phi_1; ...]``
    with ``O_j`` eq. 17's matrix of segment j (blocks scaled to unit norm) and ``Phi_j = expm(F_j T_j)``."""
    n = H.shape[1]
    rows, Phi = [], np.eye(n)
    for F, T in segments:
        M = np.array(H, dtype=float)
        for _ in range(n):
            block = M @ Phi
            norm = np.linalg.norm(block)
            rows.append(block / norm if norm > 0.0 else block)
            M = M @ F
        Phi = expm(F * T) @ Phi
    _, s, Vt = np.linalg.svd(np.vstack(rows))
    tol = rtol * s[0]
    rank = int(np.sum(s > tol))
    return analysis.Observability(singular_values=s, rank=rank, tolerance=tol, observable_basis=Vt[:rank])


def _summary_21(obs: analysis.Observability) -> dict[str, Any]:
    s, r = obs.singular_values, obs.rank
    share = np.sum(obs.observable_basis**2, axis=0)
    names = _names_21()
    bg = list(range(BG.start, BG.stop))
    paper = list(range(DOMEGA.start, DOMEGA.stop)) + list(range(BALPHA.start, BALPHA.stop))
    return {
        "rank": r,
        "n_states": N_STATES_GYRO_BIAS,
        "tolerance": obs.tolerance,
        "singular_values": s.tolist(),
        "deciding": {"last_kept": float(s[r - 1]), "first_dropped": float(s[r]) if r < s.size else None},
        "observable_share_per_state": {k: float(v) for k, v in zip(names, share.tolist(), strict=True)},
        "observable_states": [k for k, v in zip(names, share.tolist(), strict=True) if v > 0.5],
        # 0 where a direction of the span lies in the observable subspace, pi/2 where it is unobservable
        "principal_angles_to_b_g_rad": obs.principal_angles_to(bg).tolist(),
        "principal_angles_to_domega_balpha_rad": obs.principal_angles_to(paper).tolist(),
    }


def gyro_bias_observability(rtol: float = 1e-9) -> dict[str, Any]:
    """What the 21-state AAINS observes of ``b_g``: from the gyro alone at rest, with GPS at rest, with GPS over a
    manoeuvre. F is the estimator's own (stationary: :func:`stationary_dynamics`, extended by zero ``b_g`` rows and
    columns; manoeuvre: :func:`manoeuvre_segments`), H the estimator's :data:`H_GYRO_BIAS` and GPS rows."""
    F = extend_with_gyro_bias(stationary_dynamics())
    H_gps = np.vstack([H_GYRO_BIAS, _gps_H(N_STATES_GYRO_BIAS)])
    out: dict[str, Any] = {
        "gyro_at_rest": _summary_21(analysis.observability(F, H_GYRO_BIAS, rtol)),
        "gyro_gps_at_rest": _summary_21(analysis.observability(F, H_gps, rtol)),
        "gyro_gps_manoeuvre": _summary_21(_piecewise_observability(manoeuvre_segments(), H_gps, rtol)),
    }
    out["H_from"] = "estimator.measurements.H_GYRO_BIAS (z = omega_AAINS + b_g - omega_gyro) and GPS p, v"
    return out
