"""``ftik bench`` end to end on a short run, and the baselines on their own.

No timing is asserted here (timings belong in ``benchmarks/``): only that the timing fields are
filled, and the accuracy bounds every backend is held to (1e-6 rad/s from exact; docs/design.md,
metrics).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import ftik
from ftik.controllers import QPController
from ftik.controllers.baselines import FaultUnawareBackend, PinvBackend, baseline_solver
from ftik.controllers.pink import PinkIK, pink_available
from ftik.faults import JointLock
from ftik.paths import Circle
from ftik.scenarios import run_scenario
from ftik.simulation import simulate
from ftik.tools import bench
from ftik.tools.cli import main
from tests.conftest import THETA0, random_feasible_qps

FIELDS = [
    "solver", "tolerances", "max_position_error_m", "max_deviation_from_exact", "max_equality_residual",
    "max_bound_violation", "median_solve_us", "p95_solve_us", "p99_solve_us", "median_tick_us", "p99_tick_us",
    "wall_s", "ticks", "failures",
]  # fmt: skip
QP_BACKENDS = list(ftik.available_solvers())


@pytest.fixture(scope="module")
def bench_json(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("bench") / "out"
    solvers = ",".join(QP_BACKENDS + ["pinv", "unaware-qp"])
    rc = main(["bench", "--scenario", "paper-circle", "--duration", "0.3", "--repeat", "1",
               "--solvers", solvers, "--out", str(out)])  # fmt: skip
    assert rc == 0
    assert (out / "bench.png").stat().st_size > 1000
    return json.loads((out / "bench.json").read_text())


def test_bench_json_has_every_field(bench_json: dict) -> None:
    for key in ("command", "machine", "records", "timing", "ratios", "problems", "qp_build_in_solve_time"):
        assert key in bench_json, key
    assert bench_json["qp_build_in_solve_time"] is False and bench_json["qp_build_in_tick_time"] is True
    for key in ("platform", "cpu", "python", "numpy"):
        assert bench_json["machine"][key], key
    assert bench_json["command"].startswith("ftik bench --scenario paper-circle --repeat 1")
    names = [r["solver"] for r in bench_json["records"]]
    assert names == QP_BACKENDS + ["pinv", "unaware-qp"]
    for r in bench_json["records"]:
        assert r["error"] is None, (r["solver"], r["error"])
        for key in FIELDS:
            assert r[key] is not None, (r["solver"], key)
        assert r["ticks"] == bench_json["problems"] == 301
        assert r["median_solve_us"] > 0 and r["p99_solve_us"] >= r["median_solve_us"]
        assert r["max_tick_us"] >= r["p999_tick_us"] >= r["p99_tick_us"] and r["tick_over_floor"] > 0
        split = r["feasible_ticks"]["ticks"] + r["infeasible_ticks"]["ticks"]
        assert split == bench_json["problems"], r["solver"]
    assert bench_json["floor"]["median"] > 0
    assert bench_json["ratios"]["fastest_tick"]["solver"] in QP_BACKENDS


def test_bench_accuracy_bounds(bench_json: dict) -> None:
    recs = {r["solver"]: r for r in bench_json["records"]}
    for name in ["exact"] + (["pdnn"] if "pdnn" in recs else []):
        assert recs[name]["max_deviation_from_exact"] <= 1e-6, name
        assert recs[name]["max_position_error_m"] <= 2e-5, name
    for name in QP_BACKENDS:
        r = recs[name]
        dev = r["max_deviation_from_exact"]
        assert dev <= 1e-6 and r["within_bound"], (name, dev)
        assert r["max_bound_violation"] <= 1e-9 and r["failures"] == 0, name
        assert r["max_locked_velocity"] == 0.0, name  # joint 7 is locked from t = 0
    assert recs["exact"]["max_deviation_from_exact"] <= 1e-12
    assert recs["pinv"]["kind"] == "baseline" and recs["pinv"]["max_locked_velocity"] == 0.0


def test_bench_refuses_to_clobber_and_rejects_unknown_solver(tmp_path: Path) -> None:
    out = tmp_path / "b"
    out.mkdir()
    (out / "bench.json").write_text("{}")
    args = ["bench", "--duration", "0.01", "--repeat", "1", "--solvers", "exact", "--out", str(out)]
    assert main(args) == 2
    assert (out / "bench.json").read_text() == "{}"
    other = tmp_path / "c"
    assert main(["bench", "--duration", "0.01", "--solvers", "exact,nosuch", "--out", str(other)]) == 2


def test_pink_row_or_skip_message(tmp_path: Path) -> None:
    result = bench.run_bench("paper-circle", ["exact", "pink"], repeat=1, duration=0.05)
    names = [r.solver for r in result.records]
    if pink_available():
        pink = result.record("pink")
        assert pink.error is None and pink.failures == 0
        assert pink.max_locked_velocity is not None and pink.max_locked_velocity < 1e-12  # box limit freezes joint 7
        dev = pink.max_deviation_from_exact
        assert dev is not None and dev < 1e-4  # soft task: close to, not at, the optimum
        assert "pink_solve_ik_over_fastest_tick" in result.ratios
    else:
        assert "pink" not in names
        assert any("pip install pin-pink" in s["reason"] for s in result.skipped)
    md = bench.markdown_table(result)
    assert md.startswith("| solver |") and "Machine:" in md and "Command:" in md


# ---------------------------------------------------------------------------------------------
# Baselines on their own


def test_pinv_leaves_locked_joint_at_zero_and_meets_task_when_no_bound_active() -> None:
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(200):
        jac = rng.normal(size=(3, 7))
        locked = rng.choice(7, size=rng.integers(1, 4), replace=False)
        lo, hi = -np.full(7, 10.0), np.full(7, 10.0)  # wide box: no bound active
        lo[locked] = hi[locked] = 0.0
        qp = ftik.FaultSetQP(jac, rng.normal(size=3), lo, hi)
        u = PinvBackend().run(qp).x
        assert u is not None
        np.testing.assert_array_equal(u[locked], 0.0)
        assert qp.equality_residual(u) < 1e-12
        if qp.bound_violation(u) == 0.0:  # then it is the optimum of (6)
            np.testing.assert_allclose(u, ftik.solve(qp, "exact").x, atol=1e-10)
            checked += 1
    assert checked > 150


def test_pinv_reports_bound_violations_instead_of_hiding_them() -> None:
    violated = 0
    solver = baseline_solver("pinv", ftik.load_robot("iiwa7"))
    for qp in random_feasible_qps(100, seed=4):
        sol = solver.solve(qp)
        np.testing.assert_array_equal(sol.x[qp.locked], 0.0)
        assert sol.bound_violation == qp.bound_violation(sol.x)
        violated += sol.bound_violation > 1e-6
    assert violated > 10  # tight boxes: the pseudoinverse leaves them, and the record says so


def test_fault_unaware_backend_is_exact_without_locks_and_wrong_with_them() -> None:
    qd_max = np.ones(7)
    for qp in random_feasible_qps(50, seed=5):
        free_box = ftik.FaultSetQP(qp.jacobian, qp.target_velocity, -qd_max, qd_max)
        raw = FaultUnawareBackend(qd_max).run(free_box)
        assert raw.x is not None
        np.testing.assert_allclose(raw.x, ftik.solve(free_box, "exact").x, atol=1e-12)
    qp = ftik.FaultSetQP(np.eye(3, 7) + 0.1, np.array([0.3, -0.2, 0.1]), -qd_max, qd_max)
    locked = ftik.FaultSetQP(qp.jacobian, qp.target_velocity, np.r_[0.0, -qd_max[1:]], np.r_[0.0, qd_max[1:]])
    raw = FaultUnawareBackend(qd_max).run(locked)
    assert raw.x is not None and raw.x[0] == 0.0 and raw.info["commanded"][0] != 0.0
    assert locked.equality_residual(raw.x) > 1e-3  # the plant's lock spoils J u = v


def test_fault_unaware_closed_loop_is_clearly_worse(iiwa: ftik.Robot) -> None:
    path = Circle(iiwa.position(THETA0), 0.2, 30.0, "xy")
    faults = [JointLock("joint3", 0.1), JointLock("joint7", 0.0)]
    # the paper's box (no acceleration window): a lock is then absorbed within the tick it starts
    aware = simulate(iiwa, path, faults, QPController(iiwa, accel_limit=None), duration=0.6, q0=THETA0, aware=True)
    unaware = simulate(iiwa, path, faults, QPController(iiwa, accel_limit=None), duration=0.6, q0=THETA0, aware=False)
    pinv = simulate(iiwa, path, faults, QPController(iiwa, baseline_solver("pinv", iiwa)), duration=0.6, q0=THETA0)
    e_aware, e_unaware = aware.position_error.max(), unaware.position_error.max()
    assert e_aware < 2e-5
    assert e_unaware > 1000 * e_aware and e_unaware > 5e-6  # every tick loses joint 3's share
    np.testing.assert_array_equal(pinv.q[200:, 2], pinv.q[200, 2])  # locked joint frozen
    assert pinv.position_error.max() < 2e-5  # no bound active on this short stretch


@pytest.mark.skipif(not pink_available(), reason="pink not installed (pip install pin-pink)")
def test_pink_freezes_locked_joints_and_tracks(iiwa: ftik.Robot) -> None:
    ik = PinkIK(iiwa, dt=1e-3)
    q = THETA0.copy()
    target = iiwa.position(q) + np.array([1e-5, -2e-5, 1e-5])
    lo, hi = -iiwa.qd_max.copy(), iiwa.qd_max.copy()
    lo[[2, 6]] = hi[[2, 6]] = 0.0
    ik.update(q, target, lo, hi)
    u = ik.solve()
    assert np.max(np.abs(u[[2, 6]])) < 1e-12
    jac = iiwa.jacobian(q)
    np.testing.assert_allclose(jac @ u, (target - iiwa.position(q)) / 1e-3, atol=1e-5)


def test_pink_missing_names_the_package(monkeypatch: pytest.MonkeyPatch, iiwa: ftik.Robot) -> None:
    import builtins

    real_import = builtins.__import__

    def no_pink(name: str, *args: object, **kwargs: object) -> object:
        if name == "pink" or name.startswith("pink."):
            raise ImportError("no pink")
        return real_import(name, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(builtins, "__import__", no_pink)
    with pytest.raises(ftik.SolverNotFound, match="pip install pin-pink"):
        PinkIK(iiwa)
    assert not pink_available()


def test_pdnn_ode_is_closed_loop_only() -> None:
    result = bench.run_bench("paper-circle", ["exact", "pdnn-ode"], repeat=1, duration=0.1)
    ode = result.record("pdnn-ode")
    assert ode.error is None, ode.error
    assert ode.kind == "closed-loop" and ode.problems is None
    for key in ("max_deviation_from_exact", "max_equality_residual", "median_solve_us", "solve_ratio"):
        assert getattr(ode, key) is None, key  # N/A: the network never sees the recorded problems
    assert ode.ticks == 101 and ode.median_tick_us is not None and ode.median_tick_us > 0 and ode.tolerances
    assert ode.max_position_error_m is not None and ode.max_position_error_m < 2e-4  # the paper's bound
    assert "N/A" in bench.markdown_table(result).splitlines()[3]


def test_bench_skips_pink_with_install_hint_when_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins

    real_import = builtins.__import__

    def no_pink(name: str, globals: object = None, locals: object = None, fromlist: object = (),
                level: int = 0) -> object:
        if level == 0 and (name == "pink" or name.startswith("pink.")):  # not ftik.controllers.pink
            raise ImportError("no pink")
        return real_import(name, globals, locals, fromlist, level)  # type: ignore[arg-type]

    monkeypatch.setattr(builtins, "__import__", no_pink)
    result = bench.run_bench("paper-circle", ["exact", "pink"], repeat=1, duration=0.02)
    assert [r.solver for r in result.records] == ["exact"]
    assert result.skipped == [{"solver": "pink", "reason": "the pink baseline needs pink: pip install pin-pink"}]
    assert "Skipped pink: the pink baseline needs pink: pip install pin-pink" in bench.markdown_table(result)


def test_recorded_problems_are_the_ones_the_closed_loop_solved(iiwa: ftik.Robot) -> None:
    """The scenario's own run (the paper's box on a paper scenario: no acceleration window, so the
    replan at joint 3's lock at 5 s is the paper's, and every recorded box is the fault box)."""
    from ftik.qp import fault_box

    rec = bench.record_problems("paper-circle", 5.1, iiwa)
    traj = run_scenario("paper-circle", "exact", duration=5.1, robot=iiwa)
    np.testing.assert_array_equal(rec.q, traj.q)
    np.testing.assert_array_equal(rec.reference, traj.qd_cmd)  # same QPs, same exact answers, bit for bit
    assert all(qp.locked[6] for qp in rec.qps)  # joint 7 locked from t = 0
    assert rec.qps[-1].locked[2] and rec.feasible.all()
    for k in range(0, len(rec.qps), 7):
        lower, upper = fault_box(iiwa, rec.q[k], rec.known[k], 2.0)
        np.testing.assert_array_equal(rec.qps[k].lower, lower)
        np.testing.assert_array_equal(rec.qps[k].upper, upper)


# ---------------------------------------------------------------------------------------------
# The timing columns: bare calls, the FK+J floor, feasible / infeasible ticks, tails, iterations


def _quadprog_bare() -> object:
    """Stand-in for ``ftik.tools.bench.bare``'s quadprog entry: the call a quadprog user would write."""
    import quadprog

    def call(qp: ftik.FaultSetQP) -> np.ndarray:
        n, m = qp.n, qp.jacobian.shape[0]
        c = np.hstack([qp.jacobian.T, np.eye(n), -np.eye(n)])
        b = np.r_[qp.target_velocity, qp.lower, -qp.upper]
        return np.asarray(quadprog.solve_qp(np.eye(n), np.zeros(n), c, b, m)[0])

    return call


def _missing_bare() -> object:
    raise ImportError("no such library")


@pytest.fixture(scope="module")
def unreachable() -> bench.BenchResult:
    """A bench of the circle with joint 4 locked at 1 s (unreachable from ~1.07 s) with a
    stand-in bare-call module: quadprog is timed against "quadprog-direct" (``FTIK_TO_BARE``),
    daqp's bare call (found by its own name) cannot be made, exact has none."""
    import sys
    import types

    module = types.ModuleType("ftik.tools.bench.bare")
    module.BARE_CALLS = {"quadprog-direct": _quadprog_bare, "daqp": _missing_bare}  # type: ignore[attr-defined]
    module.FTIK_TO_BARE = {"quadprog": "quadprog-direct"}  # type: ignore[attr-defined]  # daqp: its own name
    saved = sys.modules.get("ftik.tools.bench.bare")
    sys.modules["ftik.tools.bench.bare"] = module
    try:
        return bench.run_bench("circle-joint4-lock", ["exact", "quadprog", "daqp"], repeat=2, duration=1.5)
    finally:
        if saved is None:
            sys.modules.pop("ftik.tools.bench.bare", None)
        else:
            sys.modules["ftik.tools.bench.bare"] = saved


def test_feasible_and_infeasible_ticks_are_split(unreachable: bench.BenchResult) -> None:
    res = unreachable
    assert res.problems == 1501 and 0 < res.infeasible_problems < res.problems
    for r in res.records:
        assert r.error is None, (r.solver, r.error)
        fe, inf = r.feasible_ticks, r.infeasible_ticks
        assert fe is not None and inf is not None
        assert fe.ticks + inf.ticks == res.problems and inf.ticks == res.infeasible_problems
        for split in (fe, inf):
            assert split.median_solve_us is not None and split.median_tick_us is not None
            assert split.max_solve_us is not None and split.p99_solve_us is not None
            assert split.max_solve_us >= split.p99_solve_us >= split.median_solve_us > 0
        assert r.closed_loop_fallback_ticks is not None and r.closed_loop_fallback_ticks > 0


def test_deviation_from_exact_on_unreachable_problems(unreachable: bench.BenchResult) -> None:
    """On the unreachable problems too, every backend's solve is compared with exact's solve of
    the same QP (its least-squares fallback), not with the closed loop's degraded-mode command
    (1.6e-2 rad/s away, which flagged exact itself as off)."""
    res = unreachable
    for r in res.records:
        assert r.max_deviation_from_exact is not None and r.within_bound, (r.solver, r.max_deviation_from_exact)
    assert res.record("exact").max_deviation_from_exact <= 1e-12


def test_tails_floor_and_iterations_are_consistent(unreachable: bench.BenchResult) -> None:
    res = unreachable
    floor = res.floor
    assert floor is not None and floor.count == 2 * res.problems
    assert 0 < floor.median <= floor.p99 <= floor.p999 <= floor.max
    for r in res.records:
        for prefix in ("solve", "tick"):
            med, p99, p999, mx = (getattr(r, f"{k}_{prefix}_us") for k in ("median", "p99", "p999", "max"))
            assert mx >= p999 >= p99 >= med > 0, (r.solver, prefix)
        assert r.tick_over_floor is not None and r.tick_over_floor > 0
        assert r.tick_over_floor == pytest.approx(r.median_tick_us / floor.median)  # type: ignore[operator]
        assert r.p99_tick_over_floor == pytest.approx(r.p99_tick_us / floor.p99)  # type: ignore[operator]
    exact = res.record("exact")
    assert exact.median_iterations is not None and exact.p99_iterations is not None
    assert exact.max_iterations is not None
    assert exact.max_iterations >= exact.p99_iterations >= exact.median_iterations >= 0


def test_bare_call_column_present_only_where_a_bare_call_exists(unreachable: bench.BenchResult) -> None:
    res = unreachable
    qp = res.record("quadprog")
    assert qp.bare_call == "quadprog-direct"
    assert qp.median_bare_us is not None and qp.p99_bare_us is not None and qp.max_bare_us is not None
    assert qp.max_bare_us >= qp.p99_bare_us >= qp.median_bare_us > 0
    assert qp.bare_overhead is not None and qp.bare_overhead > 0
    assert qp.bare_max_deviation_from_exact is not None and qp.bare_max_deviation_from_exact <= 1e-6
    assert qp.bare_failures is not None and qp.bare_failures <= res.infeasible_problems
    assert len(res.samples["quadprog"]["bare_us"]) == 2 * res.problems
    for name in ("exact", "daqp"):  # no bare call / its factory fails: the column stays empty
        r = res.record(name)
        assert r.median_bare_us is None and r.bare_overhead is None and r.bare_failures is None, name
        assert r.bare_call is None, name
    assert any("bare call unavailable" in n for n in res.record("daqp").notes)
    md = bench.markdown_table(res)
    assert "FK+J floor" in md and "p99.9" in md and "infeasible ticks" in md


def test_result_round_trips_through_json(unreachable: bench.BenchResult, tmp_path: Path) -> None:
    path = bench.write_json(unreachable, tmp_path / "bench.json")
    back = bench.BenchResult.from_dict(json.loads(path.read_text()))
    assert back.records == unreachable.records and back.floor == unreachable.floor
    assert bench.markdown_table(back) == bench.markdown_table(unreachable)


def test_bench_defaults_to_a_quick_run_and_full_is_an_option() -> None:
    from ftik.tools.cli import build_parser

    args = build_parser().parse_args(["bench"])
    assert args.repeat == 3 and args.duration is None and not args.full
    assert build_parser().parse_args(["bench", "--full"]).full
    with pytest.raises(SystemExit):
        build_parser().parse_args(["bench", "--full", "--duration", "1"])
    assert bench.QUICK_DURATION_S <= 5.0
    assert "--full" in bench.command_line("paper-circle", None, 3, None)
    assert "--duration 2" in bench.command_line("paper-circle", None, 3, 2.0)


def test_bench_shows_both_pdnn_variants_and_the_beyond_paper_controllers() -> None:
    """Steps of the preconditioned and the plain network side by side, and the repetitive-motion
    and acceleration-limited controllers as rows (issues 13 and 16)."""
    names = ["pdnn", "pdnn-euler", "pdnn-rest", "pdnn-accel"]
    result = bench.run_bench("paper-circle", names, repeat=1, duration=0.3)
    recs = {r.solver: r for r in result.records}
    assert set(recs) == set(names) and all(r.error is None for r in recs.values())
    euler, newton = recs["pdnn-euler"].median_iterations, recs["pdnn"].median_iterations
    assert euler is not None and newton is not None and euler > 10 * max(1.0, newton)
    for n in names:
        err = recs[n].max_position_error_m
        # the circle starts at full speed: from rest, 10 rad/s² needs ~10 ms to reach it (7.5e-5 m)
        assert err is not None and err < (2e-4 if n == "pdnn-accel" else 2e-5), (n, err)


def test_closed_loops_report_their_smoothness(unreachable: bench.BenchResult, bench_json: dict,
                                              iiwa: ftik.Robot) -> None:
    """Every closed loop carries the smoothness of its commanded motion (the library's figures
    of the same run), in the JSON per joint and in the table, feasible and unreachable apart."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
        traj = run_scenario("circle-joint4-lock", "exact", robot=iiwa, duration=1.5)
    exact = unreachable.record("exact")
    assert exact.smoothness == traj.smoothness(iiwa.qdd_max)
    split = exact.smoothness.without_onsets
    assert split.unreachable.ticks == exact.closed_loop_fallback_ticks > 0
    assert split.feasible.ticks + split.unreachable.ticks == exact.ticks - 1  # every tick after the first
    header, rows = bench.smoothness_rows(unreachable)
    assert header[3].startswith("peak |acc|") and "flips" in header[9] and "reversals" in header[11]
    row = rows[[r.solver for r in unreachable.records].index("exact")]
    worst = int(np.argmax(split.unreachable.peak_accel_rad_s2))
    assert row[4] == f"{split.unreachable.peak_accel_rad_s2[worst]:.3g} (joint{worst + 1})"
    md = bench.markdown_table(unreachable)
    assert "acc sign flips [1/s] feasible" in md and "lock ticks (the tick where a fault starts: t = 1 s)" in md
    for r in bench_json["records"]:
        sm = r["smoothness"]
        assert len(sm["without_onsets"]["feasible"]["peak_accel_rad_s2"]) == 7, r["solver"]
        assert sm["qdd_max_rad_s2"] == pytest.approx(iiwa.qdd_max.tolist())
        assert sm["onset_ticks"] == [0], r["solver"]  # 0.3 s of the paper circle: joint 7's lock at t = 0


@pytest.mark.parametrize("width", [100, 120])
def test_the_default_tables_fit_100_columns(bench_json: dict, unreachable: bench.BenchResult, width: int) -> None:
    """Every installed backend and the baselines (the longest names), and a run with unreachable
    ticks: the default tables fit 100 columns with every header and cell whole; ``--wide`` has
    every column."""
    from rich.console import Console

    for result in (bench.BenchResult.from_dict(bench_json), unreachable):
        console = Console(width=width, record=True, markup=False, highlight=False)
        console.print(bench.rich_table(result))
        console.print(bench.rich_smoothness_table(result))
        text = console.export_text()
        assert max(len(line) for line in text.splitlines()) <= bench.NARROW_WIDTH
        assert "…" not in text
        for header in bench.narrow_rows(result)[0] + bench.narrow_smoothness_rows(result)[0]:
            for part in header.split("\n"):
                assert part in text, header  # its lines whole, never broken inside a word
        lines = text.splitlines()
        for row in bench.narrow_rows(result)[1] + bench.narrow_smoothness_rows(result)[1]:
            assert any(all(cell in line for cell in row) for line in lines), row  # each row whole on one line
        wide = Console(width=400, record=True, markup=False, highlight=False)
        wide.print(bench.rich_table(result, wide=True))
        wide_text = wide.export_text()
        assert "worst ticks" in wide_text and "×FK+J" in wide_text
