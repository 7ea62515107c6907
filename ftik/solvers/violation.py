r"""The least violation of inequality rows inside a box, for a tick where no command meets them.

An arm inside an obstacle (a moved obstacle, a perception error, a start in contact), perhaps
with a joint locked, can have a box of joint velocities in which no point meets every row
:math:`G u \le h`. Then the rows give way, by as little as they can:

.. math:: \min_u f(u) = \tfrac12 \|(G u - h)_+\|^2 \quad \text{s.t.} \quad u_{lo} \le u \le u_{hi}

a convex piecewise quadratic in the ``n`` joint velocities alone. Its violation
:math:`z^* = (G u^* - h)_+` is unique even where :math:`u^*` is not (were two minimisers' ``z``
to differ, their midpoint's would be smaller); :math:`z^* = 0` exactly when the box and the rows
meet. Among the least-violation points the task decides: the degraded mode
(:mod:`ftik.solvers.tick.degraded`) and the fallback minimise

.. math:: f(u) + \epsilon \left(\tfrac{\mu}{2} \|u\|^2 + \tfrac12 \|J u - v\|^2\right)

with :math:`\epsilon` = :data:`TASK_WEIGHT`: the violation then exceeds the least one by
:math:`O(\epsilon |J^T (J u - v)|)` (~1e-9 m/s), and the answer is the damped least squares of
the task on what the rows leave free. (The same lexicographic order written as one QP with the
violations as slack variables weighted :math:`1/\epsilon` is ill-conditioned by that factor; its
active set took hundreds of inner iterations and cold retries per tick.)

:func:`least_violation` solves either by the projected Newton method of Bertsekas (1982): the
joints at a bound that the gradient pushes outward are held there, a Newton step on the others
with the Hessian :math:`G_V^T G_V + \epsilon (\mu I + J^T J)` (``V`` the violated rows; a tiny
ridge keeps it invertible), and an Armijo search along the projection arc. On a piecewise
quadratic the iterates reach the minimiser's pieces after a few steps and the next full Newton
step lands on it; warm from the last command, a few steps settle a tick. Every iterate is in the
box and never worse than the one before, so a capped run still returns a box point no worse than
its start: a tick's cost is bounded by :data:`MAX_ITER` steps of ``O((p + m) n^2 + n^3)`` each
(``p`` rows, ``m`` task rows), never a retry.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..layout import constant
from .dual_newton_core import ldl_solve

Array = NDArray[np.float64]

#: Newton steps at most (a numpy scalar: numba would compile once per Python literal).
MAX_ITER = constant(30)
#: The task's weight against the rows' violation (module doc).
TASK_WEIGHT = 1e-8
#: Stationarity: the projected gradient's largest entry, relative to ``1 + max|G^T (G u0 - h)_+|``
#: at the start.
TOLERANCE = 1e-12
#: The Newton matrix's ridge, relative to ``1 +`` its largest diagonal entry.
RIDGE = 1e-12
#: Armijo's sufficient-decrease fraction and the smallest step tried.
ARMIJO = 1e-4
MIN_STEP = 1e-10
#: The box and the rows count as apart (the tick blocked by them) where the least violation's
#: largest entry exceeds this, relative to ``1 + max|h|``: above the active set's
#: :data:`ftik.solvers.rows.ROW_TOLERANCE`, below the acceptance check's 1e-6.
APART = 1e-8

__all__ = [
    "APART", "ARMIJO", "MAX_ITER", "MIN_STEP", "RIDGE", "TASK_WEIGHT", "TOLERANCE", "apart_by", "least_violation",
]  # fmt: skip


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _objective(
    g: Array, h: Array, jac: Array, v: Array, a: float, b: float, u: Array, r: Array, e: Array
) -> float:  # pragma: no cover - compiled
    """``f(u) + a |u|^2 / 2 + b |J u - v|^2 / 2``, with ``r`` (p,) set to ``G u - h`` and ``e`` (m,)
    to ``J u - v``."""
    p, n = g.shape
    f = 0.0
    for i in range(p):
        s = -h[i]
        for j in range(n):
            s += g[i, j] * u[j]
        r[i] = s
        if s > 0.0:
            f += 0.5 * s * s
    if b > 0.0:
        for i in range(jac.shape[0]):
            s = -v[i]
            for j in range(n):
                s += jac[i, j] * u[j]
            e[i] = s
            f += 0.5 * b * s * s
    if a > 0.0:
        for j in range(n):
            f += 0.5 * a * u[j] * u[j]
    return f


@nb.njit(cache=True, error_model="numpy", nogil=True)
def least_violation(
    g: Array, h: Array, lo: Array, hi: Array, u: Array, max_iter: int, jac: Array, v: Array, a: float, b: float
) -> tuple[float, int, bool]:  # pragma: no cover - compiled
    """The least violation of ``G u <= h`` in the box (module doc), warm from ``u``; with ``a`` or
    ``b`` > 0 plus the task term ``a |u|^2 / 2 + b |J u - v|^2 / 2``.

    Args:
        g, h: The rows, (p, n) and (p,) (finite).
        lo, hi: The box, (n,) each, ``lo <= hi`` (a locked joint has ``lo = hi``).
        u: (n,) in: the warm start (clipped into the box; a non-finite entry starts at ``clip(0)``);
            out: the answer, always in the box, its objective no larger than the start's.
        max_iter: Newton steps at most.
        jac, v: The task, (m, n) and (m,); (0, n) and (0,) for none.
        a, b: The task term's weights (0 and 0: the least violation alone; module doc:
            ``a = TASK_WEIGHT * mu``, ``b = TASK_WEIGHT``).

    Returns:
        ``(f, steps, converged)``: the objective at ``u`` (with ``a = b = 0``:
        ``|(G u - h)_+|^2 / 2``), the Newton steps taken, and whether the projected gradient met
        :data:`TOLERANCE` (then, with no task term, ``f > 0`` certifies that the box and the rows
        do not meet).
    """
    p, n = g.shape
    m = jac.shape[0]
    r = np.empty(p)
    e = np.empty(m)
    grad = np.empty(n)
    step = np.empty(n)
    trial = np.empty(n)
    free = np.empty(n, dtype=np.bool_)
    task = a > 0.0 or b > 0.0
    for j in range(n):
        x = u[j] if math.isfinite(u[j]) else 0.0
        u[j] = min(max(x, lo[j]), hi[j])
    f = _objective(g, h, jac, v, a, b, u, r, e)
    scale = -1.0
    for it in range(max_iter + 1):
        if f == 0.0 and not task:
            return 0.0, it, True
        for j in range(n):
            s = a * u[j]
            for i in range(p):
                if r[i] > 0.0:
                    s += g[i, j] * r[i]
            if b > 0.0:
                for i in range(m):
                    s += b * jac[i, j] * e[i]
            grad[j] = s
        pg = 0.0
        for j in range(n):
            pg = max(pg, abs(u[j] - min(max(u[j] - grad[j], lo[j]), hi[j])))
        if scale < 0.0:
            scale = 1.0 + pg
        if pg <= TOLERANCE * scale:
            return f, it, True
        if it == max_iter:
            break
        # held: a locked joint, or one at (within pg of) a bound the gradient pushes it past
        nf = 0
        for j in range(n):
            held = lo[j] == hi[j] or (u[j] <= lo[j] + pg and grad[j] > 0.0) or (u[j] >= hi[j] - pg and grad[j] < 0.0)
            free[j] = not held
            if not held:
                nf += 1
        hess = np.zeros((nf, nf))
        rhs = np.empty(nf)
        c = 0
        for j in range(n):
            if free[j]:
                d = 0
                for k in range(n):
                    if free[k]:
                        s = a if j == k else 0.0
                        for i in range(p):
                            if r[i] > 0.0:
                                s += g[i, j] * g[i, k]
                        if b > 0.0:
                            for i in range(m):
                                s += b * jac[i, j] * jac[i, k]
                        hess[c, d] = s
                        d += 1
                rhs[c] = -grad[j]
                c += 1
        top = 0.0
        for c in range(nf):
            top = max(top, hess[c, c])
        for c in range(nf):
            hess[c, c] += RIDGE * (1.0 + top)
        dfree = np.zeros(nf)
        if nf and not ldl_solve(hess, rhs, dfree):
            dfree[:] = rhs  # not positive definite (rounding): a gradient step
        c = 0
        slope = 0.0  # the directional derivative over the free joints
        for j in range(n):
            if free[j]:
                step[j] = dfree[c]
                slope += grad[j] * dfree[c]
                c += 1
            else:
                step[j] = -grad[j]
        alpha = 1.0
        while True:
            decrease = slope * alpha
            for j in range(n):
                trial[j] = min(max(u[j] + alpha * step[j], lo[j]), hi[j])
                if not free[j]:
                    decrease += grad[j] * (trial[j] - u[j])
            ft = _objective(g, h, jac, v, a, b, trial, r, e)
            if ft <= f + ARMIJO * decrease or alpha < MIN_STEP:
                break
            alpha *= 0.5
        if ft < f:
            u[:] = trial
            f = ft
        else:  # no decrease left at rounding level: u is as good as it gets
            _objective(g, h, jac, v, a, b, u, r, e)
            return f, it + 1, False
    return f, max_iter, False


@nb.njit(cache=True, error_model="numpy", nogil=True)
def apart_by(g: Array, h: Array, u: Array) -> bool:  # pragma: no cover - compiled
    """Whether ``u`` (from :func:`least_violation`) violates a row by more than :data:`APART`
    ``(1 + max|h|)``."""
    p, n = g.shape
    top = 0.0
    for i in range(p):
        top = max(top, abs(h[i]))
    worst = 0.0
    for i in range(p):
        s = -h[i]
        for j in range(n):
            s += g[i, j] * u[j]
        worst = max(worst, s)
    return worst > APART * (1.0 + top)
