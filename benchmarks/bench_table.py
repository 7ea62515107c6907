"""The README's benchmark table: ``ftik bench`` on ``paper-circle``, printed as Markdown.

Runs the whole benchmark (identical problems from one closed-loop ``exact`` run, every
installed backend, ``pdnn-ode`` and the baselines; see :mod:`ftik.tools.bench` for what is timed and
how), then prints the result table (accuracy, solve / bare call / tick, tick ×FK+J), the worst-tick
table (p99.9, max, feasible and infeasible ticks apart, iterations), the machine line, the exact
command and the notes. With ``--json`` it only renders an earlier ``bench.json``.

    python benchmarks/bench_table.py --out ftik-out/bench-paper-circle   # full 30 s run, 3 timed passes
    python benchmarks/bench_table.py --duration 5 --repeat 1
    python benchmarks/bench_table.py --scenario circle-joint4-lock --duration 5   # unreachable from ~1.07 s
    python benchmarks/bench_table.py --json ftik-out/bench-paper-circle/bench.json
    python benchmarks/bench_table.py --solvers pdnn,exact,pink,mink --headline --readme README.md
    python benchmarks/bench_table.py --solvers pdnn,exact,placo,drake,pink,mink --duration 12 --headline
                                     # the peers (placo and Drake need pip install -e ".[placo,drake]")

``--headline`` prints the README's small table instead (accuracy and tick time, one row per
controller, the command and the machine under it); ``--readme FILE`` also writes it into FILE
between the lines ``<!-- figures: bench-headline -->`` and ``<!-- /figures: bench-headline -->``
(``python benchmarks/regenerate.py --only bench-headline`` writes it into the README and the
benchmark page from one run).
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
from pathlib import Path

from ftik.tools.bench import BenchResult, machine_line, markdown_table, plot_bench, run_bench, write_json

START, END = "<!-- figures: bench-headline -->", "<!-- /figures: bench-headline -->"


def _e(value: float | None) -> str:
    return "N/A" if value is None else f"{value:.2e}"


def _shown(command: str) -> str:
    """The command without the options that only say where results go (``--out``, ``--readme``)."""
    words = shlex.split(command)
    keep = []
    skip = False
    for w in words:
        if skip:
            skip = False
        elif w in ("--out", "--readme"):
            skip = True
        elif not w.startswith(("--out=", "--readme=")):
            keep.append(w)
    return shlex.join(keep)


def headline(result: BenchResult) -> str:
    """The README's table: per controller, its deviation from the exact optimum on the identical
    problems, the closed-loop error and the whole controller tick, against ftik's fastest tick; for
    a peer also the library's own call on the same states (mink: ``solve_ik``; placo: its state,
    ``update_kinematics`` and ``solve``; Drake: ``SetPositions`` and ``DoDifferentialInverseKinematics``),
    what its user pays without ftik's box and record around it."""
    rows = [r for r in result.records if r.median_tick_us is not None]
    fastest = min((r for r in rows if r.kind == "backend"), key=lambda r: r.median_tick_us, default=None)
    lines = [
        "| controller | max deviation from the exact optimum [rad/s] | closed-loop max err [m] "
        "| tick med / p99 [µs] | tick × ftik's fastest | library's own call med / p99 [µs] "
        "| own call × ftik's fastest |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = "N/A" if fastest is None else f"{r.median_tick_us / fastest.median_tick_us:.1f}"
        own = own_ratio = "-"
        if r.kind == "baseline" and r.median_bare_us is not None and r.p99_bare_us is not None:
            own = f"{r.median_bare_us:.1f} / {r.p99_bare_us:.1f}"
            own_ratio = "N/A" if fastest is None else f"{r.median_bare_us / fastest.median_tick_us:.2f}"
        lines.append(
            f"| {r.solver} | {_e(r.max_deviation_from_exact)} | {_e(r.max_position_error_m)} "
            f"| {r.median_tick_us:.1f} / {r.p99_tick_us:.1f} | {ratio} | {own} | {own_ratio} |"
        )
    lines += [
        "",
        f"From `{_shown(result.command)}` ({result.scenario}, {result.problems} ticks, {result.repeat} timed passes; "
        f"{machine_line(result.machine)}).",
    ]
    return "\n".join(lines)


def write_readme(path: Path, block: str) -> None:
    """Put ``block`` between the markers of ``path`` (which must hold both)."""
    text = path.read_text()
    pattern = re.compile(re.escape(START) + r".*?" + re.escape(END), flags=re.S)
    if not pattern.search(text):
        raise SystemExit(f"{path}: no {START} ... {END} block")
    path.write_text(pattern.sub(lambda _: f"{START}\n{block}\n{END}", text, count=1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-circle")
    ap.add_argument("--solvers", default=None, help="comma-separated (default: all installed + baselines)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=None, help="[s], default the scenario's 30 s")
    ap.add_argument("--out", default=None, help="also write bench.json and bench.png here")
    ap.add_argument("--json", default=None, help="render this bench.json instead of running")
    ap.add_argument("--headline", action="store_true", help="print the README's small table instead")
    ap.add_argument("--readme", default=None, help="with --headline: write the table into this file's block")
    args = ap.parse_args(argv)

    if args.json:
        result = BenchResult.from_dict(json.loads(Path(args.json).read_text()))
    else:
        solvers = None if args.solvers is None else [s.strip() for s in args.solvers.split(",") if s.strip()]
        given = sys.argv[1:] if argv is None else argv
        command = shlex.join(["python", "benchmarks/bench_table.py", *given])

        def report(desc: str, done: int, total: int) -> None:
            print(f"[{done:3d}/{total}] {desc}", file=sys.stderr, flush=True)

        result = run_bench(args.scenario, solvers, args.repeat, args.duration, report, command)
        if args.out:
            out = Path(args.out)
            out.mkdir(parents=True, exist_ok=True)
            write_json(result, out / "bench.json")
            plot_bench(result, out / "bench.png")
    if args.headline:
        block = headline(result)
        print(block)
        if args.readme:
            write_readme(Path(args.readme), block)
        return 0
    print(markdown_table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
