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
from ..dual_newton_core import ldl_solve
from ..exact import OPTIMAL as EXACT_OPTIMAL
from ..exact import TOLERANCE as EXACT_TOLERANCE
from ..exact import dual_newton_kernel
from ..fallback import FEASIBILITY_TOLERANCE, NONFINITE, least_squares_kernel
from .layouts import Ctrl, Out, State
from .stages import robot_window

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
#: The degraded mode's damping grows below this smallest singular value of ``J`` [m/rad]
#: (:func:`degraded_problem`), and never falls below ``MIN_DAMPING`` [m^2/rad^2].
SINGULAR_SIGMA = 0.07
MIN_DAMPING = 1e-8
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


@nb.njit(cache=True, error_model="numpy", nogil=True)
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


@nb.njit(cache=True, error_model="numpy", nogil=True)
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


@nb.njit(cache=True, error_model="numpy", nogil=True)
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


@nb.njit(cache=True, error_model="numpy", nogil=True)
def aim(ctrl: Array, out: Array, vd: Array, jac: Array, lo: Array, hi: Array) -> bool:  # pragma: no cover
    r"""The degraded mode's task velocity into ``vd`` (m,): the target's feed-forward plus a
    capped correction, per block of three rows (position, then orientation). Where the whole
    error ``e`` can be closed at the target's own gain ``g`` (``1/dt``, or ``kp``) within the caps
    (:math:`g |e| \le \min(\sqrt{2 a |e|}, v_{max})`) the target is kept as it is; otherwise the
    correction is

    .. math:: c = p \min\left(g, \sqrt{2 a / |p|}, v_{max} / |p|\right), \qquad
              p = J_F J_F^T (J_F J_F^T + \mu I)^{-1} e,

    the part of the error the arm can act on at this pose (``p -> 0`` at the best reachable
    point, where ``e`` is orthogonal to what ``J`` reaches), approached at no more than ``v_max``
    and slowing down to stop at it within the acceleration ``a``: an unreachable target is
    neither re-demanded at ``g`` nor pushed against (which made the arm swing about the best
    reachable point). Returns whether no cap was active."""
    m = jac.shape[0]
    w = vec(ctrl, Ctrl.ROW_WEIGHTS)
    ffw, err = vec(out, Out.FEEDFORWARD), vec(out, Out.ERROR)
    dt, kp = get(ctrl, Ctrl.DT), get(ctrl, Ctrl.KP)
    gain = kp if kp > 0.0 else 1.0 / dt
    exact = True
    for block in range(m // 3):
        vmax, acc = _caps(ctrl, block)
        e = _block_norm(err, w, block)
        if gain * e > min(math.sqrt(2.0 * acc * e), vmax):
            exact = False
    if exact:
        for r in range(m):
            vd[r] = ffw[r] + gain * err[r]
        return True
    # p = J_F J_F^T (J_F J_F^T + mu I)^-1 e (F: the joints free to move); mu > 0, so the (m, m)
    # matrix is positive definite (a non-finite one leaves p = 0: the feed-forward alone)
    gram = _free_gram(jac, lo, hi)
    damped = gram.copy()
    for a in range(m):
        damped[a, a] += get(ctrl, Ctrl.DAMPING)
    y = np.empty(m)
    if not ldl_solve(damped, err, y):
        y[:] = 0.0
    p = np.zeros(m)
    for a in range(m):
        for b in range(m):
            p[a] += gram[a, b] * y[b]
    for block in range(m // 3):
        vmax, acc = _caps(ctrl, block)
        e = _block_norm(p, w, block)
        scale = min(gain, math.sqrt(2.0 * acc / e), vmax / e) if e > 0.0 else gain
        for r in range(3 * block, 3 * block + 3):
            vd[r] = ffw[r] + scale * p[r]
    return False


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _caps(ctrl: Array, block: int) -> tuple[float, float]:  # pragma: no cover - compiled
    """The degraded mode's speed [m/s or rad/s] and acceleration caps of a block of three task
    rows: position (block 0), then orientation."""
    if block == 0:
        return get(ctrl, Ctrl.SPEED_LIMIT), get(ctrl, Ctrl.APPROACH_ACCEL)
    return get(ctrl, Ctrl.TURN_LIMIT), get(ctrl, Ctrl.TURN_ACCEL)


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _block_norm(x: Array, w: Array, block: int) -> float:  # pragma: no cover - compiled
    """``|x / w|`` over the three task rows of ``block`` (the rows' weights undone)."""
    s = 0.0
    for r in range(3 * block, 3 * block + 3):
        s += (x[r] / w[r]) ** 2
    return math.sqrt(s)


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _free_gram(jac: Array, lo: Array, hi: Array) -> Array:  # pragma: no cover - compiled
    """``J_F J_F^T`` (m, m) over the joints with ``lo < hi``."""
    m, n = jac.shape
    g = np.zeros((m, m))
    for j in range(n):
        if lo[j] < hi[j]:
            for a in range(m):
                for b in range(m):
                    g[a, b] += jac[a, j] * jac[b, j]
    return g


@nb.njit(cache=True, error_model="numpy", nogil=True)
def min_singular2(jac: Array, lo: Array, hi: Array) -> float:  # pragma: no cover - compiled
    """The smallest eigenvalue of ``J_F J_F^T`` (m, m), ``F`` the joints the box lets move
    (``lo < hi``; a locked joint's column does not count): the square of the free Jacobian's
    smallest singular value [m^2/rad^2] (closed form for three rows, LAPACK otherwise)."""
    g = _free_gram(jac, lo, hi)
    m = g.shape[0]
    if m != 3:
        return max(0.0, np.linalg.eigvalsh(g)[0])
    # symmetric 3x3: the trigonometric method
    p1 = g[0, 1] ** 2 + g[0, 2] ** 2 + g[1, 2] ** 2
    q = (g[0, 0] + g[1, 1] + g[2, 2]) / 3.0
    p2 = (g[0, 0] - q) ** 2 + (g[1, 1] - q) ** 2 + (g[2, 2] - q) ** 2 + 2.0 * p1
    if p2 <= 1e-300:
        return max(0.0, q)
    p = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (g[0, 0] - q) / p, (g[1, 1] - q) / p, (g[2, 2] - q) / p
    b01, b02, b12 = g[0, 1] / p, g[0, 2] / p, g[1, 2] / p
    det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
    r = min(1.0, max(-1.0, 0.5 * det))
    return max(0.0, q + 2.0 * p * math.cos(math.acos(r) / 3.0 + 2.0 * math.pi / 3.0))


@nb.njit(cache=True, error_model="numpy", nogil=True)
def degraded_problem(
    ctrl: Array, jac: Array, v: Array, lo: Array, hi: Array, out: Array
) -> tuple[Array, Array, Array, Array, Array]:  # pragma: no cover - compiled
    r"""The smooth degraded mode's problem on an unreachable tick: the damped least-squares motion

    .. math:: \min_u \|u\|^2 + \|J u - \bar v\|^2 / \mu(J) \quad \text{over the box}

    where the box already holds the acceleration and jerk windows around the previous commands
    (:func:`ftik.solvers.tick.stages.box`) and :math:`\bar v` is the task velocity with its
    correction capped (:func:`aim`). Strictly convex, so its solution is unique and continuous in
    the data: no corner chatter. The damping grows only near a singular pose,
    :math:`\mu(J) = \mu_0 \max(0, 1 - \sigma_{min}^2 / \sigma_0^2) + \mu_{min}` with
    :math:`\sigma_{min}` the smallest singular value of ``J`` (Chiaverini's variable damping,
    :data:`SINGULAR_SIGMA` = :math:`\sigma_0`): away from singularities the motion tracks the
    capped target with no steady-state error, near one the joint velocities stay bounded (about
    :math:`|\bar v| / (2 \sqrt{\mu_0})`) instead of swinging through it. It is a fault-set
    QP (6) itself, in ``x = (u, s)``: :math:`J u - \sqrt\mu\, s = \bar v` (``s`` free, so
    always feasible), which the tick's own backend solves. ``v`` is the problem as solved
    (shifted by the repetitive-motion objective if on; the cap's change of the task velocity is
    applied to it).

    Returns ``(jacobian, target, lower, upper)`` of that QP, (m, n + m), (m,), (n + m,), (n + m,),
    and the centre (zeros: ``u`` is ``x[:n]``)."""
    m, n = jac.shape
    mu = get(ctrl, Ctrl.DAMPING) * max(0.0, 1.0 - min_singular2(jac, lo, hi) / SINGULAR_SIGMA**2) + MIN_DAMPING
    rt = math.sqrt(mu)
    vd = np.empty(m)
    aim(ctrl, out, vd, jac, lo, hi)
    task_target = vec(out, Out.TARGET)
    centre = np.zeros(n)
    if get(ctrl, Ctrl.DEGRADED) == 0.0 and get(ctrl, Ctrl.RECOVER) == 0.0:
        # the first degraded tick: its box was built without the windows, add them (in the task's
        # coordinates, as the box stage does)
        shifted = get(out, Out.SHIFTED) != 0.0
        d = vec(out, Out.SHIFT)
        lo, hi = lo.copy(), hi.copy()
        if shifted:
            for j in range(n):
                lo[j] -= d[j]
                hi[j] -= d[j]
        robot_window(ctrl, lo, hi)
        if shifted:
            for j in range(n):
                lo[j] += d[j]
                hi[j] += d[j]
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


@nb.njit(cache=True, error_model="numpy", nogil=True)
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
    put(ctrl, Ctrl.RECOVER, 0.0)
    put(out, Out.DEGRADED, 1.0)
    eq, _, _, _ = residuals(jac, v, lo, hi, u)
    put(out, Out.SHORTFALL, eq)
    put(out, Out.FALLBACK_RAN, 0.0)
    status = INFEASIBLE if raw == RAW_INFEASIBLE or raw == RAW_SKIPPED else FAILED
    _write(out, jac, v, lo, hi, status, raw)
    return status


@nb.njit(cache=True, error_model="numpy", nogil=True)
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


@nb.njit(cache=True, error_model="numpy", nogil=True)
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
            if get(ctrl, Ctrl.DEGRADED) != 0.0:  # reachable again: the windows stay until unneeded
                put(ctrl, Ctrl.DEGRADED, 0.0)
                put(ctrl, Ctrl.RECOVER, 1.0)
            put(out, Out.EQUALITY, eq)
            put(out, Out.BOUND, bound)
            put(out, Out.STATUS, float(OPTIMAL))
            put(out, Out.RAW, float(raw))
            return True
    drop_warm(state)
    return False


@nb.njit(cache=True, error_model="numpy", nogil=True)
def shortcut(ctrl: Array, out: Array) -> bool:  # pragma: no cover - compiled
    """Whether the tick is degraded without calling the backend (the smooth degraded mode's
    shortcut; the least-squares mode's is :func:`skip`): a degraded stretch whose correction is
    still capped (:func:`aim`: the arm is away from the path, ``J u = v`` would re-demand the
    whole error in one tick)."""
    jac = mat(out, Out.JACOBIAN)
    degraded = get(ctrl, Ctrl.DEGRADED) != 0.0
    return degraded and not aim(ctrl, out, np.empty(jac.shape[0]), jac, vec(out, Out.LOWER), vec(out, Out.UPPER))


@nb.njit(cache=True, error_model="numpy", nogil=True)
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
