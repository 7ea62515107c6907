"""The collision scenarios through ftik's compiled tick, with and without their rows: clearance,
error and degraded ticks of each 30 s run (the before/after table of docs/howto/obstacles.md).

    python benchmarks/collision_runs.py              # pdnn, about a minute
    python benchmarks/collision_runs.py --solver exact --markdown

Each scenario runs three ways: the rows with the paper's box (``accel_limit=None``), the rows
with the controller's defaults (the arm's acceleration and jerk limits), and without rows
(``obstacles=()``, ``self_collision=False``). The clearance is the smallest signed distance over
the scenario's pairs at each tick's joint angles (``Trajectory.clearance``), whatever the
controller knew of them.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import ftik

SCENARIOS = ("table-joint2-lock", "sphere-joint2-lock", "self-panda-joint2-lock")
WAYS = (
    ("rows, accel_limit=None", {"accel_limit": None}),
    ("rows, defaults", {}),
    ("no rows", {"accel_limit": None, "obstacles": (), "self_collision": False}),
)


def row(name: str, label: str, traj: ftik.Trajectory) -> list[str]:
    s = traj.summary()
    err = traj.position_error
    last = err[traj.t >= traj.t[-1] - 1.0].max()
    return [name, label, f"{1e3 * s['min_clearance_m']:.2f}", f"{s['closest_pair']} @ {s['min_clearance_at_s']:.2f} s",
            f"{err.max():.2e}", f"{last:.1e}", str(s["blocked_ticks"]), str(s["fallback_ticks"] - s["blocked_ticks"]),
            f"{s['median_solve_us']:.1f} / {s['p99_solve_us']:.1f}"]  # fmt: skip


HEADER = ["scenario", "run", "min clearance [mm]", "closest pair", "max error [m]", "last 1 s [m]", "blocked",
          "unreachable", "solve median / p99 [µs]"]  # fmt: skip


def rows(solver: str = "pdnn", duration: float | None = None, echo: bool = False) -> list[list[str]]:
    """Every scenario run every way (module doc), ``duration`` [s] (``None``: the scenario's)."""
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ftik.InfeasibleTicksWarning)
        for name in SCENARIOS:
            for label, options in WAYS:
                traj = ftik.run_scenario(name, solver, duration=duration, **options)  # type: ignore[arg-type]
                out.append(row(name, label, traj))
                if echo:
                    print(" | ".join(out[-1]), flush=True)
    return out


def markdown(table: list[list[str]]) -> list[str]:
    """The rows as the how-to page's Markdown table."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    return lines + ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in table]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--solver", default="pdnn")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args()
    table = rows(args.solver, echo=not args.markdown)
    if args.markdown:
        print("\n".join(markdown(table)))
    print(f"solver {args.solver}; numpy {np.__version__}")


if __name__ == "__main__":
    main()
