"""The collision scenarios end to end: the rows keep the safety distance on every tick of a
30 s run with a joint locked, the task gives way only where it must, and without the rows the
arm does hit what the scenario puts in its way. Clearances are checked twice: the run's own
record (ftik.collision.clearance on its joint angles) on every tick, and, at the closest ticks
and random ones, a pure-numpy reference on Pinocchio's frame placements (tests/collision_reference.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import ftik
from ftik.collision.shapes import Box, Sphere
from ftik.scenarios import get_scenario
from tests import collision_reference as ref

SAFETY = 0.01  # the controller's default safety distance d_s [m]
SLACK = 1e-4  # the acceptance margin below d_s [m]


def run(name: str, solver: str = "pdnn", **options: object) -> ftik.Trajectory:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
        return ftik.run_scenario(name, solver, **options)  # type: ignore[arg-type]


def reference_clearance(robot: ftik.Robot, q: np.ndarray, name: str) -> float:
    """The smallest distance over the scenario's pairs at ``q``, by the numpy reference."""
    sc = get_scenario(name)
    caps = ref.world_capsules(robot, q)
    best = np.inf
    for a, b, r in caps:
        for obs in sc.obstacles:
            if isinstance(obs, Sphere):
                d = ref.point_segment(obs.center, a, b) - r - obs.radius
            else:
                assert isinstance(obs, Box)
                rot = np.eye(3) if obs.rotation is None else obs.rotation
                d = ref.segment_box(a, b, obs.center, rot, obs.half_extents) - r
            best = min(best, d)
    if sc.self_collision:
        for i, j in robot.self_collision_pairs:
            (a1, b1, r1), (a2, b2, r2) = caps[i], caps[j]
            best = min(best, ref.segment_segment(a1, b1, a2, b2) - r1 - r2)
    return float(best)


def check_clearance(traj: ftik.Trajectory, name: str, robot: ftik.Robot) -> None:
    clear = traj.clearance
    assert clear is not None and clear.shape == traj.t.shape
    assert clear.min() >= SAFETY - SLACK, (name, clear.min(), traj.meta["closest_pair"])
    rng = np.random.default_rng(0)
    ticks = np.concatenate([np.argsort(clear)[:8], rng.integers(0, traj.t.size, 8)])
    for k in ticks:
        assert reference_clearance(robot, traj.q[k], name) == pytest.approx(clear[k], abs=1e-6), (name, k)
    summary = traj.summary()
    assert summary["min_clearance_m"] == pytest.approx(clear.min())
    assert "|" in summary["closest_pair"]


def test_table_rows_keep_the_clearance_and_the_path(iiwa: ftik.Robot) -> None:
    """All rows satisfiable: with the paper's box (accel_limit=None) the path is met on every tick
    (error <= 1e-6 m, no fallback) and the wrist stays >= d_s from the table; without the rows it
    enters the table."""
    name = "table-joint2-lock"
    with_rows = run(name, accel_limit=None)
    check_clearance(with_rows, name, iiwa)
    assert with_rows.position_error.max() <= 1e-6
    assert not with_rows.fallback.any()
    assert np.ptp(with_rows.q[with_rows.t >= 5.0, 1]) == 0.0  # the lock holds
    without = run(name, accel_limit=None, obstacles=())
    assert without.clearance is not None and without.clearance.min() < 0.0  # the table is entered
    assert with_rows.meta["closest_pair"].endswith("|table")


def test_table_rows_with_the_arms_limits(iiwa: ftik.Robot) -> None:
    """The default controller (the arm's acceleration and jerk windows) keeps the clearance too."""
    name = "table-joint2-lock"
    traj = run(name, "exact")
    check_clearance(traj, name, iiwa)
    assert traj.position_error[traj.t >= 25.0].max() <= 1e-6


def test_sphere_blocks_the_path_for_a_stretch(iiwa: ftik.Robot) -> None:
    """The swung elbow would enter the ball: the rows hold on every tick, the blocked stretch
    included (reported as blocked, not unreachable), the error stays <= 0.07 m and the path is
    tracked again over the last second."""
    name = "sphere-joint2-lock"
    traj = run(name, accel_limit=None)
    check_clearance(traj, name, iiwa)
    err = traj.position_error
    assert err.max() <= 0.07
    assert err[traj.t >= traj.t[-1] - 1.0].max() <= 1e-6
    blocked = traj.status == "blocked"
    assert blocked.sum() > 100 and np.all(traj.t[blocked] > 5.0)
    assert not np.any(traj.status == "infeasible")  # the box alone could meet the path
    without = run(name, accel_limit=None, obstacles=())
    assert without.clearance is not None and without.clearance.min() < 0.0


def test_self_collision_rows_on_the_panda() -> None:
    """The panda's hand would swing into its shoulder after the lock; the self-collision rows
    keep every watched pair >= d_s apart and the path is still met."""
    name = "self-panda-joint2-lock"
    robot = ftik.load_robot("panda")
    traj = run(name, accel_limit=None)
    assert traj.meta["self_collision"] is True
    check_clearance(traj, name, robot)
    assert traj.position_error.max() <= 1e-6
    without = run(name, accel_limit=None, self_collision=False)
    assert without.clearance is not None and without.clearance.min() < 0.0
