r"""Collision avoidance: one velocity-damper row per watched pair (Faverjon & Tournassoud 1987),

.. math:: \dot d \ge -\xi\, \frac{d - d_s}{d_i - d_s} \quad \text{while } d < d_i ,

for every capsule of the robot against every obstacle, and for its self-collision pairs, built
in the compiled tick from the same Pinocchio call as the task (:mod:`ftik.collision.damper`
has the rows). :class:`ftik.QPController`'s ``obstacles=``, ``self_collision=``,
``safety_distance=``, ``influence_distance=``, ``damper_speed=`` are its shorthands.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from ..collision.shapes import Obstacle, check_scene
from .base import Part

if TYPE_CHECKING:
    from ..robot import Robot


class CollisionAvoidance(Part):
    """The rows (module doc).

    Args:
        obstacles: World-frame shapes (:class:`ftik.Sphere`, :class:`ftik.Box`,
            :class:`ftik.HalfSpace`, :class:`ftik.Capsule`).
        self_collision: Also keep the robot's :attr:`~ftik.Robot.self_collision_pairs` apart.
        safety_distance: ``d_s`` [m]. influence_distance: ``d_i`` [m], > ``d_s``.
        damper_speed: ``xi`` [m/s], > 0.
    """

    def __init__(
        self, obstacles: Sequence[Obstacle] = (), self_collision: bool = False, safety_distance: float = 0.01,
        influence_distance: float = 0.04, damper_speed: float = 0.05,
    ) -> None:  # fmt: skip
        obstacles, self_collision = check_scene(obstacles, self_collision)
        self.values = {"obstacles": obstacles, "self_collision": self_collision,
                       "safety_distance": safety_distance, "influence_distance": influence_distance,
                       "damper_speed": damper_speed}  # fmt: skip

    def options(self, robot: Robot) -> dict[str, Any]:
        return dict(self.values)
