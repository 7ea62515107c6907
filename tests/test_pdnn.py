"""The PDNN backend (7): agreement with ``exact``, the fixed point (8), warm starts, infeasibility,
locked joints, options."""

from __future__ import annotations

from typing import Any

import numba as nb
import numpy as np
import pytest
import qp_problems
from qp_problems import check_answer, hard_iiwa_qps, random_iiwa_qps, reference_optimum

import ftik
from ftik.solvers.pdnn import pdnn_kernel, pdnn_solve_kernel
from ftik.solvers.pdnn_backend import PdnnBackend, warmup
from ftik.solvers.status import RAW_DIVERGED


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


def test_each_shape_keeps_its_own_warm_state() -> None:
    """A QP of another shape starts cold; going back to the first shape resumes its own warm
    state (one state per shape), and the answer is the cold one."""
    solver = ftik.Solver("pdnn")
    assert solver.solve(PROBLEMS[0]).status == "optimal"
    small = ftik.FaultSetQP(np.eye(2, 5), np.array([0.1, -0.2]), -np.ones(5), np.ones(5))
    sol = solver.solve(small)
    assert sol.status == "optimal" and not sol.info["warm_started"]
    np.testing.assert_allclose(sol.x, [0.1, -0.2, 0, 0, 0], atol=1e-9)
    sol = solver.solve(PROBLEMS[1])
    assert sol.status == "optimal" and sol.info["warm_started"]
    np.testing.assert_allclose(sol.x, ftik.solve(PROBLEMS[1], "pdnn", warm_start=False).x, rtol=0, atol=1e-9)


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


@pytest.mark.parametrize(("method", "index", "cap"), [("euler", 0, 3), ("newton", 13, 1)])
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
    # writable copies and every argument given: the specialisation the compiled tick uses
    *_, code, _ = pdnn_kernel(
        np.array(qp.jacobian), np.array(qp.target_velocity), qp.lower * 1e300, qp.upper * 1e300,
        np.zeros(7), np.zeros(3), 1.0, 3.0, 1e-10, 100_000, True,
    )
    assert code == RAW_DIVERGED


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
    assert np.median(iters[1:]) < 300  # the plain network's ~150 warm-started steps per tick (docs/design.md, PDNN)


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


# --------------------------------------------------------------------------------------------
# The preconditioned network (method="newton", the default) on the generator sets of issue 13

#: Steps the default method may take on any generated problem (measured worst case: 18, on a
#: hard problem near a singular pose; the cap is NEWTON_MAX_ITER = 200).
STEP_BOUND = 50


def exact_residual_reference(qp: ftik.FaultSetQP) -> np.ndarray:
    """The smallest ``|u|^2`` among ``reference_optimum``'s candidates that meet ``J u = v`` to
    1e-14 (relative: rounding) instead of 1e-9.

    ``reference_optimum`` accepts candidates with ``|J u - v|`` up to 1e-9 (1 + |v|); near a
    singular pose ``|lambda*|`` is 1e3..1e6, and a candidate that uses that slack (clarabel's
    interior point, or ``exact``) reaches ``|u|^2`` below the true optimum by up to
    ``2 |lambda*| |J u - v|``, more than ``check_answer``'s 1e-9 margin (hard problem 193:
    clarabel, ``|J u - v| = 5.6e-13``, ``|u|^2`` 1.45e-9 below daqp's and quadprog's). Then no exact-residual answer
    (daqp, quadprog, this one) can pass against it; this reference keeps the comparison fair.
    """
    cands = [qp_problems._WITNESS[id(qp)]] if id(qp) in qp_problems._WITNESS else []
    for name in ("exact", "daqp-native", "quadprog", "clarabel"):
        try:
            x = np.clip(ftik.solve(qp, name).x, qp.lower, qp.upper)
        except ftik.FtikError:
            continue
        cands += [x, qp_problems._polish(qp, x)]
    lim = 1e-14 * (1.0 + float(np.max(np.abs(qp.target_velocity))))
    ok = [x for x in cands if qp.equality_residual(x) <= lim and qp.bound_violation(x) <= 1e-12]
    assert ok
    return min(ok, key=lambda x: float(x @ x))


def assert_correct(qp: ftik.FaultSetQP, x: np.ndarray) -> bool:
    """``check_answer`` against ``reference_optimum``; where that fails, the failure must be the
    reference's slack (see :func:`exact_residual_reference`): ``x`` passes against the
    exact-residual reference, and that reference itself fails against ``reference_optimum``.
    Returns whether the second case applied."""
    msg = check_answer(qp, x, reference_optimum(qp))
    if msg is None:
        return False
    strict = exact_residual_reference(qp)
    assert check_answer(qp, x, strict) is None, msg
    assert check_answer(qp, strict, reference_optimum(qp)) is not None, msg  # nobody exact could pass
    return True


@pytest.mark.parametrize(("name", "count", "slack_cases"), [("random", 150, 0), ("hard", 300, 10)])
def test_default_method_solves_every_generated_problem(name: str, count: int, slack_cases: int) -> None:
    qps = random_iiwa_qps() if name == "random" else hard_iiwa_qps()
    assert len(qps) == count
    solver = ftik.Solver("pdnn")
    slack = 0
    for qp in qps:
        solver.reset()
        sol = solver.solve(qp)
        assert sol.status == "optimal" and sol.raw_status == "optimal", sol.info
        assert 0 < (sol.iterations or 0) <= STEP_BOUND
        assert sol.bound_violation == 0.0 and np.all(sol.x[qp.locked] == 0.0)
        slack += assert_correct(qp, sol.x)
    # measured: 0 of 150 and 10 of 300 answers equal the exact-residual optimum (daqp, quadprog)
    # but not reference_optimum's slack-using candidate
    assert slack <= slack_cases


@pytest.mark.parametrize("shuffle", [False, True])
def test_default_method_warm_chained_across_unrelated_problems(shuffle: bool) -> None:
    """A controller's warm start from a very different previous tick must not hurt: chain the
    generated problems through one warm solver, in order and shuffled (the shuffled chain needs
    the restart from lambda = 0 on two problems)."""
    qps = hard_iiwa_qps() + random_iiwa_qps()
    order = np.random.default_rng(5).permutation(len(qps)) if shuffle else np.arange(len(qps))
    solver = ftik.Solver("pdnn")
    for i in order:
        qp = qps[int(i)]
        sol = solver.solve(qp)
        assert sol.status == "optimal" and (sol.iterations or 0) <= STEP_BOUND
        assert_correct(qp, sol.x)


def test_default_method_never_calls_an_infeasible_problem_optimal() -> None:
    fired = 0
    qps = random_iiwa_qps()[:60] + hard_iiwa_qps()[:90]
    for i, qp in enumerate(qps):
        rng = np.random.default_rng(i)
        reach = np.sum(np.abs(qp.jacobian) * np.maximum(np.abs(qp.lower), qp.upper), axis=1)
        for scale in (1.01, 1.5, 10.0):  # a target just beyond, and far beyond, the box's reach
            direction = rng.normal(size=qp.m)
            target = scale * reach * np.sign(direction)
            big = qp.with_target(target)
            sol = ftik.solve(big, "pdnn")
            assert sol.status == "infeasible" and sol.fallback and not sol.feasible
            assert sol.raw_status != "optimal"
            fired += sol.raw_status == "infeasible"
    assert fired >= 0.95 * 3 * len(qps)  # the certificate, not the cap, ends nearly every run


def test_euler_and_newton_reach_the_same_fixed_point() -> None:
    for qp in PROBLEMS[:80]:
        if free_sigma_min(qp, ftik.solve(qp, "exact").x) < SIGMA_MIN:
            continue
        e = ftik.solve(qp, "pdnn", method="euler")
        n = ftik.solve(qp, "pdnn", method="newton")
        assert e.status == n.status == "optimal"
        assert e.info["method"] == "euler" and n.info["method"] == "newton"
        assert np.max(np.abs(e.x - n.x)) <= 1e-8
        assert e.dual is not None and n.dual is not None
        assert np.max(np.abs(e.dual - n.dual)) <= 1e-6 * (1 + np.max(np.abs(n.dual)))
        assert (n.iterations or 0) <= 10 < (e.iterations or 0)


def test_dual_is_the_multiplier_of_6_for_any_gain_and_integrator() -> None:
    # the network runs on lambda = k * (the multiplier of (6)); what it reports is divided by k
    # again after the settle stage: it matches exact's multiplier whatever k is
    checked = 0
    for qp in PROBLEMS[:40]:
        ref = ftik.solve(qp, "exact")
        if ref.status != "optimal" or free_sigma_min(qp, ref.x) < SIGMA_MIN:
            continue
        assert ref.dual is not None
        for method, k in (("newton", 0.25), ("newton", 4.0), ("euler", 0.5), ("euler", 2.0)):
            sol = ftik.solve(qp, "pdnn", method=method, k=k)  # (the plain network needs k near 1 to settle)
            assert sol.status == "optimal" and sol.dual is not None, (method, k)
            assert np.max(np.abs(sol.dual - ref.dual)) <= 1e-6 * (1 + np.max(np.abs(ref.dual))), (method, k)
        checked += 1
    assert checked >= 10


@nb.njit
def _fused_tick(jac: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray, u: np.ndarray,
                lam: np.ndarray) -> tuple[int, int]:
    code, steps, _, _, _ = pdnn_solve_kernel(jac, v, lo, hi, u, lam)
    return code, steps


def test_kernel_is_callable_from_njit_with_read_only_inputs_and_warm_state() -> None:
    qp = PROBLEMS[3]  # FaultSetQP arrays are read-only
    assert not qp.jacobian.flags.writeable
    u, lam = np.full(7, np.nan), np.zeros(3)  # u's input value is not read
    code, steps = _fused_tick(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, u, lam)
    assert code == 0 and steps >= 1
    ref = ftik.solve(qp, "exact")
    assert np.max(np.abs(u - ref.x)) <= 1e-9
    assert ref.dual is not None and np.max(np.abs(lam - ref.dual)) <= 1e-6
    # warm: the same problem again needs no step, a slightly changed one at most two
    assert _fused_tick(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, u, lam) == (0, 0)
    v2 = qp.target_velocity * 1.01
    v2.flags.writeable = False  # read-only like the rest (one compiled specialisation for the test)
    code, steps = _fused_tick(qp.jacobian, v2, qp.lower, qp.upper, u, lam)
    assert code == 0 and steps <= 2
    assert np.max(np.abs(qp.jacobian @ u - v2)) <= 1e-10
    # and from Python with every option given (writable copies: the tick's own specialisation)
    jac, v, lo, hi = (np.array(a) for a in (qp.jacobian, qp.target_velocity, qp.lower, qp.upper))
    code, steps, res, tau, polished = pdnn_solve_kernel(jac, v, lo, hi, u, lam, 1.0, 1e-10, 200, True)
    assert code == 0 and res <= 1e-10 and not polished and tau >= 0.0


def test_face_polish_is_reported_and_only_on_hard_problems() -> None:
    polished = [ftik.solve(qp, "pdnn").info["polished"] for qp in hard_iiwa_qps()]
    assert 0 < sum(polished) <= 25  # measured 15 of 300
    assert not any(ftik.solve(qp, "pdnn").info["polished"] for qp in random_iiwa_qps())
