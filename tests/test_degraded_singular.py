"""The degraded mode's second-order look at a singular pose: the task Jacobian's derivative along a
joint velocity (from the joint axes) is Pinocchio's, on random trees and chains with prismatic
joints, and it tells a stretched arm's inward error (reachable by bending: leave the singular
pose) from an outward one (push through it: keep the damping)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ftik
from ftik.faults import known_faults
from ftik.layout import mat
from ftik.problem import Problem
from ftik.robot import Robot
from ftik.solvers.tick.degraded import (
    SINGULAR_SIGMA,
    free_spectrum,
    jacobian_rate,
    leaves_singularity,
    symmetric_eigen,
    undamp_leaving,
)
from ftik.solvers.tick.layouts import Out
from tests.arm_models import chain, write
from tests.test_branches import random_tree


def _tick(robot: Robot, q: np.ndarray, task: str = "position") -> tuple[ftik.QPController, np.ndarray, np.ndarray]:
    """A controller after one tick at ``q``: it, the tick's ``out`` array and its task Jacobian."""
    ctrl = ftik.QPController(robot, "exact", task=task, weights=(1.0, 0.3))
    ctrl.reset(ftik.Circle(robot.position(q), radius=0.01, duration=10.0), 1e-3, q)
    step = ctrl.step(q, 0.0, known_faults(None, robot.nq, ()))
    out = step._out
    return ctrl, out, mat(Out.PROBLEM.view(out), Problem.JACOBIAN).copy()


def _pinocchio_rate(robot: Robot, q: np.ndarray, y: np.ndarray, rows: int) -> np.ndarray:
    """``dJ/dt y`` of the end-effector frame (LOCAL_WORLD_ALIGNED) at joint velocity ``y``:
    Pinocchio's own time variation, an independent computation."""
    data = robot.model.createData()
    pin.computeJointJacobiansTimeVariation(robot.model, data, q, y)
    pin.updateFramePlacements(robot.model, data)
    dj = pin.getFrameJacobianTimeVariation(robot.model, data, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    return (dj @ y)[:rows]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("task", ["position", "pose"])
def test_jacobian_rate_is_pinocchios_on_random_trees(seed: int, task: str) -> None:
    """Random trees (joints off the end effector's chain, random axes): ``J'(y) y`` equals
    Pinocchio's frame Jacobian time variation applied to ``y``, the pose task's rows weighted."""
    model, ee = random_tree(seed)
    robot = Robot(f"tree{seed}", model, ee)
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, robot.nq)
        ctrl, out, jac = _tick(robot, q, task)
        y = rng.normal(size=robot.nq)
        y[~robot.ee_chain] = 0.0  # the tick's joints off the chain never move
        m = jac.shape[0]
        ref = _pinocchio_rate(robot, q, y, m)
        if task == "pose":
            ref = ref * ctrl.row_weights
        np.testing.assert_allclose(jacobian_rate(ctrl._ctrl, out, jac, y), ref,
                                   rtol=0, atol=1e-10 * (1.0 + np.abs(ref).max()))  # fmt: skip


def test_jacobian_rate_with_prismatic_joints(tmp_path) -> None:
    """A chain mixing revolute and prismatic joints (a prismatic axis turns with the joints before
    it and moves no column itself)."""
    kinds = [("revolute", "0 0 1"), ("prismatic", "1 0 0"), ("revolute", "0 1 0"), ("prismatic", "0 0.6 0.8"),
             ("revolute", "1 0 0"), ("revolute", "0 0 1")]  # fmt: skip
    robot = ftik.load_robot(write(tmp_path, chain(kinds)), ee_frame="tool")
    rng = np.random.default_rng(7)
    for task in ("position", "pose"):
        for _ in range(5):
            q = rng.uniform(-1.0, 1.0, robot.nq)
            ctrl, out, jac = _tick(robot, q, task)
            y = rng.normal(size=robot.nq)
            ref = _pinocchio_rate(robot, q, y, jac.shape[0])
            if task == "pose":
                ref = ref * ctrl.row_weights
            np.testing.assert_allclose(jacobian_rate(ctrl._ctrl, out, jac, y), ref, rtol=0,
                                       atol=1e-10 * (1.0 + np.abs(ref).max()))  # fmt: skip


@pytest.mark.parametrize("bend", [0.03, -0.03, 0.2])
def test_a_stretched_arm_leaves_its_singular_pose_inward_only(iiwa: ftik.Robot, bend: float) -> None:
    """The iiwa upright, its elbow (joint 4) bent by ``bend``: the smallest singular direction is
    (nearly) vertical; moving the hand down (towards the shoulder, by bending further) raises the
    singular value, up (stretching) lowers it, whichever way the elbow is bent."""
    q = np.zeros(iiwa.nq)
    q[3] = bend
    ctrl, out, jac = _tick(iiwa, q)
    lo, hi = np.full(iiwa.nq, -1.0), np.full(iiwa.nq, 1.0)
    lam, vecs = np.linalg.eigh(jac @ jac.T)
    w = vecs[:, 0]
    assert abs(w[2]) > 0.99  # vertical
    down = -1.0 if w[2] > 0 else 1.0  # the sign of e along w that points down
    assert leaves_singularity(ctrl._ctrl, out, jac, lo, hi, w, down)
    assert not leaves_singularity(ctrl._ctrl, out, jac, lo, hi, w, -down)
    # the same answer from the singular value itself, by finite differences along y = J^T w
    y = jac.T @ w
    for sign in (down, -down):
        h = 1e-6
        plus = np.linalg.svd(iiwa.jacobian(q + h * sign * y)[:3], compute_uv=False)[-1]
        minus = np.linalg.svd(iiwa.jacobian(q - h * sign * y)[:3], compute_uv=False)[-1]
        assert (plus > minus) == leaves_singularity(ctrl._ctrl, out, jac, lo, hi, w, sign)


def test_symmetric_eigen_is_numpys() -> None:
    """The degraded mode's small symmetric eigensolver (Jacobi rotations) against LAPACK's, on
    random Gram matrices of 3 and 6 rows, some nearly singular."""
    rng = np.random.default_rng(3)
    for m in (3, 6):
        for k in range(100):
            a = rng.normal(size=(m, m + 4)) * rng.uniform(1e-4, 1.0, size=(m, 1))
            g = a @ a.T
            if k % 3 == 0:  # one direction ~1e-6 of the others
                g[0] *= 1e-3
                g[:, 0] *= 1e-3
            lam, vecs = symmetric_eigen(g)
            scale = np.abs(g).max()
            np.testing.assert_allclose(lam, np.linalg.eigvalsh(g), rtol=0, atol=1e-13 * scale)
            np.testing.assert_allclose(vecs @ np.diag(lam) @ vecs.T, g, rtol=0, atol=1e-13 * scale)
            np.testing.assert_allclose(vecs.T @ vecs, np.eye(m), rtol=0, atol=1e-13)


@pytest.mark.parametrize("seed", range(3))
def test_undamping_scales_the_leaving_directions_only(iiwa: ftik.Robot, seed: int) -> None:
    """``undamp_leaving`` on random demands at nearly stretched iiwa poses: in the eigenbasis of
    ``J J^T`` (numpy's), each component below the singular threshold (``sigma_i < sigma_0``)
    whose direction raises its singular value (central differences of the singular values,
    independently of :func:`leaves_singularity`) is scaled by ``(sigma_i^2 + mu) / sigma_i^2``,
    every other one is left as it was (a direction along which the singular value is
    stationary may go either way)."""
    rng = np.random.default_rng(seed)
    q = rng.normal(scale=0.05, size=iiwa.nq)  # near the upright, stretched arm
    ctrl, out, jac = _tick(iiwa, q)
    lo, hi = np.full(iiwa.nq, -1.0), np.full(iiwa.nq, 1.0)
    lam, vecs = np.linalg.eigh(jac @ jac.T)
    assert lam[0] < SINGULAR_SIGMA**2

    def sigma(qq: np.ndarray, i: int) -> float:
        jj = iiwa.jacobian(qq)[:3]
        return float(np.sqrt(np.linalg.eigvalsh(jj @ jj.T))[i])

    seen = 0
    for mu in (1e-3, 1e-2):
        for _ in range(4):
            c = rng.normal(size=3)
            rhs = vecs @ c
            undamp_leaving(rhs, mu, free_spectrum(ctrl._ctrl, out, jac, lo, hi))
            got = vecs.T @ rhs
            for i in range(3):
                y = np.sign(c[i]) * (jac.T @ vecs[:, i])
                h = 1e-6
                rate = (sigma(q + h * y, i) - sigma(q - h * y, i)) / (2 * h)
                scaled = c[i] * (lam[i] + mu) / lam[i]
                if lam[i] >= SINGULAR_SIGMA**2 or rate < -1e-7:
                    assert got[i] == pytest.approx(c[i], rel=1e-9), (i, rate)
                elif rate > 1e-7:
                    assert got[i] == pytest.approx(scaled, rel=1e-9), (i, rate)
                    seen += 1
                else:
                    assert got[i] == pytest.approx(c[i], rel=1e-9) or got[i] == pytest.approx(scaled, rel=1e-9)
    assert seen  # the scaling itself was checked
