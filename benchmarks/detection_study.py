"""Issue 15 — find every fault: before/after numbers for the fault observer.

Parts (``--part``, default all):

* ``late``: a joint that locks while unexcited. Paper circle, controller unaware, lock of joint
  j at time T (j = 6, 7; T = 5, 8.3 s), observer ``FaultObserver(probing=ProbeConfig())``
  (before: one probe per joint near the start) against ``FaultObserver(probe=True)`` (after: the
  watch policy); detection delay, and the EE deviation probing causes (max over the run of
  |x_probe - x_no_probe| on the first 10 s of the fault-free circle).
* ``loe``: loss of effectiveness of joint 2 at 3 s, factors 0.2, 0.5, 0.9, 1e-3 rad/s noise, 2 seeds:
  error of the reported estimate against time after the onset (before: the 20-tick windowed
  reading, which freezes when the joint is locked; after: the refined estimate, fed back as
  effectiveness); figure ``loe_error.png``.
* ``realistic``: the realistic-detection setting over ``--minutes`` (default 10) of the circle
  (20 turns of 30 s), ``Plant.realistic()``; tracking error, detection delays, false alarms,
  probes; figure ``realistic_error.png``.

Run: ``python benchmarks/detection_study.py [--part late|loe|realistic] [--dt 1e-3] [--minutes 10]
[--out ftik-out/detection-study]``; writes ``detection_study_<part>.json`` and figures.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

import ftik
from ftik.controllers import QPController
from ftik.faults import JointLock, LossOfEffectiveness
from ftik.observer import FaultObserver, ProbeConfig
from ftik.paths import Circle
from ftik.scenarios import REALISTIC_KP, THETA0
from ftik.simulation import simulate


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def late(robot: ftik.Robot, dt: float, out: Path) -> dict[str, Any]:
    path = Circle(robot.position(THETA0), 0.2, 30.0, "xy")
    res: dict[str, Any] = {}
    for joint in (6, 7):
        for t_lock in (5.0, 8.3):
            row: dict[str, Any] = {}
            for name, make in (("before (probe once)", lambda: FaultObserver(probing=ProbeConfig())),
                               ("after (watch)", lambda: FaultObserver(probe=True))):
                tr = simulate(robot, path, [JointLock(f"joint{joint}", t_lock)], dt=dt, duration=t_lock + 3.0,
                              q0=THETA0, aware=False, observer=make())
                det = tr.meta["detection_time_s"].get(f"joint{joint}")
                others = [k for k, v in tr.meta["joint_status"].items() if v == "faulty" and k != f"joint{joint}"]
                row[name] = {"delay_s": None if det is None else round(det - t_lock, 6), "false_alarms": others,
                             "probes": len(tr.meta["observer"]["probes"]),
                             "max_error_m": float(tr.position_error.max())}
            res[f"joint{joint}@{t_lock:g}"] = row
            parts = []
            for k, v in row.items():
                d = "not detected" if v["delay_s"] is None else f"{v['delay_s'] * 1e3:.0f} ms"
                parts.append(f"{k}: delay {d}, max err {v['max_error_m']:.1e} m")
            print(f"joint{joint} locks at {t_lock:g} s: " + "; ".join(parts), flush=True)
    free = {}
    for name, obs in (("none", None), ("watch", FaultObserver(probe=True))):
        free[name] = simulate(robot, path, [], dt=dt, duration=10.0, q0=THETA0, aware=False, observer=obs)
    dev = float(np.linalg.norm(free["watch"].x - free["none"].x, axis=1).max())
    fa = [k for k, v in free["watch"].meta["joint_status"].items() if v == "faulty"]
    res["fault_free"] = {"ee_deviation_from_probing_m": dev, "false_alarms": fa,
                         "probes": len(free["watch"].meta["observer"]["probes"]),
                         "max_error_m": float(free["watch"].position_error.max())}
    print(f"fault-free circle with watch probing: EE deviation caused by probing {dev:.2e} m, "
          f"{len(free['watch'].meta['observer']['probes'])} probes, false alarms {fa or 'none'}")
    return res


def loe(robot: ftik.Robot, dt: float, out: Path, seeds: int = 2) -> dict[str, Any]:
    path = Circle(robot.position(THETA0), 0.2, 30.0, "xy")
    onset, dur = 3.0, 5.1
    res: dict[str, Any] = {}
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for factor in (0.2, 0.5, 0.9):
        errs_b, errs_a, ci = [], [], []
        for seed in range(seeds):
            plant = ftik.Plant(measurement_noise=1e-3, seed=seed)
            tr = simulate(robot, path, [LossOfEffectiveness("joint2", onset, factor=factor)], dt=dt, duration=dur,
                          q0=THETA0, aware=False, observer=FaultObserver(), plant=plant)
            before = simulate(robot, path, [LossOfEffectiveness("joint2", onset, factor=factor)], dt=dt,
                              duration=dur, q0=THETA0, aware=False, observer=FaultObserver(feedback="lock"),
                              plant=ftik.Plant(measurement_noise=1e-3, seed=seed))
            t = tr.t - onset
            errs_a.append(np.abs(tr.columns["sigma_refined2"] - factor))
            errs_b.append(np.abs(before.columns["sigma2"] - factor))
            ci.append(tr.meta["effectiveness"]["joint2"]["ci95"])
        ea, eb = np.nanmax(errs_a, axis=0), np.nanmax(errs_b, axis=0)
        at = {f"{s:g}s": {"after": float(ea[np.searchsorted(t, s)]), "before": float(eb[np.searchsorted(t, s)])}
              for s in (0.1, 0.5, 1.0, 2.0)}
        res[f"{factor:g}"] = {"abs_error_max_over_seeds": at, "ci95_at_end": ci}
        line = ax.semilogy(t, np.maximum(ea, 1e-6), label=f"refined, factor {factor:g}")[0]
        ax.semilogy(t, np.maximum(eb, 1e-6), ls=":", color=line.get_color())
        print(f"LoE {factor:g}: |error| at 2 s after onset: after {at['2s']['after']:.4f}, "
              f"before {at['2s']['before']:.4f} (max over {seeds} seeds); ci95 {np.round(ci, 4).tolist()}", flush=True)
    ax.axhline(0.01, color="k", lw=0.8)
    ax.set(xlim=(-0.1, dur - onset), ylim=(1e-5, 1.0), xlabel="time after onset [s]",
           ylabel="|sigma estimate - truth| (max over seeds)",
           title="joint 2 loss of effectiveness at 3 s, 1e-3 rad/s noise: refined (solid) vs windowed+lock (dotted)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(out / "loe_error.png", dpi=120)
    plt.close(fig)
    return res


def realistic(robot: ftik.Robot, dt: float, out: Path, minutes: float) -> dict[str, Any]:
    turns = max(1, int(round(minutes * 2)))
    path = Circle(robot.position(THETA0), 0.2, 30.0 * turns, "xy", turns=turns)
    plant = ftik.Plant.realistic(seed=0)
    faults = [JointLock("joint3", 5.0), JointLock("joint5", 10.0), JointLock("joint7", 0.0)]
    ctrl = QPController(robot, "exact", kp=REALISTIC_KP, lead_s=plant.delay_ticks * dt, lag_s=plant.lag_s)
    t0 = time.perf_counter()
    tr = simulate(robot, path, faults, ctrl, dt=dt, duration=30.0 * turns, q0=THETA0, aware=False,
                  observer=FaultObserver.for_plant(plant, probe=True), plant=plant)
    wall = time.perf_counter() - t0
    e = tr.position_error
    locks = {"joint3": 5.0, "joint5": 10.0, "joint7": 0.0}
    det = tr.meta["detection_time_s"]
    probes = tr.meta["observer"]["probes"]
    res = {
        "duration_s": float(tr.t[-1]), "dt": dt, "kp": REALISTIC_KP, "plant": plant.describe(), "wall_s": wall,
        "max_error_m": float(e.max()), "t_max_error_s": float(tr.t[e.argmax()]),
        "max_error_after_start_m": float(e[tr.t >= 0.05].max()), "rms_error_m": float(np.sqrt(np.mean(e**2))),
        "fallback_ticks": int(tr.fallback.sum()),
        "detection_delay_s": {j: (round(det[j] - t, 6) if j in det else None) for j, t in locks.items()},
        "false_alarms": [k for k, v in tr.meta["joint_status"].items() if v == "faulty" and k not in locks],
        "joint_status": tr.meta["joint_status"], "probes": len(probes),
        "probes_per_joint": {j: sum(p["joint"] == j for p in probes) for j in sorted({p["joint"] for p in probes})},
        "unresolved_probes": sum(p["outcome"] == "unresolved" for p in probes),
    }
    print(json.dumps(res, indent=1), flush=True)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4), constrained_layout=True)
    step = max(1, tr.t.size // 200_000)
    ax.semilogy(tr.t[::step], np.maximum(e[::step], 1e-10), lw=0.5)
    ax.axhline(1e-4, color="r", lw=0.8)
    for t in locks.values():
        ax.axvline(t, color="k", ls=":", lw=0.8)
    ax.set(xlabel="t [s]", ylabel="|r - r_d| [m]",
           title=f"realistic plant, {turns} turns, unaware + observer (watch probing), kp={REALISTIC_KP:g}")
    fig.savefig(out / "realistic_error.png", dpi=120)
    plt.close(fig)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=["late", "loe", "realistic", "all"], default="all")
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--out", default="ftik-out/detection-study")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
    robot = ftik.load_robot("iiwa7")
    parts = ["late", "loe", "realistic"] if args.part == "all" else [args.part]
    for part in parts:
        if part == "late":
            res = late(robot, args.dt, out)
        elif part == "loe":
            res = loe(robot, args.dt, out)
        else:
            res = realistic(robot, args.dt, out, args.minutes)
        (out / f"detection_study_{part}.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    print(f"results in {out}/")


if __name__ == "__main__":
    main()
