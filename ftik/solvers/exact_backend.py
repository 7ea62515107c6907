"""The ``exact`` backend: :func:`ftik.solvers.exact.dual_newton`, warm-started from its last dual."""

from __future__ import annotations

from ..qp import FaultSetQP
from .base import Array, RawResult
from .exact import TOLERANCE, dual_newton


class ExactBackend:
    """Semismooth-Newton reference. Options: ``tol`` [m/s] (relative to 1+|v_d|), ``max_iter``,
    ``warm_start`` (reuse the previous tick's multiplier, default ``True``)."""

    def __init__(self, tol: float = TOLERANCE, max_iter: int = 100, warm_start: bool = True) -> None:
        self.tolerances = {"equality_tol": float(tol)}
        self.max_iter = int(max_iter)
        self.warm_start = bool(warm_start)
        self._lam: Array | None = None

    def run(self, qp: FaultSetQP) -> RawResult:
        lam0 = self._lam if self.warm_start and self._lam is not None and self._lam.shape[0] == qp.m else None
        u, lam, status, it = dual_newton(
            qp.jacobian, qp.target_velocity, qp.lower, qp.upper, lam0, self.tolerances["equality_tol"], self.max_iter
        )
        if status != "optimal" and lam0 is not None:  # a stale warm start must not cost a tick
            u, lam, status, it2 = dual_newton(
                qp.jacobian,
                qp.target_velocity,
                qp.lower,
                qp.upper,
                None,
                self.tolerances["equality_tol"],
                self.max_iter,
            )
            it += it2
        self._lam = lam if status == "optimal" else None
        return RawResult(u if status == "optimal" else None, status, it, lam)

    def reset(self) -> None:
        self._lam = None
