"""
The paper's circle
==================

The paper's first scenario (:ref:`design-scenarios`): the iiwa's end effector draws a 0.2 m circle in 30 s
while joint 7 is locked from the start, joint 3 locks at 5 s and joint 5 at 10 s. The
controller knows the faults (they are pinned to zero in the box of the QP (6)) and solves the
QP with the primal–dual neural network (7) at 1 kHz.
"""

# %%
# Run the scenario from the library
# ---------------------------------
# :func:`ftik.run_scenario` builds the path from the start configuration θ0, the fault
# schedule and the controller (``"pdnn"``: a :class:`ftik.QPController` with the PDNN backend),
# then runs :func:`ftik.simulate`.
import matplotlib.pyplot as plt
import numpy as np

import ftik

traj = ftik.run_scenario("paper-circle", "pdnn")
summary = traj.summary()
print(f"max EE error {summary['max_position_error_m']:.2e} m (paper: < 2e-4 m)")
print(f"infeasible ticks: {int(traj.fallback.sum())} of {len(traj.t)}")

# %%
# Joint angles (the paper's Fig. 1)
# ---------------------------------
# A locked joint's angle stays exactly constant from its lock time on.
fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
for i, name in enumerate(traj.joint_names):
    ax.plot(traj.t, traj.q[:, i], label=name)
for fault in traj.meta["faults"]:
    ax.axvline(fault["time_s"], color="0.5", ls="--", lw=0.8)
ax.set(xlabel="t [s]", ylabel="joint angle [rad]", title="paper-circle: joint angles")
ax.legend(ncol=4, fontsize=8)
plt.show()


# %%
# Path and tracking error (the paper's Fig. 3)
# --------------------------------------------
fig, (top, err) = plt.subplots(1, 2, figsize=(9, 4), constrained_layout=True)
top.plot(traj.xd[:, 0], traj.xd[:, 1], "k--", lw=1, label="desired")
top.plot(traj.x[:, 0], traj.x[:, 1], lw=1, label="actual")
top.set(xlabel="x [m]", ylabel="y [m]", title="top view", aspect="equal")
top.legend(fontsize=8)
err.semilogy(traj.t, np.maximum(traj.position_error, 1e-16))
err.set(xlabel="t [s]", ylabel="|r - r_d| [m]", title="end-effector error")
plt.show()
