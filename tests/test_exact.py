"""The compiled exact solver: 100 % on the seeded generator sets, certified infeasibility,
the njit kernel's interface, warm starts."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numba as nb
import numpy as np
import pytest

import ftik
from ftik.solvers import exact as ex
from ftik.solvers.exact_backend import ExactBackend
from ftik.solvers.fallback import least_squares_motion
from ftik.solvers.tick.settle import keep_warm
from tests.qp_problems import check_answer, hard_iiwa_qps, random_iiwa_qps, reference_optimum


def sensitivity_slack(qp: ftik.FaultSetQP, x: np.ndarray, lam: np.ndarray, ref: np.ndarray) -> float:
    """How much ``|u|^2`` may differ between two answers that meet ``J u = v`` only up to their
    residuals: the optimal value moves by ``-2 lambda^T dv`` when the target moves by ``dv``, so
    ``2 |lambda|_1 (|J x - v| + |J ref - v|)`` (first order). For multipliers of 1e10 and more
    (free Jacobian near rank 2) a residual of 1e-12, well inside the answer check's 1e-9
    (docs/design.md, metrics), buys a visibly smaller norm; ``reference_optimum`` takes the
    smallest-norm candidate, which is then the one that spent the most residual."""
    return 2.0 * float(np.abs(lam).sum()) * (qp.equality_residual(x) + qp.equality_residual(ref))


@pytest.mark.parametrize(
    "generator",
    [random_iiwa_qps, hard_iiwa_qps, partial(hard_iiwa_qps, frame_jacobian=True)],
    ids=["random", "hard", "hard-frame"],
)
def test_exact_succeeds_on_every_generated_problem(generator: Callable[[], list[ftik.FaultSetQP]]) -> None:
    """Status optimal and the answer check (docs/design.md, metrics) on every problem; the norm criterion is judged with
    the first-order sensitivity of the optimal value to the residuals (see
    :func:`sensitivity_slack`). The equality, the box and the distance to ``u*`` on
    well-conditioned optima are checked exactly as ``check_answer`` does."""
    explained = []
    for k, qp in enumerate(generator()):
        sol = ftik.solve(qp, "exact")
        assert sol.status == "optimal" and sol.raw_status == "optimal" and not sol.fallback, (k, sol.raw_status)
        assert sol.equality_residual <= ex.TOLERANCE * (1.0 + float(np.abs(qp.target_velocity).max())) + 1e-15
        assert sol.bound_violation == 0.0
        ref = reference_optimum(qp)
        msg = check_answer(qp, sol.x, ref)
        if msg is None:
            continue
        assert msg.startswith("|x|^2"), (k, msg)
        assert sol.dual is not None
        excess = float(sol.x @ sol.x - ref @ ref)
        assert excess <= 1e-9 + sensitivity_slack(qp, sol.x, sol.dual, ref), (k, msg, excess)
        explained.append(k)
    # the reference artefact is rare: if it grows, something else is going on
    assert len(explained) <= 15, explained  # 10 of 300 hard ones today (none of the random)


def test_degenerate_bound_joint_near_a_straight_wrist_is_solved() -> None:
    """Hard problem 267 with ``computeFrameJacobian``'s Jacobian (wrist 6.8e-6 rad from straight,
    free Jacobian sigma_min 6.3e-7, ``|lambda|`` 4e4): at the optimum joint 6 (index 5) sits at
    its lower bound with a zero multiplier. Each Newton iterate either frees it, and the face's
    minimum-norm solve puts it 9.3e-12 below its bound (clipped, the equality then misses by
    7.7e-13 against 1.4e-13), or binds joint 3 (index 2), which is free at the optimum; the
    iteration used to end ``max_iter`` after 21 steps. The face polish must hold the joint at its
    bound and certify that face. That face's free Jacobian has rank 2 (joint 7's column is 2e-17),
    so the multiplier is free along null(J_F^T); the polish picks the component that minimises the
    certified gap and certifies at the third Newton iterate (keeping the Newton iterate's own
    component, it certifies only at the 18th)."""
    qp = hard_iiwa_qps(268, frame_jacobian=True)[267]
    raw = ExactBackend(warm_start=False).run(qp)
    assert raw.status == "optimal" and raw.x is not None and raw.dual is not None, raw.status
    assert raw.iterations <= 5
    assert qp.equality_residual(raw.x) <= ex.TOLERANCE * (1.0 + float(np.abs(qp.target_velocity).max()))
    assert qp.bound_violation(raw.x) == 0.0
    assert raw.x[5] == qp.lower[5]  # the degenerate joint, held at its bound
    ref = reference_optimum(qp)
    assert check_answer(qp, raw.x, ref) is None, check_answer(qp, raw.x, ref)


def infeasible_iiwa_qps(count: int, seed: int) -> list[tuple[ftik.FaultSetQP, float]]:
    """iiwa QPs whose target is 2-20x beyond a point of the box, with the shortfall of the
    least-squares motion (> 1e-6: clearly infeasible, kept), and near-infeasible ones."""
    rng = np.random.default_rng(seed)
    base = random_iiwa_qps(count, seed) + hard_iiwa_qps(count, seed + 1)
    out = []
    for qp in base:
        lo, hi = qp.lower, qp.upper
        u0 = rng.uniform(lo, hi) * rng.uniform(2.0, 20.0)
        bad = ftik.FaultSetQP(qp.jacobian, qp.jacobian @ u0 + rng.normal(size=3) * 1e-3, lo, hi)
        out.append((bad, least_squares_motion(bad)[1]))
    return out


def test_infeasible_problems_are_reported_infeasible() -> None:
    """Clearly infeasible: the backend itself certifies "infeasible"; the registry reports
    infeasible with the fallback. Never a false "optimal"."""
    cases = infeasible_iiwa_qps(100, 11)
    clear = [(qp, s) for qp, s in cases if s > 1e-6]
    assert len(clear) > 100
    backend = ExactBackend(warm_start=False)
    certified = 0
    for qp, _ in clear:
        raw = backend.run(qp)
        assert raw.status != "optimal"
        certified += raw.status == "infeasible"
        sol = ftik.solve(qp, "exact")
        assert sol.status == "infeasible" and sol.fallback and not sol.feasible
    assert certified >= 0.95 * len(clear), (certified, len(clear))
    # whatever the shortfall, an "optimal" answer must meet J u = v to the tolerance
    for qp, _ in cases:
        u, _, status, _ = ex.dual_newton(qp.jacobian, qp.target_velocity, qp.lower, qp.upper)
        if status == "optimal":
            assert qp.equality_residual(u) <= 1e-12 * (1 + np.abs(qp.target_velocity).max())


@nb.njit(cache=False)
def _call_from_njit(
    jac: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray, lam: np.ndarray, u: np.ndarray, max_iter: int
) -> tuple[int, int]:
    # max_iter an argument, not the literal 100 here: numba would compile a specialisation of the
    # kernel for that literal, where this one is the read-only specialisation the Python call below uses
    return ex.dual_newton_kernel(jac, v, lo, hi, lam, u, ex.TOLERANCE, max_iter)


def test_kernel_callable_from_njit_with_read_only_inputs() -> None:
    qp = random_iiwa_qps(1, 5)[0]
    assert not qp.jacobian.flags.writeable
    lam, u = np.zeros(3), np.empty(7)
    code, it = _call_from_njit(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, lam, u, 100)
    assert code == ex.OPTIMAL and ex.STATUS[code] == "optimal" and it >= 1
    ref = ftik.solve(qp, "quadprog").x
    np.testing.assert_allclose(u, ref, atol=1e-10)
    # warm start: the multiplier in/out lands on the same answer with no Newton step
    u2 = np.empty(7)
    code, it = ex.dual_newton_kernel(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, lam, u2, ex.TOLERANCE, 100)
    assert code == ex.OPTIMAL and it == 0
    np.testing.assert_allclose(u2, u, atol=1e-14)


def test_pose_rows_m6() -> None:
    """m = 6 (pose task): agrees with quadprog."""
    rng = np.random.default_rng(4)
    for _ in range(50):
        jac = rng.normal(size=(6, 7))
        lo, hi = -rng.uniform(0.2, 1, 7), rng.uniform(0.2, 1, 7)
        qp = ftik.FaultSetQP(jac, jac @ rng.uniform(lo, hi), lo, hi)
        u, _, status, _ = ex.dual_newton(qp.jacobian, qp.target_velocity, qp.lower, qp.upper)
        assert status == "optimal"
        np.testing.assert_allclose(u, ftik.solve(qp, "quadprog").x, atol=1e-9)


def test_warm_backend_matches_cold_on_a_sequence(iiwa: ftik.Robot) -> None:
    warm, cold = ExactBackend(), ExactBackend(warm_start=False)
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, 7)
    lo, hi = -np.full(7, 0.3), np.full(7, 0.3)
    lo[2] = hi[2] = 0.0
    for k in range(300):
        q = q + rng.normal(size=7) * 1e-3
        jac = iiwa.jacobian(q)
        qp = ftik.FaultSetQP(jac, jac @ rng.uniform(lo, hi) * 0.5 + 0.05 * np.sin(0.01 * k), lo, hi)
        a, b = warm.run(qp), cold.run(qp)
        assert a.status == b.status
        if a.x is not None and b.x is not None:
            np.testing.assert_allclose(a.x, b.x, atol=1e-9)


def test_a_warm_multiplier_beyond_rounding_ends_early() -> None:
    """A warm multiplier of 1e17 (an unrelated previous problem's, near a singular pose) leaves
    every ``z = -J^T lambda`` clipped, and the Newton steps soon fall below the rounding of
    ``lambda`` (``lambda + t s == lambda``): the kernel stops there instead of spending its
    100-step cap (it did), and the backend's cold retry solves the problem."""
    qp = random_iiwa_qps(3)[2]
    lam0 = 1e17 * np.array([0.3, 0.15, -1.0])
    lam, u = lam0.copy(), np.empty(7)
    code, it = ex.dual_newton_kernel(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, lam, u, ex.TOLERANCE, 100)
    assert code == ex.MAX_ITER and it <= 20, (code, it)
    backend = ExactBackend()
    keep_warm(backend.kernel._alone.get(3, 7), lam0)  # the multiplier a previous run would hold
    raw = backend.run(qp)
    assert raw.status == "optimal" and raw.x is not None and raw.iterations <= 30, (raw.status, raw.iterations)
    np.testing.assert_allclose(raw.x, ftik.solve(qp, "quadprog").x, atol=1e-9)


@pytest.mark.parametrize("frame_jacobian", [False, True], ids=["hard", "hard-frame"])
def test_certificate_never_fires_on_feasible_problems_warm_chained(frame_jacobian: bool) -> None:
    """The hard problems (all feasible), each warm-started from the previous one's multiplier
    (up to 1e17 near a singular pose, where ``J^T y`` cancels): never "infeasible". With a
    certificate scaled by ``|J^T y|`` instead of a bound on its rounding, problem 145 of the
    ``computeFrameJacobian`` set was certified infeasible after 144's multiplier of 1e17."""
    lam, u = np.zeros(3), np.empty(7)
    for k, qp in enumerate(hard_iiwa_qps(frame_jacobian=frame_jacobian)):
        code, _ = ex.dual_newton_kernel(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, lam, u, ex.TOLERANCE, 100)
        assert code != ex.INFEASIBLE, k
        if code != ex.OPTIMAL:
            lam[:] = 0.0
