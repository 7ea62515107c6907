"""The ``exact`` backend: :func:`ftik.solvers.exact.dual_newton_kernel`, warm-started from its
last dual (a cold retry when the warm start does not end optimal): its step for the compiled
entries of :mod:`ftik.solvers.tick.template`."""

from __future__ import annotations

import numba as nb

from .._validate import positive, positive_int
from ..layout import mat, put, vec
from ..problem import Problem, task
from ..qp import FaultSetQP
from .base import Array, Backend, Kernel, RawResult
from .exact import OPTIMAL, STATUS, TOLERANCE, dual_newton_kernel
from .rows import EXACT, inner_solver
from .tick.layouts import EXACT_BACKEND, Options, Out, State
from .tick.settle import rows_step, warm_start


class ExactOptions(Options):
    """Options of ``exact`` in its solver state."""

    TOL = "m/s", "equality tolerance relative to 1 + max|v|"
    MAX_ITER = "", "Newton iteration cap"


@nb.njit(cache=True, error_model="numpy", nogil=True)
def exact_step(prob: Array, state: Array, out: Array) -> tuple[int, bool]:  # pragma: no cover - compiled
    """The exact solve of ``prob`` into ``out`` (its ``U`` and ``DUAL``), warm from the held
    multiplier with a cold retry when that does not end optimal. Returns the raw code (the
    kernel's codes are :mod:`ftik.solvers.status`'s) and whether ``U`` is an answer (only an
    optimum is)."""
    opts = vec(state, State.OPTIONS)
    if mat(prob, Problem.ROWS).shape[0]:  # inequality rows: the active set around the same kernel
        inner = inner_solver(EXACT, opts[ExactOptions.TOL], int(opts[ExactOptions.MAX_ITER]), 1.0, False)
        code, it, warm = rows_step(inner, prob, state, out)
        put(out, Out.ITERATIONS, float(it))
        put(out, Out.WARM_STARTED, 1.0 if warm else 0.0)
        return code, code == OPTIMAL
    jac, v, lo, hi = task(prob)
    u, lam = vec(out, Out.U), vec(out, Out.DUAL)
    tol, max_iter = opts[ExactOptions.TOL], int(opts[ExactOptions.MAX_ITER])
    warm = warm_start(state, lam)
    code, it = dual_newton_kernel(jac, v, lo, hi, lam, u, tol, max_iter)
    if code != OPTIMAL and warm:  # a stale warm start must not cost a tick
        lam[:] = 0.0
        code, again = dual_newton_kernel(jac, v, lo, hi, lam, u, tol, max_iter)
        it += again
    put(out, Out.ITERATIONS, float(it))
    put(out, Out.WARM_STARTED, 1.0 if warm else 0.0)
    return code, code == OPTIMAL


class ExactBackend(Backend):
    """Semismooth-Newton reference.

    Args:
        tol: Equality tolerance [m/s], relative to ``1 + max|v_d|``, > 0.
        max_iter: Newton iteration cap, an integer >= 1.
        warm_start: Reuse the previous solve's multiplier (default ``True``).

    Raises:
        InvalidInput: a bad option (named).
    """

    kernel: Kernel

    def __init__(self, tol: float = TOLERANCE, max_iter: int = 100, warm_start: bool = True) -> None:
        self.tolerances = {"equality_tol": positive(tol, "tol")}
        self.max_iter = positive_int(max_iter, "max_iter")
        self.warm_start = bool(warm_start)
        options = ExactOptions.pack(tol=self.tolerances["equality_tol"], max_iter=self.max_iter)
        self.kernel = Kernel(EXACT_BACKEND, options, self.warm_start)

    def run(self, qp: FaultSetQP) -> RawResult:
        """Solve ``qp`` alone (outside a :class:`ftik.Solver`: unchecked), warm from this
        backend's last :meth:`run`."""
        raw, out, idx = self.kernel.run_alone(qp)
        x = out[idx.u] if raw == OPTIMAL else None
        return RawResult(x, STATUS[raw], int(out[idx.iterations]), out[idx.dual])

    def reset(self) -> None:
        self.kernel.reset()
