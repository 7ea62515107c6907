"""The ``exact`` backend: :func:`ftik.solvers.exact.dual_newton_kernel`, warm-started from its
last dual (a cold retry when the warm start does not end optimal)."""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..qp import FaultSetQP
from .base import Array, RawResult
from .exact import INFEASIBLE, OPTIMAL, STATUS, TOLERANCE, dual_newton_kernel
from .fused import (
    INFEASIBLE_TICK,
    OPTIONS,
    UNSETTLED_TICK,
    FusedKernel,
    drop_warm,
    keep_warm,
    new_state,
    settle,
    tick_qp,
    warm_start,
)  # fmt: skip


@nb.njit(cache=True, nogil=True)
def exact_tick(
    q: Array,
    jac6: Array,
    rot: Array,
    trans: Array,
    mask: NDArray[np.bool_],
    ctrl: Array,
    i: int,
    state: Array,
    out: Array,
) -> int:  # pragma: no cover - compiled
    """One position tick after Pinocchio's ``computeJointJacobians``, compiled (the contract of
    :mod:`ftik.solvers.fused`): :func:`ftik.solvers.fused.tick_qp`, the exact solve warm-started
    from the held multiplier and the registry's acceptance check. ``state`` options: ``tol``,
    ``max_iter``. The held multiplier changes only on a checked optimum."""
    u, _, jac, target, lower, upper, lam = tick_qp(q, jac6, rot, trans, mask, ctrl, i, out)
    warm_start(state, lam)
    code, it = dual_newton_kernel(jac, target, lower, upper, lam, u, state[OPTIONS], int(state[OPTIONS + 1]))
    if settle(out, state, jac, target, lower, upper, u, lam, code == OPTIMAL):
        return it
    return INFEASIBLE_TICK if code == INFEASIBLE else UNSETTLED_TICK


@nb.njit(cache=True, nogil=True)
def exact_run(
    jac: Array, v: Array, lo: Array, hi: Array, state: Array, lam: Array, u: Array
) -> tuple[int, int]:  # pragma: no cover - compiled
    """:meth:`ExactBackend.run` compiled: the solve warm-started from the held multiplier (a cold
    retry when the warm start does not end optimal), the multiplier held on success and dropped
    otherwise. ``lam`` (m,) and ``u`` (n,) are written. Returns ``(code, iterations)``."""
    m = jac.shape[0]
    warm = warm_start(state, lam)
    tol, max_iter = state[OPTIONS], int(state[OPTIONS + 1])
    code, it = dual_newton_kernel(jac, v, lo, hi, lam, u, tol, max_iter)
    if code != OPTIMAL and warm:  # a stale warm start must not cost a tick
        for r in range(m):
            lam[r] = 0.0
        code, it2 = dual_newton_kernel(jac, v, lo, hi, lam, u, tol, max_iter)
        it += it2
    if code == OPTIMAL:
        keep_warm(state, lam)
    else:
        drop_warm(state)
    return code, it


class ExactBackend:
    """Semismooth-Newton reference. Options: ``tol`` [m/s] (relative to 1+|v_d|), ``max_iter``,
    ``warm_start`` (reuse the previous tick's multiplier, default ``True``)."""

    def __init__(self, tol: float = TOLERANCE, max_iter: int = 100, warm_start: bool = True) -> None:
        self.tolerances = {"equality_tol": float(tol)}
        self.max_iter = int(max_iter)
        self.warm_start = bool(warm_start)
        self._tol = float(tol)
        #: The warm-start multiplier and options, shared by :meth:`run` and the fused tick.
        self._state = new_state(self.warm_start, (self._tol, float(self.max_iter)))
        #: :func:`exact_tick` serves this backend's position ticks (see :class:`ftik.QPController`).
        self.fused = FusedKernel(exact_tick, self._state)

    def run(self, qp: FaultSetQP) -> RawResult:
        # a FaultSetQP's arrays are float64 already; numba takes any layout (a C-contiguous
        # read-only array is what both constructors give, so one specialisation serves)
        jac, v, lo, hi = qp.jacobian, qp.target_velocity, qp.lower, qp.upper
        m, n = jac.shape
        lam, u = np.empty(m), np.empty(n)
        code, it = exact_run(jac, v, lo, hi, self._state, lam, u)
        return RawResult(u if code == OPTIMAL else None, STATUS[code], it, lam)

    def reset(self) -> None:
        drop_warm(self._state)
