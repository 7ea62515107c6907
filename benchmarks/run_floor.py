"""A whole scenario run against the kinematics floor, in one process.

Times ``ftik.run_scenario(scenario, controller)`` (the closed loop of :func:`ftik.simulate`: plant,
fault schedule, controller tick, recording; no observer) and, in the same process, the same
number of single ``pinocchio.computeFrameJacobian`` calls on the run's own joint angles (the least
a kinematic controller must pay per tick). Prints, per controller, the median over ``--repeat``
runs of each and the ratio run / floor.

    python benchmarks/run_floor.py [--scenario paper-circle] [--controllers pdnn,exact] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

import ftik
from ftik.scenarios import run_scenario
from ftik.tools.bench import machine_info, machine_line


def floor_s(robot: ftik.Robot, qs: np.ndarray) -> float:
    """Wall time [s] of one computeFrameJacobian (LOCAL_WORLD_ALIGNED) per row of ``qs``."""
    model, data, fid = robot.model, robot.data, robot.model.getFrameId(robot.ee_frame)
    frame_jacobian, lwa = pin.computeFrameJacobian, pin.LOCAL_WORLD_ALIGNED
    rows = [np.ascontiguousarray(q) for q in qs]
    t0 = time.perf_counter()
    for q in rows:
        frame_jacobian(model, data, q, fid, lwa)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-circle")
    ap.add_argument("--controllers", default="pdnn,exact")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    robot = ftik.load_robot("iiwa7")
    print(f"machine: {machine_line(machine_info())}")
    print(
        f"command: python benchmarks/run_floor.py --scenario {args.scenario} --controllers {args.controllers} "
        f"--repeat {args.repeat}"
    )
    head = ("controller", "ticks", "run [s]", "floor [s]", "run/floor", "per tick [µs]")
    print("{:12s} {:>6s} {:>8s} {:>9s} {:>9s} {:>13s}".format(*head))
    for name in args.controllers.split(","):
        run_scenario(args.scenario, name, robot=robot, duration=0.5)  # warm-up: numba caches, imports
        runs, floors, ticks = [], [], 0
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            traj = run_scenario(args.scenario, name, robot=robot)
            runs.append(time.perf_counter() - t0)
            ticks = len(traj.t)
            floors.append(floor_s(robot, traj.q))
        run, floor = float(np.median(runs)), float(np.median(floors))
        print(f"{name:12s} {ticks:6d} {run:8.3f} {floor:9.4f} {run / floor:9.1f} {run / ticks * 1e6:13.2f}")


if __name__ == "__main__":
    main()
