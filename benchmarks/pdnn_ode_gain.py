"""Gain study of the closed-loop PDNN (10): max end-effector error on paper-circle and paper-square
for several gains ``c`` on the tracking error.

Scenarios (docs/design.md, scenarios): iiwa, theta0 = 1.5·[pi/8, pi/6, 0, -pi/3, 0, -pi/8, pi/6], 30 s, paths in
the X–Y plane starting at r(0); box = locked joints + velocity limits + position limits
(beta = 2 s^-1) from :func:`ftik.velocity_bounds`, recomputed at each tick start; a locked joint
has effectiveness 0 in the plant from its lock time on. The controller knows the locks (this is
the fault-tolerant planning run, not the detection run).

Run: ``python benchmarks/pdnn_ode_gain.py [--dt 1e-3] [--gains 1,1e4,1e5] [--paths circle,square]``
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import ftik
from ftik.controllers.pdnn_ode import ClosedLoopPDNN, warmup

THETA0 = 1.5 * np.array([np.pi / 8, np.pi / 6, 0.0, -np.pi / 3, 0.0, -np.pi / 8, np.pi / 6])
DURATION = 30.0
#: 0-based joint index -> lock time [s]
FAULTS = {"circle": {2: 5.0, 4: 10.0, 6: 0.0}, "square": {2: 10.0, 5: 15.0, 6: 0.0}}


def circle_path(
    r0: np.ndarray, radius: float = 0.2, period: float = DURATION
) -> Callable[[float], np.ndarray]:
    """CCW circle in the X–Y plane through r0, centre r0 - (radius, 0, 0)."""
    centre = r0 - np.array([radius, 0.0, 0.0])
    w = 2.0 * math.pi / period

    def r_d(t: float) -> np.ndarray:
        return centre + radius * np.array([math.cos(w * t), math.sin(w * t), 0.0])

    return r_d


def square_path(
    r0: np.ndarray, side: float = 0.2, edge_time: float = DURATION / 4
) -> Callable[[float], np.ndarray]:
    """Square with corner r0, edges along -x, -y, +x, +y, ``edge_time`` each."""
    corners = r0 + side * np.array([[0, 0, 0], [-1, 0, 0], [-1, -1, 0], [0, -1, 0], [0, 0, 0]], dtype=float)

    def r_d(t: float) -> np.ndarray:
        x = min(max(t / edge_time, 0.0), 4.0)
        i = min(int(x), 3)
        f = x - i
        return corners[i] + f * (corners[i + 1] - corners[i])

    return r_d


@dataclass
class Run:
    path: str
    gain: float
    max_error: float
    rms_error: float
    max_error_after_1s: float
    substeps_per_tick: float
    wall_s: float
    success: bool
    max_lin_residual: float
    max_locked_drift: float
    t_max_error: float


def run(path: str, gain: float, dt: float = 1e-3, eps: float = 1e-4, duration: float = DURATION,
        rho: float = 1.0, robot: ftik.Robot | None = None, position_limits: bool = True) -> Run:
    """One closed-loop run of (10); returns its metrics."""
    robot = robot or ftik.load_robot("iiwa7")
    far = np.full(robot.nq, 1e3)  # [rad]: position limits that never bind
    q_min, q_max = (robot.q_min, robot.q_max) if position_limits else (-far, far)
    r0 = robot.position(THETA0)
    r_d = circle_path(r0) if path == "circle" else square_path(r0)
    faults = FAULTS[path]
    net = ClosedLoopPDNN(robot, eps=eps, gain=gain, rho=rho)
    q, u = THETA0.copy(), np.zeros(robot.nq)
    nticks = int(round(duration / dt))
    errs = np.empty(nticks)
    lock_angle: dict[int, float] = {}
    drift = 0.0
    subs = 0
    ok = True
    lin = 0.0
    t_start = time.perf_counter()
    for i in range(nticks):
        t0, t1 = i * dt, (i + 1) * dt
        locked = [j for j, tf in faults.items() if t0 >= tf - 1e-9]
        lo, hi = ftik.velocity_bounds(q, q_min, q_max, robot.qd_max, locked, beta=2.0)
        s = np.ones(robot.nq)
        s[locked] = 0.0
        for j in locked:
            lock_angle.setdefault(j, float(q[j]))
        q, u, info = net.advance(q, u, t0, t1, r_d, lo, hi, s)
        ok &= bool(info["success"])
        subs += info["substeps"]
        lin = max(lin, info["linearization_residual"])
        errs[i] = float(np.linalg.norm(info["error"]))
        if lock_angle:
            drift = max(drift, max(abs(q[j] - a) for j, a in lock_angle.items()))
    wall = time.perf_counter() - t_start
    after = errs[int(round(1.0 / dt)):]
    return Run(path, gain, float(errs.max()), float(np.sqrt(np.mean(errs**2))),
               float(after.max()) if after.size else float("nan"), subs / nticks, wall, ok, lin, drift,
               (int(np.argmax(errs)) + 1) * dt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--dt", type=float, default=1e-3, help="control tick [s]")
    ap.add_argument("--eps", type=float, default=1e-4)
    ap.add_argument("--gains", default="1,1e4,1e5", help="comma-separated c values (1/eps = 1e4)")
    ap.add_argument("--paths", default="circle,square")
    ap.add_argument("--rho", type=float, default=1.0, help="SDIRK2 step as a fraction of 1/omega")
    ap.add_argument("--duration", type=float, default=DURATION)
    ap.add_argument("--no-position-limits", action="store_true",
                    help="context only: drop the position-limit bounds (the paper's Omega has none)")
    args = ap.parse_args()
    t = time.perf_counter()
    warmup()
    print(f"numba compile/cache load: {time.perf_counter() - t:.2f} s")
    robot = ftik.load_robot("iiwa7")
    print(f"{'path':7s} {'c':>9s} {'max err [m]':>12s} {'rms [m]':>10s} {'max>1s [m]':>11s} "
          f"{'at [s]':>7s} {'sub/tick':>8s} {'wall [s]':>8s} {'lin res [m]':>11s} {'lock drift':>10s} ok")
    for path in args.paths.split(","):
        for g in (float(x) for x in args.gains.split(",")):
            res = run(path, g, args.dt, args.eps, args.duration, args.rho, robot, not args.no_position_limits)
            print(f"{res.path:7s} {res.gain:9.3g} {res.max_error:12.3e} {res.rms_error:10.3e} "
                  f"{res.max_error_after_1s:11.3e} {res.t_max_error:7.3f} {res.substeps_per_tick:8.1f} "
                  f"{res.wall_s:8.2f} "
                  f"{res.max_lin_residual:11.2e} {res.max_locked_drift:10.1e} {res.success}")


if __name__ == "__main__":
    main()
