"""What the bench measures, typed: :class:`Stats` of a timing column, :class:`TimingSplit` (feasible /
infeasible ticks), one :class:`BenchRecord` per controller and the whole :class:`BenchResult`.
They become dicts only when written (:meth:`BenchResult.to_dict`, ``bench.json``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ftik.trajectory import Smoothness

#: Accuracy bound against ``exact`` every QP backend should meet with its documented tolerances.
DEVIATION_BOUND = 1e-6

#: What each timing column covers (stored in ``bench.json``).
TIMING_NOTES = {
    "clock": "time.perf_counter_ns around exactly one call; same process; all samples kept (p99 includes outliers)",
    "solve": "Solver.solve(prebuilt FaultSetQP): QP building NOT included; ftik's residual/timing bookkeeping included",
    "bare": "the library's bare call on the same FaultSetQP (ftik.tools.bench.bare.BARE_CALLS: the code a user "
    "would write without ftik, warm where the library allows); overhead = median solve / median bare, "
    "on the feasible problems",
    "tick": "Controller.step: FK + Jacobian (Pinocchio) + box + QP build + solve",
    "floor": "FK+J: one pinocchio.computeFrameJacobian at each recorded q, timed in the same run; "
    "tick ×FK+J = tick / floor (medians, and p99 / p99)",
    "feasible/infeasible": "ticks split by whether exact met J u = v_d inside the box (recording's verdict); "
    "closed-loop-only controllers: by their own fallback flag",
    "pink": "solve = pink.solve_ik (its build_ik included, Configuration.update not); "
    "tick = Configuration.update + target + solve_ik",
    "mink": "solve = MinkIK.solve (mink.solve_ik + ftik's check of the answer), bare = mink.solve_ik on the same "
    "configuration, task and limits (overhead = ftik's glue), tick = MinkController.step (box, update, target, "
    "limits, solve, check, Pinocchio kinematics)",
    "placo": "solve = PlacoIK.solve (placo's solver.solve + ftik's check against placo's own box), bare = "
    "placo's own tick as its user writes it (state.q, update_kinematics, target, solver.solve(False)), tick = "
    "PlacoController.step (box, state, update_kinematics, target, solve, check, Pinocchio kinematics)",
    "drake": "solve = DrakeIK.solve (DoDifferentialInverseKinematics + ftik's check against Drake's own box), bare = "
    "DoDifferentialInverseKinematics(plant, context, V, frame, parameters) at the same state (SetPositions and "
    "Drake's FK for V outside the clock), tick = DrakeController.step (box, SetPositions, FK, DiffIK, check, "
    "Pinocchio kinematics)",
    "closed-loop": "closed loop only (pdnn-ode): tick = the controller's own timing per tick as recorded by "
    "ftik.simulate (ClosedLoopPDNN.advance, perf_counter)",
    "iterations": "Solution.iterations per problem (Step.iterations per tick for closed-loop-only controllers)",
    "warmup": "one untimed pass over every problem and tick per controller before timing (numba compile included)",
    "order": "timed passes interleaved across controllers and the floor; each pass resets the solver "
    "(warm starts within a pass)",
    "ratios": "median / median of the fastest registered backend, measured in the same run",
    "smoothness": "closed loop, commanded joint velocity qd_cmd: acc[k] = (qd_cmd[k+1] - qd_cmd[k]) / dt, jerk its "
    "difference / dt, flips = sign changes of acc from one tick to the next with |acc| > 1 rad/s^2 on both sides, "
    "reversals = sign changes between the samples with |acc| > 1 rad/s^2 (those in between skipped), per joint "
    "per second; feasible and unreachable (fallback) ticks apart; the table's figures are the max over joints "
    "without the lock ticks (the tick where a fault starts) and the path's end (the ticks from its end time on: the "
    "path stops there at full speed, its own stop), records[].smoothness has them per joint with and without, and "
    "the path's end's own peak (end_peak_accel_rad_s2, end_peak_accel_over_limit)",
}


@dataclass
class Stats:
    """Order statistics of one timing column [µs] (or of an iteration count).

    Attributes:
        count: Samples.
        median, p95, p99, p999, max: The 50th, 95th, 99th, 99.9th percentile and the maximum.
    """

    count: int
    median: float
    p95: float
    p99: float
    p999: float
    max: float

    @classmethod
    def of(cls, values: NDArray[Any]) -> Stats | None:
        """Statistics of ``values`` (any shape), ``None`` when empty."""
        v = np.asarray(values, dtype=float).ravel()
        if v.size == 0:
            return None
        p50, p95, p99, p999 = np.percentile(v, [50, 95, 99, 99.9])
        return cls(int(v.size), float(p50), float(p95), float(p99), float(p999), float(v.max()))


@dataclass
class TimingSplit:
    """Solve and tick times [µs] over one class of ticks (feasible or infeasible).

    Attributes:
        ticks: Problems (ticks) of this class per pass.
        median_solve_us, p99_solve_us, max_solve_us: Per-problem solve (``None``: not measured).
        median_tick_us, p99_tick_us, max_tick_us: Full controller tick.
    """

    ticks: int
    median_solve_us: float | None = None
    p99_solve_us: float | None = None
    max_solve_us: float | None = None
    median_tick_us: float | None = None
    p99_tick_us: float | None = None
    max_tick_us: float | None = None

    @classmethod
    def of(cls, ticks: int, solve_us: NDArray[Any] | None, tick_us: NDArray[Any] | None) -> TimingSplit:
        out = cls(ticks)
        for prefix, values in (("solve", solve_us), ("tick", tick_us)):
            st = None if values is None else Stats.of(values)
            if st is not None:
                setattr(out, f"median_{prefix}_us", st.median)
                setattr(out, f"p99_{prefix}_us", st.p99)
                setattr(out, f"max_{prefix}_us", st.max)
        return out


@dataclass
class BenchRecord:
    """One controller's row of the benchmark; ``None`` means not applicable (N/A) or not measured.

    Attributes:
        solver: Name (a registered backend, ``pdnn-ode``, or a baseline).
        kind: ``"backend"`` (registered QP backend), ``"closed-loop"`` (pdnn-ode) or ``"baseline"``.
        description: One line.
        tolerances: What the solver runs with (published with its result).
        max_position_error_m: Closed-loop max EE error [m].
        rms_position_error_m: Closed-loop RMS EE error [m].
        max_deviation_from_exact: Identical problems: max ``|u - u_exact|`` [rad/s].
        within_bound: ``max_deviation_from_exact <= 1e-6``.
        max_equality_residual: Identical problems: max ``|J u - v_d|`` [m/s] on feasible ones.
        max_bound_violation: Identical problems: max box violation [rad/s].
        max_locked_velocity: Identical problems: max ``|u_j|`` over locked joints [rad/s].
        median_solve_us, p95_solve_us, p99_solve_us, p999_solve_us, max_solve_us: Per-problem
            :meth:`ftik.Solver.solve` time [µs].
        median_backend_us: Median time inside the backend alone (registry bookkeeping excluded) [µs].
        bare_call: Which entry of ``ftik.tools.bench.bare.BARE_CALLS`` was timed (``None``: none).
        median_bare_us, p99_bare_us, p999_bare_us, max_bare_us: The library's bare call on the same
            problems [µs] (``None`` when ``ftik.tools.bench.bare`` has no bare call for it).
        bare_overhead: Median solve over median bare call, on the feasible problems (ftik's
            adapter overhead; 1 = none).
        bare_max_deviation_from_exact: Max ``|x_bare - u_exact|`` [rad/s] on the feasible problems.
        bare_failures: Problems on which the bare call raised or returned nothing.
        median_tick_us, p95_tick_us, p99_tick_us, p999_tick_us, max_tick_us: Full controller tick [µs].
        tick_over_floor: Median tick over the median FK+J floor (same run).
        p99_tick_over_floor: p99 tick over the p99 FK+J floor.
        feasible_ticks, infeasible_ticks: Solve and tick times split by feasibility.
        active_row_ticks: Solve and tick times over the ticks whose recorded QP has an active
            collision row (``None``: a scenario without a scene).
        median_iterations, p99_iterations, max_iterations: Solver iterations (or ODE substeps) per
            problem, where reported.
        solve_ratio, tick_ratio: Median over the fastest registered backend's median (same run).
        wall_s: Closed-loop run's wall time [s].
        ticks: Closed-loop ticks.
        problems: Identical problems solved per pass.
        failures: Identical problems without a usable answer (``found=False`` or an exception).
        closed_loop_failed_ticks, closed_loop_fallback_ticks: From the closed-loop run.
        limit_violation: Closed loop: joint position [rad] / velocity [rad/s] limit overshoot.
        max_row_violation: Identical problems: max ``G u - h`` over the recorded QP's collision
            rows (ftik's velocity damper) [m/s] (``None``: a scenario without a scene).
        min_clearance_m: Closed loop: the smallest signed distance over the scenario's pairs
            [m] (``None``: a scenario without obstacles or self-collision).
        closest_pair: The pair at that distance (``"capsule|obstacle"``).
        collision_pairs: Pairs the controller's own collision rows (or limit) watch; 0 for a
            controller without any.
        smoothness: Closed loop: peak commanded acceleration, peak jerk and acceleration sign
            flips per joint, feasible and unreachable ticks apart, with and without the lock ticks
            and the path's end, and the path's own stop apart (:class:`ftik.trajectory.Smoothness`,
            the robot's ``qdd_max`` for the ratios).
        warmup_s: Wall time of the untimed warm-up pass [s] (numba compile included).
        notes: Caveats of this row.
        error: Set when the solver raised (the row is then partial).
    """

    solver: str
    kind: str
    description: str = ""
    tolerances: dict[str, Any] | None = None
    max_position_error_m: float | None = None
    rms_position_error_m: float | None = None
    max_deviation_from_exact: float | None = None
    within_bound: bool | None = None
    max_equality_residual: float | None = None
    max_bound_violation: float | None = None
    max_locked_velocity: float | None = None
    median_solve_us: float | None = None
    p95_solve_us: float | None = None
    p99_solve_us: float | None = None
    p999_solve_us: float | None = None
    max_solve_us: float | None = None
    median_backend_us: float | None = None
    bare_call: str | None = None
    median_bare_us: float | None = None
    p99_bare_us: float | None = None
    p999_bare_us: float | None = None
    max_bare_us: float | None = None
    bare_overhead: float | None = None
    bare_max_deviation_from_exact: float | None = None
    bare_failures: int | None = None
    median_tick_us: float | None = None
    p95_tick_us: float | None = None
    p99_tick_us: float | None = None
    p999_tick_us: float | None = None
    max_tick_us: float | None = None
    tick_over_floor: float | None = None
    p99_tick_over_floor: float | None = None
    feasible_ticks: TimingSplit | None = None
    infeasible_ticks: TimingSplit | None = None
    active_row_ticks: TimingSplit | None = None
    median_iterations: float | None = None
    p99_iterations: float | None = None
    max_iterations: float | None = None
    solve_ratio: float | None = None
    tick_ratio: float | None = None
    wall_s: float | None = None
    ticks: int | None = None
    problems: int | None = None
    failures: int | None = None
    closed_loop_failed_ticks: int | None = None
    closed_loop_fallback_ticks: int | None = None
    limit_violation: dict[str, float] | None = None
    max_row_violation: float | None = None
    min_clearance_m: float | None = None
    closest_pair: str | None = None
    collision_pairs: int | None = None
    smoothness: Smoothness | None = None
    warmup_s: float | None = None
    notes: list[str] = field(default_factory=list)
    error: str | None = None

    def set_stats(self, prefix: str, st: Stats | None) -> None:
        """Fill ``median_<prefix>_us``, ``p95_...``, ``p99_...``, ``p999_...``, ``max_...`` (those
        this record has) from ``st``."""
        if st is None:
            return
        for key, value in (("median", st.median), ("p95", st.p95), ("p99", st.p99), ("p999", st.p999),
                           ("max", st.max)):
            name = f"{key}_{prefix}_us"
            if hasattr(self, name):
                setattr(self, name, value)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BenchRecord:
        """A record read back from ``bench.json``."""
        names = {f.name for f in fields(cls)}
        out = cls(**{k: v for k, v in data.items() if k in names})
        for key in ("feasible_ticks", "infeasible_ticks"):
            value = getattr(out, key)
            if isinstance(value, dict):
                setattr(out, key, TimingSplit(**value))
        if isinstance(out.smoothness, dict):
            out.smoothness = Smoothness.from_dict(out.smoothness)
        return out


@dataclass
class BenchResult:
    """Everything one bench run produced (what ``bench.json`` holds, plus the raw samples).

    Attributes:
        command: The command that reproduces the run.
        argv: ``sys.argv`` of the run.
        machine: :func:`ftik.tools.bench.report.machine_info`.
        scenario: Scenario whose closed-loop ``exact`` run gave the problems.
        duration_s: Simulated time of the recording [s].
        dt: Control period [s].
        problems: Recorded problems (ticks).
        infeasible_problems: Of which infeasible (``exact`` used its fallback).
        repeat: Timed passes.
        floor: FK+J floor (one ``computeFrameJacobian``) [µs], ``None`` when not measured.
        records: One per controller.
        ratios: Ratios against the fastest backend (see :func:`ftik.tools.bench.report.compute_ratios`).
        skipped: Controllers not run, with the reason.
        bench_wall_s: Wall time of the whole bench [s].
        samples: Raw timing samples [µs] per controller (``solve_us``, ``bare_us``, ``tick_us``)
            and ``"FK+J"``; not written to ``bench.json``.
        robot: The arm's name (:attr:`ftik.Robot.name`).
        robot_joints: Its joint names, in order.
        ee_frame: Its end-effector frame.
        q0: The start configuration [rad].
    """

    command: str
    argv: list[str]
    machine: dict[str, Any]
    scenario: str
    duration_s: float
    dt: float
    problems: int
    infeasible_problems: int
    repeat: int
    floor: Stats | None
    records: list[BenchRecord]
    ratios: dict[str, Any] = field(default_factory=dict)
    skipped: list[dict[str, str]] = field(default_factory=list)
    bench_wall_s: float = 0.0
    qp_build_in_solve_time: bool = False
    qp_build_in_tick_time: bool = True
    timing: dict[str, str] = field(default_factory=lambda: dict(TIMING_NOTES))
    deviation_bound: float = DEVIATION_BOUND
    samples: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    robot: str = "iiwa7"
    robot_joints: list[str] = field(default_factory=list)
    ee_frame: str = ""
    q0: list[float] = field(default_factory=list)

    def record(self, name: str) -> BenchRecord:
        """The record of controller ``name``.

        Raises:
            KeyError: no such record.
        """
        for r in self.records:
            if r.solver == name:
                return r
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``bench.json``), without the raw samples."""
        out = asdict(self)
        out.pop("samples")
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BenchResult:
        """A result read back from ``bench.json`` (no raw samples)."""
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in data.items() if k in names}
        kw["records"] = [BenchRecord.from_dict(r) for r in data.get("records", [])]
        kw["floor"] = Stats(**data["floor"]) if data.get("floor") else None
        return cls(**kw)
