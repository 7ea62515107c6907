r"""Inequality rows :math:`G u \le h` on top of an equality-and-box solver: an active set.

ftik's own solvers (``exact``'s dual Newton, pdnn's preconditioned network) solve
:math:`\min \tfrac12\|u\|^2` s.t. :math:`J u = v`, :math:`u_{lo} \le u \le u_{hi}` and certify
their answer. :func:`active_set` extends either to rows. The active rows ``A`` join the
equalities, :math:`[J; G_A] u = [v; h_A]`, and the inner solver's multiplier of a row is its
multiplier :math:`\mu_i` in

.. math:: u = \mathrm{clip}(-J^T\lambda - G^T\mu, u_{lo}, u_{hi}), \qquad \mu \ge 0, \qquad
          \mu_i (G_i u - h_i) = 0

(``exact``'s sign convention). The answer is accepted when every KKT condition holds: box and
equalities certified by the inner solver, the rows' feasibility (``ROW_TOLERANCE``) and signs
(``SIGN_TOLERANCE``) checked here. Which rows are active is found in up to three ways, the
cheapest first:

1. **the held active set** (the last tick's, or none): on a control loop the active rows rarely
   change, and one inner solve settles the tick;
2. **slacks**: the rows written as equalities with slack variables in the box,
   :math:`G u + s = h`, :math:`0 \le s \le S` (``S`` above any slack a box point can have),
   with the slacks' objective weight :data:`SLACK_WEIGHT` (small, so the optimum moves little;
   a slack at 0 marks an active row). This is the same problem family (equalities and a box),
   one inner solve, and its active slacks identify the active rows (measured: every one of 370
   seeded problems with up to 8 rows at the first try, ``tests/test_rows.py``); then the
   identified set is solved exactly;
3. a few passes that drop the active row with the most negative multiplier or add the most
   violated one, should (2) be off by a row.

Infeasibility. Before way 2, whether the task, the rows and the box have a common point at all:
the least violation of rows and task together, :math:`\min_u \tfrac12\|(G u - h)_+\|^2 +
\tfrac12\|J u - v\|^2` over the box (:func:`ftik.solvers.violation.least_violation`, a few
projected Newton steps in ``u`` alone), certifies it when its minimum leaves a residual
beyond :data:`~ftik.solvers.violation.APART`: no inner solve runs on a problem without a
solution (on one, a network's slack form could run to its step cap before certifying it, ~0.3
ms a step with 14 rows). The slack form is an exact reformulation (its box holds every feasible
slack), so the inner solver's certificate of it is the problem's too. When the box alone meets ``J u = v``
(the row-free problem solves) but not inside the rows, the task is **blocked** by them
(:data:`~ftik.solvers.status.RAW_BLOCKED`), otherwise infeasible.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from .exact import dual_newton_kernel
from .pdnn.newton import pdnn_solve_kernel
from .status import RAW_BLOCKED, RAW_INFEASIBLE, RAW_MAX_ITER, RAW_OPTIMAL
from .violation import APART, least_violation
from .violation import MAX_ITER as VIOLATION_MAX_ITER

Array = NDArray[np.float64]

#: A row counts as violated beyond this, relative to ``1 + max|h|`` (below the acceptance
#: check's 1e-6, :data:`ftik.solvers._residuals.ACCEPT_TOLERANCE`).
ROW_TOLERANCE = 1e-10
#: An active row's multiplier counts as negative below minus this, relative to ``1 + max|mu|``.
SIGN_TOLERANCE = 1e-12
#: The slacks' objective weight of way 2 (module doc): small, so the slack form's optimum is
#: near the problem's, not so small that its slack columns (``1 / sqrt`` of it) dwarf ``J``'s.
SLACK_WEIGHT = 1e-4
#: A slack counts as 0 (its row active) below this, relative to ``1 + max|h|``.
IDENTIFY = 1e-9
#: Passes of way 3 at most: ``p + PASSES``.
PASSES = 4


#: The inner solvers :func:`active_set` can run (``inner[KIND]``).
EXACT = 0.0
NETWORK = 1.0
#: The fields of an ``inner`` description: which solver, its tolerance, iteration cap, gain
#: ``k`` and Farkas flag (the network's; ``exact`` reads the first three).
KIND, TOL, MAX_ITER, GAIN, CERTIFY = 0, 1, 2, 3, 4


@nb.njit(cache=True, error_model="numpy", nogil=True)
def inner_solver(kind: float, tol: float, max_iter: int, k: float, certify: bool) -> Array:  # pragma: no cover
    """An ``inner`` description for :func:`active_set` (fields above; built where it is used:
    a global array in compiled code would keep numba from caching it)."""
    out = np.empty(5)
    out[KIND], out[TOL], out[MAX_ITER], out[GAIN], out[CERTIFY] = kind, tol, float(max_iter), k, 1.0 if certify else 0.0
    return out


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _solve_inner(
    inner: Array, jac: Array, v: Array, lo: Array, hi: Array, lam: Array, u: Array
) -> tuple[int, int]:  # pragma: no cover - compiled
    """One equality-and-box solve by the solver ``inner`` describes; ``(code, iterations)``.
    (A switch, not a function passed in: numba's cache refuses a loop that calls a function
    given as an argument.)"""
    if inner[KIND] == EXACT:
        return dual_newton_kernel(jac, v, lo, hi, lam, u, inner[TOL], int(inner[MAX_ITER]))
    code, steps, _, _, _ = pdnn_solve_kernel(jac, v, lo, hi, u, lam, inner[GAIN], inner[TOL], int(inner[MAX_ITER]),
                                             inner[CERTIFY] != 0.0)  # fmt: skip
    return code, steps


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _with_active(
    inner: Array, jac: Array, v: Array, lo: Array, hi: Array, g: Array, h: Array, lam: Array, mu: Array,
    active: Array, u: Array,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The inner solve with the active rows as equalities, warm from ``lam``, ``mu``; on
    ``OPTIMAL`` ``lam`` and ``mu`` (0 off the active rows) are its multipliers."""
    m, n = jac.shape
    p = g.shape[0]
    count = 0
    for i in range(p):
        if active[i] != 0.0:
            count += 1
    jac_e = np.empty((m + count, n))
    v_e = np.empty(m + count)
    lam_e = np.empty(m + count)
    jac_e[:m] = jac
    v_e[:m] = v
    lam_e[:m] = lam
    k = m
    for i in range(p):
        if active[i] != 0.0:
            jac_e[k] = g[i]
            v_e[k] = h[i]
            lam_e[k] = mu[i]
            k += 1
    code, its = _solve_inner(inner, jac_e, v_e, lo, hi, lam_e, u)
    if code == RAW_OPTIMAL:
        lam[:] = lam_e[:m]
        k = m
        for i in range(p):
            if active[i] != 0.0:
                mu[i] = lam_e[k]
                k += 1
            else:
                mu[i] = 0.0
    return code, its


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _check(g: Array, h: Array, u: Array, mu: Array, active: Array) -> tuple[int, int]:  # pragma: no cover
    """The rows' KKT check of an answer: ``(most violated inactive row, most negative active
    multiplier)``, -1 where none is beyond its tolerance."""
    p, n = g.shape
    hmax = 0.0
    mmax = 0.0
    for i in range(p):
        hmax = max(hmax, abs(h[i]))
        mmax = max(mmax, abs(mu[i]))
    add, worst = -1, ROW_TOLERANCE * (1.0 + hmax)
    drop, lowest = -1, -SIGN_TOLERANCE * (1.0 + mmax)
    for i in range(p):
        if active[i] != 0.0:
            if mu[i] < lowest:
                drop, lowest = i, mu[i]
        else:
            r = -h[i]
            for j in range(n):
                r += g[i, j] * u[j]
            if r > worst:
                add, worst = i, r
    return add, drop


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _slacks(
    inner: Array, jac: Array, v: Array, lo: Array, hi: Array, g: Array, h: Array, lam: Array, mu: Array,
    active: Array, u: Array,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """Way 2 of the module doc: the slack form solved once; ``active`` set to the rows whose
    slack is at 0, ``lam``, ``mu`` its multipliers (a warm start for the exact solve), ``u`` its
    answer. The raw code of that solve."""
    m, n = jac.shape
    p = g.shape[0]
    rt = math.sqrt(SLACK_WEIGHT)
    top = 0.0  # the largest slack a box point can have, h_i - min_box g_i u
    hmax = 0.0
    for i in range(p):
        low = 0.0
        for j in range(n):
            low += min(g[i, j] * lo[j], g[i, j] * hi[j])
        top = max(top, h[i] - low)
        hmax = max(hmax, abs(h[i]))
    top = top + 1.0
    jac_s = np.zeros((m + p, n + p))
    v_s = np.empty(m + p)
    lo_s, hi_s = np.empty(n + p), np.empty(n + p)
    jac_s[:m, :n] = jac
    v_s[:m] = v
    for i in range(p):
        jac_s[m + i, :n] = g[i]
        jac_s[m + i, n + i] = 1.0 / rt
        v_s[m + i] = h[i]
        lo_s[n + i], hi_s[n + i] = 0.0, rt * top
    lo_s[:n] = lo
    hi_s[:n] = hi
    lam_s = np.zeros(m + p)
    x = np.empty(n + p)
    code, its = _solve_inner(inner, jac_s, v_s, lo_s, hi_s, lam_s, x)
    if code != RAW_OPTIMAL:
        return code, its
    u[:] = x[:n]
    lam[:] = lam_s[:m]
    for i in range(p):
        at_zero = x[n + i] / rt <= IDENTIFY * (1.0 + hmax)
        active[i] = 1.0 if at_zero else 0.0
        mu[i] = lam_s[m + i] if at_zero else 0.0
    return code, its


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _apart(jac: Array, v: Array, lo: Array, hi: Array, g: Array, h: Array) -> bool:  # pragma: no cover
    """Whether the task, the rows and the box certainly have no common point (module doc): the
    least violation of both converged with a residual beyond ``APART (1 + max(|v|, |h|))``."""
    m, n = jac.shape
    p = g.shape[0]
    u = np.zeros(n)
    f, _, converged = least_violation(g, h, lo, hi, u, VIOLATION_MAX_ITER, jac, v, 0.0, 1.0)
    if not converged or f == 0.0:
        return False
    top, worst = 0.0, 0.0
    for i in range(p):
        top = max(top, abs(h[i]))
        r = -h[i]
        for j in range(n):
            r += g[i, j] * u[j]
        worst = max(worst, r)
    for i in range(m):
        top = max(top, abs(v[i]))
        r = -v[i]
        for j in range(n):
            r += jac[i, j] * u[j]
        worst = max(worst, abs(r))
    return worst > APART * (1.0 + top)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def active_set(
    inner: Array, jac: Array, v: Array, lo: Array, hi: Array, g: Array, h: Array, lam: Array, mu: Array,
    active: Array, u: Array,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """Solve the problem with rows (module doc) by the equality-and-box solver ``inner``.

    Args:
        inner: Which solver, with its options (:func:`inner_solver`): ``exact``'s kernel
            (:func:`ftik.solvers.exact.dual_newton_kernel`) or pdnn's preconditioned network
            (:func:`ftik.solvers.pdnn.pdnn_solve_kernel`).
        jac, v, lo, hi: The task and box: (m, n), (m,), (n,), (n,).
        g, h: The rows, (p, n), (p,).
        lam: (m,) equality multiplier, warm in, out.
        mu: (p,) row multipliers, warm in (the active rows'), out (0 on inactive rows).
        active: (p,) 1.0 on the active rows, warm in (the held active set), out.
        u: (n,) the answer on ``OPTIMAL``.

    Returns:
        ``(code, inner iterations in all)``; ``code`` :data:`RAW_OPTIMAL`, :data:`RAW_INFEASIBLE`
        (certified: no box point meets ``J u = v``), :data:`RAW_BLOCKED` (certified: the box
        does, but not inside the rows), :data:`RAW_MAX_ITER` (pass cap), or the inner solver's
        failure.
    """
    p = g.shape[0]
    if p == 0:
        return _solve_inner(inner, jac, v, lo, hi, lam, u)
    for i in range(p):
        if active[i] == 0.0:
            mu[i] = 0.0
    total = 0
    code, its = _with_active(inner, jac, v, lo, hi, g, h, lam, mu, active, u)  # 1. the held set
    total += its
    if code == RAW_OPTIMAL:
        add, drop = _check(g, h, u, mu, active)
        if add < 0 and drop < 0:
            return RAW_OPTIMAL, total
    code, its = RAW_INFEASIBLE, 0
    if not _apart(jac, v, lo, hi, g, h):
        code, its = _slacks(inner, jac, v, lo, hi, g, h, lam, mu, active, u)  # 2. identified by slacks
    total += its
    if code == RAW_INFEASIBLE:  # certified for the rows: blocked, or out of the box's reach?
        free = np.zeros(p)
        code, its = _with_active(inner, jac, v, lo, hi, g, h, np.zeros(lam.shape[0]), np.zeros(p), free, u)
        total += its
        return (RAW_BLOCKED if code == RAW_OPTIMAL else RAW_INFEASIBLE), total
    if code != RAW_OPTIMAL:
        return code, total
    for _ in range(p + PASSES):  # then exactly, and 3. corrected should it be off by a row
        code, its = _with_active(inner, jac, v, lo, hi, g, h, lam, mu, active, u)
        total += its
        if code != RAW_OPTIMAL:
            return code, total
        add, drop = _check(g, h, u, mu, active)
        if drop >= 0:
            active[drop] = 0.0
            mu[drop] = 0.0
        elif add >= 0:
            active[add] = 1.0
        else:
            return RAW_OPTIMAL, total
    return RAW_MAX_ITER, total
