"""Soak run: a long closed-loop run with a random fault schedule, checked for error growth and
memory growth.

Path: the paper's circle (docs/design.md, scenarios: iiwa from ``THETA0``, radius 0.2 m in the X–Y plane, centre
``r(0) - (0.2, 0, 0)``, one CCW turn per 30 s) repeated for the whole run (20 turns in 10 min),
as a :class:`ftik.CallablePath` with its analytic velocity.

Faults (seeded, :func:`random_schedule`): joint 7 locks at a random time in the first tenth of
the run, one of joints 1, 3, 5 locks at a random time in the first half, and one of joints 2, 4,
6 loses effectiveness (factor 0.5–0.9) in the second half. The fault-aware controller
(default) knows them; ``--observer`` runs the unaware controller with a
:class:`ftik.observer.FaultObserver` instead. A lock that leaves the circle unreachable shows as
fallback ticks (reported, not an error). ``--noise SIGMA`` runs a plant with white Gaussian
measurement noise of SIGMA [rad/s] on the joint velocity the observer reads
(``ftik.Plant(measurement_noise=SIGMA, seed=seed)``); with ``--observer`` the run then also
reports false alarms: joints never faulted that the observer judged ``faulty`` at any tick, and
false weakened verdicts: joints never faulted it judged ``weakened`` at any tick (with the
weakened joint's flag delay and estimate). ``--realistic`` runs the realistic-detection setting
instead: ``ftik.Plant.realistic(seed=seed)`` (1-tick delay, 5 ms velocity lag, encoder, 1e-3 rad/s
noise), the controller with kp = 50 and the lag-aware feed-forward, and with ``--observer`` the
observer with the plant's actuator model and watch probing (``FaultObserver.for_plant``).
``--healthy`` runs without faults (a healthy noisy run must never report ``weakened``).

Figures: per-minute max / RMS EE error [m] and fallback ticks; wall time; RSS [MB] before the
run (after a warm-up: the same run once before), its peak during the run (sampled ~100 times
through ``progress``), after the trajectory is dropped, and the bytes the trajectory itself
holds. A separate leak check repeats a shorter run ``--leak-runs`` times under ``tracemalloc``
and reports the Python-heap growth from the second run to the last (the first run warms
caches), which for no leak is ~0.

Run: ``python benchmarks/soak.py [--minutes 10] [--dt 1e-3] [--seed 0] [--observer [--probe]] [--noise 1e-3]
[--realistic] [--healthy] [--leak-runs 5 --leak-seconds 20] [--out soak.json]``; the weakened soaks:
``python benchmarks/soak.py --minutes 2 --observer --realistic [--healthy] --seed S --leak-runs 0``.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import time
import tracemalloc
from typing import Any

import numpy as np
from numpy.typing import NDArray

import ftik
from ftik.faults import JointFault, JointLock, LossOfEffectiveness
from ftik.scenarios import THETA0

Array = NDArray[np.float64]

PERIOD_S = 30.0
RADIUS_M = 0.2


def repeated_circle(start: Array, duration: float, radius: float = RADIUS_M, period: float = PERIOD_S
                    ) -> ftik.CallablePath:
    """The paper's circle from ``start`` [m], one CCW turn per ``period`` [s], for ``duration`` [s]."""
    centre = np.asarray(start, dtype=float) - [radius, 0.0, 0.0]
    w = 2.0 * np.pi / period

    def pos(t: float) -> Array:
        return centre + radius * np.array([np.cos(w * t), np.sin(w * t), 0.0])

    def vel(t: float) -> Array:
        return radius * w * np.array([-np.sin(w * t), np.cos(w * t), 0.0])

    return ftik.CallablePath(pos, duration, vel)


def random_schedule(seed: int, duration: float) -> list[JointFault]:
    """Seeded faults over a run of ``duration`` [s] (see the module docstring)."""
    rng = np.random.default_rng(seed)
    lock = f"joint{rng.choice([1, 3, 5])}"
    weak = f"joint{rng.choice([2, 4, 6])}"
    return [
        JointLock("joint7", float(rng.uniform(0.0, 0.1 * duration))),
        JointLock(lock, float(rng.uniform(0.0, 0.5 * duration))),
        LossOfEffectiveness(weak, float(rng.uniform(0.5 * duration, duration)), factor=float(rng.uniform(0.5, 0.9))),
    ]


def rss_mb() -> float:
    """Resident set size of this process [MB] (Linux ``/proc/self/statm``)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def trajectory_mb(traj: ftik.Trajectory) -> float:
    """Bytes held by the trajectory's arrays [MB]."""
    arrays = [traj.t, traj.q, traj.qd, traj.qd_cmd, traj.x, traj.xd, traj.status, traj.solve_time_s,
              traj.fallback, traj.iterations, *traj.columns.values()]
    return sum(a.nbytes for a in arrays) / 1e6


def per_minute(traj: ftik.Trajectory, window_s: float = 60.0) -> list[dict[str, float]]:
    """Max / RMS EE error [m] and fallback ticks per ``window_s`` of simulated time."""
    err = traj.position_error
    out = []
    edges = np.arange(0.0, float(traj.t[-1]) + 1e-9, window_s)
    for k, t0 in enumerate(edges):
        sel = (traj.t >= t0) & (traj.t < t0 + window_s) if k < len(edges) - 1 else traj.t >= t0
        if not sel.any() or (k == len(edges) - 1 and sel.sum() < 2 and k > 0):
            continue
        out.append({"minute": k, "max_error_m": float(err[sel].max()),
                    "rms_error_m": float(np.sqrt(np.mean(err[sel] ** 2))),
                    "fallback_ticks": int(traj.fallback[sel].sum())})
    return out


def joint_drift(traj: ftik.Trajectory, period: float = PERIOD_S) -> dict[str, Any]:
    """Joint angles [rad] at the start of every turn, and the mean drift per turn [rad/turn] from
    the end of the first turn (a transient: the start pose is not on the steady cycle) to the last.

    Minimum-norm velocity IK is not cyclic: a closed EE path does not bring the joints back, so
    the redundant joints walk a little every turn (null-space drift)."""
    idx = [int(np.argmin(np.abs(traj.t - k * period))) for k in range(int(traj.t[-1] // period) + 1)]
    q = traj.q[idx]
    per_turn = (q[-1] - q[1]) / (len(idx) - 2) if len(idx) > 2 else np.zeros(q.shape[1])
    return {"q_at_turn_start_rad": np.round(q, 6).tolist(), "drift_rad_per_turn": per_turn.tolist()}


def error_growth(minutes: list[dict[str, float]]) -> dict[str, float]:
    """Growth indicators: last-minute max error over the median of the per-minute maxima, and the
    least-squares slope of log10(max error) per minute (0 = flat)."""
    mx = np.array([m["max_error_m"] for m in minutes])
    if mx.size < 2:
        return {"last_over_median": 1.0, "log10_slope_per_minute": 0.0}
    slope = float(np.polyfit(np.arange(mx.size), np.log10(np.maximum(mx, 1e-15)), 1)[0])
    return {"last_over_median": float(mx[-1] / max(float(np.median(mx)), 1e-15)), "log10_slope_per_minute": slope}


PROBE = False  # --probe: the watching probe policy (FaultObserver(probe=True))
REALISTIC = False  # --realistic: Plant.realistic, the realistic-detection controller and observer


def _observer(seed: int = 0) -> Any:
    """The observer of the soak: defaults (effectiveness fed back), probing with ``--probe``; with
    ``--realistic`` the plant's actuator model and watch probing."""
    if REALISTIC:
        return ftik.FaultObserver.for_plant(ftik.Plant.realistic(seed=seed), probe=True)
    return ftik.FaultObserver(probe=PROBE)


def _plant(noise: float, seed: int) -> ftik.Plant | None:
    """The ideal plant (``None``) without noise, else one with ``noise`` [rad/s] measurement noise;
    with ``--realistic`` :meth:`ftik.Plant.realistic`."""
    if REALISTIC:
        return ftik.Plant.realistic(seed=seed)
    return ftik.Plant(measurement_noise=noise, seed=seed) if noise > 0.0 else None


def _controller(robot: ftik.Robot) -> Any:
    """The default QP controller, or with ``--realistic`` the realistic-detection one (kp = 50, the
    lag-aware feed-forward)."""
    if REALISTIC:
        from ftik.scenarios import REALISTIC_KP

        return ftik.QPController(robot, "exact", kp=REALISTIC_KP, lead_s=1e-3, lag_s=5e-3)
    return None


def detection(traj: ftik.Trajectory, robot: ftik.Robot, faults: list[JointFault]) -> dict[str, Any]:
    """Observer verdicts against the schedule: joints judged ``faulty`` at any tick, and the false
    alarms among them (joints with no fault in ``faults``); joints judged ``weakened`` at any tick,
    the false ones among them, and per joint that lost effectiveness the delay from its onset to
    its first ``weakened`` or ``faulty`` verdict and the estimate at the end. Empty without an
    observer."""
    n = robot.nq
    if f"status{n}" not in traj.columns:
        return {}
    from ftik.observer import STATUS_CODES

    faulted = {robot.joint_index(f.joint) for f in faults}
    codes = [traj.columns[f"status{j + 1}"] for j in range(n)]
    flagged = [j for j in range(n) if np.any(codes[j] == STATUS_CODES["faulty"])]
    weak = [j for j in range(n) if np.any(codes[j] == STATUS_CODES["weakened"])]
    false = [robot.joint_names[j] for j in flagged if j not in faulted]
    false_weak = [robot.joint_names[j] for j in weak if j not in faulted]
    losses = {}
    for f in faults:
        if isinstance(f, LossOfEffectiveness):
            j = robot.joint_index(f.joint)
            seen = np.flatnonzero((traj.t >= f.time_s) & ((codes[j] == STATUS_CODES["weakened"])
                                                          | (codes[j] == STATUS_CODES["faulty"])))
            est = traj.meta.get("effectiveness", {}).get(robot.joint_names[j], {}).get("estimate")
            losses[robot.joint_names[j]] = {
                "factor": f.factor, "onset_s": f.time_s,
                "first_verdict_delay_s": None if not seen.size else float(traj.t[seen[0]] + traj.t[1] - f.time_s),
                "first_verdict": None if not seen.size else
                ("weakened" if codes[j][seen[0]] == STATUS_CODES["weakened"] else "faulty"),
                "final_status": traj.meta.get("joint_status", {}).get(robot.joint_names[j]),
                "estimate_final": est, "estimate_error": None if est is None else abs(est - f.factor)}
    return {"flagged": [robot.joint_names[j] for j in flagged], "false_alarms": false,
            "n_false_alarms": len(false), "weakened": [robot.joint_names[j] for j in weak],
            "false_weakened": false_weak, "n_false_weakened": len(false_weak), "losses": losses}


def soak(minutes: float = 10.0, dt: float = 1e-3, seed: int = 0, observer: bool = False,
         robot: ftik.Robot | None = None, noise: float = 0.0, healthy: bool = False) -> dict[str, Any]:
    """One long run; returns its figures (JSON-ready). ``noise``: measurement noise [rad/s];
    ``healthy``: no faults."""
    robot = robot or ftik.load_robot("iiwa7")
    duration = 60.0 * minutes
    path = repeated_circle(robot.position(THETA0), duration)
    faults = [] if healthy else random_schedule(seed, duration)
    # the same run first, as a warm-up: compiled kernels load (or, on a cold cache, compile) on
    # first use (the first lock, the first degraded tick, the first probe, the reports), and that
    # one-time memory is not what the long run keeps (a 20-s warm-up with the faults moved into it
    # met most of them, but not every path the long run meets: on a cold cache the run then grew
    # the process by more than the bound while compiling)
    warm = ftik.simulate(robot, path, faults, _controller(robot), dt=dt, duration=duration, q0=THETA0,
                         aware=not observer, observer=_observer(seed) if observer else None,
                         plant=_plant(noise, seed))  # fmt: skip
    # and the same reports on it (summary, per-minute figures, drift, detection): what they load
    # on first use is loaded before the baseline too
    warm.summary(), per_minute(warm), joint_drift(warm), detection(warm, robot, faults), trajectory_mb(warm)
    del warm
    gc.collect()
    rss0 = rss_mb()
    peak = [rss0]

    def sample(done: int, total: int) -> None:
        peak[0] = max(peak[0], rss_mb())

    t0 = time.perf_counter()
    traj = ftik.simulate(robot, path, faults, _controller(robot), dt=dt, q0=THETA0, aware=not observer,
                         observer=_observer(seed) if observer else None, progress=sample,
                         plant=_plant(noise, seed))
    wall = time.perf_counter() - t0
    peak[0] = max(peak[0], rss_mb())
    s = traj.summary()
    mins = per_minute(traj)
    finite = bool(all(np.all(np.isfinite(a)) for a in (traj.q, traj.qd, traj.x)))
    margin = float(np.min(np.minimum(traj.q - robot.q_min, robot.q_max - traj.q)))
    result: dict[str, Any] = {
        "minutes": minutes, "dt": dt, "ticks": s["ticks"], "seed": seed, "observer": observer,
        "noise": ftik.Plant.realistic().measurement_noise if REALISTIC else noise,
        "realistic": REALISTIC, "healthy": healthy,
        "faults": s["faults"], "wall_time_s": wall, "us_per_tick": 1e6 * wall / s["ticks"],
        "max_error_m": s["max_position_error_m"], "rms_error_m": s["rms_position_error_m"],
        "fallback_ticks": s["fallback_ticks"], "failed_ticks": s["failed_ticks"], "finite": finite,
        "min_joint_limit_margin_rad": margin, "per_minute": mins, "growth": error_growth(mins),
        "drift": joint_drift(traj),
        "joint_status": s.get("joint_status"), "detection": detection(traj, robot, faults),
        "trajectory_mb": trajectory_mb(traj),
        "rss_before_mb": rss0, "rss_peak_mb": peak[0],
    }
    del traj
    gc.collect()
    result["rss_after_mb"] = rss_mb()
    return result


def leak_check(runs: int = 5, seconds: float = 20.0, dt: float = 1e-3, seed: int = 0, observer: bool = False,
               robot: ftik.Robot | None = None, noise: float = 0.0, healthy: bool = False) -> dict[str, Any]:
    """Repeat a ``seconds`` run ``runs`` times under tracemalloc, dropping each trajectory; report
    the traced Python heap [MB] and RSS [MB] after each run."""
    robot = robot or ftik.load_robot("iiwa7")
    path = repeated_circle(robot.position(THETA0), seconds)
    faults = [] if healthy else random_schedule(seed, seconds)
    heap, rss = [], []
    tracemalloc.start()
    try:
        for _ in range(runs):
            traj = ftik.simulate(robot, path, faults, _controller(robot), dt=dt, q0=THETA0, aware=not observer,
                                 observer=_observer(seed) if observer else None, plant=_plant(noise, seed))
            del traj
            gc.collect()
            heap.append(tracemalloc.get_traced_memory()[0] / 1e6)
            rss.append(rss_mb())
    finally:
        tracemalloc.stop()
    return {"runs": runs, "seconds": seconds, "dt": dt, "heap_mb": heap, "rss_mb": rss,
            "heap_growth_mb": heap[-1] - heap[min(1, runs - 1)], "rss_growth_mb": rss[-1] - rss[min(1, runs - 1)]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="simulated time [min]")
    ap.add_argument("--dt", type=float, default=1e-3, help="control period [s]")
    ap.add_argument("--seed", type=int, default=0, help="fault schedule seed")
    ap.add_argument("--observer", action="store_true", help="unaware controller + fault observer")
    ap.add_argument("--probe", action="store_true", help="the observer probes quiet joints (watching policy)")
    ap.add_argument("--noise", type=float, default=0.0, help="measurement noise on joint velocity [rad/s]")
    ap.add_argument("--realistic", action="store_true",
                    help="Plant.realistic with the realistic-detection controller (and observer, with --observer)")
    ap.add_argument("--healthy", action="store_true", help="no faults")
    ap.add_argument("--leak-runs", type=int, default=5, help="repetitions of the leak check (0: skip)")
    ap.add_argument("--leak-seconds", type=float, default=20.0, help="simulated time per leak-check run [s]")
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args()
    global PROBE, REALISTIC
    PROBE, REALISTIC = args.probe, args.realistic
    res: dict[str, Any] = {"soak": soak(args.minutes, args.dt, args.seed, args.observer, noise=args.noise,
                                        healthy=args.healthy)}
    if args.leak_runs > 0:
        res["leak"] = leak_check(args.leak_runs, args.leak_seconds, args.dt, args.seed, args.observer,
                                 noise=args.noise, healthy=args.healthy)
    s = res["soak"]
    print(f"soak: {s['minutes']:g} min at dt={s['dt']:g} s ({s['ticks']} ticks), observer={s['observer']}, "
          f"noise={s['noise']:g} rad/s, realistic={s['realistic']}, "
          f"seed {s['seed']}: faults {[(f['joint'], f['kind'], round(f['time_s'], 1)) for f in s['faults']]}")
    print(f"  wall {s['wall_time_s']:.1f} s ({s['us_per_tick']:.0f} us/tick); max error {s['max_error_m']:.3e} m, "
          f"rms {s['rms_error_m']:.3e} m; fallback ticks {s['fallback_ticks']}, failed {s['failed_ticks']}; "
          f"finite {s['finite']}; min joint-limit margin {s['min_joint_limit_margin_rad']:.3f} rad")
    for m in s["per_minute"]:
        print(f"  minute {m['minute']:3d}: max {m['max_error_m']:.3e} m  rms {m['rms_error_m']:.3e} m  "
              f"fallback {m['fallback_ticks']}")
    print(f"  growth: last/median {s['growth']['last_over_median']:.2f}, "
          f"log10 slope {s['growth']['log10_slope_per_minute']:+.4f} per minute")
    print("  joint drift per turn [mrad/turn] (turn 1 to last): "
          + ", ".join(f"{1e3 * d:+.1f}" for d in s["drift"]["drift_rad_per_turn"]))
    if s["detection"]:
        d = s["detection"]
        print(f"  observer: judged faulty at some tick {d['flagged']}; false alarms {d['n_false_alarms']} "
              f"{d['false_alarms']}; judged weakened at some tick {d['weakened']}, false weakened "
              f"{d['n_false_weakened']} {d['false_weakened']}; final {s['joint_status']}")
        for name, w in d["losses"].items():
            delay = w["first_verdict_delay_s"]
            err = w["estimate_error"]
            print(f"  loss of {name} to {w['factor']:.3f} at {w['onset_s']:.1f} s: first verdict {w['first_verdict']} "
                  f"after {'-' if delay is None else f'{1e3 * delay:.0f} ms'}, final {w['final_status']}, estimate "
                  f"{w['estimate_final']} (error {'-' if err is None else f'{err:.4f}'})")
    print(f"  RSS before {s['rss_before_mb']:.0f} MB, peak {s['rss_peak_mb']:.0f} MB, after {s['rss_after_mb']:.0f} MB;"
          f" trajectory arrays {s['trajectory_mb']:.0f} MB")
    if "leak" in res:
        lk = res["leak"]
        print(f"leak check: {lk['runs']} x {lk['seconds']:g} s: traced heap {[round(h, 2) for h in lk['heap_mb']]} MB "
              f"(growth {lk['heap_growth_mb']:+.3f} MB), RSS {[round(r) for r in lk['rss_mb']]} MB "
              f"(growth {lk['rss_growth_mb']:+.1f} MB)")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(res, f, indent=2)
            f.write("\n")


if __name__ == "__main__":
    main()
