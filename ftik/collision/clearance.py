"""The pairs a scene watches, packed for the compiled row builder, and the clearance of a run.

A scene is a robot (its :attr:`~ftik.Robot.capsules` and
:attr:`~ftik.Robot.self_collision_pairs`) and obstacles fixed in the world. Its pairs, in row
order: every moving capsule against every obstacle (obstacle by obstacle, capsules in order;
a capsule no joint moves, the base, is left out: no command changes its distance, and a base
standing on a table would otherwise be a row nothing can satisfy), then the self-collision
pairs. A pair is named ``"first|second"`` by the capsules' and obstacles' labels
(:attr:`ftik.Capsule.label`, :func:`ftik.collision.shapes.obstacle_label`); a caller that
excludes some (a tool resting on its fixture) passes the names it keeps.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._validate import as_matrix
from ..exceptions import InvalidInput
from .damper import OBSTACLE, SELF, CollisionModel, pack, pair_distances
from .models import capsule_joint, chain_mask
from .placements import placements_copy, placements_view
from .shapes import Obstacle, check_scene, obstacle_label

if TYPE_CHECKING:
    from ..robot import Robot

Array = NDArray[np.float64]


def _labels(names: Sequence[str]) -> list[str]:
    """``names`` made unique: a repeated one gets ``#k`` (its k-th occurrence, from 1)."""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        k = seen.get(name, 0)
        seen[name] = k + 1
        out.append(name if k == 0 else f"{name}#{k}")
    return out


def _all_pairs(
    robot: Robot, obstacles: tuple[Obstacle, ...], self_collision: bool
) -> tuple[list[tuple[int, int, int]], list[str]]:
    caps = robot.capsules
    cap_names = _labels([c.label for c in caps])
    obs_names = _labels([obstacle_label(o, k) for k, o in enumerate(obstacles)])
    moving = [chain_mask(robot, capsule_joint(robot, c)[0]).any() for c in caps]
    pairs, names = [], []
    for j in range(len(obstacles)):
        for i in range(len(caps)):
            if moving[i]:
                pairs.append((OBSTACLE, i, j))
                names.append(f"{cap_names[i]}|{obs_names[j]}")
    if self_collision:
        for i, j in robot.self_collision_pairs:
            pairs.append((SELF, i, j))
            names.append(f"{cap_names[i]}|{cap_names[j]}")
    return pairs, names


def pair_names(robot: Robot, obstacles: Sequence[Obstacle] = (), *, self_collision: bool = True) -> tuple[str, ...]:
    """The names of every pair of the scene, in row order (module doc).

    Raises:
        InvalidInput: bad obstacles or ``self_collision`` (:func:`build_collision_model`); a robot
            without capsules.
    """
    return build_collision_model(robot, obstacles, self_collision=self_collision).names


def build_collision_model(
    robot: Robot,
    obstacles: Sequence[Obstacle] = (),
    *,
    self_collision: bool = True,
    pairs: Sequence[str] | None = None,
) -> CollisionModel:
    """The packed arrays of :func:`ftik.collision.damper.collision_rows` for a scene.

    Args:
        robot: Its capsules and self-collision pairs.
        obstacles: World-frame shapes (:class:`ftik.Sphere`, :class:`ftik.Box`,
            :class:`ftik.HalfSpace`, :class:`ftik.Capsule` with ``frame=None``).
        self_collision: Whether the robot's self-collision pairs are watched.
        pairs: The names of the pairs to keep (a subset of :func:`pair_names`, kept in row
            order); default every pair.

    Raises:
        InvalidInput: bad obstacles, a ``self_collision`` that is not a bool or asks for the pairs
            of a robot that has none (an empty :attr:`~ftik.Robot.self_collision_pairs`), an
            unknown pair name, a robot without capsules.
    """
    obs, self_collision = check_scene(obstacles, self_collision)
    if self_collision and not robot.self_collision_pairs:
        raise InvalidInput(f"self_collision=True, but robot {robot.name!r} has no self-collision pairs "
                           "(robot.self_collision_pairs is empty): set some with robot.with_capsules(capsules, "
                           "pairs), or self_collision=False")  # fmt: skip
    all_pairs, names = _all_pairs(robot, obs, self_collision)
    if pairs is not None:
        if isinstance(pairs, str):
            pairs = (pairs,)
        wanted = list(pairs)
        unknown = [p for p in wanted if p not in names]
        if unknown:
            raise InvalidInput(f"unknown pairs {unknown}; the scene's pairs: {names}")
        keep = [k for k, name in enumerate(names) if name in set(wanted)]
        all_pairs, names = [all_pairs[k] for k in keep], [names[k] for k in keep]
    caps = robot.capsules
    joints = [capsule_joint(robot, c) for c in caps]
    local = np.array([loc for _, loc in joints]).reshape(len(caps), 6)
    chain = np.array([chain_mask(robot, j) for j, _ in joints]).reshape(len(caps), robot.model.nv)
    return pack(caps, [j for j, _ in joints], local, chain, obs, all_pairs, names, int(robot.model.nv))


def clearance(
    robot: Robot,
    q: ArrayLike,
    obstacles: Sequence[Obstacle] = (),
    *,
    self_collision: bool = True,
    pairs: Sequence[str] | None = None,
) -> tuple[Array, list[str]]:
    """The smallest signed distance over the scene's pairs at each configuration, and which pair.

    Args:
        robot: The arm (its capsules).
        q: Joint angles [rad], (T, nq) (or (nq,) for one configuration).
        obstacles, self_collision, pairs: The pairs, as :func:`build_collision_model`.

    Returns:
        ``(clearance, closest)``: (T,) [m] (negative where a pair overlaps; ``inf`` for a scene
        without pairs) and the closest pair's name per row (``""`` without pairs).

    Raises:
        InvalidInput: ``q`` not finite or of the wrong width, bad obstacles or pair names.
    """
    qs = np.asarray(q, dtype=float) if not isinstance(q, np.ndarray) else q
    if getattr(qs, "ndim", 0) == 1:
        qs = qs.reshape(1, -1)
    qs = as_matrix(qs, (None, robot.nq), "q")
    model = build_collision_model(robot, obstacles, self_collision=self_collision, pairs=pairs)
    out = np.full(len(qs), np.inf)
    closest = [""] * len(qs)
    if model.n_pairs == 0:
        return out, closest
    data = robot.model.createData()  # robot.data stays untouched
    dist = np.empty(model.n_pairs)
    witness = np.empty((model.n_pairs, 9))
    work = model.work()
    view = placements_view(robot.model, data)
    for t, qt in enumerate(qs):
        pin.forwardKinematics(robot.model, data, qt)
        pl = view if view is not None else placements_copy(data)
        pair_distances(pl, model.cap_joint, model.cap_local, model.cap_radius, model.obstacles, model.pairs,
                       dist, witness, work)
        k = int(np.argmin(dist))
        out[t] = dist[k]
        closest[t] = model.names[k]
    return out, closest
