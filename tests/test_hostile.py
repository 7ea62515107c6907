"""Hostile input and bounded time (issue 14).

Every public entry point gets seeded random input (``benchmarks/hostile_input.py`` generates
and classifies it; hypothesis properties below add shrinking for the solve path). Expected: no
exception other than a clear :class:`ftik.FtikError`, no NaN, no locked joint moving (a joint
with ``lower == upper`` comes back exactly at its bound from every backend), nothing printed to
file descriptors 1/2 by C solvers, CLI errors as exit code 2 with a one-line message.

Two sizes, both with fixed seeds (hypothesis derandomized, numpy generators seeded):

* default run: a fast slice (~1 400 cases and 40 hypothesis examples per backend, ~10 s);
* ``FTIK_HOSTILE_FULL=1``: the full set (the benchmark's ~15 700 cases plus 2 000 hypothesis
  examples per backend, ~40 000 in all, a few minutes). ``python benchmarks/hostile_input.py``
  prints the same full set as a table of outcome classes and worst solve times.
"""

from __future__ import annotations

import importlib.util
import os
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ftik
from tests.conftest import benchmark_module

FULL = os.environ.get("FTIK_HOSTILE_FULL", "") not in ("", "0")
SCALE = 1.0 if FULL else 0.05
EXAMPLES = 2000 if FULL else 40
BACKENDS = ftik.available_solvers()


hostile = benchmark_module("hostile_input")


def _clean(tally: object, name: str) -> None:
    t = tally  # a hostile.Tally
    assert t.cases > 0, name  # type: ignore[attr-defined]
    assert t.outcomes.get("crash", 0) == 0, (name, t.examples)  # type: ignore[attr-defined]
    assert not t.flags, (name, dict(t.flags), t.examples)  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def api_tallies() -> dict[str, object]:
    return hostile.run(SCALE, seed=0, parts=("api",))


@pytest.mark.parametrize("entry", ["FaultSetQP", "build_qp", "Robot", "paths+faults"])
def test_api_entry_points_never_crash(api_tallies: dict[str, object], entry: str) -> None:
    _clean(api_tallies[entry], entry)
    assert api_tallies[entry].outcomes.get("invalid", 0) > 0  # type: ignore[attr-defined]  # bad input was generated


@pytest.fixture(scope="module")
def solve_tallies() -> dict[str, object]:
    return hostile.run(SCALE, seed=1, parts=("solve",))


@pytest.mark.parametrize("solver", BACKENDS)
def test_every_backend_answers_in_range_hostile_qps(solve_tallies: dict[str, object], solver: str) -> None:
    """Optimal, infeasible with fallback, or failed (said so): never an exception, a NaN, a
    moving locked joint or a word on stdout/stderr."""
    t = solve_tallies[f"solve[{solver}]"]
    _clean(t, solver)
    assert set(t.outcomes) <= {"optimal", "infeasible+fallback", "failed"}, t.outcomes  # type: ignore[attr-defined]


def test_short_simulations_and_cli() -> None:
    tallies = hostile.run(SCALE, seed=2, parts=("simulate", "cli"))
    for name, t in tallies.items():
        _clean(t, name)
    assert tallies["cli"].outcomes.get("answered", 0) == 0  # every command line held a bad value


def test_malformed_urdfs_are_refused_naming_what_is_wrong() -> None:
    """Every file of ``MALFORMED_URDFS`` (missing limits, zero or negative velocity, unknown joint
    types, bad XML, duplicate names, a frame fixed to the base, ...) is an ``InvalidInput`` whose
    message holds the parser's or ftik's reason (else flagged ``unexplained``); random mutations of
    valid files and ``ftik run --robot`` on bad files: no exception but an FtikError, no traceback,
    nothing printed by urdfdom."""
    tally = hostile.run(SCALE, seed=3, parts=("urdf",))["urdf"]
    _clean(tally, "urdf")
    assert tally.cases >= len(hostile.MALFORMED_URDFS) + 10  # type: ignore[attr-defined]
    assert tally.outcomes.get("invalid", 0) >= len(hostile.MALFORMED_URDFS)  # type: ignore[attr-defined]


def test_obstacles_capsules_and_collision_options() -> None:
    """Obstacles of every shape with bad fields (non-finite or mis-shaped centres and points,
    radii and half extents <= 0, zero normals, reflections and sheared rotations), capsules on
    frames the robot does not have and bad self-collision pairs (``Robot.with_capsules``), scenes
    that are not sequences of shapes, a ``self_collision`` that is not a bool or asks a robot
    without pairs, bad damper distances (``d_s >= d_i``) through ``QPController`` (and three of its
    ticks), ``build_qp`` and ``clearance``: every bad input an ``InvalidInput`` naming the field
    (else ``accepted_bad`` / ``unnamed``), every good one answered (else ``refused_good``), finite."""
    tallies = hostile.run(SCALE, seed=4, parts=("collision",))
    for name in ("shapes", "scene"):
        t = tallies[name]
        _clean(t, name)
        assert t.outcomes.get("invalid", 0) > 0 and t.outcomes.get("answered", 0) > 0, t.outcomes  # type: ignore[attr-defined]


# --- hypothesis: in-range QPs on every backend, with shrinking --------------------------------

HYP = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
               suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.mark.parametrize("solver", BACKENDS)
@HYP
@given(seed=st.integers(0, 2**32 - 1))
def test_hostile_qp_property(solver: str, seed: int, capfd: pytest.CaptureFixture[str]) -> None:
    qp = hostile.hostile_qp(np.random.default_rng(seed))
    sol = ftik.solve(qp, solver)
    assert np.all(np.isfinite(sol.x))
    assert np.array_equal(sol.x[qp.locked], qp.lower[qp.locked])
    assert sol.status in ("optimal", "infeasible", "max_iter", "failed")
    out, err = capfd.readouterr()
    assert out == "" and err == "", (out, err)


# --- inputs that used to print or spin --------------------------------------------------------


def _tiny_row_qp() -> ftik.FaultSetQP:
    """A 1e-150 row next to a physical one, a target of 1e11 on it: OSQP (via qpsolvers, rows
    scaled up) printed ``ERROR in validate_data``; ProxQP spun for seconds."""
    jac = np.array([[1e-150, 0.0, 3e-150], [1.0, 2.0, 0.5]])
    return ftik.FaultSetQP(jac, np.array([1e11, 0.3]), -np.ones(3), np.ones(3))


def _near_limits_qp() -> ftik.FaultSetQP:
    jac = np.array([[1e12, -1e-150, 0.0, 7.0], [1e-100, 1e12, 1e-150, 0.0], [0.0, 0.0, 0.0, 1e-150]])
    return ftik.FaultSetQP(jac, np.array([1e12, -1e-150, 1e-8]), np.array([-1e12, -1e-150, 0.0, 2.0]),
                           np.array([1e-150, 1e12, 0.0, 2.0]))


@pytest.mark.parametrize("make", [_tiny_row_qp, _near_limits_qp])
@pytest.mark.parametrize("solver", BACKENDS)
def test_no_solver_output_near_the_range_limits(solver: str, make: object, capfd: pytest.CaptureFixture[str]) -> None:
    qp = make()  # type: ignore[operator]
    t0 = time.perf_counter()
    sol = ftik.solve(qp, solver)
    assert time.perf_counter() - t0 < 2.0
    assert np.all(np.isfinite(sol.x)) and np.array_equal(sol.x[qp.locked], qp.lower[qp.locked])
    out, err = capfd.readouterr()
    assert out == "" and err == "", (solver, out, err)


def test_proxqp_native_no_longer_spins_on_mixed_row_scales() -> None:
    if "proxqp-native" not in BACKENDS:
        pytest.skip("proxsuite not installed")
    jac = np.array([[7.6e-8, -5.9e-30, -9.4e-30, -8.7e-150], [0.0, 7.6e3, 2.6e-8, 3.7]])
    qp = ftik.FaultSetQP(jac, np.array([1e-29, -9.8e3]), np.array([-7e11, 3.7, -5e3, -9.5]),
                         np.array([9e8, 3.7, 1.8e8, -9.5]))
    solver = ftik.Solver("proxqp-native")
    solver.solve(qp)
    t0 = time.perf_counter()
    solver.solve(qp)
    assert time.perf_counter() - t0 < 0.5  # was ~4 s


def test_proxqp_through_qpsolvers_is_capped_like_the_native_one() -> None:
    """A hostile problem (one row of 1e-14 m/rad, an unreachable 5e-3 m/s target, boxes down to
    1e-145) on which qpsolvers' functional ProxQP call ran up to 1500 inner iterations per outer
    one (236 140 in all, 3.5 s): the ``proxqp`` backend now stops at max_iter x max_iter_in inner iterations, as
    ``proxqp-native`` does, and the call returns within a budget (a generous 2 s: ~0.2 s now)."""
    if "proxqp" not in BACKENDS:
        pytest.skip("proxsuite not installed")
    jac = np.array([[4.5201450982456254e-15, -1.10514398725752e-14, -2.5316958504409694e-15, 6.980641733333368e-15,
                     6.079717828214983e-15, -6.1209408269128736e-15, 1.426124696217636e-16]])  # fmt: skip
    lower = np.array([-9.037826489107097e-121, -1e12, 4.216542651378415e-145, -1.2641004747243805e-16,
                      1.435777525075942e-118, -1.0861737486616056e-68, -7.257648784213954e-48])  # fmt: skip
    upper = np.array([8.623636593582866e-126, 0.0, 7.85058383544233e-104, 8.683285064334895e-141,
                      1.435777525075942e-118, 4.102566818199981e-66, 1e12])  # fmt: skip
    qp = ftik.FaultSetQP(jac, np.array([0.005094911874688602]), lower, upper)
    from ftik.solvers.qpsolvers_backend import TOLERANCES, QpsolversBackend

    backend = QpsolversBackend("proxqp")
    backend.run(qp)  # imports and compiled helpers load here
    t0 = time.perf_counter()
    raw = backend.run(qp)
    elapsed = time.perf_counter() - t0
    cap = TOLERANCES["proxqp"]["max_iter"] * TOLERANCES["proxqp"]["max_iter_in"]
    assert raw.status == "failed" and raw.iterations is not None and 0 < raw.iterations <= cap
    assert elapsed < 2.0
    sol = ftik.Solver("proxqp").solve(qp)  # and through the Solver: the fallback answers
    assert np.all(np.isfinite(sol.x)) and np.array_equal(sol.x[qp.locked], qp.lower[qp.locked])


def test_row_scaling_is_exact_powers_of_two_within_limits() -> None:
    """scale_rows (compiled, in place): row max-norms to [0.5, 1) by powers of two (a zero row
    0.5), a row scaled up only as far as its target stays <= 1e20 (a zero target, whose
    exponent is 0, lets it be scaled down only: the rule of the numpy version it replaced); J and
    the target multiplied exactly."""
    from ftik.solvers.qpsolvers_backend import scale_rows

    rng = np.random.default_rng(3)
    for _ in range(500):
        m, n = rng.integers(1, 5), rng.integers(1, 8)
        jac = 10.0 ** rng.uniform(-150, 12, (m, n)) * rng.choice([-1.0, 0.0, 1.0], (m, n))
        target = 10.0 ** rng.uniform(-150, 12, m) * rng.choice([-1.0, 0.0, 1.0], m)
        a, b, s = jac.copy(), target.copy(), np.full(m, np.nan)
        scale_rows(a, b, s)
        mant, _ = np.frexp(s)
        assert np.all(mant == 0.5)  # powers of two
        np.testing.assert_array_equal(a, jac * s[:, None])
        np.testing.assert_array_equal(b, target * s)
        row = np.abs(a).max(axis=1)
        zero = row == 0.0
        assert np.all(s[zero] == 0.5)
        capped = ~zero & (row < 0.5)  # scaled up less, to keep the target in range
        assert np.all((row[~zero & ~capped] >= 0.5) & (row[~zero & ~capped] < 1.0))
        assert np.all((np.abs(b) <= 1e20) | (s <= 1.0))
        assert np.all(s[capped] >= 1.0) and np.all((np.abs(b[capped]) > 0.5e20) | (b[capped] == 0.0))


# --- exceptions become statuses -------------------------------------------------------------


class _Raising:
    tolerances: dict[str, float] = {}

    def __init__(self, exc: Exception) -> None:
        self.exc = exc
        self.resets = 0

    def run(self, qp: ftik.FaultSetQP) -> object:
        raise self.exc

    def reset(self) -> None:
        self.resets += 1


@pytest.mark.parametrize("exc", [np.linalg.LinAlgError("SVD did not converge"), ValueError("x"),
                                 FloatingPointError("overflow"), MemoryError(), KeyError("k")])
def test_backend_exception_is_a_failed_status(exc: Exception) -> None:
    backend = _Raising(exc)
    solver = ftik.Solver.from_backend(backend, "raising")  # type: ignore[arg-type]
    feasible = ftik.FaultSetQP(np.ones((1, 2)), [0.5], [-1.0, -1.0], [1.0, 1.0])
    sol = solver.solve(feasible)
    assert sol.status == "failed" and not sol.found and type(exc).__name__ in sol.info["error"]
    assert backend.resets == 1  # no state that saw the exception survives
    infeasible = feasible.with_target([5.0])
    sol = solver.solve(infeasible)
    assert sol.status == "infeasible" and sol.fallback and sol.equality_residual == pytest.approx(3.0)
    with pytest.raises(ftik.SolverFailed):
        ftik.Solver.from_backend(_Raising(exc), "raising", strict=True).solve(feasible)  # type: ignore[arg-type]


# --- the time budget ------------------------------------------------------------------------


class _Slow:
    """A backend that takes ``seconds`` and then reports a failure (or ``status``)."""

    tolerances: dict[str, float] = {}

    def __init__(self, seconds: float, status: str = "max_iter") -> None:
        self.seconds, self.status = seconds, status
        self.limit: float | None = None

    def run(self, qp: ftik.FaultSetQP) -> object:
        from ftik.solvers.base import RawResult

        time.sleep(self.seconds)
        return RawResult(np.zeros(qp.n) if self.status == "optimal" else None, self.status)

    def reset(self) -> None:
        pass

    def set_time_limit(self, seconds: float) -> None:
        self.limit = seconds


def _budgeted(backend: _Slow, budget: float, strict: bool = False) -> ftik.Solver:
    solver = ftik.Solver.from_backend(backend, "slow", strict=strict, time_limit_s=budget)  # type: ignore[arg-type]
    assert backend.limit == budget
    return solver


def test_time_budget_validated_and_passed_to_the_library() -> None:
    for bad in (0.0, -1.0, float("nan"), float("inf"), "soon"):
        with pytest.raises(ftik.InvalidInput, match="time_limit_s"):
            ftik.Solver("exact", time_limit_s=bad)  # type: ignore[arg-type]
    for name in ("osqp-native", "clarabel-native", "daqp-native"):
        if name in BACKENDS:
            assert ftik.Solver(name, time_limit_s=2e-3).backend.options["time_limit"] == 2e-3
    for name in ("osqp", "clarabel", "daqp"):
        if name in BACKENDS:
            assert ftik.Solver(name, time_limit_s=2e-3).backend.options["time_limit"] == 2e-3


def test_time_budget_gives_the_fallback() -> None:
    feasible = ftik.FaultSetQP(np.ones((1, 2)), [0.5], [-1.0, -1.0], [1.0, 1.0])
    sol = _budgeted(_Slow(0.02), 0.005).solve(feasible)
    assert sol.status == "time_limit" and sol.fallback and sol.found
    np.testing.assert_allclose(sol.x, [0.25, 0.25], atol=1e-12)  # the least-squares motion is the optimum here
    assert sol.solve_time_s < 0.02 + 0.005  # the sleep plus a bounded fallback
    infeasible = feasible.with_target([5.0])
    sol = _budgeted(_Slow(0.02), 0.005).solve(infeasible)
    assert sol.status == "infeasible" and sol.fallback
    with pytest.raises(ftik.SolverFailed, match="budget"):
        _budgeted(_Slow(0.02), 0.005, strict=True).solve(feasible)
    with pytest.raises(ftik.InfeasibleProblem):
        _budgeted(_Slow(0.02), 0.005, strict=True).solve(infeasible)
    # a checked optimum that arrives late is kept (the time is spent either way), and flagged
    late = _budgeted(_Slow(0.01, "optimal"), 0.005).solve(ftik.FaultSetQP(np.ones((1, 2)), [0.0], [-1.0, -1.0],
                                                                          [1.0, 1.0]))
    assert late.status == "optimal" and late.info["over_budget"] > 0.005


@pytest.mark.parametrize("solver", BACKENDS)
def test_time_budget_on_every_backend(solver: str) -> None:
    qp = _tiny_row_qp()
    budgeted = ftik.Solver(solver, time_limit_s=5e-3)
    budgeted.solve(qp)  # warm-up (imports, compilation)
    t0 = time.perf_counter()
    sol = budgeted.solve(qp)
    elapsed = time.perf_counter() - t0
    assert sol.status in ("optimal", "infeasible", "time_limit", "failed", "max_iter")
    assert np.all(np.isfinite(sol.x))
    assert elapsed < 0.5
    assert ftik.solve(qp, solver, time_limit_s=1.0).status in ("optimal", "infeasible", "failed", "max_iter")


# --- soak with measurement noise (short form of benchmarks/soak.py --observer --noise) --------


def test_short_noisy_soak_with_observer(iiwa: ftik.Robot) -> None:
    path = Path(__file__).resolve().parent.parent / "benchmarks" / "soak.py"
    spec = importlib.util.spec_from_file_location("ftik_bench_soak_noise", path)
    assert spec is not None and spec.loader is not None
    soak = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(soak)
    res = soak.soak(minutes=0.5, dt=1e-2, seed=0, observer=True, robot=iiwa, noise=1e-3)
    assert res["noise"] == 1e-3 and res["finite"] and res["failed_ticks"] == 0
    assert res["detection"]["n_false_alarms"] == 0, res["detection"]
