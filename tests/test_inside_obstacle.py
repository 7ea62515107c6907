"""An arm inside an obstacle (a moved obstacle, a perception error, a start in contact): random
penetrating states, with and without a locked joint, through pdnn and exact. The box and the
rows need not meet; the tick must still give a finite command whose violation of the rows is the
least the tick's box allows (against an independent reference: scipy's L-BFGS-B on the same
rows and box), a status that is not "failed", and a bounded amount of work (the inner
iterations the tick reports, not a time)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

import ftik
from ftik.collision.shapes import Sphere
from ftik.scenarios import get_scenario
from tests import collision_reference as ref

DT = 0.02  # a long period, so that the degraded mode's acceleration window leaves room to move [s]
#: The work of one tick: the QP's inner iterations and the least violation's Newton steps, added
#: (``Step.iterations`` with rows). Measured: at most 17 here, 39 on the 30 001 ticks of
#: benchmarks/collision_tick.py's replay inside the ball; one capped inner solve alone is 100
#: (exact) or 200 (pdnn).
WORK_BOUND = 60
CASES = 10


def penetrating_scene(robot: ftik.Robot, rng: np.random.Generator) -> tuple[np.ndarray, list[Sphere], float]:
    """A random configuration and 1-3 balls, each centred inside one of the arm's moving capsules
    (so each is entered by 5-100 % of its radius): ``(q, balls, deepest signed distance [m])``."""
    q = rng.uniform(robot.q_min + 0.3, robot.q_max - 0.3)
    segs = ref.world_capsules(robot, q)
    balls, deepest = [], 0.0
    for k in rng.choice(np.arange(1, len(segs)), size=rng.integers(1, 4), replace=False):
        a, b, r_cap = segs[k]
        radius = rng.uniform(0.03, 0.08)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        gap = rng.uniform(0.0, 0.95) * (r_cap + radius)  # centre's distance from the segment
        centre = a + rng.uniform(0.0, 1.0) * (b - a) + gap * direction
        balls.append(Sphere(centre, radius))
        deepest = min(deepest, gap - r_cap - radius)
    return q, balls, deepest


def least_violation_reference(g: np.ndarray, h: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """min 1/2 |(G u - h)_+|^2 over the box, by scipy (a different method from ftik's)."""

    def fun(u: np.ndarray) -> tuple[float, np.ndarray]:
        r = np.maximum(g @ u - h, 0.0)
        return 0.5 * float(r @ r), g.T @ r

    best = np.inf
    for start in (np.clip(np.zeros(lo.size), lo, hi), 0.5 * (lo + hi)):
        res = minimize(fun, start, jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True)),
                       options={"ftol": 1e-16, "gtol": 1e-14, "maxiter": 5000})  # fmt: skip
        best = min(best, float(res.fun))
    return best


def degraded_box(robot: ftik.Robot, qp: ftik.FaultSetQP) -> tuple[np.ndarray, np.ndarray]:
    """The smooth degraded mode's box on a first tick from rest: the QP's box with the robot's
    acceleration and jerk windows around ``u_prev = u_prev2 = 0``."""
    half = np.minimum(robot.qdd_max * DT, robot.qddd_max * DT * DT)
    lo, hi = np.maximum(qp.lower, -half), np.minimum(qp.upper, half)
    return np.minimum(lo, hi), hi


@pytest.mark.parametrize("degraded", ["smooth", "least-squares"])
@pytest.mark.parametrize("solver", ["pdnn", "exact"])
def test_a_tick_inside_an_obstacle_is_bounded(iiwa: ftik.Robot, solver: str, degraded: str) -> None:
    rng = np.random.default_rng(31)
    statuses = []
    for case in range(CASES):
        q, balls, deepest = penetrating_scene(iiwa, rng)
        locked = [] if case % 2 == 0 else [int(rng.integers(0, iiwa.nq))]
        known = ftik.known_faults(None, iiwa.nq, locked)
        ctrl = ftik.QPController(iiwa, solver, obstacles=balls, accel_limit=None, degraded=degraded)
        ctrl.reset(get_scenario("table-joint2-lock").path(iiwa.position(q)), DT, q)
        step = ctrl.step(q, 0.0, known)
        where = (case, locked, deepest, step.status)
        assert step.columns is not None and step.columns["clearance"] <= deepest + 1e-9 < 0.0, where  # inside
        assert np.all(np.isfinite(step.command)), where
        assert step.status in ("optimal", "blocked", "infeasible"), where
        assert 0 <= step.iterations <= WORK_BOUND, (where, step.iterations)
        qp = step.qp
        assert qp.p > 0
        u = step.command
        lo, hi = degraded_box(iiwa, qp) if degraded == "smooth" and step.status != "optimal" else (qp.lower, qp.upper)
        assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9), where
        violation = np.maximum(qp.G @ u - qp.h, 0.0)
        reference = least_violation_reference(qp.G, qp.h, lo, hi)
        # the least violation, up to the task's pull on it (TASK_WEIGHT 1e-8, ftik.solvers.violation)
        assert 0.5 * violation @ violation <= reference + 1e-8 * (1.0 + np.sqrt(reference)), (where, reference)
        statuses.append(step.status)
    assert "blocked" in statuses  # the draw does put the arm where the rows cannot hold
