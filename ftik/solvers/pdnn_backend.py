"""The ``pdnn`` backend: the primal-dual neural network (7) (:mod:`ftik.solvers.pdnn`) run to
its fixed point every tick, warm-started: its steps (one per integrator) for the compiled
entries of :mod:`ftik.solvers.tick.template`."""

from __future__ import annotations

import time
from typing import Any

import numba as nb
import numpy as np

from .._validate import positive, positive_int
from ..exceptions import InvalidInput
from ..layout import Index, get, mat, put, vec
from ..problem import Problem, rows, task
from ..qp import FaultSetQP
from .base import Array, Backend, Kernel, RawResult
from .pdnn import MAX_ITER, NEWTON_MAX_ITER, STEP, TOLERANCE, pdnn_kernel, pdnn_solve_kernel
from .pdnn.euler import pdnn_rows_kernel
from .rows import NETWORK, inner_solver
from .status import RAW_DIVERGED, RAW_INFEASIBLE, RAW_OPTIMAL, RAW_STATUS
from .tick.layouts import PDNN_EULER, PDNN_NEWTON, Options, Out, State
from .tick.settle import rows_step, warm_start

#: Names of the integrators of (7) that :class:`PdnnBackend` offers (``method=``).
METHODS = ("newton", "euler")


class PdnnOptions(Options):
    """Options of ``pdnn`` in its solver state."""

    K = "", "the network's gain k"
    TOL = "rad/s, m/s", "KKT residual tolerance of (8)"
    MAX_ITER = "", "cap on steps"
    CERTIFY = "", "1: stop early on a Farkas certificate of infeasibility"
    STEP = "", "Euler step as a fraction of the stability bound (plain network)"


#: ``Out.EXTRAS`` of ``pdnn``: polished (newton) / projection residual (euler), equality
#: residual, fast time travelled tau, Euler step h (euler; 0 for newton).
_POLISHED, _RESIDUAL_EQ, _TAU, _H = 0, 1, 2, 3


@nb.njit(cache=True, error_model="numpy", nogil=True)
def newton_step(prob: Array, state: Array, out: Array) -> tuple[int, bool]:  # pragma: no cover - compiled
    """The preconditioned network (:func:`ftik.solvers.pdnn.pdnn_solve_kernel`) on ``prob``
    warm from the held ``lambda``; the raw code and whether ``U`` is an answer (not after
    divergence)."""
    opts = vec(state, State.OPTIONS)
    if mat(prob, Problem.ROWS).shape[0]:  # inequality rows: the active set around the same network
        inner = inner_solver(NETWORK, opts[PdnnOptions.TOL], int(opts[PdnnOptions.MAX_ITER]), opts[PdnnOptions.K],
                             opts[PdnnOptions.CERTIFY] != 0.0)  # fmt: skip
        code, steps, warm = rows_step(inner, prob, state, out)
        extras = vec(out, Out.EXTRAS)
        extras[_POLISHED], extras[_RESIDUAL_EQ], extras[_TAU], extras[_H] = 0.0, np.nan, np.nan, 0.0
        put(out, Out.ITERATIONS, float(steps))
        put(out, Out.WARM_STARTED, 1.0 if warm else 0.0)
        return code, code != RAW_DIVERGED
    jac, v, lo, hi = task(prob)
    u, lam = vec(out, Out.U), vec(out, Out.DUAL)
    warm = warm_start(state, lam)
    code, steps, re, tau, polished = pdnn_solve_kernel(
        jac, v, lo, hi, u, lam, opts[PdnnOptions.K], opts[PdnnOptions.TOL], int(opts[PdnnOptions.MAX_ITER]),
        opts[PdnnOptions.CERTIFY] != 0.0,
    )  # fmt: skip
    if code != RAW_OPTIMAL and code != RAW_INFEASIBLE and warm:
        # a warm start from an unrelated problem (a 1e12 multiplier) can strand the network on a
        # rounding plateau its own restart rule does not see; the fixed point does not depend on
        # the start, so a cold run settles it (as exact's retry does)
        lam[:] = 0.0
        code, again, re, tau, polished = pdnn_solve_kernel(
            jac, v, lo, hi, u, lam, opts[PdnnOptions.K], opts[PdnnOptions.TOL], int(opts[PdnnOptions.MAX_ITER]),
            opts[PdnnOptions.CERTIFY] != 0.0,
        )  # fmt: skip
        steps += again
    extras = vec(out, Out.EXTRAS)
    extras[_POLISHED], extras[_RESIDUAL_EQ], extras[_TAU], extras[_H] = 1.0 if polished else 0.0, re, tau, 0.0
    put(out, Out.ITERATIONS, float(steps))
    put(out, Out.WARM_STARTED, 1.0 if warm else 0.0)
    return code, code != RAW_DIVERGED


@nb.njit(cache=True, error_model="numpy", nogil=True)
def euler_step(prob: Array, state: Array, out: Array) -> tuple[int, bool]:  # pragma: no cover - compiled
    """The paper's plain network (:func:`ftik.solvers.pdnn.pdnn_kernel`) on ``prob`` warm from
    the held ``(u, lambda)``; its projected point ``w`` is the answer. The held state is the
    network's own ``u`` (kept here on an optimum, as the multiplier is by the settle stage)."""
    jac, v, lo, hi = task(prob)
    g, hb = rows(prob)
    u, lam, mu = vec(out, Out.U), vec(out, Out.DUAL), vec(out, Out.DUAL_ROWS)
    opts = vec(state, State.OPTIONS)
    warm = warm_start(state, lam) and get(state, State.HELD_U) != 0.0
    u0 = vec(state, State.HELD_X)
    if not warm:
        u0[:] = 0.0
        lam[:] = 0.0
        vec(state, State.LAMBDA_ROWS)[:] = 0.0
    if g.shape[0]:  # inequality rows: the network with their multipliers in its state
        state_u, w, lam_out, mu_out, it, rp, re, code, h = pdnn_rows_kernel(
            jac, v, lo, hi, g, hb, u0, lam, vec(state, State.LAMBDA_ROWS), opts[PdnnOptions.K],
            opts[PdnnOptions.STEP], opts[PdnnOptions.TOL], int(opts[PdnnOptions.MAX_ITER]),
        )  # fmt: skip
        mu[:] = mu_out
        if code == RAW_OPTIMAL:
            vec(state, State.LAMBDA_ROWS)[:] = mu_out
    else:
        state_u, w, lam_out, it, rp, re, code, h = pdnn_kernel(
            jac, v, lo, hi, u0, lam, opts[PdnnOptions.K], opts[PdnnOptions.STEP], opts[PdnnOptions.TOL],
            int(opts[PdnnOptions.MAX_ITER]), opts[PdnnOptions.CERTIFY] != 0.0,
        )  # fmt: skip
    u[:] = w
    lam[:] = lam_out
    ok = code == RAW_OPTIMAL and get(state, State.WARM) != 0.0
    if ok:
        u0[:] = state_u
    put(state, State.HELD_U, 1.0 if ok else 0.0)
    extras = vec(out, Out.EXTRAS)
    extras[_POLISHED], extras[_RESIDUAL_EQ], extras[_TAU], extras[_H] = rp, re, h * it, h
    put(out, Out.ITERATIONS, float(it))
    put(out, Out.WARM_STARTED, 1.0 if warm else 0.0)
    return code, code != RAW_DIVERGED


@nb.njit(cache=True, error_model="numpy", nogil=True)
def scale_dual(state: Array, out: Array) -> None:  # pragma: no cover - compiled
    """The dual reported is the multiplier of (6), ``lambda / k`` (the held one stays ``lambda``)."""
    k = vec(state, State.OPTIONS)[PdnnOptions.K]
    if k != 1.0:
        lam, mu = vec(out, Out.DUAL), vec(out, Out.DUAL_ROWS)
        for r in range(lam.shape[0]):
            lam[r] /= k
        for r in range(mu.shape[0]):
            mu[r] /= k


class PdnnBackend(Backend):
    """The PDNN (7) run in fast time to its fixed point, warm-started tick to tick.

    Args:
        eps: The network's time constant ``epsilon`` [s] (> 0). It does not change the fixed
            point or the fast-time trajectory; it converts fast time into the analog
            network's settling time ``info["network_time_s"] = eps * tau``.
        k: The network's gain ``k`` (> 0).
        tol: KKT residual tolerance of (8), absolute [rad/s and m/s] (> 0).
        max_iter: Cap on steps (an integer >= 1); default 200 for ``"newton"``, 100 000 for
            ``"euler"``.
        warm_start: Start each call from the previous converged ``(u, lambda)`` (the state is
            dropped after a non-converged call; a change of the problem's shape starts cold).
        step: Euler step as a fraction of the stability bound, in (0, 1) (``"euler"`` only).
        detect_infeasible: Stop early with status ``"infeasible"`` when the Farkas certificate
            (:mod:`ftik.solvers.pdnn`) proves that ``J u = v_d`` is out of the box's reach.
        method: ``"newton"`` (default): the free-set preconditioned network, explicit Euler with
            exact line search (:func:`~ftik.solvers.pdnn.pdnn_solve_kernel`); ``"euler"``: the
            paper's plain network, explicit Euler with a fixed step
            (:func:`~ftik.solvers.pdnn.pdnn_kernel`).

    Raises:
        InvalidInput: a non-positive ``eps``, ``k``, ``tol``, a ``max_iter`` that is not an
            integer >= 1, ``step`` outside (0, 1) or an unknown ``method``.
    """

    kernel: Kernel

    def __init__(
        self,
        eps: float = 1e-4,
        k: float = 1.0,
        tol: float = TOLERANCE,
        max_iter: int | None = None,
        warm_start: bool = True,
        step: float = STEP,
        detect_infeasible: bool = True,
        method: str = "newton",
    ) -> None:
        if method not in METHODS:
            raise InvalidInput(f"method must be one of {METHODS}, got {method!r}")
        self.method = method
        self.eps = positive(eps, "eps")
        self.k = positive(k, "k")
        tol_f = positive(tol, "tol")
        self.max_iter = positive_int(NEWTON_MAX_ITER if max_iter is None and method == "newton" else
                                     MAX_ITER if max_iter is None else max_iter, "max_iter")  # fmt: skip
        self.step = positive(step, "step")
        if self.step >= 1.0:
            raise InvalidInput(f"step is a fraction of the stability bound and must be < 1, got {step!r}")
        self.warm_start = bool(warm_start)
        self.detect_infeasible = bool(detect_infeasible)
        self.tolerances = {"kkt_tol": tol_f, "max_iter": self.max_iter}
        options = PdnnOptions.pack(k=self.k, tol=tol_f, max_iter=self.max_iter, certify=self.detect_infeasible,
                                   step=self.step)  # fmt: skip
        self.kernel = Kernel(PDNN_NEWTON if method == "newton" else PDNN_EULER, options, self.warm_start, self.info)

    def info(self, out: Array, idx: Index) -> dict[str, Any]:
        """``Solution.info`` of a solve from its ``Out`` array (``idx``: where its fields sit)."""
        polished, residual_eq, tau = out[idx.extras][_POLISHED : _TAU + 1].tolist()
        it = int(out[idx.iterations])
        info: dict[str, Any] = {
            "method": self.method,
            "iterations": it,
            "residual_projection": 0.0 if self.method == "newton" else polished,
            "residual_equality": residual_eq,
            # newton: the mean lambda-step (exact line search); euler: the fixed step h
            "step": tau / it if it else 0.0,
            "network_time_s": self.eps * tau,
            "warm_started": bool(out[idx.warm_started]),
            "lambda_raw": out[idx.dual] * self.k,  # the network's own lambda (the dual is lambda / k)
        }
        if self.method == "newton":
            info["polished"] = polished != 0.0
        return info

    def run(self, qp: FaultSetQP) -> RawResult:
        """Run (7) to its fixed point; ``x`` is the projected point (in the box exactly), unchecked."""
        raw, out, idx = self.kernel.run_alone(qp)
        status = RAW_STATUS[raw]
        x = None if raw == RAW_DIVERGED else out[idx.u]
        return RawResult(x, status, int(out[idx.iterations]), out[idx.dual], self.info(out, idx))

    def reset(self) -> None:
        """Forget the warm-start state."""
        self.kernel.reset()


def warmup() -> float:
    """Compile (or load from numba's cache) the PDNN kernels; return the seconds it took.

    The first solve does this implicitly; call it beforehand to keep compile time out of timings.
    """
    t0 = time.perf_counter()
    qp = FaultSetQP(np.eye(3, 7), np.full(3, 0.1), -np.ones(7), np.ones(7))
    from .registry import Solver

    Solver("pdnn", warm_start=False).solve(qp)
    return time.perf_counter() - t0
