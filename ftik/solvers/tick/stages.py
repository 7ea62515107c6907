r"""The stages of a tick before and after the solve, compiled (numba), one function each.

A tick of :class:`ftik.QPController` is ``pin.computeJointJacobians(model, data, q)`` and one
compiled call composing, on the arrays of :mod:`ftik.solvers.tick.layouts` (and Pinocchio's
``data.J`` and ``data.oMi``, read in place):

1. :func:`task` — the end-effector position, the task Jacobian and the target velocity from
   Pinocchio's arrays: position rows (``J_lin - p x J_ang``, as ``getFrameJacobian(...,
   LOCAL_WORLD_ALIGNED)``), for the pose task also the angular rows and the orientation error
   :math:`\log_3(R_d R^T)`, all rows weighted; the target is the default secant aim
   :math:`(r_d(t + \Delta t) - r)/\Delta t` or, with ``kp``, :math:`v_{ff} + k_p (r_d(t) - r)`
   (the feed-forward optionally through the inverse of the joints' first-order lag);
2. :func:`box` — the box of the fault-set QP: joint-position limits as velocity bounds with gain
   ``beta``, velocity limits (scaled by the effectiveness of known weakened joints), locked
   joints pinned at 0, intersected with the acceleration window around the previous command;
   then :func:`collision` — the velocity damper's rows of every pair of the controller's
   collision scene (obstacles, self-collision), from the same Pinocchio call's joint Jacobians
   and placements;
3. :func:`shift` — the repetitive-motion objective :math:`\|u + d\|^2`, :math:`d = c (q -
   q_{rest})`, as the same problem family in :math:`w = u + d` (target :math:`v + J d`, box
   shifted by ``d``);
4. the backend's solve kernel, then :mod:`ftik.solvers.tick.settle` (acceptance check, fallback,
   warm start);
5. :func:`finish` — ``u`` back from ``w``, the command for weakened joints (``u / s``), and the
   state the next tick's stages read (previous command).

Pinocchio's joint Jacobians reach the tick transposed, ``jac6t = data.J.T`` (n, 6): a view, the
same memory, typed by numba as one C-ordered array for every robot. ``data.J`` itself (6, n) is
F-ordered for n > 1 but, like any (6, 1) array, also C-ordered for a one-joint robot, and numba
would compile every kernel that takes it a second time for that one case.

Each stage reads its switches from the controller's array, so a configuration is data, not a
code path: adding an objective term or a limit is one more stage function here and one field
in :class:`~ftik.solvers.tick.layouts.Ctrl`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ...collision.record import Scene, scene_rows
from ...layout import get, mat, put, stamp, table_size, vec
from ...problem import PROBLEM_TABLE, Problem, open_record, sizes
from ...qp import accel_window, box_kernel
from .layouts import OUT_TABLE, Ctrl, Out

Array = NDArray[np.float64]


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def log3(r: Array, out: Array) -> None:  # pragma: no cover - compiled
    r"""The rotation vector :math:`\theta a` of the rotation matrix ``r`` (3, 3) into ``out``
    (3,) [rad], :math:`\theta \in [0, \pi]` (Pinocchio's ``log3``; near :math:`\pi` the axis
    comes from the symmetric part)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    c = min(1.0, max(-1.0, 0.5 * (tr - 1.0)))
    theta = math.acos(c)
    vx = r[2, 1] - r[1, 2]
    vy = r[0, 2] - r[2, 0]
    vz = r[1, 0] - r[0, 1]
    if theta < 1e-4:  # theta / (2 sin theta) = (1 + theta^2 / 6) / 2 to O(theta^4)
        f = 0.5 * (1.0 + theta * theta / 6.0)
        out[0], out[1], out[2] = f * vx, f * vy, f * vz
        return
    if theta < math.pi - 1e-3:
        f = 0.5 * theta / math.sin(theta)
        out[0], out[1], out[2] = f * vx, f * vy, f * vz
        return
    # near pi: R = 2 a a^T - I + O(pi - theta); the largest diagonal entry gives the best axis
    k = 0
    for i in range(1, 3):
        if r[i, i] > r[k, k]:
            k = i
    a = np.empty(3)
    for i in range(3):
        a[i] = 0.5 * (r[i, k] + r[k, i]) if i != k else 0.5 * (r[k, k] + 1.0)
    scale = 1.0 / math.sqrt(max(a[k], 1e-300))
    for i in range(3):
        a[i] *= scale
    norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    # the sign of the axis from the antisymmetric part (sin theta a = vee(R - R^T) / 2)
    sign = 1.0 if a[0] * vx + a[1] * vy + a[2] * vz >= 0.0 else -1.0
    for i in range(3):
        out[i] = sign * theta * a[i] / norm


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def begin(out: Array, n: int, m: int, p: int) -> Array:  # pragma: no cover - compiled
    """Write the header of a fresh tick array ``out`` (:class:`~.layouts.Out`, ``n`` joints,
    ``m`` task rows, ``p`` inequality rows) and of its problem record, clear the flags a tick
    may not set; returns the record (``Out.PROBLEM``, unit weights, no data yet)."""
    rec = table_size(PROBLEM_TABLE, sizes(n, m, p))
    stamp(out, OUT_TABLE, (n, m, 0, 0, 0, p, rec))
    prob = vec(out, Out.PROBLEM)
    open_record(prob, n, m, p)
    put(out, Out.SHIFTED, 0.0)
    put(out, Out.FALLBACK_RAN, 0.0)
    put(out, Out.CLAMPED, 0.0)
    put(out, Out.DEGRADED, 0.0)
    put(out, Out.SHORTFALL, np.nan)
    put(out, Out.ITERATIONS, -1.0)
    put(out, Out.ROW_VIOLATION, 0.0)
    return prob


@nb.njit(cache=True, error_model="numpy", nogil=True)
def task(jac6t: Array, placements: Array, ctrl: Array, i: int, out: Array, prob: Array) -> None:  # pragma: no cover
    """Stage 1 (module doc): position into ``out``, task Jacobian and target velocity into the
    record ``prob``.

    ``jac6t`` is Pinocchio's ``data.J`` after ``computeJointJacobians``, transposed: (n, 6), row
    ``j`` joint ``j``'s motion (world frame, linear then angular; the rows of joints off the end
    effector's chain are zeroed below, as ``getFrameJacobian`` does; why transposed: the
    module doc), ``placements`` its ``data.oMi`` (njoints, 12) (each joint's
    rotation column by column, then its translation [m]; :meth:`ftik.Robot.joint_placements`),
    of which the end effector's parent joint's is read, ``i`` the row of the controller's targets
    for this tick.
    """
    n = jac6t.shape[0]
    ee = int(get(ctrl, Ctrl.EE_JOINT))
    rot = placements[ee, :9].reshape((3, 3)).T  # stored column by column
    trans = placements[ee, 9:]
    dt = get(ctrl, Ctrl.DT)
    off = vec(ctrl, Ctrl.EE_OFFSET)
    pos = vec(out, Out.POSITION)
    jac = mat(prob, Problem.JACOBIAN)
    target = vec(prob, Problem.TARGET)
    row = mat(ctrl, Ctrl.TARGETS)[i]
    # the same floating-point operations as Pinocchio's SE3 action and getFrameJacobian
    # (LOCAL_WORLD_ALIGNED), so position and Jacobian are bitwise Pinocchio's
    for r in range(3):
        pos[r] = trans[r] + (rot[r, 0] * off[0] + rot[r, 1] * off[1] + rot[r, 2] * off[2])
    for j in range(n):
        wx, wy, wz = jac6t[j, 3], jac6t[j, 4], jac6t[j, 5]
        jac[0, j] = jac6t[j, 0] - (pos[1] * wz - pos[2] * wy)
        jac[1, j] = jac6t[j, 1] - (pos[2] * wx - pos[0] * wz)
        jac[2, j] = jac6t[j, 2] - (pos[0] * wy - pos[1] * wx)
    kp = get(ctrl, Ctrl.KP)
    ffw, err = vec(out, Out.FEEDFORWARD), vec(out, Out.ERROR)
    if kp == 0.0:  # the secant aim at the next target, r_d(t + dt)
        for r in range(3):
            target[r] = (row[r] - pos[r]) / dt
            ffw[r] = (row[r] - row[3 + r]) / dt
            err[r] = row[3 + r] - pos[r]
    else:  # v_ff(t + lead) + kp (r_d(t) - r), the feed-forward through the lag's inverse
        lag = get(ctrl, Ctrl.LAG_S)
        prev = vec(ctrl, Ctrl.FF_PREV)
        c = lag / dt
        for r in range(3):
            ff = row[r]
            if lag > 0.0:
                ff_raw = ff
                ff = ff + c * (ff - prev[r])
                prev[r] = ff_raw
            target[r] = ff + kp * (row[3 + r] - pos[r])
            ffw[r] = ff
            err[r] = row[3 + r] - pos[r]
    if get(ctrl, Ctrl.POSE) != 0.0:
        _pose_rows(jac6t, rot, ctrl, jac, target, vec(out, Out.ROTATION_ERROR), dt)
        w = vec(ctrl, Ctrl.ROW_WEIGHTS)
        rot_err = vec(out, Out.ROTATION_ERROR)
        for r in range(3):
            ffw[r] *= w[r]
            err[r] *= w[r]
            ffw[3 + r] = 0.0
            err[3 + r] = w[3 + r] * rot_err[r]
    # joints off the end effector's chain (fingers, a head, a second arm) do not move it: their
    # columns of Pinocchio's joint Jacobians are their own motion, zero in the frame's Jacobian
    chain = vec(ctrl, Ctrl.CHAIN)
    axes = mat(out, Out.AXES)
    for j in range(n):
        for r in range(3):
            axes[j, r] = jac6t[j, 3 + r] if chain[j] != 0.0 else 0.0
        if chain[j] == 0.0:
            for r in range(jac.shape[0]):
                jac[r, j] = 0.0


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _pose_rows(
    jac6t: Array, rot: Array, ctrl: Array, jac: Array, target: Array, err: Array, dt: float
) -> None:  # pragma: no cover - compiled
    """The pose task's angular rows (``J_ang``, target ``log3(R_d R^T) / dt``, or times ``kp``
    with the feedback law) and the row weights on all six rows."""
    n = jac6t.shape[0]
    rp = mat(ctrl, Ctrl.EE_ROTATION)
    rd = mat(ctrl, Ctrl.ORIENTATION)
    w = vec(ctrl, Ctrl.ROW_WEIGHTS)
    ree = np.empty((3, 3))  # R = R_parent R_placement
    for a in range(3):
        for b in range(3):
            ree[a, b] = rot[a, 0] * rp[0, b] + rot[a, 1] * rp[1, b] + rot[a, 2] * rp[2, b]
    rel = np.empty((3, 3))  # R_d R^T
    for a in range(3):
        for b in range(3):
            rel[a, b] = rd[a, 0] * ree[b, 0] + rd[a, 1] * ree[b, 1] + rd[a, 2] * ree[b, 2]
    log3(rel, err)
    kp = get(ctrl, Ctrl.KP)
    for r in range(3):  # the orientation error fed back at 1/dt (the secant aim) or at kp
        target[3 + r] = err[r] / dt if kp == 0.0 else kp * err[r]
        for j in range(n):
            jac[3 + r, j] = jac6t[j, 3 + r]
    for r in range(6):
        for j in range(n):
            jac[r, j] = w[r] * jac[r, j]
        target[r] = w[r] * target[r]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def box(q: Array, ctrl: Array, out: Array, prob: Array) -> None:  # pragma: no cover - compiled
    """Stage 2 (module doc): the box into the record ``prob`` (``CLAMPED`` into ``out``).

    ``clip(beta (q_min - q), -v, v)``, ``clip(beta (q_max - q), -v, v)`` with ``v = qd_max``
    (times the known effectiveness of weakened joints), 0 where the joint is known locked; then
    intersected with acceleration windows ``[u_prev - a dt, u_prev + a dt]``, where an empty
    intersection pins the joint to its own bound nearest the window (counted in ``CLAMPED``):

    * ``accel_limit`` (``ACCEL``): every tick but the first (the first command has no previous
      one to be near), with those limits; with ``accel_limit="robot"`` (``JERK``, the default)
      also the robot's jerk window ``|u - 2 u_prev + u_prev2| <= j dt^2`` from the third tick;
    * the smooth mode (``DEGRADE``) on a degraded tick (the last one was unreachable) and after
      one until they stop binding: the robot's acceleration and jerk windows (with
      ``accel_limit=None`` feasible tracking is otherwise the plain QP's).
    """
    vmax = vec(ctrl, Ctrl.QD_MAX)
    if get(ctrl, Ctrl.WEAK) != 0.0:
        vmax = vmax * vec(ctrl, Ctrl.EFFECTIVENESS)
    lower, upper = vec(prob, Problem.LOWER), vec(prob, Problem.UPPER)
    box_kernel(q, get(ctrl, Ctrl.BETA), vec(ctrl, Ctrl.Q_MIN), vec(ctrl, Ctrl.Q_MAX), vmax, vec(ctrl, Ctrl.MASK),
               lower, upper)  # fmt: skip
    clamped = 0
    u_prev = vec(ctrl, Ctrl.U_PREV)
    ticks = get(ctrl, Ctrl.TICKS)
    if get(ctrl, Ctrl.ACCEL) != 0.0 and ticks >= 1.0:
        clamped += accel_window(lower, upper, u_prev, vec(ctrl, Ctrl.ACCEL_STEP))
        if get(ctrl, Ctrl.JERK) != 0.0 and ticks >= 2.0:
            clamped += jerk_window(ctrl, lower, upper)
    if get(ctrl, Ctrl.DEGRADE) != 0.0 and (get(ctrl, Ctrl.DEGRADED) != 0.0 or get(ctrl, Ctrl.RECOVER) != 0.0):
        clamped += robot_window(ctrl, lower, upper)
    put(out, Out.CLAMPED, float(clamped))


@nb.njit(cache=True, error_model="numpy", nogil=True)
def robot_window(ctrl: Array, lower: Array, upper: Array) -> int:  # pragma: no cover - compiled
    """Intersect ``[lower, upper]`` with the robot's acceleration and jerk windows around the
    previous commands; returns the joints pinned by an empty intersection."""
    dt = get(ctrl, Ctrl.DT)
    u_prev = vec(ctrl, Ctrl.U_PREV)
    n = u_prev.shape[0]
    qdd = vec(ctrl, Ctrl.QDD_MAX)
    dv = np.empty(n)
    for j in range(n):
        dv[j] = qdd[j] * dt
    clamped = accel_window(lower, upper, u_prev, dv)
    return clamped + jerk_window(ctrl, lower, upper)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def jerk_window(ctrl: Array, lower: Array, upper: Array) -> int:  # pragma: no cover - compiled
    """Intersect ``[lower, upper]`` with the robot's jerk window ``|u - 2 u_prev + u_prev2| <=
    j dt^2`` around the previous acceleration held; returns the joints pinned by an empty
    intersection."""
    dt = get(ctrl, Ctrl.DT)
    u_prev, u_prev2, qddd = vec(ctrl, Ctrl.U_PREV), vec(ctrl, Ctrl.U_PREV2), vec(ctrl, Ctrl.QDDD_MAX)
    n = u_prev.shape[0]
    centre, dj = np.empty(n), np.empty(n)
    for j in range(n):
        centre[j] = u_prev[j] + (u_prev[j] - u_prev2[j])  # the previous acceleration held
        dj[j] = qddd[j] * dt * dt
    return accel_window(lower, upper, centre, dj)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def shift(q: Array, ctrl: Array, out: Array, prob: Array) -> None:  # pragma: no cover - compiled
    """Stage 3 (module doc): the task's own target, box and row bounds kept in ``out``
    (``TARGET``, ``LOWER``, ``UPPER``, ``ROW_BOUND``); with the repetitive-motion gain ``c`` > 0
    the record ``prob`` is rewritten in ``w = u + d`` (``d = c (q - q_rest)``, 0 on known-locked
    joints): target ``v + J d``, box ``[lo + d, hi + d]``, rows ``G w <= h + G d``."""
    target, lower, upper = vec(prob, Problem.TARGET), vec(prob, Problem.LOWER), vec(prob, Problem.UPPER)
    bound = vec(prob, Problem.BOUND)
    vec(out, Out.TARGET)[:] = target
    vec(out, Out.LOWER)[:] = lower
    vec(out, Out.UPPER)[:] = upper
    vec(out, Out.ROW_BOUND)[:] = bound
    c = get(ctrl, Ctrl.REST_GAIN)
    d = vec(out, Out.SHIFT)
    if c == 0.0:
        d[:] = 0.0
        return
    n = q.shape[0]
    rest, mask = vec(ctrl, Ctrl.REST), vec(ctrl, Ctrl.MASK)
    jac, g = mat(prob, Problem.JACOBIAN), mat(prob, Problem.ROWS)
    for j in range(n):
        d[j] = 0.0 if mask[j] != 0.0 else c * (q[j] - rest[j])
        lower[j] = lower[j] + d[j]
        upper[j] = upper[j] + d[j]
    for r in range(target.shape[0]):
        acc = 0.0
        for j in range(n):
            acc += jac[r, j] * d[j]
        target[r] = target[r] + acc
    for r in range(bound.shape[0]):
        acc = 0.0
        for j in range(n):
            acc += g[r, j] * d[j]
        bound[r] = bound[r] + acc
    put(out, Out.SHIFTED, 1.0)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def collision(jac6t: Array, placements: Array, ctrl: Array, out: Array, prob: Array) -> None:  # pragma: no cover
    """Stage 2b (module doc): the record's rows ``ROWS``, ``BOUND``: first the collision scene's
    velocity-damper rows (one per watched pair, :mod:`ftik.collision.damper`), then the rows the
    controller's Python parts wrote (:class:`ftik.parts.RowsPart`); the scene's clearance and
    closest pair into ``out``."""
    g, h = mat(prob, Problem.ROWS), vec(prob, Problem.BOUND)
    put(out, Out.CLEARANCE, np.inf)
    put(out, Out.CLOSEST, -1.0)
    if g.shape[0] == 0:
        return
    scene = vec(ctrl, Ctrl.SCENE)
    pairs = 0
    if scene.shape[0]:
        pairs = mat(scene, Scene.PAIRS).shape[0]
    if pairs:
        scene_rows(jac6t, placements, scene, g[:pairs], h[:pairs])
        dist = vec(scene, Scene.DIST)
        closest = 0
        for k in range(1, pairs):
            if dist[k] < dist[closest]:
                closest = k
        put(out, Out.CLEARANCE, dist[closest])
        put(out, Out.CLOSEST, float(closest))
    ug, uh = mat(ctrl, Ctrl.USER_G), vec(ctrl, Ctrl.USER_H)
    for r in range(ug.shape[0]):
        h[pairs + r] = uh[r]
        for j in range(ug.shape[1]):
            g[pairs + r, j] = ug[r, j]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def prepare(q: Array, jac6t: Array, placements: Array, ctrl: Array, i: int, out: Array) -> Array:  # pragma: no cover
    """Stages 1-3 on a fresh ``out``; returns the problem record the backend solves
    (``Out.PROBLEM``)."""
    n = q.shape[0]
    m = 6 if get(ctrl, Ctrl.POSE) != 0.0 else 3
    prob = begin(out, n, m, vec(ctrl, Ctrl.DLS_MU).shape[0])  # the controller's row slots
    if get(ctrl, Ctrl.WEIGHTED) != 0.0:
        vec(prob, Problem.WEIGHTS)[:] = vec(ctrl, Ctrl.WEIGHTS)
        put(prob, Problem.WEIGHTED, 1.0)
    task(jac6t, placements, ctrl, i, out, prob)
    box(q, ctrl, out, prob)
    collision(jac6t, placements, ctrl, out, prob)
    shift(q, ctrl, out, prob)
    return prob


@nb.njit(cache=True, error_model="numpy", nogil=True)
def finish(ctrl: Array, out: Array) -> int:  # pragma: no cover - compiled
    """Stage 5 (module doc): ``u = clip(w - d, lower, upper)`` when the problem was shifted,
    the previous commands kept for the windows, and the command ``u / s`` on weakened joints (0
    where ``s = 0``). Returns the tick's status code."""
    u, cmd = vec(out, Out.U), vec(out, Out.COMMAND)
    n = u.shape[0]
    if get(out, Out.SHIFTED) != 0.0:
        d, lower, upper = vec(out, Out.SHIFT), vec(out, Out.LOWER), vec(out, Out.UPPER)
        for j in range(n):
            u[j] = min(max(u[j] - d[j], lower[j]), upper[j])
    u_prev, u_prev2 = vec(ctrl, Ctrl.U_PREV), vec(ctrl, Ctrl.U_PREV2)
    if get(ctrl, Ctrl.RECOVER) != 0.0 and get(out, Out.DEGRADED) == 0.0:
        # tracking again after degraded ticks: the windows go once neither binds (the plain QP
        # then gives the same u)
        dt = get(ctrl, Ctrl.DT)
        qdd, qddd = vec(ctrl, Ctrl.QDD_MAX), vec(ctrl, Ctrl.QDDD_MAX)
        free = True
        for j in range(n):
            acc = u[j] - u_prev[j]
            if abs(acc) > 0.5 * qdd[j] * dt or abs(acc - (u_prev[j] - u_prev2[j])) > 0.5 * qddd[j] * dt * dt:
                free = False
        if free:
            put(ctrl, Ctrl.RECOVER, 0.0)
    u_prev2[:] = u_prev
    u_prev[:] = u
    put(ctrl, Ctrl.TICKS, get(ctrl, Ctrl.TICKS) + 1.0)
    if get(ctrl, Ctrl.WEAK) != 0.0:
        eff = vec(ctrl, Ctrl.EFFECTIVENESS)
        for j in range(n):
            cmd[j] = u[j] / eff[j] if eff[j] > 0.0 else 0.0
    else:
        cmd[:] = u
    return int(get(out, Out.STATUS))
