"""The ``ftik`` command line's behaviour a newcomer meets first: messages printed as written,
names checked before anything runs, the kernels' warm-up, ``ftik solvers``, ``--version``, the
output-directory policy, and ``ftik run``'s smoothness figures."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

import ftik
from ftik.controllers import CONTROLLERS
from ftik.scenarios import run_scenario
from ftik.tools import cli
from ftik.tools.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_messages_are_printed_as_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, text = run_cli(["run", "paper-experiment", "--robot", "arm[viewer][m]", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "ftik: error:" in text and "arm[viewer][m]" in text, text
    from rich.text import Text

    cli.error("pip install 'ftik[viewer]' and read [m]")
    assert "pip install 'ftik[viewer]' and read [m]" in capsys.readouterr().out
    cli.console.print(Text("x [rad/s]"))
    cli.console.print("y [m] [bold]z[/]")
    assert capsys.readouterr().out.splitlines() == ["x [rad/s]", "y [m] [bold]z[/]"]


def test_view_without_viser_names_the_extra(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "run"
    assert main(["run", "paper-experiment", "--out", str(out)]) == 0
    capsys.readouterr()
    monkeypatch.setitem(sys.modules, "viser", None)  # import viser fails as if it were not installed
    code, text = run_cli(["view", str(out), "--no-browser"], capsys)
    assert code == 2 and "pip install 'ftik[viewer]'" in text, text


@pytest.mark.parametrize("missing", ["pyarrow", "distributed"])
def test_campaign_without_its_extra_names_it(missing: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, missing, None)  # its import fails as if it were not installed
    out = tmp_path / "c"
    code, text = run_cli(["campaign", "--max-locked", "1", "--out", str(out)], capsys)
    assert code == 2 and 'pip install "ftik[campaign]"' in text and missing in text, text
    assert "%" not in text and not out.exists()  # refused before anything ran
    from ftik.tools.campaign import io

    with pytest.raises(ftik.MissingDependency, match=r"ftik\[campaign\]"):
        io.read_table(tmp_path / "runs.parquet")


def test_version_and_help_show_the_default_solver(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"ftik {ftik.__version__}"
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "default: pdnn" in help_text
    assert build_parser().parse_args(["run", "paper-circle"]).solver == "pdnn" == cli.DEFAULT_SOLVER


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--solver", "gurobi"], "unknown solver 'gurobi'"),
        (["--dt", "1e-12"], "more than"),
        (["--dt", "100"], "not one tick"),
        (["--solver", "pdnn-ode", "--kp", "10"], "not a QP controller"),
        (["--solver", "pink", "--degraded", "smooth"], "not a QP controller"),
    ],
)
def test_bad_names_are_refused_before_any_progress_bar(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                       argv: list[str], message: str) -> None:
    out = tmp_path / "o"
    code, text = run_cli(["run", "paper-experiment", *argv, "--out", str(out)], capsys)
    assert code == 2 and message in text, text
    assert "%" not in text and "━" not in text and "compiled" not in text  # no bar, nothing ran
    assert not out.exists()


def test_bench_names_are_refused_before_any_progress_bar(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "b"
    code, text = run_cli(["bench", "--solvers", "exact,nosuch", "--out", str(out)], capsys)
    assert code == 2 and "nosuch" in text and "%" not in text and not out.exists()


def test_solvers_lists_every_name_with_integer_caps(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solvers"]) == 0
    text = capsys.readouterr().out
    rows = cli.solver_rows()
    names = [r[0].replace(" (default)", "") for r in rows]
    assert names == ftik.registered_solvers() + list(CONTROLLERS)
    for name in names:
        assert name in text, name
    assert [r[0] for r in rows].count("pdnn (default)") == 1
    assert "100000.0" not in text and "200.0" not in text and "1000.0" not in text
    osqp = next(r for r in rows if r[0] == "osqp")
    if osqp[2] == "yes":
        assert "max_iter=100000" in osqp[3]


def test_solvers_lists_what_the_built_controllers_run_with(iiwa: ftik.Robot) -> None:
    """``ftik solvers`` reads the controllers' tolerances without building them: the same as the
    built controllers' (and the backends' as their Solvers publish them)."""
    from ftik.controllers import make_controller

    for name in CONTROLLERS:
        listed = cli.controller_tolerances(name)
        if listed is None or cli.built_tolerances(name)[1] is not None:  # unknown to the table, or not installed
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            built = dict(make_controller(name, iiwa).tolerances)
        assert listed == built, name
    for name in ftik.available_solvers():
        assert ftik.solvers.backend_spec(name).factory().tolerances == ftik.Solver(name).tolerances, name


SOLVERS_PROBE = textwrap.dedent(
    """
    import json, sys
    from ftik.tools import cli
    cli.solver_rows()
    print(json.dumps({"kernels": cli.kernel_counts(), "heavy": [m for m in ("mujoco", "pink") if m in sys.modules]}))
    """
)


def test_solvers_builds_and_compiles_nothing() -> None:
    """In a fresh process the listing compiles or loads no kernel and imports neither peer."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", SOLVERS_PROBE], env=env, capture_output=True, text=True,
                          timeout=300, check=True)  # fmt: skip
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {"kernels": [0, 0], "heavy": []}


def _rows(path: Path) -> list[list[str]]:
    with path.open() as f:
        return list(csv.reader(f))


def test_run_writes_what_the_library_computes(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                              iiwa: ftik.Robot) -> None:
    """The warm-up before the progress bar leaves the run itself unchanged (bitwise the library's
    run), and summary.json's smoothness is the library's."""
    out = tmp_path / "exp"
    code, text = run_cli(["run", "paper-experiment", "--out", str(out)], capsys)
    assert code == 0, text
    assert "paper-experiment on iiwa7 [pdnn]" in text  # the bar's description, brackets intact
    flat = " ".join(text.replace("│", " ").split())  # the table's cells wrap at the terminal's width
    for label in ("peak accel (path's own stop excluded)", "at the path's end", "at the locks", "accel sign flips",
                  "peak commanded motion per joint", "unreachable", "path's end", "the path stops at t = 30 s from"):
        assert label in flat, label
    traj = run_scenario("paper-experiment", "pdnn", robot=iiwa)
    traj.to_csv(tmp_path / "lib.csv")
    assert _rows(out / "trajectory.csv") == _rows(tmp_path / "lib.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"] == "pdnn"
    assert summary["smoothness"] == traj.smoothness(iiwa.qdd_max).to_dict()
    # the commanded and the applied velocity agree on the ideal plant with an aware controller,
    # so the figures follow from the CSV alone
    data = np.array(_rows(out / "trajectory.csv")[1:], dtype=float)
    acc = np.diff(data[:, 8:15], axis=0) / 0.1
    peak = np.abs(acc).max(axis=0)
    assert summary["smoothness"]["with_onsets"]["run"]["peak_accel_rad_s2"] == pytest.approx(peak.tolist(), rel=1e-9)
    ratio = summary["smoothness"]["with_onsets"]["run"]["peak_accel_over_limit"]
    assert ratio == pytest.approx((peak / iiwa.qdd_max).tolist(), rel=1e-9)
    # the path's own stop (its last tick, t = 30 s): its peak from the CSV, printed as summary.json has it
    sm = summary["smoothness"]
    assert sm["end_tick"] == data.shape[0] - 1 and sm["path_end_s"] == 30.0
    assert sm["end_peak_accel_rad_s2"] == pytest.approx(np.abs(acc[-1]).tolist(), rel=1e-9)
    j = int(np.argmax(sm["end_peak_accel_rad_s2"]))
    over = cli.times_limit(sm["end_peak_accel_over_limit"][j])
    printed = f"{sm['end_peak_accel_rad_s2'][j]:.3g} rad/s² = {over} qdd_max"
    assert printed in flat
    # the printed table is summary.json's, row by row
    assert table_cell(text, "max EE error").startswith(f"{summary['max_position_error_m']:.3e} m ")
    assert table_cell(text, "rms EE error") == f"{summary['rms_position_error_m']:.3e} m"
    assert table_cell(text, "infeasible ticks").startswith(f"{summary['fallback_ticks']} of {summary['ticks']} ")
    assert table_cell(text, "solve time") == (f"median {summary['median_solve_us']:.1f} µs, "
                                              f"p99 {summary['p99_solve_us']:.1f} µs")  # fmt: skip
    assert table_cell(text, "solver / dt").startswith(f"{summary['solver']} / {summary['dt']} s")


@pytest.mark.parametrize(("value", "printed"), [
    (1.23456, "1.23"), (-0.012345, "-0.0123"), (0.5, "0.5"), (123.456, "123"), (-2.25, "-2.25"),  # 3 digits
    (1234.6, "1235"), (-9999.4, "-9999"),  # the integer to 9999
    (12345.0, "1.2e4"), (110000.0, "1.1e5"), (0.00123, "1.2e-3"), (-1.4e-11, "-1.4e-11"),  # else 2 digits
    (0.0, "0"), (None, "-"), (float("nan"), "-"), (float("inf"), "-"),
])  # fmt: skip
def test_compact_figures_of_the_per_joint_table(value: float | None, printed: str) -> None:
    """The per-joint table's figures: 3 significant digits from 0.01 to 1000, the integer to 9999,
    else 2 (expected strings written out by hand)."""
    assert cli.compact(value) == printed


def table_cell(text: str, label: str) -> str:
    """The value beside ``label`` in a printed rich table (its first line)."""
    import re

    found = re.search(rf"│ {re.escape(label)} +│ (.*?) *│", text)
    assert found is not None, (label, text)
    return found.group(1)


def test_output_directories(tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
                            ) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    # the quick start twice: the default directory's earlier results are replaced, with a note
    assert run_cli(["run", "paper-experiment"], capsys)[0] == 0
    default = tmp_path / "ftik-out" / "paper-experiment"
    (default / "observer.png").write_bytes(b"stale")  # a result file this run does not write
    code, text = run_cli(["run", "paper-experiment"], capsys)
    assert code == 0 and "replaced the earlier results" in text, text
    assert not (default / "observer.png").exists() and (default / "summary.json").exists()
    # ... but not when it holds a file ftik did not write
    (default / "notes.txt").write_text("mine")
    code, text = run_cli(["run", "paper-experiment"], capsys)
    assert code == 2 and "notes.txt" in text and "did not write" in text
    # a directory given with --out that holds only an unrelated file: refused, and not as "results"
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    code, text = run_cli(["run", "paper-experiment", "--out", str(other)], capsys)
    assert code == 2 and "already holds results" not in text and "no ftik results" in text, text
    assert [p.name for p in other.iterdir()] == ["notes.txt"]
    # --force writes beside it and leaves it alone
    assert run_cli(["run", "paper-experiment", "--out", str(other), "--force"], capsys)[0] == 0
    assert (other / "notes.txt").read_text() == "mine" and (other / "trajectory.csv").exists()
    # earlier results in a directory given with --out are kept unless --force
    code, text = run_cli(["run", "paper-experiment", "--out", str(other)], capsys)
    assert code == 2 and "--force" in text


def test_checks_are_side_effect_free(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b"
    assert cli.check_out_dir(out, False, cli.RESULT_FILES["run"]) == []
    assert not (tmp_path / "a").exists()
    out.mkdir(parents=True)
    (out / "summary.json").write_text("{}")
    with pytest.raises(ftik.FtikError, match="already holds results"):
        cli.check_out_dir(out, False, cli.RESULT_FILES["run"])
    assert cli.check_out_dir(out, False, cli.RESULT_FILES["run"], default=True) == [out / "summary.json"]
    assert cli.check_out_dir(out, True, cli.RESULT_FILES["bench"]) == []  # not a bench result
    assert (out / "summary.json").exists()


WARM_UP_PROBE = textwrap.dedent(
    """
    import json, sys, warnings
    import ftik
    from ftik.scenarios import run_scenario
    from ftik.tools.cli import warm_up

    def overloads(prefix=""):
        from numba.core.registry import CPUDispatcher
        out = {}
        for name, module in list(sys.modules.items()):
            if name.startswith("ftik" + prefix):
                for key, obj in vars(module).items():
                    if isinstance(obj, CPUDispatcher) and obj.__module__ == name:
                        out[name + "." + key] = len(obj.overloads)
        return out

    scenario, solver, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
    robot = ftik.load_robot("iiwa7")
    report = warm_up(lambda: run_scenario(scenario, solver, robot=robot, duration=0.003))
    before = overloads()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = run_scenario(scenario, solver, robot=robot, duration=duration)
    after = overloads()
    print(json.dumps({
        "new": {k: v for k, v in after.items() if v != before.get(k, 0)},
        "used": sorted(k for k, v in after.items() if v),
        "report": [report.compiled, report.loaded],
        "fallback": int(traj.fallback.sum()),
    }))
    """
)


@pytest.mark.parametrize(("scenario", "solver", "duration"),
                         [("circle-joint4-lock", "pdnn", 1.5), ("paper-detection", "exact", 0.3)])
def test_the_warm_up_compiles_what_the_run_uses_and_only_that(scenario: str, solver: str, duration: float) -> None:
    """In a fresh process, a few ticks of the run's configuration leave nothing for the run to
    compile (its unreachable ticks and the observer included), and a plain run never touches the
    observer's, the MuJoCo plant's or the closed-loop PDNN's kernels."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", WARM_UP_PROBE, scenario, solver, str(duration)], env=env,
                          capture_output=True, text=True, timeout=1800, check=True)  # fmt: skip
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["new"] == {}, result["new"]
    assert sum(result["report"]) > 0  # the warm-up compiled or loaded the kernels
    used = result["used"]
    assert not any(k.startswith(("ftik.physics.", "ftik.controllers.pdnn_ode.", "ftik.controllers.mink."))
                   for k in used), used  # fmt: skip
    observer = [k for k in used if k.startswith("ftik.observer.")]
    if scenario == "paper-detection":
        assert observer  # the scenario runs the observer
    else:
        assert observer == [] and result["fallback"] > 0, used
