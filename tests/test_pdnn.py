"""The PDNN backend (7): agreement with ``exact``, the fixed point (8), warm starts, infeasibility,
locked joints, options."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import ftik
from ftik.solvers.pdnn import PdnnBackend, pdnn_kernel, warmup


def conditioned_feasible_qps(count: int, seed: int) -> list[ftik.FaultSetQP]:
    """Random feasible problems with active bounds and locks, ``J`` of bounded conditioning.

    The PDNN's slowest mode contracts by about ``0.88 sigma_min^2 / sigma_max^2`` per step, so a
    random Gaussian ``J`` with ``kappa ~ 100`` needs 10^5 steps: that is the method, not a bug.
    Here ``J = U diag(sigma) V^T`` with ``sigma`` in [0.3, 1.2] (the iiwa's are 0.25–0.86 at
    theta0). Feasible by construction: ``v = J u0`` with ``u0`` in the box, ~30 % of its
    components on a bound so that bounds are active at the optimum.
    """
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        n = 7
        u_, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        v_, _ = np.linalg.qr(rng.normal(size=(n, 3)))
        jac = u_ @ np.diag(rng.uniform(0.3, 1.2, 3)) @ v_.T
        lo, hi = -rng.uniform(0.02, 1.0, n), rng.uniform(0.02, 1.0, n)
        locked = rng.choice(n, size=rng.integers(0, 3), replace=False)
        lo[locked] = hi[locked] = 0.0
        u0 = rng.uniform(lo, hi)
        pin = rng.random(n) < 0.3
        u0[pin] = np.where(rng.random(int(pin.sum())) < 0.5, lo[pin], hi[pin])
        out.append(ftik.FaultSetQP(jac, jac @ u0, lo, hi))
    return out


PROBLEMS = conditioned_feasible_qps(300, seed=3)
#: Conditioning class in which (7) converges within the default cap: sigma_min of the Jacobian of
#: the joints that are free at the optimum. Below it (a 3-column free set close to singular, e.g.
#: sigma_min = 1.5e-3 needs ~10^7 steps) the PDNN may hit the cap, and must then say so.
SIGMA_MIN = 0.02


def free_sigma_min(qp: ftik.FaultSetQP, x: np.ndarray) -> float:
    free = (x > qp.lower) & (x < qp.upper)
    return float(np.linalg.svd(qp.jacobian[:, free])[1].min()) if free.sum() >= qp.m else 0.0


def setup_module() -> None:
    warmup()  # numba compile/cache load out of the tests' own work


def test_agrees_with_exact_on_random_feasible_problems() -> None:
    active = conditioned = 0
    for qp in PROBLEMS:
        ref = ftik.solve(qp, "exact")
        sol = ftik.solve(qp, "pdnn")
        assert ref.status == "optimal"
        if sol.status == "optimal":
            assert sol.found and not sol.fallback
            assert np.max(np.abs(sol.x - ref.x)) <= 1e-6
            assert sol.bound_violation == 0.0  # the returned point is the projected one
            assert sol.equality_residual <= 1e-9
        else:  # allowed only outside the conditioning class, and then reported as such
            assert free_sigma_min(qp, ref.x) < SIGMA_MIN
            assert sol.raw_status == "max_iter" and not sol.found and sol.status != "optimal"
        if free_sigma_min(qp, ref.x) >= SIGMA_MIN:
            conditioned += 1
            assert sol.status == "optimal", sol.info
        at_bound = (ref.x == qp.lower) | (ref.x == qp.upper)
        active += bool(np.any(at_bound & ~qp.locked))
    assert conditioned >= 290
    assert active >= 100, f"only {active} problems with an active (non-lock) bound"


def test_locked_joints_are_exactly_zero_even_after_a_warm_start_with_motion() -> None:
    solver = ftik.Solver("pdnn")
    qp = PROBLEMS[0]
    lo, hi = np.minimum(qp.lower, -0.5), np.maximum(qp.upper, 0.5)
    free = ftik.FaultSetQP(qp.jacobian, qp.target_velocity, lo.copy(), hi.copy())
    first = solver.solve(free)
    assert first.status == "optimal" and np.all(first.x != 0.0)
    lo[[1, 4]] = hi[[1, 4]] = 0.0  # lock two joints that were moving
    locked = ftik.FaultSetQP(qp.jacobian, qp.target_velocity * 0.3, lo, hi)
    sol = solver.solve(locked)
    assert sol.info["warm_started"] and sol.status == "optimal"
    assert sol.x[1] == 0.0 and sol.x[4] == 0.0
    for p in PROBLEMS[:50]:
        x = ftik.solve(p, "pdnn").x
        assert np.all(x[p.locked] == 0.0)


@pytest.mark.parametrize("k", [1.0, 2.5])
def test_fixed_point_satisfies_8(k: float) -> None:
    tol = 1e-10
    for qp in PROBLEMS[:60]:
        if free_sigma_min(qp, ftik.solve(qp, "exact").x) < SIGMA_MIN:
            continue
        be = PdnnBackend(k=k, tol=tol, max_iter=1_000_000)
        raw = be.run(qp)
        assert raw.status == "optimal" and raw.x is not None
        u, lam = raw.x, raw.info["lambda_raw"]
        jac = qp.jacobian
        # (8): P(u - k u - J^T lambda) = u and J u = v_d, at the returned (projected) point
        proj = np.clip(u - k * u - jac.T @ lam, qp.lower, qp.upper)
        norm_j = float(np.max(np.sum(np.abs(jac), axis=1)))
        assert np.max(np.abs(proj - u)) <= 3 * tol * (1 + norm_j)
        assert np.max(np.abs(jac @ u - qp.target_velocity)) <= tol * (1 + norm_j)
        assert max(raw.info["residual_projection"], raw.info["residual_equality"]) <= tol
        # the reported dual is lambda / k, in exact's convention u = clip(-J^T dual)
        assert raw.dual is not None
        assert np.max(np.abs(np.clip(-jac.T @ raw.dual, qp.lower, qp.upper) - u)) <= 1e-8


def slowly_changing_sequence(ticks: int = 200) -> list[ftik.FaultSetQP]:
    rng = np.random.default_rng(7)
    jac0, djac = rng.normal(size=(3, 7)) * 0.5, rng.normal(size=(3, 7)) * 0.5
    lo, hi = -np.full(7, 0.4), np.full(7, 0.4)
    lo[6] = hi[6] = 0.0
    out = []
    for i in range(ticks):
        t = i * 1e-3
        jac = jac0 + t * djac
        v = 0.2 * np.array([np.cos(2 * t), np.sin(2 * t), 0.3])
        out.append(ftik.FaultSetQP(jac, v, lo, hi))
    return out


@pytest.mark.parametrize("method", ["euler", "newton"])
def test_warm_start_cuts_iterations(method: str) -> None:
    seq = slowly_changing_sequence()
    warm, cold = ftik.Solver("pdnn", method=method), ftik.Solver("pdnn", warm_start=False, method=method)
    it_warm, it_cold = [], []
    for qp in seq:
        a, b = warm.solve(qp), cold.solve(qp)
        assert a.status == b.status == "optimal"
        assert np.max(np.abs(a.x - b.x)) <= 1e-8
        it_warm.append(int(a.iterations or 0))
        it_cold.append(int(b.iterations or 0))
    assert it_warm[0] == it_cold[0]  # the first call has nothing to start from
    if method == "newton":
        # no bound but the lock is active here: one Newton step solves every tick, warm or cold
        assert max(it_warm[1:]) <= max(it_cold[1:]) <= 2
        warm.reset()
        assert warm.solve(seq[-1]).iterations == it_cold[-1]
        return
    # linear convergence: iterations ~ log(initial error / tol), and a warm start shrinks the
    # initial error from O(|u|) to O(change per tick); measured 652 vs 873 here
    assert max(it_warm[1:]) < min(it_cold[1:])
    assert sum(it_warm[1:]) < 0.85 * sum(it_cold[1:])
    warm.reset()
    assert warm.solve(seq[-1]).iterations == it_cold[-1]


def test_warm_state_survives_shape_changes() -> None:
    solver = ftik.Solver("pdnn")
    assert solver.solve(PROBLEMS[0]).status == "optimal"
    small = ftik.FaultSetQP(np.eye(2, 5), np.array([0.1, -0.2]), -np.ones(5), np.ones(5))
    sol = solver.solve(small)
    assert sol.status == "optimal" and not sol.info["warm_started"]
    np.testing.assert_allclose(sol.x, [0.1, -0.2, 0, 0, 0], atol=1e-9)
    sol = solver.solve(PROBLEMS[1])
    assert sol.status == "optimal" and not sol.info["warm_started"]


def infeasible_qp() -> ftik.FaultSetQP:
    qp = PROBLEMS[5]
    # the box can deliver at most sum |J_ij| * 1 per row: ask for more than twice that
    reach = np.sum(np.abs(qp.jacobian), axis=1) * np.maximum(np.abs(qp.lower), qp.upper).max()
    return qp.with_target(2.0 * reach)


def test_infeasible_problem_is_never_reported_optimal() -> None:
    qp = infeasible_qp()
    sol = ftik.solve(qp, "pdnn")
    assert sol.status != "optimal"
    assert sol.status == "infeasible" and sol.fallback and not sol.feasible
    # the Farkas certificate stops the run long before the cap ...
    assert sol.raw_status == "infeasible" and (sol.iterations or 0) < 1000
    # ... and without it the network runs to the cap, still not "optimal"
    plain = ftik.solve(qp, "pdnn", detect_infeasible=False, max_iter=5000)
    assert plain.raw_status == "max_iter" and plain.iterations == 5000
    assert plain.status == "infeasible" and plain.fallback
    assert plain.info["residual_equality"] > 1e-3  # |J u - v_d| stays at the shortfall
    np.testing.assert_allclose(plain.x, sol.x, atol=0)
    ref = ftik.solve(qp, "exact")  # same least-squares fallback
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-12)
    assert sol.bound_violation == 0.0
    with pytest.raises(ftik.InfeasibleProblem):
        ftik.solve(qp, "pdnn", strict=True, max_iter=2000)


def test_certificate_never_fires_on_feasible_problems() -> None:
    for qp in PROBLEMS[:150]:
        assert PdnnBackend().run(qp).status != "infeasible"
    for f in (1.05, 2.0, 10.0):  # and fires on scaled-up, infeasible targets
        for qp in PROBLEMS[:40]:
            big = qp.with_target(5 * f * qp.target_velocity)
            if ftik.solve(big, "exact").status == "infeasible":
                assert ftik.solve(big, "pdnn").raw_status == "infeasible"


def test_non_converged_state_is_not_reused() -> None:
    solver = ftik.Solver("pdnn", max_iter=3000)
    assert solver.solve(PROBLEMS[5]).status == "optimal"
    assert solver.solve(infeasible_qp()).status == "infeasible"
    sol = solver.solve(PROBLEMS[5])  # lambda ran away on the infeasible tick: start cold
    assert sol.status == "optimal" and not sol.info["warm_started"]


@pytest.mark.parametrize(("method", "index", "cap"), [("euler", 0, 3), ("newton", 18, 1)])
def test_iteration_cap_on_a_feasible_problem_is_not_optimal(method: str, index: int, cap: int) -> None:
    # newton solves PROBLEMS[0] in 2 steps (and with 1 step the face polish already recovers the
    # optimum there): its cap needs a problem whose face the first step does not find
    sol = ftik.solve(PROBLEMS[index], "pdnn", max_iter=cap, method=method)
    assert sol.raw_status == "max_iter" and sol.iterations == cap
    assert not sol.found and sol.status != "optimal"
    with pytest.raises(ftik.SolverFailed):
        ftik.solve(PROBLEMS[index], "pdnn", max_iter=cap, strict=True, method=method)


def test_kernel_reports_divergence_beyond_the_stability_bound() -> None:
    qp = PROBLEMS[0]
    # a step of 3x the bound is unstable: the state blows up and must not be called optimal
    *_, code, _ = pdnn_kernel(
        qp.jacobian, qp.target_velocity, qp.lower * 1e300, qp.upper * 1e300,
        np.zeros(7), np.zeros(3), 1.0, 3.0, 1e-10, 100_000,
    )
    assert code == 2


def test_info_and_tolerances() -> None:
    sol = ftik.solve(PROBLEMS[0], "pdnn", eps=2e-4)
    info = sol.info
    assert sol.iterations == info["iterations"] > 0
    assert info["network_time_s"] == pytest.approx(2e-4 * info["step"] * info["iterations"])
    assert sol.tolerances["kkt_tol"] == 1e-10
    assert 0 < info["step"] < 2


@pytest.mark.parametrize(
    "options",
    [{"eps": 0.0}, {"eps": -1e-4}, {"k": 0.0}, {"tol": 0.0}, {"max_iter": 0}, {"max_iter": 2.5},
     {"step": 1.0}, {"step": 0.0}, {"eps": float("nan")}, {"method": "rk4"}],
)
def test_bad_options_raise_invalid_input(options: dict[str, Any]) -> None:
    with pytest.raises(ftik.InvalidInput):
        ftik.Solver("pdnn", **options)


def test_registered() -> None:
    assert "pdnn" in ftik.available_solvers()


def test_iiwa_ticks_agree_with_exact_and_converge_fast(iiwa: ftik.Robot) -> None:
    theta0 = 1.5 * np.array([np.pi / 8, np.pi / 6, 0.0, -np.pi / 3, 0.0, -np.pi / 8, np.pi / 6])
    pdnn, exact = ftik.Solver("pdnn"), ftik.Solver("exact")
    q, iters = theta0.copy(), []
    for i in range(200):
        t = i * 1e-3
        v = 0.042 * np.array([-np.sin(t / 4.77), np.cos(t / 4.77), 0.0])
        qp = ftik.build_qp(iiwa, q, v, locked=[6] if i < 100 else [2, 6])
        a, b = pdnn.solve(qp), exact.solve(qp)
        assert a.status == "optimal" and np.max(np.abs(a.x - b.x)) <= 1e-6
        assert a.x[6] == 0.0 and (i < 100 or a.x[2] == 0.0)
        iters.append(int(a.iterations or 0))
        q = q + 1e-3 * b.x
    assert np.median(iters[1:]) < 300  # SPEC §3: ~150 warm-started steps per tick


@pytest.mark.parametrize("m", [1, 2, 4, 6])
def test_generic_task_dimension_agrees_with_exact(m: int) -> None:
    """m != 3 runs the generic loop (m = 3 has its own unrolled one)."""
    rng = np.random.default_rng(m)
    for _ in range(20):
        u_, _ = np.linalg.qr(rng.normal(size=(m, m)))
        v_, _ = np.linalg.qr(rng.normal(size=(9, m)))
        jac = u_ @ np.diag(rng.uniform(0.5, 1.2, m)) @ v_.T
        lo, hi = -rng.uniform(0.1, 1.0, 9), rng.uniform(0.1, 1.0, 9)
        lo[0] = hi[0] = 0.0
        qp = ftik.FaultSetQP(jac, jac @ rng.uniform(lo, hi), lo, hi)
        ref, sol = ftik.solve(qp, "exact"), ftik.solve(qp, "pdnn")
        assert sol.status == "optimal" and np.max(np.abs(sol.x - ref.x)) <= 1e-6
        assert sol.x[0] == 0.0
    big = qp.with_target(10 * np.sum(np.abs(jac), axis=1))
    assert ftik.solve(big, "pdnn").raw_status == "infeasible"
