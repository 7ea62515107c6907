"""The compiled least-squares fallback against the scipy-based implementation it replaced, on
random infeasible problems; warm against cold; hostile scales."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import ftik
from ftik.solvers.exact import dual_newton
from ftik.solvers.fallback import FallbackState, is_feasible, least_squares_motion


def scipy_least_squares_motion(qp: ftik.FaultSetQP) -> tuple[np.ndarray, float]:
    """The fallback as it was before the compiled version (reference): scipy BVLS twice plus
    the exact solver on the joints with a zero gradient."""
    jac, v, lo, hi = qp.jacobian, qp.target_velocity, qp.lower, qp.upper
    free = lo < hi
    u = np.where(free, 0.0, lo)
    if not np.any(free):
        return u, qp.equality_residual(u)
    jf = jac[:, free]
    rhs = v - jac[:, ~free] @ lo[~free]
    bounds = (lo[free], hi[free])
    res = lsq_linear(jf, rhs, bounds=bounds, method="bvls", tol=1e-15)
    uf = np.clip(res.x, *bounds)
    w = jf @ uf
    grad = jf.T @ (w - rhs)
    scale = 1e-9 * (1.0 + float(np.max(np.abs(jf)))) * (1.0 + float(np.max(np.abs(w - rhs))))
    pinned = np.abs(grad) > scale
    rest = ~pinned
    mu = 1e-6 * (1.0 + float(np.linalg.norm(jf)))
    aug = lsq_linear(
        np.vstack([jf, mu * np.eye(jf.shape[1])]),
        np.r_[rhs, np.zeros(jf.shape[1])],
        bounds=bounds,
        method="bvls",
        tol=1e-15,
    )
    u_reg = np.clip(aug.x, *bounds)
    if np.any(rest):
        u2, _, status, _ = dual_newton(jf[:, rest], w - jf[:, pinned] @ uf[pinned], lo[free][rest], hi[free][rest])
        cand = uf.copy()
        cand[rest] = u2
        if status == "optimal" and np.max(np.abs(jf @ cand - w)) <= 1e-12 * (1 + np.max(np.abs(w))):
            uf = cand
        elif np.linalg.norm(jf @ u_reg - rhs) <= np.linalg.norm(w - rhs) + 1e-9 * (1.0 + np.linalg.norm(rhs)):
            uf = u_reg
    u[free] = uf
    return u, qp.equality_residual(u)


def infeasible_qps(count: int, seed: int) -> list[ftik.FaultSetQP]:
    """iiwa Jacobians at random poses (half with a nearly straight elbow or wrist), 0–4 locks,
    tight boxes, targets 1.5–20x beyond a point of the box; kept when infeasible."""
    robot = ftik.load_robot("iiwa7")
    rng = np.random.default_rng(seed)
    qd = np.deg2rad([98.0, 98.0, 100.0, 130.0, 140.0, 180.0, 180.0])
    qmax = np.deg2rad([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0])
    out: list[ftik.FaultSetQP] = []
    while len(out) < count:
        q = rng.uniform(-0.9 * qmax, 0.9 * qmax)
        if rng.uniform() < 0.5:
            q[rng.choice([3, 5])] = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-6, -2)
        jac = robot.jacobian(q)
        scale = 10.0 ** rng.uniform(-2, 0, 7)
        lo, hi = -qd * scale * rng.uniform(0.1, 1.0, 7), qd * scale * rng.uniform(0.1, 1.0, 7)
        if rng.uniform() < 0.3:  # a box that excludes 0 for some joints (joint-limit bounds)
            k = rng.integers(7)
            lo[k] = 0.5 * hi[k]
        locked = rng.choice(7, size=int(rng.integers(0, 5)), replace=False)
        lo[locked] = hi[locked] = 0.0
        u0 = rng.uniform(lo, hi) * rng.uniform(1.5, 20.0)
        qp = ftik.FaultSetQP(jac, jac @ u0 + rng.normal(size=3) * 0.01 * rng.uniform(), lo, hi)
        if not is_feasible(scipy_least_squares_motion(qp)[1], qp):
            out.append(qp)
    return out


PROBLEMS = infeasible_qps(300, seed=7)


def _l2(qp: ftik.FaultSetQP, u: np.ndarray) -> float:
    return float(np.linalg.norm(qp.jacobian @ u - qp.target_velocity))


def test_compiled_matches_scipy_reference() -> None:
    """Same least-squares residual to 1e-9 relative, inside the box, and |u| no larger than
    the reference's when the residuals agree."""
    for k, qp in enumerate(PROBLEMS):
        u, shortfall = least_squares_motion(qp)
        ref, _ = scipy_least_squares_motion(qp)
        assert np.all(np.isfinite(u)) and qp.bound_violation(u) == 0.0, k
        assert shortfall == pytest.approx(qp.equality_residual(u), rel=1e-14, abs=1e-15)
        r_new, r_ref = _l2(qp, u), _l2(qp, ref)
        assert r_new <= r_ref + 1e-9 * (1.0 + r_ref), (k, r_new, r_ref)
        if abs(r_new - r_ref) <= 1e-9 * (1.0 + r_ref):
            assert np.linalg.norm(u) <= np.linalg.norm(ref) + 1e-9, (k, np.linalg.norm(u), np.linalg.norm(ref))
        np.testing.assert_array_equal(u[qp.locked], qp.lower[qp.locked])


def test_zero_jacobian_column_stays_still() -> None:
    """iiwa joint 7 has a zero position-Jacobian column: it must stay at 0 (its min-norm value),
    not parked at a bound, and a joint whose box excludes 0 sits at the bound nearest 0."""
    jac2 = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    qp2 = ftik.FaultSetQP(jac2, np.array([5.0, 0.1, 1.0]), np.array([-1.0, -1.0, -2.0]), np.array([1.0, 1.0, 3.0]))
    np.testing.assert_allclose(least_squares_motion(qp2)[0], [1.0, 0.1, 0.0], atol=1e-12)
    qp3 = ftik.FaultSetQP(jac2, np.array([5.0, 0.1, 1.0]), np.array([-1.0, -1.0, 0.5]), np.array([1.0, 1.0, 3.0]))
    np.testing.assert_allclose(least_squares_motion(qp3)[0], [1.0, 0.1, 0.5], atol=1e-12)


def _sequence(ticks: int, seed: int) -> list[ftik.FaultSetQP]:
    """Slowly varying infeasible QPs: an iiwa moving smoothly, joint 4 locked, a target out of
    reach (what consecutive fallback ticks of a closed loop see)."""
    robot = ftik.load_robot("iiwa7")
    rng = np.random.default_rng(seed)
    q0, dq = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7) * 1e-3
    lo, hi = -np.full(7, 0.5), np.full(7, 0.5)
    lo[3] = hi[3] = 0.0
    target = rng.normal(size=3)
    target *= 3.0 / np.linalg.norm(target)
    out = []
    for k in range(ticks):
        q = q0 + k * dq
        out.append(ftik.FaultSetQP(robot.jacobian(q), target + 0.01 * np.sin(0.01 * k), lo, hi))
    return out


def test_warm_and_cold_agree() -> None:
    state = FallbackState()
    for seed in (1, 2, 3):
        state.reset()
        for qp in _sequence(200, seed):
            cold, s_cold = least_squares_motion(qp)
            warm, s_warm = least_squares_motion(qp, state)
            assert state.valid
            np.testing.assert_allclose(warm, cold, atol=1e-9, rtol=0)
            assert s_warm == pytest.approx(s_cold, rel=1e-9, abs=1e-12)
    # a state from another problem size is ignored, not misused
    big = ftik.FaultSetQP(np.ones((6, 7)), np.full(6, 100.0), -np.ones(7), np.ones(7))
    least_squares_motion(big, state)
    assert state.status.shape == (7,) and state.lam.shape == (6,)


def test_warm_state_across_random_problems() -> None:
    """A warm start from an unrelated problem still gives the cold answer."""
    state = FallbackState()
    for qp in PROBLEMS[:100]:
        cold, _ = least_squares_motion(qp)
        warm, _ = least_squares_motion(qp, state)
        assert _l2(qp, warm) <= _l2(qp, cold) + 1e-9 * (1 + _l2(qp, cold))
        assert np.linalg.norm(warm) <= np.linalg.norm(cold) + 1e-9


@pytest.mark.parametrize("scale", [1e300, 1e-300, 5e-324, 1e150, 1e-150])
def test_extreme_finite_data_never_raises(scale: float) -> None:
    """The public constructor rejects such data (FaultSetQP's documented range); the fallback
    itself must still survive it (``FaultSetQP.trusted`` skips the check)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        jac = rng.normal(size=(3, 7)) * scale
        v = rng.normal(size=3) * (scale if rng.uniform() < 0.5 else 1.0)
        lo, hi = -rng.uniform(0.1, 1, 7), rng.uniform(0.1, 1, 7)
        qp = ftik.FaultSetQP.trusted(jac, v, lo, hi)
        u, shortfall = least_squares_motion(qp)
        assert np.all(np.isfinite(u)) and qp.bound_violation(u) == 0.0
        assert not np.isnan(shortfall)
    qp = ftik.FaultSetQP.trusted(np.full((3, 7), 1e300), np.full(3, 1e300), -np.full(7, 1e300), np.full(7, 1e300))
    u, _ = least_squares_motion(qp)
    assert np.all(np.isfinite(u)) and qp.bound_violation(u) == 0.0
