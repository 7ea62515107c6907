"""Every backend against the exact reference on the same problems; infeasibility; errors."""

from __future__ import annotations

import numpy as np
import pytest

import ftik
from ftik.solvers import BackendSpec, register
from ftik.solvers.exact_backend import ExactBackend
from tests.conftest import THETA0, random_feasible_qps

PROBLEMS = random_feasible_qps(300, seed=10)
# pdnn has its own, longer test file
BACKENDS = [s for s in ftik.available_solvers() if s not in ("exact", "pdnn")]


def test_problem_set_exercises_active_bounds_and_locks() -> None:
    active = 0
    for qp in PROBLEMS:
        x = ftik.solve(qp, "exact").x
        at_bound = (np.abs(x - qp.lower) < 1e-12) | (np.abs(x - qp.upper) < 1e-12)
        active += bool(np.any(at_bound & ~qp.locked))
    assert active > 100, f"only {active} of {len(PROBLEMS)} problems have an active bound"
    assert sum(bool(qp.locked.any()) for qp in PROBLEMS) > 100


def kkt_violation(qp: ftik.FaultSetQP, u: np.ndarray) -> float:
    """Optimality check independent of any solver: u = P(-J^T lam) for the least-squares lam
    fitted on the free components (the projection equation (8) with k = 1)."""
    free = (u > qp.lower + 1e-9) & (u < qp.upper - 1e-9)
    lam = np.linalg.lstsq(qp.jacobian[:, free].T, -u[free], rcond=None)[0] if free.any() else np.zeros(qp.m)
    return float(np.max(np.abs(u - np.clip(-qp.jacobian.T @ lam, qp.lower, qp.upper))))


def test_exact_is_optimal_and_agrees_with_quadprog() -> None:
    for qp in PROBLEMS:
        ex = ftik.solve(qp, "exact")
        qpr = ftik.solve(qp, "quadprog")
        assert ex.status == "optimal" and ex.found and not ex.fallback
        assert ex.equality_residual < 1e-12
        assert ex.bound_violation == 0.0
        assert kkt_violation(qp, ex.x) < 1e-9
        np.testing.assert_allclose(ex.x, qpr.x, atol=1e-10, rtol=0)


@pytest.mark.parametrize("name", BACKENDS)
def test_backend_agrees_with_exact(name: str) -> None:
    solver = ftik.Solver(name)  # one instance: exercises warm starts across problems
    worst = 0.0
    for qp in PROBLEMS:
        sol = solver.solve(qp)
        assert sol.status == "optimal" and sol.found, (name, sol.info)
        worst = max(worst, float(np.max(np.abs(sol.x - ftik.solve(qp, "exact").x))))
        assert sol.bound_violation <= 1e-9, name
        assert sol.equality_residual <= 1e-8, name
        np.testing.assert_array_equal(sol.x[qp.locked], 0.0)
        assert sol.solver == name and sol.solve_time_s > 0
        assert sol.tolerances == solver.tolerances
    assert worst <= 1e-6, f"{name} deviates {worst:.3g} from exact"


def test_exact_on_targets_near_the_edge_of_the_box() -> None:
    """A third of u0's components sit on a bound, so many targets lie close to the edge of what
    the box can reach and the multipliers grow large (one such case once stalled the exact
    solver at 2e-11 above its tolerance)."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        jac = rng.normal(size=(3, 7)) * 0.5
        lo, hi = -rng.uniform(0.05, 1, 7), rng.uniform(0.05, 1, 7)
        locked = rng.choice(7, size=rng.integers(0, 4), replace=False)
        lo[locked] = hi[locked] = 0.0
        u0 = rng.uniform(lo, hi)
        push = rng.uniform(size=7) < 0.3
        u0[push] = np.where(rng.uniform(size=push.sum()) < 0.5, lo[push], hi[push])
        qp = ftik.FaultSetQP(jac, jac @ u0, lo, hi)
        ex = ftik.solve(qp, "exact")
        assert ex.status == "optimal" and ex.equality_residual < 1e-9, ex.info
        ref = ftik.solve(qp, "daqp-native")
        if ref.status == "optimal":
            assert np.linalg.norm(ex.x) <= np.linalg.norm(ref.x) + 1e-9
            np.testing.assert_allclose(ex.x, ref.x, atol=1e-6, rtol=0)


def _vertex_problem(rng: np.random.Generator, delta: float) -> tuple[ftik.FaultSetQP, np.ndarray, float]:
    """A target at a vertex of what the box can reach, pushed out by ``delta (1 + max|v|)``
    along the face's normal: ``u* = argmax c^T J u`` over the box, ``v = J u* + t c / |c|``.
    Within the feasibility tolerance its one (nearly) feasible point is ``u*``; the multipliers
    are unbounded there (the constraint qualification fails at a vertex)."""
    jac = rng.normal(size=(3, 7)) * 0.5
    lo, hi = -rng.uniform(0.05, 1, 7), rng.uniform(0.05, 1, 7)
    locked = rng.choice(7, size=rng.integers(0, 3), replace=False)
    lo[locked] = hi[locked] = 0.0
    c = rng.normal(size=3)
    u_star = np.where(jac.T @ c > 0.0, hi, lo)
    v = jac @ u_star
    shift = delta * (1.0 + np.abs(v).max())
    return ftik.FaultSetQP(jac, v + shift * c / np.linalg.norm(c), lo, hi), u_star, shift


@pytest.mark.parametrize("name", ftik.available_solvers())
def test_every_backend_at_a_vertex_of_what_the_box_reaches(name: str) -> None:
    """Targets at a vertex of the reachable set, exactly or out of reach by less than the
    feasibility tolerance (1e-9 (1 + max|v|)): no backend's answer is "infeasible", an
    "optimal" meets the task to its acceptance tolerance, and one that failed still gets a usable
    ``x``: inside the box, meeting ``J u = v`` to the feasibility tolerance (the fallback motion;
    before, a failed backend's answer clipped into the box, ``x = 0`` for quadprog)."""
    from ftik.solvers.fallback import FEASIBILITY_TOLERANCE

    rng = np.random.default_rng(3)
    solver = ftik.Solver(name)
    for k in range(120):
        qp, u_star, shift = _vertex_problem(rng, (0.0, 1e-13, 1e-11, 1e-10)[k % 4])
        sol = solver.solve(qp)
        tol = 1.0 + np.abs(qp.target_velocity).max()
        assert sol.status in ("optimal", "failed"), (name, k, sol.status, sol.info)
        optimal = sol.status == "optimal"
        box = np.maximum(qp.lower - sol.x, sol.x - qp.upper).max()
        assert box <= (1e-6 * tol if optimal else 0.0), (name, k, sol.status, box)
        residual = np.abs(qp.jacobian @ sol.x - qp.target_velocity).max()
        bound = (1e-6 if optimal else FEASIBILITY_TOLERANCE) * tol
        assert residual <= bound + shift, (name, k, sol.status, residual)
        assert np.abs(sol.x - u_star).max() < 1e-3, (name, k, sol.status)


def test_exact_locks_are_exactly_zero() -> None:
    for qp in PROBLEMS:
        np.testing.assert_array_equal(ftik.solve(qp, "exact").x[qp.locked], 0.0)


def test_iiwa_circle_tick_all_backends(iiwa: ftik.Robot) -> None:
    qp = ftik.build_qp(iiwa, THETA0, [0.0, 0.0419, 0.0], locked=["joint7"])
    ref = ftik.solve(qp, "exact").x
    assert ref[6] == 0.0
    for name in BACKENDS:
        np.testing.assert_allclose(ftik.solve(qp, name).x, ref, atol=1e-6, rtol=0, err_msg=name)


def infeasible_qp(iiwa: ftik.Robot) -> ftik.FaultSetQP:
    # joints 1-4 locked: the wrist alone cannot move the EE at 1 m/s along x
    return ftik.build_qp(iiwa, THETA0, [1.0, 0.0, 0.0], locked=[0, 1, 2, 3])


@pytest.mark.parametrize("name", ["exact", *BACKENDS])
def test_infeasible_gives_least_squares_fallback(iiwa: ftik.Robot, name: str) -> None:
    qp = infeasible_qp(iiwa)
    sol = ftik.solve(qp, name)
    assert sol.status == "infeasible" and sol.fallback and not sol.feasible and sol.found
    assert sol.bound_violation == 0.0
    np.testing.assert_array_equal(sol.x[:4], 0.0)
    # no point in the box does better, on a random sample
    rng = np.random.default_rng(0)
    best = np.linalg.norm(qp.jacobian @ sol.x - qp.target_velocity)
    for u in rng.uniform(qp.lower, qp.upper, size=(2000, 7)):
        assert np.linalg.norm(qp.jacobian @ u - qp.target_velocity) >= best - 1e-12
    with pytest.raises(ftik.InfeasibleProblem, match="cannot be met") as err:
        ftik.solve(qp, name, strict=True)
    assert err.value.fallback is not None and err.value.fallback.fallback


def test_fallback_is_min_norm_among_least_squares() -> None:
    # J has a zero column: joint 2 never helps, so the min-norm fallback leaves it at 0
    jac = np.array([[1.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    qp = ftik.FaultSetQP(jac, [5.0, 1.0, 0.0], [-1, -1, -1], [1, 1, 1])
    sol = ftik.solve(qp, "exact")
    assert sol.fallback
    np.testing.assert_allclose(sol.x, [1.0, 0.0, 1.0], atol=1e-12)


def test_all_joints_locked_is_infeasible_not_a_crash() -> None:
    qp = ftik.FaultSetQP(np.ones((3, 7)), [0.1, 0, 0], np.zeros(7), np.zeros(7))
    for name in ["exact", *BACKENDS]:
        sol = ftik.solve(qp, name)
        assert sol.fallback and np.all(sol.x == 0.0)
    zero_target = ftik.FaultSetQP(np.ones((3, 7)), [0, 0, 0], np.zeros(7), np.zeros(7))
    assert ftik.solve(zero_target, "exact").status == "optimal"


def test_unknown_and_missing_solver() -> None:
    qp = PROBLEMS[0]
    with pytest.raises(ftik.SolverNotFound, match="unknown solver 'gurobi'"):
        ftik.solve(qp, "gurobi")
    register(BackendSpec("fake", ExactBackend, ("no_such_module_ftik",), "fake-solver-pkg", "test"))
    assert "fake" not in ftik.available_solvers()
    with pytest.raises(ftik.SolverNotFound, match="pip install fake-solver-pkg") as err:
        ftik.solve(qp, "fake")
    assert err.value.package == "fake-solver-pkg"


def test_solve_rejects_non_qp() -> None:
    with pytest.raises(ftik.InvalidInput, match="FaultSetQP"):
        ftik.solve("not a qp", "exact")  # type: ignore[arg-type]


def test_errors_form_one_tree() -> None:
    for exc in (ftik.InvalidInput, ftik.InfeasibleProblem, ftik.SolverNotFound, ftik.SolverFailed, ftik.UnknownRobot):
        assert issubclass(exc, ftik.FtikError)
    assert issubclass(ftik.InvalidInput, ValueError)


NATIVE = [s for s in BACKENDS if s.endswith("-native")]


def lock_changing_sequence(iiwa: ftik.Robot) -> list[ftik.FaultSetQP]:
    """A smooth trajectory of iiwa QPs whose locked set changes every 15 ticks and comes back to
    earlier sets (a persistent adapter resumes their warm state), with a lock at a non-zero
    velocity, an infeasible tick, a 6-row (pose) Jacobian and all joints locked in between."""
    rng = np.random.default_rng(3)
    locksets: list[list[int]] = [[6], [], [1, 6], [6], [2, 4], [], [1, 6], [0, 3, 5], [6]]
    qps = []
    q = THETA0.copy()
    for k in range(15 * len(locksets)):
        q = q + 0.01 * np.sin(0.05 * k + np.arange(7))
        locked = locksets[k // 15]
        qp = ftik.build_qp(iiwa, q, 0.05 * np.array([np.cos(0.1 * k), np.sin(0.1 * k), 0.2]), locked=locked)
        if k == 40:  # a joint held at a non-zero velocity: the target moves by J_j lo_j
            lo, hi = qp.lower.copy(), qp.upper.copy()
            lo[3] = hi[3] = 0.05
            qp = ftik.FaultSetQP(qp.jacobian, qp.target_velocity, lo, hi)
        qps.append(qp)
        if k == 50:
            qps.append(infeasible_qp(iiwa))
        if k in (70, 71):  # 6 rows, 6 free joints; then 6 rows, 5 free (over-determined)
            box = ftik.build_qp(iiwa, q, [0.0, 0.0, 0.0], locked=[6] if k == 70 else [2, 4])
            jac6 = np.vstack([qp.jacobian, rng.normal(size=(3, 7))])
            u0 = rng.uniform(box.lower, box.upper)
            qps.append(ftik.FaultSetQP(jac6, jac6 @ u0, box.lower, box.upper))
        if k == 90:
            qps.append(ftik.FaultSetQP(qp.jacobian, np.zeros(3), np.zeros(7), np.zeros(7)))
    return qps


@pytest.mark.parametrize("name", NATIVE)
def test_persistent_adapter_matches_fresh_ones(iiwa: ftik.Robot, name: str) -> None:
    """Warm state kept across ticks and free sets never leaks a wrong answer: one persistent
    Solver gives the same statuses and answers as a fresh Solver per tick."""
    persistent = ftik.Solver(name)
    for k, qp in enumerate(lock_changing_sequence(iiwa)):
        warm, fresh, ex = persistent.solve(qp), ftik.solve(qp, name), ftik.solve(qp, "exact")
        assert (warm.status, warm.fallback) == (fresh.status, fresh.fallback) == (ex.status, ex.fallback), k
        np.testing.assert_allclose(warm.x, fresh.x, atol=1e-6, rtol=0, err_msg=f"{name} tick {k}")
        np.testing.assert_allclose(warm.x, ex.x, atol=1e-6, rtol=0, err_msg=f"{name} tick {k}")
        np.testing.assert_array_equal(warm.x[qp.locked], qp.lower[qp.locked])
        if warm.status == "optimal":
            # quadprog reports an over-determined (dependent) J as inconsistent: ftik's
            # least-squares check then finds the problem feasible and its motion optimal
            via_ls = warm.info.get("via") == "least_squares_motion"
            assert warm.raw_status == ("infeasible" if via_ls else "optimal"), (k, warm.info)
            assert warm.feasible and not warm.fallback
            assert 0 < warm.backend_time_s <= warm.solve_time_s
            # the compiled check and numpy agree up to summation order
            assert abs(warm.equality_residual - qp.equality_residual(warm.x)) <= 1e-15
            assert abs(warm.bound_violation - qp.bound_violation(warm.x)) <= 1e-15
    persistent.reset()
    assert persistent.solve(PROBLEMS[0]).status == "optimal"


def test_bare_calls_agree_with_exact(iiwa: ftik.Robot) -> None:
    """The bare calls benchmarks/adapter_overhead.py times ftik against solve the same QPs."""
    from ftik.tools.bench.bare import BARE_CALLS

    qps = [qp for qp in lock_changing_sequence(iiwa) if qp.m == 3 and ftik.solve(qp, "exact").feasible]
    for bare_name, factory in BARE_CALLS.items():
        try:
            call = factory()
        except ImportError:
            continue  # library not installed
        for qp in qps:
            if qp.locked.all():
                continue  # nothing to solve: no library is asked
            np.testing.assert_allclose(call(qp), ftik.solve(qp, "exact").x, atol=1e-6, rtol=0, err_msg=bare_name)


@pytest.mark.parametrize("name", NATIVE)
def test_native_backend_copies_start_cold(name: str) -> None:
    import copy
    import pickle

    solver = ftik.Solver(name)
    for qp in PROBLEMS[:5]:
        solver.solve(qp)
    for clone in (pickle.loads(pickle.dumps(solver)), copy.deepcopy(solver)):
        assert clone.tolerances == solver.tolerances
        for qp in PROBLEMS[5:15]:
            np.testing.assert_allclose(clone.solve(qp).x, solver.solve(qp).x, atol=1e-7, rtol=0)


@pytest.mark.parametrize("name", NATIVE)
def test_native_backend_on_many_joints(name: str) -> None:
    """No limit on n from the elimination (free sets are cached by mask, not by bit field)."""
    solver = ftik.Solver(name)
    for qp in random_feasible_qps(3, seed=4, n=70):
        sol = solver.solve(qp)
        assert sol.status == "optimal", sol.info
        np.testing.assert_allclose(sol.x, ftik.solve(qp, "exact").x, atol=1e-6, rtol=0)
        np.testing.assert_array_equal(sol.x[qp.locked], 0.0)
