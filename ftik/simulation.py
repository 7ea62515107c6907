"""Closed-loop simulation: any controller (:class:`ftik.Controller`), fault-aware or not, the
plant with joint faults (:class:`ftik.Plant`), and an optional fault observer feeding its
verdicts back into what the controller knows. One plant loop for every controller.

Every per-tick record is preallocated for the run (angles, velocities, positions, status, solve
time, the observer's column block); per tick the loop calls the controller, the observer's
``probe``, the plant and the observer's ``update``, and rebuilds what the controller knows only
when the faults or the observer's feedback change.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import positive
from .controllers import Controller, QPController, Step
from .exceptions import InfeasibleTicksWarning, InvalidInput
from .faults import FaultSchedule, JointFault, KnownFaults, ScheduleState, known_faults
from .observer.base import ColumnBlock, Observer, ObserverLike, as_observer
from .paths import Path, sample_positions
from .plant import Plant
from .qp import FaultSetQP, fault_box
from .robot import Robot
from .trajectory import Trajectory

Array = NDArray[np.float64]

#: Largest number of ticks a run may have (10 min at 1 kHz is 6e5).
MAX_TICKS = 10_000_000

#: ``on_tick(k, t, q, known, step)``: called after each controller step, before the plant moves.
TickHook = Callable[[int, float, Array, KnownFaults, Step], None]


def _controller(robot: Robot, controller: Controller | str | None) -> Controller:
    if controller is None:
        return QPController(robot, "exact")
    if isinstance(controller, str):
        from .controllers import make_controller

        return make_controller(controller, robot)
    if not (callable(getattr(controller, "reset", None)) and callable(getattr(controller, "step", None))):
        raise InvalidInput(
            f"controller must have reset(path, dt, q0) and step(q, t, known) (see ftik.Controller), got {controller!r}"
        )
    return controller


def _with_weakened(known: KnownFaults, weak: dict[int, float]) -> KnownFaults:
    """``known`` plus joints an observer reports weakened (the smaller factor wins; locks stay)."""
    eff = np.ones(known.n) if known.effectiveness is None else known.effectiveness.copy()
    for j, s in weak.items():
        eff[j] = min(eff[j], float(s))
    eff = np.where(known.mask, 0.0, eff)
    eff.setflags(write=False)
    return KnownFaults(known.locked, known.mask, eff)


def simulate(
    robot: Robot,
    path: Path,
    faults: FaultSchedule | Sequence[JointFault] | None = None,
    controller: Controller | str | None = None,
    *,
    dt: float = 1e-3,
    duration: float | None = None,
    q0: Array | None = None,
    aware: bool = True,
    observer: Observer | ObserverLike | None = None,
    plant: Plant | None = None,
    progress: Callable[[int, int], None] | None = None,
    meta: dict[str, Any] | None = None,
    on_tick: TickHook | None = None,
) -> Trajectory:
    """Run ``controller`` on ``robot`` along ``path`` while the plant applies ``faults``.

    Args:
        robot: The arm.
        path: Desired EE path; must start at ``robot.position(q0)``.
        faults: Joint faults applied by the plant.
        controller: Any :class:`ftik.Controller`; a name is a shorthand for
            :func:`ftik.controllers.make_controller` (a QP backend such as ``"pdnn"``, or
            ``"pdnn-ode"``, ``"pink"``, ``"pinv"``, ``"unaware-qp"``); default
            ``QPController(robot, "exact")``.
        dt: Control period [s], > 0.
        duration: Simulated time [s]; default the path's duration.
        q0: Initial joint angles [rad], (n,); default the middle of the joint range (:meth:`ftik.Robot.middle`).
        aware: Whether the controller is told the faults (the paper's fault-tolerant planning
            case). If ``False`` it plans as if every joint were healthy, unless an observer
            reports them.
        observer: Fault observer run alongside (an :class:`ftik.observer.Observer`, or any object
            with its six methods): its ``faulty_joints()`` join what the controller knows from the
            next tick on (locked; ``weakened()`` ones with the effectiveness it estimates), asked
            only when its ``feedback_revision()`` changes; it may add probing motion to the
            command, and its columns go into the block its ``column_block()`` preallocates (else
            ``columns()`` is recorded every tick).
        plant: The simulated arm (delay, velocity lag, encoder quantisation, measurement
            noise); default the ideal :class:`ftik.Plant`. The controller reads
            ``plant.sensed(q)``; the trajectory records the true angles and EE positions.
        progress: Called as ``progress(done_ticks, total_ticks)`` about 100 times per run.
        meta: Extra fields stored in ``Trajectory.meta`` (e.g. the scenario name).
        on_tick: Called as ``on_tick(k, t, q, known, step)`` after each controller step (e.g. to
            record the closed loop's QPs).

    Raises:
        InvalidInput: bad ``dt``/``duration``/``q0``, a path not starting at the EE, too many
            ticks, an object that is not a controller, path or observer.
        SolverNotFound: unknown controller name.
    """
    if not isinstance(path, Path):
        raise InvalidInput(f"path must be a Path (Circle, Polyline, square(...), CallablePath), got {path!r}")
    obs = None if observer is None else as_observer(observer)
    if plant is not None and not isinstance(plant, Plant):
        raise InvalidInput(f"plant must be a ftik.Plant, got {plant!r}")
    dt = positive(dt, "dt")
    duration = positive(path.duration if duration is None else duration, "duration")
    n_ticks = int(round(duration / dt))
    if n_ticks < 1:
        raise InvalidInput(f"duration {duration} s is shorter than one tick of dt={dt} s")
    if n_ticks > MAX_TICKS:
        raise InvalidInput(f"{n_ticks} ticks (duration {duration} s / dt {dt} s) exceeds {MAX_TICKS}")
    q = robot.middle() if q0 is None else robot.check_configuration(q0, "q0").copy()
    gap = float(np.linalg.norm(path.position(0.0) - robot.position(q)))
    if gap > 1e-9:
        raise InvalidInput(
            f"path starts {gap:.3g} m away from the end effector at q0; build it from robot.position(q0)"
        )
    schedule = FaultSchedule.of(faults, robot)
    ctrl = _controller(robot, controller)
    plant = plant if plant is not None else Plant()
    n = robot.nq
    ctrl.reset(path, dt, q.copy())
    plant.reset(schedule, dt, n)
    exact_sensing = plant.encoder_resolution == 0.0
    T = n_ticks + 1
    block: ColumnBlock | None = None
    if obs is not None:
        obs.reset(robot, dt)
        block = obs.column_block(T)
        if block is not None and block.values.shape != (len(block.names), T):
            raise InvalidInput(f"observer column block has shape {block.values.shape}, "
                               f"expected ({len(block.names)}, {T})")

    # the run's arrays, preallocated; one row per tick
    t_arr: Array = np.arange(T, dtype=np.float64) * dt
    ts: list[float] = t_arr.tolist()
    qs, qd, qd_cmd = np.zeros((T, n)), np.zeros((T, n)), np.zeros((T, n))
    xs = np.zeros((T, 3))
    xds = sample_positions(path, t_arr)  # r_d at every tick, vectorised where the path allows
    status = np.empty(T, dtype=object)
    solve_t, fallback, iters = np.zeros(T), np.zeros(T, dtype=bool), np.full(T, -1, dtype=np.int64)
    cols: dict[str, Array] = {}  # per-tick columns: the step's (on first sight) and the observer's

    def record(name: str, k: int, value: float) -> None:
        if name not in cols:
            cols[name] = np.full(T, np.nan)
        cols[name][k] = value

    known_cache: dict[tuple[int, tuple[int, ...]], tuple[ScheduleState, KnownFaults]] = {}
    # what the controller knows changes only at fault onsets and when the observer's feedback does
    known: KnownFaults | None = None
    known_state: ScheduleState | None = None
    known_revision: int | None = None
    revision: int | None = None
    beta = getattr(ctrl, "beta", 2.0)
    every = max(1, T // 100)
    clock = time.perf_counter
    wall0 = clock()
    for k in range(T):
        t = ts[k]
        state = plant.faults_at(t, n)
        changed = state is not known_state
        if obs is not None:
            revision = obs.feedback_revision()
            changed = changed or revision is None or revision != known_revision
        if changed:
            known_state, known_revision = state, revision
            observed = () if obs is None else tuple(obs.faulty_joints())
            key = (id(state) if aware else 0, observed)
            hit = known_cache.get(key)
            if hit is not None and hit[0] is state:
                known = hit[1]
            else:  # the cache holds the state, so its id is not reused by another one
                known = known_faults(state if aware else None, n, observed)
                known_cache[key] = (state, known)
            weak = None if obs is None else obs.weakened()
            if weak:
                known = _with_weakened(known, weak)
        assert known is not None
        q_read = q if exact_sensing else plant.sensed(q)
        t0 = clock()
        step = ctrl.step(q_read, t, known)
        elapsed = clock() - t0
        # the EE where the arm truly is (the step's is at the reading); q is finite (n,) by construction
        command = step.command
        if on_tick is not None:
            on_tick(k, t, q, known, step)
        pos, status[k], fallback[k], iters[k], columns = step.recorded()
        if pos is None or not exact_sensing:
            pos = robot.position_unchecked(q)
        if columns:
            for name, value in columns.items():
                record(name, k, value)
        if k == 0 and block is not None:  # the observer's columns after the step's of the first tick
            cols.update(zip(block.names, block.values, strict=True))
        solve_time = step.solve_time_s
        solve_t[k] = solve_time if solve_time == solve_time else elapsed
        qp: FaultSetQP | None = None
        if obs is not None:
            qp = step.qp
            if qp is None:
                lower, upper = fault_box(robot, q_read, known, beta)
                qp = FaultSetQP.trusted(robot.jacobian(q_read), path.velocity(t), lower, upper)
            command = obs.probe(t, qp, command)
        q_next, actual, measured = plant.advance(q, state, command)
        qs[k] = q
        qd[k] = actual
        qd_cmd[k] = command
        xs[k] = pos
        if obs is not None:
            assert qp is not None
            obs.update(t, qp, command, measured, pos - xds[k])
            if block is None:
                for name, value in obs.columns().items():
                    record(name, k, value)
        q = q_next
        if progress is not None and (k % every == 0 or k == T - 1):
            progress(k + 1, T)
    wall = clock() - wall0
    over = np.maximum(qs - robot.q_max, robot.q_min - qs).max(initial=0.0)
    vel_over = (np.abs(qd) - robot.qd_max).max(initial=0.0)
    describe = getattr(ctrl, "meta", None)
    info_meta: dict[str, Any] = {
        "robot": robot.name,
        "solver": getattr(ctrl, "name", type(ctrl).__name__),
        "tolerances": getattr(ctrl, "tolerances", {}),
        **(describe() if callable(describe) else {}),
        "dt": dt,
        "aware": aware,
        "faults": schedule.to_list(),
        "path_end_s": float(path.duration),  # the path holds its end point from then on (its own stop)
        "wall_time_s": wall,
        "limit_violation": {"position_rad": max(0.0, float(over)), "velocity_rad_s": max(0.0, float(vel_over))},
        **(meta or {}),
    }
    if plant.measurement_noise > 0.0 or not plant.ideal:
        info_meta["plant"] = plant.describe()
    if obs is not None:
        info_meta.update(obs.report(robot))
    if fallback.any():
        idx = np.flatnonzero(fallback)
        warnings.warn(
            f"{idx.size} of {T} ticks could not meet the path (t = {t_arr[idx[0]]:.3g}..{t_arr[idx[-1]]:.3g} s): "
            "the faults or the workspace make it unreachable there; the controller's best effort was used "
            "(QPController: the smooth degraded mode, or the least-squares motion with degraded='least-squares')",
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
