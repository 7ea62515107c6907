r"""Damped least squares inside the box and the rows, as a QP ftik's solvers solve.

When ``J u = v`` cannot be met, ftik commands the motion that comes closest, inside the box
and the inequality rows:

.. math:: \min_u \|u\|^2 + \|J u - v\|^2 / \mu \quad \text{s.t.} \quad
          u_{lo} \le u \le u_{hi}, \quad G u \le h

written, with :math:`s = (J u - v)/\sqrt\mu`, as a problem of the same family in
:math:`x = (u, s)`: :math:`J u - \sqrt\mu s = v` (always feasible), the rows on ``u`` alone.
Box and rows are hard, the task gives way. Where the box and the rows themselves do not meet (an
arm inside an obstacle, a joint locked) the problem has no solution, and the callers minimise
the rows' violation instead, the task deciding among the least-violation points
(:mod:`ftik.solvers.violation`). Without rows it is the smooth degraded mode's problem of
:func:`ftik.solvers.tick.degraded.degraded_problem`; with rows the degraded mode solves it by
:mod:`ftik.solvers.violation` too, and the least-squares fallback here.

:func:`damped_problem` builds it; :func:`damped_solve` solves it with the rows' active set
(:mod:`ftik.solvers.rows`) around the tick's own backend: pdnn's preconditioned network for both
pdnn integrators, ``exact``'s kernel for ``exact`` and for every backend without a compiled
solve.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..layout import constant
from .exact import TOLERANCE
from .pdnn import NEWTON_MAX_ITER
from .pdnn import TOLERANCE as NETWORK_TOLERANCE
from .rows import EXACT, NETWORK, active_set, inner_solver
from .status import RAW_OPTIMAL
from .tick.layouts import PDNN_EULER, PDNN_NEWTON

Array = NDArray[np.float64]

#: Newton iteration cap of the damped problem's solves by ``exact``'s kernel, and by pdnn's
#: network (numpy scalars: numba would compile the kernel once more for Python literals).
DAMPED_MAX_ITER = constant(100)
NETWORK_CAP = constant(NEWTON_MAX_ITER)



@nb.njit(cache=True, error_model="numpy", nogil=True)
def damped_problem(
    jac: Array, v: Array, lo: Array, hi: Array, mu: float
) -> tuple[Array, Array, Array]:  # pragma: no cover - compiled
    r"""The damped problem without rows in ``x = (u, s)``: ``(ja, la, ha)`` with ``ja = [J,
    -sqrt(mu) I]`` (m, n + m), the box of ``u`` and, for ``s``, twice the square root of the
    objective at ``u = clip(0)`` plus 1 (no optimum reaches it); its target is ``v``."""
    m, n = jac.shape
    rt = math.sqrt(mu)
    ja = np.zeros((m, n + m))
    la, ha = np.empty(n + m), np.empty(n + m)
    obj = 0.0
    w0 = np.empty(n)
    for j in range(n):
        la[j], ha[j] = lo[j], hi[j]
        w0[j] = min(max(0.0, lo[j]), hi[j])
        obj += w0[j] * w0[j]
    for i in range(m):
        res = -v[i]
        for j in range(n):
            ja[i, j] = jac[i, j]
            res += jac[i, j] * w0[j]
        obj += res * res / mu
        ja[i, n + i] = -rt
    bound = 2.0 * math.sqrt(obj) + 1.0
    for i in range(m):
        la[n + i], ha[n + i] = -bound, bound
    return ja, la, ha


@nb.njit(cache=True, error_model="numpy", nogil=True)
def damped_solve(
    backend: int, ja: Array, rhs: Array, la: Array, ha: Array, ga: Array, hb: Array, lam: Array, mu: Array,
    active: Array, x: Array,
) -> tuple[bool, int]:  # pragma: no cover - compiled
    """A damped problem (rows optional: ``ga`` (0, nx) for none) solved by ``backend``'s own
    kernel (a :mod:`ftik.solvers.tick.layouts` backend code: pdnn's preconditioned network,
    k = 1 and its own tolerance, for either pdnn integrator; ``exact``'s kernel for any other),
    warm from ``lam``, ``mu``, ``active`` (in/out) with a cold retry; whether it ended optimal
    (``x`` then holds the answer) and the inner iterations in all."""
    if backend == PDNN_NEWTON or backend == PDNN_EULER:
        inner = inner_solver(NETWORK, NETWORK_TOLERANCE, NETWORK_CAP, 1.0, False)
    else:
        inner = inner_solver(EXACT, TOLERANCE, DAMPED_MAX_ITER, 1.0, False)
    code, its = active_set(inner, ja, rhs, la, ha, ga, hb, lam, mu, active, x)
    if code != RAW_OPTIMAL:
        lam[:] = 0.0
        mu[:] = 0.0
        active[:] = 0.0
        code, again = active_set(inner, ja, rhs, la, ha, ga, hb, lam, mu, active, x)
        its += again
    return code == RAW_OPTIMAL, its
