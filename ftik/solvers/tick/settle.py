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

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ...layout import constant, get, mat, put, vec
from .._residuals import ACCEPT_TOLERANCE, accept, residuals
from ..exact import OPTIMAL as EXACT_OPTIMAL
from ..exact import TOLERANCE as EXACT_TOLERANCE
from ..exact import dual_newton_kernel
from ..fallback import FEASIBILITY_TOLERANCE, NONFINITE, least_squares_kernel
from .layouts import Ctrl, Out, State

Array = NDArray[np.float64]

#: Settled status codes (``Out.STATUS``). numpy integers, not Python ints: numba types a Python
#: int passed to a compiled function as a literal and compiles that function once per value.
OPTIMAL = constant(0)
INFEASIBLE = constant(1)
FAILED = constant(2)
FALLBACK_OPTIMAL = constant(3)
FALLBACK_FAILED = constant(4)
TIME_LIMIT = constant(5)
#: Status strings of the settled codes (``"optimal"`` for a fallback motion that met ``J u = v``).
STATUS = ("optimal", "infeasible", "failed", "optimal", "failed", "time_limit")

#: Raw codes: what the backend reported (``Out.RAW``).
RAW_OPTIMAL = constant(0)
RAW_INFEASIBLE = constant(1)
RAW_MAX_ITER = constant(2)
RAW_FAILED = constant(3)
RAW_SKIPPED = constant(4)
RAW_DIVERGED = constant(5)
RAW_TIME_LIMIT = constant(6)
#: Newton iteration cap of the degraded mode's damped least squares.
DEGRADED_MAX_ITER = constant(100)
#: Raw status strings, indexed by raw code.
RAW_STATUS = ("optimal", "infeasible", "max_iter", "failed", "skipped", "diverged", "time_limit")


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


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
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


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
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


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _write(out: Array, jac: Array, v: Array, lo: Array, hi: Array, status: int, raw: int) -> None:  # pragma: no cover
    """Residuals of ``out.U`` on the solved problem and the codes."""
    eq, bound, _, _ = residuals(jac, v, lo, hi, vec(out, Out.U))
    put(out, Out.EQUALITY, eq)
    put(out, Out.BOUND, bound)
    put(out, Out.STATUS, float(status))
    put(out, Out.RAW, float(raw))


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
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


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def aim(ctrl: Array, out: Array, vd: Array) -> bool:  # pragma: no cover - compiled
    r"""The degraded mode's task velocity into ``vd`` (m,): the target's feed-forward plus its
    correction capped, per block of three rows (position, then orientation),

    .. math:: c = e \min\left(g, \sqrt{2 a / |e|}, v_{max} / |e|\right)

    with ``e`` the error, ``g`` the target's own gain (``1/dt``, or ``kp``), ``a`` the approach
    acceleration and ``v_max`` the speed cap: an unreachable target is approached at a bounded
    speed, slowing down to stop at it within ``a`` (no overshoot), instead of being re-demanded at
    ``g``. Returns whether no cap was active (then ``vd`` is the target itself, to rounding)."""
    m = vd.shape[0]
    w = vec(ctrl, Ctrl.ROW_WEIGHTS)
    ffw, err = vec(out, Out.FEEDFORWARD), vec(out, Out.ERROR)
    dt, kp = get(ctrl, Ctrl.DT), get(ctrl, Ctrl.KP)
    exact = True
    for block in range(m // 3):
        vmax = get(ctrl, Ctrl.SPEED_LIMIT) if block == 0 else get(ctrl, Ctrl.TURN_LIMIT)
        acc = get(ctrl, Ctrl.APPROACH_ACCEL) if block == 0 else get(ctrl, Ctrl.TURN_ACCEL)
        gain = kp if kp > 0.0 else 1.0 / dt
        s = 0.0
        for r in range(3 * block, 3 * block + 3):
            s += (err[r] / w[r]) ** 2
        e = math.sqrt(s)
        scale = gain
        if e > 0.0:
            scale = min(gain, math.sqrt(2.0 * acc / e), vmax / e)
        if scale < gain:
            exact = False
        for r in range(3 * block, 3 * block + 3):
            vd[r] = ffw[r] + scale * err[r]
    return exact


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def degraded_problem(
    ctrl: Array, jac: Array, v: Array, lo: Array, hi: Array, out: Array
) -> tuple[Array, Array, Array, Array, Array]:  # pragma: no cover - compiled
    r"""The smooth degraded mode's problem on an unreachable tick: the damped least-squares step

    .. math:: \min_u \|u - u_{prev}\|^2 + \|J u - \bar v\|^2 / \mu \quad \text{over the box}

    where the box already holds the acceleration and jerk windows around the previous commands
    (:func:`ftik.solvers.tick.stages.box`) and :math:`\bar v` is the task velocity with its
    correction capped (:func:`aim`). Strictly convex, so its solution is unique and continuous in
    the data: no corner chatter. Damped toward the previous command (a Levenberg-Marquardt step),
    it has no steady-state error where the capped target is reachable: each tick closes the
    fraction :math:`\sigma^2 / (\sigma^2 + \mu)` of the gap along a direction of singular
    value :math:`\sigma` of ``J``, so weakly reachable directions (near a singular pose) move
    slowly. It is a fault-set QP (6) itself, in ``x = (u - u_prev, s)``: :math:`J w - \sqrt\mu\,
    s = \bar v - J u_{prev}` (``s`` free, so always feasible), which the tick's own backend
    solves. ``v`` is the problem as solved (shifted by the repetitive-motion objective if on;
    the cap's change of the task velocity is applied to it).

    Returns ``(jacobian, target, lower, upper)`` of that QP, (m, n + m), (m,), (n + m,), (n + m,),
    and the centre ``u_prev`` (n,) in the solved problem's coordinates."""
    m, n = jac.shape
    mu = get(ctrl, Ctrl.DAMPING)
    rt = math.sqrt(mu)
    vd = np.empty(m)
    aim(ctrl, out, vd)
    task_target = vec(out, Out.TARGET)
    centre = vec(ctrl, Ctrl.U_PREV).copy()
    if get(out, Out.SHIFTED) != 0.0:
        d = vec(out, Out.SHIFT)
        for j in range(n):
            centre[j] += d[j]
    ja = np.zeros((m, n + m))
    rhs = np.empty(m)
    la, ha = np.empty(n + m), np.empty(n + m)
    w0 = np.empty(n)
    bound = 0.0  # |s| at the optimum <= the objective at w0 = clip(0): never active beyond it
    for j in range(n):
        la[j], ha[j] = lo[j] - centre[j], hi[j] - centre[j]
        w0[j] = min(max(0.0, la[j]), ha[j])
        bound += w0[j] * w0[j]
    for i in range(m):
        acc = v[i] + (vd[i] - task_target[i])
        for j in range(n):
            ja[i, j] = jac[i, j]
            acc -= jac[i, j] * centre[j]
        rhs[i] = acc
        res = -acc
        for j in range(n):
            res += jac[i, j] * w0[j]
        bound += res * res / mu
        ja[i, n + i] = -rt
    bound = 2.0 * math.sqrt(bound) + 1.0
    for i in range(m):
        la[n + i], ha[n + i] = -bound, bound
    return ja, rhs, la, ha, centre


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def degraded_answer(
    ctrl: Array, jac: Array, v: Array, lo: Array, hi: Array, out: Array, raw: int, x: Array, solved: bool,
    centre: Array,
) -> int:  # pragma: no cover - compiled
    """Write the degraded tick's command ``u = u_prev + x[:n]`` (``solved``: the backend's
    answer ``x`` of :func:`degraded_problem`; else ``u_prev`` held, clipped into the box) and
    its residuals on the task's own target; the status: ``INFEASIBLE`` when the backend certified
    the QP infeasible (or was not called: ``RAW_SKIPPED``), ``FAILED`` when it failed without a
    certificate."""
    n = jac.shape[1]
    u = vec(out, Out.U)
    for j in range(n):
        u[j] = min(max(centre[j] + (x[j] if solved else 0.0), lo[j]), hi[j])
    if not solved:
        vec(ctrl, Ctrl.DLS_LAMBDA)[:] = 0.0
    put(ctrl, Ctrl.DEGRADED, 1.0)
    put(out, Out.DEGRADED, 1.0)
    eq, _, _, _ = residuals(jac, v, lo, hi, u)
    put(out, Out.SHORTFALL, eq)
    put(out, Out.FALLBACK_RAN, 0.0)
    status = INFEASIBLE if raw == RAW_INFEASIBLE or raw == RAW_SKIPPED else FAILED
    _write(out, jac, v, lo, hi, status, raw)
    return status


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def degrade(ctrl: Array, jac: Array, v: Array, lo: Array, hi: Array, out: Array, raw: int) -> int:  # pragma: no cover
    """The degraded tick with the exact kernel solving :func:`degraded_problem` (ticks of
    backends without a compiled solve, and ``exact``'s); the status."""
    ja, rhs, la, ha, centre = degraded_problem(ctrl, jac, v, lo, hi, out)
    lam = vec(ctrl, Ctrl.DLS_LAMBDA)
    x = np.empty(ja.shape[1])
    code, _ = dual_newton_kernel(ja, rhs, la, ha, lam, x, EXACT_TOLERANCE, DEGRADED_MAX_ITER)
    if code != EXACT_OPTIMAL:
        lam[:] = 0.0
        code, _ = dual_newton_kernel(ja, rhs, la, ha, lam, x, EXACT_TOLERANCE, DEGRADED_MAX_ITER)
    return degraded_answer(ctrl, jac, v, lo, hi, out, raw, x, code == EXACT_OPTIMAL, centre)


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def conclude(
    ctrl: Array, state: Array, jac: Array, v: Array, lo: Array, hi: Array, lam: Array, out: Array, raw: int,
    have_x: bool,
) -> bool:  # pragma: no cover - compiled
    """The settle stage of a controller tick in the smooth degraded mode (the default; the
    least-squares mode's is :func:`settle`): a checked optimum is kept, ends a degraded stretch
    and returns ``True``; anything else drops the warm start and returns ``False``: the tick is
    then degraded (:func:`degraded_problem`), without a least-squares motion to tell whether the
    backend failed on a feasible problem."""
    if raw == RAW_OPTIMAL and have_x:
        eq, bound, ok = accept(jac, v, lo, hi, vec(out, Out.U), ACCEPT_TOLERANCE)
        if ok:
            keep_warm(state, lam)
            put(ctrl, Ctrl.DEGRADED, 0.0)
            put(out, Out.EQUALITY, eq)
            put(out, Out.BOUND, bound)
            put(out, Out.STATUS, float(OPTIMAL))
            put(out, Out.RAW, float(raw))
            return True
    drop_warm(state)
    return False


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def shortcut(ctrl: Array, out: Array) -> bool:  # pragma: no cover - compiled
    """Whether the tick is degraded without calling the backend (the smooth degraded mode's
    shortcut; the least-squares mode's is :func:`skip`): a degraded stretch whose correction is
    still capped (:func:`aim`: the arm is away from the path, ``J u = v`` would re-demand the
    whole error in one tick)."""
    return get(ctrl, Ctrl.DEGRADED) != 0.0 and not aim(ctrl, out, np.empty(vec(out, Out.TARGET).shape[0]))


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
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


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def solved_problem(out: Array) -> tuple[Array, Array, Array, Array]:  # pragma: no cover - compiled
    """The problem a tick's backend solved, from ``out``: ``(jacobian, target, lower, upper)``
    (the shifted ones when ``SHIFTED``)."""
    if get(out, Out.SHIFTED) != 0.0:
        return mat(out, Out.JACOBIAN), vec(out, Out.SHIFTED_TARGET), vec(out, Out.SHIFTED_LOWER), vec(
            out, Out.SHIFTED_UPPER
        )
    return mat(out, Out.JACOBIAN), vec(out, Out.TARGET), vec(out, Out.LOWER), vec(out, Out.UPPER)
