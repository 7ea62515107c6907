"""The committed figures of the README and the docs, regenerated from the library.

    python docs/figures.py            # all of them, into docs/_static/ (~1 min after compilation)
    python docs/figures.py circle     # one: circle, observer or degraded

- ``paper-circle.png`` (README, landing page): the paper's circle with its locks (joint 7 at
  0 s, joint 3 at 5 s, joint 5 at 10 s), ``pdnn`` at 1 kHz: the end-effector path seen from
  above with the arm's projection, the joint angles (the paper's Fig. 1), the tracking error.
- ``tutorial-observer.png`` (tutorial, step 3): joint 3 locks at 5 s unknown to the controller;
  the tracking error without and with the fault observer, and the observer's estimate of
  joint 3's effectiveness.
- ``degraded-mode.png`` (results, beyond the paper): joint 4 locked at 5 s makes the circle
  unreachable from ~12.9 s; the joint-velocity commands with the paper's least-squares fallback
  and with the smooth degraded mode.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ftik  # noqa: E402
from ftik.scenarios import THETA0  # noqa: E402

OUT = Path(__file__).resolve().parent / "_static"
DPI = 110


def _faults(ax: plt.Axes, traj: ftik.Trajectory) -> None:
    for fault in traj.meta["faults"]:
        ax.axvline(fault["time_s"], color="0.55", ls="--", lw=0.8)


def circle() -> Path:
    robot = ftik.load_robot("iiwa7")
    traj = ftik.run_scenario("paper-circle", "pdnn")
    fig = plt.figure(figsize=(11, 3.9), constrained_layout=True)
    top, joints, err = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.0, 1.25, 1.0]})
    for k in np.linspace(0, traj.t.size - 1, 7).astype(int):
        pts = robot.link_positions(traj.q[k])
        top.plot(pts[:, 0], pts[:, 1], "-o", color="tab:blue", alpha=0.3, ms=2, lw=1)
    top.plot(traj.xd[:, 0], traj.xd[:, 1], "k--", lw=1, label="desired")
    top.plot(traj.x[:, 0], traj.x[:, 1], color="tab:red", lw=1.2, label="actual")
    top.set(xlabel="x [m]", ylabel="y [m]", title="path, top view (arm in blue)")
    top.set_aspect("equal", adjustable="datalim")
    top.legend(fontsize=8, loc="lower left")
    for i in range(robot.nq):
        joints.plot(traj.t, traj.q[:, i], lw=1.1, label=f"{i + 1}")
    _faults(joints, traj)
    for fault in traj.meta["faults"]:
        joints.annotate(f"{fault['joint']} locks", (fault["time_s"], 0.02), xycoords=("data", "axes fraction"),
                        rotation=90, va="bottom", ha="right", fontsize=7, color="0.35")
    low, high = joints.get_ylim()
    joints.set(xlabel="t [s]", ylabel="joint angle [rad]", title="joint angles (locked joints stay flat)",
               ylim=(low, high + 0.22 * (high - low)))
    joints.legend(title="joint", ncol=7, fontsize=7, title_fontsize=7, loc="upper center", columnspacing=1.0)
    e = traj.position_error
    err.semilogy(traj.t, np.maximum(e, 1e-12), color="tab:red", lw=0.8)
    _faults(err, traj)
    err.axhline(2e-4, color="k", lw=0.8, ls=":")
    err.annotate("the paper: < 2e-4 m", (0.5, 2e-4), xycoords=("axes fraction", "data"), va="bottom",
                 ha="center", fontsize=8)
    err.set(xlabel="t [s]", ylabel="|r - r_d| [m]", title=f"tracking error (max {e.max():.1e} m)",
            ylim=(1e-12, 1e-2))
    fig.suptitle("paper-circle: iiwa 7, PDNN at 1 kHz, joints 7, 3, 5 lock at 0, 5, 10 s", fontsize=10)
    return _save(fig, "paper-circle.png")


def observer() -> Path:
    robot, q0 = ftik.load_robot("iiwa7"), THETA0
    path = ftik.Circle(robot.position(q0), radius=0.2, duration=30.0)
    lock = [ftik.JointLock("joint3", 5.0)]
    runs = {}
    for label, obs in (("no observer", None), ("FaultObserver()", ftik.FaultObserver())):
        runs[label] = ftik.simulate(robot, path, lock, ftik.QPController(robot, "exact"), dt=1e-3, q0=q0,
                                    duration=8.0, aware=False, observer=obs)
    fig, (err, sig) = plt.subplots(1, 2, figsize=(10, 3.4), constrained_layout=True)
    for label, traj in runs.items():
        err.semilogy(traj.t, np.maximum(traj.position_error, 1e-12), lw=1, label=label)
    err.axvline(5.0, color="0.55", ls="--", lw=0.8)
    err.set(xlabel="t [s]", ylabel="|r - r_d| [m]", title="tracking error, joint 3 locks at 5 s (not told)",
            ylim=(1e-10, 1e-3))
    err.legend(fontsize=8, loc="upper left")
    traj = runs["FaultObserver()"]
    near = (traj.t > 4.95) & (traj.t < 5.06)
    sig.plot(1e3 * (traj.t[near] - 5.0), traj.columns["sigma3"][near], color="tab:green",
             label="windowed (20 ticks)")
    sig.plot(1e3 * (traj.t[near] - 5.0), traj.columns["sigma_refined3"][near], "k--", lw=1,
             label="refined (since the last change)")
    sig.legend(fontsize=8, loc="lower left")
    sig.axhline(0.7, color="0.5", ls=":", lw=0.8)
    found = traj.meta["detection_time_s"]["joint3"]
    sig.axvline(1e3 * (found - 5.0), color="tab:red", lw=0.8)
    sig.annotate(f" faulty at +{1e3 * (found - 5.0):.0f} ms", (1e3 * (found - 5.0), 0.9), color="tab:red",
                 fontsize=8)
    sig.set(xlabel="time after the lock [ms]", ylabel="estimated effectiveness σ",
            title="joint 3's estimates (threshold 0.7 dotted)", ylim=(-0.1, 1.2))
    return _save(fig, "tutorial-observer.png")


def degraded() -> Path:
    robot, q0 = ftik.load_robot("iiwa7"), THETA0
    path = ftik.Circle(robot.position(q0), radius=0.2, duration=30.0)
    modes = (("the paper's least-squares fallback", "least-squares"), ("smooth degraded mode (default)", "smooth"))
    fig, axes = plt.subplots(2, 1, figsize=(9, 4.8), sharex=True, sharey=True, constrained_layout=True)
    for ax, (label, mode) in zip(axes, modes):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
            traj = ftik.simulate(robot, path, [ftik.JointLock("joint4", 5.0)],
                                 ftik.QPController(robot, "pdnn", degraded=mode), dt=1e-3, q0=q0)
        ax.plot(traj.t, traj.qd_cmd, lw=0.6)
        unreachable = traj.t[traj.fallback]
        if unreachable.size:
            ax.axvspan(unreachable[0], unreachable[-1], color="tab:orange", alpha=0.08)
        ax.axvline(5.0, color="0.55", ls="--", lw=0.8)
        ax.set(ylabel="command [rad/s]",
               title=f"{label}: max error {traj.position_error.max():.3f} m (circle unreachable: shaded)")
    axes[-1].set_xlabel("t [s]")
    axes[0].legend([f"joint {i}" for i in range(1, 8)], ncol=7, fontsize=7, loc="lower left")
    fig.suptitle("joint 4 locked at 5 s on the paper's circle, pdnn at 1 kHz", fontsize=10)
    return _save(fig, "degraded-mode.png")


def _save(fig: plt.Figure, name: str) -> Path:
    OUT.mkdir(exist_ok=True)
    target = OUT / name
    fig.savefig(target, dpi=DPI)
    plt.close(fig)
    print(f"wrote {target.relative_to(Path.cwd()) if target.is_relative_to(Path.cwd()) else target}")
    return target


FIGURES = {"circle": circle, "observer": observer, "degraded": degraded}


def main(argv: list[str]) -> int:
    names = argv or list(FIGURES)
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        print(f"unknown figure(s) {unknown}; choose from {list(FIGURES)}", file=sys.stderr)
        return 2
    for name in names:
        FIGURES[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
