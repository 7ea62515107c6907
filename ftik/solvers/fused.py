r"""The fused position tick: everything after one Pinocchio call in one compiled call.

A tick of the paper's position task is ``pin.computeJointJacobians(model, data, q)`` (forward
kinematics and every joint's Jacobian, in Pinocchio's ``data``) and then one numba call of the
backend's tick kernel, which reads Pinocchio's arrays in place (views, no copies) and does the
rest: the end-effector position and its position Jacobian (the same floating-point operations as
``pin.updateFramePlacement`` and ``pin.getFrameJacobian(..., LOCAL_WORLD_ALIGNED)``, so the
results are bitwise identical), the target velocity, the box of SPEC §2, the warm-started solve
and the registry's acceptance check. Everything a tick produces is written into one fresh flat
array ``out`` (:class:`TickLayout`), from which :class:`ftik.QPController` builds its
:class:`ftik.Step` (the :class:`ftik.FaultSetQP` and :class:`ftik.Solution` only when read).

A tick kernel has the signature

.. code-block:: python

    kernel(q, jac6, rot, trans, mask, ctrl, i, state, out) -> int

``q`` (n,) [rad]; ``jac6`` Pinocchio's ``data.J`` (6, n) (world frame, linear rows then angular);
``rot`` (3, 3) and ``trans`` (3,) [m] the placement of the end effector's parent joint
(``data.oMi[parent]``); ``mask`` (n,) locked joints; ``ctrl`` the controller's constants and its
targets ``r_d(t + dt)`` sampled ahead (:func:`control_constants`), ``i`` the target row of this
tick; ``state`` the backend's persistent array (header :data:`HELD_M`,
:data:`WARM`, the held multiplier, then the backend's options); ``out`` (:meth:`TickLayout.size`,)
written. It returns the iteration count (>= 0) of a checked optimum, :data:`INFEASIBLE_TICK` when
the backend certified the QP infeasible, :data:`UNSETTLED_TICK` otherwise (the caller then solves
the QP the usual way, warm/cold retry and fallback included). The held multiplier changes only
on a checked optimum (kept) and on a certified infeasible QP (dropped, as the backends' ``run``
does).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..qp import box_kernel
from ._residuals import ACCEPT_TOLERANCE, accept, residuals
from .fallback import FEASIBILITY_TOLERANCE, least_squares_kernel

Array = NDArray[np.float64]

#: ``state[HELD_M]``: rows m of the held warm-start multiplier (0: none held).
HELD_M = 0
#: ``state[WARM]``: 1.0 when the backend warm-starts (keeps a multiplier), else 0.0.
WARM = 1
#: ``state[LAM:LAM + m]``: the held multiplier (m <= MAX_ROWS).
LAM = 2
#: Largest task dimension a backend's state holds a multiplier for (the 6-D pose task); a QP with
#: more rows is solved cold.
MAX_ROWS = 6
#: First entry of a backend's own options in ``state``.
OPTIONS = LAM + MAX_ROWS

#: Kernel return value: the backend certified the tick's QP infeasible (go to the fallback).
INFEASIBLE_TICK = -1
#: Kernel return value: no checked optimum (solve the tick's QP the usual way).
UNSETTLED_TICK = -2


def new_state(warm_start: bool, options: tuple[float, ...]) -> Array:
    """A backend's persistent tick state: no multiplier held, ``WARM``, then ``options``."""
    state = np.zeros(OPTIONS + len(options))
    state[WARM] = 1.0 if warm_start else 0.0
    state[OPTIONS:] = options
    return state


@dataclass(frozen=True)
class TickLayout:
    """Where a fused tick's results sit in its flat ``out`` array, for ``n`` joints (m = 3).

    Entries in order: ``u`` (n,) [rad/s], the end-effector position (3,) [m], the position
    Jacobian (3, n) row-major [m/rad], the target velocity (3,) [m/s], the box ``lower``,
    ``upper`` (n,) each [rad/s], the multiplier (3,), then the equality residual [m/s] and bound
    violation [rad/s] of ``u`` and, on a fallback tick, the fallback's shortfall [m/s].
    """

    n: int

    @property
    def size(self) -> int:
        return self.scalars + 3

    @property
    def scalars(self) -> int:
        """Index of the first scalar (the equality residual; then the bound violation and the
        shortfall)."""
        return 6 * self.n + 9

    def slices(self) -> tuple[slice, slice, slice, slice, slice, slice, slice, int, int, int]:
        """``(u, position, jacobian, target, lower, upper, dual, eq_index, bound_index,
        shortfall_index)``."""
        n = self.n
        a = n + 3
        b = a + 3 * n
        c = b + 3
        return (
            slice(0, n), slice(n, a), slice(a, b), slice(b, c), slice(c, c + n), slice(c + n, c + 2 * n),
            slice(c + 2 * n, c + 2 * n + 3), self.scalars, self.scalars + 1, self.scalars + 2,
        )  # fmt: skip


def control_constants(
    dt: float, beta: float, q_min: Array, q_max: Array, qd_max: Array, ee_offset: Array, rows: int
) -> Array:
    """The controller's array for a tick kernel, flat: ``dt`` [s], ``beta`` [1/s], ``q_min``,
    ``q_max`` (n,) [rad], ``qd_max`` (n,) [rad/s], the end effector's offset in its parent joint's
    frame (3,) [m], then ``rows`` targets ``r_d`` (rows, 3) [m] (zeros; :func:`target_rows`)."""
    head = np.r_[dt, beta, q_min, q_max, qd_max, ee_offset]
    return np.ascontiguousarray(np.r_[head, np.zeros(3 * rows)], dtype=np.float64)


def target_rows(ctrl: Array, n: int) -> Array:
    """The targets of a :func:`control_constants` array, a (rows, 3) view [m] to write into."""
    return ctrl[5 + 3 * n :].reshape(-1, 3)


@nb.njit(cache=True, nogil=True)
def tick_views(out: Array, n: int) -> tuple[Array, Array, Array, Array, Array, Array, Array]:  # pragma: no cover
    """Views of ``out`` (:class:`TickLayout`): ``(u, position, jacobian, target, lower, upper, dual)``."""
    a = n + 3
    b = a + 3 * n
    return (
        out[:n], out[n:a], out[a:b].reshape((3, n)), out[b : b + 3], out[b + 3 : b + 3 + n],
        out[b + 3 + n : b + 3 + 2 * n], out[b + 3 + 2 * n : b + 6 + 2 * n],
    )  # fmt: skip


@nb.njit(cache=True, nogil=True)
def tick_qp(
    q: Array, jac6: Array, rot: Array, trans: Array, mask: NDArray[np.bool_], ctrl: Array, i: int, out: Array
) -> tuple[Array, Array, Array, Array, Array, Array, Array]:  # pragma: no cover - compiled
    """The tick's QP from Pinocchio's arrays, written into ``out`` (:class:`TickLayout`); returns
    its views ``(u, position, jacobian, target, lower, upper, dual)`` (``u`` and ``dual`` not
    written).

    ``position = trans + rot @ offset`` (as Pinocchio's SE3 action) and the LOCAL_WORLD_ALIGNED
    position Jacobian ``J_lin - position x J_ang`` column by column (as ``getFrameJacobian``);
    target ``(r_d[i] - position) / dt`` with the ``i``-th target row of ``ctrl``; the box of
    :func:`ftik.qp.box_kernel`."""
    n = q.shape[0]
    dt, beta = ctrl[0], ctrl[1]
    off = 2 + 3 * n
    rd = off + 3 + 3 * i
    u, pos, jac, target, lower, upper, dual = tick_views(out, n)
    for r in range(3):
        pos[r] = trans[r] + (rot[r, 0] * ctrl[off] + rot[r, 1] * ctrl[off + 1] + rot[r, 2] * ctrl[off + 2])
    for j in range(n):
        wx, wy, wz = jac6[3, j], jac6[4, j], jac6[5, j]
        jac[0, j] = jac6[0, j] - (pos[1] * wz - pos[2] * wy)
        jac[1, j] = jac6[1, j] - (pos[2] * wx - pos[0] * wz)
        jac[2, j] = jac6[2, j] - (pos[0] * wy - pos[1] * wx)
    for r in range(3):
        target[r] = (ctrl[rd + r] - pos[r]) / dt
    box_kernel(q, beta, ctrl[2 : 2 + n], ctrl[2 + n : 2 + 2 * n], ctrl[2 + 2 * n : 2 + 3 * n], mask, lower, upper)
    return u, pos, jac, target, lower, upper, dual


@nb.njit(cache=True, nogil=True)
def build_tick(
    q: Array, jac6: Array, rot: Array, trans: Array, mask: NDArray[np.bool_], ctrl: Array, i: int, out: Array
) -> None:  # pragma: no cover - compiled
    """:func:`tick_qp` alone, called from Python: the tick's QP for a backend without a kernel."""
    tick_qp(q, jac6, rot, trans, mask, ctrl, i, out)


@nb.njit(cache=True, nogil=True)
def warm_start(state: Array, lam: Array) -> bool:  # pragma: no cover - compiled
    """Write the held multiplier into ``lam`` (m,) when it has m rows and the backend
    warm-starts, else zeros; whether it did (a warm start)."""
    m = lam.shape[0]
    held = state[WARM] != 0.0 and state[HELD_M] == m
    for r in range(m):
        lam[r] = state[LAM + r] if held else 0.0
    return held


@nb.njit(cache=True, nogil=True)
def keep_warm(state: Array, lam: Array) -> None:  # pragma: no cover - compiled
    """Hold ``lam`` (m,) as the next warm start, when the backend warm-starts and ``m <=
    MAX_ROWS`` (a larger QP, which no task of ftik builds, then starts cold)."""
    m = lam.shape[0]
    if state[WARM] == 0.0 or m > MAX_ROWS:
        state[HELD_M] = 0.0
        return
    for r in range(m):
        state[LAM + r] = lam[r]
    state[HELD_M] = m


@nb.njit(cache=True, nogil=True)
def drop_warm(state: Array) -> None:  # pragma: no cover - compiled
    """Forget the held multiplier: the next solve starts cold."""
    state[HELD_M] = 0.0


@nb.njit(cache=True, nogil=True)
def finish(out: Array, n: int, eq: float, bound: float) -> None:  # pragma: no cover - compiled
    """Write the residuals of ``u`` into ``out`` (:attr:`TickLayout.scalars`)."""
    k = 6 * n + 9
    out[k] = eq
    out[k + 1] = bound


@nb.njit(cache=True, nogil=True)
def settle(
    out: Array, state: Array, jac: Array, target: Array, lower: Array, upper: Array, u: Array, lam: Array,
    optimal: bool,
) -> bool:  # pragma: no cover - compiled
    """The end of a tick kernel's solve: the registry's acceptance check of ``u``
    (:data:`ftik.solvers._residuals.ACCEPT_TOLERANCE`), its residuals written into ``out``, and
    ``lam`` held for the next tick when the backend said ``optimal`` and the check passed;
    whether ``u`` is such a checked optimum."""
    eq, bound, ok = accept(jac, target, lower, upper, u, ACCEPT_TOLERANCE)
    finish(out, u.shape[0], eq, bound)
    if optimal and ok:
        keep_warm(state, lam)
        return True
    return False


@nb.njit(cache=True, nogil=True)
def fallback_tick(
    out: Array, n: int, status: NDArray[np.int8], x: Array, lam: Array, warm: bool
) -> tuple[int, bool]:  # pragma: no cover - compiled
    """The least-squares fallback (:func:`ftik.solvers.fallback.least_squares_kernel`, warm
    state ``status``, ``x``, ``lam`` in/out) of the QP in ``out``, its motion written as ``u``
    with its residuals and shortfall. Returns ``(code, infeasible)``: the kernel's code and
    whether the shortfall is finite and beyond the feasibility tolerance
    (:func:`ftik.solvers.fallback.is_feasible`), i.e. the fallback certified the QP infeasible."""
    u, _, jac, target, lower, upper, _ = tick_views(out, n)
    code, shortfall = least_squares_kernel(jac, target, lower, upper, status, x, lam, u, warm)
    eq, bound, vmax, _ = residuals(jac, target, lower, upper, u)
    finish(out, n, eq, bound)
    out[6 * n + 11] = shortfall
    return code, shortfall == shortfall and shortfall > FEASIBILITY_TOLERANCE * (1.0 + vmax)


@nb.njit(cache=True, nogil=True)
def fallback_first_tick(
    q: Array, jac6: Array, rot: Array, trans: Array, mask: NDArray[np.bool_], ctrl: Array, i: int,
    out: Array, status: NDArray[np.int8], x: Array, lam: Array, warm: bool,
) -> tuple[int, bool]:  # pragma: no cover - compiled
    """:func:`tick_qp`, then :func:`fallback_tick`, in one call: the tick of an infeasible
    stretch, where the fallback's shortfall certifies infeasibility without the backend."""
    tick_qp(q, jac6, rot, trans, mask, ctrl, i, out)
    return fallback_tick(out, q.shape[0], status, x, lam, warm)


@dataclass(frozen=True)
class FusedKernel:
    """What a backend offers :class:`ftik.QPController` for the fused tick.

    Attributes:
        kernel: The compiled tick (module doc).
        state: The backend's persistent state (shared with its ``run``: one warm start).
    """

    kernel: Callable[..., int]
    state: Array
