"""Paths start at r(0) and have the right shape; fault kinds and their schedule."""

from __future__ import annotations

import numpy as np
import pytest

import ftik
from ftik.faults import FaultSchedule, JointLock, LossOfEffectiveness
from ftik.paths import CallablePath, Circle, Polyline, square

R0 = np.array([0.5731, 0.3829, 0.3154])


def test_circle_is_one_ccw_turn_in_the_plane() -> None:
    c = Circle(R0, radius=0.2, duration=30.0, plane="xy")
    np.testing.assert_allclose(c.position(0.0), R0, atol=1e-15)
    np.testing.assert_allclose(c.centre, R0 - [0.2, 0, 0])
    ts = np.linspace(0, 30, 301)
    pts = np.array([c.position(t) for t in ts])
    np.testing.assert_allclose(np.linalg.norm(pts - c.centre, axis=1), 0.2, atol=1e-15)
    np.testing.assert_allclose(pts[:, 2], R0[2], atol=0)
    np.testing.assert_allclose(pts[-1], R0, atol=1e-14)
    assert c.position(7.5)[1] > R0[1] + 0.19  # quarter turn: counter-clockwise, +y side
    for t in (0.0, 3.3, 17.1):  # velocity is the derivative of position
        h = 1e-6
        np.testing.assert_allclose(
            c.velocity(t),
            (c.position(t + h) - c.position(t - h)) / (2 * h) if t else (c.position(h) - c.position(0)) / h,
            atol=1e-7,
        )
    np.testing.assert_array_equal(c.velocity(31.0), 0.0)
    np.testing.assert_allclose(c.position(40.0), R0, atol=1e-14)


def test_square_corners_speed_and_plane() -> None:
    s = square(R0, side=0.2, duration=30.0)
    corners = [R0, R0 - [0.2, 0, 0], R0 - [0.2, 0.2, 0], R0 - [0, 0.2, 0], R0]
    for i, corner in enumerate(corners):
        np.testing.assert_allclose(s.position(7.5 * i), corner, atol=1e-15)
    for t in np.linspace(0.01, 29.99, 50):
        assert np.linalg.norm(s.velocity(t)) == pytest.approx(0.8 / 30.0)
        assert s.position(t)[2] == R0[2]
    with pytest.raises(ftik.InvalidInput, match="direction"):
        square(R0, directions=("-x", "-y", "+x", "up"))


def test_polyline_and_callable_paths() -> None:
    p = Polyline(np.array([R0, R0 + [0.1, 0, 0], R0 + [0.1, 0.1, 0]]), duration=2.0)
    np.testing.assert_allclose(p.position(1.0), R0 + [0.1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(p.velocity(0.5), [0.1, 0, 0])
    c = CallablePath(lambda t: R0 + [0.01 * t, 0, 0], duration=1.0)
    np.testing.assert_allclose(c.velocity(0.5), [0.01, 0, 0], atol=1e-9)
    with pytest.raises(ftik.InvalidInput, match="at least 2 vertices"):
        Polyline(np.array([R0]), 1.0)
    with pytest.raises(ftik.InvalidInput, match="non-finite"):
        CallablePath(lambda t: [np.nan, 0, 0], 1.0)
    with pytest.raises(ftik.InvalidInput, match="duration"):
        Circle(R0, duration=0.0)
    with pytest.raises(ftik.InvalidInput, match="plane"):
        Circle(R0, plane="xz")


def test_fault_schedule(iiwa: ftik.Robot) -> None:
    sched = FaultSchedule(
        [JointLock("joint3", 5.0), LossOfEffectiveness("joint2", 2.0, factor=0.5), JointLock(6, 0.0)], iiwa
    )
    assert sched.locked(0.0) == [6]
    assert sched.locked(5.0) == [2, 6]
    np.testing.assert_array_equal(sched.effectiveness(3.0, 7), [1, 0.5, 1, 1, 1, 1, 0])
    np.testing.assert_array_equal(sched.actual_velocity(6.0, np.ones(7)), [1, 0.5, 0, 1, 1, 1, 0])
    assert sched.to_list()[0] == {"joint": "joint7", "kind": "lock", "time_s": 0.0}
    assert sched.to_list()[1]["factor"] == 0.5
    with pytest.raises(ftik.InvalidInput, match="unknown joint"):
        FaultSchedule([JointLock("joint9", 1.0)], iiwa)
    with pytest.raises(ftik.InvalidInput, match="fault time"):
        JointLock("joint1", -1.0)
    with pytest.raises(ftik.InvalidInput, match="fault time"):
        JointLock("joint1", float("nan"))
    with pytest.raises(ftik.InvalidInput, match="factor"):
        LossOfEffectiveness("joint1", 1.0, factor=1.5)


BAD_OPTIONS = [
    ("joint", lambda r: ftik.JointLock(3.5, 1.0)),
    ("joint", lambda r: ftik.JointLock(True, 1.0)),
    ("joint", lambda r: ftik.JointLock(-1, 1.0)),
    ("fault time", lambda r: ftik.JointLock("joint3", True)),
    ("factor", lambda r: ftik.LossOfEffectiveness("joint2", 1.0, factor=True)),
    ("ccw", lambda r: ftik.Circle(np.zeros(3), ccw="yes")),
    ("turns", lambda r: ftik.Circle(np.zeros(3), turns=1.5)),
    ("directions", lambda r: ftik.square(np.zeros(3), directions="-x-y")),
    ("square edge", lambda r: ftik.square(np.zeros(3), directions=(1, 2, 3, 4))),
    ("func", lambda r: ftik.CallablePath(3.0, 1.0)),
    ("dfunc", lambda r: ftik.CallablePath(lambda t: np.zeros(3), 1.0, dfunc=5)),
    ("robot", lambda r: ftik.QPController("iiwa7")),
    ("solver", lambda r: ftik.QPController(r, 3)),
    ("solver options", lambda r: ftik.QPController(r, ftik.Solver("exact"), tol=1e-9)),
    ("weights", lambda r: ftik.QPController(r, weights=1.0)),
    ("weight", lambda r: ftik.QPController(r, weights=(1.0, -1.0))),
    ("accel_limit", lambda r: ftik.QPController(r, accel_limit="fast")),
    ("accel_limit", lambda r: ftik.QPController(r, accel_limit=[1.0, 2.0])),
    ("beta", lambda r: ftik.QPController(r, beta=float("nan"))),
    ("kp", lambda r: ftik.QPController(r, kp=0.0)),
    ("max_iter", lambda r: ftik.QPController(r, "exact", max_iter=2.5)),
    ("tol", lambda r: ftik.QPController(r, "pdnn", tol=-1.0)),
]


@pytest.mark.parametrize(("name", "make"), BAD_OPTIONS, ids=[f"{n}-{i}" for i, (n, _) in enumerate(BAD_OPTIONS)])
def test_bad_options_are_named(iiwa: ftik.Robot, name: str, make: object) -> None:
    """Every public constructor checks its options' types and ranges, naming the option."""
    with pytest.raises(ftik.InvalidInput, match=name.split()[0]):
        make(iiwa)  # type: ignore[operator]
