"""Bare calls: what a user would write to solve the fault-set QP (6) with each library directly,
without ftik, so that the ratio of the two times is ftik's adapter overhead (the fair-timing rule of
:ref:`design-metrics`).

Each entry of :data:`BARE_CALLS` is a factory taking no arguments and returning a callable
``call(qp) -> x``: ``qp`` a :class:`ftik.FaultSetQP` (``J`` (m, n), ``v`` (m,), box (n,)), ``x``
the joint velocity (n,) [rad/s]. The callable keeps the library's persistent/warm state between
calls where the library offers one (set up on the first call, updated in place afterwards;
re-set up if ``(m, n)`` changes). It is the user's best honest code, following each library's
documentation:

* the full QP is passed (no elimination of locked joints: the box ``lo = hi = 0`` expresses
  a lock), with ``H = I`` or ``2I`` and ``f = 0`` (the same optimum);
* the same explicit tolerances ftik publishes for that library (a bare call with default,
  looser tolerances would be a different, cheaper problem);
* no answer check and no status handling: the comparison measures what ftik adds on top.

``FTIK_TO_BARE`` maps each ftik backend name to the bare call it is timed against.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...qp import FaultSetQP
from ...solvers.native import CLARABEL_TOLERANCES, DAQP_TOLERANCES, OSQP_TOLERANCES, PROXQP_TOLERANCES

Array = NDArray[np.float64]
BareCall = Callable[[FaultSetQP], Array]

#: The tolerances the bare calls run with: the very ones ftik's native backends publish.
BARE_TOLERANCES: dict[str, dict[str, float]] = {
    "daqp": DAQP_TOLERANCES,
    "proxqp": PROXQP_TOLERANCES,
    "osqp": OSQP_TOLERANCES,
    "clarabel": CLARABEL_TOLERANCES,
    "quadprog": {},
}


def daqp_solve() -> BareCall:
    """``daqp.solve(H, f, A, bupper, blower, sense)``, the one-shot call of DAQP's README.

    ``H = I`` (n, n), ``f = 0``, ``A = J``; ``bupper = [hi, v]``, ``blower = [lo, v]`` (the first n
    entries are DAQP's simple bounds), ``sense = [0]*n + [5]*m`` (5: equality). DAQP's C code
    works on writable copies, so H and f are passed fresh each call as its README does.
    """
    import daqp

    tol = BARE_TOLERANCES["daqp"]

    def call(qp: FaultSetQP) -> Array:
        m, n = qp.jacobian.shape
        sense = np.zeros(n + m, dtype=np.int32)
        sense[n:] = 5
        bu = np.concatenate([qp.upper, qp.target_velocity])
        bl = np.concatenate([qp.lower, qp.target_velocity])
        # DAQP's Cython signature takes writable memoryviews only; a FaultSetQP's J is read-only
        x, _, _, _ = daqp.solve(np.eye(n), np.zeros(n), np.array(qp.jacobian), bu, bl, sense, **tol)
        return np.asarray(x)

    return call


def daqp_model() -> BareCall:
    """``daqp.Model``: ``setup`` once, then ``update(A=J, bupper=..., blower=...)`` + ``solve()``
    every call, DAQP's recommended interface for real-time use (no allocation per solve; the
    previous active set is the warm start). Data as in :func:`daqp_solve`."""
    import daqp

    state: dict[str, Any] = {}

    def call(qp: FaultSetQP) -> Array:
        m, n = qp.jacobian.shape
        bu = np.concatenate([qp.upper, qp.target_velocity])
        bl = np.concatenate([qp.lower, qp.target_velocity])
        model = state.get("model")
        if model is None or state["shape"] != (m, n):
            sense = np.zeros(n + m, dtype=np.int32)
            sense[n:] = 5
            model = daqp.Model()
            model.settings = dict(BARE_TOLERANCES["daqp"])
            model.setup(np.eye(n), np.zeros(n), np.array(qp.jacobian), bu, bl, sense)
            state.update(model=model, shape=(m, n))
        else:
            model.update(A=np.array(qp.jacobian), bupper=bu, blower=bl)  # writable, as for daqp.solve
        x, _, _, _ = model.solve()
        return np.asarray(x)

    return call


def quadprog_solve() -> BareCall:
    """``quadprog.solve_qp(G, a, C, b, meq)`` with ``G = I``, ``a = 0``, ``C = [J^T, I, -I]``
    (n, m + 2n), ``b = [v, lo, -hi]``, ``meq = m``. quadprog has no persistent state; the user
    keeps ``C``'s constant identity blocks in a buffer and writes ``J^T`` into it, and passes
    ``factorized=True`` (``G = I`` is its own inverse Cholesky factor, so quadprog skips the
    factorisation)."""
    import quadprog

    state: dict[str, Any] = {}

    def call(qp: FaultSetQP) -> Array:
        m, n = qp.jacobian.shape
        if state.get("shape") != (m, n):
            eye = np.eye(n)
            state.update(shape=(m, n), G=eye, a=np.zeros(n), C=np.hstack([np.zeros((n, m)), eye, -eye]))
        C = state["C"]
        C[:, :m] = qp.jacobian.T
        b = np.concatenate([qp.target_velocity, qp.lower, -qp.upper])
        return np.asarray(quadprog.solve_qp(state["G"], state["a"], C, b, m, True)[0])

    return call


def proxqp_dense(precondition: bool = True) -> BareCall:
    """``proxsuite.proxqp.dense.QP(n, m, 0, box_constraints=True)``: ``init`` once, then
    ``update(A=J, b=v, l_box=lo, u_box=hi)`` + ``solve()``, warm-started from the previous
    result (``InitialGuess.WARM_START_WITH_PREVIOUS_RESULT``), as ProxQP's docs recommend for a
    sequence of QPs of the same size. ``H = I``, ``g = 0``; every published setting of
    ``PROXQP_TOLERANCES`` (``eps_abs``, ``eps_rel``, ``max_iter``, ``max_iter_in``). A careful
    user checks the status: a warm start from a distant problem can end in a false "primal
    infeasible", so that case is re-solved cold (never triggered on a smooth trajectory).

    ``precondition``: ProxQP's Ruiz equilibration at ``init`` (its default). ftik's adapter runs
    without it (hostile rows made it spin for seconds), which costs it one more ProxQP iteration
    on the paper circle; :func:`proxqp_bounded` is this call with the adapter's settings."""
    from proxsuite import proxqp

    state: dict[str, Any] = {}

    def call(qp: FaultSetQP) -> Array:
        m, n = qp.jacobian.shape
        solver = state.get("qp")
        if solver is None or state["shape"] != (m, n):
            solver = proxqp.dense.QP(n, m, 0, True)
            for k, v in BARE_TOLERANCES["proxqp"].items():
                setattr(solver.settings, k, int(v) if k in ("max_iter", "max_iter_in") else v)
            solver.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            solver.init(
                np.eye(n),
                np.zeros(n),
                qp.jacobian,
                qp.target_velocity,
                None,
                None,
                None,
                qp.lower,
                qp.upper,
                compute_preconditioner=precondition,
            )
            state.update(qp=solver, shape=(m, n))
        else:
            solver.update(A=qp.jacobian, b=qp.target_velocity, l_box=qp.lower, u_box=qp.upper)
        solver.solve()
        if solver.results.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            solver.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
            solver.solve()
            solver.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return np.array(solver.results.x)

    return call


def proxqp_bounded() -> BareCall:
    """:func:`proxqp_dense` with the settings ftik's ``proxqp-native`` runs with (preconditioner
    off): the same-settings comparison of :ref:`design-metrics`, so that the ratio measures glue only."""
    return proxqp_dense(precondition=False)


def _csc_stack(m: int, n: int, blocks: int) -> Any:
    """CSC matrix with the pattern of ``[J; I]`` (``blocks = 1``) or ``[J; I; -I]``
    (``blocks = 2``), every J entry stored (even zeros), data ordered column by column as
    ``[J[:, j], 1 (, -1)]``."""
    import scipy.sparse as sp

    per = m + blocks
    indptr = np.arange(0, per * n + 1, per)
    rows = np.empty((n, per), dtype=np.int64)
    rows[:, :m] = np.arange(m)
    rows[:, m] = m + np.arange(n)
    if blocks == 2:
        rows[:, m + 1] = m + n + np.arange(n)
    data = np.zeros((n, per))
    data[:, m] = 1.0
    if blocks == 2:
        data[:, m + 1] = -1.0
    return sp.csc_matrix((data.ravel(), rows.ravel(), indptr), shape=(m + blocks * n, n))


def osqp_persistent() -> BareCall:
    """``osqp.OSQP``: ``setup(P=I, q=0, A=[J; I], l=[v, lo], u=[v, hi])`` once, then
    ``update(Ax=..., l=..., u=...)`` + ``solve()`` (OSQP warm-starts from the previous solution
    by default). ``A``'s sparsity pattern keeps every J entry so ``Ax`` can be updated in place;
    ``Ax`` is ``[J; 1]`` flattened column by column. Polishing on, as ftik."""
    import osqp
    import scipy.sparse as sp

    state: dict[str, Any] = {}

    def call(qp: FaultSetQP) -> Array:
        m, n = qp.jacobian.shape
        lower = np.concatenate([qp.target_velocity, qp.lower])
        upper = np.concatenate([qp.target_velocity, qp.upper])
        ax = state.get("ax")
        if ax is None or state["shape"] != (m, n):
            ax = np.ones((m + 1, n), order="F")
            ax[:m] = qp.jacobian
            A = _csc_stack(m, n, 1)
            A.data[:] = ax.ravel(order="F")
            solver = osqp.OSQP()
            solver.setup(
                sp.eye(n, format="csc"),
                np.zeros(n),
                A,
                lower,
                upper,
                verbose=False,
                polishing=True,
                **BARE_TOLERANCES["osqp"],
            )
            state.update(ax=ax, shape=(m, n), solver=solver)
        else:
            ax[:m] = qp.jacobian
            state["solver"].update(Ax=ax.ravel(order="F"), l=lower, u=upper)
        return np.asarray(state["solver"].solve(raise_error=False).x)

    return call


def clarabel_persistent() -> BareCall:
    """``clarabel.DefaultSolver(P=I, q=0, A=[J; I; -I], b=[v, hi, -lo], [ZeroCone(m),
    NonnegativeCone(2n)])`` built once, then ``update(A=..., b=...)`` + ``solve()``
    (Clarabel's data-update interface, which skips the symbolic setup; an interior-point method
    has no warm start)."""
    import clarabel
    import scipy.sparse as sp

    state: dict[str, Any] = {}

    def call(qp: FaultSetQP) -> Array:
        m, n = qp.jacobian.shape
        b = np.concatenate([qp.target_velocity, qp.upper, -qp.lower])
        ax = state.get("ax")
        if ax is None or state["shape"] != (m, n):
            ax = np.empty((m + 2, n), order="F")
            ax[m], ax[m + 1] = 1.0, -1.0
            ax[:m] = qp.jacobian
            A = _csc_stack(m, n, 2)
            A.data[:] = ax.ravel(order="F")
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            for k, v in BARE_TOLERANCES["clarabel"].items():
                setattr(settings, k, v)
            cones = [clarabel.ZeroConeT(m), clarabel.NonnegativeConeT(2 * n)]
            solver = clarabel.DefaultSolver(sp.eye(n, format="csc"), np.zeros(n), A, b, cones, settings)
            state.update(ax=ax, shape=(m, n), solver=solver)
        else:
            ax[:m] = qp.jacobian
            state["solver"].update(A=ax.ravel(order="F"), b=b)
        return np.asarray(state["solver"].solve().x)

    return call


#: Library name -> factory of its bare call.
BARE_CALLS: dict[str, Callable[[], BareCall]] = {
    "daqp": daqp_solve,
    "daqp-model": daqp_model,
    "quadprog": quadprog_solve,
    "proxqp": proxqp_dense,
    "proxqp-bounded": proxqp_bounded,
    "osqp": osqp_persistent,
    "clarabel": clarabel_persistent,
}

#: ftik backend name -> the bare call it is compared with (the library's fastest honest use).
FTIK_TO_BARE: dict[str, str] = {
    "daqp": "daqp",
    "daqp-native": "daqp",
    "quadprog": "quadprog",
    "quadprog-native": "quadprog",
    "proxqp": "proxqp",
    "proxqp-native": "proxqp",
    "osqp": "osqp",
    "osqp-native": "osqp",
    "clarabel": "clarabel",
    "clarabel-native": "clarabel",
}
