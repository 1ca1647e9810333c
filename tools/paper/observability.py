"""Observability of AAINS with gyro updates at rest (section 5.3, eq. 17-19), from the estimator's own model.

``F`` is :meth:`estimator.navigator.Estimator.dynamics_matrix` of an AAINS estimator after one epoch at rest (the
matrix its covariance propagation uses), ``H`` is :data:`estimator.measurements.H_GYRO` (eq. 13, what its gyro
update uses). :func:`estimator.analysis.observability` builds eq. 17 and its numerical rank; the observable
subspace (the image of ``O^T``, the first block of eq. 18's ``T``) is compared with ``span(domega_b, b_alpha)``
of eq. 19 by its principal angles and by how much of each state it contains.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from alphanav.estimator import analysis
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.indices import BALPHA, BLOCKS, DOMEGA
from alphanav.estimator.measurements import H_GYRO
from alphanav.estimator.navigator import Estimator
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
