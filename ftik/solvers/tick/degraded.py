r"""The smooth degraded mode: what a controller tick commands when the task is unreachable.

On a tick whose QP has no solution (the path left the arm's reach, or the faults took away the
joints it needs) the default controller neither holds the last command nor jumps to the
least-squares motion of the paper's fallback: it solves :func:`degraded_problem`, a damped least
squares inside the robot's acceleration and jerk windows, aimed at a capped correction
(:func:`aim`), by the tick's own backend (:func:`degrade` takes the backend's code).
:func:`conclude` is its settle stage, :func:`shortcut` its shortcut inside a stretch; after a
stretch the windows stay until they stop binding (:func:`ftik.solvers.tick.stages.finish`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ...layout import constant, get, mat, put, vec
from ...problem import Problem, rows, task
from .._residuals import residuals
from ..damped import DAMPED_MAX_ITER, damped_solve
from ..dual_newton_core import ldl_solve
from ..exact import TOLERANCE as EXACT_TOLERANCE
from ..exact import dual_newton_kernel
from ..status import BLOCKED, FAILED, INFEASIBLE, RAW_BLOCKED, RAW_INFEASIBLE, RAW_MAX_ITER, RAW_OPTIMAL, RAW_SKIPPED
from ..violation import MAX_ITER as VIOLATION_MAX_ITER
from ..violation import TASK_WEIGHT, apart_by, least_violation
from .layouts import Ctrl, Out
from .settle import accept_answer, drop_warm, keep_warm, rescue, write_residuals
from .stages import robot_window

Array = NDArray[np.float64]

#: :func:`conclude`'s "the tick is settled" (any other value is the raw code to degrade with).
SETTLED = constant(-1)
#: ``True`` as an argument of compiled calls (a literal ``True`` compiles the callee once more).
_YES = constant(True)

#: The degraded mode's damping grows below this smallest singular value of ``J`` [m/rad]
#: (:func:`degraded_problem`), and never falls below ``MIN_DAMPING`` [m^2/rad^2].
SINGULAR_SIGMA = 0.07
MIN_DAMPING = 1e-8
__all__ = [
    "FAR", "MIN_DAMPING", "NEAR", "NONFINITE", "SETTLED", "SINGULAR_SIGMA", "Spectrum", "aim", "conclude", "degrade",
    "degraded_answer", "degraded_problem", "free_spectrum", "shortcut",
]  # fmt: skip


#: :func:`free_spectrum`'s kinds: a non-finite Jacobian, no singular pose near, near one.
NONFINITE = constant(0)
FAR = constant(1)
NEAR = constant(2)
#: :func:`free_spectrum`'s result: ``(gram, smallest eigenvalue, kind, eigenvalues,
#: eigenvectors, rates)``.
Spectrum = tuple[Array, float, int, Array, Array, Array]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def free_spectrum(ctrl: Array, out: Array, jac: Array, lo: Array, hi: Array) -> Spectrum:  # pragma: no cover
    r"""What the degraded mode needs of the free Jacobian :math:`J_F` (``F``: the joints with
    ``lo < hi``; ``jac`` (m, n)) at this pose, computed once per tick: ``(G, s2, kind, lam, w,
    rate)`` with :math:`G = J_F J_F^T` (m, m), ``s2`` its smallest eigenvalue
    :math:`\sigma_{min}^2` [m^2/rad^2] (clipped at 0), and ``kind`` :data:`NONFINITE`,
    :data:`FAR` (:math:`\sigma_{min} \ge \sigma_0` = :data:`SINGULAR_SIGMA`) or :data:`NEAR`.
    Near a singular pose also its eigenvalues :math:`\sigma_i^2` ``lam`` (m,), ascending, unit
    eigenvectors ``w`` (m, m), one per column, and for each direction below :math:`\sigma_0`
    the rate ``rate[i]`` :math:`= w_i^T \dot J(y_i)\, y_i`, :math:`y_i = J_F^T w_i`
    (:func:`singular_rate`: the end effector moving along :math:`\mathrm{sign}(e) w_i` raises
    :math:`\sigma_i` iff ``rate[i] * e > 0``; 0 for the other directions); else those three are
    empty."""
    m = jac.shape[0]
    gram = _free_gram(jac, lo, hi)
    s2 = _smallest_eigenvalue(gram)
    none = np.zeros(0)
    for a in range(m):
        for b in range(m):
            if not math.isfinite(gram[a, b]):
                return gram, s2, NONFINITE, none, np.zeros((0, 0)), none
    if s2 >= SINGULAR_SIGMA**2:
        return gram, s2, FAR, none, np.zeros((0, 0)), none
    lam, w = symmetric_eigen(gram)
    rate = np.zeros(m)
    for i in range(m):
        if 0.0 < lam[i] < SINGULAR_SIGMA**2:
            rate[i] = singular_rate(ctrl, out, jac, lo, hi, w[:, i])
    return gram, s2, NEAR, lam, w, rate


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _gain(ctrl: Array) -> float:  # pragma: no cover - compiled
    """The target's own correction gain [1/s]: ``kp``, or ``1/dt`` (the secant) when it is 0."""
    kp = get(ctrl, Ctrl.KP)
    return kp if kp > 0.0 else 1.0 / get(ctrl, Ctrl.DT)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def aim(ctrl: Array, out: Array, vd: Array, spec: Spectrum) -> bool:  # pragma: no cover - compiled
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
    reachable point). ``spec``: :func:`free_spectrum` of the task's box. Returns whether no cap
    was active."""
    m = vd.shape[0]
    w = vec(ctrl, Ctrl.ROW_WEIGHTS)
    ffw, err = vec(out, Out.FEEDFORWARD), vec(out, Out.ERROR)
    gain = _gain(ctrl)
    if uncapped(ctrl, out, m):
        for r in range(m):
            vd[r] = ffw[r] + gain * err[r]
        return True
    p = reach(ctrl, err, spec)
    for block in range(m // 3):
        vmax, acc = _caps(ctrl, block)
        e = _block_norm(p, w, block)
        scale = min(gain, math.sqrt(2.0 * acc / e), vmax / e) if e > 0.0 else gain
        for r in range(3 * block, 3 * block + 3):
            vd[r] = ffw[r] + scale * p[r]
    return False


@nb.njit(cache=True, error_model="numpy", nogil=True)
def uncapped(ctrl: Array, out: Array, m: int) -> bool:  # pragma: no cover - compiled
    """Whether :func:`aim` keeps the target as it is: the whole error can be closed at the
    target's own gain within the caps, in every block of three task rows (``m`` rows)."""
    w = vec(ctrl, Ctrl.ROW_WEIGHTS)
    err = vec(out, Out.ERROR)
    gain = _gain(ctrl)
    exact = True
    for block in range(m // 3):
        vmax, acc = _caps(ctrl, block)
        e = _block_norm(err, w, block)
        if gain * e > min(math.sqrt(2.0 * acc * e), vmax):
            exact = False
    return exact


@nb.njit(cache=True, error_model="numpy", nogil=True)
def reach(ctrl: Array, err: Array, spec: Spectrum) -> Array:  # pragma: no cover - compiled
    r"""The part ``p`` (m,) of the error ``err`` the arm can act on at this pose (:func:`aim`).

    In the eigenbasis of :math:`J_F J_F^T` (``F``: the joints free to move; eigenvalues
    :math:`\sigma_i^2`, vectors :math:`w_i`) each component of the error keeps the fraction

    .. math:: f_i = \frac{\sigma_i^2}{\sigma_i^2 + \mu}

    (``mu`` = ``Ctrl.DAMPING``: :math:`p = J_F J_F^T (J_F J_F^T + \mu I)^{-1} e`), except near a
    singular pose (:math:`\sigma_i < \sigma_0` = :data:`SINGULAR_SIGMA`, where the degraded
    problem's own damping grows too) along a direction where moving towards the error takes the
    arm *away* from it (:math:`\sigma_i` grows): there the damping is
    :math:`\mu (\sigma_i / \sigma_0)^4`, the same at :math:`\sigma_0` and none at the singular
    pose (:math:`f_i \to 1`). The fraction is what
    keeps an unreachable target from being pushed against: at the best reachable point the error
    lies along a singular direction, and pushing along it runs the arm through the singular pose
    onto another branch. But the same direction is also the one an arm left at that pose by an
    unreachable stretch must take when the path comes back within reach: a stretched arm reaches
    inward by bending, which raises :math:`\sigma_i`. To first order the two cases are the same
    (the Jacobian maps both directions alike); :func:`leaves_singularity` tells them apart by the
    singular value's derivative along the motion, from the joint axes (second order). A damped
    aim there, damped again by the degraded problem's own damping, had the arm crawl (its speed
    along that direction falling as :math:`\sigma^3`) while the path moved on. ``spec``:
    :func:`free_spectrum`."""
    gram, _, kind, lam, w, rate = spec
    m = gram.shape[0]
    mu = get(ctrl, Ctrl.DAMPING)
    p = np.zeros(m)
    if kind == NONFINITE:
        return p  # a non-finite Jacobian leaves p = 0: the feed-forward alone
    if kind == FAR:
        # away from singular poses: p = G (G + mu I)^-1 e, G positive semidefinite and mu > 0
        damped = gram.copy()
        for a in range(m):
            damped[a, a] += mu
        y = np.empty(m)
        if not ldl_solve(damped, err, y):
            y[:] = 0.0
        for a in range(m):
            for b in range(m):
                p[a] += gram[a, b] * y[b]
        return p
    for i in range(m):
        ei = 0.0
        for a in range(m):
            ei += w[a, i] * err[a]
        li = max(lam[i], 0.0)
        damp = mu
        if ei != 0.0 and 0.0 < li < SINGULAR_SIGMA**2 and rate[i] * ei > 0.0:
            damp = mu * (li / SINGULAR_SIGMA**2) ** 2  # fades to none at the singular pose
        f = li / (li + damp) if li > 0.0 else 0.0
        for a in range(m):
            p[a] += f * ei * w[a, i]
    return p


@nb.njit(cache=True, error_model="numpy", nogil=True)
def undamp_leaving(rhs: Array, mu: float, spec: Spectrum) -> None:  # pragma: no cover - compiled
    r"""Undo the degraded problem's damping along the directions whose demand leads away from a
    singular pose: ``rhs`` (m,) is scaled, in the eigenbasis of :math:`J_F J_F^T`, by
    :math:`(\sigma_i^2 + \mu) / \sigma_i^2` along each direction ``i`` where moving towards
    its demand raises :math:`\sigma_i` (:func:`leaves_singularity`), so that the damped least
    squares moves the joints as the undamped one, :math:`\sigma_i^{-1}` per unit of task
    velocity (inside the box and its acceleration windows, which bound the motion).

    The damping keeps the joint velocities bounded where the arm would otherwise swing *through*
    a singular pose; an arm leaving one (a stretched arm that must bend to reach inward again)
    needs the opposite: its task motion per joint motion is ~σ, and damped it crept out as σ².
    Directions with :math:`\sigma_i = 0` are left as they are. ``spec``: :func:`free_spectrum`
    of the box the problem is solved in."""
    _, _, kind, lam, w, rate = spec
    if kind != NEAR:
        return  # no singular pose near (mu is MIN_DAMPING), or a non-finite Jacobian
    m = rhs.shape[0]
    comp = np.zeros(m)
    for i in range(m):
        d = 0.0
        for a in range(m):
            d += w[a, i] * rhs[a]
        if d != 0.0 and 0.0 < lam[i] < SINGULAR_SIGMA**2 and rate[i] * d > 0.0:
            for a in range(m):
                comp[a] += (mu / lam[i]) * d * w[a, i]
    for a in range(m):
        rhs[a] += comp[a]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def singular_rate(ctrl: Array, out: Array, jac: Array, lo: Array, hi: Array, w: Array) -> float:  # pragma: no cover
    r""":math:`w^T \dot J(y)\, y` for the joint motion :math:`y = J_F^T w` (``w`` (m,) a unit left
    singular vector of :math:`J_F`, ``F`` the joints with ``lo < hi``; the direction a damped
    least-squares step takes for that task direction): :math:`\sigma \dot\sigma` along ``y``
    (:func:`jacobian_rate`), whose sign tells whether moving the end effector along ``w`` raises
    the singular value :math:`\sigma`."""
    m, n = jac.shape
    y = np.zeros(n)
    for j in range(n):
        if lo[j] < hi[j]:
            for a in range(m):
                y[j] += jac[a, j] * w[a]
    dz = jacobian_rate(ctrl, out, jac, y)
    s = 0.0
    for a in range(m):
        s += w[a] * dz[a]
    return s


@nb.njit(cache=True, error_model="numpy", nogil=True)
def leaves_singularity(
    ctrl: Array, out: Array, jac: Array, lo: Array, hi: Array, w: Array, e: float
) -> bool:  # pragma: no cover - compiled
    r"""Whether moving the end effector along ``sign(e) w`` raises its singular value
    :math:`\sigma` (:func:`singular_rate`: :math:`\dot\sigma = w^T \dot J(y)\, y / \sigma`)."""
    return singular_rate(ctrl, out, jac, lo, hi, w) * e > 0.0


@nb.njit(cache=True, error_model="numpy", nogil=True)
def jacobian_rate(ctrl: Array, out: Array, jac: Array, y: Array) -> Array:  # pragma: no cover - compiled
    r""":math:`\dot J(y)\, y` (m,): the task Jacobian's derivative along the joint velocity ``y``
    (n,) [rad/s], applied to ``y`` (the end effector's acceleration at ``y`` with no joint
    acceleration) [m/s^2, rad/s^2], in the task's rows (weighted for the pose task).

    For a chain of revolute and prismatic joints (axes :math:`\omega_j` in the world frame, 0 for
    a prismatic one: ``Out.AXES``, from Pinocchio's joint Jacobians; position columns
    :math:`J_j`), column ``j`` of :math:`\dot J` is

    .. math:: \dot J_j = \Big(\sum_{k \le j} y_k \omega_k\Big) \times J_j
              + \omega_j \times \sum_{k > j} y_k J_k, \qquad
              \dot\omega_j = \Big(\sum_{k < j} y_k \omega_k\Big) \times \omega_j

    (a joint turns the columns of the joints after it on the chain as a rigid body, and moving the
    end effector turns a column's lever arm; the pose task's angular rows are the axes). A joint
    off the end effector's chain has a zero axis and column, and a smaller index than every joint
    after it on the chain (Pinocchio numbers a parent before its children)."""
    m, n = jac.shape
    pose = m == 6
    rw = vec(ctrl, Ctrl.ROW_WEIGHTS)
    axes = mat(out, Out.AXES)
    # a: sum over k <= j of y_k omega_k, from the total down; l: sum over k > j of y_k J_k
    ax = ay = az = 0.0
    for j in range(n):
        ax += y[j] * axes[j, 0]
        ay += y[j] * axes[j, 1]
        az += y[j] * axes[j, 2]
    lx = ly = lz = 0.0
    dz = np.zeros(m)
    for j in range(n - 1, -1, -1):
        yj = y[j]
        if yj != 0.0:
            # the unweighted position column (the position task's rows are unweighted)
            cx, cy, cz = jac[0, j], jac[1, j], jac[2, j]
            if pose:
                cx, cy, cz = cx / rw[0], cy / rw[1], cz / rw[2]
            wx, wy, wz = axes[j, 0], axes[j, 1], axes[j, 2]
            gx = ay * cz - az * cy + wy * lz - wz * ly
            gy = az * cx - ax * cz + wz * lx - wx * lz
            gz = ax * cy - ay * cx + wx * ly - wy * lx
            if pose:
                dz[0] += rw[0] * gx * yj
                dz[1] += rw[1] * gy * yj
                dz[2] += rw[2] * gz * yj
                dz[3] += rw[3] * (ay * wz - az * wy) * yj
                dz[4] += rw[4] * (az * wx - ax * wz) * yj
                dz[5] += rw[5] * (ax * wy - ay * wx) * yj
            else:
                dz[0] += gx * yj
                dz[1] += gy * yj
                dz[2] += gz * yj
            lx += yj * cx
            ly += yj * cy
            lz += yj * cz
            ax -= yj * wx
            ay -= yj * wy
            az -= yj * wz
    return dz


@nb.njit(cache=True, error_model="numpy", nogil=True)
def symmetric_eigen(a: Array) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """Eigenvalues (m,), ascending, and unit eigenvectors (m, m), one per column, of the small
    symmetric ``a`` (m, m), by cyclic Jacobi rotations (to rounding: a task's 3 or 6 rows; no
    LAPACK call, whose set-up costs more than the rotations at this size)."""
    m = a.shape[0]
    d = a.copy()
    v = np.zeros((m, m))
    for k in range(m):
        v[k, k] = 1.0
    for _ in range(50):
        off = 0.0
        for p in range(m):
            for q in range(p + 1, m):
                off += d[p, q] * d[p, q]
        if off <= (1e-15 * _trace_abs(d)) ** 2:
            break
        for p in range(m):
            for q in range(p + 1, m):
                if d[p, q] == 0.0:
                    continue
                theta = (d[q, q] - d[p, p]) / (2.0 * d[p, q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):  # d <- d J (columns p, q)
                    dkp, dkq = d[k, p], d[k, q]
                    d[k, p], d[k, q] = c * dkp - s * dkq, s * dkp + c * dkq
                for k in range(m):  # d <- J^T d (rows p, q)
                    dpk, dqk = d[p, k], d[q, k]
                    d[p, k], d[q, k] = c * dpk - s * dqk, s * dpk + c * dqk
                for k in range(m):
                    vkp, vkq = v[k, p], v[k, q]
                    v[k, p], v[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
    lam = np.empty(m)
    for k in range(m):
        lam[k] = d[k, k]
    for k in range(1, m):  # insertion sort, ascending, the columns of v along
        j = k
        while j > 0 and lam[j - 1] > lam[j]:
            lam[j - 1], lam[j] = lam[j], lam[j - 1]
            for r in range(m):
                v[r, j - 1], v[r, j] = v[r, j], v[r, j - 1]
            j -= 1
    return lam, v


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _trace_abs(d: Array) -> float:  # pragma: no cover - compiled
    s = 0.0
    for k in range(d.shape[0]):
        s += abs(d[k, k])
    return s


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
def _smallest_eigenvalue(g: Array) -> float:  # pragma: no cover - compiled
    """The smallest eigenvalue of the symmetric positive semidefinite ``g`` (m, m), clipped at 0
    (closed form for three rows, LAPACK otherwise)."""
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
    ctrl: Array, prob: Array, out: Array
) -> tuple[Array, Array, Array, Array, Array, Array, Array]:  # pragma: no cover - compiled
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

    With inequality rows ``G u <= h`` they are hard, as the box: the task gives way (through
    ``s``). :func:`degrade` solves that problem with rows in ``u`` alone
    (:mod:`ftik.solvers.violation`), which also covers a box and rows that do not meet.

    Returns ``(jacobian, target, lower, upper, rows, bounds)`` of that QP, (m, nx), (m,), (nx,),
    (nx,), (p, nx), (p,) with ``nx = n + m (+ p)``, and the centre (zeros: ``u`` is ``x[:n]``)."""
    jac, v, lo, hi = task(prob)
    m, n = jac.shape
    spec = free_spectrum(ctrl, out, jac, lo, hi)
    mu = get(ctrl, Ctrl.DAMPING) * max(0.0, 1.0 - spec[1] / SINGULAR_SIGMA**2) + MIN_DAMPING
    rt = math.sqrt(mu)
    vd = np.empty(m)
    aim(ctrl, out, vd, spec)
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
        ja[i, n + i] = -rt
    lo0, hi0 = task(prob)[2:]
    for j in range(n):  # the windows rarely pin a joint: the spectrum is the task box's
        if (la[j] < ha[j]) != (lo0[j] < hi0[j]):
            spec = free_spectrum(ctrl, out, jac, la[:n], ha[:n])
            break
    undamp_leaving(rhs, mu, spec)
    for i in range(m):
        res = -rhs[i]
        for j in range(n):
            res += jac[i, j] * w0[j]
        bound += res * res / mu
    bound = 2.0 * math.sqrt(bound) + 1.0
    for i in range(m):
        la[n + i], ha[n + i] = -bound, bound
    g, h = rows(prob)
    ga = np.zeros((g.shape[0], n + m))
    ga[:, :n] = g
    return ja, rhs, la, ha, ga, h.copy(), centre


@nb.njit(cache=True, error_model="numpy", nogil=True)
def degraded_answer(
    ctrl: Array, prob: Array, out: Array, raw: int, x: Array, solved: bool, centre: Array
) -> int:  # pragma: no cover - compiled
    """Write the degraded tick's command ``u = u_prev + x[:n]`` (``solved``: the backend's
    answer ``x`` of :func:`degraded_problem`; else ``u_prev`` held, clipped into the box) and
    its residuals on the task's own target; the status: ``INFEASIBLE`` when the backend certified
    the QP infeasible (or was not called: ``RAW_SKIPPED``), ``FAILED`` when it failed without a
    certificate."""
    jac, v, lo, hi = task(prob)
    n = jac.shape[1]
    u = vec(out, Out.U)
    for j in range(n):
        u[j] = min(max(centre[j] + (x[j] if solved else 0.0), lo[j]), hi[j])
    if not solved:
        vec(ctrl, Ctrl.DLS_LAMBDA)[:] = 0.0
        vec(ctrl, Ctrl.DLS_MU)[:] = 0.0
        vec(ctrl, Ctrl.DLS_ACTIVE)[:] = 0.0
    # blocked: the rows (an obstacle) stand between the arm and a task its box could meet; a
    # tick skipped inside a stretch keeps the stretch's verdict
    blocked = raw == RAW_BLOCKED or (raw == RAW_SKIPPED and get(ctrl, Ctrl.DEGRADED) == 2.0)
    put(ctrl, Ctrl.DEGRADED, 2.0 if blocked else 1.0)
    put(ctrl, Ctrl.RECOVER, 0.0)
    put(out, Out.DEGRADED, 1.0)
    eq, _, _, _ = residuals(jac, v, lo, hi, u)
    put(out, Out.SHORTFALL, eq)
    put(out, Out.FALLBACK_RAN, 0.0)
    if blocked:
        status = BLOCKED
    else:
        status = INFEASIBLE if raw == RAW_INFEASIBLE or raw == RAW_SKIPPED else FAILED
    write_residuals(out, prob, status, raw)
    return status


@nb.njit(cache=True, error_model="numpy", nogil=True)
def degrade(backend: int, ctrl: Array, prob: Array, out: Array, raw: int) -> int:  # pragma: no cover - compiled
    """The degraded tick: :func:`degraded_problem` solved by ``backend``'s own kernel
    (:func:`ftik.solvers.damped.damped_solve`; ``backend`` a code of
    :mod:`ftik.solvers.tick.layouts`), warm from the last degraded tick; the status.

    With rows the problem is solved in the joint velocities alone, by the projected Newton method
    of :func:`ftik.solvers.violation.least_violation`, warm from the last command: first whether
    the rows meet the degraded box at all (their least violation), then the rows' violation plus
    the task term (weight :data:`ftik.solvers.violation.TASK_WEIGHT`), which keeps the rows to
    ~1e-9 m/s where the box allows and, where it does not (an arm inside an obstacle), lets them
    give way by as little as they can. No active set runs, so the tick's work is bounded (the
    active set's slack form of this problem, on nearly degenerate rows, took hundreds of inner
    iterations and a cold retry). A tick whose box and rows do not meet is blocked (infeasible,
    if the backend found the task out of the box's reach); so is one where the backend and its
    exact rescue failed on the rows and the box alone meets the task (exact's row-free solve
    tells), never failed. With rows ``Out.ITERATIONS`` is the tick's work in all: the backend's
    iterations and the Newton steps."""
    ja, rhs, la, ha, ga, hb, centre = degraded_problem(ctrl, prob, out)
    m = rhs.shape[0]
    n = ja.shape[1] - m
    x = np.zeros(ja.shape[1])
    if ga.shape[0] == 0:
        solved, _ = damped_solve(backend, ja, rhs, la, ha, ga, hb, vec(ctrl, Ctrl.DLS_LAMBDA), vec(ctrl, Ctrl.DLS_MU),
                                 vec(ctrl, Ctrl.DLS_ACTIVE), x)  # fmt: skip
        return degraded_answer(ctrl, prob, out, raw, x, solved, centre)
    u = vec(ctrl, Ctrl.U_PREV).copy()
    if get(out, Out.SHIFTED) != 0.0:  # the problem's u is the command plus the shift
        u += vec(out, Out.SHIFT)
    g = ga[:, :n].copy()
    f, work, _ = least_violation(g, hb, la[:n], ha[:n], u, VIOLATION_MAX_ITER, np.zeros((0, n)), np.zeros(0), 0.0, 0.0)
    if f > 0.0 and apart_by(g, hb, u) and raw != RAW_INFEASIBLE:
        raw = RAW_BLOCKED
    elif raw != RAW_INFEASIBLE and raw != RAW_BLOCKED and raw != RAW_SKIPPED:
        # the backend (and the exact rescue) failed on the rows, not the degraded mode: whether
        # the box alone meets the task tells blocked from unreachable (exact's row-free solve)
        jac, v, lo, hi = task(prob)
        code, its = dual_newton_kernel(jac, v, lo, hi, np.zeros(m), np.empty(n), EXACT_TOLERANCE, DAMPED_MAX_ITER)
        work += its
        raw = RAW_BLOCKED if code == RAW_OPTIMAL else RAW_INFEASIBLE
    mu = ja[0, n] * ja[0, n]  # the damping: ja = [J, -sqrt(mu) I]
    _, steps, _ = least_violation(g, hb, la[:n], ha[:n], u, VIOLATION_MAX_ITER, ja[:, :n].copy(), rhs, TASK_WEIGHT * mu,
                                  TASK_WEIGHT)  # fmt: skip
    x[:n] = u
    it = get(out, Out.ITERATIONS)
    put(out, Out.ITERATIONS, float(work + steps) + (it if it > 0.0 else 0.0))
    return degraded_answer(ctrl, prob, out, raw, x, _YES, centre)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def conclude(ctrl: Array, state: Array, prob: Array, out: Array, raw: int, have_x: bool) -> int:  # pragma: no cover
    """The settle stage of a controller tick in the smooth degraded mode (the default; the
    least-squares mode's is :func:`ftik.solvers.tick.settle.settle`). A checked optimum is kept
    and ends a degraded stretch: returns :data:`SETTLED`. A backend that failed without a
    certificate (an iteration cap, a numerical failure, a rejected "optimal") is rescued by
    ``exact`` (:func:`ftik.solvers.tick.settle.rescue`): its checked optimum is kept the same
    way (status ``FALLBACK_OPTIMAL``), else its verdict is returned; with rows, an iteration cap
    goes to the degraded mode instead (its solve is bounded, a cold active set is not). Anything else returns the
    raw code the tick is degraded with (:func:`degraded_problem`); the warm start is dropped."""
    answered = raw == RAW_OPTIMAL and have_x and accept_answer(prob, out)
    if not answered:
        drop_warm(state)
        if raw == RAW_INFEASIBLE or raw == RAW_BLOCKED:
            return raw
        if raw == RAW_MAX_ITER and rows(prob)[0].shape[0]:
            # with rows a capped active set is a nearly degenerate problem, not a slip: the
            # degraded mode's bounded solve answers it, not a cold exact active set (ms)
            return raw
        raw = rescue(prob, out, raw)
        if raw != RAW_OPTIMAL:
            return raw
    else:
        keep_warm(state, vec(out, Out.DUAL))
    if get(ctrl, Ctrl.DEGRADED) != 0.0:  # reachable again: the windows stay until unneeded
        put(ctrl, Ctrl.DEGRADED, 0.0)
        put(ctrl, Ctrl.RECOVER, 1.0)
    return SETTLED


@nb.njit(cache=True, error_model="numpy", nogil=True)
def shortcut(ctrl: Array, prob: Array, out: Array) -> bool:  # pragma: no cover - compiled
    """Whether the tick is degraded without calling the backend (the smooth degraded mode's
    shortcut; the least-squares mode's is :func:`ftik.solvers.tick.settle.skip`): a degraded
    stretch whose correction is still capped (:func:`aim`: the arm is away from the path,
    ``J u = v`` would re-demand the whole error in one tick)."""
    if get(ctrl, Ctrl.DEGRADED) == 0.0:
        return False
    return not uncapped(ctrl, out, mat(prob, Problem.JACOBIAN).shape[0])
