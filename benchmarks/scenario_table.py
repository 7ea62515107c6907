"""The scenario table of docs/results/index.md: every scenario with exact, pdnn and pdnn-ode (and
the fault-unaware baseline), max/RMS EE error, infeasible ticks and simulation wall time (after a
ten-tick warm-up run of the same controller, so numba's compilation is not in it).

    python benchmarks/scenario_table.py            # all scenarios
    python benchmarks/scenario_table.py paper-circle paper-square
"""

from __future__ import annotations

import platform
import sys
import warnings

import ftik
from ftik.scenarios import SCENARIOS


def rows(names: list[str]) -> list[str]:
    out = [
        "| scenario | solver | knows faults | max EE error [m] | RMS [m] | infeasible ticks | sim wall [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in names:
        sc = SCENARIOS[name]
        runs = [("exact", None), ("pdnn", None)]
        if sc.task == "position" and not sc.observer:
            runs += [("pdnn-ode", None), ("exact", False)]
        for solver, aware in runs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
                ftik.run_scenario(name, solver, aware=aware, duration=10 * sc.dt)  # compiles the kernels
                s = ftik.run_scenario(name, solver, aware=aware).summary()
            knows = "observer" if sc.observer else ("yes" if s["controller_knows_faults"] else "no")
            out.append(
                f"| {name} | {solver} | {knows} | {s['max_position_error_m']:.2e} | {s['rms_position_error_m']:.2e} "
                f"| {s['fallback_ticks']} / {s['ticks']} | {s['wall_time_s']:.2f} |"
            )
            print(out[-1], file=sys.stderr, flush=True)
    return out


def main(argv: list[str]) -> int:
    names = argv or list(SCENARIOS)
    print(f"machine: {platform.machine()}, {platform.processor() or platform.platform()}, python "
          f"{platform.python_version()}; command: python benchmarks/scenario_table.py {' '.join(argv)}".rstrip())
    print("\n".join(rows(names)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
