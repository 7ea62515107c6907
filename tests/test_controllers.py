"""The controller seam: one plant loop for every controller, one box, one derivation of what the
controller knows, a user-written controller run with faults and the observer."""

from __future__ import annotations

import numpy as np
import pytest

import ftik
from ftik.controllers.pink import pink_available
from ftik.faults import FaultSchedule, JointLock, LossOfEffectiveness, known_faults
from ftik.qp import fault_box
from tests.conftest import THETA0


def numpy_box(robot: ftik.Robot, q: np.ndarray, locked: np.ndarray, scale: np.ndarray, beta: float) -> tuple:
    """The box of docs/design.md, the QP, written out independently of ftik's kernel."""
    vmax = robot.qd_max * scale
    lo = np.maximum(-vmax, np.minimum(vmax, beta * (robot.q_min - q)))
    hi = np.minimum(vmax, np.maximum(-vmax, beta * (robot.q_max - q)))
    lo[locked], hi[locked] = 0.0, 0.0
    return lo, hi


def test_the_one_box_agrees_with_spec_and_with_velocity_bounds(iiwa: ftik.Robot) -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        q = rng.uniform(iiwa.q_min - 0.1, iiwa.q_max + 0.1)  # outside the limits too
        beta = rng.uniform(0.5, 5.0)
        faults = [JointLock(int(j), 0.0) for j in rng.choice(7, rng.integers(0, 3), replace=False)]
        free = [j for j in range(7) if j not in {f.joint for f in faults}]
        faults += [LossOfEffectiveness(int(j), 0.0, factor=float(rng.uniform(0.1, 0.9))) for j in free[:1]]
        known = known_faults(FaultSchedule(faults).state(0.0, 7), 7)
        scale = np.ones(7) if known.effectiveness is None else known.effectiveness
        lo, hi = fault_box(iiwa, q, known, beta)
        want_lo, want_hi = numpy_box(iiwa, q, known.mask, scale, beta)
        np.testing.assert_array_equal(lo, want_lo)
        np.testing.assert_array_equal(hi, want_hi)
        vb = ftik.velocity_bounds(q, iiwa.q_min, iiwa.q_max, iiwa.qd_max, list(known.locked), beta, scale)
        np.testing.assert_array_equal(vb[0], lo)
        np.testing.assert_array_equal(vb[1], hi)
        assert np.all(lo <= hi)


def test_known_faults_combines_schedule_and_observer() -> None:
    sched = FaultSchedule(
        [JointLock(2, 1.0), LossOfEffectiveness(4, 0.0, factor=0.5), LossOfEffectiveness(5, 0.0, 0.0)]
    )
    before = known_faults(sched.state(0.5, 7), 7)
    assert before.locked == (5,)  # zero effectiveness is a lock
    assert before.effectiveness is not None and before.effectiveness[4] == 0.5 and before.effectiveness[5] == 0.0
    after = known_faults(sched.state(1.0, 7), 7, observed=[6])
    assert after.locked == (2, 5, 6) and after.mask.tolist() == [False, False, True, False, False, True, True]
    assert after.effectiveness is not None and after.effectiveness[6] == 0.0  # an observed lock wins
    unaware = known_faults(None, 7, observed=[1])
    assert unaware.locked == (1,) and unaware.effectiveness is None
    with pytest.raises(ValueError):
        after.mask[0] = True  # read-only: shared across ticks


class DampedPinv:
    """A user's controller in a dozen lines: damped least squares on the joints it believes free."""

    def __init__(self, robot: ftik.Robot, damping: float = 1e-8) -> None:
        self.robot, self.damping = robot, damping

    def reset(self, path: ftik.Path, dt: float, q0: np.ndarray) -> None:
        self.path, self.dt = path, dt

    def step(self, q: np.ndarray, t: float, known: ftik.KnownFaults) -> ftik.Step:
        r, jac = self.robot.kinematics(q)
        jac[:, list(known.locked)] = 0.0
        v = (self.path.position(t + self.dt) - r) / self.dt
        return ftik.Step(jac.T @ np.linalg.solve(jac @ jac.T + self.damping * np.eye(3), v), position=r)


def test_user_controller_runs_with_faults_and_the_observer(iiwa: ftik.Robot) -> None:
    path = ftik.Circle(iiwa.position(THETA0), 0.2, 30.0)
    ticks: list[int] = []
    traj = ftik.simulate(
        iiwa,
        path,
        [JointLock("joint2", 0.5)],
        DampedPinv(iiwa),
        duration=1.0,
        q0=THETA0,
        aware=False,
        observer=ftik.FaultObserver(),
        on_tick=lambda k, t, q, known, step: ticks.append(k),
    )
    assert ticks == list(range(traj.t.size))
    assert traj.meta["solver"] == "DampedPinv" and traj.meta["joint_status"]["joint2"] == "faulty"
    assert traj.meta["detection_time_s"]["joint2"] - 0.5 <= 0.03
    after = traj.t >= 0.5
    assert np.ptp(traj.q[after, 1]) == 0.0
    late = traj.t >= 0.6  # once the observer has told the controller, tracking recovers
    assert traj.position_error[late].max() < 1e-5
    assert np.all(np.isfinite(traj.solve_time_s)) and np.all(traj.solve_time_s > 0)


def test_simulate_rejects_what_is_not_a_controller(iiwa: ftik.Robot) -> None:
    path = ftik.Circle(iiwa.position(THETA0))
    with pytest.raises(ftik.InvalidInput, match="reset"):
        ftik.simulate(iiwa, path, None, object(), q0=THETA0, duration=0.01)  # type: ignore[arg-type]
    with pytest.raises(ftik.SolverNotFound, match="other controllers"):
        ftik.simulate(iiwa, path, None, "nope", q0=THETA0, duration=0.01)
    with pytest.raises(ftik.InvalidInput, match="beta"):
        ftik.simulate(iiwa, path, None, ftik.QPController(iiwa, beta=200.0), q0=THETA0, dt=0.01, duration=0.1)


def test_pdnn_ode_runs_through_the_same_loop_with_probing(iiwa: ftik.Robot) -> None:
    """The closed-loop PDNN gets the observer and its probe like every controller (it used to be
    a special branch of simulate that skipped probing)."""
    traj = ftik.run_scenario("paper-detection", "pdnn-ode", duration=0.4, probe=True)
    st = traj.meta["joint_status"]
    assert st["joint3"] == "faulty" and st["joint7"] == "faulty"
    assert np.all(traj.q[:, 2] == THETA0[2]) and np.all(traj.q[:, 6] == THETA0[6])
    assert traj.meta["solver"] == "pdnn-ode" and traj.meta["tolerances"]["gain"] == 50.0 / 1e-4


def test_pdnn_ode_aware_run_moves_the_plant_where_the_network_goes(iiwa: ftik.Robot) -> None:
    """Commanding the tick's mean network velocity through the plant reproduces (10)'s own angles."""
    path = ftik.Circle(iiwa.position(THETA0), 0.2, 30.0)
    faults = [JointLock(2, 0.05), LossOfEffectiveness(1, 0.1, factor=0.5)]
    net = ftik.ClosedLoopPDNN(iiwa, gain=5e5)
    traj = ftik.simulate(iiwa, path, faults, net, duration=0.2, q0=THETA0)
    ref = ftik.ClosedLoopPDNN(iiwa, gain=5e5)
    sched = FaultSchedule(faults, iiwa)
    q, u = THETA0.copy(), np.zeros(7)
    for k in range(traj.t.size - 1):
        t = float(traj.t[k])
        known = sched.known(t, 7)
        lo, hi = fault_box(iiwa, q, ftik.KnownFaults(known.locked, known.mask), 2.0)
        q, u, _ = ref.advance(q, u, t, t + 1e-3, path.position, lo, hi, sched.state(t, 7).effectiveness)
        np.testing.assert_allclose(traj.q[k + 1], q, atol=1e-14, rtol=0)


@pytest.mark.skipif(not pink_available(), reason="pink not installed (pip install pin-pink)")
def test_pink_runs_through_simulate_with_loss_of_effectiveness(iiwa: ftik.Robot) -> None:
    path = ftik.Circle(iiwa.position(THETA0), 0.2, 30.0)
    faults = [JointLock("joint3", 0.1), LossOfEffectiveness("joint2", 0.1, factor=0.5)]
    traj = ftik.simulate(iiwa, path, faults, "pink", duration=0.4, q0=THETA0)
    assert traj.meta["solver"] == "pink" and traj.meta["tolerances"]["qp_solver"] == "quadprog"
    assert np.ptp(traj.q[traj.t >= 0.1, 2]) == 0.0
    # the weakened joint's command is divided back, so the plant delivers what pink planned
    assert traj.position_error.max() < 2e-5


def test_pdnn_ode_reports_infeasible_stretches_like_the_qp_controllers(iiwa: ftik.Robot) -> None:
    """Joint 4 locked makes the circle unreachable (docs/design.md, infeasible ticks): the closed-loop PDNN flags those
    ticks and simulate warns, as for exact."""
    path = ftik.Circle(iiwa.position(THETA0), 0.2, 30.0)
    runs = {}
    for name in ("pdnn-ode", "exact"):
        with pytest.warns(ftik.InfeasibleTicksWarning, match="could not meet the path"):
            runs[name] = ftik.simulate(iiwa, path, [JointLock(3, 0.5)], name, duration=4.0, q0=THETA0, dt=1e-2)
    ode, ex = runs["pdnn-ode"], runs["exact"]
    assert ode.fallback[: 40].sum() == 0 and ode.fallback.sum() > 200
    assert set(ode.status[ode.fallback]) == {"infeasible"}
    # the same stretch as the QP controller's, within a few ticks (the two motions differ)
    assert abs(int(ode.fallback.sum()) - int(ex.fallback.sum())) <= 10
