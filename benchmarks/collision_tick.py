"""What the collision rows cost a tick: the same recorded states replayed through controllers with
and without rows, in one process (median, p99, max of ``QPController.step`` [µs] and the ratios
against the tick without rows measured in the same run, on the same states).

    python benchmarks/collision_tick.py            # pdnn
    python benchmarks/collision_tick.py --solver exact --repeat 3

Controllers on each state, in turn: no rows; the table (7 pairs with the arm's capsules); the
table and the ball (14 pairs); the table, the ball and the arm's self-collision pairs (34 pairs).
Each controller replays every state in order (its warm start carried from tick to tick, as in a
run). Two sets of states (30 s, 1 kHz, joint 2 locking at 5 s):

* **feasible**: the ``table-joint2-lock`` run recorded *with* all 34 pairs' rows, so every
  controller's rows can hold on every state (the rows' cost on a run that keeps its clearance);
* **inside the ball** (the stress case): the ``table-joint2-lock`` run with the table's rows
  only, whose swung elbow goes ~80 mm deep into the ball: for the controllers that watch the
  ball, thousands of states where the box and the rows do not meet (the arm inside an obstacle,
  :mod:`ftik.solvers.violation`). Its ticks are also split by status, with the inner iterations
  a tick reports (``Step.iterations``: with rows, all the tick's work).

Blocked against feasible ticks: the ``sphere-joint2-lock`` run's replay with its own rows, ticks
split by their status.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import ftik
from ftik.collision.scenes import BALL, TABLE
from ftik.faults import FaultSchedule, known_faults


def record(name: str, solver: str, **options: object) -> ftik.Trajectory:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ftik.run_scenario(name, solver, accel_limit=None, **options)  # type: ignore[arg-type]


def replay(
    ctrl: ftik.QPController, traj: ftik.Trajectory, repeat: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-tick step times [µs] (best of ``repeat`` passes per tick), the statuses and the
    iterations each tick reports."""
    robot = ctrl.robot
    sc = ftik.scenarios.get_scenario(traj.meta["scenario"])
    path = sc.path(robot.position(traj.q[0]))
    schedule = FaultSchedule(sc.chain_faults(robot))
    dt = float(traj.t[1] - traj.t[0])
    best = np.full(traj.t.size, np.inf)
    status = np.empty(traj.t.size, dtype=object)
    iterations = np.zeros(traj.t.size, dtype=int)
    for _ in range(repeat):
        ctrl.reset(path, dt, traj.q[0])
        for k, (t, q) in enumerate(zip(traj.t, traj.q, strict=True)):
            known = known_faults(schedule.state(float(t), robot.nq), robot.nq)
            t0 = time.perf_counter_ns()
            step = ctrl.step(q, float(t), known)
            best[k] = min(best[k], (time.perf_counter_ns() - t0) * 1e-3)
            status[k], iterations[k] = step.status, step.iterations
    return best, status, iterations


def stats(us: np.ndarray) -> tuple[float, float, float]:
    return float(np.median(us)), float(np.percentile(us, 99)), float(us.max())


def controllers(robot: ftik.Robot, solver: str) -> dict[str, ftik.QPController]:
    return {
        "no rows": ftik.QPController(robot, solver, accel_limit=None),
        "table": ftik.QPController(robot, solver, accel_limit=None, obstacles=[TABLE]),
        "table + ball": ftik.QPController(robot, solver, accel_limit=None, obstacles=[TABLE, BALL]),
        "table + ball + self": ftik.QPController(robot, solver, accel_limit=None, obstacles=[TABLE, BALL],
                                                 self_collision=True),  # fmt: skip
    }


def compare(label: str, ctrls: dict[str, ftik.QPController], traj: ftik.Trajectory, repeat: int) -> None:
    """Each controller's replay of ``traj``: times against the first's, and the statuses."""
    print(f"{label}: step() on {traj.t.size} states [µs]")
    base = None
    for name, ctrl in ctrls.items():
        replay(ctrl, traj, 1)  # a first pass compiles and warms
        us, status, its = replay(ctrl, traj, repeat)
        med, p99, mx = stats(us)
        base = base or (med, p99)
        print(f"  {name:20s} pairs {len(ctrl.collision_pairs):3d}  median {med:6.2f}  p99 {p99:8.2f}  max {mx:8.1f}"
              f"  median x{med / base[0]:.2f}  p99 x{p99 / base[1]:.2f}  p99/median {p99 / med:.2f}")  # fmt: skip
        if not ctrl.collision_pairs:
            continue
        for s in sorted(set(status)):
            sel = status == s
            sm, sp, sx = stats(us[sel])
            print(f"      {s:10s} {sel.sum():6d} ticks  median {sm:6.2f}  p99 {sp:8.2f}  max {sx:8.1f}  iterations "
                  f"median {np.median(its[sel]):.0f} max {its[sel].max()}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--solver", default="pdnn")
    parser.add_argument("--repeat", type=int, default=1, help="passes per controller (the best per tick is kept)")
    args = parser.parse_args()
    robot = ftik.load_robot("iiwa7")
    table = record("table-joint2-lock", args.solver)
    kept = record("table-joint2-lock", args.solver, obstacles=(TABLE, BALL), self_collision=True)
    sphere = record("sphere-joint2-lock", args.solver)
    print(f"{args.solver}; the feasible run's smallest clearance {kept.clearance.min() * 1e3:.2f} mm (table and ball), "
          f"the stress run's {table.clearance.min() * 1e3:.2f} mm (table only)")  # fmt: skip
    compare("feasible (the run with all 34 pairs' rows)", controllers(robot, args.solver), kept, args.repeat)
    compare("inside the ball (the run with the table's rows only)", controllers(robot, args.solver), table, args.repeat)
    own = ftik.QPController(robot, args.solver, accel_limit=None, obstacles=[BALL])
    replay(own, sphere, 1)
    us, status, _ = replay(own, sphere, args.repeat)
    feas, blocked = us[status == "optimal"], us[status == "blocked"]
    fm, fp, _ = stats(feas)
    bm, bp, bx = stats(blocked)
    print(f"sphere run with its rows: feasible {feas.size} ticks median {fm:.2f} p99 {fp:.2f}; blocked {blocked.size} "
          f"ticks median {bm:.2f} p99 {bp:.2f} max {bx:.1f}; blocked/feasible median x{bm / fm:.2f} "
          f"p99 x{bp / fp:.2f}")  # fmt: skip
    load = __import__("os").getloadavg()[0]
    print(f"load average {load:.2f} (2 cores: above 2 the cores are shared; compare the ratios)")


if __name__ == "__main__":
    main()
