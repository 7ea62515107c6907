"""The campaign figure: log10 max EE error per lock set x path and lock time, one panel per arm."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .row import RunRow


def _column_key(row: RunRow) -> str:
    times = [float(t) for t in row.lock_times_s]
    return f"{row.path}@{times[0]:g} s" if len(set(times)) == 1 else f"{row.path}\nstaggered"


def plot_heatmap(rows: Sequence[RunRow], target: str | Path, dt: float | None = None) -> Path:
    """Heatmap of log10 max EE error [m] per lock set (rows) x path and lock times (columns),
    one panel per arm; infeasible runs (fallback ticks) are marked with a cross."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.ok and r.max_error_m is not None]
    sets: list[str] = []
    cols: list[str] = []
    for r in ok:
        if r.lock_set not in sets:
            sets.append(r.lock_set)
        c = _column_key(r)
        if c not in cols:
            cols.append(c)
    arms = sorted({bool(r.observer) for r in ok})
    fig, axes = plt.subplots(1, max(1, len(arms)), figsize=(2.5 + 0.8 * len(cols) * max(1, len(arms)),
                                                            1.5 + 0.16 * len(sets)),
                             squeeze=False, constrained_layout=True)
    im = None
    for ax, arm in zip(axes[0], arms or [False], strict=False):
        grid = np.full((len(sets), len(cols)), np.nan)
        infeasible = np.zeros_like(grid, dtype=bool)
        for r in ok:
            if bool(r.observer) != arm:
                continue
            i, j = sets.index(r.lock_set), cols.index(_column_key(r))
            grid[i, j] = np.log10(max(float(r.max_error_m or 0.0), 1e-12))
            infeasible[i, j] = not r.feasible
        im = ax.imshow(grid, aspect="auto", cmap="viridis", vmin=-8, vmax=0, interpolation="nearest")
        yy, xx = np.nonzero(infeasible)
        ax.scatter(xx, yy, marker="x", color="red", s=12, linewidths=0.8)
        ax.set_xticks(range(len(cols)), [c.replace("@", "\nlock @ ") for c in cols], fontsize=7)
        ax.set_yticks(range(len(sets)), sets, fontsize=6)
        ax.set_title("observer, unaware controller" if arm else "controller knows the faults", fontsize=9)
        ax.set_ylabel("locked joints")
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), label="log10 max EE error [m]  (x: infeasible)", shrink=0.6)
    fig.suptitle(f"fault campaign: dt = {dt} s, {len(ok)} runs", fontsize=10)
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return Path(target)
