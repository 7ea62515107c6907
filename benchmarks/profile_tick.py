"""Where the time of one controller tick goes: cProfile and a per-stage breakdown.

Records the identical problems of a short ``paper-circle`` run with ``exact`` (as ``ftik bench``
does), then replays :meth:`ftik.QPController.step` at the recorded states with one
backend, (1) timing each stage of the tick on its own with ``time.perf_counter_ns`` (medians over
the ticks) and (2) under ``cProfile`` (top functions by own time).

The whole step is set against its two calls: Pinocchio's ``computeJointJacobians`` and the
compiled tick alone (on the same states, Pinocchio's data refreshed untimed before each); what
is left is the Python between them. The step is also timed at jittered clock times (the
recorded times plus up to 5 µs, off the grid ``t = k dt``), and the library loop
(``build_qp`` + ``Solver.solve``) piece by piece.

    python benchmarks/profile_tick.py --solver daqp-native --duration 5 --top 25
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

import ftik
from ftik.controllers import QPController
from ftik.qp import FaultSetQP, fault_box
from ftik.tools.bench import machine_info, machine_line, record_problems

sys.path.insert(0, str(Path(__file__).resolve().parent))
from system_ratios import interleaved_ns  # noqa: E402  (benchmarks/ is not a package)


def median_split_ns(before: Callable[[int], object], fn: Callable[[int], object], n: int, passes: int = 3) -> float:
    """Median [ns] of ``fn(k)`` alone, ``before(k)`` run untimed just before each call."""
    clock = time.perf_counter_ns
    out = np.zeros((passes, n))
    for p in range(passes + 1):
        for k in range(n):
            before(k)
            t0 = clock()
            fn(k)
            t1 = clock()
            if p:
                out[p - 1, k] = t1 - t0
    return float(np.median(out))


def median_ns(fn: Callable[[int], object], n: int, passes: int = 3) -> float:
    """Median [ns] of ``fn(k)`` for k in range(n), over ``passes`` passes (the first untimed)."""
    return median_split_ns(_nothing, fn, n, passes)


def _nothing(k: int) -> None:
    """No set-up before a call (:func:`median_ns`)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solver", default="daqp-native")
    ap.add_argument("--scenario", default="paper-circle")
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args()

    robot = ftik.load_robot("iiwa7")
    rec = record_problems(args.scenario, args.duration, robot)
    ctrl = QPController(robot, ftik.Solver(args.solver), dt=rec.dt)
    ctrl.reset(rec.path, rec.dt, rec.q[0])
    n = len(rec)
    print(f"machine: {machine_line(machine_info())}")
    print(
        f"command: python benchmarks/profile_tick.py --solver {args.solver} --scenario {args.scenario} "
        f"--duration {args.duration:g} --top {args.top}"
    )
    print(f"{n} ticks of {args.scenario}, solver {args.solver}\n")

    def tick(k: int) -> object:
        return ctrl.step(rec.q[k], float(rec.t[k]), rec.known[k])

    def kin(k: int) -> object:
        return robot.kinematics(rec.q[k])

    unchecked = getattr(robot, "kinematics_unchecked", robot.kinematics)

    def kin_unchecked(k: int) -> object:
        return unchecked(rec.q[k])

    def pin_only(k: int) -> object:
        pin.computeJointJacobians(robot.model, robot.data, rec.q[k])
        pin.updateFramePlacement(robot.model, robot.data, robot.model.getFrameId(robot.ee_frame))
        return None

    def box(k: int) -> object:
        return fault_box(robot, rec.q[k], rec.known[k], ctrl.beta)

    def target(k: int) -> object:
        return ctrl.task_velocity(float(rec.t[k]), rec.reference[k][:3])

    def build(k: int) -> object:
        qp = rec.qps[k]
        return FaultSetQP.trusted(qp.jacobian, qp.target_velocity, qp.lower, qp.upper)

    solver = ftik.Solver(args.solver)

    def solve(k: int) -> object:
        return solver.solve(rec.qps[k])

    backend = ftik.Solver(args.solver).backend

    def run(k: int) -> object:
        return backend.run(rec.qps[k])

    jittered = [float(t + e) for t, e in zip(rec.t, np.random.default_rng(0).uniform(-5e-6, 5e-6, n))]
    off = QPController(robot, ftik.Solver(args.solver), dt=rec.dt)
    off.reset(rec.path, rec.dt, rec.q[0])
    user = QPController(robot, ftik.Solver(args.solver), dt=rec.dt)
    user.reset(ftik.CallablePath(rec.path.position, rec.path.duration, rec.path.velocity), rec.dt, rec.q[0])

    def tick_off(k: int) -> object:
        return off.step(rec.q[k], jittered[k], rec.known[k])

    def tick_user(k: int) -> object:
        return user.step(rec.q[k], jittered[k], rec.known[k])

    fid = robot.model.getFrameId(robot.ee_frame)
    qs = [np.ascontiguousarray(q) for q in rec.q]

    def floor(k: int) -> object:
        return pin.computeFrameJacobian(robot.model, robot.data, qs[k], fid, pin.LOCAL_WORLD_ALIGNED)

    def joint_jacobians(k: int) -> object:
        return pin.computeJointJacobians(robot.model, robot.data, qs[k])

    # the compiled tick alone, on the controller's own arrays (its targets' rows sampled by a step)
    probe = QPController(robot, ftik.Solver(args.solver), dt=rec.dt)
    probe.reset(rec.path, rec.dt, rec.q[0])
    rows = [probe._target_row(float(t)) for t in rec.t[:1]]
    out = np.empty(probe._out_size)
    kernel, views, state, cdata = probe._tick, probe._views, probe._state, probe._ctrl

    def compiled_tick(k: int) -> object:
        return kernel(qs[k], views[0], views[1], cdata, state, rows[0], out)

    def set_known(k: int) -> None:
        probe._set_known(rec.known[k])
        joint_jacobians(k)

    locked = [list(kn.locked) for kn in rec.known]
    lib = ftik.Solver(args.solver)
    built = [ftik.build_qp(robot, qs[k], rec.qps[k].target_velocity.copy(), locked=locked[k]) for k in range(n)]
    targets = [qp.target_velocity.copy() for qp in rec.qps]

    def library(k: int) -> object:
        return lib.solve(ftik.build_qp(robot, qs[k], targets[k], locked=locked[k]))

    def build_only(k: int) -> object:
        return ftik.build_qp(robot, qs[k], targets[k], locked=locked[k])

    def solve_only(k: int) -> object:
        return lib.solve(built[k])

    # timed tick by tick in turn, so that a load drifting during the run weighs on all alike
    names = ["QPController.step (on the grid)", "QPController.step at jittered clock times (off the grid)",
             "  the same, the path as a user path (Python target)", "build_qp + Solver.solve (the library loop)",
             "pin.computeFrameJacobian (the kinematics floor)"]  # fmt: skip
    times = interleaved_ns([tick, tick_off, tick_user, library, floor], n)
    total = float(np.median(times[0]))
    pin_ns = median_ns(joint_jacobians, n)
    kernel_ns = median_split_ns(set_known, compiled_tick, n)
    print(f"{'in turn, tick by tick':58s} {'median':>8s} {'p99':>8s} {'/step':>7s}  [µs]")
    for name, ns in zip(names, times):
        med, p99 = float(np.median(ns)), float(np.percentile(ns, 99))
        print(f"{name:58s} {med / 1e3:8.2f} {p99 / 1e3:8.2f} {med / total:7.2f}")
    print(f"\n{'the step against its two calls; the library loop in pieces':58s} median [µs]")
    for name, value in (
        ("  pin.computeJointJacobians (the step's Pinocchio call)", pin_ns),
        ("  the compiled tick alone", kernel_ns),
        ("  the Python between (step - the two)", total - pin_ns - kernel_ns),
        ("  build_qp", median_ns(build_only, n)),
        ("  Solver.solve (prebuilt QP)", median_ns(solve_only, n)),
    ):
        print(f"{name:58s} {value / 1e3:8.2f}")
    print()

    stages = [
        ("QPController.step (total)", tick),
        ("  robot.kinematics (validated q, FK + Jacobian + copies)", kin),
        ("  robot.kinematics_unchecked (what the controller calls)", kin_unchecked),
        ("    Pinocchio computeJointJacobians + updateFramePlacement", pin_only),
        ("  Controller.box", box),
        ("  Controller.task_velocity (path.position + arithmetic)", target),
        ("  FaultSetQP.trusted", build),
        ("  Solver.solve (backend + ftik bookkeeping)", solve),
        ("    backend.run alone", run),
    ]
    print(f"{'stage':58s} median [µs]")
    for name, fn in stages:
        print(f"{name:58s} {median_ns(fn, n) / 1e3:8.2f}")

    prof = cProfile.Profile()
    prof.enable()
    for _ in range(3):
        for k in range(n):
            tick(k)
    prof.disable()
    print(f"\ncProfile of 3 x {n} ticks (top {args.top} by own time; cProfile inflates small calls):")
    pstats.Stats(prof).sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
