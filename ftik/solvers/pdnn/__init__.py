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

The backend that runs these kernels (options, warm start, the compiled tick) is
:mod:`ftik.solvers.pdnn_backend`. The loops are compiled by numba with ``cache=True``; the first
call compiles them (or loads them from the cache). Call
:func:`ftik.solvers.pdnn_backend.warmup` to pay that cost up front and measure it.
"""

from __future__ import annotations

from ..dual_newton_core import CERTIFICATE_MARGIN
from ..dual_newton_core import RCOND as POLISH_RCOND
from .euler import CERTIFICATE_EVERY, MAX_ITER, STEP, pdnn_kernel
from .newton import DEAD_REL, MU_REL, NEWTON_MAX_ITER, POLISH_GAP_FACTOR, STALL_STEPS, TOLERANCE, pdnn_solve_kernel

__all__ = [
    "CERTIFICATE_EVERY", "CERTIFICATE_MARGIN", "DEAD_REL", "MAX_ITER", "MU_REL", "NEWTON_MAX_ITER",
    "POLISH_GAP_FACTOR", "POLISH_RCOND", "STALL_STEPS", "STEP", "TOLERANCE", "pdnn_kernel", "pdnn_solve_kernel",
]  # fmt: skip
