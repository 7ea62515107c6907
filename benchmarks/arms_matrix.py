"""Arms ftik does not ship, as their URDFs come (issue 27): example-robot-data's files loaded with
``joints="all"`` (fingers, a head, a second arm, wheels left in), a chain joint locked, a small
circle, on ``pdnn`` and ``exact``.

Each arm starts at :func:`ftik.start_configuration` (seed 0) and tracks ``Circle(r(0), radius,
8 s)`` for :data:`DURATION_S` at 1 kHz, the middle joint of its end effector's chain locked at
:data:`LOCK_S`. Checked independently of ftik's kinematics: the end effector's position at every
tick from Pinocchio's own parse of the file (a fresh ``pin.Data``, continuous joints as ``(cos,
sin)``) against the path; the QP's Jacobian against ``pin.computeFrameJacobian`` on that model at
random configurations; the joints off the chain never commanded.

Columns: arm, joints of the model, joints on the end effector's chain, the locked joint, the
largest position error [m] per backend (independent FK), the fallback ticks per backend, the
largest |command| of an off-chain joint [rad/s], the largest Jacobian difference [m/rad].

Run: ``python benchmarks/arms_matrix.py [--duration 2] [--markdown]``
(``tests/test_arms_matrix.py`` runs the same arms and asserts the figures).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

import ftik

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from arm_models import angle_configuration  # noqa: E402 - the tests' reference, independent of ftik's conversion

Array = NDArray[np.float64]

#: Simulated time per arm and backend [s], and the lock's onset [s].
DURATION_S = 2.0
LOCK_S = 0.5
#: Control period [s].
DT = 1e-3
#: Time of one turn of the circle [s] (0.08 m/s on 0.1 m: within the slowest arms' velocity limits,
#: the Bravo's 0.5 rad/s and Tiago's 0.07 m/s torso).
TURN_S = 8.0
#: The backends of the matrix.
BACKENDS = ("pdnn", "exact")


@dataclass(frozen=True)
class Arm:
    """One arm of the matrix: example-robot-data's robot, its end-effector frame, what its URDF
    lacks, the circle's radius [m] and why it is in the matrix."""

    name: str
    ee_frame: str
    why: str
    radius: float = 0.1
    velocity_limits: dict[str, float] = field(default_factory=dict)


#: The arms: each brings something a paper's iiwa does not.
ARMS = (
    Arm("ur5", "tool0", "6 joints, +-2 turns of range"),
    Arm("kinova", "j2s6s200_end_effector", "3 continuous joints"),
    Arm("baxter", "right_gripper", "two arms, a head at 10 000 rad/s, fingers: 12 joints off the chain"),
    Arm("panda", "panda_hand_tcp", "two prismatic fingers off the chain"),
    Arm("talos_arm", "gripper_left_base_link", "a gripper joint off the chain"),
    Arm("z1", "gripperStator", "a link and a joint both named gripperStator, a gripper off the chain"),
    Arm("tiago_no_hand", "arm_tool_link", "a prismatic torso, a head and continuous wheels"),
    # the URDF has no velocity limit on its continuous joints: the data sheet's 0.5 rad/s of the others
    Arm("bravo7_gripper", "grasping_poing", "continuous joints without velocity limits, an unaligned finger",
        velocity_limits={"joint1": 0.5, "joint4": 0.5, "joint6": 0.5}),  # fmt: skip
    Arm("so101", "gripper_frame_link", "a 5-joint desktop arm (0.05 m circle)", radius=0.05),
)


def urdf_path(name: str) -> str:
    """The URDF file of example-robot-data's robot ``name``."""
    return str(ftik.robot.example_robot_data_urdf(name))


def load(arm: Arm) -> ftik.Robot:
    """The arm with every joint of its URDF (``joints="all"``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ftik.ImplausibleLimitWarning)  # none on a chain here; off it, harmless
        return ftik.load_robot(urdf_path(arm.name), ee_frame=arm.ee_frame, joints="all",
                               velocity_limits=arm.velocity_limits or None)  # fmt: skip


@dataclass
class ArmRun:
    """One arm on one backend: the robot, its start, the path, the lock and the closed loop."""

    robot: ftik.Robot
    q0: Array
    path: ftik.Circle
    lock: int
    traj: ftik.Trajectory
    wall_s: float


def lock_joint(robot: ftik.Robot) -> int:
    """The joint locked: the middle one of the end effector's chain (0-based index)."""
    chain = np.flatnonzero(robot.ee_chain)
    return int(chain[len(chain) // 2])


def run_arm(arm: Arm, backend: str, duration: float = DURATION_S, robot: ftik.Robot | None = None) -> ArmRun:
    """The closed loop of ``arm`` on ``backend``."""
    robot = robot or load(arm)
    q0 = ftik.start_configuration(robot)
    path = ftik.Circle(robot.position(q0), arm.radius, TURN_S)
    lock = lock_joint(robot)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)  # counted in the table
        # the paper's box (accel_limit=None): the lock is absorbed at once, so the error is the
        # Jacobian's and the QP's, not the arm's acceleration limits taking up the locked joint's share
        ctrl = ftik.QPController(robot, backend, accel_limit=None)
        traj = ftik.simulate(robot, path, [ftik.JointLock(lock, LOCK_S)], ctrl, dt=DT, q0=q0, duration=duration)
    return ArmRun(robot, q0, path, lock, traj, time.perf_counter() - t0)


def reference_model(arm: Arm) -> pin.Model:
    """Pinocchio's own parse of the arm's file (continuous joints as ``(cos, sin)``)."""
    return pin.buildModelFromUrdf(urdf_path(arm.name))


def independent_error(model: pin.Model, frame: int, run: ArmRun) -> Array:
    """|FK(q_k) - r_d(t_k)| at every tick [m], FK on the reference model and a fresh ``pin.Data``
    (``r_d(t_k)``: the run's ``xd``, the path sampled at the tick times)."""
    data = model.createData()
    out = np.empty(len(run.traj.t))
    for k, q in enumerate(run.traj.q):
        pin.forwardKinematics(model, data, angle_configuration(model, q))
        out[k] = np.linalg.norm(pin.updateFramePlacement(model, data, frame).translation - run.traj.xd[k])
    return out


def jacobian_difference(model: pin.Model, robot: ftik.Robot, backend: str, samples: int = 10, seed: int = 0) -> float:
    """Largest |J_qp - J_pinocchio| [m/rad] at random configurations: the QP's Jacobian from a
    controller step against ``pin.computeFrameJacobian`` on the reference model."""
    rng = np.random.default_rng(seed)
    data = model.createData()
    ctrl = ftik.QPController(robot, backend)
    q0 = ftik.start_configuration(robot)
    ctrl.reset(ftik.Circle(robot.position(q0), 0.01, 10.0), DT, q0)
    known = ftik.known_faults(None, robot.nq, ())
    worst = 0.0
    for k, q in enumerate(ftik.random_configurations(robot, samples, rng)):
        step = ctrl.step(q, k * DT, known)
        assert step.qp is not None
        ref = pin.computeFrameJacobian(model, data, angle_configuration(model, q), robot.frame_id,
                                       pin.LOCAL_WORLD_ALIGNED)
        worst = max(worst, float(np.abs(step.qp.jacobian - ref[:3]).max()))
    return worst


def matrix(duration: float = DURATION_S, arms: tuple[Arm, ...] = ARMS) -> list[dict[str, Any]]:
    """One row per arm (module doc)."""
    rows = []
    for arm in arms:
        robot = load(arm)
        model = reference_model(arm)
        off = ~robot.ee_chain
        row: dict[str, Any] = {"arm": arm.name, "joints": robot.nq, "chain": int(robot.ee_chain.sum()),
                               "radius_m": arm.radius, "why": arm.why}  # fmt: skip
        for backend in BACKENDS:
            run = run_arm(arm, backend, duration, robot)
            row["lock"] = robot.joint_names[run.lock]
            row[f"{backend}_error_m"] = float(independent_error(model, robot.frame_id, run).max())
            row[f"{backend}_fallback"] = int(run.traj.fallback.sum())
            row[f"{backend}_off_chain_cmd"] = float(np.abs(run.traj.qd_cmd[:, off]).max(initial=0.0))
            row[f"{backend}_wall_s"] = run.wall_s
            row[f"{backend}_jacobian"] = jacobian_difference(model, robot, backend)
        rows.append(row)
    return rows


def table(rows: list[dict[str, Any]], markdown: bool = False) -> str:
    """The matrix as text (or a Markdown table)."""
    head = ["arm", "joints", "chain", "locked", "pdnn max error [m]", "exact max error [m]", "fallback ticks",
            "off-chain max |cmd| [rad/s]", "max |J - J_pin| [m/rad]"]  # fmt: skip
    body = [[r["arm"], str(r["joints"]), str(r["chain"]), r["lock"], f"{r['pdnn_error_m']:.1e}",
             f"{r['exact_error_m']:.1e}", f"{r['pdnn_fallback']} / {r['exact_fallback']}",
             f"{max(r['pdnn_off_chain_cmd'], r['exact_off_chain_cmd']):g}",
             f"{max(r['pdnn_jacobian'], r['exact_jacobian']):.1e}"] for r in rows]  # fmt: skip
    if markdown:
        cells = [h.replace("|", "\\|") for h in head]  # a bar inside a cell is escaped
        lines = ["| " + " | ".join(cells) + " |", "|" + "|".join("---" for _ in head) + "|"]
        return "\n".join(lines + ["| " + " | ".join(b) + " |" for b in body])
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:{w}s}}" for w in widths)
    return "\n".join([fmt.format(*head)] + [fmt.format(*b) for b in body])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=DURATION_S, help="simulated time per arm and backend [s]")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = matrix(args.duration)
    print(table(rows, args.markdown))
    print(f"{args.duration:g} s per arm and backend at dt = {DT:g} s, lock at {LOCK_S:g} s, circle turn {TURN_S:g} s; "
          f"wall {time.perf_counter() - t0:.1f} s")  # fmt: skip
    for r in rows:
        print(f"  {r['arm']}: {r['why']}")


if __name__ == "__main__":
    main()
