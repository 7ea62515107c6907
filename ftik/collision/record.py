"""A collision model as the compiled tick reads it: one flat float64 record (:mod:`ftik.layout`),
nested in the controller's array (``Ctrl.SCENE``), so the tick's collision stage gets the whole
scene with no argument of its own.

The fields are the arrays of :func:`ftik.collision.damper.collision_rows` (indices stored as
floats holding integers, which the damper reads as such), the damper's parameters, and its
per-tick outputs. Dimensions: ``k`` capsules, ``rows`` obstacles, ``p`` pairs, ``n`` joints.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..layout import Array, Layout, get, mat, vec
from .damper import OBSTACLE_WIDTH, CollisionModel, collision_rows


class Scene(Layout):
    """The record (module doc)."""

    CAP_JOINT = ("k",), "", "the Pinocchio joint that carries each capsule (an integer)"
    CAP_LOCAL = ("k", 6), "m", "each capsule's end points a, b in that joint's frame"
    CAP_RADIUS = ("k",), "m", "each capsule's radius"
    CAP_REACH = ("k",), "m", "half each capsule's segment plus its radius (its bounding ball)"
    CAP_CHAIN = ("k", "n"), "", "1 at the joints on each capsule's joint's chain"
    OBSTACLES = ("rows", OBSTACLE_WIDTH), "m", "one row per obstacle (ftik.collision.damper.obstacle_row)"
    PAIRS = ("p", 3), "", "kind, first, second of each watched pair (integers)"
    SAFETY = (), "m", "safety distance d_s"
    INFLUENCE = (), "m", "influence distance d_i"
    SPEED = (), "m/s", "damper speed xi"
    WORK = ("k", 9), "m", "scratch: each capsule's world end points and midpoint"
    WITNESS = ("p", 9), "m", "each pair's closest points and normal (world), the last exact ones"
    DIST = ("p",), "m", "each pair's signed distance this tick (a lower bound >= d_i for a far pair)"


def scene_record(model: CollisionModel, safety: float, influence: float, speed: float) -> Array:
    """``model`` and the damper's parameters (checked by the caller) as a :class:`Scene` record."""
    k, rows, p = model.cap_joint.shape[0], model.obstacles.shape[0], model.n_pairs
    rec = Scene.new(k=k, rows=rows, p=p, n=model.nv)
    for field, value in (
        (Scene.CAP_JOINT, model.cap_joint), (Scene.CAP_LOCAL, model.cap_local), (Scene.CAP_RADIUS, model.cap_radius),
        (Scene.CAP_REACH, model.cap_reach), (Scene.CAP_CHAIN, model.cap_chain), (Scene.OBSTACLES, model.obstacles),
        (Scene.PAIRS, model.pairs),
    ):  # fmt: skip
        field.view(rec)[...] = np.asarray(value, dtype=np.float64).reshape(field.view(rec).shape)
    Scene.SAFETY.set(rec, safety)
    Scene.INFLUENCE.set(rec, influence)
    Scene.SPEED.set(rec, speed)
    return rec


@nb.njit(cache=True, error_model="numpy", nogil=True)
def scene_rows(jac6t: Array, placements: Array, scene: Array, g: Array, h: Array) -> int:  # pragma: no cover
    """The damper's rows of the scene record into ``g`` (p, n), ``h`` (p,), its distances into the
    record's ``DIST``; the number of active rows (:func:`ftik.collision.damper.collision_rows`)."""
    return collision_rows(
        jac6t, placements, vec(scene, Scene.CAP_JOINT), mat(scene, Scene.CAP_LOCAL), vec(scene, Scene.CAP_RADIUS),
        vec(scene, Scene.CAP_REACH), mat(scene, Scene.CAP_CHAIN), mat(scene, Scene.OBSTACLES),
        mat(scene, Scene.PAIRS), get(scene, Scene.SAFETY), get(scene, Scene.INFLUENCE), get(scene, Scene.SPEED), g, h,
        vec(scene, Scene.DIST), mat(scene, Scene.WITNESS), mat(scene, Scene.WORK),
    )  # fmt: skip
