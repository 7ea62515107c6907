"""The closed-loop PDNN (10) as a stiff ODE: locks, tracking error, the box, the integrator."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ftik
from ftik.controllers.pdnn_ode import ClosedLoopPDNN, warmup

THETA0 = 1.5 * np.array([np.pi / 8, np.pi / 6, 0.0, -np.pi / 3, 0.0, -np.pi / 8, np.pi / 6])
DT = 1e-3
W = 2.0 * math.pi / 30.0  # one turn in 30 s
LOCK3_AT = 1.0  # joint 3 (index 2) locks at 1 s; joint 7 (index 6) at 0 s


def circle(robot: ftik.Robot):  # type: ignore[no-untyped-def]
    centre = robot.position(THETA0) - np.array([0.2, 0.0, 0.0])

    def r_d(t: float) -> np.ndarray:
        return centre + 0.2 * np.array([math.cos(W * t), math.sin(W * t), 0.0])

    def v_d(t: float) -> np.ndarray:
        return 0.2 * W * np.array([-math.sin(W * t), math.cos(W * t), 0.0])

    return r_d, v_d


def box(robot: ftik.Robot, q: np.ndarray, t0: float, faults: dict[int, float]):  # type: ignore[no-untyped-def]
    locked = [j for j, tf in faults.items() if t0 >= tf - 1e-9]
    lo, hi = ftik.velocity_bounds(q, robot.q_min, robot.q_max, robot.qd_max, locked, beta=2.0)
    s = np.ones(robot.nq)
    s[locked] = 0.0
    return lo, hi, s


@dataclass
class Run:
    q: np.ndarray  # (T + 1, n)
    u: np.ndarray  # (T + 1, n)
    err: np.ndarray  # (T, 3) r(q(t1)) - r_d(t1)
    pred: np.ndarray  # (T, 3) quasi-static error -(J_F J_F^T)^{-1} v_d / c
    lo: np.ndarray  # (T, n) the tick's box
    hi: np.ndarray
    infos: list[dict]


def simulate(robot: ftik.Robot, seconds: float, gain: float | None = None,
             faults: dict[int, float] | None = None) -> Run:
    faults = {6: 0.0, 2: LOCK3_AT} if faults is None else faults
    net = ClosedLoopPDNN(robot, gain=gain)
    r_d, v_d = circle(robot)
    q, u = THETA0.copy(), np.zeros(robot.nq)
    qs, us, errs, preds, los, his, infos = [q], [u], [], [], [], [], []
    for i in range(int(round(seconds / DT))):
        t0, t1 = i * DT, (i + 1) * DT
        lo, hi, s = box(robot, q, t0, faults)
        q, u, info = net.advance(q, u, t0, t1, r_d, lo, hi, s)
        jf = info["jacobian"][:, lo < hi]
        preds.append(-np.linalg.solve(jf @ jf.T, v_d(t1)) / net.gain)
        for store, value in ((qs, q), (us, u), (errs, info["error"]), (los, lo), (his, hi)):
            store.append(value)
        infos.append(info)
    arrays = (np.array(x) for x in (qs, us, errs, preds, los, his))
    return Run(*arrays, infos)


@pytest.fixture(scope="module")
def run3s(iiwa: ftik.Robot) -> Run:
    warmup()
    return simulate(iiwa, 3.0)


def test_every_tick_succeeds_and_linearisation_is_negligible(run3s: Run) -> None:
    assert all(info["success"] for info in run3s.infos)
    # the O(dtheta^2) term dropped by the per-tick linearisation, vs a ~3e-5 m tracking error
    assert max(info["linearization_residual"] for info in run3s.infos) < 1e-8
    assert all(info["substeps"] == 10 for info in run3s.infos)  # h = eps with c = 1/eps


def test_locked_joints_stay_exactly_constant(run3s: Run) -> None:
    assert np.all(run3s.q[:, 6] == THETA0[6])  # joint 7, locked from 0 s
    k = int(round(LOCK3_AT / DT))  # q[k] is the angle at the lock time
    assert np.max(np.abs(run3s.q[k:, 2] - run3s.q[k, 2])) <= 1e-12
    assert np.all(run3s.q[k:, 2] == run3s.q[k, 2])
    assert np.ptp(run3s.q[:k, 2]) > 1e-3  # ... and joint 3 did move before


def test_tracking_error_is_the_quasi_static_error_of_10(run3s: Run) -> None:
    """At rest on the path, ``u = -c J_F^T e`` and ``J u = v_d`` give
    ``e = -(J_F J_F^T)^{-1} v_d / c``: the error (10) must settle to, with c = 1/eps ~3e-5 m here.
    The eps lag of the command adds O(eps |dv/dt|/...) ~1e-8 m, so 1 % is a tight bound."""
    after = int(round(0.2 / DT))
    e, p = run3s.err[after:], run3s.pred[after:]
    rel = np.linalg.norm(e - p, axis=1) / np.linalg.norm(p, axis=1)
    assert rel.max() < 0.01
    # the transient from rest (u = 0) and the lock of joint 3 stay below the quasi-static bound
    err = np.linalg.norm(run3s.err, axis=1)
    assert err.max() <= 1.02 * np.linalg.norm(run3s.pred, axis=1).max()
    assert 2e-5 < err.max() < 5e-5


def test_box_is_respected_in_steady_state(run3s: Run) -> None:
    """``u`` relaxes into the box with time constant eps = 0.1 ms; 5 ms after the lock (and
    everywhere else) it is inside the tick's box to rounding."""
    k = int(round(LOCK3_AT / DT))
    steady = np.ones(len(run3s.lo), dtype=bool)
    steady[k : k + 5] = False
    u1 = run3s.u[1:]
    viol = np.maximum(run3s.lo - u1, u1 - run3s.hi).max(axis=1)
    assert viol[steady].max() <= 1e-12
    assert viol[k] > 1e-9  # right after the lock it is not: the dynamics of (10), not a clip
    assert np.all(u1[:, 6] == 0.0)


def test_error_scales_as_one_over_the_gain(iiwa: ftik.Robot) -> None:
    a = simulate(iiwa, 0.3, gain=1e4)
    b = simulate(iiwa, 0.3, gain=1e5)
    ratio = np.linalg.norm(a.err[-1]) / np.linalg.norm(b.err[-1])
    assert ratio == pytest.approx(10.0, rel=0.02)
    assert all(info["substeps"] > 10 for info in b.infos)  # the stiffness price of the gain


def test_agrees_with_radau_on_the_full_nonlinear_ode(iiwa: ftik.Robot) -> None:
    """Six ticks across the lock of joint 3, against scipy's Radau on (10) with Pinocchio
    kinematics in the right-hand side (no linearisation), rtol 1e-10."""
    faults = {6: 0.0, 2: 0.1}
    net, eps, c = ClosedLoopPDNN(iiwa), 1e-4, 1e4
    r_d, _ = circle(iiwa)
    q, u = THETA0.copy(), np.zeros(7)
    for i in range(97):
        lo, hi, s = box(iiwa, q, i * DT, faults)
        q, u, _ = net.advance(q, u, i * DT, (i + 1) * DT, r_d, lo, hi, s)
    qr, ur = q.copy(), u.copy()
    for i in range(97, 103):
        t0, t1 = i * DT, (i + 1) * DT
        lo, hi, s = box(iiwa, qr, t0, faults)

        def rhs(t: float, x: np.ndarray, lo: np.ndarray = lo, hi: np.ndarray = hi,
                s: np.ndarray = s) -> np.ndarray:
            r, jac = iiwa.kinematics(x[7:])
            du = (-x[:7] + np.clip(-c * jac.T @ (r - r_d(t)), lo, hi)) / eps
            return np.concatenate([du, s * x[:7]])

        sol = solve_ivp(rhs, (t0, t1), np.concatenate([ur, qr]), method="Radau", rtol=1e-10, atol=1e-13)
        ur, qr = sol.y[:7, -1], sol.y[7:, -1]
        lo, hi, s = box(iiwa, q, t0, faults)
        q, u, _ = net.advance(q, u, t0, t1, r_d, lo, hi, s)
        assert np.max(np.abs(q - qr)) < 1e-8
        assert np.linalg.norm(iiwa.position(q) - iiwa.position(qr)) < 1e-8
        assert np.max(np.abs(u - ur)) < 2e-5  # ~1e-4 of |u|; the command reacts with gain c


def test_a_10hz_tick_is_the_same_as_one_hundred_1ms_ticks(iiwa: ftik.Robot) -> None:
    r_d, _ = circle(iiwa)
    lo, hi, s = box(iiwa, THETA0, 0.0, {6: 0.0})
    q1, u1, info = ClosedLoopPDNN(iiwa).advance(THETA0, np.zeros(7), 0.0, 0.1, r_d, lo, hi, s)
    assert info["success"] and info["segments"] == 100
    net = ClosedLoopPDNN(iiwa)
    q, u = THETA0.copy(), np.zeros(7)
    for i in range(100):
        q, u, _ = net.advance(q, u, i * DT, (i + 1) * DT, r_d, lo, hi, s)
    assert np.max(np.abs(q - q1)) < 1e-12 and np.max(np.abs(u - u1)) < 1e-9


def test_plant_lock_unknown_to_the_box_keeps_the_joint_still(iiwa: ftik.Robot) -> None:
    """s_j = 0 with a free box (the controller does not know): the angle is frozen anyway."""
    r_d, _ = circle(iiwa)
    net = ClosedLoopPDNN(iiwa)
    q, u = THETA0.copy(), np.zeros(7)
    s = np.ones(7)
    s[[2, 6]] = 0.0
    for i in range(300):
        lo, hi = ftik.velocity_bounds(q, iiwa.q_min, iiwa.q_max, iiwa.qd_max, [6], beta=2.0)
        q, u, info = net.advance(q, u, i * DT, (i + 1) * DT, r_d, lo, hi, s)
        assert q[2] == THETA0[2] and info["success"]
    assert abs(u[2]) > 1e-3  # the network keeps commanding the stuck joint
    # the others compensate through the error: e -> -(J S J^T)^{-1} v_d / c
    jac = info["jacobian"] * s
    _, v_d = circle(iiwa)
    pred = -np.linalg.solve(jac @ jac.T, v_d(0.3)) / net.gain
    assert np.linalg.norm(info["error"] - pred) < 0.01 * np.linalg.norm(pred)


def test_box_lock_on_a_healthy_plant_coasts_by_eps_times_the_command(iiwa: ftik.Robot) -> None:
    """lower = upper = 0 but s = 1: (10) lets the command decay with time constant eps, so the
    joint travels eps * u_j(t_lock) more, then stops."""
    r_d, _ = circle(iiwa)
    net = ClosedLoopPDNN(iiwa)
    q, u = THETA0.copy(), np.zeros(7)
    for i in range(200):
        locked = [6] if i < 100 else [1, 6]
        lo, hi = ftik.velocity_bounds(q, iiwa.q_min, iiwa.q_max, iiwa.qd_max, locked, beta=2.0)
        if i == 100:
            q_lock, u_lock = q[1], u[1]
        q, u, _ = net.advance(q, u, i * DT, (i + 1) * DT, r_d, lo, hi)
    assert abs(u_lock) > 1e-3
    assert q[1] - q_lock == pytest.approx(1e-4 * u_lock, rel=1e-3)
    assert u[1] == 0.0


@pytest.mark.parametrize(
    "change",
    [
        {"q": np.zeros(6)},
        {"u": np.full(7, np.nan)},
        {"t1": 0.0},
        {"lower": np.full(7, 2.0)},
        {"effectiveness": np.full(7, 1.5)},
        {"r_d": lambda t: np.zeros(2)},
        {"r_d": lambda t: np.full(3, np.inf)},
    ],
)
def test_bad_inputs_raise_invalid_input(iiwa: ftik.Robot, change: dict) -> None:
    r_d, _ = circle(iiwa)
    args = {"q": THETA0, "u": np.zeros(7), "t0": 0.0, "t1": DT, "r_d": r_d,
            "lower": -np.ones(7), "upper": np.ones(7), "effectiveness": None}
    args.update(change)
    with pytest.raises(ftik.InvalidInput):
        ClosedLoopPDNN(iiwa).advance(**args)


@pytest.mark.parametrize(
    "option", [{"eps": 0.0}, {"k": -1.0}, {"gain": 0.0}, {"rho": 0.0}, {"max_newton": 0}]
)
def test_bad_options_raise_invalid_input(iiwa: ftik.Robot, option: dict) -> None:
    with pytest.raises(ftik.InvalidInput):
        ClosedLoopPDNN(iiwa, **option)
