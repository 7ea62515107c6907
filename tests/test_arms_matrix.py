"""Arms the repository does not ship, as their URDFs come (``benchmarks/arms_matrix.py``: the arms
and why each is there): every joint left in (``joints="all"``), a chain joint locked at 0.5 s, a
circle of 0.1 m (0.05 m on the desktop arm), ``pdnn`` and ``exact``. Each checked independently of
ftik's kinematics, on Pinocchio's own parse of the file (continuous joints as ``(cos, sin)``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ftik
from tests.arm_models import angle_configuration
from tests.conftest import benchmark_module

pytest.importorskip("example_robot_data")
matrix = benchmark_module("arms_matrix")
ARMS = {arm.name: arm for arm in matrix.ARMS}


Loaded = dict[str, tuple[ftik.Robot, pin.Model]]


@pytest.fixture(scope="module")
def arms() -> Loaded:
    return {name: (matrix.load(arm), matrix.reference_model(arm)) for name, arm in ARMS.items()}


@pytest.mark.parametrize("backend", matrix.BACKENDS)
@pytest.mark.parametrize("name", sorted(ARMS))
def test_arm_tracks_a_circle_with_a_lock(arms: Loaded, name: str, backend: str) -> None:
    robot, model = arms[name]
    assert robot.nq == model.nv  # every joint of the file kept, continuous ones as one angle
    run = matrix.run_arm(ARMS[name], backend, robot=robot)
    traj = run.traj
    for k in (0, len(traj.t) // 2, len(traj.t) - 1):  # xd is the path (what the FK is compared with)
        np.testing.assert_allclose(traj.xd[k], run.path.position(float(traj.t[k])), rtol=0, atol=1e-15)
    error = matrix.independent_error(model, robot.frame_id, run)
    assert error.max() <= 1e-6, (name, backend, error.max())
    assert not traj.fallback.any()
    off = ~robot.ee_chain
    assert np.all(traj.qd_cmd[:, off] == 0.0) and np.all(traj.q[:, off] == run.q0[off])  # never commanded
    locked = traj.t >= matrix.LOCK_S + matrix.DT - 1e-12
    assert np.all(traj.q[locked, run.lock] == traj.q[locked][0, run.lock])
    assert robot.ee_chain[run.lock]


@pytest.mark.parametrize("name", sorted(ARMS))
def test_tick_jacobian_is_pinocchios_on_the_file(arms: Loaded, name: str) -> None:
    """The QP's Jacobian at random configurations (continuous joints over several turns) against
    ``pin.computeFrameJacobian`` on the unconverted model: off-chain columns zero."""
    robot, model = arms[name]
    assert matrix.jacobian_difference(model, robot, "pdnn", samples=20, seed=1) <= 1e-12
    data = model.createData()
    q = ftik.random_configurations(robot, 1, np.random.default_rng(2))[0]
    ref = pin.computeFrameJacobian(model, data, angle_configuration(model, q), robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    assert np.all(ref[:3, ~robot.ee_chain] == 0.0)


@pytest.mark.parametrize("controller", ["pink", "mink", "pinv"])
def test_baselines_steer_a_frame_named_like_a_joint(arms: Loaded, controller: str) -> None:
    """Z1's end effector ``gripperStator`` is a link and a joint: pink and mink look frames up by
    name, and still steer the link."""
    robot, _ = arms["z1"]
    try:
        ctrl = ftik.make_controller(controller, robot)
    except ftik.SolverNotFound as exc:
        pytest.skip(str(exc))
    q0 = ftik.start_configuration(robot)
    path = ftik.Circle(robot.position(q0), 0.05, 8.0)
    traj = ftik.simulate(robot, path, [], ctrl, q0=q0, duration=0.3)
    assert traj.summary()["max_position_error_m"] <= 1e-6
