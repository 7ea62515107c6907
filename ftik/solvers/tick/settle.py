r"""The settle stage: what ftik does with a backend's answer, compiled, the one policy.

Every solve, whether a controller tick (:mod:`ftik.solvers.tick.stages`) or one
:meth:`ftik.Solver.solve`, ends here, with the backend's answer ``u`` written into the tick's
array (:class:`~ftik.solvers.tick.layouts.Out`) and its raw code:

1. **Acceptance.** An ``optimal`` answer is checked, not trusted: finite, ``max|J u - v| <=``
   :data:`~ftik.solvers._residuals.ACCEPT_TOLERANCE` ``(1 + max|v|)`` and inside the box to the
   same tolerance. A checked optimum keeps its multiplier as the next warm start.
2. **Fallback.** Anything else drops the warm start and computes the least-squares-feasible
   motion (:func:`ftik.solvers.fallback.least_squares_kernel`: min :math:`\|J u - v\|^2` over
   the box, then min :math:`\|u\|^2`), warm-started from the last fallback. Its shortfall
   decides: beyond :data:`~ftik.solvers.fallback.FEASIBILITY_TOLERANCE` ``(1 + max|v|)`` the
   problem is infeasible and the fallback motion is the answer (:data:`INFEASIBLE`); within
   it, a backend that claimed "infeasible" was wrong by its own tighter tolerance and the
   fallback motion is the optimum (:data:`FALLBACK_OPTIMAL`); a backend that failed on a
   feasible problem gives :data:`FAILED`, with the fallback motion as its ``u`` (in the box and
   the rows, meeting ``J u = v`` to the feasibility tolerance, though not certified as the
   minimum norm: a controller tick then asks :func:`rescue` for the optimum). Only where the
   fallback failed too (non-finite data) is ``u`` the backend's answer clipped into the box, or
   ``clip(0)``.
3. **Infeasible stretches.** After an infeasible tick the next tick tries the fallback first
   (:func:`skip`): if its shortfall certifies the problem infeasible, the backend is not called
   (raw code :data:`RAW_SKIPPED`); else the stretch has ended and the backend solves as usual.

Every function takes the problem as a record (:mod:`ftik.problem`). With inequality rows the
acceptance check also requires ``max(G u - h, 0)`` within the tolerance, and the fallback is
the rows' least squares (:func:`ftik.solvers.rows.least_squares_rows`). The smooth degraded mode,
which replaces the fallback on a controller tick by default, is :mod:`ftik.solvers.tick.degraded`.
The codes are :mod:`ftik.solvers.status`'s.

The Python side (:class:`ftik.Solver`) only turns codes into a :class:`ftik.Solution`, applies
a time budget (over budget and not a checked optimum: ``"time_limit"``) and ``strict``.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ...layout import constant, get, put, vec
from ...problem import row_violation, rows, task
from .._residuals import ACCEPT_TOLERANCE, accept, residuals
from ..damped import damped_problem, damped_solve
from ..exact import TOLERANCE as EXACT_TOLERANCE
from ..fallback import FEASIBILITY_TOLERANCE, NONFINITE, least_squares_kernel
from ..rows import EXACT, MAX_ITER, active_set, inner_solver
from ..status import (
    BLOCKED,
    FAILED,
    FALLBACK_FAILED,
    FALLBACK_OPTIMAL,
    INFEASIBLE,
    OPTIMAL,
    RAW_BLOCKED,
    RAW_DIVERGED,
    RAW_FAILED,
    RAW_INFEASIBLE,
    RAW_MAX_ITER,
    RAW_OPTIMAL,
    RAW_SKIPPED,
    RAW_STATUS,
    RAW_TIME_LIMIT,
    STATUS,
    TIME_LIMIT,
)
from ..violation import MAX_ITER as VIOLATION_MAX_ITER
from ..violation import TASK_WEIGHT, apart_by, least_violation
from .layouts import EXACT_BACKEND, Out, State

__all__ = [
    "BLOCKED", "FAILED", "FALLBACK_FAILED", "FALLBACK_OPTIMAL", "INFEASIBLE", "LS_DAMPING", "OPTIMAL", "RAW_DIVERGED",
    "RAW_FAILED", "RAW_INFEASIBLE", "RAW_MAX_ITER", "RAW_OPTIMAL", "RAW_SKIPPED", "RAW_STATUS", "RAW_TIME_LIMIT",
    "STATUS", "TIME_LIMIT", "accept_answer", "drop_warm", "hold", "keep_warm", "over_budget", "rescue", "settle",
    "rows_step", "settle_tick_answer", "skip", "warm_start", "write_residuals",
]  # fmt: skip

Array = NDArray[np.float64]

#: With inequality rows, the fallback's damping ``mu`` (:mod:`ftik.solvers.damped`)
#: [m^2/rad^2]: its residual on a feasible problem, ``mu |lambda|``, stays far below
#: :data:`~ftik.solvers.fallback.FEASIBILITY_TOLERANCE` for multipliers up to ~1e4.
LS_DAMPING = 1e-14
#: Newton iteration cap of :func:`rescue`'s exact solve.
RESCUE_MAX_ITER = constant(100)


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def warm_start(state: Array, lam: Array) -> bool:  # pragma: no cover - compiled
    """Write the held multiplier into ``lam`` (m,) when one of m rows is held and the backend
    warm-starts, else zeros; whether it did."""
    m = lam.shape[0]
    held = get(state, State.WARM) != 0.0 and get(state, State.HELD_M) == m
    kept = vec(state, State.LAMBDA)
    for r in range(m):
        lam[r] = kept[r] if held else 0.0
    return held


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def keep_warm(state: Array, lam: Array) -> None:  # pragma: no cover - compiled
    """Hold ``lam`` (m,) as the next warm start (when the backend warm-starts)."""
    if get(state, State.WARM) == 0.0:
        put(state, State.HELD_M, 0.0)
        return
    vec(state, State.LAMBDA)[:] = lam
    put(state, State.HELD_M, float(lam.shape[0]))


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def hold(state: Array, lam: Array, ok: bool) -> None:  # pragma: no cover - compiled
    """Keep ``lam`` as the next warm start if ``ok``, else drop the held one."""
    if ok:
        keep_warm(state, lam)
    else:
        drop_warm(state)


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def drop_warm(state: Array) -> None:  # pragma: no cover - compiled
    """Forget the held warm start (the multiplier and a held primal state)."""
    put(state, State.HELD_M, 0.0)
    put(state, State.HELD_U, 0.0)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _fallback(state: Array, prob: Array, out: Array) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """The least-squares fallback into ``out.FALLBACK_U``, warm from the state's last one;
    returns ``(shortfall, max|v|, shortfall in the box alone)`` (shortfall NaN: the fallback
    itself failed). Without rows the lexicographic least squares of
    :func:`ftik.solvers.fallback.least_squares_kernel`; with rows the damped least squares inside
    the box and the rows (:mod:`ftik.solvers.damped`, damping :data:`LS_DAMPING`), the rows hard
    (where the box and the rows have no common point, their least violation, the task deciding
    among those points: :mod:`ftik.solvers.violation`), and the box alone's shortfall tells a
    blocked problem from an unreachable one."""
    jac, v, lo, hi = task(prob)
    m, n = jac.shape
    u_ls = vec(out, Out.FALLBACK_U)
    warm = get(state, State.FB_VALID) != 0.0
    fb_lam = vec(state, State.FB_LAMBDA)[:m]
    code, shortfall = least_squares_kernel(
        jac, v, lo, hi, vec(state, State.FB_STATUS), vec(state, State.FB_X), fb_lam, u_ls, warm
    )
    put(state, State.FB_VALID, 0.0 if code == NONFINITE else 1.0)
    put(out, Out.FALLBACK_RAN, 1.0)
    box_shortfall = shortfall
    g, h = rows(prob)
    if g.shape[0] and shortfall == shortfall:
        ja, la, ha = damped_problem(jac, v, lo, hi, LS_DAMPING)
        lam, mu, act = vec(state, State.FB_DLS), vec(state, State.FB_MU), vec(state, State.FB_ACTIVE)
        # Lexicographic: the rows hard (the task alone gives way); where the box and the rows
        # have no common point the rows give way by their least violation, the task deciding
        # among those points (ftik.solvers.violation)
        ga = np.zeros((g.shape[0], ja.shape[1]))
        ga[:, :n] = g
        x = np.empty(ja.shape[1])
        w = u_ls.copy()
        f, _, _ = least_violation(g, h, lo, hi, w, VIOLATION_MAX_ITER, np.zeros((0, n)), np.zeros(0), 0.0, 0.0)
        if f > 0.0:
            least_violation(g, h, lo, hi, w, VIOLATION_MAX_ITER, jac, v, TASK_WEIGHT * LS_DAMPING, TASK_WEIGHT)
            u_ls[:] = w
        else:
            ok, _ = damped_solve(EXACT_BACKEND, ja, v, la, ha, ga, h, lam, mu, act, x)
            u_ls[:] = x[:n] if ok else w  # (w meets the rows and the box)
        shortfall, _, _, _ = residuals(jac, v, lo, hi, u_ls)
    put(out, Out.SHORTFALL, shortfall)
    _, _, vmax, _ = residuals(jac, v, lo, hi, u_ls)
    return shortfall, vmax, box_shortfall


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _verdict(shortfall: float, vmax: float, box_shortfall: float) -> int:  # pragma: no cover - compiled
    """:data:`INFEASIBLE`, :data:`BLOCKED` or :data:`OPTIMAL` (the fallback met the task) by
    the shortfalls of :func:`_fallback`, :data:`FALLBACK_FAILED` when it failed."""
    tol = FEASIBILITY_TOLERANCE * (1.0 + vmax)
    if shortfall != shortfall:
        return FALLBACK_FAILED
    if shortfall <= tol:
        return OPTIMAL
    return BLOCKED if box_shortfall <= tol else INFEASIBLE


@nb.njit(cache=True, error_model="numpy", nogil=True)
def skip(state: Array, prob: Array, out: Array) -> bool:  # pragma: no cover - compiled
    """Inside an infeasible stretch (the last tick was infeasible), the fallback first: when its
    shortfall certifies this problem infeasible too, settle the tick with it (raw code
    :data:`RAW_SKIPPED`, the backend is not called) and return ``True``; else end the stretch
    and return ``False``."""
    if get(state, State.STRETCH) == 0.0:
        return False
    shortfall, vmax, box_shortfall = _fallback(state, prob, out)
    verdict = _verdict(shortfall, vmax, box_shortfall)
    if verdict == INFEASIBLE or verdict == BLOCKED:
        vec(out, Out.U)[:] = vec(out, Out.FALLBACK_U)
        drop_warm(state)
        write_residuals(out, prob, verdict, RAW_SKIPPED)
        return True
    put(state, State.STRETCH, 0.0)
    put(out, Out.FALLBACK_RAN, 0.0)  # recomputed (warm, the same) if the backend fails
    return False


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def write_residuals(out: Array, prob: Array, status: int, raw: int) -> None:  # pragma: no cover - compiled
    """Residuals of ``out.U`` on the solved problem ``prob`` and the codes."""
    jac, v, lo, hi = task(prob)
    u = vec(out, Out.U)
    eq, bound, _, _ = residuals(jac, v, lo, hi, u)
    put(out, Out.EQUALITY, eq)
    put(out, Out.BOUND, bound)
    put(out, Out.ROW_VIOLATION, row_violation(prob, u))
    put(out, Out.STATUS, float(status))
    put(out, Out.RAW, float(raw))


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def accept_answer(prob: Array, out: Array) -> bool:  # pragma: no cover - compiled
    """The acceptance check of a backend's ``optimal`` answer ``out.U`` (module doc, step 1);
    when it passes, its residuals and the codes are written and ``True`` returned."""
    jac, v, lo, hi = task(prob)
    u = vec(out, Out.U)
    eq, bound, ok = accept(jac, v, lo, hi, u, ACCEPT_TOLERANCE)
    rows = row_violation(prob, u)
    if not (ok and rows <= ACCEPT_TOLERANCE):
        return False
    put(out, Out.EQUALITY, eq)
    put(out, Out.BOUND, bound)
    put(out, Out.ROW_VIOLATION, rows)
    put(out, Out.STATUS, float(OPTIMAL))
    put(out, Out.RAW, float(RAW_OPTIMAL))
    return True


@nb.njit(cache=True, error_model="numpy", nogil=True)
def settle(state: Array, prob: Array, out: Array, raw: int, have_x: bool) -> int:  # pragma: no cover - compiled
    """Steps 1-2 of the module doc for the backend's answer in ``out.U`` (``have_x``: it gave
    one) with multiplier ``out.DUAL`` and raw code ``raw``; returns the settled status code."""
    u = vec(out, Out.U)
    if raw == RAW_OPTIMAL and have_x and accept_answer(prob, out):
        keep_warm(state, vec(out, Out.DUAL))
        put(state, State.STRETCH, 0.0)
        return OPTIMAL
    drop_warm(state)
    shortfall, vmax, box_shortfall = _fallback(state, prob, out)
    status = _verdict(shortfall, vmax, box_shortfall)
    if status == OPTIMAL:  # the problem is feasible: the backend was wrong or failed
        status = FALLBACK_OPTIMAL if raw == RAW_INFEASIBLE else FAILED  # (its tolerance is tighter)
    put(state, State.STRETCH, 1.0 if status == INFEASIBLE or status == BLOCKED else 0.0)
    lo, hi = task(prob)[2:]
    if status != FALLBACK_FAILED:  # (a failed backend's answer clipped into the box misses the
        u[:] = vec(out, Out.FALLBACK_U)  # task and may cross a row: the fallback meets both)
    else:  # the fallback failed too (non-finite data): the backend's answer (or nothing) clipped
        for j in range(u.shape[0]):
            x = u[j] if have_x and np.isfinite(u[j]) else 0.0
            u[j] = min(max(x, lo[j]), hi[j])
    write_residuals(out, prob, status, raw)
    return status


@nb.njit(cache=True, error_model="numpy", nogil=True)
def rescue(prob: Array, out: Array, raw: int) -> int:  # pragma: no cover - compiled
    """A controller tick whose backend failed without a certificate (an iteration cap, a
    numerical failure, an "optimal" the check rejected): ``exact``'s kernel solves the same
    problem cold (rows by the active set). When that is a checked optimum it is the tick's
    answer (``U``, ``DUAL``, ``DUAL_ROWS``; status :data:`FALLBACK_OPTIMAL`, the backend's raw
    code kept) and :data:`RAW_OPTIMAL` is returned; else ``exact``'s raw code, its certificate
    (infeasible, blocked) for the degraded mode to act on, ``U`` untouched."""
    jac, v, lo, hi = task(prob)
    g, h = rows(prob)
    m, n = jac.shape
    p = g.shape[0]
    u, lam, mu = np.empty(n), np.zeros(m), np.zeros(p)
    active = np.zeros(p)
    code, _ = active_set(inner_solver(EXACT, EXACT_TOLERANCE, RESCUE_MAX_ITER, 1.0, False), jac, v, lo, hi, g, h,
                         lam, mu, active, u)  # fmt: skip
    if code != RAW_OPTIMAL:
        return code
    keep = vec(out, Out.U).copy()
    vec(out, Out.U)[:] = u
    if not accept_answer(prob, out):
        vec(out, Out.U)[:] = keep
        return RAW_FAILED
    vec(out, Out.DUAL)[:] = lam
    vec(out, Out.DUAL_ROWS)[:] = mu
    put(out, Out.STATUS, float(FALLBACK_OPTIMAL))
    put(out, Out.RAW, float(raw))
    return RAW_OPTIMAL


@nb.njit(cache=True, error_model="numpy", nogil=True)
def settle_tick_answer(state: Array, prob: Array, out: Array, raw: int, have_x: bool) -> int:  # pragma: no cover
    r""":func:`settle` for a controller tick of the least-squares mode: a backend that failed on
    a feasible problem is :func:`rescue`\ d (its answer is not clipped into the box and sent)."""
    status = settle(state, prob, out, raw, have_x)
    if status == FAILED and rescue(prob, out, raw) == RAW_OPTIMAL:
        return FALLBACK_OPTIMAL
    return status


@nb.njit(cache=True, error_model="numpy", nogil=True)
def over_budget(prob: Array, out: Array) -> bool:  # pragma: no cover - compiled
    """A solve that ran over its time budget without a checked optimum: where the problem was
    feasible (the backend failed on it) the fallback motion, which meets ``J u = v`` to the
    feasibility tolerance, is the answer, with status :data:`TIME_LIMIT`; whether that applied
    (an infeasible problem keeps its fallback, a failed fallback its status)."""
    if get(out, Out.STATUS) != FAILED or get(out, Out.FALLBACK_RAN) == 0.0:
        return False
    vec(out, Out.U)[:] = vec(out, Out.FALLBACK_U)
    write_residuals(out, prob, TIME_LIMIT, int(get(out, Out.RAW)))
    return True


@nb.njit(cache=True, error_model="numpy", nogil=True)
def rows_step(inner: Array, prob: Array, state: Array, out: Array) -> tuple[int, int, bool]:  # pragma: no cover
    """A compiled backend's solve of a record with rows: :func:`ftik.solvers.rows.active_set`
    around its ``inner`` solver (:func:`ftik.solvers.rows.inner_solver`), warm from the state's
    held multipliers and active set (when a multiplier is held at all, :func:`warm_start`), with
    a cold retry when a warm start does not end optimal (not after one that used the inner
    solver's whole iteration cap: a hard problem, which the degraded mode answers). A cold solve
    first checks that the box
    and the rows meet at all (:func:`ftik.solvers.violation.least_violation` from 0, its Newton
    steps counted as iterations): where they certainly do not (an arm inside an obstacle) it
    returns ``RAW_BLOCKED`` (``RAW_INFEASIBLE`` if the box alone cannot meet the task either)
    without running the active set. Writes ``out``'s ``U``, ``DUAL``,
    ``DUAL_ROWS`` and, on an optimum, the state's ``LAMBDA_ROWS`` (the active set is kept in
    place); returns ``(code, iterations, warm)``."""
    jac, v, lo, hi = task(prob)
    g, h = rows(prob)
    n = jac.shape[1]
    u, lam, mu = vec(out, Out.U), vec(out, Out.DUAL), vec(out, Out.DUAL_ROWS)
    active = vec(state, State.ACTIVE)
    warm = warm_start(state, lam)
    code, it = RAW_FAILED, 0
    if warm:
        mu[:] = vec(state, State.LAMBDA_ROWS)
        code, it = active_set(inner, jac, v, lo, hi, g, h, lam, mu, active, u)
    capped = warm and it >= int(inner[MAX_ITER])  # a hard problem, not a stale start: no cold retry
    if not warm or (code != RAW_OPTIMAL and code != RAW_BLOCKED and not capped):
        # cold (a first tick, one after a degraded tick, or a stale warm start): first whether
        # the box and the rows meet at all (an arm inside an obstacle); where they certainly do
        # not, no active set can solve the problem, and the box alone tells blocked from
        # unreachable
        lam[:] = 0.0
        mu[:] = 0.0
        active[:] = 0.0
        w = np.zeros(n)
        f, steps, converged = least_violation(g, h, lo, hi, w, VIOLATION_MAX_ITER, np.zeros((0, n)), np.zeros(0), 0.0,
                                              0.0)  # fmt: skip
        it += steps
        if f > 0.0 and converged and apart_by(g, h, w):
            code, again = active_set(inner, jac, v, lo, hi, g[:0], h[:0], lam, mu[:0], active[:0], u)
            return (RAW_BLOCKED if code == RAW_OPTIMAL else RAW_INFEASIBLE), it + again, warm
        code, again = active_set(inner, jac, v, lo, hi, g, h, lam, mu, active, u)
        it += again
    if code == RAW_OPTIMAL:
        vec(state, State.LAMBDA_ROWS)[:] = mu
    return code, it, warm
