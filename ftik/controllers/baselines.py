r"""What a user would try instead of the fault-set QP (6): baselines for ``ftik bench``.

Three baselines, each usable on the same :class:`ftik.FaultSetQP` as the QP backends (so the
benchmark feeds them identical problems) and as a controller in a closed loop:

``pinv`` — column-removed pseudoinverse (KDL-style)
    Drop the locked joints' columns and take the minimum-norm solution of the rest,

    .. math:: u_F = J_F^{+} v_d, \qquad u_L = 0,

    with no joint-velocity or joint-position bounds at all. When no bound of (6) is active this
    *is* the optimum of (6); otherwise it leaves the box, and the benchmark reports by how much
    (``bound_violation``) instead of clipping it.

``unaware-qp`` — the fault-unaware QP
    Solve (6) with ``exact`` on the box *without* the locks (a locked joint gets back its
    velocity limits ``[-qd_max, qd_max]``), then let the plant lock the joints: the motion that
    happens is that solution with the locked components set to zero, so ``J u != v_d`` whenever
    the solution wanted to move a locked joint. On identical problems its deviation is therefore
    measured against ``exact`` of the *true* problem. In closed loop it is
    ``run_scenario(..., aware=False)``.

``pink`` — pink's ``solve_ik`` on the same task, see :mod:`ftik.controllers.pink`.

Each is also a controller (:func:`pinv_controller`, :func:`unaware_controller`): a
:class:`ftik.QPController` whose solver is the baseline, run by :func:`ftik.simulate`'s one
plant loop like any other controller.

Timing conventions (see :mod:`ftik.tools.bench`): a baseline's per-problem time is the call
that turns a prebuilt problem into a velocity.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidInput, SolverNotFound
from ..qp import FaultSetQP, Solution
from ..robot import Robot
from ..solvers import Solver
from ..solvers.base import Backend, RawResult, Reduced
from ..solvers.exact import TOLERANCE, dual_newton
from .qp import QPController

Array = NDArray[np.float64]

#: Baseline names accepted by :func:`baseline_solver`.
BASELINES = ("pinv", "unaware-qp")


class PinvBackend(Backend):
    """Column-removed pseudoinverse ``u_F = pinv(J_F) v_d``, ``u_L = 0``; bounds ignored.

    Args:
        rcond: Relative cut-off of small singular values (``numpy.linalg.lstsq``'s ``rcond``).

    The raw status is always ``"optimal"`` in the sense "the pseudoinverse was computed": the
    registry must not replace it by its box-feasible fallback, which would hide the bound
    violations this baseline is there to show.
    """

    def __init__(self, rcond: float = 1e-10) -> None:
        self.rcond = float(rcond)
        self.tolerances = {"rcond": self.rcond}

    def run(self, qp: FaultSetQP) -> RawResult:
        """``u`` [rad/s] (n,) with locked joints exactly at their (zero) bound."""
        red = Reduced.of(qp)
        if not red.free.any():
            return RawResult(red.fixed_value.copy(), "optimal", 0, info={"bounds": "ignored"})
        x_free: Array = np.linalg.lstsq(red.jacobian, red.target, rcond=self.rcond)[0].astype(np.float64)
        return RawResult(red.expand(x_free), "optimal", 0, info={"bounds": "ignored"})

    def reset(self) -> None:
        """Stateless."""


class FaultUnawareBackend(Backend):
    """``exact`` on the box without the locks; the returned ``u`` is what the locked plant does.

    Args:
        qd_max: The robot's joint velocity limits [rad/s], (n,): the box a locked joint gets back.
        tol: ``exact``'s equality tolerance.

    A joint counts as locked when ``lower == upper`` in the given problem.
    """

    def __init__(self, qd_max: Array, tol: float = TOLERANCE) -> None:
        self.qd_max = np.asarray(qd_max, dtype=float)
        if self.qd_max.ndim != 1 or not np.all(self.qd_max > 0):
            raise InvalidInput(f"qd_max must be a positive vector, got {self.qd_max!r}")
        self.tolerances = {"equality_tol": float(tol)}
        self._lam: Array | None = None

    def run(self, qp: FaultSetQP) -> RawResult:
        """Solve the lock-free QP, then zero the locked joints (the plant's doing)."""
        if self.qd_max.shape[0] != qp.n:
            raise InvalidInput(f"qd_max has {self.qd_max.shape[0]} joints, the problem {qp.n}")
        locked = qp.locked
        lo, hi = qp.lower.copy(), qp.upper.copy()
        lo[locked], hi[locked] = -self.qd_max[locked], self.qd_max[locked]
        u, lam, status, it = dual_newton(
            qp.jacobian, qp.target_velocity, lo, hi, self._lam, self.tolerances["equality_tol"], 100
        )
        self._lam = lam if status == "optimal" else None
        if status != "optimal":
            return RawResult(None, status, it)
        commanded = u.copy()
        u[locked] = qp.lower[locked]
        return RawResult(u, "optimal", it, lam, info={"commanded": commanded, "locks": "ignored"})

    def reset(self) -> None:
        """Forget the warm-start multiplier."""
        self._lam = None


class BaselineSolver(Solver):
    """A :class:`ftik.Solver` around a baseline backend (build it with
    ``BaselineSolver.from_backend(backend, name)``), so that :class:`ftik.QPController` and
    :func:`ftik.simulate` run it like any backend without it being registered:
    :func:`ftik.available_solvers` stays the list of real QP backends.

    :meth:`solve` does **not** apply the registry's plausibility check (which rejects an ``x``
    that misses ``J u = v_d`` or the box and replaces it by a clipped or least-squares motion):
    a baseline's answer is reported as it is, so that its bound violations and equality
    residuals show. ``status == "optimal"`` here means "the baseline produced its answer", not
    that it solves (6); ``info["baseline"]`` is ``True``.
    """

    def solve(self, qp: FaultSetQP) -> Solution:
        """Run the baseline on ``qp``; its ``x`` is returned unchanged, with its residuals.

        A backend that produces nothing (``x is None``) gives a ``found=False`` solution with
        ``x = 0``.
        """
        t0 = time.perf_counter()
        raw = self.backend.run(qp)
        elapsed = time.perf_counter() - t0
        found = raw.x is not None
        x = raw.x if raw.x is not None else np.zeros(qp.n)
        return Solution(
            x=x,
            found=found,
            solver=self.name,
            status=raw.status if found else "failed",
            solve_time_s=elapsed,
            equality_residual=qp.equality_residual(x),
            bound_violation=qp.bound_violation(x),
            iterations=raw.iterations,
            dual=raw.dual,
            raw_status=raw.status,
            backend_time_s=elapsed,
            tolerances=dict(self.backend.tolerances),
            info={**raw.info, "baseline": True},
        )


def baseline_solver(name: str, robot: Robot) -> BaselineSolver:
    """A fresh :class:`BaselineSolver` for ``"pinv"`` or ``"unaware-qp"`` on ``robot``.

    Raises:
        SolverNotFound: any other name.
    """
    backend: Backend
    if name == "pinv":
        backend, desc = PinvBackend(), "column-removed pseudoinverse, no bounds (KDL-style)"
    elif name == "unaware-qp":
        backend, desc = FaultUnawareBackend(robot.qd_max), "exact QP without the locks; the plant locks"
    else:
        raise SolverNotFound(f"unknown baseline {name!r}; baselines: {list(BASELINES)}", name)
    out = BaselineSolver.from_backend(backend, name, description=desc)
    assert isinstance(out, BaselineSolver)
    return out


def pinv_controller(robot: Robot, **options: object) -> QPController:
    """The pseudoinverse baseline as a controller (``options`` as for :class:`ftik.QPController`)."""
    return QPController(robot, baseline_solver("pinv", robot), **options)  # type: ignore[arg-type]


def unaware_controller(robot: Robot, **options: object) -> QPController:
    """The fault-unaware QP as a controller: it plans with every joint free and the plant's locks
    stop what it commands to the locked joints, i.e. ``simulate(..., aware=False)`` with
    ``exact``. As the paper's baseline it keeps the paper's least-squares fallback on unreachable
    ticks (``degraded="least-squares"``, overridable): the smooth degraded mode trusts the
    controller's model of the arm, which a controller blind to a lock does not have (on
    ``circle-joint4-lock`` it drifts to 0.42 m, against 0.13 m)."""
    options = {"degraded": "least-squares", **options}
    return QPController(robot, baseline_solver("unaware-qp", robot), **options)  # type: ignore[arg-type]


