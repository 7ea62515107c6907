r"""``ftik bench``: the PDNN against the QP backends and the baselines, on identical problems and
in closed loop.

What is measured
----------------
1. **Identical problems.** One closed-loop run of the scenario with ``exact`` is recorded: its
   joint states ``q_k``, times ``t_k``, locked sets and the :class:`~ftik.FaultSetQP` of every
   tick (rebuilt by :meth:`Controller.tick` at the recorded states, so they are the problems that
   run solved), with ``exact``'s solution as the reference. Every solver then solves that same
   sequence, **one solver instance per solver**, in order, so warm starts work as in a
   controller (the instance is reset at the start of each pass).
2. **Closed loop.** Each solver drives the scenario itself
   (:func:`ftik.scenarios.run_scenario`, or the baseline's controller), giving the end-effector
   error the solver actually achieves with the plant's faults.

Timing (honest by construction)
-------------------------------
* Same process, the same recorded inputs for every solver, and a **warm-up pass** (one untimed
  pass over every problem and tick, which also pays numba's compile time) before any timing.
* ``time.perf_counter_ns`` around exactly one call:

  - ``solve``: :meth:`ftik.Solver.solve` on a prebuilt :class:`~ftik.FaultSetQP` — QP building
    **not** included (ftik's residual/timing bookkeeping around the backend is);
  - ``tick``: :meth:`ftik.controller.Controller.tick` — FK + Jacobian (Pinocchio), the box,
    building the QP and the solve — i.e. everything a controller does per tick.

  For pink, ``solve`` is ``pink.solve_ik`` (its ``build_ik`` included) and ``tick`` adds
  ``Configuration.update`` (see :mod:`ftik.baselines`). ``pdnn-ode`` has no separate solve: its
  tick is ``ClosedLoopPDNN.advance`` as timed by :func:`ftik.simulate` (its own kinematics
  included; ``perf_counter``).
* ``repeat`` timed passes, interleaved across solvers (round 1 of every solver, then round 2, …)
  so a slow drift of the machine does not favour one solver. Every sample is kept: p99 includes
  the outliers (garbage collector and OS preemption included, as in a real loop).
* Ratios are against the fastest registered backend **measured in the same run**.

Accuracy (SPEC §7): ``max_deviation_from_exact`` = max over ticks of ``max|u - u_exact|``
[rad/s]; ``max_equality_residual`` = max ``|J u - v_d|`` [m/s] over the ticks whose problem is
feasible; ``max_bound_violation`` [rad/s]; ``max_position_error_m`` of the closed loop [m].
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import importlib.util
import json
import platform
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path as FsPath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ftik import __version__
from ftik.controllers import QPController
from ftik.controllers.baselines import BASELINES as _QP_BASELINES
from ftik.controllers.baselines import baseline_solver
from ftik.controllers.pink import PinkIK, pink_available
from ftik.exceptions import FtikError, SolverNotFound
from ftik.faults import FaultSchedule, KnownFaults
from ftik.paths import Path
from ftik.qp import FaultSetQP
from ftik.robot import Robot, load_robot
from ftik.scenarios import Scenario, get_scenario, run_scenario
from ftik.simulation import simulate
from ftik.solvers import Solver, available_solvers, registered_solvers
from ftik.trajectory import Trajectory

Array = NDArray[np.float64]

#: Baselines the bench runs beside the backends.
BASELINES = (*_QP_BASELINES, "pink")

#: The closed-loop PDNN (10), available when :mod:`ftik.pdnn_ode` is installed.
PDNN_ODE = "pdnn-ode"
#: Accuracy bound against ``exact`` every QP backend should meet with its documented tolerances.
DEVIATION_BOUND = 1e-6
#: What each timing column covers (stored in ``bench.json``).
TIMING_NOTES = {
    "clock": "time.perf_counter_ns around exactly one call; same process; all samples kept (p99 includes outliers)",
    "solve": "Solver.solve(prebuilt FaultSetQP): QP building NOT included; ftik's residual/timing bookkeeping included",
    "tick": "Controller.tick: FK + Jacobian (Pinocchio) + box + QP build + solve",
    "pink": "solve = pink.solve_ik (its build_ik included, Configuration.update not); "
    "tick = Configuration.update + target + solve_ik",
    "pdnn-ode": "closed loop only: tick = ClosedLoopPDNN.advance per tick as timed by ftik.simulate (perf_counter)",
    "warmup": "one untimed pass over every problem and tick per solver before timing (numba compile included there)",
    "order": "timed passes interleaved across solvers; each pass resets the solver (warm starts within a pass)",
    "ratios": "median / median of the fastest registered backend, measured in the same run",
}

Progress = Callable[[str, int, int], None]


# --------------------------------------------------------------------------------------------
# Recording the identical problems


@dataclass(frozen=True)
class Recording:
    """The problems of one closed-loop ``exact`` run, fed identically to every solver.

    Attributes:
        scenario: The scenario.
        robot: The arm.
        path: The desired path.
        schedule: The plant's faults.
        t: Tick times [s], (T,).
        q: Joint angles at each tick [rad], (T, n).
        known: What the controller knew about the faults at each tick.
        targets: ``r_d(t + dt)`` [m], (T, 3), the position each tick aims at.
        qps: The tick's :class:`FaultSetQP`.
        reference: ``exact``'s solution of each [rad/s], (T, n).
        feasible: Whether each problem is feasible (``exact`` needed no fallback), (T,).
    """

    scenario: Scenario
    robot: Robot
    path: Path
    schedule: FaultSchedule
    t: Array
    q: Array
    known: list[KnownFaults]
    targets: Array
    qps: list[FaultSetQP]
    reference: Array
    feasible: NDArray[np.bool_]

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.scenario.dt

    def __len__(self) -> int:
        return len(self.qps)


def record_problems(scenario: str, duration: float | None = None, robot: Robot | None = None) -> Recording:
    """Run ``scenario`` in closed loop with ``exact`` and record every tick's QP.

    The run is :func:`ftik.simulate` with the scenario's path, faults and ``aware`` flag but no
    observer (its verdicts would make the problems depend on the observer); its ``on_tick``
    hook keeps each tick's QP, what the controller knew and ``exact``'s answer, so they are
    exactly the problems that run solved.

    Args:
        scenario: Scenario name.
        duration: Simulate only this long [s]; default the scenario's.
        robot: Defaults to the iiwa7.
    """
    sc = get_scenario(scenario)
    robot = robot or load_robot("iiwa7")
    path = sc.make_path(robot.position(sc.q0))
    known: list[KnownFaults] = []
    qps: list[FaultSetQP] = []
    ref: list[Array] = []
    feas: list[bool] = []

    def keep(k: int, t: float, q: Array, kn: KnownFaults, step: Any) -> None:
        assert step.qp is not None and step.solution is not None
        known.append(kn)
        qps.append(step.qp)
        ref.append(step.solution.x)
        feas.append(step.solution.feasible)

    traj = simulate(
        robot,
        path,
        list(sc.faults),
        QPController(robot, "exact"),
        dt=sc.dt,
        duration=sc.duration if duration is None else duration,
        q0=sc.q0,
        aware=sc.aware,
        on_tick=keep,
    )
    schedule = FaultSchedule.of(list(sc.faults), robot)
    targets = np.array([path.position(float(t) + sc.dt) for t in traj.t])
    return Recording(
        sc, robot, path, schedule, traj.t, traj.q, known, targets, qps, np.array(ref), np.array(feas, dtype=bool)
    )


# --------------------------------------------------------------------------------------------
# Per-solver records


@dataclass
class BenchRecord:
    """One solver's row of the benchmark; ``None`` means not applicable (N/A) or not measured.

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
        median_solve_us, p95_solve_us, p99_solve_us: Per-problem solve time [µs].
        median_backend_us: Median time inside the backend alone (registry bookkeeping excluded) [µs].
        median_tick_us, p95_tick_us, p99_tick_us: Full controller tick [µs].
        solve_ratio, tick_ratio: Median over the fastest registered backend's median (same run).
        wall_s: Closed-loop run's wall time [s].
        ticks: Closed-loop ticks.
        problems: Identical problems solved per pass.
        failures: Identical problems without a usable answer (``found=False`` or an exception).
        closed_loop_failed_ticks, closed_loop_fallback_ticks: From the closed-loop run.
        limit_violation: Closed loop: joint position [rad] / velocity [rad/s] limit overshoot.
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
    median_backend_us: float | None = None
    median_tick_us: float | None = None
    p95_tick_us: float | None = None
    p99_tick_us: float | None = None
    solve_ratio: float | None = None
    tick_ratio: float | None = None
    wall_s: float | None = None
    ticks: int | None = None
    problems: int | None = None
    failures: int | None = None
    closed_loop_failed_ticks: int | None = None
    closed_loop_fallback_ticks: int | None = None
    limit_violation: dict[str, float] | None = None
    warmup_s: float | None = None
    notes: list[str] = field(default_factory=list)
    error: str | None = None


def _percentiles(ns: NDArray[np.int64], prefix: str, rec: BenchRecord) -> None:
    us = ns.astype(float) / 1e3
    setattr(rec, f"median_{prefix}_us", float(np.median(us)))
    setattr(rec, f"p95_{prefix}_us", float(np.percentile(us, 95)))
    setattr(rec, f"p99_{prefix}_us", float(np.percentile(us, 99)))


def _err(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:300]


class _Runner:
    """One solver's measurements. Subclasses fill :attr:`record`, :attr:`solve_ns`, :attr:`tick_ns`."""

    def __init__(self, name: str, kind: str, rec: Recording, repeat: int) -> None:
        self.record = BenchRecord(name, kind, problems=len(rec))
        self.rec = rec
        self.solve_ns = np.zeros((repeat, len(rec)), dtype=np.int64)
        self.tick_ns = np.zeros((repeat, len(rec)), dtype=np.int64)
        self.timed = False

    @property
    def name(self) -> str:
        return self.record.solver

    def fail(self, exc: BaseException, where: str) -> None:
        if self.record.error is None:
            self.record.error = f"{where}: {_err(exc)}"

    def warmup(self) -> None:
        """Untimed pass over every problem and tick."""

    def timed_pass(self, rep: int) -> None:
        """Timed pass ``rep`` over every problem, then every tick."""

    def closed_loop(self, duration: float | None, progress: Callable[[int, int], None] | None) -> Trajectory:
        raise NotImplementedError

    def accuracy(self, xs: list[Array], found: list[bool]) -> None:
        """Fill the identical-problem accuracy columns from the first pass's answers."""
        dev = res = viol = locked_v = 0.0
        for qp, ref, feasible, x in zip(self.rec.qps, self.rec.reference, self.rec.feasible, xs, strict=True):
            dev = max(dev, float(np.max(np.abs(x - ref))))
            if feasible:
                res = max(res, qp.equality_residual(x))
            viol = max(viol, qp.bound_violation(x))
            lk = qp.locked
            if lk.any():
                locked_v = max(locked_v, float(np.max(np.abs(x[lk]))))
        r = self.record
        r.max_deviation_from_exact, r.max_equality_residual = dev, res
        r.max_bound_violation, r.max_locked_velocity = viol, locked_v
        r.within_bound = dev <= DEVIATION_BOUND
        r.failures = int(sum(not f for f in found))

    def finish_timing(self) -> None:
        if self.timed and self.record.error is None:
            _percentiles(self.solve_ns.ravel(), "solve", self.record)
            _percentiles(self.tick_ns.ravel(), "tick", self.record)


class _SolverRunner(_Runner):
    """A :class:`ftik.Solver` (registered backend, or a baseline wrapped as one)."""

    def __init__(self, name: str, kind: str, rec: Recording, repeat: int, make: Callable[[], Solver]) -> None:
        super().__init__(name, kind, rec, repeat)
        self.make = make
        self.solver = make()
        self.controller = QPController(rec.robot, make(), dt=rec.dt)
        self.controller.reset(rec.path, rec.dt, rec.q[0])
        self.record.tolerances = self.solver.tolerances
        self.record.description = self.solver.spec.description
        self.backend_s: list[float] = []

    def warmup(self) -> None:
        t0 = time.perf_counter()
        try:
            self._solve_pass(None)
            self._tick_pass(None)
        except Exception as exc:  # noqa: BLE001 - one failing solver must not stop the bench
            self.fail(exc, "warm-up")
        self.record.warmup_s = time.perf_counter() - t0

    def timed_pass(self, rep: int) -> None:
        if self.record.error is not None:
            return
        try:
            self._solve_pass(rep)
            self._tick_pass(rep)
            self.timed = True
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, f"timed pass {rep}")

    def _solve_pass(self, rep: int | None) -> None:
        solver, out = self.solver, self.solve_ns
        solver.reset()
        clock = time.perf_counter_ns
        xs: list[Array] = []
        found: list[bool] = []
        for i, qp in enumerate(self.rec.qps):
            t0 = clock()
            sol = solver.solve(qp)
            t1 = clock()
            if rep is not None:
                out[rep, i] = t1 - t0
                if rep == 0:
                    xs.append(sol.x)
                    found.append(sol.found)
                    self.backend_s.append(sol.backend_time_s)
        if rep == 0:
            self.accuracy(xs, found)
            self.record.median_backend_us = float(np.nanmedian(self.backend_s)) * 1e6

    def _tick_pass(self, rep: int | None) -> None:
        ctrl, rec, out = self.controller, self.rec, self.tick_ns
        ctrl.solver.reset()
        clock = time.perf_counter_ns
        step = ctrl.step
        for k in range(len(rec)):
            q, t, known = rec.q[k], float(rec.t[k]), rec.known[k]
            t0 = clock()
            step(q, t, known)
            t1 = clock()
            if rep is not None:
                out[rep, k] = t1 - t0

    def closed_loop(self, duration: float | None, progress: Callable[[int, int], None] | None) -> Trajectory:
        rec = self.rec
        controller = QPController(rec.robot, self.make())
        return run_scenario(rec.scenario.name, controller, robot=rec.robot, duration=duration, progress=progress)


class _PinkRunner(_Runner):
    """pink's ``solve_ik`` on the recorded states (see :class:`ftik.baselines.PinkIK`)."""

    def __init__(self, rec: Recording, repeat: int) -> None:
        super().__init__("pink", "baseline", rec, repeat)
        self.ik = PinkIK(rec.robot, dt=rec.dt)
        self.record.tolerances = {"qp_solver": self.ik.qp_solver, **self.ik.tolerances}
        self.record.description = self.ik.description
        self.record.notes.append(
            "soft FrameTask (cost), locks frozen by a custom pink Limit imposing ftik's box; "
            "pink's Jlog6-based task Jacobian differs from J at O(|r_d - r|)"
        )

    def warmup(self) -> None:
        t0 = time.perf_counter()
        try:
            self._pass(None)
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, "warm-up")
        self.record.warmup_s = time.perf_counter() - t0

    def timed_pass(self, rep: int) -> None:
        if self.record.error is not None:
            return
        try:
            self._pass(rep)
            self.timed = True
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, f"timed pass {rep}")

    def _pass(self, rep: int | None) -> None:
        rec, ik, clock = self.rec, self.ik, time.perf_counter_ns
        xs: list[Array] = []
        found: list[bool] = []
        n = rec.robot.nq
        for k, qp in enumerate(rec.qps):
            ik.update(rec.q[k], rec.targets[k], qp.lower, qp.upper)
            t0 = clock()
            try:
                x, ok = ik.solve(), True
            except Exception:  # noqa: BLE001 - pink's NoSolutionFound or the QP solver's errors
                x, ok = np.zeros(n), False
            t1 = clock()
            t2 = clock()
            ik.update(rec.q[k], rec.targets[k], qp.lower, qp.upper)
            try:
                ik.solve()
            except Exception:  # noqa: BLE001
                pass
            t3 = clock()
            if rep is not None:
                self.solve_ns[rep, k] = t1 - t0
                self.tick_ns[rep, k] = t3 - t2
                if rep == 0:
                    xs.append(x)
                    found.append(ok)
        if rep == 0:
            self.accuracy(xs, found)

    def closed_loop(self, duration: float | None, progress: Callable[[int, int], None] | None) -> Trajectory:
        rec = self.rec
        return run_scenario(rec.scenario.name, "pink", robot=rec.robot, duration=duration, progress=progress)


class _OdeRunner(_Runner):
    """The closed-loop PDNN (10): closed loop only, no per-problem answer."""

    def __init__(self, rec: Recording, repeat: int) -> None:
        super().__init__(PDNN_ODE, "closed-loop", rec, repeat)
        self.record.description = "closed-loop PDNN (10), stiff ODE (ftik.pdnn_ode)"
        self.record.problems = None
        self.record.notes.append(
            "closed loop only: no per-problem answer, deviation from exact N/A; "
            "tick = ClosedLoopPDNN.advance timed by ftik.simulate"
        )

    def warmup(self) -> None:
        """A short untimed closed loop (numba compiles or loads its cache there)."""
        t0 = time.perf_counter()
        try:
            run_scenario(self.rec.scenario.name, PDNN_ODE, robot=self.rec.robot, duration=0.02)
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, "warm-up")
        self.record.warmup_s = time.perf_counter() - t0

    def closed_loop(self, duration: float | None, progress: Callable[[int, int], None] | None) -> Trajectory:
        traj = run_scenario(
            self.rec.scenario.name,
            PDNN_ODE,
            robot=self.rec.robot,
            duration=duration,
            progress=progress,
        )
        _percentiles(np.round(traj.solve_time_s * 1e9).astype(np.int64), "tick", self.record)
        return traj


# --------------------------------------------------------------------------------------------
# The benchmark


def default_solvers() -> list[str]:
    """Every installed registered backend, ``pdnn-ode`` when present, and the baselines."""
    return available_solvers() + [PDNN_ODE] + list(BASELINES)


def machine_info() -> dict[str, Any]:
    """Platform, CPU model (``/proc/cpuinfo``), Python, numpy and solver package versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in FsPath("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions: dict[str, str] = {}
    for pkg in (
        "pin",
        "qpsolvers",
        "quadprog",
        "osqp",
        "proxsuite",
        "clarabel",
        "daqp",
        "numba",
        "pin-pink",
        "scipy",
    ):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            continue
    import os

    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "loadavg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "ftik": __version__,
        "packages": versions,
    }


def machine_line(machine: dict[str, Any]) -> str:
    """One line: CPU · platform · Python · numpy."""
    load = machine.get("loadavg_1min")
    return (
        f"{machine['cpu']} ({machine['cpu_count']} CPUs) · {machine['platform']} · "
        f"Python {machine['python']} · numpy {machine['numpy']}"
        + ("" if load is None else f" · load avg {load:.2f} at start")
    )


def command_line(
    scenario: str, solvers: list[str] | None, repeat: int, duration: float | None, out: str | None = None
) -> str:
    """The ``ftik bench`` command that reproduces a run."""
    parts = ["ftik", "bench", "--scenario", scenario, "--repeat", str(repeat)]
    if solvers is not None:
        parts += ["--solvers", ",".join(solvers)]
    if duration is not None:
        parts += ["--duration", f"{duration:g}"]
    if out is not None:
        parts += ["--out", out]
    return shlex.join(parts)


def run_bench(
    scenario: str = "paper-circle",
    solvers: list[str] | None = None,
    repeat: int = 3,
    duration: float | None = None,
    progress: Progress | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """Run the benchmark and return its JSON-serialisable result (what ``bench.json`` holds).

    Args:
        scenario: Scenario whose closed-loop ``exact`` run provides the identical problems.
        solvers: Names to bench; default :func:`default_solvers`. Registered backends that are
            not installed, and ``pink`` without pink, are skipped with a message.
        repeat: Timed passes over the recorded problems (>= 1).
        duration: Simulate only this long [s] (both the recording and the closed loops).
        progress: ``progress(description, done, total)`` after each step.
        command: Command line stored in the result; default rebuilt from the arguments.

    Returns:
        ``{"command", "argv", "machine", "scenario", ..., "timing", "ratios", "records", "skipped"}``
        with one record (:class:`BenchRecord` as a dict) per solver.

    Raises:
        FtikError: ``repeat < 1``, an unknown solver or scenario name.
    """
    if repeat < 1:
        raise FtikError(f"--repeat must be >= 1, got {repeat}")
    names = default_solvers() if solvers is None else list(dict.fromkeys(solvers))
    known = set(registered_solvers()) | {PDNN_ODE} | set(BASELINES)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SolverNotFound(f"unknown solver(s) {unknown}; known: {sorted(known)}", unknown[0])
    skipped: list[dict[str, str]] = []
    avail = set(available_solvers())
    runnable: list[str] = []
    for n in names:
        if n in BASELINES or n in avail:
            if n == "pink" and not pink_available():
                skipped.append({"solver": n, "reason": "pink is not installed: pip install pin-pink"})
                continue
            runnable.append(n)
        elif n == PDNN_ODE:
            runnable.append(n)
        else:
            try:
                Solver(n)
            except SolverNotFound as exc:
                skipped.append({"solver": n, "reason": str(exc)})
    timed = [n for n in runnable if n != PDNN_ODE]
    total = 1 + len(runnable) + len(timed) * repeat + len(runnable)
    done = 0

    def step(desc: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(desc, done, total)

    wall0 = time.perf_counter()
    machine = machine_info()
    robot = load_robot("iiwa7")
    rec = record_problems(scenario, duration, robot)
    step(f"recorded {len(rec)} problems ({scenario}, exact)")
    runners: list[_Runner] = []
    for n in runnable:
        try:
            runners.append(_make_runner(n, rec, repeat))
        except Exception as exc:  # noqa: BLE001 - a solver that cannot even start gets an error row
            r = _Runner(n, "baseline" if n in BASELINES else "backend", rec, repeat)
            r.fail(exc, "setup")
            runners.append(r)
    per_problem = [r for r in runners if r.name != PDNN_ODE]
    for r in runners:
        r.warmup()
        step(f"warm-up {r.name}")
    # The recording and the runners' state live for the whole bench: move them out of the
    # collector's reach so its passes cost what they would in a controller (it stays enabled).
    gc.collect()
    gc.freeze()
    try:
        for rep in range(repeat):
            for r in per_problem:
                r.timed_pass(rep)
                step(f"timing {r.name} ({rep + 1}/{repeat})")
    finally:
        gc.unfreeze()
    for r in per_problem:
        r.finish_timing()
    for r in runners:
        if type(r) is not _Runner:  # a runner that could not even be set up has no closed loop
            try:
                traj = r.closed_loop(duration, None)
                s = traj.summary()
                rr = r.record
                rr.max_position_error_m, rr.rms_position_error_m = (
                    s["max_position_error_m"],
                    s["rms_position_error_m"],
                )
                rr.wall_s, rr.ticks = s["wall_time_s"], s["ticks"]
                rr.closed_loop_failed_ticks, rr.closed_loop_fallback_ticks = (
                    s["failed_ticks"],
                    s["fallback_ticks"],
                )
                rr.limit_violation = s.get("limit_violation")
                if rr.tolerances is None:
                    rr.tolerances = traj.meta.get("tolerances")
            except Exception as exc:  # noqa: BLE001
                r.fail(exc, "closed loop")
        step(f"closed loop {r.name}")
    ratios = _ratios(runners)
    return {
        "command": command or command_line(scenario, solvers, repeat, duration),
        "argv": list(sys.argv),
        "machine": machine,
        "scenario": scenario,
        "duration_s": float(rec.t[-1] - rec.t[0]),
        "dt": rec.dt,
        "problems": len(rec),
        "infeasible_problems": int(np.sum(~rec.feasible)),
        "repeat": repeat,
        "qp_build_in_solve_time": False,
        "qp_build_in_tick_time": True,
        "timing": TIMING_NOTES,
        "deviation_bound": DEVIATION_BOUND,
        "ratios": ratios,
        "records": [asdict(r.record) for r in runners],
        "skipped": skipped,
        "bench_wall_s": time.perf_counter() - wall0,
        "_samples": {
            r.name: {
                "solve_us": (r.solve_ns.ravel() / 1e3).tolist() if r.timed else [],
                "tick_us": (r.tick_ns.ravel() / 1e3).tolist() if r.timed else [],
            }
            for r in runners
        },
    }


def _make_runner(name: str, rec: Recording, repeat: int) -> _Runner:
    if name == PDNN_ODE:
        return _OdeRunner(rec, repeat)
    if name == "pink":
        return _PinkRunner(rec, repeat)
    if name in BASELINES:
        runner = _SolverRunner(name, "baseline", rec, repeat, lambda: baseline_solver(name, rec.robot))
        if name == "pinv":
            runner.record.notes.append("no bounds: violations reported, not clipped")
        else:
            runner.record.notes.append(
                "identical problems: x is the locked plant's motion, compared with "
                "exact of the true problem; closed loop = run_scenario(aware=False)"
            )
        return runner
    return _SolverRunner(name, "backend", rec, repeat, lambda: Solver(name))


def _ratios(runners: list[_Runner]) -> dict[str, Any]:
    """Each median over the fastest registered backend's median, and pink against ftik's tick."""
    backends = [r.record for r in runners if r.record.kind == "backend" and r.record.median_solve_us is not None]
    out: dict[str, Any] = {}
    if not backends:
        return out
    fast_solve = min(backends, key=lambda r: r.median_solve_us or np.inf)
    fast_tick = min(backends, key=lambda r: r.median_tick_us or np.inf)
    out["fastest_solve"] = {"solver": fast_solve.solver, "median_us": fast_solve.median_solve_us}
    out["fastest_tick"] = {"solver": fast_tick.solver, "median_us": fast_tick.median_tick_us}
    for r in runners:
        rr = r.record
        if rr.median_solve_us is not None and fast_solve.median_solve_us:
            rr.solve_ratio = rr.median_solve_us / fast_solve.median_solve_us
        if rr.median_tick_us is not None and fast_tick.median_tick_us:
            rr.tick_ratio = rr.median_tick_us / fast_tick.median_tick_us
        if rr.solver == "pink" and rr.median_solve_us is not None and fast_tick.median_tick_us:
            out["pink_solve_ik_over_fastest_tick"] = rr.median_solve_us / fast_tick.median_tick_us
            if rr.median_tick_us is not None:
                out["pink_tick_over_fastest_tick"] = rr.median_tick_us / fast_tick.median_tick_us
        if rr.solver == "pdnn" and rr.median_solve_us is not None:
            qp = [b for b in backends if b.solver != "pdnn"]
            if qp:
                best = min(qp, key=lambda b: b.median_solve_us or np.inf)
                out["pdnn_solve_over_fastest_qp_backend"] = {
                    "vs": best.solver,
                    "ratio": rr.median_solve_us / (best.median_solve_us or np.inf),
                }
    return out


# --------------------------------------------------------------------------------------------
# Output: tables, JSON, figure


def _fmt(v: Any, spec: str = ".2e") -> str:
    if v is None:
        return "N/A"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def _tol(t: dict[str, Any] | None) -> str:
    if not t:
        return "-"
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in t.items())


def table_rows(result: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the result table (plain strings; shared by rich and markdown)."""
    header = [
        "solver",
        "tolerances",
        "max dev. from exact [rad/s]",
        "max |Ju-v| [m/s]",
        "max bound viol. [rad/s]",
        "solve med/p95/p99 [µs]",
        "solve ×fastest",
        "tick med/p99 [µs]",
        "tick ×fastest",
        "closed-loop max err [m]",
        "closed-loop limit overshoot pos [rad] / vel [rad/s]",
        "failures",
    ]
    rows = []
    for r in result["records"]:
        dev = _fmt(r["max_deviation_from_exact"])
        if r["within_bound"] is False:
            dev += " ✗"
        solve = (
            "N/A"
            if r["median_solve_us"] is None
            else f"{r['median_solve_us']:.1f} / {r['p95_solve_us']:.1f} / {r['p99_solve_us']:.1f}"
        )
        tick = "N/A" if r["median_tick_us"] is None else f"{r['median_tick_us']:.1f} / {r['p99_tick_us']:.1f}"
        f1, f2 = r["failures"], r["closed_loop_failed_ticks"]
        fails = "N/A" if f1 is None and f2 is None else f"{_fmt(f1)} / {_fmt(f2)}"
        name = r["solver"] + (" (error)" if r["error"] else "")
        lim = r["limit_violation"]
        over = "N/A" if lim is None else f"{lim['position_rad']:.2g} / {lim['velocity_rad_s']:.2g}"
        rows.append(
            [
                name,
                _tol(r["tolerances"]),
                dev,
                _fmt(r["max_equality_residual"]),
                _fmt(r["max_bound_violation"]),
                solve,
                _fmt(r["solve_ratio"], ".2f"),
                tick,
                _fmt(r["tick_ratio"], ".2f"),
                _fmt(r["max_position_error_m"]),
                over,
                fails,
            ]
        )
    return header, rows


def markdown_table(result: dict[str, Any]) -> str:
    """The result table in Markdown, followed by the machine line, the command and the notes."""
    header, rows = table_rows(result)
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
    lines.append("")
    lines += footnotes(result)
    return "\n".join(lines)


def footnotes(result: dict[str, Any]) -> list[str]:
    """Machine, command, timing conventions and ratio lines under the table."""
    out = [
        f"Machine: {machine_line(result['machine'])}",
        f"Command: `{result['command']}`",
        f"{result['problems']} problems ({result['scenario']}, {result['duration_s']:g} s "
        f"at dt={result['dt']:g} s, "
        f"{result['infeasible_problems']} infeasible), {result['repeat']} timed passes after a warm-up pass. "
        "solve = Solver.solve on a prebuilt QP (QP build not included); "
        "tick = Controller.tick (FK + Jacobian + box + QP build + solve). ✗ = deviation above "
        f"{result['deviation_bound']:g}. failures = identical problems / closed-loop ticks.",
    ]
    rt = result.get("ratios", {})
    if "fastest_tick" in rt:
        out.append(
            f"Fastest tick: {rt['fastest_tick']['solver']} {rt['fastest_tick']['median_us']:.1f} µs median; "
            f"fastest solve: {rt['fastest_solve']['solver']} {rt['fastest_solve']['median_us']:.1f} µs."
        )
    if "pink_solve_ik_over_fastest_tick" in rt:
        out.append(
            f"pink solve_ik / fastest ftik tick = {rt['pink_solve_ik_over_fastest_tick']:.2f}× "
            f"(pink update+solve_ik / fastest tick = "
            f"{rt.get('pink_tick_over_fastest_tick', float('nan')):.2f}×)."
        )
    if "pdnn_solve_over_fastest_qp_backend" in rt:
        p = rt["pdnn_solve_over_fastest_qp_backend"]
        out.append(f"pdnn median solve / fastest QP backend ({p['vs']}) = {p['ratio']:.2f}×.")
    for s in result.get("skipped", []):
        out.append(f"Skipped {s['solver']}: {s['reason']}")
    for r in result["records"]:
        if r["error"]:
            out.append(f"{r['solver']}: {r['error']}")
    return out


def rich_table(result: dict[str, Any]) -> Any:
    """The result as :class:`rich.table.Table` s: the results (tolerances dropped, short headers,
    so it fits a terminal) and the tolerances each solver ran with."""
    from rich.console import Group
    from rich.table import Table

    header, rows = table_rows(result)
    short = [
        "solver",
        "dev. exact",
        "|Ju-v|",
        "bound viol.",
        "solve µs med/p95/p99",
        "×",
        "tick µs med/p99",
        "×",
        "CL max err [m]",
        "CL limit over",
        "fail",
    ]
    table = Table(
        title=f"ftik bench {result['scenario']}", caption="\n".join(footnotes(result)), caption_justify="left"
    )
    for h in short:
        table.add_column(h, overflow="fold")
    tols = Table("solver", "tolerances", title="tolerances (published with the results)")
    for r, row in zip(result["records"], rows, strict=True):
        style = "red" if (r["within_bound"] is False or r["error"]) else None
        table.add_row(row[0], *row[2:], style=style)
        tols.add_row(row[0], row[1])
    return Group(table, tols)


def write_json(result: dict[str, Any], path: FsPath) -> FsPath:
    """Write ``result`` without the raw timing samples."""
    data = {k: v for k, v in result.items() if not k.startswith("_")}
    path.write_text(json.dumps(data, indent=2, default=float) + "\n")
    return path


def _mpl_at_least(version: str, major: int, minor: int) -> bool:
    parts = version.split(".")
    try:
        return (int(parts[0]), int(parts[1])) >= (major, minor)
    except (ValueError, IndexError):
        return True


def plot_bench(result: dict[str, Any], path: FsPath) -> FsPath:
    """Two panels: accuracy (deviation from exact, closed-loop error) and per-call time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = result["records"]
    names = [r["solver"] for r in recs]
    y = np.arange(len(recs))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 0.45 * len(recs) + 2.5), constrained_layout=True)
    floor = 1e-17
    dev = [
        max(r["max_deviation_from_exact"] or 0.0, floor) if r["max_deviation_from_exact"] is not None else np.nan
        for r in recs
    ]
    err = [r["max_position_error_m"] if r["max_position_error_m"] is not None else np.nan for r in recs]
    ax1.barh(y - 0.2, dev, 0.4, label="max |u - u_exact| [rad/s] (identical problems)", color="tab:blue")
    ax1.barh(y + 0.2, err, 0.4, label="closed-loop max EE error [m]", color="tab:orange")
    ax1.axvline(result["deviation_bound"], color="tab:blue", ls="--", lw=0.8)
    ax1.set(xscale="log", yticks=y, yticklabels=names, title="accuracy (0 drawn at 1e-17, N/A left blank)")
    ax1.invert_yaxis()
    ax1.legend(fontsize=8, loc="upper right")
    samples = result.get("_samples", {})
    data, pos, tick_med, tick_pos = [], [], [], []
    for i, r in enumerate(recs):
        s = samples.get(r["solver"], {}).get("solve_us") or []
        if s:
            data.append(s)
            pos.append(i)
        if r["median_tick_us"] is not None:
            tick_med.append(r["median_tick_us"])
            tick_pos.append(i)
    if data:
        # matplotlib >= 3.10 spells vert=False as orientation="horizontal"
        horizontal: dict[str, Any] = (
            {"orientation": "horizontal"} if _mpl_at_least(matplotlib.__version__, 3, 10) else {"vert": False}
        )
        ax2.boxplot(data, positions=pos, whis=(1, 99), showfliers=False, widths=0.6, **horizontal)
    ax2.scatter(tick_med, tick_pos, marker="D", color="tab:red", zorder=3, label="full tick, median")
    ax2.set(
        xscale="log",
        yticks=y,
        yticklabels=names,
        xlabel="µs",
        title="solve time per problem (box: quartiles, whiskers p1–p99)",
    )
    ax2.set_ylim(len(recs) - 0.5, -0.5)
    ax2.legend(fontsize=8, loc="lower right")
    fig.suptitle(f"ftik bench {result['scenario']} — {machine_line(result['machine'])}", fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run_bench_cli(
    args: argparse.Namespace,
    console: Any,
    progress_bar: Callable[[], Any],
    prepare_out_dir: Callable[[FsPath, bool], FsPath],
) -> int:
    """``ftik bench``: run, print the table, write ``bench.json`` and ``bench.png``."""
    solvers = None if args.solvers is None else [s.strip() for s in args.solvers.split(",") if s.strip()]
    get_scenario(args.scenario)
    out = prepare_out_dir(FsPath(args.out or f"ftik-out/bench-{args.scenario}"), args.force)
    cmd = command_line(args.scenario, solvers, args.repeat, args.duration, args.out)
    with progress_bar() as bar:
        task = bar.add_task(f"bench {args.scenario}", total=1)

        def report(desc: str, done: int, total: int) -> None:
            bar.update(task, completed=done, total=total, description=desc)

        result = run_bench(args.scenario, solvers, args.repeat, args.duration, report, cmd)
    files = [write_json(result, out / "bench.json"), plot_bench(result, out / "bench.png")]
    console.print(rich_table(result))
    console.print("files: " + ", ".join(str(f) for f in files))
    return 0
