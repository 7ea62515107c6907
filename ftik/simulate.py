"""Closed-loop simulation: controller (fault-aware or not), plant with joint faults, optional
fault observer feeding its verdicts back into the QP box.

Plant model: velocity-controlled joints with a zero-order hold, ``q(t+dt) = q(t) + dt * qd``,
where ``qd`` is what the faults make of the command (:class:`ftik.FaultSchedule`). A locked joint
therefore keeps its angle exactly (``q + 0.0 == q``).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ._validate import as_vector, positive
from .controller import Controller
from .exceptions import InfeasibleTicksWarning, InvalidInput
from .faults import FaultSchedule, JointFault
from .paths import Path
from .qp import FaultSetQP
from .robot import Robot
from .solvers import Solver
from .trajectory import Trajectory

Array = NDArray[np.float64]

#: Default gain of ``pdnn-ode`` runs, times ``1/eps``. The corrected paper gain ``1/eps`` leaves
#: 9.2e-4 m on paper-circle and 5.1e-4 m on paper-square (joint 4 rides its -120 deg limit, the free
#: Jacobian's smallest singular value drops to 0.041, and the steady error of (10) is
#: ``(J_F J_F^T)^{-1} v_d / c``); ``50/eps`` meets the 2e-5 m target at ~5x the ODE substeps.
#: ``benchmarks/pdnn_ode_gain.py`` measures it; pass ``gain=`` to override.
PDNN_ODE_GAIN = 50.0

#: Largest number of ticks a run may have (10 min at 1 kHz is 6e5).
MAX_TICKS = 10_000_000


class Observer(Protocol):
    """What :func:`simulate` needs from a fault observer (see :mod:`ftik.observer`)."""

    def reset(self, robot: Robot, dt: float) -> None:
        """Start a run."""
        ...

    def update(self, t: float, qp: FaultSetQP, command: Array, measured: Array, error: Array) -> None:
        """One tick: the QP solved, the command sent, the measured joint velocity [rad/s]
        and the EE error ``r - r_d`` [m]."""
        ...

    def faulty_joints(self) -> list[int]:
        """Joints judged faulty so far (locked in the QP box from the next tick on)."""
        ...

    def probe(self, t: float, qp: FaultSetQP, command: Array) -> Array:
        """Command with any probing motion added (return ``command`` unchanged for none)."""
        ...

    def columns(self) -> dict[str, float]:
        """Per-tick values to record (e.g. ``sigma1``)."""
        ...

    def report(self, robot: Robot) -> dict[str, Any]:
        """End-of-run verdicts, merged into the trajectory's ``meta``."""
        ...


def simulate(
    robot: Robot,
    path: Path,
    faults: FaultSchedule | Sequence[JointFault] | None = None,
    *,
    solver: str | Solver = "exact",
    dt: float = 1e-3,
    duration: float | None = None,
    q0: Array | None = None,
    aware: bool = True,
    observer: Observer | None = None,
    beta: float = 2.0,
    kp: float | None = None,
    task: str = "position",
    orientation: Array | None = None,
    weights: tuple[float, float] = (1.0, 1.0),
    progress: Callable[[int, int], None] | None = None,
    meta: dict[str, Any] | None = None,
    **solver_options: Any,
) -> Trajectory:
    """Run the fault-tolerant controller on ``robot`` along ``path`` with ``faults``.

    Args:
        robot: The arm.
        path: Desired EE path; should start at ``robot.position(q0)``.
        faults: Joint faults applied by the plant.
        solver: Any backend of :func:`ftik.solve`, or ``"pdnn-ode"`` for the closed-loop PDNN
            (10) integrated as a stiff ODE (:mod:`ftik.pdnn_ode`; gain ``c`` defaults to
            :data:`PDNN_ODE_GAIN` ``/ eps``).
        dt: Control period [s], > 0.
        duration: Simulated time [s]; default the path's duration.
        q0: Initial joint angles [rad], (n,); default the middle of the joint range.
        aware: Whether the controller knows the faults (the paper's fault-tolerant planning
            case). If ``False`` it plans as if every joint were healthy, unless an observer
            reports them.
        observer: Fault observer run alongside; its ``faulty`` verdicts lock joints in the box.
        beta: Joint-position-limit gain [1/s].
        kp: Feedback gain [1/s] (see :mod:`ftik.controller`); ``None`` = aim at next target.
        task: ``"position"`` (paper) or ``"pose"`` (6-D; tool orientation held at ``orientation``,
            default the orientation at ``q0``); see :mod:`ftik.controller`.
        orientation: Desired tool orientation (3, 3) for the pose task.
        weights: ``(w_position, w_orientation)`` of the pose task's rows (fallback trade-off).
        progress: Called as ``progress(done_ticks, total_ticks)`` about 100 times per run.
        meta: Extra fields stored in ``Trajectory.meta`` (e.g. the scenario name).
        **solver_options: Backend options.

    Raises:
        InvalidInput: bad ``dt``/``duration``/``q0``, a path not starting at the EE, too many ticks.
        SolverNotFound: unknown solver.
    """
    if not isinstance(path, Path):
        raise InvalidInput(f"path must be a Path (Circle, Polyline, square(...), CallablePath), got {path!r}")
    if observer is not None:
        missing = [
            m
            for m in ("reset", "update", "faulty_joints", "probe", "columns", "report")
            if not callable(getattr(observer, m, None))
        ]
        if missing:
            raise InvalidInput(f"observer {observer!r} lacks the Observer methods {missing}")
    dt = positive(dt, "dt")
    duration = positive(path.duration if duration is None else duration, "duration")
    n_ticks = int(round(duration / dt))
    if n_ticks < 1:
        raise InvalidInput(f"duration {duration} s is shorter than one tick of dt={dt} s")
    if n_ticks > MAX_TICKS:
        raise InvalidInput(f"{n_ticks} ticks (duration {duration} s / dt {dt} s) exceeds {MAX_TICKS}")
    if beta * dt >= 1.0:
        raise InvalidInput(f"beta * dt = {beta * dt:.3g} must be < 1 to keep the joints inside their limits")
    q = (0.5 * (robot.q_min + robot.q_max)) if q0 is None else as_vector(q0, robot.nq, "q0").copy()
    if np.any(q < robot.q_min) or np.any(q > robot.q_max):
        raise InvalidInput(
            f"q0 is outside the joint limits at joints {np.flatnonzero((q < robot.q_min) | (q > robot.q_max)).tolist()}"
        )
    gap = float(np.linalg.norm(path.position(0.0) - robot.position(q)))
    if gap > 1e-9:
        raise InvalidInput(
            f"path starts {gap:.3g} m away from the end effector at q0; build it from robot.position(q0)"
        )
    schedule = FaultSchedule.of(faults, robot)
    n = robot.nq
    ode = solver == "pdnn-ode"
    if ode and task != "position":
        raise InvalidInput("pdnn-ode tracks position only (the paper's (10)); use a QP backend for task='pose'")
    if task == "pose" and orientation is None:
        orientation = robot.frame(q)[:3, :3]
    ctrl = Controller(
        robot,
        "exact" if ode else solver,
        dt=dt,
        beta=beta,
        kp=kp,
        task=task,
        orientation=orientation,
        weights=weights,
        **({} if ode else solver_options),
    )
    network = None
    if ode:
        from .pdnn_ode import ClosedLoopPDNN

        opts = dict(solver_options)
        opts.setdefault("gain", PDNN_ODE_GAIN / float(opts.get("eps", 1e-4)))
        network = ClosedLoopPDNN(robot, **opts)
    if observer is not None:
        observer.reset(robot, dt)

    T = n_ticks + 1
    t_arr: Array = np.arange(T, dtype=np.float64) * dt
    qs, qd, qd_cmd = np.zeros((T, n)), np.zeros((T, n)), np.zeros((T, n))
    xs, xds = np.zeros((T, 3)), np.zeros((T, 3))
    status = np.empty(T, dtype=object)
    solve_t, fallback, iters = np.zeros(T), np.zeros(T, dtype=bool), np.full(T, -1, dtype=np.int64)
    cols: dict[str, Array] = {}  # extra per-tick columns, preallocated on first sight

    def record(name: str, k: int, value: float) -> None:
        if name not in cols:
            cols[name] = np.full(T, np.nan)
        cols[name][k] = value

    u_state = np.zeros(n)  # pdnn-ode's network state (commanded velocity)
    every = max(1, T // 100)
    wall0 = time.perf_counter()
    for k in range(T):
        t = float(t_arr[k])
        plant = schedule.state(t, n)
        known: list[int] = plant.locked if aware else []
        eff_known = plant.effectiveness if aware and plant.weakened else None
        if observer is not None:
            known = sorted(set(known) | set(observer.faulty_joints()))
        r_d = path.position(t)
        if ode:
            assert network is not None
            pos, jac = robot.kinematics_unchecked(q)
            lower, upper = ctrl.box(q, known, None)
            qp = FaultSetQP.trusted(jac, path.velocity(t), lower, upper)
            t0 = time.perf_counter()
            q_next, u_next, info = network.advance(
                q, u_state, t, t + dt, path.position, lower, upper, plant.effectiveness
            )
            solve_t[k] = time.perf_counter() - t0
            command = u_state
            status[k] = "optimal" if info.get("success", True) else "failed"
            iters[k] = int(info.get("substeps", -1))
            actual = np.where(plant.frozen, 0.0, (q_next - q) / dt)
        else:
            res = ctrl.tick(q, t, path, known, eff_known)
            pos, qp, command = res.position, res.qp, res.command
            if res.orientation_error is not None:
                for axis, value in zip(("erx", "ery", "erz"), res.orientation_error):
                    record(axis, k, float(value))
            sol = res.solution
            status[k], solve_t[k], fallback[k] = sol.status, sol.solve_time_s, sol.fallback
            iters[k] = -1 if sol.iterations is None else sol.iterations
            if observer is not None:
                command = observer.probe(t, qp, command)
            actual = plant.actual_velocity(command)
        qs[k], qd[k], qd_cmd[k], xs[k], xds[k] = q, actual, command, pos, r_d
        if observer is not None:
            observer.update(t, qp, command, actual, pos - r_d)
            for name, value in observer.columns().items():
                record(name, k, value)
        if k < T - 1:
            if ode:
                q = np.where(plant.frozen, q, q_next)
                u_state = u_next
            else:
                q = q + dt * actual
        if progress is not None and (k % every == 0 or k == T - 1):
            progress(k + 1, T)
    wall = time.perf_counter() - wall0
    over = np.maximum(qs - robot.q_max, robot.q_min - qs).max(initial=0.0)
    vel_over = (np.abs(qd) - robot.qd_max).max(initial=0.0)
    info_meta: dict[str, Any] = {
        "robot": robot.name,
        "solver": "pdnn-ode" if ode else ctrl.solver.name,
        "tolerances": (
            {"eps": network.eps, "k": network.k, "gain": network.gain}
            if network is not None
            else ctrl.solver.tolerances
        ),
        "dt": dt,
        "aware": aware,
        "beta": beta,
        "kp": kp,
        "task": task,
        "faults": schedule.to_list(),
        "wall_time_s": wall,
        "limit_violation": {"position_rad": max(0.0, float(over)), "velocity_rad_s": max(0.0, float(vel_over))},
        **(meta or {}),
    }
    if observer is not None:
        info_meta.update(observer.report(robot))
    if fallback.any():
        idx = np.flatnonzero(fallback)
        warnings.warn(
            f"{idx.size} of {T} ticks could not meet the path (t = {t_arr[idx[0]]:.3g}..{t_arr[idx[-1]]:.3g} s): "
            "the faults or the workspace make it unreachable there; the least-squares-feasible motion was used",
            InfeasibleTicksWarning,
            stacklevel=2,
        )
    return Trajectory(
        t=t_arr,
        q=qs,
        qd=qd,
        qd_cmd=qd_cmd,
        x=xs,
        xd=xds,
        status=status.astype(str),
        solve_time_s=solve_t,
        fallback=fallback,
        iterations=iters,
        joint_names=list(robot.joint_names),
        columns=cols,
        meta=info_meta,
    )
