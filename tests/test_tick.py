"""The one compiled tick (ftik.solvers.tick) against the same tick built and solved piece by piece
through the public API, for every controller configuration: same QP bit for bit where the
operations are the same, same answer, shared warm start, lazy results."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ftik
from ftik.controllers.qp import TickStep
from ftik.faults import known_faults
from ftik.qp import FaultSetQP, fault_box
from ftik.solvers.tick.layouts import State
from tests.conftest import THETA0


def _piecewise(robot: ftik.Robot, solver: ftik.Solver, path: ftik.Circle, q: np.ndarray, t: float, dt: float,
               known: ftik.faults.KnownFaults, beta: float) -> tuple[FaultSetQP, ftik.Solution]:  # fmt: skip
    """The paper's tick written out with the public API: FK + J, target (r_d(t+dt) - r)/dt, box."""
    pos, jac = robot.kinematics(q)
    lower, upper = fault_box(robot, q, known, beta)
    qp = FaultSetQP(jac, (path.position(t + dt) - pos) / dt, lower, upper)
    return qp, solver.solve(qp)


@pytest.mark.parametrize("name", ["pdnn", "exact", "daqp-native"])
def test_fused_tick_is_the_piecewise_tick(iiwa: ftik.Robot, name: str) -> None:
    """pdnn and exact: one compiled tick; daqp-native (no kernel): the QP built by the same
    compiled stages, the library called, its answer settled by the same compiled policy."""
    dt, beta = 1e-3, 2.0
    path = ftik.Circle(iiwa.position(THETA0), radius=0.2, duration=30.0)
    ctrl = ftik.QPController(iiwa, name, beta=beta, dt=dt, accel_limit=None)  # the paper's box
    fused = name != "daqp-native"
    assert (ctrl.solver.kernel is not None) == fused
    ctrl.reset(path, dt, THETA0)
    ref_solver = ftik.Solver(name)
    rng = np.random.default_rng(3)
    q = THETA0.copy()
    locked = known_faults(None, 7, ())
    lock3 = known_faults(None, 7, (2,))
    for k in range(400):
        t = k * dt
        known = locked if k < 200 else lock3
        step = ctrl.step(q, t, known)
        qp, sol = _piecewise(iiwa, ref_solver, path, q, t, dt, known, beta)
        assert isinstance(step, TickStep) and step.status == "optimal", k
        assert step.qp is not None and step.solution is not None
        ticked = (step.qp.jacobian, step.qp.target_velocity, step.qp.lower, step.qp.upper, step.position)
        built = (qp.jacobian, qp.target_velocity, qp.lower, qp.upper, iiwa.position(q))
        for a, b in zip(ticked, built, strict=True):
            np.testing.assert_array_equal(a, b)  # bitwise: the same floating-point operations
        np.testing.assert_allclose(step.command, sol.x, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(step.solution.x, step.command)  # no weakened joint: the command is u
        assert step.solution.found and not step.solution.fallback
        assert step.solution.equality_residual == pytest.approx(qp.equality_residual(step.command), abs=1e-15)
        assert step.iterations == (sol.iterations if sol.iterations is not None else -1)
        if k >= 200:
            assert step.command[2] == 0.0  # the locked joint does not move
        q = q + dt * step.command + 1e-6 * rng.standard_normal(7)  # off the recorded states
    held = State.HELD_M.get(ctrl._state)
    assert held == (3 if fused or name == "daqp-native" else 0)  # the last checked optimum is held
    assert ctrl.solver.states.get(3, 7) is ctrl._state  # one warm start, shared by ticks and Solver.solve


def test_fused_step_results_are_fresh_and_replaceable(iiwa: ftik.Robot) -> None:
    path = ftik.Circle(iiwa.position(THETA0), radius=0.2, duration=30.0)
    ctrl = ftik.QPController(iiwa, "pdnn")
    ctrl.reset(path, 1e-3, THETA0)
    none = known_faults(None, 7, ())
    a = ctrl.step(THETA0, 0.0, none)
    b = ctrl.step(THETA0, 1e-3, none)
    assert not np.shares_memory(a.command, b.command)  # a recorded tick keeps its own arrays
    c = dataclasses.replace(a, command=np.zeros(7))
    assert c.qp is a.qp and c.solution is a.solution and not c.command.any()
    off = ctrl.step(THETA0, 0.0123456, none)  # off the tick grid: the target is computed on the spot
    assert off.qp is not None
    np.testing.assert_array_equal(
        off.qp.target_velocity, (path.position(0.0123456 + 1e-3) - iiwa.position(THETA0)) / 1e-3
    )


@pytest.mark.parametrize("options", [{}, {"task": "pose"}, {"accel_limit": None}])
def test_a_step_records_what_its_fields_read(iiwa: ftik.Robot, options: dict[str, object]) -> None:
    """``Step.recorded()`` (what ftik.simulate keeps of each tick, read in one call) is the
    step's fields; a field assigned first is the value assigned; a pickled or copied step or
    solution is the plain dataclass with the same fields."""
    import copy
    import pickle

    path = ftik.Circle(iiwa.position(THETA0), radius=0.2, duration=30.0)
    ctrl = ftik.QPController(iiwa, "pdnn", **options)  # type: ignore[arg-type]
    ctrl.reset(path, 1e-3, THETA0)
    none, locked = known_faults(None, 7, ()), known_faults(None, 7, (0, 1, 2, 3, 4, 5))
    for k, known in enumerate([none, none, locked, locked]):
        fresh, read = ctrl.step(THETA0, k * 1e-3, known), None
        got = fresh.recorded()
        fields = (fresh.position, fresh.status, fresh.fallback, fresh.iterations, fresh.columns)
        np.testing.assert_array_equal(got[0], fields[0])
        assert got[1:] == fields[1:] and fresh.recorded()[1:] == fields[1:]
        assert got[2] == (got[1] == "infeasible") and (known is none or got[1] == "infeasible")
        assert (got[4] is not None) == (options.get("accel_limit", "robot") is not None or "task" in options)
        read = ctrl.step(THETA0, k * 1e-3, known)
        read.status, read.columns = "mine", {"x": 1.0}
        assert read.recorded()[1] == "mine" and read.recorded()[4] == {"x": 1.0}
        for clone in (pickle.loads(pickle.dumps(fresh)), copy.copy(fresh)):
            assert type(clone) is ftik.Step and not isinstance(clone, TickStep)
            np.testing.assert_array_equal(clone.command, fresh.command)
            assert (clone.status, clone.fallback, clone.iterations, clone.columns) == fields[1:]
        sol = fresh.solution
        assert sol is not None
        plain = pickle.loads(pickle.dumps(sol))
        assert type(plain) is ftik.Solution
        assert (plain.status, plain.equality_residual, plain.iterations, sorted(plain.info)) == (
            sol.status, sol.equality_residual, sol.iterations, sorted(sol.info))
        np.testing.assert_array_equal(plain.x, sol.x)


def test_fused_infeasible_tick_goes_to_the_fallback(iiwa: ftik.Robot) -> None:
    path = ftik.Circle(iiwa.position(THETA0), radius=0.2, duration=30.0)
    ctrl = ftik.QPController(iiwa, "pdnn", degraded="least-squares", accel_limit=None)  # the box alone
    ctrl.reset(path, 1e-3, THETA0)
    all_but_one = known_faults(None, 7, (0, 1, 2, 3, 4, 5))  # one free joint cannot follow the path
    step = ctrl.step(THETA0, 0.0, all_but_one)
    assert step.status == "infeasible" and step.fallback and step.solution is not None
    assert np.all(step.command[:6] == 0.0)
    assert State.HELD_M.get(ctrl._state) == 0  # an infeasible tick drops the warm start


def test_an_infeasible_stretch_is_the_fallback_alone_and_ends_when_feasible(iiwa: ftik.Robot) -> None:
    from ftik.solvers.fallback import least_squares_motion

    path = ftik.Circle(iiwa.position(THETA0), radius=0.2, duration=30.0)
    ctrl = ftik.QPController(iiwa, "pdnn", degraded="least-squares", accel_limit=None)  # the box alone
    ctrl.reset(path, 1e-3, THETA0)
    all_but_one, none = known_faults(None, 7, (0, 1, 2, 3, 4, 5)), known_faults(None, 7, ())
    first = ctrl.step(THETA0, 0.0, all_but_one)
    second = ctrl.step(THETA0, 1e-3, all_but_one)
    assert first.solution is not None and second.solution is not None and second.qp is not None
    assert first.solution.raw_status == "infeasible"  # certified by the backend
    assert second.solution.raw_status == "skipped" and second.status == "infeasible" and second.fallback
    u_ls, shortfall = least_squares_motion(second.qp)  # cold, through the public function
    np.testing.assert_allclose(second.command, u_ls, rtol=0, atol=1e-12)
    assert second.solution.info["shortfall"] == pytest.approx(shortfall, rel=1e-9)
    again = ctrl.step(THETA0, 2e-3, none)  # reachable again: the backend solves it
    assert again.status == "optimal" and again.solution is not None and again.solution.raw_status == "optimal"
    ref = ftik.Solver("exact").solve(again.qp)
    np.testing.assert_allclose(again.command, ref.x, rtol=0, atol=1e-6)


def test_a_pickled_controller_ticks_as_the_original(iiwa: ftik.Robot) -> None:
    """Its views into Pinocchio's data and into its own target array are rebuilt on unpickling
    (pickled copies of views would go stale: silently wrong commands)."""
    import copy
    import pickle

    path = ftik.Circle(iiwa.position(THETA0), radius=0.2, duration=30.0)
    none = known_faults(None, 7, ())
    ctrl = ftik.QPController(iiwa, "pdnn")
    ctrl.reset(path, 1e-3, THETA0)
    ctrl.step(THETA0, 0.0, none)
    clones = [pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)]
    q = THETA0 + 0.01
    for k in range(1, 1100):  # past one block of sampled targets (SAMPLE_AHEAD = 1024)
        a = ctrl.step(q, k * 1e-3, none)
        for clone in clones:
            np.testing.assert_array_equal(clone.step(q, k * 1e-3, none).command, a.command)
        q = q + 1e-3 * a.command


@pytest.mark.parametrize("name", ["exact", "pdnn"])
def test_each_qp_shape_has_its_own_state_and_the_options_stay(name: str) -> None:
    """A solver keeps one state per QP shape: a QP of another shape starts cold (its multiplier
    never lands in another shape's state) and the backend's options are untouched."""
    rng = np.random.default_rng(0)
    solver = ftik.Solver(name)
    seen = {}
    for m in (7, 3, 9, 7):
        jac = rng.standard_normal((m, 12))
        qp = FaultSetQP(jac, 0.1 * rng.standard_normal(m), -5.0 * np.ones(12), 5.0 * np.ones(12))
        sol = solver.solve(qp)
        assert sol.status == "optimal" and sol.equality_residual < 1e-9
        state = solver.states.get(m, 12)
        assert State.HELD_M.get(state) == m and State.LAMBDA.view(state).shape == (m,)
        np.testing.assert_array_equal(State.OPTIONS.view(state), solver.kernel.options)
        assert seen.setdefault(m, state) is state
