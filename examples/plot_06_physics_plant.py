"""
Physics in the loop: the MuJoCo arm
===================================

The paper's circle with its locks (joint 7 from the start, joint 3 at 5 s) on two plants: the
ideal kinematic plant of the paper (the joints do exactly what they are told) and
:class:`ftik.physics.MujocoPlant`, a MuJoCo iiwa 7 with the published link masses, servo drives
that take the velocity command one tick late and track it through a 2 ms command filter, brakes,
and a noisy, quantised encoder (``pip install "ftik[physics]"``). The fault-aware QP controller
runs lag-aware on the physics plant (the plant's
:meth:`~ftik.physics.MujocoPlant.controller_options`): aiming at the next target with gain 1/dt,
the default, is unstable with a tick of delay.
"""

# %%
# Six seconds on each plant
# -------------------------
import matplotlib.pyplot as plt

import ftik
from ftik.physics import MujocoPlant

robot = ftik.load_robot("iiwa7")
plant = MujocoPlant(robot)
ideal = ftik.run_scenario("paper-circle", "exact", duration=6.0)
physics = ftik.run_scenario("paper-circle", "exact", duration=6.0, plant=plant)
for name, traj in (("ideal plant", ideal), ("MuJoCo plant", physics)):
    s = traj.summary()
    print(f"{name:13s} max EE error {s['max_position_error_m']:.2e} m, "
          f"rms {s['rms_position_error_m']:.2e} m, "
          f"fallback ticks {s['fallback_ticks']}")
print("controller on the MuJoCo plant:", {k: physics.meta[k] for k in ("kp", "lead_s", "lag_s")})

# %%
# Tracking error
# --------------
# The physics run's largest error is the start from rest (the circle starts at full speed; the
# first tick's command arrives a tick late); the locks cost a few micrometres while the other
# joints' drives take over joint 3's share.
fig, ax = plt.subplots(figsize=(8, 3.5), constrained_layout=True)
ax.semilogy(ideal.t, ideal.position_error + 1e-16, label="ideal plant")
ax.semilogy(physics.t, physics.position_error + 1e-16, label="MuJoCo plant")
ax.axvline(5.0, color="0.5", ls=":", lw=0.8)
ax.set(xlabel="t [s]", ylabel="|r - r_d| [m]", title="paper circle, joint 3 locks at 5 s")
ax.legend()
plt.show()

# %%
# The brake and the drives
# ------------------------
# On the ideal plant a locked joint's angle stays exactly where it was; on the MuJoCo plant the
# brake (a stiff joint equality switched on at the lock angle) stops a moving joint and gives a
# little. At the start the drives show their model: the command arrives a tick late and the joint
# follows it through the 2 ms command filter, which the controller's feed-forward inverts.
fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.2), constrained_layout=True)
k = int(round(5.0 / 1e-3))
window = slice(k - 20, k + 200)
a.plot(physics.t[window], 1e6 * (physics.q[window, 2] - physics.q[k, 2]), label="MuJoCo plant")
a.plot(ideal.t[window], 1e6 * (ideal.q[window, 2] - ideal.q[k, 2]), label="ideal plant")
a.set(xlabel="t [s]", ylabel="joint 3 - its lock angle [µrad]", title="a brake engaging at 5 s")
a.legend(fontsize=8)
start = slice(0, 20)
b.step(physics.t[start], 1e3 * physics.qd_cmd[start, 1], where="post", label="command (MuJoCo run)")
b.step(physics.t[start], 1e3 * physics.qd[start, 1], where="post", label="actual, MuJoCo plant")
b.step(ideal.t[start], 1e3 * ideal.qd[start, 1], where="post", label="actual, ideal plant")
b.set(xlabel="t [s]", ylabel="joint 2 velocity [mrad/s]", title="the start from rest")
b.legend(fontsize=8)
plt.show()
