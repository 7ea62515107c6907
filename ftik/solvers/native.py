"""Native calls to DAQP and ProxQP, skipping qpsolvers' per-call conversions, warm-started.

``daqp-native`` passes the previous tick's active set (``sense``) so DAQP starts from it;
``proxqp-native`` passes the previous primal and dual iterates. Tolerances as in
:mod:`ftik.solvers.qpsolvers_backend`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..qp import FaultSetQP
from .base import Array, RawResult, Reduced

DAQP_TOLERANCES = {"primal_tol": 1e-12, "dual_tol": 1e-12}
PROXQP_TOLERANCES = {"eps_abs": 1e-10, "eps_rel": 0.0, "max_iter": 1000}
_EQUALITY = 5  # DAQP sense flag: active + immutable
_EYES: dict[int, tuple[Array, Array]] = {}


def _eye(n: int) -> tuple[Array, Array]:
    """Cached read-only identity Hessian and zero gradient of size n."""
    if n not in _EYES:
        eye, zero = np.eye(n), np.zeros(n)
        eye.setflags(write=False)
        zero.setflags(write=False)
        _EYES[n] = (eye, zero)
    return _EYES[n]


class DaqpNative:
    """DAQP through ``daqp.solve`` with the box as simple bounds and a warm active set."""

    def __init__(self, warm_start: bool = True, **options: Any) -> None:
        self.options = {**DAQP_TOLERANCES, **options}
        self.tolerances = {k: float(v) for k, v in self.options.items()}
        self.warm_start = warm_start
        self._sense: dict[bytes, np.ndarray] = {}

    def run(self, qp: FaultSetQP) -> RawResult:
        import daqp

        red = Reduced.of(qp)
        nf, m = int(red.free.sum()), qp.m
        if nf == 0:
            return red.trivial()
        key = red.free.tobytes()
        sense = np.zeros(nf + m, dtype=np.int32)
        if self.warm_start and key in self._sense:
            sense[:nf] = self._sense[key]
        sense[nf:] = _EQUALITY
        upper = np.concatenate([red.upper, red.target])
        lower = np.concatenate([red.lower, red.target])
        try:  # fresh H and f: DAQP wants writable buffers
            x, _, flag, info = daqp.solve(np.eye(nf), np.zeros(nf), red.jacobian, upper, lower, sense, **self.options)
        except (ValueError, RuntimeError) as exc:
            self._sense = {}
            return RawResult(None, "failed", info={"error": str(exc)[:300]})
        if flag < 1 or not np.isfinite(x).all():
            self._sense.pop(key, None)
            return RawResult(None, "infeasible" if flag == -1 else "failed", info={"exitflag": int(flag)})
        lam = np.asarray(info["lam"], dtype=float)
        if self.warm_start:  # remember which bounds were active, for the next tick
            self._sense = {key: (np.abs(lam[:nf]) > 0).astype(np.int32)}
        return RawResult(red.expand(np.asarray(x, dtype=float)), "optimal", int(info["iterations"]), lam[nf:])

    def reset(self) -> None:
        self._sense = {}


class ProxqpNative:
    """ProxQP dense through ``proxsuite.proxqp.dense.solve`` with box constraints, warm-started
    from the previous primal/dual iterates when the set of locked joints is unchanged."""

    def __init__(self, warm_start: bool = True, **options: Any) -> None:
        self.options = {**PROXQP_TOLERANCES, **options}
        self.tolerances = {k: float(v) for k, v in self.options.items()}
        self.warm_start = warm_start
        self._prev: tuple[bytes, Array, Array] | None = None

    def run(self, qp: FaultSetQP) -> RawResult:
        from proxsuite import proxqp

        red = Reduced.of(qp)
        nf = int(red.free.sum())
        if nf == 0:
            return red.trivial()
        key = red.free.tobytes()
        warm: dict[str, Any] = {}
        if self.warm_start and self._prev is not None and self._prev[0] == key:
            warm = {"x": self._prev[1], "y": self._prev[2], "initial_guess": proxqp.InitialGuess.WARM_START}
        eye, zero = _eye(nf)
        try:
            res = proxqp.dense.solve(
                eye,
                zero,
                red.jacobian,
                red.target,
                None,
                None,
                None,
                l_box=red.lower,
                u_box=red.upper,
                **self.options,
                **warm,
            )
        except (ValueError, RuntimeError) as exc:
            self._prev = None
            return RawResult(None, "failed", info={"error": str(exc)[:300]})
        status = res.info.status
        if status != proxqp.QPSolverOutput.PROXQP_SOLVED or not np.all(np.isfinite(res.x)):
            self._prev = None
            return RawResult(None, "failed", int(res.info.iter), info={"raw": str(status)})
        self._prev = (key, np.array(res.x), np.array(res.y))
        return RawResult(red.expand(np.array(res.x)), "optimal", int(res.info.iter), np.array(res.y))

    def reset(self) -> None:
        self._prev = None
