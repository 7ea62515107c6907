"""The ``exact`` backend: :func:`ftik.solvers.exact.dual_newton_kernel`, warm-started from its
last dual (a cold retry when the warm start does not end optimal)."""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..qp import FaultSetQP, position_tick_qp
from ._residuals import accept
from .base import Array, RawResult
from .exact import INFEASIBLE, OPTIMAL, STATUS, TOLERANCE, dual_newton_kernel

#: Relative acceptance of a fused tick's answer (the registry's ``ACCEPT_TOLERANCE``).
ACCEPT = 1e-6


@nb.njit(cache=True, nogil=True)
def exact_tick(
    q: Array,
    pos: Array,
    jac: Array,
    r_next: Array,
    dt: float,
    beta: float,
    limits: Array,
    mask: NDArray[np.bool_],
    lam: Array,
    tol: float,
    max_iter: int,
) -> tuple[Array, Array, Array, Array, int, int, float, float]:  # pragma: no cover - compiled
    """One position tick after FK+J, compiled: the task velocity ``(r_next - pos) / dt``, the
    box of SPEC §2 (``limits`` rows ``q_min, q_max, qd_max``; ``mask`` locked joints), the exact
    solve warm-started from ``lam`` (in/out) and the registry's acceptance check.

    Returns:
        ``(u, target, lower, upper, code, iterations, equality_residual, bound_violation)``;
        ``code`` 0: ``u`` is the checked optimum, 1: certified infeasible, 2: anything else (the
        caller solves the QP the usual way). New arrays every call (a recorded tick keeps its own).
    """
    target, lower, upper = position_tick_qp(q, pos, r_next, dt, beta, limits, mask)
    u = np.empty(q.shape[0])
    code, it = dual_newton_kernel(jac, target, lower, upper, lam, u, tol, max_iter)
    eq, bound, ok = accept(jac, target, lower, upper, u, ACCEPT)
    out = 0 if code == OPTIMAL and ok else (1 if code == INFEASIBLE else 2)
    return u, target, lower, upper, out, it, eq, bound


class ExactBackend:
    """Semismooth-Newton reference. Options: ``tol`` [m/s] (relative to 1+|v_d|), ``max_iter``,
    ``warm_start`` (reuse the previous tick's multiplier, default ``True``)."""

    def __init__(self, tol: float = TOLERANCE, max_iter: int = 100, warm_start: bool = True) -> None:
        self.tolerances = {"equality_tol": float(tol)}
        self.max_iter = int(max_iter)
        self.warm_start = bool(warm_start)
        self._tol = float(tol)
        self._lam: Array | None = None  # multiplier of the last optimal solve (m,)
        #: :meth:`fused_tick` serves this backend (see :class:`ftik.QPController`).
        self.fused = True

    def run(self, qp: FaultSetQP) -> RawResult:
        # a FaultSetQP's arrays are float64 already; numba takes any layout (a C-contiguous
        # read-only array is what both constructors give, so one specialisation serves)
        jac, v, lo, hi = qp.jacobian, qp.target_velocity, qp.lower, qp.upper
        m, n = jac.shape
        warm = self.warm_start and self._lam is not None and self._lam.shape[0] == m
        lam = self._lam.copy() if warm and self._lam is not None else np.zeros(m)
        u = np.empty(n)
        code, it = dual_newton_kernel(jac, v, lo, hi, lam, u, self._tol, self.max_iter)
        if code != OPTIMAL and warm:  # a stale warm start must not cost a tick
            lam[:] = 0.0
            code, it2 = dual_newton_kernel(jac, v, lo, hi, lam, u, self._tol, self.max_iter)
            it += it2
        ok = code == OPTIMAL
        self._lam = lam if ok else None
        return RawResult(u if ok else None, STATUS[code], it, lam)

    def fused_tick(
        self, q: Array, pos: Array, jac: Array, r_next: Array, dt: float, beta: float, limits: Array,
        mask: NDArray[np.bool_],
    ) -> tuple[Array, Array, Array, Array, int, int, float, float, Array]:
        """:func:`exact_tick` with this backend's warm start; on success the multiplier is kept
        for the next tick (otherwise nothing changes: the caller goes to the fallback on a
        certified infeasible tick, or solves the QP the usual way, warm/cold retry included)."""
        m = jac.shape[0]
        lam = self._lam.copy() if self.warm_start and self._lam is not None and self._lam.shape[0] == m else np.zeros(m)
        u, target, lower, upper, code, it, eq, bound = exact_tick(
            q, pos, jac, r_next, dt, beta, limits, mask, lam, self._tol, self.max_iter
        )
        if code == 0:
            self._lam = lam
        return u, target, lower, upper, code, it, eq, bound, lam

    def reset(self) -> None:
        self._lam = None
