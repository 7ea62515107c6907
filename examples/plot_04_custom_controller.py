"""
A custom controller
===================

Anything with ``reset(path, dt, q0)`` and ``step(q, t, known) -> ftik.Step`` is a
:class:`ftik.Controller`; nothing needs registering. Here a damped pseudoinverse that
zeroes the Jacobian columns of the joints it *knows* are locked. It runs unaware of a lock of
joint 3 at 0.5 s; the fault observer finds the lock and the controller adapts through
``known.locked``.
"""

# %%
# The controller
# --------------
import matplotlib.pyplot as plt
import numpy as np

import ftik


class DampedPinv:
    """``u = Jᵀ (J Jᵀ + δ I)⁻¹ v`` with ``v = (r_d(t + dt) - r) / dt``; locked columns zeroed."""

    def __init__(self, robot: ftik.Robot, damping: float = 1e-8) -> None:
        self.robot, self.damping = robot, damping

    def reset(self, path: ftik.Path, dt: float, q0: np.ndarray) -> None:
        self.path, self.dt = path, dt

    def step(self, q: np.ndarray, t: float, known: ftik.KnownFaults) -> ftik.Step:
        r, J = self.robot.kinematics(q)
        J[:, list(known.locked)] = 0.0  # what the observer (or the schedule, if aware) says
        v = (self.path.position(t + self.dt) - r) / self.dt
        u = J.T @ np.linalg.solve(J @ J.T + self.damping * np.eye(3), v)
        return ftik.Step(u, position=r)


# %%
# Run it: with the observer, and blind
# ------------------------------------
robot, q0 = ftik.load_robot("iiwa7"), ftik.scenarios.THETA0
path = ftik.Circle(robot.position(q0), radius=0.2, duration=30.0)
faults = [ftik.JointLock("joint3", 0.5)]
runs = {
    "observer on": ftik.simulate(
        robot, path, faults, DampedPinv(robot), duration=2.0, q0=q0, aware=False,
        observer=ftik.FaultObserver(),
    ),
    "no observer": ftik.simulate(robot, path, faults, DampedPinv(robot), duration=2.0, q0=q0,
                                 aware=False),
}
observed = runs["observer on"].meta
print("joint3:", observed["joint_status"]["joint3"], "at",
      observed["detection_time_s"]["joint3"], "s")
for label, traj in runs.items():
    print(f"{label}: max EE error after 1 s {traj.position_error[traj.t > 1.0].max():.2e} m")

# %%
# Once joint 3 is known to be locked, the pseudoinverse stops commanding it and the error falls
# back to the discretisation level; the blind controller keeps asking the locked joint to move.
fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
for label, traj in runs.items():
    ax.semilogy(traj.t, traj.position_error + 1e-16, label=label)
ax.axvline(0.5, color="0.5", ls="--", lw=0.8)
ax.set(xlabel="t [s]", ylabel="|r - r_d| [m]", title="damped pseudoinverse, joint 3 locks at 0.5 s")
ax.legend()
plt.show()
