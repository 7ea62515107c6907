r"""``ftik bench``: the PDNN against the QP backends and the baselines, on identical problems and
in closed loop, timed against the libraries' bare calls and the FK+J floor (:ref:`design-metrics`).

What is measured
----------------
1. **Identical problems** (:mod:`~ftik.tools.bench.record`). One closed-loop run of the scenario
   with ``exact`` is recorded: its joint states ``q_k``, times ``t_k``, what the controller knew
   and the :class:`~ftik.FaultSetQP` of every tick (the problems that run solved), with
   ``exact``'s solution as the reference and its verdict on feasibility. Every controller then
   goes through that same sequence, in order, so warm starts work as in a controller (the solver
   is reset at the start of each pass).
2. **Closed loop.** Each controller drives the scenario itself (:func:`ftik.scenarios.run_scenario`),
   giving the end-effector error it actually achieves with the plant's faults.

The runner is picked by the controller object (:mod:`~ftik.tools.bench.runners`), built from
the names the user gives by :func:`ftik.controllers.make_controller`: a
:class:`ftik.QPController` (any backend or baseline solver) gets a per-problem solve pass, a
bare-call pass and a tick pass; pink its own per-problem pass; mink a per-problem pass of
ftik's checked call beside mink's own ``solve_ik`` (its bare call) and a tick pass; placo and
Drake the same (their bare calls: placo's ``solver.solve``, Drake's
``DoDifferentialInverseKinematics``; a peer whose package is missing is skipped, the row naming the
``pip install`` that brings it); any other
controller (the closed-loop PDNN) its closed loop only.

Timing (honest by construction)
-------------------------------
* Same process, the same recorded inputs for every solver, and a **warm-up pass** (one untimed
  pass over every problem and tick, which also pays numba's compile time) before any timing.
* ``time.perf_counter_ns`` around exactly one call:

  - ``solve``: :meth:`ftik.Solver.solve` on a prebuilt :class:`~ftik.FaultSetQP` — QP building
    **not** included (ftik's residual/timing bookkeeping around the backend is);
  - ``bare``: the library's **bare call** on the same QP (``ftik.tools.bench.bare.BARE_CALLS``: what
    a user would write without ftik); ``solve ×bare`` is ftik's adapter overhead;
  - ``tick``: :meth:`ftik.QPController.step` — FK + Jacobian (Pinocchio), the box, building the
    QP and the solve — i.e. everything a controller does per tick;
  - ``FK+J``: one ``pinocchio.computeFrameJacobian`` at each recorded ``q``, the floor every tick
    must pay; ``tick ×FK+J`` is the distance from it.

  For pink, ``solve`` is ``pink.solve_ik`` (its ``build_ik`` included) and ``tick`` adds
  ``Configuration.update``. For mink, ``solve`` is :meth:`~ftik.controllers.mink.MinkIK.solve`
  (``mink.solve_ik`` and ftik's check of its answer), ``bare`` is ``mink.solve_ik`` on the same
  configuration, task and limits, and ``tick`` is
  :meth:`~ftik.controllers.mink.MinkController.step`. ``pdnn-ode`` has no separate solve: its
  tick is ``ClosedLoopPDNN.advance`` as timed by :func:`ftik.simulate`.
* ``repeat`` timed passes, interleaved across controllers and the floor (round 1 of every one,
  then round 2, …) so a slow drift of the machine does not favour one. Every sample is kept:
  p99, p99.9 and max include the outliers (garbage collector and OS preemption included, as in a
  real loop). Feasible and infeasible ticks (where ``exact`` needed its fallback) are reported
  apart: an unreachable stretch (scenario ``circle-joint4-lock``) costs a fallback per tick.
* Ratios are against the fastest registered backend **measured in the same run**.

Smoothness of each closed loop (:meth:`ftik.Trajectory.smoothness`): peak commanded
acceleration, its ratio to the robot's ``qdd_max``, peak jerk and acceleration sign flips per
second per joint, feasible and unreachable ticks apart, with and without the lock ticks.

Accuracy (:ref:`design-metrics`): ``max_deviation_from_exact`` = max over ticks of ``max|u - u_exact|``
[rad/s]; ``max_equality_residual`` = max ``|J u - v_d|`` [m/s] over the ticks whose problem is
feasible; ``max_bound_violation`` [rad/s]; ``max_position_error_m`` of the closed loop [m].

By default the bench runs :data:`QUICK_DURATION_S` of the scenario (how long that takes, cold and
warm: the first-use table of the installation page);
``duration=None`` (``ftik bench --full``) runs all of it.
"""

from __future__ import annotations

import argparse
import gc
import math
import shlex
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ftik.controllers import CONTROLLERS, Controller, make_controller
from ftik.exceptions import FtikError, InfeasibleTicksWarning, SolverNotFound
from ftik.robot import Robot, load_robot
from ftik.scenarios import Scenario, get_scenario, scenario_options
from ftik.solvers import available_solvers, registered_solvers
from ftik.tools.robot_options import add_robot_arguments, robot_from_args, start_suggestion

from .record import Recording, record_problems
from .report import (
    NARROW_WIDTH,
    compute_ratios,
    footnotes,
    machine_info,
    machine_line,
    markdown_table,
    narrow_rows,
    narrow_smoothness_rows,
    plot_bench,
    rich_smoothness_table,
    rich_table,
    smoothness_rows,
    table_rows,
    tail_rows,
    write_json,
)
from .results import DEVIATION_BOUND, TIMING_NOTES, BenchRecord, BenchResult, Stats, TimingSplit
from .runners import FloorRunner, Runner, bare_calls, runner_for

#: Controllers the bench runs beside the registered backends, in table order.
BENCH_CONTROLLERS = ("pdnn-euler", "pdnn-rest", "pdnn-accel", "pdnn-ode", "pinv", "unaware-qp", "pink", "mink",
                     "placo", "drake")  # fmt: skip
#: Controllers besides the registered backends that take a scenario's scene (obstacles,
#: self-collision): the ones built on :class:`ftik.QPController`, and mink (its own
#: ``CollisionAvoidanceLimit``, :mod:`ftik.controllers.mink`). The others run without rows and
#: report the clearance they keep.
SCENE_CONTROLLERS = ("pdnn-euler", "pdnn-rest", "pdnn-accel", "unaware-qp", "mink")
#: Simulated time of the default (quick) bench [s]; ``--full`` runs the whole scenario.
QUICK_DURATION_S = 1.5

Progress = Callable[[str, int, int], None]


def default_solvers() -> list[str]:
    """Every installed registered backend, then ``pdnn-ode`` and the baselines."""
    return available_solvers() + list(BENCH_CONTROLLERS)


def command_line(
    scenario: str,
    solvers: list[str] | None,
    repeat: int,
    duration: float | None,
    out: str | None = None,
    robot_options: Sequence[str] = (),
) -> str:
    """The ``ftik bench`` command that reproduces a run (``duration=None``: ``--full``;
    ``robot_options``: its ``--robot``, ``--q0``, ... arguments)."""
    parts = ["ftik", "bench", "--scenario", scenario, "--repeat", str(repeat)]
    if solvers is not None:
        parts += ["--solvers", ",".join(solvers)]
    parts += ["--full"] if duration is None else ["--duration", f"{duration:g}"]
    parts += list(robot_options)
    if out is not None:
        parts += ["--out", out]
    return shlex.join(parts)


def scene_options(scenario: Scenario, name: str) -> dict[str, Any]:
    """The options controller ``name`` gets from the scenario, as :func:`ftik.run_scenario` gives
    them (:func:`ftik.scenarios.scenario_options`): a registered backend the scenario's own (the
    paper's box on a ``paper-*`` scenario, the problems :func:`record_problems` records) and its
    obstacles and self-collision pairs, one of :data:`SCENE_CONTROLLERS` the scene (``{}`` for
    the others)."""
    if name in registered_solvers():
        return scenario_options(scenario, name)
    if name in SCENE_CONTROLLERS and scenario.watches_collisions:
        return {"obstacles": scenario.obstacles, "self_collision": scenario.self_collision}
    return {}


def check_arguments(scenario: str, solvers: list[str] | None, repeat: int, duration: float | None) -> list[str]:
    """The controller names a bench runs (``solvers`` without repeats, default
    :func:`default_solvers`), once every argument is valid.

    Raises:
        FtikError: ``repeat < 1``, ``duration`` not finite and > 0, an unknown scenario or
            solver name.
    """
    if repeat < 1:
        raise FtikError(f"--repeat must be >= 1, got {repeat}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise FtikError(f"--duration must be a finite number of seconds > 0, got {duration}")
    get_scenario(scenario)
    names = default_solvers() if solvers is None else list(dict.fromkeys(solvers))
    if not names:
        raise FtikError("--solvers names no solver")
    known = set(registered_solvers()) | set(CONTROLLERS)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SolverNotFound(f"unknown solver(s) {unknown}; known: {sorted(known)}", unknown[0])
    return names


def run_bench(
    scenario: str = "paper-circle",
    solvers: list[str] | None = None,
    repeat: int = 3,
    duration: float | None = QUICK_DURATION_S,
    progress: Progress | None = None,
    command: str | None = None,
    robot: Robot | str | None = None,
    q0: NDArray[np.float64] | None = None,
    path_size: float | None = None,
) -> BenchResult:
    """Run the benchmark.

    Args:
        scenario: Scenario whose closed-loop ``exact`` run provides the identical problems.
        solvers: Names to bench (registered backends and :data:`ftik.controllers.CONTROLLERS`);
            default :func:`default_solvers`. Those whose package is missing are skipped with the
            install hint.
        repeat: Timed passes over the recorded problems (>= 1).
        duration: Simulate only this long [s] (the recording and the closed loops); ``None``
            runs the whole scenario.
        progress: ``progress(description, done, total)`` after each step.
        command: Command line stored in the result; default rebuilt from the arguments.
        robot: The arm (a :class:`ftik.Robot`, or a name for :func:`ftik.load_robot`); default
            the iiwa7. Its faults count along the end effector's chain (:func:`ftik.run_scenario`).
        q0: Start configuration [rad], (nq,); default :func:`ftik.scenarios.scenario_start`.
        path_size: The path's size [m] (circle radius, square side); default the scenario's.

    Returns:
        A :class:`BenchResult` with one :class:`BenchRecord` per controller
        (:meth:`BenchResult.to_dict` is ``bench.json``).

    Raises:
        FtikError: ``repeat < 1``, an unknown solver or scenario name.
    """
    names = check_arguments(scenario, solvers, repeat, duration)
    wall0 = time.perf_counter()
    machine = machine_info()
    if not isinstance(robot, Robot):
        robot = load_robot(robot or "iiwa7")
    rec = record_problems(scenario, duration, robot, q0, path_size)  # refuses a bad q0 or faults before any set-up
    controllers: list[tuple[str, Controller | None]] = []
    skipped: list[dict[str, str]] = []
    setup_errors: dict[str, BaseException] = {}
    for n in names:
        try:
            controllers.append((n, make_controller(n, robot, **scene_options(rec.scenario, n))))
        except SolverNotFound as exc:  # its package is missing
            skipped.append({"solver": n, "reason": str(exc)})
        except Exception as exc:  # noqa: BLE001 - a controller that cannot even start gets an error row
            controllers.append((n, None))
            setup_errors[n] = exc
    total = 1 + 2 * len(controllers) + (len(controllers) + 1) * repeat  # refined once the runners exist
    done = 0

    def step(desc: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(desc, done, total)

    step(f"recorded {len(rec)} problems ({scenario} on {robot.name}, exact)")
    bare = bare_calls()
    runners: list[Runner] = []
    for n, ctrl in controllers:
        if ctrl is None:
            r = Runner(n, "backend" if n in registered_solvers() else "baseline", rec, repeat)
            r.fail(setup_errors[n], "setup")
        else:
            try:
                r = runner_for(n, ctrl, rec, repeat, bare)
            except Exception as exc:  # noqa: BLE001
                r = Runner(n, "baseline", rec, repeat)
                r.fail(exc, "setup")
        runners.append(r)
    per_problem = [r for r in runners if r.per_problem]
    total = done + len(runners) + (len(per_problem) + 1) * repeat + len(runners)
    floor = FloorRunner(rec, repeat)
    floor.timed_pass(None)
    for r in runners:
        r.warmup()
        step(f"warm-up {r.name}")
    # The recording and the runners' state live for the whole bench: move them out of the
    # collector's reach so its passes cost what they would in a controller (it stays enabled).
    gc.collect()
    gc.freeze()
    try:
        for rep in range(repeat):
            floor.timed_pass(rep)
            step(f"timing FK+J floor ({rep + 1}/{repeat})")
            for r in per_problem:
                r.timed_pass(rep)
                step(f"timing {r.name} ({rep + 1}/{repeat})")
    finally:
        gc.unfreeze()
    floor_stats = floor.stats()
    for r in per_problem:
        r.finish(floor_stats)
    for r in runners:
        _closed_loop(r, duration, robot.qdd_max)
        if not r.per_problem:
            r.finish_floor(floor_stats)
        step(f"closed loop {r.name}")
    records = [r.record for r in runners]
    ratios = compute_ratios(records)
    samples = {
        r.name: {
            "solve_us": (r.solve_ns.ravel() / 1e3).tolist() if r.timed and r.per_problem else [],
            "bare_us": (r.bare_ns.ravel() / 1e3).tolist() if r.timed and r.bare_ns is not None else [],
            "tick_us": (r.tick_ns.ravel() / 1e3).tolist() if r.timed else [],
        }
        for r in runners
    }
    samples["FK+J"] = {"tick_us": (floor.ns.ravel() / 1e3).tolist()}
    return BenchResult(
        command=command or command_line(scenario, solvers, repeat, duration),
        argv=list(sys.argv),
        machine=machine,
        scenario=scenario,
        duration_s=float(rec.t[-1] - rec.t[0]),
        dt=rec.dt,
        problems=len(rec),
        infeasible_problems=int((~rec.feasible).sum()),
        repeat=repeat,
        floor=floor_stats,
        records=records,
        ratios=ratios,
        skipped=skipped,
        bench_wall_s=time.perf_counter() - wall0,
        samples=samples,
        robot=robot.name,
        robot_joints=list(robot.joint_names),
        ee_frame=robot.ee_frame,
        q0=[float(v) for v in rec.q0],
    )


def _closed_loop(r: Runner, duration: float | None, qdd_max: NDArray[np.float64]) -> None:
    """Run ``r``'s closed loop and fill the closed-loop columns of its record (``qdd_max``
    [rad/s²]: the robot's acceleration limits, for the smoothness ratios)."""
    try:
        with warnings.catch_warnings():  # the table reports the fallback ticks and the rows' absence
            warnings.simplefilter("ignore", InfeasibleTicksWarning)
            warnings.filterwarnings("ignore", ".*keeps no collision rows", UserWarning)
            traj = r.closed_loop(duration)
    except Exception as exc:  # noqa: BLE001
        r.fail(exc, "closed loop")
        return
    if traj is None:
        return
    summary = traj.run_summary(qdd_max)
    s = summary.to_dict()
    rr = r.record
    rr.smoothness = summary.smoothness
    rr.max_position_error_m, rr.rms_position_error_m = s["max_position_error_m"], s["rms_position_error_m"]
    rr.wall_s, rr.ticks = s["wall_time_s"], s["ticks"]
    rr.closed_loop_failed_ticks, rr.closed_loop_fallback_ticks = s["failed_ticks"], s["fallback_ticks"]
    rr.limit_violation = s.get("limit_violation")
    if "min_clearance_m" in traj.meta:
        rr.min_clearance_m, rr.closest_pair = float(traj.meta["min_clearance_m"]), str(traj.meta["closest_pair"])
        model = getattr(getattr(r, "controller", None), "collision_model", None)
        rr.collision_pairs = 0 if model is None else int(model.n_pairs)
        if model is None:
            rr.notes.append("no collision rows: the clearance it keeps without them")
    if rr.tolerances is None:
        rr.tolerances = traj.meta.get("tolerances")


def add_arguments(b: argparse.ArgumentParser) -> None:
    """The ``ftik bench`` options."""
    b.add_argument("--scenario", default="paper-circle", help="scenario whose QPs are recorded (see `ftik scenarios`)")
    b.add_argument("--solvers", default=None, help="comma-separated solver names (default: all installed)")
    b.add_argument("--repeat", type=int, default=3, help="timed passes over the recorded QPs (default 3)")
    length = b.add_mutually_exclusive_group()
    length.add_argument(
        "--duration",
        type=float,
        default=None,
        help=f"simulate only this long [s] (default {QUICK_DURATION_S:g} s: a quick run; "
        "circle-joint4-lock is unreachable from ~1.07 s)",
    )
    length.add_argument("--full", action="store_true", help="the whole scenario (paper-circle: 30 s, minutes)")
    b.add_argument("--out", default=None, help="output directory (default ./ftik-out/bench-SCENARIO)")
    b.add_argument("--force", action="store_true", help="overwrite an output directory that holds results")
    b.add_argument("--wide", action="store_true",
                   help="print every column (the default table fits 100 columns; bench.json has every figure)")
    add_robot_arguments(b)


def robot_argv(args: argparse.Namespace, q0: NDArray[np.float64] | None) -> list[str]:
    """The robot options of a bench run as ``ftik bench`` arguments (``--q0`` the start used)."""
    out: list[str] = []
    for flag, value in (("--robot", args.robot), ("--ee-frame", args.ee_frame),
                        ("--joints", args.joints), ("--velocity-limits", args.velocity_limits),
                        ("--path-size", None if args.path_size is None else f"{args.path_size:g}")):  # fmt: skip
        if value is not None:
            out += [flag, str(value)]
    if q0 is not None:
        out += ["--q0=" + ",".join(repr(float(v)) for v in q0)]  # "=": the first value may start with a minus
    return out


def run_bench_cli(
    args: argparse.Namespace,
    console: Any,
    progress_bar: Callable[[], Any],
    output_dir: Callable[[str | None, str, bool], Callable[[], FsPath]],
) -> int:
    """``ftik bench``: check every argument and the output directory, run, print the tables,
    write ``bench.json`` and ``bench.png``.

    Args:
        args: The parsed ``ftik bench`` options (:func:`add_arguments`).
        console: Where the tables go (a :class:`rich.console.Console`).
        progress_bar: Makes the progress bar.
        output_dir: ``output_dir(--out, default, --force)`` checks the output directory and
            returns the call that creates it (:func:`ftik.tools.cli.output_dir`).
    """
    solvers = None if args.solvers is None else [s.strip() for s in args.solvers.split(",") if s.strip()]
    duration = None if args.full else (QUICK_DURATION_S if args.duration is None else args.duration)
    check_arguments(args.scenario, solvers, args.repeat, duration)
    choice = robot_from_args(args, get_scenario(args.scenario).robot)
    sc = get_scenario(args.scenario)
    sc.chain_faults(choice.robot)  # refused before anything is created
    q0, _, suggestion = start_suggestion(sc, choice)
    create_out = output_dir(args.out, f"ftik-out/bench-{args.scenario}", args.force)
    if suggestion is not None:
        console.print(f"note: {suggestion}")
    out = create_out()
    given_q0 = q0 if (choice.q0 is not None or suggestion is not None) else None
    cmd = command_line(args.scenario, solvers, args.repeat, duration, args.out, robot_argv(args, given_q0))
    with progress_bar() as bar:
        task = bar.add_task(f"bench {args.scenario} on {choice.robot.name}: recording the problems with exact (a "
                            "first run compiles kernels)", total=1)  # fmt: skip

        def report(desc: str, done: int, total: int) -> None:
            bar.update(task, completed=done, total=total, description=desc)

        result = run_bench(args.scenario, solvers, args.repeat, duration, report, cmd, robot=choice.robot, q0=q0,
                           path_size=choice.path_size)  # fmt: skip
    files = [write_json(result, out / "bench.json"), plot_bench(result, out / "bench.png")]
    console.print(rich_table(result, wide=args.wide))
    console.print(rich_smoothness_table(result, wide=args.wide))
    console.print("files: " + ", ".join(str(f) for f in files))
    return 0


__all__ = [
    "BENCH_CONTROLLERS",
    "NARROW_WIDTH",
    "DEVIATION_BOUND",
    "QUICK_DURATION_S",
    "TIMING_NOTES",
    "BenchRecord",
    "BenchResult",
    "Recording",
    "Stats",
    "TimingSplit",
    "add_arguments",
    "command_line",
    "default_solvers",
    "footnotes",
    "machine_info",
    "machine_line",
    "markdown_table",
    "narrow_rows",
    "narrow_smoothness_rows",
    "plot_bench",
    "record_problems",
    "check_arguments",
    "rich_smoothness_table",
    "rich_table",
    "run_bench",
    "run_bench_cli",
    "smoothness_rows",
    "table_rows",
    "tail_rows",
    "write_json",
]
