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

``pink`` — `pink <https://github.com/stephane-caron/pink>`_'s ``solve_ik`` (``pip install pin-pink``)
    The same task written the way a pink user would: a :class:`pink.tasks.FrameTask` on the
    iiwa's ``"ee"`` frame with ``position_cost=1``, ``orientation_cost=0`` and ``gain=1``,
    its target each tick the current orientation with the position ``r_d(t + dt)``, so that
    its first-order dynamics ``J Δq = -e`` ask for exactly ftik's ``v = (r_d(t+dt) - r)/dt``.
    The task is a *cost* (``½|J Δq + e|² + ½ μ|Δq|²``, ``μ`` = ``damping``), not an equality:
    pink has no position-only equality constraint (a FrameTask in ``constraints=`` would also
    pin the orientation). **Locked joints are frozen by a custom** :class:`pink.limits.Limit`
    that imposes ftik's box ``Ω`` itself (``dt·u_lo <= Δq <= dt·u_hi``, locks included,
    velocity and position limits with the same ``beta``). Pink's own
    :class:`~pink.limits.VelocityLimit` cannot freeze a joint: it silently drops every limit
    ``<= 1e-10`` as "unlimited", so a zero velocity limit would *un*-limit the locked joint.
    pink attaches limit objects to the ``pin.Model`` it is given, so it gets a copy of the
    robot's model (``pin.Model(robot.model)``), not the shared one.

Timing conventions (see :mod:`ftik.bench`): a baseline's per-problem time is the call that
turns a prebuilt problem into a velocity; for pink that is ``pink.solve_ik`` (its ``build_ik``
— task Jacobian, error, limits — included, ``Configuration.update`` not), and its *tick* adds
``Configuration.update(q)`` (FK + Jacobians) and the target update.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import InvalidInput, SolverNotFound
from .faults import FaultSchedule
from .paths import Path
from .qp import FaultSetQP, Solution
from .robot import Robot
from .solvers import Solver
from .solvers.base import RawResult, Reduced
from .solvers.exact import TOLERANCE, dual_newton
from .solvers.registry import BackendSpec
from .trajectory import Trajectory

Array = NDArray[np.float64]

#: Baseline names accepted by :func:`baseline_solver` (``pink`` is a controller, see :class:`PinkIK`).
BASELINES = ("pinv", "unaware-qp", "pink")

#: pink's Tikhonov weight ``μ`` [cost/(rad)^2] on ``Δq``: small enough that the soft task's
#: solution stays close to the exact optimum (its bias is about ``μ / σ_min(J)^2``), large enough
#: for the QP solver to factor ``JᵀJ + μ I`` (``Δq ~ 1e-4`` rad per tick).
PINK_DAMPING = 1e-10
#: The QP solver pink hands its problem to (through qpsolvers).
PINK_QP_SOLVER = "quadprog"


class PinvBackend:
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


class FaultUnawareBackend:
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
    """A :class:`ftik.Solver` around a baseline backend, so that :class:`ftik.controller.Controller`
    and :func:`ftik.simulate.simulate` run it like any registered backend (timing, residuals,
    the registry's fallback when the backend reports a failure) without it being registered:
    :func:`ftik.available_solvers` stays the list of real QP backends.

    Args:
        name: ``"pinv"`` or ``"unaware-qp"``.
        backend: The backend instance.
        description: One line.

    Notes:
        :class:`ftik.Solver` has no public constructor from a backend instance, so this one lets
        ``Solver.__init__`` set up its private state with ``exact`` and then swaps the backend
        in, refreshing the private tolerance cache where the registry keeps one.

        :meth:`solve` does **not** apply the registry's plausibility check (which rejects an
        ``x`` that misses ``J u = v_d`` or the box and replaces it by a clipped or least-squares
        motion): a baseline's answer is reported as it is, so that its bound violations and
        equality residuals show. ``status == "optimal"`` here means "the baseline produced its
        answer", not that it solves (6); ``info["baseline"]`` is ``True``.
    """

    def __init__(self, name: str, backend: Any, description: str = "") -> None:
        super().__init__("exact")
        self.spec = BackendSpec(name, lambda **_: backend, (), None, description)
        self.name = name
        self.backend = backend
        if hasattr(self, "_tolerances"):
            self._tolerances = dict(backend.tolerances)

    @property
    def tolerances(self) -> dict[str, float]:
        """Tolerances the baseline runs with."""
        return dict(self.backend.tolerances)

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
        SolverNotFound: any other name (``"pink"`` is a controller: use :class:`PinkIK`).
    """
    if name == "pinv":
        return BaselineSolver(name, PinvBackend(), "column-removed pseudoinverse, no bounds (KDL-style)")
    if name == "unaware-qp":
        return BaselineSolver(name, FaultUnawareBackend(robot.qd_max), "exact QP without the locks; the plant locks")
    raise SolverNotFound(f"unknown baseline {name!r}; baselines: {list(BASELINES)}", name)


def pink_available() -> bool:
    """Whether ``import pink`` works (``pip install pin-pink``)."""
    try:
        import pink  # noqa: F401
    except ImportError:
        return False
    return True


def _box_limit(n: int) -> Any:
    """A :class:`pink.limits.Limit` imposing a given joint-velocity box ``[lower, upper]`` [rad/s]
    as ``dt·lower <= Δq <= dt·upper`` (set the box with ``.set(lower, upper)`` each tick)."""
    from pink.limits import Limit

    class BoxLimit(Limit):
        def __init__(self) -> None:
            self.G = np.vstack([np.eye(n), -np.eye(n)])
            self.lower = np.zeros(n)
            self.upper = np.zeros(n)

        def set(self, lower: Array, upper: Array) -> None:
            self.lower, self.upper = lower, upper

        def compute_qp_inequalities(self, configuration: Any, dt: float) -> tuple[Array, Array]:
            return self.G, np.concatenate([dt * self.upper, -dt * self.lower])

    return BoxLimit()


class PinkIK:
    """``pink.solve_ik`` on the fault-set task (see the module doc for how the locks are frozen).

    Args:
        robot: The arm (its model is copied: pink writes attributes onto the model it gets).
        dt: Control period [s] (pink's ``Δq = u dt``).
        qp_solver: qpsolvers backend pink calls.
        damping: pink's Tikhonov weight ``μ`` on ``Δq``.
        **solver_options: Passed to the QP solver through ``solve_ik``.

    Raises:
        SolverNotFound: pink is not installed (names ``pip install pin-pink``).
    """

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        qp_solver: str = PINK_QP_SOLVER,
        damping: float = PINK_DAMPING,
        **solver_options: Any,
    ) -> None:
        try:
            import pink
            import pinocchio as pin
        except ImportError as exc:
            raise SolverNotFound("the pink baseline needs pink: pip install pin-pink", "pink", "pin-pink") from exc
        self._pink = pink
        self._pin = pin
        self.robot = robot
        self.dt = float(dt)
        self.qp_solver = qp_solver
        self.damping = float(damping)
        self.solver_options = solver_options
        self.model = pin.Model(robot.model)
        q0 = 0.5 * (robot.q_min + robot.q_max)
        self.configuration = pink.Configuration(self.model, self.model.createData(), q0)
        self.task = pink.tasks.FrameTask(robot.ee_frame, position_cost=1.0, orientation_cost=0.0, gain=1.0)
        self.limit = _box_limit(robot.nq)
        self.tolerances: dict[str, float] = {
            "damping": self.damping,
            **{
                k: float(v)
                for k, v in solver_options.items()
                if isinstance(v, (int, float)) and not isinstance(v, bool)
            },
        }
        self.description = f"pink {getattr(pink, '__version__', '?')} solve_ik, FrameTask(position) via {qp_solver}"

    def update(self, q: Array, target_position: Array, lower: Array, upper: Array) -> None:
        """Move the configuration to ``q`` [rad] (FK + Jacobians) and set the tick's target
        position [m] and box [rad/s]."""
        self.configuration.update(q)
        pose = self.configuration.get_transform_frame_to_world(self.robot.ee_frame)
        self.task.set_target(self._pin.SE3(pose.rotation, np.asarray(target_position, dtype=float)))
        self.limit.set(lower, upper)

    def solve(self) -> Array:
        """``pink.solve_ik`` at the configuration of the last :meth:`update`: ``u`` [rad/s] (n,).

        Raises:
            pink.exceptions.NoSolutionFound: the QP solver failed.
        """
        u: Array = self._pink.solve_ik(
            self.configuration,
            [self.task],
            self.dt,
            solver=self.qp_solver,
            damping=self.damping,
            limits=[self.limit],
            **self.solver_options,
        )
        return u


def simulate_pink(
    robot: Robot,
    path: Path,
    faults: FaultSchedule,
    box: Callable[[Array, list[int]], tuple[Array, Array]],
    q0: Array,
    dt: float,
    duration: float,
    aware: bool = True,
    progress: Callable[[int, int], None] | None = None,
    meta: dict[str, Any] | None = None,
    **pink_options: Any,
) -> Trajectory:
    """Closed loop with :class:`PinkIK` as the controller and :func:`ftik.simulate`'s plant.

    :func:`ftik.simulate` builds its own :class:`~ftik.controller.Controller` around a
    :class:`ftik.Solver`, which only sees the :class:`FaultSetQP`; pink needs the configuration
    ``q`` itself, so this loop repeats the plant model (zero-order hold, ``q += dt * qd`` with
    ``qd`` what the faults make of the command, a locked joint's angle exactly constant).

    Args:
        robot, path, faults, q0, dt, duration, aware, progress, meta: As for :func:`ftik.simulate`.
        box: ``box(q, locked) -> (lower, upper)`` [rad/s], e.g. :meth:`Controller.box`.
        **pink_options: Passed to :class:`PinkIK`.

    Returns:
        A :class:`Trajectory`; ``solve_time_s`` is the ``solve_ik`` call per tick and ``status``
        ``"optimal"`` or ``"failed"`` (``NoSolutionFound``; the command is then zero).
    """
    ik = PinkIK(robot, dt=dt, **pink_options)
    n_ticks = int(round(duration / dt))
    T = n_ticks + 1
    n = robot.nq
    t_arr: Array = np.arange(T, dtype=np.float64) * dt
    qs, qd, qd_cmd = np.zeros((T, n)), np.zeros((T, n)), np.zeros((T, n))
    xs, xds = np.zeros((T, 3)), np.zeros((T, 3))
    status = np.empty(T, dtype=object)
    solve_t = np.zeros(T)
    q = np.array(q0, dtype=float)
    every = max(1, T // 100)
    wall0 = time.perf_counter()
    for k in range(T):
        t = float(t_arr[k])
        locked = faults.locked(t) if aware else []
        lower, upper = box(q, locked)
        ik.update(q, path.position(t + dt), lower, upper)
        t0 = time.perf_counter()
        try:
            command = ik.solve()
            status[k] = "optimal"
        except Exception:  # noqa: BLE001 - pink's NoSolutionFound, or the QP solver's own errors
            command = np.zeros(n)
            status[k] = "failed"
        solve_t[k] = time.perf_counter() - t0
        actual = faults.actual_velocity(t, command)
        qs[k], qd[k], qd_cmd[k] = q, actual, command
        xs[k], xds[k] = robot.position(q), path.position(t)
        if k < T - 1:
            q = q + dt * actual
        if progress is not None and (k % every == 0 or k == T - 1):
            progress(k + 1, T)
    wall = time.perf_counter() - wall0
    over = np.maximum(qs - robot.q_max, robot.q_min - qs).max(initial=0.0)
    vel_over = (np.abs(qd) - robot.qd_max).max(initial=0.0)
    return Trajectory(
        t=t_arr,
        q=qs,
        qd=qd,
        qd_cmd=qd_cmd,
        x=xs,
        xd=xds,
        status=status.astype(str),
        solve_time_s=solve_t,
        fallback=np.zeros(T, dtype=bool),
        iterations=np.full(T, -1, dtype=np.int64),
        joint_names=list(robot.joint_names),
        meta={
            "robot": robot.name,
            "solver": "pink",
            "tolerances": ik.tolerances,
            "dt": dt,
            "aware": aware,
            "faults": faults.to_list(),
            "wall_time_s": wall,
            "limit_violation": {
                "position_rad": max(0.0, float(over)),
                "velocity_rad_s": max(0.0, float(vel_over)),
            },
            **(meta or {}),
        },
    )
