"""Cost of the velocity damper's row builder (ftik.collision.damper.collision_rows) per call.

    python benchmarks/collision_rows.py [--states 2000] [--repeat 5]

On the iiwa7, at states replayed from the paper's circle with joint 2 locked at 5 s (the
scene of ``ftik.collision.scenes``), for two scenes:

* ``15 pairs``: the table and the ball of ``ftik.collision.scenes`` (each against the 7
  moving capsules: 14 pairs), plus one self pair;
* ``35 pairs``: the same and every self-collision pair of ``robot.self_collision_pairs``.

Three figures per scene, all in this process and on the same states:

* ``compiled``: the builder called from compiled code, as the tick will call it: a compiled
  loop over batches of 100 states (the same Jacobians and placements each time), timed per
  batch and divided by 100 (so p99 and max are those of a batch's mean, not of one call);
* ``from Python``: one call from Python per state (numba's dispatch of 16 arguments included);
* the baseline, one ``pin.computeJointJacobians`` from Python per state (the call every tick
  already makes), and ``ratio``: compiled median / that median.
"""

from __future__ import annotations

import argparse
import time

import numba as nb
import numpy as np
import pinocchio as pin

import ftik
from ftik.collision import build_collision_model, collision_rows
from ftik.collision.scenes import BALL, TABLE
from ftik.scenarios import THETA0

BATCH = 100


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _batch(jacs, placements, cap_joint, cap_local, cap_radius, cap_reach, cap_chain, obstacles, pairs, G, h, dist,
           witness, work, start, count):  # pragma: no cover - compiled
    active = 0
    for k in range(start, start + count):
        active += collision_rows(jacs[k], placements[k], cap_joint, cap_local, cap_radius, cap_reach, cap_chain,
                                 obstacles, pairs, 0.01, 0.04, 0.05, G, h, dist, witness, work)
    return active


def states(robot: ftik.Robot, count: int) -> np.ndarray:
    """``count`` configurations of the paper's circle with joint 2 locked at 5 s (every 30 s /
    count)."""
    path = ftik.SCENARIOS["paper-circle"].make_path(robot.position(THETA0))
    traj = ftik.simulate(robot, path, [ftik.JointLock("joint2", 5.0)], ftik.QPController(robot, "exact"), dt=1e-3,
                         q0=THETA0)
    idx = np.linspace(0, len(traj.t) - 1, count).astype(int)
    return np.ascontiguousarray(traj.q[idx])


def figures(samples: np.ndarray) -> str:
    s = np.asarray(samples) * 1e6
    return f"median {np.median(s):6.3f} us  p99 {np.percentile(s, 99):6.3f} us  max {s.max():7.3f} us"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--states", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=5, help="passes over the states")
    args = parser.parse_args(argv)
    robot = ftik.load_robot("iiwa7")
    print(f"replaying {args.states} states of paper-circle with joint2 locked at 5 s (exact, no rows) ...")
    qs = states(robot, args.states)
    view = robot.joint_placements()
    jacs = np.empty((len(qs), robot.nq, 6))  # data.J transposed, as collision_rows takes it
    placements = np.empty((len(qs),) + view.shape)
    base = []
    for k, q in enumerate(qs):
        t0 = time.perf_counter()
        pin.computeJointJacobians(robot.model, robot.data, q)
        base.append(time.perf_counter() - t0)
        jacs[k], placements[k] = robot.data.J.T, view
    for _ in range(args.repeat - 1):
        for q in qs:
            t0 = time.perf_counter()
            pin.computeJointJacobians(robot.model, robot.data, q)
            base.append(time.perf_counter() - t0)
    every = ftik.collision.pair_names(robot, [TABLE, BALL])
    scenes = {
        "15 pairs": [n for n in every if "|table" in n or "|ball" in n] + ["link2|link6"],
        "35 pairs": list(every),
    }
    print(f"pin.computeJointJacobians from Python: {figures(np.array(base))}")
    for label, names in scenes.items():
        model = build_collision_model(robot, [TABLE, BALL], pairs=names)
        P, n = model.n_pairs, robot.nq
        G, h, dist, witness, work = np.empty((P, n)), np.empty(P), np.empty(P), np.empty((P, 9)), model.work()
        arrays = model.arrays
        _batch(jacs, placements, *arrays, G, h, dist, witness, work, 0, BATCH)  # compile, warm up
        compiled, active = [], 0
        for _ in range(args.repeat):
            for start in range(0, len(qs) - BATCH + 1, BATCH):
                t0 = time.perf_counter()
                active += _batch(jacs, placements, *arrays, G, h, dist, witness, work, start, BATCH)
                compiled.append((time.perf_counter() - t0) / BATCH)
        python = []
        for _ in range(args.repeat):
            for k in range(len(qs)):
                t0 = time.perf_counter()
                collision_rows(jacs[k], placements[k], *arrays, 0.01, 0.04, 0.05, G, h, dist, witness, work)
                python.append(time.perf_counter() - t0)
        calls = args.repeat * (len(qs) // BATCH) * BATCH
        ratio = np.median(compiled) / np.median(base)
        print(f"\n{label} ({P} rows, {active / calls:.1f} active per call on average):")
        print(f"  compiled     {figures(np.array(compiled))}   ratio to computeJointJacobians {ratio:.2f}")
        print(f"  from Python  {figures(np.array(python))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
