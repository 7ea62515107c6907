"""Physics in the loop (``pip install "ftik[physics]"``): a MuJoCo model of a ftik robot and a
plant that simulates it behind :func:`ftik.simulate`'s plant seam.

- :mod:`ftik.physics.model` — :func:`build_model`: the robot's Pinocchio tree as a MuJoCo model
  with masses, joint damping, friction and armature (:class:`ArmDynamics`, :func:`dynamics_of`),
  servo actuators with gravity compensation and brakes;
- :mod:`ftik.physics.iiwa7` — the KUKA iiwa 7's published link inertias, in ftik's DH frames;
- :mod:`ftik.physics.plant` — :class:`MujocoPlant`: the drives (:class:`ServoConfig`) tracking
  ftik's velocity command, brakes at the lock angle, encoder quantisation and noise.

Importing this package does not import MuJoCo; building a model does, and says which extra to
install when it is missing (:class:`ftik.MissingDependency`).
"""

from __future__ import annotations

from ._deps import EXTRA, mujoco_available, require_mujoco
from .model import ArmDynamics, LinkInertia, PhysicsModel, build_model, dynamics_of
from .plant import MujocoPlant, ServoConfig

__all__ = [
    "EXTRA",
    "ArmDynamics",
    "LinkInertia",
    "MujocoPlant",
    "PhysicsModel",
    "ServoConfig",
    "build_model",
    "dynamics_of",
    "mujoco_available",
    "require_mujoco",
]
