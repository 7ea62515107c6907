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
   feasible problem gives :data:`FAILED` (its answer clipped into the box, or ``clip(0)``).
3. **Infeasible stretches.** After an infeasible tick the next tick tries the fallback first
   (:func:`skip`): if its shortfall certifies the problem infeasible, the backend is not called
   (raw code :data:`RAW_SKIPPED`); else the stretch has ended and the backend solves as usual.

The Python side (:class:`ftik.Solver`) only turns codes into a :class:`ftik.Solution`, applies
a time budget (over budget and not a checked optimum: ``"time_limit"``) and ``strict``.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ...layout import get, mat, put, vec
from .._residuals import ACCEPT_TOLERANCE, accept, residuals
from ..fallback import FEASIBILITY_TOLERANCE, NONFINITE, least_squares_kernel
from .layouts import Out, State

Array = NDArray[np.float64]

#: Settled status codes (``Out.STATUS``).
OPTIMAL = 0
INFEASIBLE = 1
FAILED = 2
FALLBACK_OPTIMAL = 3
FALLBACK_FAILED = 4
TIME_LIMIT = 5
#: Status strings of the settled codes (``"optimal"`` for a fallback motion that met ``J u = v``).
STATUS = ("optimal", "infeasible", "failed", "optimal", "failed", "time_limit")

#: Raw codes: what the backend reported (``Out.RAW``).
RAW_OPTIMAL = 0
RAW_INFEASIBLE = 1
RAW_MAX_ITER = 2
RAW_FAILED = 3
RAW_SKIPPED = 4
RAW_DIVERGED = 5
RAW_TIME_LIMIT = 6
#: Raw status strings, indexed by raw code.
RAW_STATUS = ("optimal", "infeasible", "max_iter", "failed", "skipped", "diverged", "time_limit")


@nb.njit(cache=True, nogil=True)
def warm_start(state: Array, lam: Array) -> bool:  # pragma: no cover - compiled
    """Write the held multiplier into ``lam`` (m,) when one of m rows is held and the backend
    warm-starts, else zeros; whether it did."""
    m = lam.shape[0]
    held = get(state, State.WARM) != 0.0 and get(state, State.HELD_M) == m
    kept = vec(state, State.LAMBDA)
    for r in range(m):
        lam[r] = kept[r] if held else 0.0
    return held


@nb.njit(cache=True, nogil=True)
def keep_warm(state: Array, lam: Array) -> None:  # pragma: no cover - compiled
    """Hold ``lam`` (m,) as the next warm start (when the backend warm-starts)."""
    if get(state, State.WARM) == 0.0:
        put(state, State.HELD_M, 0.0)
        return
    vec(state, State.LAMBDA)[:] = lam
    put(state, State.HELD_M, float(lam.shape[0]))


@nb.njit(cache=True, nogil=True)
def hold(state: Array, lam: Array, ok: bool) -> None:  # pragma: no cover - compiled
    """Keep ``lam`` as the next warm start if ``ok``, else drop the held one."""
    if ok:
        keep_warm(state, lam)
    else:
        drop_warm(state)


@nb.njit(cache=True, nogil=True)
def drop_warm(state: Array) -> None:  # pragma: no cover - compiled
    """Forget the held warm start (the multiplier and a held primal state)."""
    put(state, State.HELD_M, 0.0)
    put(state, State.HELD_U, 0.0)


@nb.njit(cache=True, nogil=True)
def _fallback(
    state: Array, jac: Array, v: Array, lo: Array, hi: Array, out: Array
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The least-squares fallback into ``out.FALLBACK_U``, warm from the state's last one;
    returns ``(shortfall, max|v|)`` (shortfall NaN: the fallback itself failed)."""
    m = jac.shape[0]
    u_ls = vec(out, Out.FALLBACK_U)
    warm = get(state, State.FB_VALID) != 0.0
    fb_lam = vec(state, State.FB_LAMBDA)[:m]
    code, shortfall = least_squares_kernel(
        jac, v, lo, hi, vec(state, State.FB_STATUS), vec(state, State.FB_X), fb_lam, u_ls, warm
    )
    put(state, State.FB_VALID, 0.0 if code == NONFINITE else 1.0)
    put(out, Out.FALLBACK_RAN, 1.0)
    put(out, Out.SHORTFALL, shortfall)
    _, _, vmax, _ = residuals(jac, v, lo, hi, u_ls)
    return shortfall, vmax


@nb.njit(cache=True, nogil=True)
def skip(state: Array, jac: Array, v: Array, lo: Array, hi: Array, out: Array) -> bool:  # pragma: no cover
    """Inside an infeasible stretch (the last tick was infeasible), the fallback first: when its
    shortfall certifies this problem infeasible too, settle the tick with it (raw code
    :data:`RAW_SKIPPED`, the backend is not called) and return ``True``; else end the stretch
    and return ``False``."""
    if get(state, State.STRETCH) == 0.0:
        return False
    shortfall, vmax = _fallback(state, jac, v, lo, hi, out)
    if shortfall == shortfall and shortfall > FEASIBILITY_TOLERANCE * (1.0 + vmax):
        vec(out, Out.U)[:] = vec(out, Out.FALLBACK_U)
        drop_warm(state)
        _write(out, jac, v, lo, hi, INFEASIBLE, RAW_SKIPPED)
        return True
    put(state, State.STRETCH, 0.0)
    put(out, Out.FALLBACK_RAN, 0.0)  # recomputed (warm, the same) if the backend fails
    return False


@nb.njit(cache=True, nogil=True)
def _write(out: Array, jac: Array, v: Array, lo: Array, hi: Array, status: int, raw: int) -> None:  # pragma: no cover
    """Residuals of ``out.U`` on the solved problem and the codes."""
    eq, bound, _, _ = residuals(jac, v, lo, hi, vec(out, Out.U))
    put(out, Out.EQUALITY, eq)
    put(out, Out.BOUND, bound)
    put(out, Out.STATUS, float(status))
    put(out, Out.RAW, float(raw))


@nb.njit(cache=True, nogil=True)
def settle(
    state: Array, jac: Array, v: Array, lo: Array, hi: Array, lam: Array, out: Array, raw: int, have_x: bool
) -> int:  # pragma: no cover - compiled
    """Steps 1-2 of the module doc for the backend's answer in ``out.U`` (``have_x``: it gave
    one) with multiplier ``lam`` and raw code ``raw``; returns the settled status code."""
    u = vec(out, Out.U)
    if raw == RAW_OPTIMAL and have_x:
        eq, bound, ok = accept(jac, v, lo, hi, u, ACCEPT_TOLERANCE)
        if ok:
            keep_warm(state, lam)
            put(state, State.STRETCH, 0.0)
            put(out, Out.EQUALITY, eq)
            put(out, Out.BOUND, bound)
            put(out, Out.STATUS, float(OPTIMAL))
            put(out, Out.RAW, float(raw))
            return OPTIMAL
    drop_warm(state)
    shortfall, vmax = _fallback(state, jac, v, lo, hi, out)
    u_ls = vec(out, Out.FALLBACK_U)
    if shortfall != shortfall:  # NaN: the fallback itself failed
        status = FALLBACK_FAILED
    elif shortfall > FEASIBILITY_TOLERANCE * (1.0 + vmax):
        status = INFEASIBLE
    elif raw == RAW_INFEASIBLE:
        status = FALLBACK_OPTIMAL  # the backend's own tolerance is tighter than ftik's
    else:
        status = FAILED
    put(state, State.STRETCH, 1.0 if status == INFEASIBLE else 0.0)
    if status == INFEASIBLE or status == FALLBACK_OPTIMAL:
        u[:] = u_ls
    else:  # the backend's answer (or nothing) clipped into the box
        for j in range(u.shape[0]):
            x = u[j] if have_x and np.isfinite(u[j]) else 0.0
            u[j] = min(max(x, lo[j]), hi[j])
    _write(out, jac, v, lo, hi, status, raw)
    return status


@nb.njit(cache=True, nogil=True)
def over_budget(jac: Array, v: Array, lo: Array, hi: Array, out: Array) -> bool:  # pragma: no cover - compiled
    """A solve that ran over its time budget without a checked optimum: where the problem was
    feasible (the backend failed on it) the fallback motion, which meets ``J u = v`` to the
    feasibility tolerance, is the answer, with status :data:`TIME_LIMIT`; whether that applied
    (an infeasible problem keeps its fallback, a failed fallback its status)."""
    if get(out, Out.STATUS) != FAILED or get(out, Out.FALLBACK_RAN) == 0.0:
        return False
    vec(out, Out.U)[:] = vec(out, Out.FALLBACK_U)
    _write(out, jac, v, lo, hi, TIME_LIMIT, int(get(out, Out.RAW)))
    return True


@nb.njit(cache=True, nogil=True)
def solved_problem(out: Array) -> tuple[Array, Array, Array, Array]:  # pragma: no cover - compiled
    """The problem a tick's backend solved, from ``out``: ``(jacobian, target, lower, upper)``
    (the shifted ones when ``SHIFTED``)."""
    if get(out, Out.SHIFTED) != 0.0:
        return mat(out, Out.JACOBIAN), vec(out, Out.SHIFTED_TARGET), vec(out, Out.SHIFTED_LOWER), vec(
            out, Out.SHIFTED_UPPER
        )
    return mat(out, Out.JACOBIAN), vec(out, Out.TARGET), vec(out, Out.LOWER), vec(out, Out.UPPER)
