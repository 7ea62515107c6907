"""Least-squares-feasible motion for an infeasible QP (SPEC §2).

Stage 1 minimises ``||J u - v_d||^2`` over the box (bounded-variable least squares, exact
active set). All minimisers share ``w = J u`` and the gradient ``J^T (w - v_d)``; joints with a
non-zero gradient sit at the same bound in every minimiser. Stage 2 fixes those and solves
``min ||u||^2`` s.t. ``J u = w`` over the rest with the exact solver: the lexicographic optimum.
When stage 2 cannot converge (``w`` on the edge of the reachable set, multipliers unbounded),
the Tikhonov twin ``min ||J u - v_d||^2 + mu^2 ||u||^2`` (``mu = 1e-6 (1 + ||J||)``) is used if it
is as good to 1e-9: it never parks a joint with no effect on the task at a bound.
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
    bounds = (lo[free], hi[free])
    res = lsq_linear(jf, rhs, bounds=bounds, method="bvls", tol=1e-15)
    uf = np.clip(res.x, *bounds)
    w = jf @ uf
    grad = jf.T @ (w - rhs)
    scale = 1e-9 * (1.0 + float(np.max(np.abs(jf)))) * (1.0 + float(np.max(np.abs(w - rhs))))
    pinned = np.abs(grad) > scale
    rest = ~pinned
    # Stage 1 alone leaves joints that do not affect the residual anywhere in their range (a zero
    # Jacobian column, e.g. iiwa joint 7); its tie-breaking regularised twin keeps them still.
    mu = 1e-6 * (1.0 + float(np.linalg.norm(jf)))
    aug = lsq_linear(
        np.vstack([jf, mu * np.eye(jf.shape[1])]),
        np.r_[rhs, np.zeros(jf.shape[1])],
        bounds=bounds,
        method="bvls",
        tol=1e-15,
    )
    u_reg = np.clip(aug.x, *bounds)
    if np.any(rest):
        u2, _, status, _ = dual_newton(jf[:, rest], w - jf[:, pinned] @ uf[pinned], lo[free][rest], hi[free][rest])
        cand = uf.copy()
        cand[rest] = u2
        # keep the min-norm candidate only if it reaches the same task velocity
        if status == "optimal" and np.max(np.abs(jf @ cand - w)) <= 1e-12 * (1 + np.max(np.abs(w))):
            uf = cand
        elif np.linalg.norm(jf @ u_reg - rhs) <= np.linalg.norm(w - rhs) + 1e-9 * (1.0 + np.linalg.norm(rhs)):
            uf = u_reg
    u[free] = uf
    return u, qp.equality_residual(u)


def is_feasible(shortfall: float, qp: FaultSetQP) -> bool:
    """Whether a least-squares shortfall [m/s] counts as meeting ``J u = v_d``."""
    return shortfall <= FEASIBILITY_TOLERANCE * (1.0 + float(np.max(np.abs(qp.target_velocity))))
