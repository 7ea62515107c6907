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
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from ftik.tools.bench import BenchResult, markdown_table, plot_bench, run_bench, write_json


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-circle")
    ap.add_argument("--solvers", default=None, help="comma-separated (default: all installed + baselines)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=None, help="[s], default the scenario's 30 s")
    ap.add_argument("--out", default=None, help="also write bench.json and bench.png here")
    ap.add_argument("--json", default=None, help="render this bench.json instead of running")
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
    print(markdown_table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
