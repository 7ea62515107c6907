"""The mink baseline (ftik.controllers.mink): the fault-set task through mink's own limits and
DofFreezingTask, its answers checked by ftik, and its rows in ftik bench. Skipped, with the
reason, without the physics extra."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import ftik
from ftik.controllers.mink import BOX_TOL, MinkController, MinkIK, check_answer, mink_available
from ftik.faults import known_faults
from ftik.tools import bench

pytestmark = pytest.mark.skipif(not mink_available(), reason='mink not installed (pip install "ftik[physics]")')

THETA0 = ftik.scenarios.THETA0


@pytest.fixture(scope="module")
def robot() -> ftik.Robot:
    return ftik.load_robot("iiwa7")


def locked(n: int, joints: list[int]) -> ftik.KnownFaults:
    return ftik.known_faults(None, n, joints)


def test_make_controller_builds_mink_on_the_robots_mujoco_model(robot: ftik.Robot) -> None:
    ctrl = ftik.make_controller("mink", robot)
    assert isinstance(ctrl, MinkController) and ctrl.name == "mink"
    model = ctrl.ik.physics.model
    assert model.nu == 0 and model.neq == 0  # the plant's model without its drives and brakes
    assert ctrl.tolerances["qp_solver"] == "daqp" and ctrl.tolerances["primal_tol"] == 1e-12
    with pytest.raises(ftik.InvalidInput, match="tracks position only"):
        ftik.run_scenario("circle-6d", "mink", duration=0.01)


def test_mink_solves_the_fault_set_problem(robot: ftik.Robot) -> None:
    """On a reachable tick with joints 3 and 7 locked: locks held exactly, inside ftik's box, and
    the minimum-norm motion of (6) up to the soft task's bias."""
    ik = MinkIK(robot, dt=1e-3)
    known = locked(7, [2, 6])
    q = THETA0.copy()
    target = robot.position(q) + np.array([1e-5, -2e-5, 1e-5])
    ik.update(q, target, known)
    lower, upper = ftik.fault_box(robot, q, known, 2.0)
    u = ik.solve(lower, upper, known.mask)
    assert u is not None and np.max(np.abs(u[[2, 6]])) < 1e-12
    qp = ftik.FaultSetQP(robot.jacobian(q), (target - robot.position(q)) / 1e-3, lower, upper)
    exact = ftik.solve(qp, solver="exact").x
    np.testing.assert_allclose(u, exact, atol=1e-6)
    np.testing.assert_array_equal(ik.bare(), u)  # the check adds nothing to an accepted answer


def test_mink_limits_are_ftiks_box(robot: ftik.Robot) -> None:
    """Near a position limit and against the velocity limits, mink's own ConfigurationLimit (gain
    beta dt) and VelocityLimit give ftik's box: the answer equals exact's on it."""
    q = THETA0.copy()
    q[3] = robot.q_min[3] + 0.004  # joint 4 close to its limit: beta (q_min - q) = -8 mrad/s binds
    ik = MinkIK(robot, dt=1e-3)
    known = locked(7, [6])
    r = robot.position(q)
    target = r + 1e-3 * robot.jacobian(q) @ np.array([0.3, -0.2, 0.5, -0.5, 0.4, 0.5, 0.0])
    ik.update(q, target, known)
    lower, upper = ftik.fault_box(robot, q, known, 2.0)
    u = ik.solve(lower, upper, known.mask)
    assert u is not None
    exact = ftik.solve(ftik.FaultSetQP(robot.jacobian(q), (target - r) / 1e-3, lower, upper), solver="exact")
    assert exact.bound_violation == 0.0 and np.isclose(exact.x[3], lower[3])  # the bound is active
    np.testing.assert_allclose(u, exact.x, atol=1e-6)


def test_weakened_joints_get_scaled_velocity_limits(robot: ftik.Robot) -> None:
    ik = MinkIK(robot, dt=1e-3)
    eff = np.ones(7)
    eff[0] = 0.001
    state = ftik.FaultSchedule([ftik.LossOfEffectiveness("joint1", 0.0, factor=0.001)], robot).state(0.0, 7)
    known = known_faults(state, 7)
    q = THETA0.copy()
    target = robot.position(q) + 1e-3 * robot.jacobian(q) @ np.full(7, 0.5)
    ik.update(q, target, known)
    lower, upper = ftik.fault_box(robot, q, known, 2.0)
    u = ik.solve(lower, upper, known.mask)
    assert u is not None and abs(u[0]) <= robot.qd_max[0] * 0.001 + BOX_TOL


def test_check_answer_rejects_what_ftik_would_not_accept() -> None:
    lo, hi = -np.ones(3), np.ones(3)
    lk = np.array([False, False, True])
    lo[2] = hi[2] = 0.0
    assert check_answer(np.array([0.5, -1.0, 0.0]), lo, hi, lk)
    assert check_answer(np.array([1.0 + 0.5 * BOX_TOL, 0.0, 0.0]), lo, hi, lk)
    for bad in ([np.nan, 0.0, 0.0], [1.0 + 2 * BOX_TOL, 0.0, 0.0], [0.0, 0.0, 2 * BOX_TOL], [0.0, -np.inf, 0.0]):
        assert not check_answer(np.array(bad), lo, hi, lk)
    assert not check_answer(None, lo, hi, lk) and not check_answer(np.zeros(2), lo, hi, lk)


def test_an_infeasible_tick_is_failed_not_trusted(robot: ftik.Robot) -> None:
    """A locked joint past its position limit: mink's ConfigurationLimit asks it to move back, its
    DofFreezingTask to stay, so the QP is infeasible. Whatever DAQP answers (found=False, or
    found=True with a residual, daqp issue 82), the tick is failed and the arm is told to hold."""
    ctrl = MinkController(robot)
    path = ftik.Circle(robot.position(THETA0), 0.2, 30.0)
    ctrl.reset(path, 1e-3, THETA0)
    q = THETA0.copy()
    q[2] = robot.q_max[2] + 0.01
    step = ctrl.step(q, 0.0, locked(7, [2]))
    assert step.status == "failed" and not step.fallback
    np.testing.assert_array_equal(step.command, np.zeros(7))
    ok = ctrl.step(THETA0.copy(), 0.0, locked(7, [2]))
    assert ok.status == "optimal" and not ok.fallback


def test_a_wrong_found_answer_is_rejected(robot: ftik.Robot, monkeypatch: pytest.MonkeyPatch) -> None:
    """The answer DAQP gave in daqp issue 82 (found=True, constraints off by 7.5e-5): rejected."""
    ctrl = MinkController(robot)
    ctrl.reset(ftik.Circle(robot.position(THETA0), 0.2, 30.0), 1e-3, THETA0)
    good = ctrl.step(THETA0.copy(), 0.0, locked(7, [2]))
    wrong = np.array(good.command)
    wrong[2] = 7.5e-5 / 1e-3  # the locked joint moves by 7.5e-5 rad in the tick
    monkeypatch.setattr(ctrl.ik, "bare", lambda: wrong)
    step = ctrl.step(THETA0.copy(), 0.0, locked(7, [2]))
    assert step.status == "failed"
    np.testing.assert_array_equal(step.command, np.zeros(7))


def test_an_unreachable_target_is_a_fallback_tick(robot: ftik.Robot) -> None:
    ctrl = MinkController(robot)
    q = THETA0.copy()
    far = ftik.CallablePath(lambda t: robot.position(q) + np.array([0.5, 0.0, 0.0]) * min(1.0, t / 1e-3), 1.0)
    ctrl.reset(far, 1e-3, q)
    step = ctrl.step(q, 0.0, locked(7, []))
    assert step.status == "infeasible" and step.fallback  # 500 m/s asked: mink's least-squares motion
    assert step.qp is not None and step.qp.bound_violation(step.command) <= BOX_TOL


def test_mink_closes_the_loop_on_paper_circle(robot: ftik.Robot) -> None:
    traj = ftik.run_scenario("paper-circle", "mink", duration=0.6)
    s = traj.summary()
    assert s["max_position_error_m"] < 1e-6 and s["fallback_ticks"] == 0 and s["failed_ticks"] == 0
    np.testing.assert_array_equal(traj.q[:, 6], THETA0[6])  # joint 7 locked from 0 s: frozen exactly


def test_bench_runs_mink_beside_pink_with_its_bare_call() -> None:
    result = bench.run_bench("paper-circle", ["exact", "mink"], repeat=1, duration=0.05)
    mink = result.record("mink")
    assert mink.error is None and mink.failures == 0 and mink.kind == "baseline"
    assert mink.max_deviation_from_exact is not None and mink.max_deviation_from_exact < 1e-6
    assert mink.max_locked_velocity is not None and mink.max_locked_velocity < 1e-12
    assert mink.bare_call == "mink.solve_ik" and mink.bare_failures == 0
    assert mink.median_bare_us is not None and mink.bare_overhead is not None and mink.bare_overhead > 0
    assert mink.median_tick_us is not None and mink.max_position_error_m is not None
    assert mink.max_position_error_m < 1e-6
    assert "mink_tick_over_fastest_tick" in result.ratios and "mink_solve_ik_over_fastest_tick" in result.ratios
    assert "mink tick (MinkController.step) / fastest ftik tick" in bench.markdown_table(result)
    assert "mink" in bench.BENCH_CONTROLLERS and "mink" in bench.default_solvers()


def test_bench_skips_mink_with_the_extra_when_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins
    import sys

    real_import = builtins.__import__

    def no_mink(name: str, globals: object = None, locals: object = None, fromlist: object = (),
                level: int = 0) -> object:
        if level == 0 and name.split(".")[0] == "mink":
            raise ImportError("no mink")
        return real_import(name, globals, locals, fromlist, level)  # type: ignore[arg-type]

    monkeypatch.setattr(builtins, "__import__", no_mink)
    monkeypatch.delitem(sys.modules, "mink", raising=False)
    result = bench.run_bench("paper-circle", ["exact", "mink"], repeat=1, duration=0.02)
    assert [r.solver for r in result.records] == ["exact"]
    assert result.skipped and 'pip install "ftik[physics]"' in result.skipped[0]["reason"]


# --- the scene through mink's own CollisionAvoidanceLimit --------------------------------------


def _sphere_at(robot: ftik.Robot, q: np.ndarray, centre: np.ndarray, distance: float) -> ftik.Sphere:
    """A sphere about ``centre`` [m] whose clearance to the arm at ``q`` is ``distance`` [m]
    (ftik's clearance of a small probe sphere, its radius then grown by the difference)."""
    probe = 0.005
    d0 = float(ftik.collision.clearance(robot, q, [ftik.Sphere(centre, probe)], self_collision=False)[0][0])
    assert d0 > distance - probe, "the centre is too close to the arm for this distance"
    return ftik.Sphere(centre, probe + d0 - distance, name="ball")


def _mink_rows(ik: MinkIK, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """mink's collision rows at ``q`` as rows of ``G u <= h`` in u [rad/s] (mink bounds the step
    ``Δq = u dt``: ``G Δq <= h`` is ``G u <= h / dt``); inactive pairs (``h = inf``) dropped."""
    ik.update(q, ik.robot.position(q), locked(ik.robot.nq, []))
    con = ik.collision_limit.compute_qp_inequalities(ik.configuration, ik.dt)
    keep = np.isfinite(con.h)
    return con.G[keep], con.h[keep] / ik.dt


def test_mink_collision_rows_are_ftiks_damper_outside_the_safety_distance(robot: ftik.Robot) -> None:
    """Random spheres near the elbow, each at a random clearance between d_s and d_i: mink's
    CollisionAvoidanceLimit with gain xi dt^2 / (d_i - d_s) gives the velocity damper's row of
    ftik (build_qp's rows), for random damper parameters and control periods."""
    rng = np.random.default_rng(5)
    for _ in range(6):
        d_s = float(rng.uniform(0.0, 0.02))
        d_i = d_s + float(rng.uniform(0.01, 0.05))
        xi = float(rng.uniform(0.01, 0.2))
        dt = float(rng.choice([1e-3, 2e-3, 1e-2]))
        q = THETA0 + rng.uniform(-0.2, 0.2, 7)
        centre = np.array([0.3, -0.1, 0.65]) + rng.uniform(-0.03, 0.03, 3)
        ball = _sphere_at(robot, q, centre, float(rng.uniform(d_s + 1e-3, d_i - 1e-3)))
        damper = {"safety_distance": d_s, "influence_distance": d_i, "damper_speed": xi}
        ik = MinkIK(robot, dt=dt, obstacles=[ball], **damper)
        g_mink, h_mink = _mink_rows(ik, q)
        qp = ftik.build_qp(robot, q, np.zeros(3), obstacles=[ball], **damper)
        active = np.flatnonzero(np.any(qp.G != 0.0, axis=1))
        assert active.size >= 1 and g_mink.shape[0] == active.size
        for row, h in zip(g_mink, h_mink, strict=True):
            k = active[int(np.argmin([np.abs(row - qp.G[a]).max() for a in active]))]
            np.testing.assert_allclose(row, qp.G[k], atol=1e-9)
            np.testing.assert_allclose(h, qp.h[k], rtol=1e-9, atol=1e-12)


def test_mink_differs_by_design_inside_the_safety_distance(robot: ftik.Robot) -> None:
    """At d_s > d > 0, and penetrating (d < 0), mink's row is ftik's (the same separating
    direction: at d < 0 mink's sign flip undoes the flip of MuJoCo's witness points), but its
    bound is 0 (no approach) where ftik's damper is negative (the pair must move apart)."""
    q = THETA0.copy()
    centre = np.array([0.3, -0.1, 0.65])
    for distance in (0.005, -0.01):
        ball = _sphere_at(robot, q, centre, distance)
        ik = MinkIK(robot, obstacles=[ball])
        g_mink, h_mink = _mink_rows(ik, q)
        qp = ftik.build_qp(robot, q, np.zeros(3), obstacles=[ball])
        k = int(np.flatnonzero(np.any(qp.G != 0.0, axis=1))[0])
        assert g_mink.shape[0] == 1 and h_mink[0] == 0.0  # mink: G u <= 0, no approach
        assert qp.h[k] < 0.0  # ftik: -d' <= h < 0, the pair must move apart
        np.testing.assert_allclose(g_mink[0], qp.G[k], atol=1e-9)


def test_mink_watches_ftiks_pairs_minus_the_parent_child_ones(robot: ftik.Robot) -> None:
    table = ftik.SCENARIOS["table-joint2-lock"].obstacles
    ik = MinkIK(robot, obstacles=table)
    names = ftik.collision.pair_names(robot, table, self_collision=False)
    assert ik.dropped_pairs == ("link1|table",)  # link1's body is the world's child: mink drops it
    assert ik.collision_pairs == tuple(n for n in names if n != "link1|table")
    panda = ftik.load_robot("panda")
    ik = MinkIK(panda, self_collision=True)
    assert ik.collision_pairs == ftik.collision.pair_names(panda, (), self_collision=True) and not ik.dropped_pairs
    ctrl = ftik.make_controller("mink", robot, obstacles=table)
    assert isinstance(ctrl, MinkController) and ctrl.collision_model is not None
    assert ctrl.collision_model.names == MinkIK(robot, obstacles=table).collision_pairs
    assert ctrl.meta()["collision"]["dropped_pairs"] == ["link1|table"]
    with pytest.raises(ftik.InvalidInput, match="influence_distance"):
        MinkIK(robot, obstacles=table, safety_distance=0.05, influence_distance=0.04)
    with pytest.raises(ftik.InvalidInput, match="self_collision"):
        MinkIK(robot, self_collision="yes")


def test_bench_gives_mink_and_the_backends_the_scenarios_scene() -> None:
    sc = ftik.SCENARIOS["table-joint2-lock"]
    assert bench.scene_options(sc, "mink") == {"obstacles": sc.obstacles, "self_collision": False}
    assert bench.scene_options(sc, "exact") == bench.scene_options(sc, "mink")
    assert bench.scene_options(sc, "pink") == {} and bench.scene_options(ftik.SCENARIOS["paper-circle"], "mink") == {}
    result = bench.run_bench("table-joint2-lock", ["exact", "mink"], repeat=1, duration=0.05)
    exact, mink = result.record("exact"), result.record("mink")
    assert exact.collision_pairs == 7 and mink.collision_pairs == 6
    for r in (exact, mink):
        assert r.error is None and r.min_clearance_m is not None and r.min_clearance_m > 0.04
        assert r.max_row_violation == 0.0 and r.active_row_ticks is not None and r.active_row_ticks.ticks == 0
    assert "clearance" in bench.narrow_rows(result)[0][-2]


def test_run_scenario_gives_mink_the_scenarios_scene() -> None:
    """``ftik run table-joint2-lock --solver mink`` runs mink with the table (its own
    CollisionAvoidanceLimit): the swung arm, which without rows enters the table by then, keeps
    d_s. A 5 ms period keeps the 22 s run short; the run without rows is pdnn's, at the same
    period."""
    name, dt, duration = "table-joint2-lock", 0.005, 22.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # "this controller keeps no collision rows"
        traj = ftik.run_scenario(name, "mink", dt=dt, duration=duration)
    assert traj.meta["collision"]["pairs"] == 6  # ftik's 7 minus link1|table (mink's parent-child rule)
    assert traj.clearance is not None and traj.clearance.min() >= 0.01 - 1e-4, traj.clearance.min()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
        without = ftik.run_scenario(name, "pdnn", dt=dt, duration=duration, obstacles=())
    assert without.clearance is not None and without.clearance.min() < 0.0  # the table would be entered
