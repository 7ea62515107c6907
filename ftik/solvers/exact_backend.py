"""The ``exact`` backend: :func:`ftik.solvers.exact.dual_newton_kernel`, warm-started from its
last dual (a cold retry when the warm start does not end optimal), with its compiled tick."""

from __future__ import annotations

import numba as nb

from .._validate import positive, positive_int
from ..layout import put, vec
from ..qp import FaultSetQP
from .base import Array, Backend, Kernel, RawResult
from .exact import OPTIMAL, STATUS, TOLERANCE, dual_newton_kernel
from .tick.layouts import Options, Out, State
from .tick.settle import RAW_SKIPPED, conclude, degrade, hold, settle, shortcut, skip, warm_start
from .tick.stages import begin, finish, prepare


class ExactOptions(Options):
    """Options of ``exact`` in its solver state."""

    TOL = "m/s", "equality tolerance relative to 1 + max|v|"
    MAX_ITER = "", "Newton iteration cap"


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _exact(
    jac: Array, v: Array, lo: Array, hi: Array, state: Array, out: Array, u: Array, lam: Array
) -> tuple[int, bool]:  # pragma: no cover - compiled
    """The exact solve into ``out`` (``u``, ``lam``: its ``U`` and ``DUAL`` views), warm from the
    held multiplier with a cold retry when that does not end optimal. Returns the raw code (the
    kernel's codes are :mod:`ftik.solvers.tick.settle`'s raw codes) and whether ``u`` is an answer
    (only an optimum is)."""
    opts = vec(state, State.OPTIONS)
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


@nb.njit(cache=True, error_model="numpy", nogil=True)
def exact_solve(jac: Array, v: Array, lo: Array, hi: Array, state: Array, out: Array) -> int:  # pragma: no cover
    """One :meth:`ftik.Solver.solve` of ``exact``, compiled: the solve and the settle stage
    into a fresh ``out`` (:class:`~ftik.solvers.tick.layouts.Out`); the settled status code."""
    m, n = jac.shape
    begin(out, n, m)
    u, lam = vec(out, Out.U), vec(out, Out.DUAL)
    raw, answer = _exact(jac, v, lo, hi, state, out, u, lam)
    return settle(state, jac, v, lo, hi, lam, out, raw, answer)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def exact_tick(
    q: Array, jac6: Array, rot: Array, trans: Array, ctrl: Array, state: Array, i: int, out: Array
) -> int:  # pragma: no cover - compiled
    """One controller tick of ``exact`` after Pinocchio's ``computeJointJacobians``, compiled:
    the stages of :mod:`ftik.solvers.tick.stages` around the exact solve, the smooth degraded
    mode on unreachable ticks; the status code."""
    jac, v, lo, hi, u, lam = prepare(q, jac6, rot, trans, ctrl, i, out)
    raw = RAW_SKIPPED
    if not shortcut(ctrl, out):
        raw, answer = _exact(jac, v, lo, hi, state, out, u, lam)
        if conclude(ctrl, state, jac, v, lo, hi, lam, out, raw, answer):
            return finish(ctrl, out)
    degrade(ctrl, jac, v, lo, hi, out, raw)  # the degraded problem, by this same exact kernel
    return finish(ctrl, out)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def exact_tick_ls(
    q: Array, jac6: Array, rot: Array, trans: Array, ctrl: Array, state: Array, i: int, out: Array
) -> int:  # pragma: no cover - compiled
    """:func:`exact_tick` with the least-squares fallback on unreachable ticks (``degraded=
    "least-squares"``; a separate entry so that each mode compiles only its own code)."""
    jac, v, lo, hi, u, lam = prepare(q, jac6, rot, trans, ctrl, i, out)
    if not skip(state, jac, v, lo, hi, out):
        raw, answer = _exact(jac, v, lo, hi, state, out, u, lam)
        settle(state, jac, v, lo, hi, lam, out, raw, answer)
    return finish(ctrl, out)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def exact_run(jac: Array, v: Array, lo: Array, hi: Array, state: Array, out: Array) -> int:  # pragma: no cover
    """The backend's own answer, unchecked (:meth:`ExactBackend.run`): the solve alone, its
    multiplier held on an optimum and dropped otherwise; the raw code."""
    m, n = jac.shape
    begin(out, n, m)
    lam = vec(out, Out.DUAL)
    raw, answer = _exact(jac, v, lo, hi, state, out, vec(out, Out.U), lam)
    hold(state, lam, answer)
    put(out, Out.RAW, float(raw))
    return raw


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
        self.kernel = Kernel(exact_tick, exact_tick_ls, exact_solve, exact_run, options, self.warm_start)

    def run(self, qp: FaultSetQP) -> RawResult:
        """Solve ``qp`` alone (outside a :class:`ftik.Solver`: unchecked), warm from this
        backend's last :meth:`run`."""
        raw, out, idx = self.kernel.run_alone(qp)
        x = out[idx.u] if raw == OPTIMAL else None
        return RawResult(x, STATUS[raw], int(out[idx.iterations]), out[idx.dual])

    def reset(self) -> None:
        self.kernel.reset()
