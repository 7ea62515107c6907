"""The degraded mode on unreachable paths: smoothness and error, per scenario and controller.

For each scenario (default: ``circle-joint4-lock`` and ``paper-experiment``, plus the paper's
reachable circle and square as the check that feasible tracking is untouched) and controller
(``exact``, ``pdnn`` with default options, i.e. the smooth degraded mode where the installed
ftik has it; the same with ``degraded="least-squares"``, the paper's fallback; ``accel_limit=
"robot"``, every tick bounded; and ``pdnn-ode``, the closed-loop network (10)) it prints:

* the max end-effector error [m];
* the peak commanded acceleration max_j |acc_j| / qdd_max_j over all ticks but the first, the
  lock ticks and the path's own stop at its end (acc[k] = (qd_cmd[k+1] - qd_cmd[k]) / dt), and
  the same on the lock ticks;
* the worst joint's acceleration sign flips per second (|acc| > 1 rad/s^2 on both sides);
* the unreachable (fallback) ticks, and how long after the path is reachable again the error
  is back below 1e-6 m (recovery [s]; "-" if it never is).

    python benchmarks/degraded_mode.py [--scenarios circle-joint4-lock,paper-experiment] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import warnings
from typing import Any

import numpy as np

import ftik
from ftik.exceptions import InfeasibleTicksWarning
from ftik.scenarios import get_scenario
from ftik.tools.bench import machine_info, machine_line

#: iiwa7 acceleration limits [rad/s^2] (Larsen 2019 via Drake), for ftik versions without Robot.qdd_max.
IIWA7_QDD = np.array([8.57, 8.57, 8.74, 11.36, 12.23, 15.72, 15.72])


def controllers(robot: ftik.Robot) -> dict[str, Any]:
    """The compared controllers (those the installed ftik offers)."""
    out: dict[str, Any] = {}
    for name in ("exact", "pdnn"):
        out[name] = lambda name=name: ftik.QPController(robot, name)
        try:
            ftik.QPController(robot, name, degraded="least-squares")
            out[f"{name} least-squares"] = lambda name=name: ftik.QPController(robot, name, degraded="least-squares")
            out[f"{name} accel_limit=robot"] = lambda name=name: ftik.QPController(robot, name, accel_limit="robot")
        except (TypeError, ftik.InvalidInput):
            pass
    out["pdnn-ode"] = lambda: ftik.make_controller("pdnn-ode", robot)
    return out


def figures(traj: ftik.Trajectory, dt: float, lock_times: list[float], qdd: np.ndarray) -> dict[str, Any]:
    """The printed figures of one run."""
    acc = np.diff(traj.qd_cmd, axis=0) / dt
    lock_rows = sorted({int(round(t / dt)) - 1 for t in lock_times if t > 0} | {0})
    end = len(acc) - 1  # the path stops at its end: a velocity step of the path itself
    rest = np.ones(len(acc), dtype=bool)
    rest[[k for k in lock_rows if 0 <= k < len(acc)]] = False
    rest[end] = False
    ratio = np.abs(acc) / qdd
    big = (np.abs(acc[1:]) > 1.0) & (np.abs(acc[:-1]) > 1.0)
    flips = ((np.sign(acc[1:]) != np.sign(acc[:-1])) & big).sum(axis=0) / (traj.t[-1] - traj.t[0])
    err = traj.position_error
    fb = np.asarray(traj.fallback, dtype=bool)
    recovery: list[float] = []
    for k in np.flatnonzero(fb[:-1] & ~fb[1:]) + 1:  # first reachable tick after a stretch
        back = np.flatnonzero(err[k:] < 1e-6)
        recovery.append(float(traj.t[k + back[0]] - traj.t[k]) if back.size else float("nan"))
    return {
        "max_error_m": float(err.max()),
        "peak_acc_over_limit": float(ratio[rest].max()) if rest.any() else float("nan"),
        "lock_tick_acc_over_limit": float(ratio[lock_rows[1:]].max()) if len(lock_rows) > 1 else float("nan"),
        "flips_per_s_max": float(flips.max()),
        "flips_per_s": flips.round(2).tolist(),
        "fallback_ticks": int(fb.sum()),
        "recovery_s": recovery,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="circle-joint4-lock,paper-experiment,paper-circle,paper-square")
    ap.add_argument("--json", default=None, help="also write the figures here")
    args = ap.parse_args()
    warnings.simplefilter("ignore", InfeasibleTicksWarning)
    robot = ftik.load_robot("iiwa7")
    qdd = np.asarray(getattr(robot, "qdd_max", IIWA7_QDD))
    print(f"machine: {machine_line(machine_info())}")
    print(f"command: python benchmarks/degraded_mode.py --scenarios {args.scenarios}")
    head = f"{'scenario':20s} {'controller':26s} {'max err [m]':>11s} {'acc/limit':>9s} {'lock':>7s} {'flips/s':>7s}"
    print(head + f" {'unreach.':>8s}  recovery [s]")
    out: dict[str, Any] = {}
    for sc_name in args.scenarios.split(","):
        sc = get_scenario(sc_name)
        path = sc.make_path(robot.position(sc.q0))
        locks = [float(f.time_s) for f in sc.faults]
        for label, make in controllers(robot).items():
            traj = ftik.simulate(robot, path, list(sc.faults), make(), dt=sc.dt, duration=sc.duration, q0=sc.q0,
                                 aware=sc.aware)  # fmt: skip
            f = figures(traj, sc.dt, locks, qdd)
            out[f"{sc_name} / {label}"] = f
            rec = ", ".join("-" if np.isnan(r) else f"{r:.3f}" for r in f["recovery_s"]) or "-"
            print(f"{sc_name:20s} {label:26s} {f['max_error_m']:11.4e} {f['peak_acc_over_limit']:9.2f} "
                  f"{f['lock_tick_acc_over_limit']:7.1f} {f['flips_per_s_max']:7.2f} {f['fallback_ticks']:8d}  {rec}",
                  flush=True)  # fmt: skip
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
