"""Kinematics of the shipped iiwa7 URDF against an independent DH implementation of Table I."""

from __future__ import annotations

import numpy as np
import pytest

import ftik
from tests.conftest import THETA0

# Table I of Li et al. 2020: a [m], alpha [rad], d [m]
DH = [
    (0, -np.pi / 2, 0.340),
    (0, np.pi / 2, 0),
    (0, np.pi / 2, 0.400),
    (0, -np.pi / 2, 0),
    (0, -np.pi / 2, 0.400),
    (0, np.pi / 2, 0),
    (0, 0, 0.126),
]


def dh_fk(theta: np.ndarray) -> np.ndarray:
    """T = T1 ... T7 with T_i = RotZ(theta_i) TransZ(d_i) TransX(a_i) RotX(alpha_i), (17)."""
    t = np.eye(4)
    for (a, al, d), th in zip(DH, theta):
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        t = t @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return t


def random_q(robot: ftik.Robot, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(robot.q_min, robot.q_max)


def test_fk_matches_dh_table(iiwa: ftik.Robot) -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = random_q(iiwa, rng)
        np.testing.assert_allclose(iiwa.frame(q), dh_fk(q), atol=1e-12, rtol=0)
        np.testing.assert_allclose(iiwa.position(q), dh_fk(q)[:3, 3], atol=1e-12, rtol=0)


def test_theta0_position_from_spec(iiwa: ftik.Robot) -> None:
    np.testing.assert_allclose(iiwa.position(THETA0), [0.5731, 0.3829, 0.3154], atol=1e-4)


def test_jacobian_matches_finite_differences(iiwa: ftik.Robot) -> None:
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(50):
        q = random_q(iiwa, rng)
        fd = np.column_stack([(iiwa.position(q + h * e) - iiwa.position(q - h * e)) / (2 * h) for e in np.eye(7)])
        np.testing.assert_allclose(iiwa.jacobian(q), fd, atol=1e-7, rtol=0)
        pos, jac = iiwa.kinematics(q)
        np.testing.assert_array_equal(pos, iiwa.position(q))
        np.testing.assert_array_equal(jac, iiwa.jacobian(q))


def test_joint7_position_column_is_zero(iiwa: ftik.Robot) -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        assert np.max(np.abs(iiwa.jacobian(random_q(iiwa, rng))[:, 6])) < 1e-15


def test_limits_are_the_data_sheet_values(iiwa: ftik.Robot) -> None:
    np.testing.assert_allclose(np.degrees(iiwa.q_max), [170, 120, 170, 120, 170, 120, 175])
    np.testing.assert_allclose(-iiwa.q_min, iiwa.q_max)
    np.testing.assert_allclose(np.degrees(iiwa.qd_max), [98, 98, 100, 130, 140, 180, 180])
    assert iiwa.joint_names == [f"joint{i}" for i in range(1, 8)]


def test_frame_jacobian_top_rows_are_position_jacobian(iiwa: ftik.Robot) -> None:
    np.testing.assert_allclose(iiwa.frame_jacobian(THETA0)[:3], iiwa.jacobian(THETA0), atol=1e-15)


@pytest.mark.parametrize("name", ["panda", "xarm7"])
def test_example_robot_data_arms(name: str) -> None:
    import example_robot_data as erd
    import pinocchio as pin

    robot = ftik.load_robot(name)
    assert robot.nq == 7
    full = erd.load(name).model
    data = full.createData()
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = random_q(robot, rng)
        qfull = pin.neutral(full)
        for j, jn in enumerate(robot.joint_names):
            qfull[full.joints[full.getJointId(jn)].idx_q] = q[j]
        pin.framesForwardKinematics(full, data, qfull)
        np.testing.assert_allclose(robot.position(q), data.oMf[full.getFrameId(robot.ee_frame)].translation, atol=1e-12)


def test_urdf_path_needs_ee_frame_and_loads(tmp_path) -> None:
    path = ftik.robot.robots_dir() / "iiwa7.urdf"
    with pytest.raises(ftik.InvalidInput, match="ee_frame"):
        ftik.load_robot(path)
    robot = ftik.load_robot(path, ee_frame="ee")
    np.testing.assert_allclose(robot.position(THETA0), ftik.load_robot().position(THETA0), atol=1e-15)
    with pytest.raises(ftik.InvalidInput, match="no frame 'tool'"):
        ftik.load_robot(path, ee_frame="tool")
    with pytest.raises(ftik.UnknownRobot, match="does not exist"):
        ftik.load_robot(tmp_path / "missing.urdf", ee_frame="ee")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><oops></robot>")
    with pytest.raises(ftik.InvalidInput, match="could not parse"):
        ftik.load_robot(bad, ee_frame="ee")


def test_unknown_robot_and_joint(iiwa: ftik.Robot) -> None:
    with pytest.raises(ftik.UnknownRobot, match="unknown robot 'iiwa14'"):
        ftik.load_robot("iiwa14")
    with pytest.raises(ftik.InvalidInput, match="unknown joint 'joint8'"):
        iiwa.joint_index("joint8")
    with pytest.raises(ftik.InvalidInput, match="out of range"):
        iiwa.joint_index(7)
    assert iiwa.joint_index("joint3") == iiwa.joint_index(2) == 2


@pytest.mark.parametrize(
    ("q", "match"),
    [
        (np.zeros(6), r"shape \(7,\)"),
        (np.full(7, np.nan), "non-finite"),
        (np.zeros((7, 1)), "shape"),
        ("abc", "numeric"),
    ],
)
def test_bad_configuration(iiwa: ftik.Robot, q: object, match: str) -> None:
    for method in (iiwa.position, iiwa.jacobian, iiwa.frame, iiwa.kinematics):
        with pytest.raises(ftik.InvalidInput, match=match):
            method(q)  # type: ignore[arg-type]
