"""Regenerate every results table the docs quote, from its benchmark script, in one command.

A quoted table sits in its page between two markers naming it::

    <!-- figures: scenario-table -->
    ... (written by this script: the table, then the command and the machine) ...
    <!-- /figures: scenario-table -->

and :data:`FIGURES` says which script writes it. ``python benchmarks/regenerate.py`` runs each
script, rewrites each block in place (timings marked as this machine's, the load average beside
them), and refreshes ``benchmarks/figures.json``: the exact figures (errors, tick counts, sets;
no timings) of a short run of the same scripts. ``tests/test_figures.py`` re-runs those short runs
and fails when they no longer match, so a change that moves a figure cannot land without its
table being regenerated.

Usage::

    python benchmarks/regenerate.py                    # every table (the scripts add up to an hour or more)
    python benchmarks/regenerate.py --only scenario-table
    python benchmarks/regenerate.py --check-only       # only figures.json (seconds)
    python benchmarks/regenerate.py --list
    python benchmarks/regenerate.py --from-json soak=soak.json   # a table from its script's JSON

:data:`NOT_REGENERATED` lists the figures the pages quote that are not (yet) under markers, each
with its command (or none: those figures have no script behind them yet).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
CHECKS = ROOT / "benchmarks" / "figures.json"
#: Where the long scripts' own JSON goes (``--from-json`` rewrites a table from it).
OUT = ROOT / "ftik-out" / "figures"
#: Ticks of each scenario in the short runs of the exact check.
CHECK_TICKS = 20


def _module(name: str) -> Any:
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"ftik_bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def scenario_check() -> list[dict[str, Any]]:
    """The scenario table's exact figures on :data:`CHECK_TICKS` ticks of every scenario."""
    mod = _module("scenario_table")
    from ftik.scenarios import SCENARIOS

    rows = mod.figures(list(SCENARIOS), warm_up=False, ticks=CHECK_TICKS)
    return [{k: v for k, v in r.items() if k not in mod.TIMINGS} for r in rows]


def scenario_block() -> list[str]:
    """The scenario table (the whole scenarios)."""
    from ftik.scenarios import SCENARIOS

    return list(_module("scenario_table").rows(list(SCENARIOS)))


def first_use_block() -> list[str]:
    """The CLI's first-use times (``compile_profile.py --commands``) as a table with the ratios."""
    load = os.getloadavg()[0]
    return first_use_lines(_module("compile_profile").time_commands(), load)


def first_use_lines(timed: list[dict[str, Any]], load: float) -> list[str]:
    """:func:`first_use_block` from ``compile_profile.py --commands --json``'s ``commands`` and
    the load average at its start."""
    by = {r["command"]: r["seconds"] for r in timed}
    version = by["ftik --version"]
    warm = by["ftik run paper-circle (warm)"]
    lines = ["| command | wall [s] | × `ftik --version` | × warm run |", "|---|---|---|---|"]
    for r in timed:
        lines.append(f"| {r['command']} | {r['seconds']:.1f} | {r['seconds'] / version:.1f} | "
                     f"{r['seconds'] / warm:.2f} |")  # fmt: skip
    return lines + ["", f"Load average {load:.2f} when it started (on two cores a load above 2 means shared cores: "
                        "compare the ratios, measured in one run)."]


def mutants_block() -> list[str]:
    """The mutation score (``mutants.py``): killed of counted, and every survivor."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        _module("mutants").main(["--json", f"{tmp}/m.json"])
        return mutant_lines(json.loads(Path(f"{tmp}/m.json").read_text()))


def mutant_lines(data: dict[str, Any]) -> list[str]:
    """:func:`mutants_block` from ``mutants.py --json``'s file."""
    results = data["results"]
    counted = [r for r in results if r["outcome"] in ("killed", "survived")]
    killed = sum(r["outcome"] == "killed" for r in counted)
    lines = [f"**{killed} of {len(counted)} mutants killed ({100 * killed / max(len(counted), 1):.0f} %)**"
             f"{'' if len(results) == len(counted) else f'; {len(results) - len(counted)} stale or in error'}.", ""]
    lines += ["| mutant | file | what it breaks | outcome |", "|---|---|---|---|"]
    lines += [f"| {r['name']} | `{r['file']}` | {r['why'].replace('|', chr(92) + '|')} | {r['outcome']} |"
              for r in results]  # fmt: skip
    ran = {r["name"] for r in results}
    missing = [m.name for m in _module("mutants").MUTANTS if m.name not in ran]
    if missing:
        lines += ["", f"Not run in this pass ({len(missing)} of the {len(ran) + len(missing)} mutants): "
                  + ", ".join(missing) + "."]
    return lines


def hostile_block() -> list[str]:
    """The hostile-input table (``hostile_input.py --markdown``: seed 0, the full set), then what
    the ``failed`` simulations were."""
    mod = _module("hostile_input")
    t0 = time.perf_counter()
    tallies = mod.run(1.0, 0)
    lines = [*mod.markdown(tallies), "", f"Seed 0, {time.perf_counter() - t0:.1f} s in all (this machine's)."]
    sim = tallies.get("simulate")
    if sim is not None and sim.failures:
        lines += ["", "The first failed simulations: " + "; ".join(sim.failures) + "."]
    return lines


def hostile_check() -> list[dict[str, Any]]:
    """The hostile-input outcome counts and flags (no times) of a small slice (scale 0.02, seed
    0, the entry points without closed loops)."""
    tallies = _module("hostile_input").run(0.02, 0, ("api", "solve", "urdf", "collision"))
    # (not the "printed" flag: on a cold kernel cache the library's one compile line lands on
    # file descriptor 2 during build_qp's first call; tests/test_hostile.py checks the flags)
    return [{"entry": k, "cases": t.cases, "outcomes": dict(sorted(t.outcomes.items())),
             "flags": dict(sorted((f, c) for f, c in t.flags.items() if f != "printed"))}
            for k, t in tallies.items()]  # fmt: skip


def _bench(solvers: list[str] | None, duration: float | None, command: str) -> Any:
    from ftik.tools.bench import run_bench

    return run_bench("paper-circle", solvers, 3, duration, None, command)


#: The integrators table: the PDNN's and the beyond-the-paper controllers' rows.
INTEGRATORS = ["pdnn", "pdnn-euler", "pdnn-rest", "pdnn-accel"]


def integrators_block() -> list[str]:
    """``bench_table.py --solvers pdnn,pdnn-euler,pdnn-rest,pdnn-accel --duration 1.5``: both
    tables and the notes."""
    from ftik.tools.bench import markdown_table

    result = _bench(INTEGRATORS, 1.5, FIGURE_COMMANDS["integrators"])
    return _bulleted(markdown_table(result).splitlines())


def _bulleted(lines: list[str]) -> list[str]:
    """The bench's notes under its tables as a Markdown list (one item each, not one paragraph)."""
    return [line if not line or line.startswith("|") else f"- {line}" for line in lines]


def integrators_check() -> list[dict[str, Any]]:
    """The integrators table's exact columns (deviation from exact, residual, closed-loop error,
    iterations) on 0.05 s of paper-circle, one timed pass."""
    from ftik.tools.bench import run_bench

    result = run_bench("paper-circle", INTEGRATORS, 1, 0.05)
    keys = ("solver", "max_deviation_from_exact", "max_equality_residual", "max_bound_violation",
            "max_position_error_m", "median_iterations", "max_iterations", "failures")  # fmt: skip
    return [{k: getattr(r, k) for k in keys} for r in result.records]


def full_block() -> list[str]:
    """``bench_table.py``: every installed backend and the baselines on the whole paper circle."""
    from ftik.tools.bench import markdown_table

    return _bulleted(markdown_table(_bench(None, None, "python benchmarks/bench_table.py")).splitlines())


def headline_block() -> list[str]:
    """The README's headline (``bench_table.py --solvers pdnn,exact,pink,mink --headline``), its
    own "From" line left to :func:`regenerate`'s note."""
    table = _module("bench_table").headline(_bench(["pdnn", "exact", "pink", "mink"], None,
                                                   FIGURE_COMMANDS["bench-headline"]))  # fmt: skip
    return table.split("\n\nFrom ")[0].splitlines()


def soak_block() -> list[str]:
    """The 10-minute observed soak (``soak.py --minutes 10 --observer --probe --noise 1e-3``)."""
    OUT.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "benchmarks/soak.py", "--minutes", "10", "--observer", "--probe", "--noise", "1e-3",
           "--out", str(OUT / "soak.json")]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return soak_lines(json.loads((OUT / "soak.json").read_text()), os.getloadavg()[0])


def soak_lines(res: dict[str, Any], load: float) -> list[str]:
    """:func:`soak_block` from ``soak.py --out``'s file and the load average at its end."""
    s, lk = res["soak"], res.get("leak")
    d = s["detection"] or {}
    faults = ", ".join(f"{f['joint']} {f['kind']} at {f['time_s']:.1f} s" for f in s["faults"])
    mins = s["per_minute"]
    lines = [f"- seed {s['seed']}, faults: {faults};"]
    for name, w in d.get("losses", {}).items():
        delay = w["first_verdict_delay_s"]
        est = w["estimate_final"]
        lines.append(f"- the loss of {name} to {w['factor']:.3f} at {w['onset_s']:.1f} s: first verdict "
                     f"{w['first_verdict'] or 'none'}" + ("" if delay is None else f" after {1e3 * delay:.0f} ms")
                     + f", final status {w['final_status']}, estimate "
                     + ("-" if est is None else f"{est:.4f} (off by {w['estimate_error']:.1e})") + ";")
    lines += [
             f"- non-finite values: {'none' if s['finite'] else 'SOME'}; fallback ticks {s['fallback_ticks']}, "
             f"failed {s['failed_ticks']}; false alarms {d.get('n_false_alarms', '-')}, false `weakened` "
             f"{d.get('n_false_weakened', '-')}; judged faulty at some tick: {', '.join(d.get('flagged', [])) or '-'};",
             f"- max error {s['max_error_m']:.1e} m, rms {s['rms_error_m']:.1e} m; per minute max "
             + " / ".join(f"{m['max_error_m']:.1e}" for m in mins) + " m;"]  # fmt: skip
    if lk:
        lines.append(f"- heap {lk['heap_growth_mb']:+.3f} MB over {lk['runs']} leak runs of {lk['seconds']:g} s; "
                     f"RSS {s['rss_before_mb']:.0f} MB after the warm-up, {s['rss_peak_mb']:.0f} MB at the peak "
                     f"({s['trajectory_mb']:.0f} MB of it trajectory arrays), {s['rss_after_mb']:.0f} MB at the end;")
    lines.append(f"- {s['us_per_tick']:.0f} µs a tick (the whole loop: controller, observer with probing, plant, "
                 f"record), {s['wall_time_s']:.0f} s of wall time for {s['minutes']:g} minutes at 1 kHz, load "
                 f"average {load:.2f} at its end (this machine's).")
    return lines


def physics_soak_block() -> list[str]:
    """The MuJoCo plant's 10-minute fault-free soak (``physics_soak.py``), seeds 0 and 1."""
    mod = _module("physics_soak")
    runs = []
    for seed in (0, 1):
        mod.main(["--minutes", "10", "--seed", str(seed), "--out", str(OUT / f"physics-soak-{seed}")])
        runs.append(json.loads((OUT / f"physics-soak-{seed}" / "physics_soak.json").read_text()))
    return physics_soak_lines(runs)


def physics_soak_lines(runs: list[dict[str, Any]]) -> list[str]:
    """:func:`physics_soak_block` from ``physics_soak.json`` files."""
    lines = ["| seed | false alarms | statuses at the end | max EE error [m] | rms [m] | fallback / failed ticks | "
             "probes | per tick [µs] | wall [s] | load average |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        statuses = ", ".join(f"{v} {k}" for k, v in sorted(_count(r["joint_status"]).items()))
        lines.append(f"| {r['seed']} | {r['n_false_alarms']} | {statuses} | {r['max_error_m']:.2e} | "
                     f"{r['rms_error_m']:.1e} | {r['fallback_ticks']} / {r['failed_ticks']} | {r['probes']} | "
                     f"{r['us_per_tick']:.0f} | {r['wall_time_s']:.0f} | {r['loadavg_1min']:.2f} |")
    return lines


def _count(status: Any) -> dict[str, int]:
    values = status.values() if isinstance(status, dict) else status
    out: dict[str, int] = {}
    for v in values:
        out[str(v)] = out.get(str(v), 0) + 1
    return out


def degraded_block() -> list[str]:
    """``degraded_vs_ls.py --markdown`` (40 random cases and the vertical circle, seed 0)."""
    import ftik

    mod = _module("degraded_vs_ls")
    return mod.markdown(mod.table(ftik.load_robot("iiwa7")))


def degraded_check() -> list[dict[str, Any]]:
    """The first three cases (the vertical circle and two random ones), ``pdnn``, at dt 0.02 s."""
    import ftik

    mod = _module("degraded_vs_ls")
    rows = mod.table(ftik.load_robot("iiwa7"), cases=2, dt=2e-2, backends="pdnn")
    return [{k: v for k, v in r.items() if k != "case"} for r in rows]


def collision_block() -> list[str]:
    """``collision_runs.py --markdown`` (pdnn, 30 s runs)."""
    return list(_module("collision_runs").markdown(_module("collision_runs").rows("pdnn")))


def collision_check() -> list[dict[str, Any]]:
    """The collision runs' exact columns (clearance, pair, errors, blocked and unreachable ticks;
    not the solve times) on the first 2 s of each."""
    mod = _module("collision_runs")
    return [dict(zip(mod.HEADER[:-1], r[:-1], strict=True)) for r in mod.rows("pdnn", duration=2.0)]


@dataclass(frozen=True)
class Figure:
    """One quoted table.

    Attributes:
        name: Its marker name.
        pages: The pages (relative to the repository) that quote it between its markers.
        command: The command that produces it, as quoted beside it.
        block: Runs the script and returns the table's lines (``None``: the command rewrites its
            pages itself).
        check: The exact figures of a short run (``None``: no short run; then the figure is
            only regenerated).
        timings: What in the table is a timing (marked as this machine's).
    """

    name: str
    pages: tuple[str, ...]
    command: str
    block: Callable[[], list[str]] | None
    check: Callable[[], list[dict[str, Any]]] | None
    timings: str = ""


#: Each figure's command, as quoted beside it.
FIGURE_COMMANDS = {
    "integrators": "python benchmarks/bench_table.py --solvers pdnn,pdnn-euler,pdnn-rest,pdnn-accel --duration 1.5",
    "bench-headline": "python benchmarks/bench_table.py --solvers pdnn,exact,pink,mink --headline",
}

FIGURES = [
    Figure("scenario-table", ("docs/results/index.md",), "python benchmarks/scenario_table.py", scenario_block,
           scenario_check, "sim wall [s]"),
    Figure("bench-headline", ("README.md", "docs/results/benchmark.md"), FIGURE_COMMANDS["bench-headline"],
           headline_block, None, "tick and own-call times (ratios to ftik's fastest beside them)"),
    Figure("first-use", ("README.md", "docs/installation.md"), "python benchmarks/compile_profile.py --commands",
           first_use_block, None, "every time"),
    Figure("mutants", ("docs/results/index.md",), "python benchmarks/mutants.py", mutants_block, None),
    Figure("hostile", ("docs/results/hostile.md",), "python benchmarks/hostile_input.py --markdown", hostile_block,
           hostile_check, "max [ms] and the wall time"),
    Figure("integrators", ("docs/results/benchmark.md",), FIGURE_COMMANDS["integrators"], integrators_block,
           integrators_check, "solve, bare-call and tick times (ratios to the fastest beside them)"),
    Figure("bench-full", ("docs/results/benchmark.md",), "python benchmarks/bench_table.py", full_block, None,
           "solve, bare-call and tick times (ratios to the fastest beside them)"),
    Figure("soak", ("docs/results/limitations.md",),
           "python benchmarks/soak.py --minutes 10 --observer --probe --noise 1e-3", soak_block, None,
           "µs a tick and wall time"),
    Figure("physics-soak", ("docs/physics.md",), "python benchmarks/physics_soak.py", physics_soak_block,
           None, "per tick and wall"),
    Figure("degraded-vs-ls", ("docs/results/limitations.md",), "python benchmarks/degraded_vs_ls.py --markdown",
           degraded_block, degraded_check),
    Figure("collision-runs", ("docs/howto/obstacles.md",), "python benchmarks/collision_runs.py --markdown",
           collision_block, collision_check, "solve median / p99"),
]  # fmt: skip


#: The figures the pages quote that are not under markers yet: ``(page, what, command)``; a
#: command of ``None`` means no script prints that figure yet.
NOT_REGENERATED = [
    ("docs/results/benchmark.md", "placo and Drake as peers (needs the placo venv)",
     "python benchmarks/bench_table.py --scenario paper-circle --solvers pdnn,exact,placo,drake,pink,mink "
     "--duration 12 --repeat 3 --headline"),
    ("docs/results/benchmark.md", "the tick at a clock's time, main against a branch (a one-off comparison)",
     "python benchmarks/profile_tick.py --solver pdnn --duration 2"),
    ("docs/results/benchmark.md", "the adapters' overhead against ftik's settings (1.17x)",
     "python benchmarks/adapter_overhead.py"),
    ("docs/results/benchmark.md, docs/design.md", "the PDNN methods on the random and near-singular QPs",
     "python benchmarks/pdnn_methods.py"),
    ("docs/results/beyond.md", "repeatable motion over 120 turns (~8 min)",
     "python benchmarks/beyond_paper.py --parts repeatable"),
    ("docs/results/beyond.md", "the smooth degraded mode's table",
     "python benchmarks/beyond_paper.py --parts degraded"),
    ("docs/results/detection.md", "detection delays per joint, the paper's observer against least squares",
     "python benchmarks/observer_study.py"),
    ("docs/results/detection.md, docs/design.md", "the weakened-joint study (table 7, z and m)",
     "python benchmarks/observer_study.py --weakened-only --seeds 3"),
    ("docs/results/detection.md", "probing delays", "python benchmarks/detection_study.py"),
    ("docs/results/detection.md", "the two-minute weakened soaks, seeds 0-2",
     "python benchmarks/soak.py --minutes 2 --observer --realistic [--healthy] --seed S --leak-runs 0"),
    ("docs/results/detection.md", "what the observer costs (1.80x, 1.97x, 4.18x)",
     "python benchmarks/system_ratios.py --duration 5"),
    ("docs/results/detection.md", "the realistic plant's 10-minute run (8.8e-5 m)",
     "python benchmarks/detection_study.py --part realistic"),
    ("docs/results/limitations.md", "the blind controller on circle-joint4-lock (1.03 m, 0.42 m, 0.14 m)", None),
    ("docs/results/limitations.md", "accel_limit='robot' on the paper circle (8.2e-5 m)",
     "python benchmarks/degraded_mode.py"),
    ("docs/results/limitations.md", "degraded against feasible tick times on circle-joint4-lock (1.7x)",
     "python benchmarks/bench_table.py --scenario circle-joint4-lock --solvers pdnn,exact --duration 5"),
    ("docs/results/index.md", "the pdnn-ode gain figures", "python benchmarks/pdnn_ode_gain.py"),
    ("docs/results/campaign.md", "the campaign's time", "python benchmarks/system_ratios.py --campaign"),
    ("docs/physics.md", "the runs table (ftik run ... on each plant)", None),
    ("docs/physics.md", "where the error comes from (the plant variants)",
     "python benchmarks/physics_plant.py --part budget"),
    ("docs/physics.md", "what the physics costs (ideal against MuJoCo loop)",
     "python benchmarks/physics_plant.py --part timing"),
    ("docs/physics.md", "the plant's per-tick breakdown (mj_step, drives, encoders, ...)", None),
    ("docs/physics.md", "the drive model's percentages (11 %, 5.1 % of a velocity step)", None),
    ("docs/design.md", "the collision rows' cost before this design", "python benchmarks/collision_tick.py"),
    ("docs/design.md", "the degraded mode against least squares, blind (11 of 21, 1.27 m)",
     "python benchmarks/degraded_vs_ls.py --blind (cases and backends not quoted)"),
    ("docs/howto/obstacles.md", "the capsules' fit", "python benchmarks/fit_capsules.py --iiwa-stack DIR"),
    ("docs/howto/obstacles.md", "the rows' clearance by scene", "python benchmarks/collision_scenes.py --with-rows"),
    ("docs/howto/obstacles.md", "what the rows cost a tick", "python benchmarks/collision_tick.py"),
    ("docs/howto/robot.md", "the arms matrix", "python benchmarks/arms_matrix.py --markdown"),
]  # fmt: skip


def machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"


def replace_block(page: Path, name: str, lines: list[str]) -> bool:
    """Put ``lines`` between ``name``'s markers in ``page``; whether it had them."""
    text = page.read_text()
    pattern = re.compile(rf"(<!-- figures: {re.escape(name)} -->\n)(.*?)(<!-- /figures: {re.escape(name)} -->)", re.S)
    if not pattern.search(text):
        return False
    page.write_text(pattern.sub(lambda m: m.group(1) + "\n".join(lines) + "\n" + m.group(3), text, count=1))
    return True


#: ``--from-json NAME=PATH``: a figure's block from a file its script already wrote.
FROM_JSON: dict[str, Callable[[Any], list[str]]] = {
    "first-use": lambda data: first_use_lines(data["commands"], data["load_average"]),
    "mutants": mutant_lines,
    "soak": lambda data: soak_lines(data, os.getloadavg()[0]),
    "physics-soak": lambda data: physics_soak_lines(data if isinstance(data, list) else [data]),
}


def regenerate(fig: Figure, lines: list[str] | None = None) -> None:
    """Run ``fig``'s script (unless its ``lines`` are given) and rewrite its blocks."""
    if fig.block is None:
        subprocess.run(fig.command.split(), cwd=ROOT, check=True)
        return
    load = "" if lines is not None else f", load average {os.getloadavg()[0]:.2f} at start"
    lines = fig.block() if lines is None else lines
    timings = f"; {fig.timings}: this machine's" if fig.timings else ""
    note = f"From `{fig.command}` ({machine()}{load}, {time.strftime('%Y-%m-%d')}{timings})."
    for page in fig.pages:
        if not replace_block(ROOT / page, fig.name, [*lines, "", note]):
            raise SystemExit(f"{page} has no '<!-- figures: {fig.name} -->' block")


def checks(names: list[str] | None = None) -> dict[str, Any]:
    """The exact figures of every figure's short run."""
    return {f.name: f.check() for f in FIGURES if f.check is not None and (names is None or f.name in names)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", default=None, help="comma-separated figure names")
    p.add_argument("--check-only", action="store_true", help="only refresh benchmarks/figures.json")
    p.add_argument("--list", action="store_true", help="list the figures, their pages and commands")
    p.add_argument("--from-json", action="append", default=[], metavar="NAME=PATH",
                   help="write a figure from the --json file(s) its script wrote, comma-separated "
                        f"({', '.join(FROM_JSON)})")
    args = p.parse_args(argv)
    if args.from_json:
        for item in args.from_json:
            name, _, paths = item.partition("=")
            fig = next(f for f in FIGURES if f.name == name)
            data = [json.loads(Path(path).read_text()) for path in paths.split(",")]
            regenerate(fig, FROM_JSON[name](data[0] if len(data) == 1 else data))
            path = paths
            print(f"{name}: written from {path}")
        return 0
    chosen = [f for f in FIGURES if args.only is None or f.name in args.only.split(",")]
    if args.list:
        for f in chosen:
            print(f"{f.name:16s} {', '.join(f.pages):40s} {f.command}")
        print("\nquoted, not under markers yet:")
        for page, what, command in NOT_REGENERATED:
            print(f"  {page}: {what}: {command or 'NO SCRIPT PRINTS IT'}")
        return 0
    import warnings

    warnings.simplefilter("ignore")
    if not args.check_only:
        for f in chosen:
            t0 = time.perf_counter()
            print(f"{f.name}: {f.command} ...", flush=True)
            regenerate(f)
            print(f"{f.name}: done in {time.perf_counter() - t0:.0f} s", flush=True)
    current = json.loads(CHECKS.read_text()) if CHECKS.exists() else {}
    current.update(checks([f.name for f in chosen]))
    CHECKS.write_text(json.dumps(current, indent=1) + "\n")
    print(f"wrote {CHECKS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
