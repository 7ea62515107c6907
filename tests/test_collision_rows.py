"""The velocity damper's rows (ftik.collision.damper) against finite differences of the signed
distance, the joint placements view, and the clearance of a batch of configurations."""

from __future__ import annotations

import pickle

import numpy as np
import pinocchio as pin
import pytest
from collision_reference import point_segment, segment_box, segment_segment

import ftik
from ftik.collision import build_collision_model, clearance, collision_rows, pair_names
from ftik.collision.damper import check_damper
from ftik.scenarios import HOME


@pytest.fixture(scope="module")
def iiwa() -> ftik.Robot:
    return ftik.load_robot("iiwa7")


def _scene(robot: ftik.Robot, q: np.ndarray) -> list:
    """Obstacles around the arm at ``q``, some of them overlapping its capsules."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    elbow = np.array(data.oMi[4].translation)
    wrist = np.array(data.oMi[6].translation)
    rot = pin.rpy.rpyToMatrix(0.3, -0.2, 0.5)
    return [
        ftik.Sphere(elbow + [0.05, 0.02, 0.0], 0.06, name="ball"),  # into the elbow
        ftik.Box(wrist + [0.0, 0.0, -0.12], [0.1, 0.15, 0.05], rot, name="block"),
        ftik.HalfSpace([0.0, 0.0, 1.0], 0.25, name="floor"),
        ftik.Capsule([0.3, -0.4, 0.2], [0.5, 0.3, 0.9], 0.04, name="post"),
    ]


def _distances(robot: ftik.Robot, model: ftik.collision.CollisionModel, q: np.ndarray) -> np.ndarray:
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    from ftik.collision.placements import placements_copy

    return model.distances(placements_copy(data))[0]


@pytest.mark.parametrize("name", ["iiwa7", "panda"])
def test_rows_are_minus_the_distance_rate(name: str) -> None:
    """(d(q + e du) - d(q - e du)) / 2e = -G du on every active row, apart, overlapping and
    between two of the arm's own capsules; inactive rows are G = 0, h = 1."""
    robot = ftik.load_robot(name)
    rng = np.random.default_rng(3)
    penetrating = 0
    for _ in range(6):
        q = HOME[name] + rng.uniform(-0.5, 0.5, robot.nq)
        model = build_collision_model(robot, _scene(robot, q))
        pin.computeJointJacobians(robot.model, robot.data, q)
        G, h, dist, witness = model.rows(robot.data.J, robot.joint_placements(), 0.01, 0.3, 0.05)
        exact = _distances(robot, model, q)
        near = exact < 0.3
        np.testing.assert_array_equal(dist[near], exact[near])  # exact where it matters
        assert np.all(dist[~near] >= 0.3) and np.all(dist[~near] <= exact[~near] + 1e-15)  # far: a lower bound
        assert (~near).sum() >= 3  # some pairs skipped
        active = dist < 0.3
        assert active.sum() >= 5
        np.testing.assert_array_equal(G[~active], 0.0)
        np.testing.assert_array_equal(h[~active], 1.0)
        np.testing.assert_allclose(h[active], 0.05 * (dist[active] - 0.01) / (0.3 - 0.01), rtol=1e-14)
        penetrating += int((dist < 0).sum())
        for _ in range(3):
            du = rng.normal(size=robot.nq)
            e = 1e-6
            rate = (_distances(robot, model, q + e * du) - _distances(robot, model, q - e * du)) / (2 * e)
            np.testing.assert_allclose(-G[active] @ du, rate[active], atol=2e-6 * (1 + np.abs(rate[active]).max()))
    assert penetrating >= 6  # the sign is checked inside overlaps too


def test_rows_only_involve_the_chain_of_each_capsule(iiwa: ftik.Robot) -> None:
    q = HOME["iiwa7"]
    model = build_collision_model(iiwa, _scene(iiwa, q))
    pin.computeJointJacobians(iiwa.model, iiwa.data, q)
    G, _, dist, _ = model.rows(iiwa.data.J, iiwa.joint_placements(), 0.0, 10.0, 0.05)
    for p, (kind, i, j) in enumerate(model.pairs):
        joint = int(model.cap_joint[i])
        if kind == 1:  # an obstacle: only the capsule's ancestors move it
            np.testing.assert_array_equal(G[p, joint:], 0.0)
        else:  # two capsules: the joints between their bodies
            lo, hi = sorted((joint, int(model.cap_joint[j])))
            np.testing.assert_array_equal(G[p, hi:], 0.0)
            np.testing.assert_allclose(G[p, :lo], 0.0, atol=1e-12)  # common ancestors move both alike


def test_the_compiled_interface_writes_into_the_callers_arrays(iiwa: ftik.Robot) -> None:
    q = HOME["iiwa7"]
    model = build_collision_model(iiwa, _scene(iiwa, q))
    pin.computeJointJacobians(iiwa.model, iiwa.data, q)
    P, n = model.n_pairs, iiwa.nq
    G, h, dist, witness = np.full((P, n), np.nan), np.full(P, np.nan), np.full(P, np.nan), np.full((P, 9), np.nan)
    count = collision_rows(iiwa.data.J.T, iiwa.joint_placements(), *model.arrays, 0.01, 0.04, 0.05, G, h, dist,
                           witness, model.work())
    ref = model.rows(iiwa.data.J, iiwa.joint_placements(), 0.01, 0.04, 0.05)
    near = dist < 0.04
    for got, want in zip((G, h, dist, witness[near]), (*ref[:3], ref[3][near])):
        np.testing.assert_array_equal(got, want)
    assert count == int((dist < 0.04).sum()) >= 1


def test_pair_distances_match_the_reference_per_pair(iiwa: ftik.Robot) -> None:
    """Every pair's distance from the capsules' world end points, by the numpy reference."""
    rng = np.random.default_rng(5)
    q = HOME["iiwa7"] + rng.uniform(-0.4, 0.4, 7)
    obstacles = _scene(iiwa, q)
    model = build_collision_model(iiwa, obstacles)
    data = iiwa.model.createData()
    pin.forwardKinematics(iiwa.model, data, q)
    ends = []
    for c in iiwa.capsules:
        frame = iiwa.model.frames[iiwa.model.getFrameId(c.frame)]
        m = data.oMi[frame.parentJoint] * frame.placement
        ends.append((m.rotation @ c.a + m.translation, m.rotation @ c.b + m.translation, c.radius))
    dist = _distances(iiwa, model, q)
    for p, (kind, i, j) in enumerate(model.pairs):
        a, b, r = ends[i]
        if kind == 0:
            ref = segment_segment(a, b, ends[j][0], ends[j][1]) - r - ends[j][2]
        else:
            ob = obstacles[j]
            if isinstance(ob, ftik.Sphere):
                ref = point_segment(ob.center, a, b) - r - ob.radius
            elif isinstance(ob, ftik.Capsule):
                ref = segment_segment(a, b, ob.a, ob.b) - r - ob.radius
            elif isinstance(ob, ftik.Box):
                if dist[p] <= 0:
                    continue  # penetration depth: tests/test_collision_distance.py
                ref = segment_box(a, b, ob.center, ob.rotation, ob.half_extents) - r
            else:
                ref = min(ob.normal @ a, ob.normal @ b) - ob.offset - r
        assert dist[p] == pytest.approx(ref, abs=1e-9), model.names[p]


def test_damper_parameters_are_checked() -> None:
    assert check_damper(0.01, 0.04, 0.05) == (0.01, 0.04, 0.05)
    for args, word in [((0.04, 0.04, 0.05), "influence_distance"), ((0.05, 0.04, 0.05), "influence_distance"),
                       ((-0.01, 0.04, 0.05), "safety_distance"), ((0.01, 0.04, 0.0), "damper_speed"),
                       ((np.nan, 0.04, 0.05), "safety_distance"), ((0.01, np.inf, 0.05), "influence_distance"),
                       ((0.01, "x", 0.05), "influence_distance"), ((True, 0.04, 0.05), "safety_distance")]:
        with pytest.raises(ftik.InvalidInput, match=word):
            check_damper(*args)


# ----------------------------------------------------------------------------- joint placements


def test_joint_placements_is_a_view_refreshed_by_pinocchio(iiwa: ftik.Robot) -> None:
    view = iiwa.joint_placements()
    assert view.shape == (iiwa.model.njoints, 12) and not view.flags.writeable
    assert view.base is not None and not view.flags.owndata  # Pinocchio's memory, not a copy
    rng = np.random.default_rng(0)
    for _ in range(3):
        pin.computeJointJacobians(iiwa.model, iiwa.data, rng.uniform(-2, 2, 7))
        for k, m in enumerate(iiwa.data.oMi):
            np.testing.assert_array_equal(view[k, :9].reshape(3, 3, order="F"), m.rotation)
            np.testing.assert_array_equal(view[k, 9:], m.translation)
    assert iiwa.joint_placements() is view
    with pytest.raises(ValueError):
        view[0, 0] = 2.0


def test_joint_placements_survive_copies_and_new_data(iiwa: ftik.Robot) -> None:
    clone = pickle.loads(pickle.dumps(iiwa))
    q = np.linspace(-1, 1, 7)
    pin.forwardKinematics(clone.model, clone.data, q)
    view = clone.joint_placements()
    np.testing.assert_array_equal(view[3, 9:], clone.data.oMi[3].translation)
    clone.data = clone.model.createData()  # a new data: a new view
    pin.forwardKinematics(clone.model, clone.data, -q)
    np.testing.assert_array_equal(clone.joint_placements()[3, 9:], clone.data.oMi[3].translation)


def test_placements_fall_back_to_a_copy_when_the_layout_differs(iiwa: ftik.Robot, monkeypatch) -> None:
    from ftik.collision import placements

    monkeypatch.setattr(placements, "_view", lambda data: None)  # as if the layout did not match
    robot = ftik.load_robot("iiwa7")
    pin.forwardKinematics(robot.model, robot.data, np.full(7, 0.3))
    got = robot.joint_placements()
    assert got.flags.owndata
    np.testing.assert_array_equal(got[5, 9:], robot.data.oMi[5].translation)


# ----------------------------------------------------------------------------- clearance


def test_clearance_is_the_smallest_pair_distance_per_row(iiwa: ftik.Robot) -> None:
    rng = np.random.default_rng(9)
    qs = HOME["iiwa7"] + rng.uniform(-0.6, 0.6, (20, 7))
    obstacles = _scene(iiwa, HOME["iiwa7"])
    model = build_collision_model(iiwa, obstacles)
    got, names = clearance(iiwa, qs, obstacles)
    assert got.shape == (20,) and len(names) == 20
    for t, q in enumerate(qs):
        d = _distances(iiwa, model, q)
        assert got[t] == d.min()
        assert names[t] == model.names[int(np.argmin(d))]
    # one configuration, a subset of pairs, no pairs at all
    one, _ = clearance(iiwa, qs[0], obstacles, pairs=["link4|ball"])
    assert one[0] == _distances(iiwa, model, qs[0])[model.names.index("link4|ball")]
    none, who = clearance(iiwa, qs[:2], (), self_collision=False)
    assert np.all(np.isinf(none)) and who == ["", ""]


def test_pair_names_and_bad_inputs(iiwa: ftik.Robot) -> None:
    names = pair_names(iiwa, [ftik.Sphere([1, 0, 0], 0.1), ftik.Sphere([0, 1, 0], 0.1, name="ball")])
    assert names[:2] == ("link1|sphere0", "link2|sphere0")  # the base is not paired with obstacles
    assert "link7|ball" in names and "base_link|link2" in names
    assert len(names) == 2 * 7 + len(iiwa.self_collision_pairs)
    assert pair_names(iiwa, self_collision=False) == ()
    with pytest.raises(ftik.InvalidInput, match="unknown pairs"):
        build_collision_model(iiwa, [], pairs=["link1|moon"])
    with pytest.raises(ftik.InvalidInput, match="shape"):
        clearance(iiwa, np.zeros((3, 6)))
    with pytest.raises(ftik.InvalidInput, match="non-finite"):
        clearance(iiwa, np.full((2, 7), np.nan))
    with pytest.raises(ftik.InvalidInput, match="obstacles\\[0\\]"):
        clearance(iiwa, np.zeros(7), [iiwa.capsules[0]])
    with pytest.raises(ftik.InvalidInput, match="obstacles\\[1\\]"):
        clearance(iiwa, np.zeros(7), [ftik.Sphere([0, 0, 0], 1.0), "table"])
