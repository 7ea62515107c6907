"""The collision scenarios (``ftik.collision.scenes.collision_scenarios()``: those of
``ftik.SCENARIOS`` with obstacles or self-collision pairs): their clearance without rows, and with the velocity
damper's rows in a reference loop.

    python benchmarks/collision_scenes.py                 # without rows (~1 min per scene)
    python benchmarks/collision_scenes.py --with-rows     # and the reference loop (~3 min per scene)
    python benchmarks/collision_scenes.py --with-rows --scene table-joint2-lock --table 0.30 0.17

For each scenario: its path (``paper-circle``'s: 0.2 m circle, 30 s, 1 kHz) from its start, its
lock, run by ``ftik.simulate`` with
``QPController(robot, "exact")`` and no rows; then the clearance of every tick
(``ftik.collision.clearance``): the smallest, when and which pair, the stretch where it is
negative, and the smallest before the lock.

``--with-rows`` also runs a reference loop with the damper's rows (d_s = 0.01 m, d_i = 0.04 m,
xi = 0.05 m/s), a plain Python loop, not ftik's compiled tick: each tick the same QP as the
controller (min |u|^2 subject to J u = v with the secant aim, the box of
``ftik.velocity_bounds`` with the locked joint pinned) plus the rows ``G u <= h``, solved by
quadprog; where that is infeasible (the path is blocked) the task gives way: least squares
inside the box and the rows (Clarabel), and if the box and the rows have no common point,
least squares with the rows softened (slacks weighted 1e3). It prints the largest position
error, the blocked ticks, the error over the last second and the smallest clearance.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import numpy as np
import pinocchio as pin
import qpsolvers

import ftik
from ftik.collision import build_collision_model, clearance, collision_rows
from ftik.collision.scenes import TABLE, collision_scenarios
from ftik.scenarios import Scenario

D_S, D_I, XI = 0.01, 0.04, 0.05
MU = 1e-4  # [s^2]: the blocked ticks' damping of |u|^2 against the task error


def lock(scene: Scenario, robot: ftik.Robot) -> ftik.JointLock:
    """The scenario's one lock, its joint an index of ``robot``."""
    (fault,) = scene.chain_faults(robot)
    assert isinstance(fault, ftik.JointLock)
    return fault


def without_rows(scene: Scenario) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray]:
    """Tick times [s], clearance [m] and closest pair per tick of the run without rows, and the
    clearance of the pair that comes closest over the whole run, per tick."""
    robot = ftik.load_robot(scene.robot)
    path = scene.path(robot.position(scene.q0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
        traj = ftik.simulate(robot, path, [lock(scene, robot)], ftik.QPController(robot, "exact"), dt=1e-3,
                             q0=scene.q0)
    d, who = clearance(robot, traj.q, scene.obstacles, self_collision=scene.self_collision)
    worst, _ = clearance(robot, traj.q, scene.obstacles, self_collision=scene.self_collision,
                         pairs=[who[int(np.argmin(d))]])
    return traj.t, d, who, worst


def reference_loop(scene: Scenario) -> dict[str, float]:
    robot = ftik.load_robot(scene.robot)
    path = scene.path(robot.position(scene.q0))
    model = build_collision_model(robot, scene.obstacles, self_collision=scene.self_collision)
    n, dt, steps = robot.nq, 1e-3, 30000
    fault = lock(scene, robot)
    locked, lock_time = int(fault.joint), fault.time_s
    P = model.n_pairs
    G, h, dist, witness, work = np.empty((P, n)), np.empty(P), np.empty(P), np.empty((P, 9)), model.work()
    err = np.empty(steps + 1)
    clr = np.empty(steps + 1)
    blocked = np.zeros(steps + 1, dtype=bool)
    q = np.array(scene.q0, dtype=float)
    fid = robot.frame_id
    for k in range(steps + 1):
        t = k * dt
        pin.computeJointJacobians(robot.model, robot.data, q)
        pin.updateFramePlacement(robot.model, robot.data, fid)
        x = robot.data.oMf[fid].translation.copy()
        J = pin.getFrameJacobian(robot.model, robot.data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        err[k] = np.linalg.norm(x - path.position(t))
        collision_rows(robot.data.J.T, robot.joint_placements(), *model.arrays, D_S, D_I, XI, G, h, dist, witness, work)
        clr[k] = dist.min()
        if k == steps:
            break
        v = (path.position(t + dt) - x) / dt
        pinned = [locked] if t >= lock_time else []
        lo, hi = ftik.velocity_bounds(q, robot.q_min, robot.q_max, robot.qd_max, pinned)
        act = h < 1.0
        Ga, ha = (G[act], h[act]) if act.any() else (None, None)
        u = qpsolvers.solve_qp(np.eye(n), np.zeros(n), Ga, ha, J, v, lo, hi, solver="quadprog")
        if u is None:
            blocked[k] = True
            u = qpsolvers.solve_qp(J.T @ J + MU * np.eye(n), -J.T @ v, Ga, ha, None, None, lo, hi, solver="clarabel")
        if u is None:  # the box and the rows have no common point: the rows softened
            m = int(act.sum())
            H = np.zeros((n + m, n + m))
            H[:n, :n] = J.T @ J + MU * np.eye(n)
            H[n:, n:] = 1e3 * np.eye(m)
            z = qpsolvers.solve_qp(H, np.concatenate([-J.T @ v, np.zeros(m)]), np.hstack([G[act], -np.eye(m)]),
                                   h[act], None, None, np.concatenate([lo, np.zeros(m)]),
                                   np.concatenate([hi, np.full(m, np.inf)]), solver="clarabel")
            u = z[:n] if z is not None else np.zeros(n)
        q = q + dt * u
    stretch = np.flatnonzero(blocked) * dt
    return {
        "max_error_m": float(err.max()),
        "last_second_error_m": float(err[-1000:].max()),
        "blocked_ticks": int(blocked.sum()),
        "blocked_from_s": float(stretch.min()) if stretch.size else np.nan,
        "blocked_to_s": float(stretch.max()) if stretch.size else np.nan,
        "min_clearance_m": float(clr.min()),
        "min_clearance_at_s": float(np.argmin(clr) * dt),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--with-rows", action="store_true", help="also run the reference loop with rows")
    parser.add_argument("--scene", action="append", choices=sorted(collision_scenarios()), help="default: all")
    parser.add_argument("--table", nargs=2, type=float, metavar=("XMIN", "ZTOP"),
                        help="table-joint2-lock with another table: its front edge x and its top z [m] "
                             "(the same depth, width and thickness)")
    args = parser.parse_args(argv)
    scenes = collision_scenarios()
    if args.table:
        xmin, ztop = args.table
        half = TABLE.half_extents
        other = ftik.Box([xmin + half[0], TABLE.center[1], ztop - half[2]], half, name="table")
        scenes["table-joint2-lock"] = dataclasses.replace(scenes["table-joint2-lock"], obstacles=(other,),
                                                          description=f"{scenes['table-joint2-lock'].description}"
                                                          f" (x from {xmin} m, top at {ztop} m)")
    warnings.simplefilter("ignore", qpsolvers.SparseConversionWarning)  # Clarabel's dense-to-sparse note
    for name in args.scene or list(scenes):
        scene = scenes[name]
        t0 = time.perf_counter()
        t, d, who, worst = without_rows(scene)
        k = int(np.argmin(d))
        inside = t[d < 0]
        before = t < min(f.time_s for f in scene.faults)
        print(f"\n{name}: {scene.description}")
        print(f"  without rows: clearance min {d[k] * 1e3:.1f} mm at {t[k]:.2f} s ({who[k]}); "
              + (f"negative from {inside.min():.2f} to {inside.max():.2f} s; " if inside.size else "never negative; ")
              + f"before the lock >= {d[before].min() * 1e3:.1f} mm, {who[k]} >= {worst[before].min() * 1e3:.1f} mm "
              + f"({time.perf_counter() - t0:.0f} s)")
        if args.with_rows:
            t0 = time.perf_counter()
            res = reference_loop(scene)
            stretch = (f"from {res['blocked_from_s']:.2f} to {res['blocked_to_s']:.2f} s"
                       if res["blocked_ticks"] else "none")
            print(f"  reference loop with rows: max error {res['max_error_m']:.2e} m, last second "
                  f"{res['last_second_error_m']:.2e} m; blocked ticks {res['blocked_ticks']} ({stretch}); "
                  f"clearance min {res['min_clearance_m'] * 1e3:.3f} mm at {res['min_clearance_at_s']:.2f} s "
                  f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
