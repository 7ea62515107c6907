"""
A fault campaign on a tiny grid
===============================

``ftik campaign`` (and :func:`ftik.tools.campaign.run_campaign`) runs many closed-loop runs —
lock sets × lock times × paths × with and without the observer — on a Dask cluster, one
:class:`~ftik.tools.campaign.RunSpec` per run. The full grid is 756 runs; this example runs one
lock set (joint 3 locked from the start) on both paper paths and both arms, coarsely (dt = 50 ms,
1 s of each path) on a one-worker local cluster, so that it takes seconds.
"""

# %%
# The grid and the run
# --------------------
# :func:`~ftik.tools.campaign.build_grid` validates the grid before any worker starts; here
# ``max_locked=1`` gives the 7 single-joint lock sets, of which we keep joint 3's. Dask starts
# its local workers with the *spawn* method, which re-imports the main module: a script calls
# :func:`~ftik.tools.campaign.run_campaign` under ``if __name__ == "__main__":``.
import matplotlib.pyplot as plt

from ftik.tools.campaign import CampaignResult, build_grid, run_campaign


def tiny_campaign() -> CampaignResult:
    grid = build_grid(paths=("circle", "square"), max_locked=1, lock_times=(0.0,), dt=0.05,
                      duration=1.0)
    specs = [spec for spec in grid if spec.locked == ("joint3",)]
    return run_campaign(specs=specs, n_workers=1)


if __name__ == "__main__":
    result = tiny_campaign()
    for row in result.rows:
        arm = "observer" if row.observer else "aware   "
        print(
            f"{row.path:6s} {arm} locked {row.lock_set}: max error {row.max_error_m:.2e} m, "
            f"fallback ticks {row.fallback_ticks}, {row.wall_time_s:.2f} s"
        )
    print(f"{len(result.rows)} runs in {result.wall_time_s:.1f} s on {result.scheduler}")

# %%
# The result rows are typed (:class:`~ftik.tools.campaign.RunRow`);
# :meth:`~ftik.tools.campaign.CampaignResult.write` would store them as Parquet with a JSON
# summary and the heatmap of the full campaign.
if __name__ == "__main__":
    labels = [f"{r.path}\n{'observer' if r.observer else 'aware'}" for r in result.rows]
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    colors = ["C1" if r.observer else "C0" for r in result.rows]
    ax.bar(labels, [r.max_error_m for r in result.rows], color=colors)
    ax.set(yscale="log", ylabel="max EE error [m]", title="joint 3 locked at 0 s, dt = 50 ms, 1 s")
    plt.show()
