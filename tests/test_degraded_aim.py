"""The degraded mode's aim and the fallback's verdict at their edges: a target the caps allow is
kept as it is, a capped correction moves towards the target within the speed cap, and a problem
infeasible by a little more than the feasibility tolerance is reported infeasible, by a little
less optimal (the fallback met the task within it)."""

from __future__ import annotations

import numpy as np
import pytest

import ftik
from ftik.faults import known_faults
from ftik.layout import mat
from ftik.problem import Problem
from ftik.solvers.fallback import FEASIBILITY_TOLERANCE
from ftik.solvers.tick.degraded import aim, free_spectrum
from ftik.solvers.tick.layouts import Out

DT = 1e-3


def _tick(robot: ftik.Robot) -> tuple[ftik.QPController, np.ndarray, np.ndarray]:
    q = ftik.scenarios.THETA0.copy()
    ctrl = ftik.QPController(robot, "exact")
    ctrl.reset(ftik.Circle(robot.position(q), radius=0.1, duration=10.0), DT, q)
    step = ctrl.step(q, 0.0, known_faults(None, robot.nq, ()))
    return ctrl, step._out, mat(Out.PROBLEM.view(step._out), Problem.JACOBIAN).copy()


@pytest.mark.parametrize("seed", range(4))
def test_aim_keeps_a_target_within_the_caps_and_caps_one_beyond(iiwa: ftik.Robot, seed: int) -> None:
    """Secant gain 1/dt: an error the caps let close in one tick (|e| <= 2 a dt^2) gives
    ``v = v_ff + e / dt`` exactly; a larger one a correction towards the error, no faster than
    the speed cap."""
    ctrl, out, jac = _tick(iiwa)
    rng = np.random.default_rng(seed)
    lo, hi = np.full(iiwa.nq, -1.0), np.full(iiwa.nq, 1.0)
    ff = rng.normal(size=3) * 0.05
    Out.FEEDFORWARD.view(out)[:] = ff
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    small = 0.5 * 2.0 * ctrl.approach_accel * DT**2 * d  # inside the caps
    Out.ERROR.view(out)[:] = small
    vd = np.empty(3)
    assert aim(ctrl._ctrl, out, vd, free_spectrum(ctrl._ctrl, out, jac, lo, hi))
    np.testing.assert_array_equal(vd, ff + small / DT)
    for size in (1e-3, 5e-2, 0.3):
        Out.ERROR.view(out)[:] = size * d
        assert not aim(ctrl._ctrl, out, vd, free_spectrum(ctrl._ctrl, out, jac, lo, hi))
        c = vd - ff
        assert c @ d > 0.0  # towards the target (the arm can act on it at this pose)
        assert np.linalg.norm(c) <= ctrl.speed_limit * (1 + 1e-12)
        assert np.linalg.norm(c) <= np.sqrt(2.0 * ctrl.approach_accel * size) * (1 + 1e-12)


@pytest.mark.parametrize("solver", ["exact", "pdnn"])
def test_verdict_at_the_feasibility_tolerance(solver: str) -> None:
    """One free joint with box [-1, 1] and the task ``u = v``: ``v = 1 + delta`` is out of reach
    by ``delta``; 20x the tolerance is infeasible (the least-squares answer, u = 1), a twentieth of
    it optimal, both with the shortfall reported."""
    jac = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    lo, hi = np.array([-1.0, 0.0]), np.array([1.0, 0.0])
    tol = FEASIBILITY_TOLERANCE * 2.0  # the verdict's tolerance is relative to 1 + max|v|
    for delta, feasible in ((20.0 * tol, False), (tol / 20.0, True)):
        qp = ftik.FaultSetQP(jac, np.array([1.0 + delta, 0.0, 0.0]), lo, hi)
        sol = ftik.Solver(solver).solve(qp)
        assert bool(sol.feasible) == feasible, (solver, delta, sol.status)
        assert sol.x[0] == pytest.approx(1.0, abs=1e-12)
