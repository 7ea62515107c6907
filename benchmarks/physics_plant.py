"""The MuJoCo plant's figures: where the tracking error comes from, and what the physics costs per tick.

Parts (``--part``, default both):

* ``budget``: ``paper-circle`` (the paper's locks: joint 7 at 0 s, joint 3 at 5 s, joint 5 at
  10 s; the fault-aware QP controller ``exact``, lag-aware with the plant's
  :meth:`~ftik.physics.MujocoPlant.controller_options`) on :class:`ftik.physics.MujocoPlant` and on
  variants that remove one error source at a time: no actuation delay, exact sensing (no encoder
  noise or quantisation), both; and the kinematic :class:`ftik.Plant` with the same delay, command
  lag, encoder and noise (the drives' model without the physics). For each: max EE error over the
  run, over the start (first 0.1 s), after it, and around each lock (0.1 s from its onset); RMS;
  fallback and failed ticks; how far each locked joint moves after its lock.
* ``timing``: the loop per tick on the ideal plant against the MuJoCo plant, same controller
  (``exact`` with the plant's options), same process, runs interleaved (``--repeat`` each): the
  interval between successive ticks of :func:`ftik.simulate` (its ``on_tick`` hook), median / p99 /
  max, and the ratio of medians, in wall time and in this thread's CPU time (``thread_time_ns``:
  what the loop itself costs when other processes share the cores; wall time adds their
  preemption). Timings on a shared machine: quote them with its load.

Run: ``python benchmarks/physics_plant.py [--part budget|timing] [--duration 30] [--repeat 3]
[--out ftik-out/physics-plant]``; writes ``physics_plant_<part>.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

import ftik


def _plant(kind: str) -> ftik.Plant | None:
    from ftik.physics import MujocoPlant
    from ftik.physics.plant import ANGLE_NOISE, ENCODER_RESOLUTION

    if kind == "mujoco":
        return MujocoPlant()
    if kind == "mujoco, no delay":
        return MujocoPlant(delay_ticks=0)
    if kind == "mujoco, exact sensing":
        return MujocoPlant(encoder_resolution=0.0, angle_noise=0.0)
    if kind == "mujoco, no delay, exact sensing":
        return MujocoPlant(delay_ticks=0, encoder_resolution=0.0, angle_noise=0.0)
    if kind == "kinematic plant, same delay/lag/sensing":
        lag = MujocoPlant().lag_s
        return ftik.Plant(delay_ticks=1, lag_s=lag, encoder_resolution=ENCODER_RESOLUTION,
                          measurement_noise=float(np.sqrt(2.0) * ANGLE_NOISE / 1e-3), seed=0)  # fmt: skip
    if kind == "ideal":
        return None
    raise ValueError(kind)


BUDGET_PLANTS = ("mujoco", "mujoco, no delay", "mujoco, exact sensing", "mujoco, no delay, exact sensing",
                 "kinematic plant, same delay/lag/sensing")  # fmt: skip


def _options(plant: ftik.Plant | None, dt: float) -> dict[str, float]:
    """The controller options of the MuJoCo runs (also for the kinematic plant with its delay and lag)."""
    matched = getattr(plant, "controller_options", None)
    if callable(matched):
        out: dict[str, float] = matched(dt)
        return out
    return {"kp": 50.0, "lead_s": 1e-3, "lag_s": 2e-3}


def budget(duration: float) -> dict[str, Any]:
    robot = ftik.load_robot("iiwa7")
    sc = ftik.scenarios.get_scenario("paper-circle")
    rows = []
    for kind in BUDGET_PLANTS:
        plant = _plant(kind)
        ctrl = ftik.QPController(robot, "exact", **_options(plant, sc.dt))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
            traj = ftik.run_scenario("paper-circle", ctrl, plant=plant, duration=duration)
        err, t = traj.position_error, traj.t
        s = traj.summary()
        locks = {}
        for f in s["faults"]:
            j, k = robot.joint_index(f["joint"]), int(round(f["time_s"] / sc.dt))
            if k < t.size:
                window = (t >= f["time_s"]) & (t < f["time_s"] + 0.1)
                locks[f["joint"]] = {"moves_rad": float(np.abs(traj.q[k:, j] - traj.q[k, j]).max()),
                                     "max_error_m_next_0.1s": float(err[window].max())}  # fmt: skip
        rows.append({
            "plant": kind, "max_error_m": float(err.max()), "max_error_start_m": float(err[t < 0.1].max()),
            "max_error_after_start_m": float(err[t >= 0.1].max()), "rms_error_m": s["rms_position_error_m"],
            "fallback_ticks": s["fallback_ticks"], "failed_ticks": s["failed_ticks"], "locks": locks,
            "wall_s": s["wall_time_s"],
        })  # fmt: skip
        print(f"{kind:42s} max {rows[-1]['max_error_m']:.2e} m (start {rows[-1]['max_error_start_m']:.2e}, after "
              f"{rows[-1]['max_error_after_start_m']:.2e}), rms {rows[-1]['rms_error_m']:.2e}, fallback "
              f"{rows[-1]['fallback_ticks']}, failed {rows[-1]['failed_ticks']}, locks "
              + ", ".join(f"{j} moves {v['moves_rad']:.1e} rad / err {v['max_error_m_next_0.1s']:.1e} m"
                          for j, v in locks.items()), flush=True)  # fmt: skip
    return {"scenario": "paper-circle", "duration_s": duration, "rows": rows}


def _loop_ticks(plant: ftik.Plant | None, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-tick loop intervals [µs] of one paper-circle run (successive on_tick calls): wall time
    and this thread's CPU time."""
    robot = ftik.load_robot("iiwa7")
    wall: list[int] = []
    cpu: list[int] = []
    wall_clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns

    def hook(*_: Any) -> None:
        wall.append(wall_clock())
        cpu.append(cpu_clock())

    ctrl = ftik.QPController(robot, "exact", **_options(_plant("mujoco"), 1e-3))
    ftik.run_scenario("paper-circle", ctrl, plant=plant, duration=duration, on_tick=hook)
    return np.diff(np.array(wall, dtype=np.int64)) / 1e3, np.diff(np.array(cpu, dtype=np.int64)) / 1e3


def timing(duration: float, repeat: int) -> dict[str, Any]:
    _loop_ticks(None, 0.2)  # warm-up: compiled kernels load
    _loop_ticks(_plant("mujoco"), 0.2)
    samples: dict[str, dict[str, list[np.ndarray]]] = {"ideal": {"wall": [], "cpu": []},
                                                       "mujoco": {"wall": [], "cpu": []}}  # fmt: skip
    for _ in range(repeat):  # interleaved so a drift of the machine's load does not favour one
        for kind, runs in samples.items():
            wall, cpu = _loop_ticks(_plant(kind), duration)
            runs["wall"].append(wall)
            runs["cpu"].append(cpu)
    stats: dict[str, dict[str, dict[str, float]]] = {}
    for kind, runs in samples.items():
        stats[kind] = {}
        for clock, values in runs.items():
            v = np.concatenate(values)
            stats[kind][clock] = {"ticks": int(v.size), "median_us": float(np.median(v)),
                                  "p99_us": float(np.percentile(v, 99)), "max_us": float(v.max())}  # fmt: skip
    ratios = {clock: stats["mujoco"][clock]["median_us"] / stats["ideal"][clock]["median_us"]
              for clock in ("wall", "cpu")}  # fmt: skip
    for kind, by_clock in stats.items():
        for clock, st in by_clock.items():
            print(f"{kind:7s} loop per tick ({clock:4s}): median {st['median_us']:.1f} µs, p99 {st['p99_us']:.1f} µs, "
                  f"max {st['max_us']:.0f} µs ({st['ticks']} ticks)")
    print(f"MuJoCo plant / ideal plant, median loop per tick: {ratios['wall']:.2f}x wall, {ratios['cpu']:.2f}x CPU "
          f"(load avg {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores)")
    return {"controller": "QPController(exact, kp=50, lead_s=1e-3, lag_s=2e-3)", "duration_s": duration,
            "repeat": repeat, "stats": stats, "ratio_median": ratios, "loadavg_1min": os.getloadavg()[0]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=["budget", "timing", "all"], default="all")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated time per run [s] (budget)")
    ap.add_argument("--timing-duration", type=float, default=5.0, help="simulated time per timed run [s]")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per plant")
    ap.add_argument("--out", default="ftik-out/physics-plant")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    parts = ["budget", "timing"] if args.part == "all" else [args.part]
    for part in parts:
        res = budget(args.duration) if part == "budget" else timing(args.timing_duration, args.repeat)
        res["command"] = " ".join(["python", "benchmarks/physics_plant.py", *(sys.argv[1:] if argv is None else argv)])
        (out / f"physics_plant_{part}.json").write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
