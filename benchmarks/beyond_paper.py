"""Beyond the paper (docs/design.md, beyond the paper): the figures of docs/results/beyond.md.

1. **Repeatable motion.** The paper circle with its locks (joint 3 at 5 s, 5 at 10 s, 7 at 0 s)
   repeated ``--turns`` times (default 120 = 1 h at 1 kHz), minimum-norm objective against the
   repetitive-motion objective ``|u + c (q - q_rest)|^2`` (``--rest-gain``, default 0.5 /s):
   joint drift per turn ``max_j |q_j(kT) - q_j((k-1)T)|`` [rad], tracking error [m], wall time.
   Figure: drift per turn, log scale (``repeatable.png``).
2. **Smooth degraded mode.** The paper circle with joint 4 locked at 5 s (unreachable from
   ~12.9 s on), with the paper's least-squares fallback (``degraded="least-squares"``), the
   smooth degraded mode (the default) and the smooth mode with acceleration limits on every tick
   (``--accel`` [rad/s^2], default 10): max commanded acceleration per joint, sign changes of the
   acceleration per second, max error, fallback ticks. Figure: the joint-velocity commands of
   each (``degraded.png``).

Run: ``python benchmarks/beyond_paper.py [--turns 120] [--dt 1e-3] [--solver pdnn] [--parts repeatable,degraded]
[--out DIR]`` (the 1 h soak of part 1 takes ~8 min of wall time).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ftik  # noqa: E402
from ftik.scenarios import THETA0  # noqa: E402

PERIOD_S = 30.0
PAPER_LOCKS = [ftik.JointLock(2, 5.0), ftik.JointLock(4, 10.0), ftik.JointLock(6, 0.0)]


def drift_per_turn(traj: ftik.Trajectory, dt: float) -> np.ndarray:
    per = int(round(PERIOD_S / dt))
    return np.abs(np.diff(traj.q[::per], axis=0)).max(axis=1)


def repeatable(robot: ftik.Robot, turns: int, dt: float, solver: str, gain: float) -> dict:
    path = ftik.Circle(robot.position(THETA0), 0.2, PERIOD_S * turns, turns=turns)
    out = {}
    for label, ctrl in (("min-norm", ftik.QPController(robot, solver)),
                        (f"rest c={gain:g}/s", ftik.QPController(robot, solver, rest_gain=gain))):
        t0 = time.perf_counter()
        traj = ftik.simulate(robot, path, PAPER_LOCKS, ctrl, dt=dt, q0=THETA0)
        drift = drift_per_turn(traj, dt)
        out[label] = {
            "drift_per_turn_rad": drift.tolist(),
            "max_drift_after_first_turn_rad": float(drift[1:].max()) if drift.size > 1 else None,
            "max_error_m": float(traj.position_error.max()),
            "fallback_ticks": int(traj.fallback.sum()),
            "joint_range_rad": np.ptp(traj.q, axis=0).tolist(),
            "wall_s": time.perf_counter() - t0,
        }
        print(f"{label:>14}: drift/turn after the first {out[label]['max_drift_after_first_turn_rad']:.2e} rad, "
              f"max error {out[label]['max_error_m']:.2e} m, {out[label]['wall_s']:.1f} s")
    return out


def degraded(robot: ftik.Robot, dt: float, solver: str, accel: float) -> tuple[dict, dict]:
    path = ftik.Circle(robot.position(THETA0), 0.2, PERIOD_S)
    out, trajs = {}, {}
    for label, ctrl in (("least-squares fallback", ftik.QPController(robot, solver, degraded="least-squares")),
                        ("smooth (default)", ftik.QPController(robot, solver)),
                        (f"smooth, |du/dt| <= {accel:g}", ftik.QPController(robot, solver, accel_limit=accel))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
            traj = ftik.simulate(robot, path, [ftik.JointLock(3, 5.0)], ctrl, dt=dt, q0=THETA0)
        acc = np.diff(traj.qd_cmd, axis=0) / dt
        sgn = np.sign(np.where(np.abs(acc) > 1e-9, acc, 0.0))
        flips = (sgn[1:] * sgn[:-1] < 0).sum(axis=0) / PERIOD_S
        clamped = traj.columns.get("accel_clamped")
        ok = np.ones(acc.shape[0], dtype=bool) if clamped is None else clamped[1:] == 0
        trajs[label] = traj
        out[label] = {
            "max_error_m": float(traj.position_error.max()),
            "fallback_ticks": int(traj.fallback.sum()),
            "max_abs_accel_rad_s2": np.abs(acc[ok]).max(axis=0).round(3).tolist(),
            "accel_sign_changes_per_s": flips.round(2).tolist(),
            "clamped_ticks": int((~ok).sum()),
        }
        print(f"{label:>22}: max error {out[label]['max_error_m']:.4f} m, max |acc| "
              f"{max(out[label]['max_abs_accel_rad_s2']):.2f} rad/s2, sign changes/s "
              f"{max(out[label]['accel_sign_changes_per_s']):.2f}, clamped ticks {out[label]['clamped_ticks']}")
    return out, trajs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--turns", type=int, default=120)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--solver", default="pdnn")
    ap.add_argument("--rest-gain", type=float, default=0.5)
    ap.add_argument("--accel", type=float, default=10.0)
    ap.add_argument("--parts", default="repeatable,degraded", help="comma-separated: repeatable, degraded")
    ap.add_argument("--out", default="ftik-out/beyond-paper")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robot = ftik.load_robot("iiwa7")
    print(f"command: python benchmarks/beyond_paper.py --turns {args.turns} --dt {args.dt:g} --solver {args.solver} "
          f"--rest-gain {args.rest_gain:g} --accel {args.accel:g}")
    parts = set(args.parts.split(","))
    rep = repeatable(robot, args.turns, args.dt, args.solver, args.rest_gain) if "repeatable" in parts else {}
    deg, trajs = degraded(robot, args.dt, args.solver, args.accel) if "degraded" in parts else ({}, {})
    done = {"repeatable": rep, "degraded": deg}
    (out / f"beyond_paper_{'_'.join(sorted(parts))}.json").write_text(json.dumps(done, indent=2))

    if rep:
        plot_repeatable(rep, out)
    if trajs:
        plot_degraded(trajs, out)
    print(f"wrote {out}: JSON and figures")


def plot_repeatable(rep: dict, out: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for label, r in rep.items():
        d = np.maximum(np.asarray(r["drift_per_turn_rad"]), 1e-17)
        ax.semilogy(np.arange(1, d.size + 1), d, ".-", label=label)
    ax.set(xlabel="turn", ylabel="max joint drift per turn [rad]", title="paper circle with its locks, repeated")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "repeatable.png", dpi=120)


def plot_degraded(trajs: dict, out: Path) -> None:
    fig, axes = plt.subplots(len(trajs), 1, figsize=(8, 2.6 * len(trajs) + 0.6), sharex=True)
    for ax, (label, traj) in zip(axes, trajs.items()):
        ax.plot(traj.t, traj.qd_cmd, lw=0.7)
        ax.axvline(5.0, color="k", ls=":", lw=0.8)
        ax.set(ylabel="command [rad/s]", title=f"joint 4 locked at 5 s: {label}")
    axes[-1].set_xlabel("t [s]")
    axes[0].legend([f"joint {i}" for i in range(1, 8)], ncol=7, fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(out / "degraded.png", dpi=120)


if __name__ == "__main__":
    main()
