"""The ``exact`` backend: :func:`ftik.solvers.exact.dual_newton_kernel`, warm-started from its
last dual (a cold retry when the warm start does not end optimal)."""

from __future__ import annotations

import numpy as np

from ..qp import FaultSetQP
from .base import Array, RawResult
from .exact import OPTIMAL, STATUS, TOLERANCE, dual_newton_kernel


class ExactBackend:
    """Semismooth-Newton reference. Options: ``tol`` [m/s] (relative to 1+|v_d|), ``max_iter``,
    ``warm_start`` (reuse the previous tick's multiplier, default ``True``)."""

    def __init__(self, tol: float = TOLERANCE, max_iter: int = 100, warm_start: bool = True) -> None:
        self.tolerances = {"equality_tol": float(tol)}
        self.max_iter = int(max_iter)
        self.warm_start = bool(warm_start)
        self._tol = float(tol)
        self._lam: Array | None = None  # multiplier of the last optimal solve (m,)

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

    def reset(self) -> None:
        self._lam = None
