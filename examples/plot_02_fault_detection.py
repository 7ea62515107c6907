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
# σ is only plotted once the joint is excited (before that its estimate means nothing). Joint 3
# drops to 0 within 10 ms of the start; joints 6 and 7 are seen only once the probe moves them
# at 0.1 s.
fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
for i, name in enumerate(traj.joint_names, start=1):
    first = traj.meta["observer"]["first_excited_s"].get(name)
    if first is None:
        continue
    seen = traj.t >= first
    ax.plot(traj.t[seen], traj.columns[f"sigma{i}"][seen], label=name)
ax.axhline(0.7, color="0.5", ls=":", lw=0.8)
ax.set(xlabel="t [s]", ylabel="estimated effectiveness σ", title="observer: least-squares σ", ylim=(-0.1, 1.2))
ax.legend(ncol=4, fontsize=8)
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
