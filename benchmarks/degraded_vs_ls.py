"""The smooth degraded mode against the least-squares fallback on random unreachable cases.

Each case is a path (a circle of random radius, plane, direction and speed, or a line out and
back, of random direction and length, both from a random start configuration near the paper's),
a set of one or two joints locked at random times, run by a backend's default ``QPController``
(the smooth degraded mode, the arm's limits: ``accel_limit="robot"``) and by the same with
``degraded="least-squares"`` (everything else equal). Many cases leave the arm's reach for a
while. Per case and backend it prints:

* the max end-effector error of each [m];
* the return lag [s]: the longest time, from a return of the least-squares run to within 1 mm
  of the path (for at least 0.25 s), until the smooth run is there too (0 when it already is;
  ``inf`` when it never is again);
* the ticks each spends degraded.

A case is *worse* when the smooth mode's max error exceeds the least-squares one by more than
5 mm, or its return lag exceeds 1 s. The summary gives the count of worse cases, the largest
excess and the largest lag.

    python benchmarks/degraded_vs_ls.py [--cases 40] [--seed 0] [--dt 0.01] [--backends pdnn,exact] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

import ftik
from ftik.exceptions import InfeasibleTicksWarning
from ftik.scenarios import THETA0
from ftik.tools.bench import machine_info, machine_line

#: max error over least squares allowed [m], and the return lag allowed [s].
ERROR_MARGIN = 5e-3
LAG_MARGIN = 1.0
#: "on the path": position error below this [m]; least squares is back on it when it stays
#: there for ``HOLD`` [s].
ON_PATH = 1e-3
HOLD = 0.25


@dataclass(frozen=True)
class Case:
    """One random case: start configuration [rad] (7,), path, locks, simulated time [s]."""

    q0: np.ndarray
    path: Any
    locks: tuple[ftik.JointLock, ...]
    duration: float
    label: str


def draw_case(robot: ftik.Robot, rng: np.random.Generator) -> Case:
    """A random path from a random start near the paper's, one or two random locks at random times."""
    q0 = THETA0 + rng.uniform(-0.3, 0.3, robot.nq)
    q0 = np.clip(q0, robot.q_min + 0.2, robot.q_max - 0.2)
    start = robot.position(q0)
    duration = float(rng.uniform(8.0, 16.0))
    if rng.random() < 0.6:
        plane = str(rng.choice(["xy", "yz", "zx"]))
        radius = float(rng.uniform(0.1, 0.35))
        turns = int(rng.integers(1, 3))
        path: Any = ftik.Circle(start, radius, duration, plane, ccw=bool(rng.random() < 0.5), turns=turns)
        label = f"circle {plane} r={radius:.2f} x{turns}"
    else:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        length = float(rng.uniform(0.2, 0.6))
        path = ftik.Polyline(np.array([start, start + length * d, start]), duration)
        label = f"line {length:.2f} m"
    n_locks = int(rng.integers(1, 3))
    joints = rng.choice(robot.nq, size=n_locks, replace=False)
    times = np.sort(rng.uniform(0.5, 0.5 * duration, n_locks))
    locks = tuple(ftik.JointLock(int(j), float(round(t, 2))) for j, t in zip(joints, times))
    label += " | " + ", ".join(f"j{lk.joint + 1}@{lk.time_s:.2f}s" for lk in locks)
    return Case(q0, path, locks, duration, label)


def draw_cases(robot: ftik.Robot, count: int, seed: int) -> list[Case]:
    """``count`` cases from ``seed``."""
    rng = np.random.default_rng(seed)
    return [draw_case(robot, rng) for _ in range(count)]


def vertical_circle_case(robot: ftik.Robot) -> Case:
    """Issue 29's example: the paper's circle in the vertical ``zx`` plane from the paper's start,
    the elbow (joint 4) locked at 4 s; out of reach from ~4 s to ~15 s."""
    path = ftik.Circle(robot.position(THETA0), 0.2, 30.0, "zx")
    return Case(THETA0.copy(), path, (ftik.JointLock(3, 4.0),), 20.0, "circle zx r=0.20 | j4@4.00s (issue 29)")


def return_lag(t: np.ndarray, ls_err: np.ndarray, smooth_err: np.ndarray, on_path: float = ON_PATH) -> float:
    """The longest time [s] from a return of least squares to the path (the first tick of a stretch
    of at least :data:`HOLD` with ``ls_err < on_path``, after ticks off it) until ``smooth_err <
    on_path`` (0 without such a return or when smooth is already on the path; inf if it never is
    again). Only returns count: a tick where the smooth run leaves the path a little before least
    squares does is not a late return."""
    ls_on, on = ls_err < on_path, smooth_err < on_path
    hold = int(round(HOLD / (t[1] - t[0]))) if len(t) > 1 else 1
    lag = 0.0
    for k in np.flatnonzero(~ls_on[:-1] & ls_on[1:]) + 1:
        if not ls_on[k : k + hold].all() or k + hold > len(t):
            continue  # least squares only crosses the path here
        back = np.flatnonzero(on[k:])
        lag = max(lag, float(t[k + back[0]] - t[k]) if back.size else np.inf)
    return lag


def run(robot: ftik.Robot, case: Case, backend: str, dt: float, degraded: str, aware: bool = True) -> ftik.Trajectory:
    """One run of ``case`` with the default ``QPController`` but for ``degraded``."""
    ctrl = ftik.QPController(robot, backend, degraded=degraded, dt=dt)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InfeasibleTicksWarning)
        return ftik.simulate(robot, case.path, list(case.locks), ctrl, dt=dt, duration=case.duration, q0=case.q0,
                             aware=aware)  # fmt: skip


def compare(robot: ftik.Robot, case: Case, backend: str, dt: float, aware: bool = True) -> dict[str, Any]:
    """The smooth mode against least squares on ``case`` (module doc)."""
    smooth = run(robot, case, backend, dt, "smooth", aware)
    ls = run(robot, case, backend, dt, "least-squares", aware)
    e_s, e_l = smooth.position_error, ls.position_error
    lag = return_lag(smooth.t, e_l, e_s)
    return {
        "case": case.label,
        "backend": backend,
        "smooth_max_m": float(e_s.max()),
        "ls_max_m": float(e_l.max()),
        "lag_s": lag,
        "smooth_degraded": int(np.asarray(smooth.fallback).sum()),
        "ls_degraded": int(np.asarray(ls.fallback).sum()),
        "worse": bool(e_s.max() > e_l.max() + ERROR_MARGIN or lag > LAG_MARGIN),
    }


def table(robot: ftik.Robot, cases: int = 40, seed: int = 0, dt: float = 1e-2, backends: str = "pdnn,exact",
          blind: bool = False, echo: bool = False) -> list[dict[str, Any]]:
    """Every case (the vertical circle, then ``cases`` random ones) by every backend: its
    :func:`compare` row, with its ``index``."""
    rows: list[dict[str, Any]] = []
    all_cases = [vertical_circle_case(robot), *draw_cases(robot, cases, seed)]
    for i, case in enumerate(all_cases):
        for backend in backends.split(","):
            r = compare(robot, case, backend, dt, aware=not blind)
            r["index"] = i
            rows.append(r)
            if echo:
                flag = "  WORSE" if r["worse"] else ""
                print(f"{i:3d} {backend:7s} {r['smooth_max_m']:14.4f} {r['ls_max_m']:10.4f} {r['lag_s']:7.2f} "
                      f"{r['smooth_degraded']:10d} {r['ls_degraded']:7d}  {case.label}{flag}", flush=True)  # fmt: skip
    return rows


def summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per backend: cases, worse cases (module doc), cases with degraded ticks, the largest
    excess over least squares [m] and the largest return lag [s]."""
    out = []
    for backend in dict.fromkeys(r["backend"] for r in rows):
        mine = [r for r in rows if r["backend"] == backend]
        out.append({"backend": backend, "cases": len(mine), "worse": sum(r["worse"] for r in mine),
                    "unreachable": sum(r["ls_degraded"] > 0 for r in mine),
                    "worse_cases": [r["index"] for r in mine if r["worse"]],
                    "max_excess_m": max(r["smooth_max_m"] - r["ls_max_m"] for r in mine),
                    "max_lag_s": max(r["lag_s"] for r in mine)})  # fmt: skip
    return out


def markdown(rows: list[dict[str, Any]]) -> list[str]:
    """The summary as a Markdown table (the limitations page's)."""
    lines = ["| backend | cases | worse (cases #) | with degraded ticks | largest excess over LS [mm] | "
             "largest return lag [s] |", "|---|---|---|---|---|---|"]  # fmt: skip
    for s in summary(rows):
        lag = "inf" if math.isinf(s["max_lag_s"]) else f"{s['max_lag_s']:.2f}"
        which = ", ".join(str(i) for i in s["worse_cases"]) or "-"
        lines.append(f"| {s['backend']} | {s['cases']} | {s['worse']} ({which}) | {s['unreachable']} | "
                     f"{s['max_excess_m'] * 1e3:.1f} | {lag} |")  # fmt: skip
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dt", type=float, default=1e-2, help="control period [s]")
    ap.add_argument("--backends", default="pdnn,exact")
    ap.add_argument("--blind", action="store_true", help="the controller is not told the locks (aware=False)")
    ap.add_argument("--json", default=None, help="also write the rows here")
    ap.add_argument("--markdown", action="store_true", help="print only the summary, as a Markdown table")
    args = ap.parse_args()
    robot = ftik.load_robot("iiwa7")
    if not args.markdown:
        print(f"machine: {machine_line(machine_info())}")
        print(f"command: python benchmarks/degraded_vs_ls.py --cases {args.cases} --seed {args.seed} --dt {args.dt} "
              f"--backends {args.backends}" + (" --blind" if args.blind else ""))  # fmt: skip
        print(f"{'#':>3s} {'backend':7s} {'smooth max [m]':>14s} {'LS max [m]':>10s} {'lag [s]':>7s} "
              f"{'deg. ticks':>10s} {'LS deg.':>7s}  case")  # fmt: skip
    rows = table(robot, args.cases, args.seed, args.dt, args.backends, args.blind, echo=not args.markdown)
    if args.markdown:
        print("\n".join(markdown(rows)))
    else:
        for s in summary(rows):
            lag_s = "inf" if math.isinf(s["max_lag_s"]) else f"{s['max_lag_s']:.2f}"
            print(f"{s['backend']}: {s['worse']} of {s['cases']} cases worse ({s['unreachable']} with degraded ticks); "
                  f"largest excess over LS {s['max_excess_m'] * 1e3:.1f} mm, largest lag {lag_s} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
