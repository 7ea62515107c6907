"""
Fault detection with probing
============================

The paper's detection scenario: joints 3 and 7 are locked from the start, but the controller is
**not told** (``aware=False``). A :class:`ftik.FaultObserver` runs beside it, estimates each
joint's effectiveness σ (1 healthy, 0 locked) from the commanded and measured joint velocities,
and feeds every joint it finds ``faulty`` back into the QP's box.

Joint 7's position-Jacobian column on the iiwa is identically zero (the end effector lies on
its axis): position tracking never commands it, so no observer can see it and it stays
``unexcited``. With ``probe=True`` the observer moves each unexcited joint a little in the null
space of the task (the end effector does not move) and reads its response.
"""

# %%
# One second of the scenario, with probing
# ----------------------------------------
import matplotlib.pyplot as plt

import ftik

traj = ftik.run_scenario("paper-detection", "exact", duration=1.0, probe=True)
for joint, status in traj.meta["joint_status"].items():
    when = traj.meta["detection_time_s"].get(joint)
    print(f"{joint}: {status}" + (f" (found at {when:.3f} s)" if when is not None else ""))
print("probes:", [(p["joint"], p["kind"], p["outcome"]) for p in traj.meta["observer"]["probes"]])

# %%
# The least-squares effectiveness estimates
# -----------------------------------------
# σ is only plotted once the joint is excited (before that its estimate means nothing). Left,
# the first 40 ms: joint 3's least-squares estimate reads 0 from its first excited tick and the
# verdict ``faulty`` follows at 2 ms; the paper's observer (13), dashed, barely moves before the
# QP stops commanding joint 3 — the paper's "σ3 does not converge". Right, the whole second:
# joints 6 and 7 are seen only once the probes move them, from 0.1 s.
fig, (zoom, whole) = plt.subplots(1, 2, figsize=(9, 3.8), constrained_layout=True,
                                  gridspec_kw={"width_ratios": [1, 1.4]})
for i, name in enumerate(traj.joint_names, start=1):
    first = traj.meta["observer"]["first_excited_s"].get(name)
    if first is None:
        continue
    seen = traj.t >= first
    early = seen & (traj.t <= 0.04)
    zoom.plot(1e3 * traj.t[early], traj.columns[f"sigma{i}"][early], ".-", ms=3, label=name)
    whole.plot(traj.t[seen], traj.columns[f"sigma{i}"][seen], label=name)
early = traj.t <= 0.04
(paper,) = zoom.plot(1e3 * traj.t[early], traj.columns["paper_sigma3"][early], "k--", lw=1,
                     label="joint3, the paper's (13)")
found = traj.meta["detection_time_s"]["joint3"]
zoom.axvline(1e3 * found, color="tab:red", lw=0.8)
zoom.annotate(f" joint3 faulty\n at {1e3 * found:.0f} ms", (1e3 * found, 0.3), color="tab:red",
              fontsize=8)
for ax in (zoom, whole):
    ax.axhline(0.7, color="0.5", ls=":", lw=0.8)
    ax.set(ylim=(-0.1, 1.2))
zoom.set(xlabel="t [ms]", ylabel="estimated effectiveness σ", title="the first 40 ms")
zoom.legend(handles=[paper], fontsize=8, loc="center right")
whole.set(xlabel="t [s]", title="the whole second (probes from 0.1 s)")
whole.legend(ncol=4, fontsize=8)
plt.show()


# %%
# The end effector does not notice the probe
# ------------------------------------------
fig, ax = plt.subplots(figsize=(8, 3), constrained_layout=True)
ax.semilogy(traj.t, traj.position_error + 1e-16)
for probe in traj.meta["observer"]["probes"]:
    ax.axvspan(probe["start_s"], probe["end_s"], color="C1", alpha=0.3)
ax.set(xlabel="t [s]", ylabel="|r - r_d| [m]", title="tracking error (probe window shaded)")
plt.show()
