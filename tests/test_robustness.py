"""Bad input and faults (issue 7): malformed input at the public API and the CLI must give a clear
:class:`ftik.FtikError` (or, for a tick that cannot meet the path, a recorded fallback), never a
crash, a hang or a NaN in the output.

Covered: NaN/inf in joint angles, paths and Jacobians; wrong shapes and types; unknown joints;
``lower > upper``; every joint locked; targets out of reach; the stretched (singular) iiwa pose
``q = 0``; absurd ``dt``/duration; random fault schedules; random degenerate QPs on every
backend; unwritable and existing output directories at the CLI.

The tests for bool joint indices, complex input, non-faults, non-paths, non-observers, the
infeasibility warning, DAQP's false "optimal", the feasibility tolerance and ProxQP's spin on
subnormal data were written as strict xfails pinning real bugs; the bugs are fixed and the
markers dropped, so each now guards its fix. Hypothesis runs
derandomized so that CI is reproducible; explore further with ``--hypothesis-seed``.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import ftik
from ftik.faults import JointLock, LossOfEffectiveness
from ftik.scenarios import THETA0
from ftik.solvers.fallback import least_squares_motion
from ftik.tools.cli import main

# infeasible ticks are the point of several tests here; test_target_out_of_reach_warns checks the warning
pytestmark = pytest.mark.filterwarnings("ignore::ftik.InfeasibleTicksWarning")

FAST = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
NONFINITE = st.sampled_from([np.nan, np.inf, -np.inf])
#: Floats in [-2, 2] inside FaultSetQP's documented range (tiny magnitudes flushed to 0).
IN_RANGE = st.floats(-2, 2).map(lambda x: 0.0 if abs(x) < 1e-150 else x)
STRETCHED = np.zeros(7)  # q = 0: the iiwa stands straight up, its position Jacobian has rank 1


def finite_output(traj: ftik.Trajectory) -> None:
    """No NaN/inf anywhere a user reads results."""
    for name in ("q", "qd", "qd_cmd", "x", "xd", "solve_time_s"):
        assert np.all(np.isfinite(getattr(traj, name))), name
    s = traj.summary()
    for key in ("max_position_error_m", "rms_position_error_m", "final_position_error_m"):
        assert np.isfinite(s[key]), key


def circle_from(robot: ftik.Robot, q0: np.ndarray, radius: float = 0.2, duration: float = 30.0,
                plane: str = "xy") -> ftik.Circle:
    return ftik.Circle(robot.position(q0), radius, duration, plane)


# --- NaN / inf ------------------------------------------------------------------------------


@FAST
@given(data=st.data())
def test_nonfinite_joint_angles_rejected_everywhere(iiwa: ftik.Robot, data: st.DataObject) -> None:
    q = THETA0.copy()
    idx = data.draw(st.lists(st.integers(0, 6), min_size=1, max_size=7, unique=True))
    q[idx] = data.draw(NONFINITE)
    for fn in (iiwa.position, iiwa.jacobian, iiwa.kinematics, iiwa.frame, iiwa.frame_jacobian,
               iiwa.link_positions):
        with pytest.raises(ftik.InvalidInput, match="non-finite"):
            fn(q)
    with pytest.raises(ftik.InvalidInput, match="non-finite"):
        ftik.build_qp(iiwa, q, np.zeros(3))
    with pytest.raises(ftik.InvalidInput, match="q0"):
        ftik.simulate(iiwa, circle_from(iiwa, THETA0), q0=q, duration=0.1)


@FAST
@given(bad=NONFINITE, where=st.integers(0, 4))
def test_nonfinite_path_parameters_rejected(bad: float, where: int) -> None:
    start = np.array([0.5, 0.3, 0.3])
    if where == 0:
        start[1] = bad
        make: Callable[[], Any] = lambda: ftik.Circle(start)  # noqa: E731
    elif where == 1:
        make = lambda: ftik.Circle(start, radius=bad)  # noqa: E731
    elif where == 2:
        make = lambda: ftik.Circle(start, 0.2, duration=bad)  # noqa: E731
    elif where == 3:
        make = lambda: ftik.Polyline(np.array([start, start + [bad, 0, 0]]), 1.0)  # noqa: E731
    else:
        make = lambda: ftik.square(start, side=bad)  # noqa: E731
    with pytest.raises(ftik.InvalidInput):
        make()


def test_user_path_going_nan_mid_run_is_a_clear_error(iiwa: ftik.Robot) -> None:
    r0 = iiwa.position(THETA0)
    path = ftik.CallablePath(lambda t: r0 + ([np.nan, 0.0, 0.0] if t > 0.2 else 0.0), 1.0)
    with pytest.raises(ftik.InvalidInput, match=r"t=0\.2\d* has non-finite"):
        ftik.simulate(iiwa, path, q0=THETA0, dt=0.01)
    with pytest.raises(ftik.InvalidInput, match="non-finite"):
        ftik.CallablePath(lambda t: [np.inf, 0.0, 0.0], 1.0)


@FAST
@given(jac=arrays(np.float64, (3, 7), elements=st.floats(-1, 1)), bad=NONFINITE,
       i=st.integers(0, 2), j=st.integers(0, 6))
def test_nonfinite_jacobian_or_target_rejected(iiwa: ftik.Robot, jac: np.ndarray, bad: float, i: int,
                                               j: int) -> None:
    lo, hi = -np.ones(7), np.ones(7)
    broken = jac.copy()
    broken[i, j] = bad
    with pytest.raises(ftik.InvalidInput, match="jacobian"):
        ftik.FaultSetQP(broken, np.zeros(3), lo, hi)
    with pytest.raises(ftik.InvalidInput, match="jacobian"):
        ftik.build_qp(iiwa, THETA0, np.zeros(3), jacobian=broken)
    v = np.zeros(3)
    v[i] = bad
    with pytest.raises(ftik.InvalidInput, match="target_velocity"):
        ftik.FaultSetQP(jac, v, lo, hi)
    lo2 = lo.copy()
    lo2[j] = bad if bad < 0 or np.isnan(bad) else -bad
    with pytest.raises(ftik.InvalidInput, match="lower"):
        ftik.FaultSetQP(jac, np.zeros(3), lo2, hi)


# --- shapes, types, names -------------------------------------------------------------------


@pytest.mark.parametrize(
    "call",
    [
        lambda r: r.position(np.zeros(6)),
        lambda r: r.position(np.zeros((7, 1))),
        lambda r: r.position("seven"),
        lambda r: r.position(None),
        lambda r: r.jacobian([[0.0] * 7]),
        lambda r: ftik.FaultSetQP(np.zeros((3, 7)), np.zeros(2), -np.ones(7), np.ones(7)),
        lambda r: ftik.FaultSetQP(np.zeros((3, 7)), np.zeros(3), -np.ones(6), np.ones(7)),
        lambda r: ftik.FaultSetQP(np.zeros(7), np.zeros(3), -np.ones(7), np.ones(7)),
        lambda r: ftik.FaultSetQP(np.zeros((3, 0)), np.zeros(3), np.ones(0), np.ones(0)),
        lambda r: ftik.build_qp(r, THETA0, np.zeros(3), jacobian=np.ones((3, 6))),
        lambda r: ftik.velocity_bounds(np.zeros(7), -np.ones(6), np.ones(7), np.ones(7)),
        lambda r: ftik.Circle(np.zeros(2)),
        lambda r: ftik.Polyline(np.zeros(3), 1.0),
        lambda r: ftik.Polyline(np.zeros((1, 3)), 1.0),
        lambda r: ftik.CallablePath(lambda t: 1.0, 1.0),
        lambda r: ftik.simulate(r, circle_from(r, THETA0), q0=THETA0[:6]),
        lambda r: ftik.solve("not a qp"),  # type: ignore[arg-type]
    ],
)
def test_wrong_shapes_and_types(iiwa: ftik.Robot, call: Callable[[ftik.Robot], Any]) -> None:
    with pytest.raises(ftik.InvalidInput):
        call(iiwa)


@pytest.mark.parametrize(
    "call",
    [
        lambda r: r.joint_index("joint8"),
        lambda r: r.joint_index(7),
        lambda r: r.joint_index(-1),
        lambda r: r.joint_index(True),
        lambda r: r.joint_index(2.0),
        lambda r: ftik.build_qp(r, THETA0, np.zeros(3), ["elbow"]),
        lambda r: ftik.velocity_bounds(THETA0, r.q_min, r.q_max, r.qd_max, [7]),
        lambda r: ftik.simulate(r, circle_from(r, THETA0), [JointLock("joint9", 1.0)], q0=THETA0, duration=0.1),
        lambda r: ftik.simulate(r, circle_from(r, THETA0), [JointLock(7, 1.0)], q0=THETA0, duration=0.1),
        lambda r: ftik.load_robot("iiwa7", joints=["joint1", "wrist"]),
        lambda r: ftik.load_robot("iiwa7", ee_frame="gripper"),
        lambda r: ftik.load_robot("no-such-robot"),
        lambda r: JointLock("joint1", -1.0),
        lambda r: JointLock("joint1", float("nan")),
        lambda r: LossOfEffectiveness("joint1", 0.0, factor=1.5),
    ],
)
def test_unknown_joints_robots_and_bad_faults(iiwa: ftik.Robot, call: Callable[[ftik.Robot], Any]) -> None:
    with pytest.raises(ftik.FtikError):
        call(iiwa)


def test_bool_is_not_a_locked_joint_index(iiwa: ftik.Robot) -> None:
    with pytest.raises(ftik.InvalidInput):
        ftik.velocity_bounds(THETA0, iiwa.q_min, iiwa.q_max, iiwa.qd_max, [True])


def test_complex_joint_angles_rejected(iiwa: ftik.Robot) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ftik.InvalidInput):
            iiwa.position(THETA0 + 0.5j)


def test_non_fault_in_schedule_is_invalid_input(iiwa: ftik.Robot) -> None:
    with pytest.raises(ftik.InvalidInput):
        ftik.simulate(iiwa, circle_from(iiwa, THETA0), ["joint3"], q0=THETA0, duration=0.1)  # type: ignore[list-item]


def test_non_path_is_invalid_input(iiwa: ftik.Robot) -> None:
    with pytest.raises(ftik.InvalidInput):
        ftik.simulate(iiwa, "circle", q0=THETA0)  # type: ignore[arg-type]


def test_non_observer_is_invalid_input(iiwa: ftik.Robot) -> None:
    with pytest.raises(ftik.InvalidInput):
        ftik.simulate(iiwa, circle_from(iiwa, THETA0), q0=THETA0, duration=0.1, observer=object())  # type: ignore[arg-type]


# --- lower > upper --------------------------------------------------------------------------


@FAST
@given(lo=arrays(np.float64, 7, elements=IN_RANGE), hi=arrays(np.float64, 7, elements=IN_RANGE))
def test_lower_above_upper_rejected(iiwa: ftik.Robot, lo: np.ndarray, hi: np.ndarray) -> None:
    jac = iiwa.jacobian(THETA0)
    if np.any(lo > hi):
        with pytest.raises(ftik.InvalidInput, match="lower > upper"):
            ftik.FaultSetQP(jac, np.zeros(3), lo, hi)
        with pytest.raises(ftik.InvalidInput, match="q_min > q_max"):
            ftik.velocity_bounds(THETA0, lo, hi, iiwa.qd_max)
    else:
        sol = ftik.solve(ftik.FaultSetQP(jac, np.zeros(3), lo, hi))
        assert np.all(np.isfinite(sol.x)) and sol.bound_violation == 0.0


# --- infeasible tasks: every joint locked, out of reach, singular pose ------------------------


def test_all_joints_locked(iiwa: ftik.Robot) -> None:
    locks = [JointLock(j, 0.0) for j in iiwa.joint_names]
    traj = ftik.simulate(iiwa, circle_from(iiwa, THETA0), locks, q0=THETA0, dt=0.02, duration=1.0)
    finite_output(traj)
    assert np.all(traj.q == THETA0) and np.all(traj.qd == 0.0)
    moving = np.linalg.norm(np.diff(traj.xd, axis=0), axis=1) > 0
    assert np.all(traj.fallback[:-1][moving]) and set(traj.status[traj.fallback]) == {"infeasible"}
    qp = ftik.build_qp(iiwa, THETA0, [0.05, 0.0, 0.0], iiwa.joint_names)
    with pytest.raises(ftik.InfeasibleProblem) as info:
        ftik.solve(qp, strict=True)
    assert info.value.fallback is not None and np.all(info.value.fallback.x == 0.0)
    assert ftik.solve(qp.with_target(np.zeros(3))).status == "optimal"


def test_target_out_of_reach_gives_fallback_ticks(iiwa: ftik.Robot) -> None:
    path = circle_from(iiwa, THETA0, radius=1.0, duration=4.0)  # 2 m wide: beyond the 0.93 m reach
    traj = ftik.simulate(iiwa, path, q0=THETA0, dt=0.02)
    finite_output(traj)
    s = traj.summary()
    assert s["fallback_ticks"] > 0 and s["failed_ticks"] == 0 and s["max_position_error_m"] > 0.1
    assert np.all(traj.q >= iiwa.q_min - 1e-12) and np.all(traj.q <= iiwa.q_max + 1e-12)
    assert np.all(np.abs(traj.qd) <= iiwa.qd_max + 1e-12)


def test_target_out_of_reach_warns(iiwa: ftik.Robot) -> None:
    path = circle_from(iiwa, THETA0, radius=1.0, duration=2.0)
    with pytest.warns(UserWarning, match="infeasible|fallback|reach"):
        ftik.simulate(iiwa, path, q0=THETA0, dt=0.05)


def test_stretched_pose_is_singular_not_a_crash(iiwa: ftik.Robot) -> None:
    jac = iiwa.jacobian(STRETCHED)
    assert np.linalg.matrix_rank(jac, tol=1e-9) == 1  # only motion along x is possible at q = 0
    # up/down circle from the stretched pose: the first ticks ask for motion along z (impossible)
    traj = ftik.simulate(iiwa, circle_from(iiwa, STRETCHED, 0.1, 5.0, "zx"), q0=STRETCHED, dt=0.05)
    finite_output(traj)
    assert traj.fallback[0] and traj.summary()["failed_ticks"] == 0
    assert traj.summary()["final_position_error_m"] < 1e-3  # it recovers once off the singularity


BACKENDS = ftik.available_solvers()


@pytest.mark.parametrize("solver", BACKENDS)
def test_every_backend_at_the_stretched_pose(iiwa: ftik.Robot, solver: str) -> None:
    feasible = ftik.build_qp(iiwa, STRETCHED, [0.05, 0.0, 0.0])
    infeasible = ftik.build_qp(iiwa, STRETCHED, [0.0, 0.05, 0.0])
    a, b = ftik.solve(feasible, solver), ftik.solve(infeasible, solver)
    assert a.status == "optimal" and a.equality_residual < 1e-8
    assert b.fallback and b.status == "infeasible" and b.equality_residual == pytest.approx(0.05)
    assert np.all(np.isfinite(a.x)) and np.all(np.isfinite(b.x))


def test_daqp_via_qpsolvers_reports_infeasible_at_the_stretched_pose(iiwa: ftik.Robot) -> None:
    if "daqp" not in ftik.available_solvers():
        pytest.skip("daqp not installed")
    sol = ftik.solve(ftik.build_qp(iiwa, STRETCHED, [0.0, 0.05, 0.0]), "daqp")
    assert sol.status == "infeasible" and sol.fallback


# --- random degenerate QPs on every backend ---------------------------------------------------


@st.composite
def degenerate_qps(draw: st.DrawFn) -> ftik.FaultSetQP:
    """Small QPs with zero and repeated Jacobian rows, locked and pinned joints, scales from 1e-6
    to 1e3; entries below 1e-12 are flushed to 0 and bounds stay in FaultSetQP's documented range
    (outside it: InvalidInput, see the proxqp test)."""
    n, m = draw(st.integers(1, 8)), draw(st.integers(1, 3))
    scale = draw(st.sampled_from([1e-6, 1e-3, 1.0, 1e3]))
    jac = draw(arrays(np.float64, (m, n), elements=st.floats(-1, 1)))
    jac = np.where(np.abs(jac) < 1e-12, 0.0, jac) * scale
    if draw(st.booleans()):
        jac[draw(st.integers(0, m - 1))] = 0.0
    if m > 1 and draw(st.booleans()):
        jac[-1] = jac[0]
    lo = -draw(arrays(np.float64, n, elements=IN_RANGE.map(abs)))
    hi = draw(arrays(np.float64, n, elements=IN_RANGE.map(abs)))
    locked = draw(arrays(np.bool_, n))
    lo[locked] = hi[locked] = 0.0
    if draw(st.booleans()):
        v = jac @ (lo + (hi - lo) * draw(arrays(np.float64, n, elements=st.floats(0, 1))))
    else:
        v = draw(arrays(np.float64, m, elements=st.floats(-1, 1))) * draw(st.sampled_from([0.0, 1e-3, 1.0, 1e3]))
    return ftik.FaultSetQP(jac, np.where(np.abs(v) < 1e-12, 0.0, v), lo, hi)


@pytest.mark.parametrize("solver", BACKENDS)
@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(qp=degenerate_qps())
def test_backends_on_degenerate_qps(solver: str, qp: ftik.FaultSetQP) -> None:
    """Finite, inside the box, 'optimal' only when J x = v holds, a fallback never worse than the
    least-squares motion; a backend may fail (found=False, e.g. an iteration cap) but says so."""
    sol = ftik.solve(qp, solver)
    vscale = 1.0 + float(np.abs(qp.target_velocity).max())
    assert np.all(np.isfinite(sol.x)) and sol.bound_violation <= 1e-7
    assert sol.status in ("optimal", "infeasible", "max_iter", "failed")
    if sol.status == "optimal":
        assert sol.equality_residual <= 1e-6 * vscale
    if sol.fallback:
        assert sol.equality_residual <= least_squares_motion(qp)[1] + 1e-9 * vscale


def test_exact_reference_within_feasibility_tolerance_is_found() -> None:
    qp = ftik.FaultSetQP(np.array([[0.0]]), np.array([2.2e-13]), np.array([0.0]), np.array([0.0]))
    assert ftik.solve(qp, "exact").found


def test_subnormal_qp_data_is_rejected_with_its_index() -> None:
    with pytest.raises(ftik.InvalidInput, match=r"jacobian\[\(0, 0\)\] = .*outside the range"):
        ftik.FaultSetQP(np.array([[-6.036405203728781e-261]]), [1e-18], [-1.14], [1.31])  # documented range
    with pytest.raises(ftik.InvalidInput, match=r"upper\[1\] = .*outside the range"):
        ftik.FaultSetQP(np.ones((1, 2)), [0.0], [-1.0, -1.0], [1.0, 1e300])


@pytest.mark.parametrize("exponent", [150, 50, 30])
def test_proxqp_does_not_hang_on_tiny_jacobian(exponent: int) -> None:
    if "proxqp" not in ftik.available_solvers():
        pytest.skip("proxsuite not installed")
    code = (f"import numpy as np, ftik; ftik.solve(ftik.FaultSetQP(np.array([[-6.036405203728781e-{exponent}]]), "
            "[1e-18], [-1.14], [1.31]), 'proxqp')")
    # the settle stage's kernels compiled here first (the child then loads them), so the limit
    # bounds ProxQP's call and ftik's import, not a first compile on a cold cache
    ftik.solve(ftik.FaultSetQP(np.ones((1, 1)), [0.5], [-1.0], [1.0]), "proxqp")
    try:
        subprocess.run([sys.executable, "-c", code], timeout=30, check=True, capture_output=True)
    except subprocess.TimeoutExpired:
        pytest.fail("proxqp took more than 30 s (ftik import included) on a 1x1 QP")


# --- absurd dt / duration, random fault schedules ---------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt"), ({"dt": -1e-3}, "dt"), ({"dt": np.nan}, "dt"), ({"dt": np.inf}, "dt"),
        ({"dt": "fast"}, "dt"), ({"dt": 0.5}, "beta"), ({"dt": 1e9}, "shorter than one tick"),
        ({"dt": 1e-12}, "exceeds"), ({"duration": 0.0}, "duration"), ({"duration": -5.0}, "duration"),
        ({"duration": np.nan}, "duration"), ({"duration": np.inf}, "duration"),
        ({"duration": 1e12}, "exceeds"), ({"beta": 0.0}, "beta"), ({"kp": -1.0}, "kp"),
        ({"q0": np.full(7, 3.0)}, "outside the joint limits"),
    ],
)
def test_absurd_timing_and_gains_rejected(iiwa: ftik.Robot, kwargs: dict[str, Any], match: str) -> None:
    gains = {k: kwargs.pop(k) for k in ("beta", "kp") if k in kwargs}  # the controller's, not simulate's
    args: dict[str, Any] = {"q0": THETA0, **kwargs}
    with pytest.raises(ftik.InvalidInput, match=match):
        ftik.simulate(iiwa, circle_from(iiwa, THETA0), None, ftik.QPController(iiwa, **gains), **args)


@settings(max_examples=25, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    dt=st.floats(0.01, 0.45),
    faults=st.lists(st.tuples(st.integers(0, 6), st.floats(0.0, 3.0), st.sampled_from([0.0, 0.3, 0.7])),
                    max_size=7, unique_by=lambda f: f[0]),
)
def test_random_fault_schedules_stay_finite_and_frozen(iiwa: ftik.Robot, dt: float,
                                                       faults: list[tuple[int, float, float]]) -> None:
    sched = [JointLock(j, t) if s == 0.0 else LossOfEffectiveness(j, t, factor=s) for j, t, s in faults]
    traj = ftik.simulate(iiwa, circle_from(iiwa, THETA0, 0.2, 4.0), sched, q0=THETA0, dt=dt, duration=4.0)
    finite_output(traj)
    assert np.all(traj.q >= iiwa.q_min - 1e-12) and np.all(traj.q <= iiwa.q_max + 1e-12)
    for j, t, s in faults:
        if s == 0.0:
            after = traj.t >= t - 1e-9
            assert np.all(traj.q[after, j] == traj.q[after, j][0])
    assert np.array_equal(traj.fallback, traj.status == "infeasible")


# --- CLI: output directories and bad arguments ------------------------------------------------


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().out


@pytest.mark.parametrize("command", [["run", "paper-experiment"], ["bench", "--duration", "0.2"],
                                     ["campaign", "--paths", "circle", "--max-locked", "1"]])
def test_cli_unwritable_output_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         command: list[str]) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    for out in (blocker, blocker / "sub", Path("/proc/ftik-cannot-write-here")):
        code, text = _cli(command + ["--out", str(out)], capsys)
        assert code == 2 and "ftik: error:" in text and "Traceback" not in text, (out, text)
    assert blocker.read_text() == "not a directory"


@pytest.mark.parametrize("command", [["run", "paper-experiment"], ["bench", "--duration", "0.2"],
                                     ["campaign", "--paths", "circle", "--max-locked", "1"]])
def test_cli_never_clobbers_earlier_results(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            command: list[str]) -> None:
    out = tmp_path / "results"
    out.mkdir()
    (out / "summary.json").write_text('{"mine": true}')
    code, text = _cli(command + ["--out", str(out)], capsys)
    assert code == 2 and "--force" in text
    assert [p.name for p in out.iterdir()] == ["summary.json"]
    assert (out / "summary.json").read_text() == '{"mine": true}'


def test_cli_force_overwrites(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "results"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    code, _ = _cli(["run", "paper-experiment", "--out", str(out), "--force"], capsys)
    assert code == 0 and "max_position_error_m" in (out / "summary.json").read_text()


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "no-such-scenario"],
        ["run", "paper-experiment", "--dt", "nan"],
        ["run", "paper-experiment", "--dt", "-0.01"],
        ["run", "paper-experiment", "--dt", "inf"],
        ["run", "paper-experiment", "--dt", "1e9"],
        ["run", "paper-experiment", "--solver", "no-such-solver"],
        ["bench", "--scenario", "no-such-scenario"],
        ["bench", "--repeat", "0"],
        ["bench", "--duration", "nan"],
        ["campaign", "--paths", "triangle"],
        ["campaign", "--max-locked", "0"],
        ["campaign", "--max-locked", "9"],
        ["campaign", "--lock-times", "0,forty"],
        ["campaign", "--lock-times", "45"],
        ["campaign", "--lock-times", ","],
        ["campaign", "--dt", "0"],
        ["campaign", "--dt", "nan"],
        ["campaign", "--duration", "-1"],
        ["campaign", "--workers", "0"],
    ],
)
def test_cli_bad_arguments_are_clear_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            argv: list[str]) -> None:
    out = tmp_path / "out"
    code, text = _cli(argv + ["--out", str(out)], capsys)
    assert code == 2 and "ftik: error:" in text and "Traceback" not in text, text
    assert not out.exists() or not any(out.iterdir())  # nothing written


@pytest.mark.parametrize("argv", [[], ["run"], ["run", "paper-circle", "--dt", "fast"],
                                  ["campaign", "--max-locked", "two"], ["no-such-command"]])
def test_cli_usage_errors_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2 and "usage:" in capsys.readouterr().err


@pytest.mark.parametrize("solver", BACKENDS)
@settings(max_examples=30, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(qp=degenerate_qps())
def test_locked_joints_exact_and_silent_on_degenerate_qps(solver: str, qp: ftik.FaultSetQP,
                                                          capfd: pytest.CaptureFixture[str]) -> None:
    """Issue 14: a joint with lower == upper comes back exactly at its bound, and no backend
    writes to file descriptors 1/2 (C solvers print there, not to sys.stdout)."""
    sol = ftik.solve(qp, solver)
    assert np.array_equal(sol.x[qp.locked], qp.lower[qp.locked])
    assert capfd.readouterr() == ("", "")
