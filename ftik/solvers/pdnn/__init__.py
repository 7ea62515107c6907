r"""The primal–dual neural network (7) of Li et al. 2020 as a QP backend (``"pdnn"``).

The network

.. math::

    \epsilon \dot u = -u + P_\Omega(u - k u - J^T\lambda), \qquad
    \epsilon \dot\lambda = J u - v_d                                        \tag{7}

has as equilibria exactly the KKT points (8) of the fault-set QP (6): ``P_Omega(u - k u -
J^T lambda) = u`` and ``J u = v_d``. For any ``k > 0`` the fixed point ``u`` is the optimum of
(6) and ``lambda / k`` its multiplier in the convention of :mod:`ftik.solvers.exact`
(``u = clip(-J^T lambda_exact, u_lo, u_hi)``).

Two integrators of the same network (``method=``), one module each
-------------------------------------------------------------------
``"newton"`` (default, :mod:`ftik.solvers.pdnn.newton`): the free-set preconditioned network
(7'), a few steps per tick on every problem met so far; its step and its face polish are the
dual-Newton core it shares with ``exact`` (:mod:`ftik.solvers.dual_newton_core`).
``"euler"`` (:mod:`ftik.solvers.pdnn.euler`): the paper's network (7) as it stands, explicit
Euler with a fixed step, kept selectable for comparison: its step count grows like
``kappa(J_F)^2`` and it cannot finish near-singular problems.

Statuses and infeasibility (both methods)
-----------------------------------------
``"optimal"`` (stopping rule met), ``"max_iter"`` (the cap was hit),
``"infeasible"``, ``"diverged"`` (a non-finite state); codes in
:mod:`ftik.solvers.pdnn.status`. On an infeasible problem (7) never converges: ``lambda`` grows
without bound while ``u`` settles at ``argmin_box g^T J u`` with ``g = J u - v_d`` the
shortfall. Rather than spend the whole cap, the loop tests a Farkas certificate
(``detect_infeasible``, on by default; every 32 steps for ``"euler"``, every step and on every
unbounded search ray for ``"newton"``): if ``sum_j min(c_j lo_j, c_j hi_j) > g^T v_d`` for
``c = J^T g`` (by a margin of 1e-12 of a bound on the test's rounding,
:func:`ftik.solvers.dual_newton_core.certifies_infeasible`), no point of the box meets
``J u = v_d``, and the run stops with ``"infeasible"``. This is a stopping test only — it does
not alter the trajectory — and it can never fire on a feasible problem. Either way the status
is not ``"optimal"`` and the registry substitutes the least-squares fallback. A non-converged
state is not kept for warm starting.

The loops are compiled by numba with ``cache=True``; the first call compiles them (or loads
them from the cache). Call :func:`warmup` to pay that cost up front and measure it.
"""

from __future__ import annotations

import time

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..._validate import positive
from ...exceptions import InvalidInput
from ...qp import FaultSetQP
from ..base import Array, RawResult
from ..dual_newton_core import CERTIFICATE_MARGIN
from ..dual_newton_core import RCOND as POLISH_RCOND
from ..fused import (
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
from .euler import CERTIFICATE_EVERY, MAX_ITER, STEP, pdnn_kernel
from .newton import DEAD_REL, MU_REL, NEWTON_MAX_ITER, POLISH_GAP_FACTOR, STALL_STEPS, TOLERANCE, pdnn_solve_kernel
from .status import CAPPED, DIVERGED, INFEASIBLE, OPTIMAL, STATUS

__all__ = [
    "CERTIFICATE_EVERY", "CERTIFICATE_MARGIN", "DEAD_REL", "MAX_ITER", "METHODS", "MU_REL", "NEWTON_MAX_ITER",
    "POLISH_GAP_FACTOR", "POLISH_RCOND", "STALL_STEPS", "STEP", "TOLERANCE", "PdnnBackend", "pdnn_kernel", "pdnn_run",
    "pdnn_solve_kernel", "pdnn_tick", "warmup",
]  # fmt: skip

# the names the tick code and the backend below use for the status codes
_OPTIMAL, _MAX_ITER, _DIVERGED, _INFEASIBLE, _STATUS = OPTIMAL, CAPPED, DIVERGED, INFEASIBLE, STATUS


def _readonly_c(a: Array) -> Array:
    """The array as read-only C-contiguous float64 (one numba specialisation for all calls)."""
    if a.flags.c_contiguous and not a.flags.writeable and a.dtype == np.float64:
        return a
    out = np.ascontiguousarray(a, dtype=np.float64).copy()
    out.setflags(write=False)
    return out


def warmup() -> float:
    """Compile (or load from numba's cache) the PDNN loop; return the seconds it took.

    The first :meth:`PdnnBackend.run` does this implicitly; call it beforehand to keep compile
    time out of timings.
    """
    t0 = time.perf_counter()
    qp = FaultSetQP(np.eye(3, 7), np.full(3, 0.1), -np.ones(7), np.ones(7))
    PdnnBackend(warm_start=False).run(qp)
    return time.perf_counter() - t0


#: Names of the integrators of (7) that :class:`PdnnBackend` offers (``method=``).
METHODS = ("newton", "euler")


@nb.njit(cache=True, nogil=True)
def pdnn_tick(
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
    :mod:`ftik.solvers.fused`): :func:`ftik.solvers.fused.tick_qp`, then
    :func:`pdnn_solve_kernel` warm from the held ``lambda`` and the registry's acceptance check.
    ``state`` options: ``k``, ``tol``, ``max_iter``, ``certify``. The held ``lambda`` is kept on
    a checked optimum and dropped on a certified infeasible QP (as :meth:`PdnnBackend.run`)."""
    u, _, jac, target, lower, upper, lam = tick_qp(q, jac6, rot, trans, mask, ctrl, i, out)
    warm_start(state, lam)
    k = state[OPTIONS]
    code, steps, _, _, _ = pdnn_solve_kernel(
        jac, target, lower, upper, u, lam, k, state[OPTIONS + 1], int(state[OPTIONS + 2]), state[OPTIONS + 3] != 0.0
    )
    checked = settle(out, state, jac, target, lower, upper, u, lam, code == _OPTIMAL)
    if k != 1.0:  # the dual written is the multiplier of (6), lambda / k (the held one stays lambda)
        for r in range(3):
            lam[r] /= k
    if checked:
        return steps
    if code == _INFEASIBLE:
        drop_warm(state)
        return INFEASIBLE_TICK
    return UNSETTLED_TICK


@nb.njit(cache=True, nogil=True)
def pdnn_run(
    jac: Array, v: Array, lo: Array, hi: Array, u: Array, lam: Array, state: Array
) -> tuple[int, int, float, float, bool, bool]:  # pragma: no cover - compiled
    """:func:`pdnn_solve_kernel` from the held ``lambda`` of ``state`` (zeros when none is
    held), the final ``lambda`` held on an optimum and dropped otherwise (what
    :meth:`PdnnBackend.run` does for ``"newton"``). ``u``, ``lam`` written. Returns the kernel's
    ``(code, steps, residual, tau, polished)`` and whether it started warm."""
    warm = warm_start(state, lam)
    code, steps, re, tau, polished = pdnn_solve_kernel(
        jac, v, lo, hi, u, lam, state[OPTIONS], state[OPTIONS + 1], int(state[OPTIONS + 2]), state[OPTIONS + 3] != 0.0
    )
    if code == _OPTIMAL:
        keep_warm(state, lam)
    else:
        drop_warm(state)
    return code, steps, re, tau, polished, warm


class PdnnBackend:
    """The PDNN (7) run in fast time to its fixed point, warm-started tick to tick.

    Args:
        eps: The network's time constant ``epsilon`` [s] (> 0). It does not change the fixed
            point or the fast-time trajectory; it converts fast time into the analog
            network's settling time ``info["network_time_s"] = eps * tau``.
        k: The network's gain ``k`` (> 0).
        tol: KKT residual tolerance of (8), absolute [rad/s and m/s] (> 0).
        max_iter: Cap on steps (>= 1); default 200 for ``"newton"``, 100 000 for ``"euler"``.
        warm_start: Start each call from the previous converged ``(u, lambda)`` (the state is
            dropped after a non-converged call or when the problem's shape changes, and the warm
            ``u`` is clipped into the new box).
        step: Euler step as a fraction of the stability bound, in (0, 1) (``"euler"`` only).
        detect_infeasible: Stop early with status ``"infeasible"`` when the Farkas certificate
            (module doc) proves that ``J u = v_d`` is out of the box's reach.
        method: ``"newton"`` (default): the free-set preconditioned network, explicit Euler with
            exact line search (:func:`pdnn_solve_kernel`); ``"euler"``: the paper's plain
            network, explicit Euler with a fixed step (:func:`pdnn_kernel`).

    Raises:
        InvalidInput: a non-positive ``eps``, ``k``, ``tol``, a ``max_iter < 1``, ``step``
            outside (0, 1) or an unknown ``method``.
    """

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
        if max_iter is None:
            max_iter = NEWTON_MAX_ITER if method == "newton" else MAX_ITER
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise InvalidInput(f"max_iter must be an integer >= 1, got {max_iter!r}")
        self.max_iter = int(max_iter)
        self.step = positive(step, "step")
        if self.step >= 1.0:
            raise InvalidInput(f"step is a fraction of the stability bound and must be < 1, got {step!r}")
        self.warm_start = bool(warm_start)
        self.detect_infeasible = bool(detect_infeasible)
        self.tolerances = {"kkt_tol": tol_f, "max_iter": float(self.max_iter)}
        #: The held ``lambda`` and the options, shared by :meth:`run` and the fused tick.
        self._state = new_state(self.warm_start, (self.k, tol_f, float(self.max_iter), float(self.detect_infeasible)))
        #: :func:`pdnn_tick` serves this backend's position ticks (the preconditioned network only).
        self.fused = FusedKernel(pdnn_tick, self._state) if method == "newton" else None
        self._u: Array | None = None  # the held u, for "euler" (whose u is a state of the network)

    def run(self, qp: FaultSetQP) -> RawResult:
        """Run (7) to its fixed point; ``x`` is the projected point ``w`` (in the box exactly)."""
        jac = _readonly_c(qp.jacobian)
        lo = _readonly_c(qp.lower)
        hi = _readonly_c(qp.upper)
        v = _readonly_c(qp.target_velocity)
        m, n = jac.shape
        tol = self.tolerances["kkt_tol"]
        info: dict[str, object]
        if self.method == "newton":  # the warm state is read and kept inside the compiled call
            u, lam = np.empty(n), np.empty(m)
            code, it, re, tau, polished, warm = pdnn_run(jac, v, lo, hi, u, lam, self._state)
            w, rp = u, 0.0  # u = P(-J^T lam / k) exactly: the projection residual is 0 (or polished)
            info = {"polished": bool(polished)}
            status = _STATUS[int(code)]
        else:
            prev_lam, prev_u = np.empty(m), self._u
            warm = warm_start(self._state, prev_lam) and prev_u is not None and prev_u.shape == (n,)
            if not (warm and prev_u is not None):
                prev_u, prev_lam = np.zeros(n), np.zeros(m)
            # the kernel projects u0 into the new box
            u, w, lam, it, rp, re, code, h = pdnn_kernel(
                jac, v, lo, hi, prev_u, prev_lam, self.k, self.step, tol, self.max_iter, self.detect_infeasible
            )
            tau = h * it
            info = {}
            status = _STATUS[int(code)]
            if status == "optimal" and self.warm_start:
                self._u = u
                keep_warm(self._state, lam)
            else:
                self._u = None
                drop_warm(self._state)
        info.update(
            {
                "method": self.method,
                "iterations": int(it),
                "residual_projection": float(rp),
                "residual_equality": float(re),
                # newton: the mean lambda-step (exact line search); euler: the fixed step h
                "step": float(tau / it) if it else 0.0,
                "network_time_s": float(self.eps * tau),
                "warm_started": warm,
                "lambda_raw": lam,
            }
        )
        x = w if status != "diverged" else None
        return RawResult(x, status, int(it), lam if self.k == 1.0 else lam / self.k, info)

    def reset(self) -> None:
        """Forget the warm-start state."""
        self._u = None
        drop_warm(self._state)
