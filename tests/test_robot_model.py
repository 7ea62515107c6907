"""Robots a user brings (issue 27): continuous joints as unbounded revolute joints, the end
effector's chain by default, joint order, frame names, velocity limits, the parser's reasons."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import ftik
from ftik.robot_model import revolute_model
from tests.arm_models import angle_configuration, chain, erd_urdf, joint, limit, urdf, write


def _frames_agree(original: pin.Model, converted: pin.Model, angles: np.ndarray) -> float:
    """Worst difference of every frame placement and of the last frame's Jacobian between the
    original model at ``(cos, sin)`` and the converted one at the angles."""
    q = angle_configuration(original, angles)
    d0, d1 = original.createData(), converted.createData()
    pin.framesForwardKinematics(original, d0, q)
    pin.framesForwardKinematics(converted, d1, angles)
    worst = max(float(np.abs(d0.oMf[f].homogeneous - d1.oMf[f].homogeneous).max()) for f in range(original.nframes))
    for f in (original.nframes - 1, original.nframes // 2):
        j0 = pin.computeFrameJacobian(original, d0, q, f, pin.LOCAL_WORLD_ALIGNED)
        j1 = pin.computeFrameJacobian(converted, d1, angles, f, pin.LOCAL_WORLD_ALIGNED)
        worst = max(worst, float(np.abs(j0 - j1).max()))
    return worst


@pytest.mark.parametrize("name", ["kinova", "bravo7_gripper", "tiago_no_hand"])
def test_continuous_joints_keep_their_kinematics(name: str) -> None:
    """Every frame and the Jacobians of the rebuilt model at angle a equal Pinocchio's own model
    at (cos a, sin a): random angles over several turns and the boundary +-pi."""
    original = pin.buildModelFromUrdf(erd_urdf(name))
    assert original.nq > original.nv  # the file has continuous joints
    converted = revolute_model(original)
    assert converted.nq == converted.nv == original.nv
    assert [f.name for f in converted.frames] == [f.name for f in original.frames]
    assert [f.parentJoint for f in converted.frames] == [f.parentJoint for f in original.frames]
    for a, b in zip(original.inertias, converted.inertias):
        np.testing.assert_array_equal(a.toDynamicParameters(), b.toDynamicParameters())
    np.testing.assert_array_equal(converted.velocityLimit, original.velocityLimit)
    continuous = [j for j in range(1, original.njoints) if original.joints[j].nq == 2]
    for j in continuous:
        iv = converted.joints[j].idx_v
        assert converted.lowerPositionLimit[iv] == -np.inf and converted.upperPositionLimit[iv] == np.inf
    rng = np.random.default_rng(0)
    cases = [rng.uniform(-4 * np.pi, 4 * np.pi, original.nv) for _ in range(60)]
    for edge in (np.pi, -np.pi, np.pi - 1e-9, np.pi + 1e-9):
        cases.append(np.full(original.nv, edge))
    for angles in cases:
        assert _frames_agree(original, converted, angles) < 1e-12


@pytest.mark.parametrize("axis", ["1 0 0", "0 1 0", "0 0 1", "0 0.6 0.8", "-1 1 0.5"])
def test_continuous_joints_of_any_axis(tmp_path, axis: str) -> None:
    """Aligned axes (RUBX/Y/Z) and an unaligned one (RevoluteUnboundedUnaligned), between
    revolute and prismatic joints: the robot's FK equals Pinocchio's parse of the same file."""
    text = chain([("revolute", "0 1 0"), ("continuous", axis), ("prismatic", "1 0 0"), ("continuous", axis)])
    path = write(tmp_path, text)
    robot = ftik.load_robot(path, ee_frame="tool")
    original = pin.buildModelFromUrdf(str(path))
    data = original.createData()
    assert robot.nq == 4 and robot.bounded.tolist() == [True, False, True, False]
    rng = np.random.default_rng(1)
    for _ in range(30):
        a = rng.uniform(-10.0, 10.0, 4)
        a[[0, 2]] = rng.uniform(-1.5, 1.5, 2)
        pin.framesForwardKinematics(original, data, angle_configuration(original, a))
        np.testing.assert_allclose(robot.position(a), data.oMf[original.getFrameId("tool")].translation, atol=1e-12)


def test_an_unbounded_joint_runs_far_from_zero() -> None:
    """Angle in, angle out: the Kinova starts 100 rad into its first (continuous) joint and tracks a
    circle with a lock as it does at the same angle mod 2 pi."""
    robot = ftik.load_robot(erd_urdf("kinova"), ee_frame="j2s6s200_end_effector")
    q0 = ftik.start_configuration(robot)
    far = q0.copy()
    far[0] += 16 * 2 * np.pi  # ~100 rad: the same pose
    np.testing.assert_allclose(robot.position(far), robot.position(q0), atol=1e-12)
    runs = []
    for start in (q0, far):
        path = ftik.Circle(robot.position(start), 0.05, 2.0)
        ctrl = ftik.QPController(robot, "exact", accel_limit=None)  # the paper's box
        traj = ftik.simulate(robot, path, [ftik.JointLock(2, 0.3)], ctrl, q0=start, duration=1.0)
        assert traj.summary()["max_position_error_m"] <= 1e-6
        runs.append(traj)
    np.testing.assert_allclose(runs[1].q[:, 0] - 32 * np.pi, runs[0].q[:, 0], atol=1e-9)
    lo, hi = ftik.velocity_bounds(far, robot.q_min, robot.q_max, robot.qd_max)  # infinite limits: the speed
    np.testing.assert_array_equal(lo[0], -robot.qd_max[0])
    np.testing.assert_array_equal(hi[0], robot.qd_max[0])


def test_robot_refuses_a_model_with_continuous_joints() -> None:
    model = pin.buildModelFromUrdf(erd_urdf("kinova"))
    with pytest.raises(ftik.InvalidInput, match=r"continuous joints \['j2s6s200_joint_1'.*revolute_model"):
        ftik.Robot("kinova", model, "j2s6s200_end_effector")
    robot = ftik.Robot("kinova", revolute_model(model), "j2s6s200_end_effector")
    assert robot.nq == 6


def test_default_is_the_end_effector_chain() -> None:
    """Baxter's right gripper: its 7 arm joints by default; joints='all' keeps the 19 (head, left
    arm, fingers) with the same 7 on the chain and the same kinematics there."""
    path = erd_urdf("baxter")
    arm = ftik.load_robot(path, ee_frame="right_gripper")
    right = ["right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2"]
    assert arm.joint_names == right and arm.ee_chain.all()
    with warnings.catch_warnings():
        warnings.simplefilter("error", ftik.ImplausibleLimitWarning)  # head_pan's 10 000 rad/s is off the chain
        full = ftik.load_robot(path, ee_frame="right_gripper", joints="all")
    assert full.nq == 19
    assert [full.joint_names[j] for j in np.flatnonzero(full.ee_chain)] == right
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = ftik.random_configurations(arm, 1, rng)[0]
        qf = full.middle()
        qf[full.ee_chain] = q
        np.testing.assert_allclose(full.position(qf), arm.position(q), atol=1e-12)
    panda = ftik.load_robot("panda")
    assert panda.nq == 7 and ftik.load_robot("panda", joints="all").nq == 9


def test_joints_must_be_in_the_model_order() -> None:
    urdf_path = ftik.robot.robots_dir() / "iiwa7.urdf"
    keep = ftik.load_robot(urdf_path, ee_frame="ee", joints=["joint1", "joint2", "joint4"])
    assert keep.joint_names == ["joint1", "joint2", "joint4"]
    for joints, match in ((["joint2", "joint1"], r"model's order.*\['joint1', 'joint2'\], not \['joint2', 'joint1'\]"),
                          (["joint1", "joint1"], "listed twice"), (["joint1", "wrist"], r"unknown joints \['wrist'\]"),
                          ([], "keeps no joint"), ("some", "'all'"), ([1, 2], "names")):  # fmt: skip
        with pytest.raises(ftik.InvalidInput, match=match):
            ftik.load_robot(urdf_path, ee_frame="ee", joints=joints)  # type: ignore[arg-type]


def test_a_name_shared_by_a_link_and_a_joint_is_the_link(tmp_path) -> None:
    """Sawyer's ``right_hand`` is a link and the fixed joint to it: the link's frame is taken; two
    frames of one name that are not one link and joints are refused, naming the candidates."""
    text = urdf([joint("j1", "base", "l1"), joint("j2", "l1", "l2", origin="0 0.1 0.3"),
                 joint("hand", "l2", "hand", "fixed", origin="0.05 0 0")], ["base", "l1", "l2", "hand"])  # fmt: skip
    path = write(tmp_path, text)
    robot = ftik.load_robot(path, ee_frame="hand")
    model = pin.buildModelFromUrdf(str(path))
    kinds = [f.type for f in model.frames if f.name == "hand"]
    assert kinds == [pin.FrameType.FIXED_JOINT, pin.FrameType.BODY]  # the joint's frame first
    assert robot.model.frames[robot.frame_id].type == pin.FrameType.BODY
    data = model.createData()
    q = np.array([0.3, -0.7])
    pin.framesForwardKinematics(model, data, q)
    body = next(i for i, f in enumerate(model.frames) if f.name == "hand" and f.type == pin.FrameType.BODY)
    np.testing.assert_allclose(robot.position(q), data.oMf[body].translation, atol=1e-15)
    model.addFrame(pin.Frame("tcp", 2, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("tcp", 1, 0, pin.SE3.Identity(), pin.FrameType.SENSOR))  # (Pinocchio merges one type)
    with pytest.raises(ftik.InvalidInput, match=r"2 frames named 'tcp' \(#\d+ OP_FRAME on joint j2, #\d+ SENSOR"):
        ftik.Robot("arm", model, "tcp")
    with pytest.raises(ftik.InvalidInput, match=r"no frame 'hnad'; did you mean \['hand'"):
        ftik.load_robot(path, ee_frame="hnad")


def test_velocity_limits_missing_zero_or_placeholders(tmp_path) -> None:
    zero = write(tmp_path, urdf([joint("j1", "base", "l1"), joint("j2", "l1", "l2", lim=limit(velocity=0))],
                                ["base", "l1", "l2"]), "zero.urdf")  # fmt: skip
    with pytest.raises(ftik.InvalidInput, match=r"velocity limits missing, zero or negative at j2 \(0\)"):
        ftik.load_robot(zero, ee_frame="l2")
    fixed = ftik.load_robot(zero, ee_frame="l2", velocity_limits={"j2": 2.5})
    np.testing.assert_array_equal(fixed.qd_max, [1.5, 2.5])
    np.testing.assert_array_equal(ftik.load_robot(zero, ee_frame="l2", velocity_limits=3.0).qd_max, [3.0, 3.0])
    np.testing.assert_array_equal(ftik.load_robot(zero, ee_frame="l2", velocity_limits=[1, 2]).qd_max, [1.0, 2.0])
    with pytest.raises(ftik.InvalidInput, match=r"unknown joints \['j9'\]"):
        ftik.load_robot(zero, ee_frame="l2", velocity_limits={"j9": 1.0})
    with pytest.raises(ftik.InvalidInput, match="finite and > 0"):
        ftik.load_robot(zero, ee_frame="l2", velocity_limits={"j2": -1.0})
    # a continuous joint without <limit>: Pinocchio reads an infinite velocity limit
    cont = write(tmp_path, urdf([joint("j1", "base", "l1"), joint("j2", "l1", "l2", "continuous", lim="")],
                                ["base", "l1", "l2"]), "cont.urdf")  # fmt: skip
    with pytest.raises(ftik.InvalidInput, match=r"missing, zero or negative at j2 \(inf\)"):
        ftik.load_robot(cont, ee_frame="l2")
    placeholder = write(tmp_path, urdf([joint("j1", "base", "l1", lim=limit(velocity=10000)), joint("j2", "l1", "l2")],
                                       ["base", "l1", "l2"]), "placeholder.urdf")  # fmt: skip
    with pytest.warns(ftik.ImplausibleLimitWarning, match=r"implausible velocity limits at j1 \(10000 rad/s\)"):
        ftik.load_robot(placeholder, ee_frame="l2")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ftik.ImplausibleLimitWarning)
        ftik.load_robot(placeholder, ee_frame="l2", velocity_limits={"j1": 3.0})


def test_q0_outside_the_limits_is_named(iiwa: ftik.Robot) -> None:
    q0 = np.zeros(7)
    q0[3] = 2.5  # joint4's limit is 120 deg = 2.094 rad
    path = ftik.Circle(iiwa.position(q0), 0.1, 10.0)
    with pytest.raises(ftik.InvalidInput, match=r"q0 is outside the joint limits of iiwa7: joint4 = 2.5 not in "
                                                 r"\[-2.0944, 2.0944\]"):  # fmt: skip
        ftik.simulate(iiwa, path, [], "exact", q0=q0, duration=0.01)


def test_parse_errors_carry_the_parser_reasons(tmp_path, capfd) -> None:
    """urdfdom prints why it refuses a file to the C stderr; the message carries it, and nothing is
    left on the terminal."""
    no_limit = write(tmp_path, urdf([joint("elbow", "base", "l1", lim="")], ["base", "l1"]))
    with pytest.raises(ftik.InvalidInput, match=r"Joint \[elbow\] is of type REVOLUTE but it does not specify limits"):
        ftik.load_robot(no_limit, ee_frame="l1")
    planar = write(tmp_path, urdf([joint("slider", "base", "l1", "planar")], ["base", "l1"]), "planar.urdf")
    with pytest.raises(ftik.InvalidInput, match=r"other than one degree of freedom: slider \(JointModelPlanar"):
        ftik.load_robot(planar, ee_frame="l1")
    assert capfd.readouterr().err == ""


def test_a_one_joint_robot_has_matrix_jacobians(tmp_path) -> None:
    """Pinocchio hands a 6 x 1 Jacobian back as a (6,) array: the robot's stay (3, 1) and (6, 1),
    equal to finite differences, and the compiled tick runs on it."""
    path = write(tmp_path, urdf([joint("j1", "base", "l1", origin="0.1 0 0.2")], ["base", "l1"]))
    robot = ftik.load_robot(path, ee_frame="l1")
    q = np.array([0.4])
    pos, jac = robot.kinematics(q)
    h = 1e-6
    fd = (robot.position(q + h) - robot.position(q - h)) / (2 * h)
    assert jac.shape == (3, 1) and robot.jacobian(q).shape == (3, 1) and robot.frame_jacobian(q).shape == (6, 1)
    np.testing.assert_allclose(jac[:, 0], fd, atol=1e-8)
    assert robot.pose_kinematics(q)[2].shape == (6, 1)
    assert robot.joint_jacobian_views()[0].shape == (6, 1)
    assert ftik.build_qp(robot, q, np.zeros(3)).jacobian.shape == (3, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)  # one joint cannot follow a circle
        traj = ftik.simulate(robot, ftik.Circle(robot.position(q), 0.01, 1.0), [], "exact", q0=q, duration=0.01)
    assert np.all(np.isfinite(traj.q))
    # and on the same compiled tick as a 7-joint arm (one specialisation: a (6, 1) data.J is typed
    # C-ordered where a (6, 7) one is F-ordered, so the tick takes it transposed)
    from ftik.solvers.tick.template import smooth_tick

    iiwa = ftik.load_robot("iiwa7")
    ftik.simulate(iiwa, ftik.Circle(iiwa.position(ftik.scenarios.THETA0), 0.01, 1.0), [], "exact",
                  q0=ftik.scenarios.THETA0, duration=0.003)  # fmt: skip
    assert len(smooth_tick.signatures) == 1, smooth_tick.signatures
