"""The collision scenarios' obstacles (ftik.collision.scenes): valid, clear where the arm starts,
the table clear of the base (their runs: benchmarks/collision_scenes.py)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import ftik
from ftik.collision import build_collision_model, clearance
from ftik.collision.distance import capsule_box
from ftik.collision.scenes import BALL, TABLE, collision_scenarios


def test_the_collision_scenarios_are_the_scenario_tables() -> None:
    """``collision_scenarios`` reads ``ftik.SCENARIOS``: the three scenarios with a scene, and the
    obstacles the scenarios carry are this module's."""
    scenes = collision_scenarios()
    assert list(scenes) == ["table-joint2-lock", "sphere-joint2-lock", "self-panda-joint2-lock"]
    assert all(scenes[name] is ftik.SCENARIOS[name] for name in scenes)
    assert scenes["table-joint2-lock"].obstacles == (TABLE,) and scenes["sphere-joint2-lock"].obstacles == (BALL,)
    assert scenes["self-panda-joint2-lock"].self_collision and not scenes["self-panda-joint2-lock"].obstacles


def test_every_scene_builds_and_starts_clear() -> None:
    for name, scene in collision_scenarios().items():
        robot = ftik.load_robot(scene.robot)
        model = build_collision_model(robot, scene.obstacles, self_collision=scene.self_collision)
        assert model.n_pairs > 0, name
        d, _ = clearance(robot, scene.q0, scene.obstacles, self_collision=scene.self_collision)
        assert d[0] >= 0.01, name  # no pair starts inside the default safety distance
        if scene.obstacles:
            d_obs, _ = clearance(robot, scene.q0, scene.obstacles, self_collision=False)
            assert d_obs[0] >= 0.04, name  # and no obstacle row is active before the lock
        assert [f.joint for f in scene.chain_faults(robot)] == [1]  # the chain's second joint locks


def test_the_table_is_in_front_of_the_arm_clear_of_its_base() -> None:
    robot = ftik.load_robot("iiwa7")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.zeros(7))
    base = robot.capsules[0]
    m = data.oMf[robot.model.getFrameId(base.frame)]
    w = np.zeros(9)
    d = capsule_box(m.rotation @ base.a + m.translation, m.rotation @ base.b + m.translation, base.radius,
                    TABLE.center, np.ascontiguousarray(TABLE.rotation), TABLE.half_extents, w)
    assert d > 0.2
    assert TABLE.center[0] - TABLE.half_extents[0] > 0.3  # in front (+x) of the base
