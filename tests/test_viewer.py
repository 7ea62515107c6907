"""Replay viewer: run loading, per-tick scene state, the ``view`` command, and a real page load in
headless Chromium driven over the DevTools protocol (screenshots kept in ``tests/artifacts/``)."""

from __future__ import annotations

import base64
import dataclasses
import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from collision_reference import point_segment, segment_segment

import ftik
from ftik.scenarios import SCENARIOS
from ftik.tools.cli import build_parser, main

viser = pytest.importorskip("viser", reason="the replay viewer needs viser: pip install -e '.[viewer]'")

from ftik.tools import viewer  # noqa: E402  (after the importorskip)

ARTIFACTS = Path(__file__).parent / "artifacts"
WINDOW = (1200, 800)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small real run: paper-experiment (0.1 s ticks, 301 ticks, locks at 3, 6 and 10 s)."""
    out = tmp_path_factory.mktemp("run")
    traj = ftik.run_scenario("paper-experiment")
    traj.to_csv(out / "trajectory.csv")
    traj.write_summary(out / "summary.json")
    return out


@pytest.fixture(scope="module")
def iiwa_robot() -> ftik.Robot:
    return ftik.load_robot("iiwa7")


@pytest.fixture
def replay(run_dir: Path) -> Iterator[viewer.Replay]:
    with viewer.replay(run_dir, port=0, play=False) as r:
        yield r


# --- run loading and per-tick state (no server) ------------------------------------------------


def test_load_run_reads_csv_and_summary(run_dir: Path) -> None:
    run = viewer.load_run(run_dir)
    assert run.robot == "iiwa7"
    assert run.ticks == 301 and run.q.shape == (301, 7) and run.x.shape == run.xd.shape == (301, 3)
    assert run.dt == pytest.approx(0.1)
    assert [(f.joint, f.kind, f.time_s) for f in run.faults] == [
        ("joint7", "lock", 3.0), ("joint3", "lock", 6.0), ("joint6", "lock", 10.0)]
    assert run.tick_at(5.99) == 59 and run.tick_at(-1.0) == 0 and run.tick_at(1e9) == 300


def test_load_run_errors(tmp_path: Path, run_dir: Path) -> None:
    with pytest.raises(ftik.InvalidInput, match="does not exist"):
        viewer.load_run(tmp_path / "nope")
    with pytest.raises(ftik.InvalidInput, match="no trajectory.csv"):
        viewer.load_run(tmp_path)
    (tmp_path / "trajectory.csv").write_text("t,q1,x,y\n0,0,0,0\n")
    with pytest.raises(ftik.InvalidInput, match="lacks columns"):
        viewer.load_run(tmp_path)


def test_load_run_without_summary_defaults_to_iiwa_and_no_faults(tmp_path: Path, run_dir: Path) -> None:
    shutil.copy(run_dir / "trajectory.csv", tmp_path / "trajectory.csv")
    run = viewer.load_run(tmp_path)
    assert run.robot == "iiwa7" and run.faults == () and run.faults_at(run.ticks - 1) == {}


def test_trajectory_from_csv_inverts_to_csv(tmp_path: Path) -> None:
    traj = ftik.run_scenario("paper-experiment", duration=2.0)
    traj.columns["extra"] = np.linspace(0.0, 1.0, traj.t.size)
    back = ftik.Trajectory.from_csv(traj.to_csv(tmp_path / "t.csv"), joint_names=traj.joint_names)
    for name in ("t", "q", "qd", "x", "xd"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name), err_msg=name)  # repr(): exact
    np.testing.assert_array_equal(back.columns["extra"], traj.columns["extra"])
    assert back.joint_names == traj.joint_names and back.header() == traj.header()
    (tmp_path / "bad.csv").write_text("t,q1,x,y\n0,0,0,0\n")
    with pytest.raises(ftik.InvalidInput, match="lacks columns"):
        ftik.Trajectory.from_csv(tmp_path / "bad.csv")


def test_joint_axes_are_the_joint_z_axes_of_the_iiwa(iiwa_robot: ftik.Robot) -> None:
    q = np.zeros(7)
    axes = iiwa_robot.joint_axes(q)
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0)
    np.testing.assert_allclose(np.abs(axes[0]), [0.0, 0.0, 1.0], atol=1e-12)  # joint 1 turns about the base z
    np.testing.assert_allclose(np.abs(axes[1]) @ [0.0, 0.0, 1.0], 0.0, atol=1e-12)  # joint 2 is horizontal
    q[0] = 0.7  # joint 1's axis does not move with joint 1; joint 2's turns with it
    turned = iiwa_robot.joint_axes(q)
    np.testing.assert_allclose(turned[0], axes[0], atol=1e-12)
    rot = np.array([[np.cos(0.7), -np.sin(0.7), 0], [np.sin(0.7), np.cos(0.7), 0], [0, 0, 1]])
    np.testing.assert_allclose(turned[1], rot @ axes[1], atol=1e-12)


def test_frame_colours_locked_joints_from_their_onset(run_dir: Path, iiwa_robot: ftik.Robot) -> None:
    run = viewer.load_run(run_dir)
    names = iiwa_robot.joint_names
    before = viewer.frame_at(run, iiwa_robot, 29)  # t = 2.9 s: nothing locked yet
    assert before.faulty == {} and set(before.joint_colors) == {viewer.JOINT_COLOR}
    at = viewer.frame_at(run, iiwa_robot, 30)  # t = 3.0 s: joint7 locks
    assert at.faulty == {"joint7": "lock"}
    assert at.joint_colors[names.index("joint7")] == viewer.LOCK_COLOR
    late = viewer.frame_at(run, iiwa_robot, 120)
    assert set(late.faulty) == {"joint7", "joint3", "joint6"}
    assert [c == viewer.LOCK_COLOR for c in late.joint_colors] == [n in late.faulty for n in names]
    np.testing.assert_allclose(late.points, iiwa_robot.link_positions(run.q[120]))
    np.testing.assert_allclose(late.points[-1], run.x[120], atol=1e-9)  # the CSV's x is the drawn EE
    np.testing.assert_allclose(np.linalg.norm(late.axes, axis=1), 1.0)
    assert late.error_m == pytest.approx(float(np.linalg.norm(run.x[120] - run.xd[120])))
    with pytest.raises(ftik.InvalidInput, match="out of range"):
        viewer.frame_at(run, iiwa_robot, 301)


def test_quat_from_z_maps_z_onto_direction() -> None:
    for d in ([0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, -0.4, 0.5]):
        w, x, y, z = viewer.quat_from_z(np.array(d, dtype=float))
        v = np.array([x, y, z])
        # rotate e_z by the quaternion: e_z + 2w (v × e_z) + 2 v × (v × e_z)
        ez = np.array([0.0, 0.0, 1.0])
        rotated = ez + 2 * w * np.cross(v, ez) + 2 * np.cross(v, np.cross(v, ez))
        np.testing.assert_allclose(rotated, np.array(d) / np.linalg.norm(d), atol=1e-12)


# --- the server-side scene ----------------------------------------------------------------------


def test_replay_scene_nodes_follow_the_tick(replay: viewer.Replay, iiwa_robot: ftik.Robot) -> None:
    scene = replay.scene
    assert replay.url == f"http://127.0.0.1:{replay.port}/" and replay.server.get_host() == "127.0.0.1"
    assert {"/grid", "/paths/desired", "/paths/actual", "/paths/target", "/arm/ee"} <= set(scene.nodes)
    assert set(scene.joints) == set(iiwa_robot.joint_names) and len(scene.links) == 7
    desired = scene.nodes["/paths/desired"].points  # dashed: about half of a fine resampling
    assert desired.shape[1:] == (2, 3) and len(desired) > 50
    assert np.abs(desired.reshape(-1, 3) - replay.run.xd.mean(axis=0)).max() < 0.25  # on the r=0.2 circle
    np.testing.assert_allclose(scene.nodes["/paths/actual"].points[:, 0], replay.run.x[:-1], atol=1e-6)
    assert replay.tick == 0 and all(tuple(h.color) == viewer.JOINT_COLOR for h in scene.joints.values())

    frame = replay.show(120)
    assert replay.tick == 120 and replay._slider.value == 120
    for name, hub in scene.joints.items():
        locked = name in {"joint3", "joint6", "joint7"}
        assert tuple(hub.color) == (viewer.LOCK_COLOR if locked else viewer.JOINT_COLOR)
    np.testing.assert_allclose(scene.ee.position, frame.points[-1], atol=1e-6)
    np.testing.assert_allclose(scene.joints["joint4"].position, frame.points[3], atol=1e-6)
    # the iiwa's joint origins pairwise coincide (2-3, 4-5, 6-7): those links are hidden
    lengths = np.linalg.norm(np.diff(frame.points, axis=0), axis=1)
    assert [bool(link.visible) for link in scene.links] == [bool(v > 1e-6) for v in lengths]
    link = scene.links[int(np.argmax(lengths))]
    assert link.height == pytest.approx(lengths.max())

    replay.show_time(4.0)  # only joint7 locked by then
    assert [n for n, h in scene.joints.items() if tuple(h.color) == viewer.LOCK_COLOR] == ["joint7"]


def test_playback_advances_and_pauses(run_dir: Path) -> None:
    with viewer.replay(run_dir, port=0, play=True, speed=50.0, loop=False) as r:
        deadline = time.monotonic() + 10.0
        while r.tick < 50 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert r.tick >= 50 and r.playing
        r.pause()
        time.sleep(0.2)
        held = r.tick
        time.sleep(0.3)
        assert r.tick == held
        r.show(290)
        r.play()
        deadline = time.monotonic() + 10.0
        while r.playing and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not r.playing and r.tick == 300  # loop off: stops on the last tick


def test_replay_rejects_a_robot_of_another_size(run_dir: Path) -> None:
    with pytest.raises(ftik.InvalidInput, match="joints"):
        urdf = Path(__file__).parent.parent / "robots" / "iiwa7.urdf"
        two_joints = ftik.load_robot(urdf, ee_frame="ee", joints=["joint1", "joint2"])
        viewer.replay(run_dir, port=0, robot=two_joints)


def test_view_command_parses_and_reports_a_missing_run(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    args = build_parser().parse_args(["view", str(tmp_path), "--port", "0", "--speed", "2", "--no-browser"])
    assert args.port == 0 and args.speed == 2.0 and args.no_browser and args.func.__name__ == "cmd_view"
    assert main(["view", str(tmp_path / "missing"), "--no-browser"]) == 2
    assert "does not exist" in " ".join(capsys.readouterr().out.split())  # rich wraps lines


# --- obstacles and the arm's capsules -----------------------------------------------------------


def _write_run(out: Path, scenario: str, duration: float = 0.3, dt: float = 0.01) -> Path:
    traj = ftik.run_scenario(scenario, duration=duration, dt=dt)
    traj.to_csv(out / "trajectory.csv")
    traj.write_summary(out / "summary.json")
    return out


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


#: Every obstacle kind, away from the arm's path, the box and the floor turned.
SHAPES = (
    ftik.Sphere([0.3, -0.4, 0.5], 0.05, name="ball"),
    ftik.Box([0.2, 0.65, 0.25], [0.1, 0.05, 0.15], _random_rotation(np.random.default_rng(3)), name="crate"),
    ftik.Capsule([-0.4, 0.3, 0.2], [-0.3, 0.5, 0.6], 0.04, name="post"),
    ftik.HalfSpace([0.1, -0.05, 1.0], -0.1, name="floor"),
)


@pytest.fixture(scope="module")
def shapes_dir(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A run of a scenario holding one obstacle of each kind (sphere-joint2-lock with other
    obstacles, registered in SCENARIOS for the module)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(SCENARIOS, "view-shapes", dataclasses.replace(SCENARIOS["sphere-joint2-lock"], name="view-shapes",
                                                                obstacles=SHAPES))
        yield _write_run(tmp_path_factory.mktemp("shapes"), "view-shapes")


@pytest.fixture(scope="module")
def ball_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write_run(tmp_path_factory.mktemp("ball"), "sphere-joint2-lock")


@pytest.fixture(scope="module")
def panda_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write_run(tmp_path_factory.mktemp("panda"), "self-panda-joint2-lock")


def _matrix(wxyz: tuple[float, float, float, float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z), written out."""
    w, x, y, z = wxyz
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _corners(center: np.ndarray, rot: np.ndarray, half: np.ndarray) -> np.ndarray:
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    return center + (signs * half) @ rot.T


def _check_solids(solids: tuple[viewer.Solid, ...], obstacles: tuple[ftik.Obstacle, ...], around: np.ndarray) -> None:
    """The drawn shapes are the obstacles (a reference from their fields; a quaternion read back
    as a matrix by hand)."""
    by_name = {s.name: s for s in solids}
    expected: set[str] = set()
    for k, obs in enumerate(obstacles):
        base = f"/obstacles/{obs.name or type(obs).__name__.lower() + str(k)}"
        if isinstance(obs, ftik.Sphere):
            s = by_name[base]
            assert s.kind == "sphere" and s.opacity == viewer.OBSTACLE_OPACITY
            np.testing.assert_allclose(s.position, obs.center, atol=1e-15)
            np.testing.assert_allclose(s.size, [obs.radius])
            expected.add(base)
        elif isinstance(obs, ftik.Box):
            s = by_name[base]
            assert s.kind == "box"
            rot = obs.rotation if obs.rotation is not None else np.eye(3)
            drawn = _corners(s.position, _matrix(s.wxyz), 0.5 * s.size)
            np.testing.assert_allclose(drawn, _corners(obs.center, rot, obs.half_extents), atol=1e-12)
            expected.add(base)
        elif isinstance(obs, ftik.Capsule):
            body, end_a, end_b = by_name[base + "/body"], by_name[base + "/end_a"], by_name[base + "/end_b"]
            assert (body.kind, end_a.kind, end_b.kind) == ("cylinder", "sphere", "sphere")
            axis = _matrix(body.wxyz)[:, 2] * 0.5 * body.size[1]  # viser's cylinder runs along its z
            np.testing.assert_allclose([body.position - axis, body.position + axis], [obs.a, obs.b], atol=1e-12)
            np.testing.assert_allclose([end_a.position, end_b.position], [obs.a, obs.b], atol=1e-15)
            np.testing.assert_allclose([body.size[0], end_a.size[0], end_b.size[0]], obs.radius)
            expected |= {base + "/body", base + "/end_a", base + "/end_b"}
        else:
            assert isinstance(obs, ftik.HalfSpace)
            s = by_name[base]
            assert s.kind == "box" and s.opacity < viewer.OBSTACLE_OPACITY
            rot = _matrix(s.wxyz)
            np.testing.assert_allclose(rot[:, 2], obs.normal, atol=1e-12)  # thin along the normal
            assert s.size[2] < 0.05 and min(s.size[:2]) >= 1.0  # large and thin
            corners = _corners(s.position, rot, 0.5 * s.size)
            heights = corners @ obs.normal - obs.offset
            assert heights.max() == pytest.approx(0.0, abs=1e-12)  # its top face is the plane
            assert heights.min() == pytest.approx(-s.size[2], abs=1e-12)  # the slab in the solid side
            top = s.position + 0.5 * s.size[2] * obs.normal
            np.testing.assert_allclose(np.cross(top - around, obs.normal), 0.0, atol=1e-12)  # right below
            expected.add(base)
    assert set(by_name) == expected


def test_obstacle_solids_match_random_obstacles() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        obstacles = (
            ftik.Sphere(rng.normal(size=3), rng.uniform(0.01, 0.3)),
            ftik.Box(rng.normal(size=3), rng.uniform(0.01, 0.3, 3), _random_rotation(rng)),
            ftik.Box(rng.normal(size=3), rng.uniform(0.01, 0.3, 3)),
            ftik.Capsule(rng.normal(size=3), rng.normal(size=3), rng.uniform(0.01, 0.3)),
            ftik.HalfSpace(rng.normal(size=3), rng.normal()),
        )
        around = rng.normal(size=3)
        _check_solids(viewer.obstacle_solids(obstacles, around), obstacles, around)
    point = ftik.Capsule([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], 0.05)  # a == b: a sphere, no cylinder
    assert [s.name for s in viewer.obstacle_solids((point,), np.zeros(3))] == ["/obstacles/capsule0/end_a",
                                                                                "/obstacles/capsule0/end_b"]


def test_frame_shows_the_scenarios_obstacles(shapes_dir: Path, ball_dir: Path) -> None:
    run = viewer.load_run(shapes_dir)
    assert run.obstacles == SHAPES and run.summary["scenario"] == "view-shapes" and not run.self_collision
    robot = ftik.load_robot(run.robot)
    frame = viewer.frame_at(run, robot, 5)
    _check_solids(frame.obstacles, SHAPES, run.xd.mean(axis=0))
    ball = viewer.load_run(ball_dir)
    assert ball.obstacles == SCENARIOS["sphere-joint2-lock"].obstacles
    assert [s.name for s in viewer.frame_at(ball, robot, 0).obstacles] == ["/obstacles/ball"]


def _reference_ends(robot: ftik.Robot, q: np.ndarray) -> np.ndarray:
    """Each capsule's world end points from Pinocchio's frame placements (not the joints')."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    out = []
    for cap in robot.capsules:
        place = data.oMf[robot.model.getFrameId(cap.frame)]
        out.append([place.act(cap.a), place.act(cap.b)])
    return np.array(out)


@pytest.mark.parametrize("which", ["ball", "panda"])
def test_frame_capsules_and_closest_pair_match_a_reference(which: str, ball_dir: Path, panda_dir: Path) -> None:
    run = viewer.load_run(ball_dir if which == "ball" else panda_dir)
    robot = ftik.load_robot(run.robot)
    assert robot.name == ("iiwa7" if which == "ball" else "panda") and run.self_collision == (which == "panda")
    caps = robot.capsules
    collision = viewer.arm_collision(run, robot)
    assert collision is not None
    rng = np.random.default_rng(0)
    for tick in [0, run.ticks - 1, *rng.integers(0, run.ticks, 4)]:
        frame = viewer.frame_at(run, robot, int(tick), collision)
        ends = _reference_ends(robot, run.q[tick])
        np.testing.assert_allclose(frame.capsules, ends, atol=1e-12)
        np.testing.assert_array_equal(frame.capsule_radii, [c.radius for c in caps])
        if which == "ball":  # every capsule a joint moves (not the base) against the ball
            ball = run.obstacles[0]
            assert isinstance(ball, ftik.Sphere)
            dist = {f"{c.label}|ball": point_segment(ball.center, e[0], e[1]) - c.radius - ball.radius
                    for c, e in zip(caps, ends, strict=True)
                    if robot.model.frames[robot.model.getFrameId(c.frame)].parentJoint != 0}
        else:
            dist = {f"{caps[i].label}|{caps[j].label}": segment_segment(*ends[i], *ends[j]) - caps[i].radius
                    - caps[j].radius for i, j in robot.self_collision_pairs}
        closest = min(dist, key=dist.__getitem__)
        assert frame.closest_pair == closest
        assert frame.clearance_m == pytest.approx(dist[closest], abs=1e-9)
        assert run.clearance is not None and frame.clearance_m == run.clearance[tick]  # the recorded column
        shapes = {s.name: s for s in frame.capsule_shapes()}
        for k in range(len(caps)):
            np.testing.assert_allclose(shapes[f"/arm/capsules/{k}/end_a"].position, ends[k, 0], atol=1e-12)
            assert shapes[f"/arm/capsules/{k}/end_b"].opacity == viewer.CAPSULE_OPACITY


def test_run_without_obstacles_is_unchanged(replay: viewer.Replay, run_dir: Path, iiwa_robot: ftik.Robot) -> None:
    run = viewer.load_run(run_dir)
    assert run.obstacles == () and not run.self_collision and run.clearance is None
    assert viewer.arm_collision(run, iiwa_robot) is None
    frame = viewer.frame_at(run, iiwa_robot, 120)
    assert frame.obstacles == () and frame.capsules.shape == (0, 2, 3) and frame.capsule_shapes() == ()
    assert frame.clearance_m is None and frame.closest_pair is None
    old = {"/grid", "/paths/desired", "/paths/actual", "/paths/target", "/arm/ee",
           *(f"/arm/link{i}" for i in range(7)), *(f"/arm/joints/{n}" for n in iiwa_robot.joint_names)}
    assert set(replay.scene.nodes) == old
    replay.show(120)
    assert replay._status_text() == (f"t = 12.00 s · error {1e3 * frame.error_m:.2f} mm  \n"
                                     "faulty: joint7 (lock), joint3 (lock), joint6 (lock)")


def test_unknown_or_missing_scenario_shows_no_obstacles(tmp_path: Path, ball_dir: Path) -> None:
    summary = json.loads((ball_dir / "summary.json").read_text())
    for case in ("unknown", "missing"):
        out = tmp_path / case
        out.mkdir()
        shutil.copy(ball_dir / "trajectory.csv", out / "trajectory.csv")
        if case == "unknown":
            edited = {**summary, "scenario": "no-such-scenario"}
        else:
            edited = {k: v for k, v in summary.items() if k != "scenario"}
        (out / "summary.json").write_text(json.dumps(edited))
        run = viewer.load_run(out)
        assert run.obstacles == () and not run.watches_collisions
        frame = viewer.frame_at(run, ftik.load_robot("iiwa7"), 3)
        assert frame.obstacles == () and frame.capsules.shape == (0, 2, 3)
        assert frame.clearance_m == run.clearance[3] and frame.closest_pair is None  # type: ignore[index]
        with viewer.replay(out, port=0, play=False) as r:
            assert not any(n.startswith(("/obstacles", "/arm/capsules")) for n in r.scene.nodes)
            assert "clearance" in r._status_text() and "closest" not in r._status_text()


def test_replay_scene_draws_obstacles_and_moves_the_capsules(shapes_dir: Path) -> None:
    with viewer.replay(shapes_dir, port=0, play=False) as r:
        scene = r.scene
        robot = r.scene.robot
        for solid in scene.frame.obstacles:
            handle = scene.nodes[solid.name]
            np.testing.assert_allclose(handle.position, solid.position, atol=1e-6)
            np.testing.assert_allclose(handle.wxyz, solid.wxyz, atol=1e-6)
            assert handle.opacity == pytest.approx(solid.opacity)
        assert type(scene.nodes["/obstacles/crate"]).__name__ == "BoxHandle"
        np.testing.assert_allclose(scene.nodes["/obstacles/crate"].dimensions, 2 * SHAPES[1].half_extents, atol=1e-6)
        assert scene.nodes["/obstacles/ball"].radius == pytest.approx(0.05)
        assert len(scene.capsules) == 3 * len(robot.capsules) - sum(c.length == 0 for c in robot.capsules)
        last = r.run.ticks - 1
        r.show(last)
        ends = _reference_ends(robot, r.run.q[last])
        for k, cap in enumerate(robot.capsules):
            np.testing.assert_allclose(scene.nodes[f"/arm/capsules/{k}/end_b"].position, ends[k, 1], atol=1e-6)
            if cap.length > 0:
                body = scene.nodes[f"/arm/capsules/{k}/body"]
                np.testing.assert_allclose(body.position, ends[k].mean(axis=0), atol=1e-6)
                assert body.height == pytest.approx(cap.length)
                assert body.opacity == pytest.approx(viewer.CAPSULE_OPACITY)
        text = r._status_text()
        frame = r.scene.frame
        assert frame.clearance_m is not None
        assert f"clearance {1e3 * frame.clearance_m:.1f} mm · closest {frame.closest_pair}" in text


# --- a real browser ------------------------------------------------------------------------------


def _chromium() -> str | None:
    for candidate in (os.environ.get("FTIK_CHROMIUM"), "chromium", "chromium-browser", "/usr/bin/chromium"):
        if candidate and (path := shutil.which(candidate)):
            return path
    return None


class DevTools:
    """Minimal Chrome DevTools Protocol client over one page target (websockets' sync client)."""

    def __init__(self, ws_url: str) -> None:
        from websockets.sync.client import connect

        self.ws = connect(ws_url, max_size=None, open_timeout=10)
        self._id = 0

    def call(self, method: str, timeout: float = 20.0, **params: Any) -> dict[str, Any]:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return dict(msg.get("result", {}))

    def text(self) -> str:
        res = self.call("Runtime.evaluate", expression="document.body ? document.body.innerText : ''")
        return str(res["result"].get("value", ""))

    def screenshot(self, path: Path) -> np.ndarray:
        data = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        path.write_bytes(data)
        import matplotlib.image as mpimg

        return np.asarray(mpimg.imread(path)[..., :3] * 255, dtype=np.int32)


@pytest.fixture
def browser() -> Iterator[DevTools]:
    exe = _chromium()
    if exe is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium; CI installs it in .ci/run)")
    profile = Path(tempfile.mkdtemp(prefix="ftik-chromium-"))
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--disable-dev-shm-usage", "--hide-scrollbars",
             f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--user-data-dir={profile}",
             "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0"]
    proc = subprocess.Popen([exe, *flags, "about:blank"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    client: DevTools | None = None
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30.0
        while not (port_file.exists() and port_file.read_text().strip()) and time.monotonic() < deadline:
            assert proc.poll() is None, f"chromium exited with {proc.returncode}"
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as resp:
            pages = [t for t in json.load(resp) if t.get("type") == "page"]
        client = DevTools(pages[0]["webSocketDebuggerUrl"])
        client.call("Page.enable")
        client.call("Emulation.setDeviceMetricsOverride", width=WINDOW[0], height=WINDOW[1],
                    deviceScaleFactor=1, mobile=False)
        yield client
    finally:
        if client is not None:
            client.ws.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)


def _scene_pixels(img: np.ndarray) -> dict[str, int]:
    """Counts of red (locked joint), green (desired path) and purple (actual path / EE) pixels in
    the 3-D area, i.e. outside the control panel (right) and the software-WebGL notice (top left)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    area = np.ones(r.shape, bool)
    area[:, -340:] = False
    area[:170, :340] = False
    return {
        "red": int(((r > 150) & (r - g > 70) & (r - b > 60) & area).sum()),
        "green": int(((g - r > 40) & (g - b > 30) & area).sum()),
        "purple": int(((r - g > 50) & (b - g > 50) & area).sum()),
        "drawn": int(((np.abs(img - 255).sum(axis=-1) > 30) & area).sum()),
    }


def _settled(page: DevTools, path: Path, done: Any, timeout: float = 60.0) -> dict[str, int]:
    """The scene's pixels 3 s from now, or later (every 2 s, up to ``timeout`` [s]) until
    ``done(pixels)``: the last screenshot's either way (the assertions judge it)."""
    time.sleep(3.0)
    deadline = time.monotonic() + timeout
    pixels = _scene_pixels(page.screenshot(path))
    while not done(pixels) and time.monotonic() < deadline:
        time.sleep(2.0)
        pixels = _scene_pixels(page.screenshot(path))
    return pixels


def _wait_for_text(page: DevTools, needle: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    text = ""
    while time.monotonic() < deadline:
        text = page.text()
        if needle in text:
            return text
        time.sleep(0.25)
    raise AssertionError(f"page never showed {needle!r}; it shows: {text[:500]!r}")


def test_page_renders_arm_paths_and_locked_joints_in_chromium(replay: viewer.Replay,
                                                              browser: DevTools) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    replay.show(20)  # t = 2.0 s, before the first lock
    browser.call("Page.navigate", url=replay.url)
    assert replay.wait_for_client(30.0), "the page never opened the viewer's websocket"
    text = _wait_for_text(browser, "t = 2.00 s", 30.0)
    assert "paper-experiment" in text and "faulty: none" in text
    # let the software renderer draw the arm and the desired path (3 s, longer on a loaded machine:
    # up to 60 s until drawn; once under load 5 the arm was drawn before the path)
    before = _settled(browser, ARTIFACTS / "viewer-before-lock.png", lambda p: p["drawn"] > 20_000 and p["green"] > 150)

    replay.show(120)  # t = 12 s: joint7, joint3 and joint6 locked; pushed to the open page
    _wait_for_text(browser, "t = 12.00 s", 60.0)  # seconds; longer with software WebGL on a loaded machine
    after = _settled(browser, ARTIFACTS / "viewer.png", lambda p: p["red"] > before["red"] + 300 and p["purple"] > 150)

    assert before["drawn"] > 20_000, f"3-D area looks blank: {before}"
    assert before["green"] > 150 and after["green"] > 150, f"no desired path: {before} {after}"
    assert after["purple"] > 150, f"no actual path / end effector: {after}"
    assert before["red"] < 100, f"red before any lock: {before}"
    assert after["red"] > before["red"] + 300, f"locked joints not red: {before} -> {after}"


def test_server_binds_loopback_only(replay: viewer.Replay) -> None:
    with socket.create_connection(("127.0.0.1", replay.port), timeout=5):
        pass
    tables = [Path("/proc/net/tcp"), Path("/proc/net/tcp6")]
    if not tables[0].exists():
        pytest.skip("no /proc/net/tcp to read listening sockets from")
    listening = []
    for table in tables:
        if table.exists():
            for line in table.read_text().splitlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                addr, port = local.split(":")
                if state == "0A" and int(port, 16) == replay.port:  # 0A = LISTEN
                    listening.append(addr)
    assert listening == ["0100007F"], f"listening on {listening} (hex), expected 127.0.0.1 only"
