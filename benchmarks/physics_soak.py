"""Physics soak: a long noisy run of the physics-detection setting without any fault, checked for
false alarms and error growth.

The paper's circle repeated for the whole run (20 turns in 10 min, ``benchmarks/soak.py``'s
``repeated_circle``), no fault, on :class:`ftik.physics.MujocoPlant` (its defaults: published iiwa7
masses, servo drives, 1-tick delay, encoder noise giving 1e-3 rad/s on the measured velocity,
seeded), the fault-unaware QP controller with the plant's ``controller_options`` and
``FaultObserver.for_plant(plant, probe=True)`` — what ``ftik run physics-detection`` runs, minus
the locks. A false alarm is a joint the observer judged ``faulty`` at any tick. Also: max / RMS EE
error per minute, probes, wall time.

Run: ``python benchmarks/physics_soak.py [--minutes 10] [--seed 0] [--out ftik-out/physics-soak]``;
writes ``physics_soak.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import ftik
from ftik.scenarios import THETA0

sys.path.insert(0, str(Path(__file__).resolve().parent))
from soak import per_minute, repeated_circle  # noqa: E402  (benchmarks/ is not a package)


def physics_soak(minutes: float = 10.0, seed: int = 0) -> dict[str, Any]:
    """One fault-free run of ``minutes`` [min]; its figures (JSON-ready)."""
    from ftik.physics import MujocoPlant

    robot = ftik.load_robot("iiwa7")
    duration = 60.0 * minutes
    plant = MujocoPlant(robot, seed=seed)
    observer = ftik.FaultObserver.for_plant(plant, probe=True)
    controller = ftik.QPController(robot, "exact", **plant.controller_options(1e-3))
    path = repeated_circle(robot.position(THETA0), duration)
    t0 = time.perf_counter()
    traj = ftik.simulate(robot, path, [], controller, dt=1e-3, q0=THETA0, aware=False, observer=observer, plant=plant)
    wall = time.perf_counter() - t0
    s = traj.summary()
    flagged = [robot.joint_names[j] for j in range(robot.nq) if np.any(traj.columns[f"status{j + 1}"] == 2.0)]
    probes = traj.meta["observer"]["probes"]
    return {
        "minutes": minutes, "seed": seed, "ticks": s["ticks"], "plant": plant.describe(),
        "false_alarms": flagged, "n_false_alarms": len(flagged), "joint_status": s["joint_status"],
        "max_error_m": s["max_position_error_m"], "rms_error_m": s["rms_position_error_m"],
        "fallback_ticks": s["fallback_ticks"], "failed_ticks": s["failed_ticks"], "probes": len(probes),
        "per_minute": per_minute(traj), "wall_time_s": wall, "us_per_tick": 1e6 * wall / s["ticks"],
        "loadavg_1min": os.getloadavg()[0],
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="ftik-out/physics-soak")
    args = ap.parse_args(argv)
    res = physics_soak(args.minutes, args.seed)
    res["command"] = " ".join(["python", "benchmarks/physics_soak.py", *(sys.argv[1:] if argv is None else argv)])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "physics_soak.json").write_text(json.dumps(res, indent=2) + "\n")
    print(f"{res['minutes']:g} min, {res['ticks']} ticks, no fault: false alarms {res['n_false_alarms']} "
          f"{res['false_alarms']}, statuses {res['joint_status']}, max error {res['max_error_m']:.2e} m, "
          f"rms {res['rms_error_m']:.2e} m, fallback {res['fallback_ticks']}, failed {res['failed_ticks']}, "
          f"{res['probes']} probes, wall {res['wall_time_s']:.0f} s ({res['us_per_tick']:.0f} µs/tick)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
