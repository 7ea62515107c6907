"""Least-squares-feasible motion for an infeasible QP (SPEC §2).

Stage 1 minimises ``||J u - v_d||^2`` over the box (bounded-variable least squares, exact
active set). All minimisers share ``w = J u`` and the gradient ``J^T (w - v_d)``; joints with a
non-zero gradient sit at the same bound in every minimiser. Stage 2 fixes those and solves
``min ||u||^2`` s.t. ``J u = w`` over the rest with the exact solver: the lexicographic optimum.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import lsq_linear

from ..qp import FaultSetQP
from .exact import dual_newton

Array = NDArray[np.float64]

#: A problem is feasible when the best reachable task velocity is within this of ``v_d``
#: [m/s], relative to ``1 + max|v_d|``.
FEASIBILITY_TOLERANCE = 1e-9


def least_squares_motion(qp: FaultSetQP) -> tuple[Array, float]:
    """Return ``(u, shortfall)``: the lexicographic least-squares / min-norm motion and
    ``max |J u - v_d|`` [m/s] it leaves."""
    jac, v, lo, hi = qp.jacobian, qp.target_velocity, qp.lower, qp.upper
    free = lo < hi
    u = np.where(free, 0.0, lo)
    if not np.any(free):
        return u, qp.equality_residual(u)
    jf = jac[:, free]
    rhs = v - jac[:, ~free] @ lo[~free]
    res = lsq_linear(jf, rhs, bounds=(lo[free], hi[free]), method="bvls", tol=1e-15)
    uf = np.clip(res.x, lo[free], hi[free])
    w = jf @ uf
    grad = jf.T @ (w - rhs)
    scale = 1e-9 * (1.0 + float(np.max(np.abs(jf)))) * (1.0 + float(np.max(np.abs(w - rhs))))
    pinned = np.abs(grad) > scale
    rest = ~pinned
    if np.any(rest):
        u2, _, status, _ = dual_newton(jf[:, rest], w - jf[:, pinned] @ uf[pinned], lo[free][rest], hi[free][rest])
        cand = uf.copy()
        cand[rest] = u2
        # keep the min-norm candidate only if it reaches the same task velocity
        if status == "optimal" and np.max(np.abs(jf @ cand - w)) <= 1e-12 * (1 + np.max(np.abs(w))):
            uf = cand
    u[free] = uf
    return u, qp.equality_residual(u)


def is_feasible(shortfall: float, qp: FaultSetQP) -> bool:
    """Whether a least-squares shortfall [m/s] counts as meeting ``J u = v_d``."""
    return shortfall <= FEASIBILITY_TOLERANCE * (1.0 + float(np.max(np.abs(qp.target_velocity))))
