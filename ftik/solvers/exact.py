r"""Exact reference solver for (6): semismooth Newton on the 3-D dual, exact line search.

For a unit Hessian and a box, the primal minimiser for a multiplier :math:`\lambda` is
:math:`u(\lambda) = \mathrm{clip}(-J^T\lambda, u_{lo}, u_{hi})`, and the QP reduces to the
piecewise-linear equation :math:`J u(\lambda) = v_d` in :math:`m` (= 3) unknowns (SPEC §4). It is
the gradient of the concave, piecewise-quadratic dual

.. math:: d(\lambda) = \tfrac12\|u(\lambda)\|^2 + \lambda^T (J u(\lambda) - v_d).

Each iteration takes the Newton direction :math:`(J_F J_F^T + \mu J J^T)^{-1} g` on the free set
``F`` (a tiny ``mu`` only keeps a rank-deficient free set solvable), then maximises ``d`` exactly
along it by walking the breakpoints where a component of :math:`-J^T\lambda` crosses a bound.
Once the active set is identified the Newton step lands on the root, so the equality holds to
rounding. If ``d`` increases without bound along a direction the problem is infeasible.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Default stopping tolerance on ``max |J u - v_d|`` [m/s].
TOLERANCE = 1e-13
#: Relative rounding floor of the residual per unit of ``max|J| max|lambda|``.
ROUNDING = 1e-15
#: Relative regularisation of the Newton matrix (keeps rank-deficient free sets solvable).
MU = 1e-12


def dual_newton(
    jac: Array,
    v: Array,
    lo: Array,
    hi: Array,
    lam0: Array | None = None,
    tol: float = TOLERANCE,
    max_iter: int = 100,
) -> tuple[Array, Array, str, int]:
    """Solve (6) exactly.

    Args:
        jac: Jacobian (m, n). v: target (m,). lo, hi: box (n,), ``lo <= hi``.
        lam0: Warm-start multiplier (m,).
        tol: Stop when ``max |J u - v| <= tol * (1 + max|v|) + 1e-15 * max|J| * max|lam|``; the
            second term is the rounding floor of ``J clip(-J^T lam)`` when the multipliers are
            large (a target near the edge of what the box can reach).
        max_iter: Newton iteration cap.

    Returns:
        ``(u, lam, status, iterations)`` with status ``"optimal"``, ``"infeasible"`` (the dual is
        unbounded: no ``u`` in the box meets ``J u = v``) or ``"max_iter"``.
    """
    m = jac.shape[0]
    lam = np.zeros(m) if lam0 is None else np.array(lam0, dtype=float)
    jjt = jac @ jac.T
    reg = MU * (np.trace(jjt) + 1.0)
    stop = tol * (1.0 + float(np.max(np.abs(v))))
    z = -jac.T @ lam
    u = np.clip(z, lo, hi)
    g = jac @ u - v
    jmax = float(np.abs(jac).max())
    for it in range(max_iter):
        if np.abs(g).max() <= stop + ROUNDING * jmax * np.abs(lam).max():
            return u, lam, "optimal", it
        free = (z > lo) & (z < hi)
        jf = jac[:, free]
        step = np.linalg.solve(jf @ jf.T + reg * jjt + reg * np.eye(m), g)
        t = _exact_line_search(jac, v, lo, hi, z, -jac.T @ step, step)
        if t is None:
            return u, lam, "infeasible", it + 1
        lam = lam + t * step
        z = -jac.T @ lam
        u = np.clip(z, lo, hi)
        g = jac @ u - v
    status = "optimal" if np.abs(g).max() <= stop + ROUNDING * jmax * np.abs(lam).max() else "max_iter"
    return u, lam, status, max_iter


def _exact_line_search(jac: Array, v: Array, lo: Array, hi: Array, z0: Array, s: Array, step: Array) -> float | None:
    """Maximiser ``t > 0`` of ``d(lam + t step)``; ``None`` when ``d`` grows without bound.

    ``phi'(t) = step . (J clip(z0 + t s) - v)`` is piecewise linear and non-increasing, with
    kinks where a component of ``z0 + t s`` meets a bound. Evaluate it at the kinks and
    interpolate linearly inside the interval where it changes sign.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo = np.where(s != 0, (lo - z0) / s, np.inf)
        t_hi = np.where(s != 0, (hi - z0) / s, np.inf)
    kinks = np.unique(np.concatenate([t_lo, t_hi]))
    kinks = kinks[(kinks > 0) & np.isfinite(kinks)]

    def dphi(t: float) -> float:
        return float(step @ (jac @ np.clip(z0 + t * s, lo, hi) - v))

    t_a, d_a = 0.0, dphi(0.0)
    if d_a <= 0.0:
        return 0.0
    for t_b in kinks:
        d_b = dphi(float(t_b))
        if d_b <= 0.0:
            return t_a + d_a * (t_b - t_a) / (d_a - d_b)
        t_a, d_a = float(t_b), d_b
    # Past the last kink every moving component is clipped: phi' is constant.
    slope = float(np.sum(s[(z0 + (t_a + 1.0) * s > lo) & (z0 + (t_a + 1.0) * s < hi)] ** 2))
    if slope > 0.0:  # only when some bound is infinite
        return t_a + d_a / slope
    return None
