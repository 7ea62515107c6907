r"""The velocity damper's rows of :math:`G u \le h`, compiled (numba): one row per watched pair.

A pair is a capsule of the robot against an obstacle fixed in the world, or two capsules of the
robot (self-collision). With :math:`d` the pair's signed distance, :math:`n` its unit normal
(from the second shape towards the first) and :math:`p_1, p_2` its closest points
(:mod:`ftik.collision.distance`), the distance changes, to first order, at

.. math::

    \dot d = n^T \big(J_{p_1}(q) - J_{p_2}(q)\big)\, u ,

where :math:`J_p` (3, n) [m/rad] is the Jacobian of the point :math:`p` [m] (world frame) held
fixed to the body of the joint :math:`k` that carries its shape: column :math:`j` is
:math:`J_{lin,j} - p \times J_{ang,j}` for the joints :math:`j` on :math:`k`'s chain (its
ancestors, Pinocchio's ``model.supports[k]``) and 0 elsewhere, :math:`J` being Pinocchio's
``data.J`` (6, n) after ``pin.computeJointJacobians`` (world frame, linear rows then angular);
an obstacle is static (:math:`J = 0`). The velocity damper of Faverjon & Tournassoud (1987)
keeps a pair from closing faster than

.. math::

    \dot d \ \ge\ -\xi\, \frac{d - d_s}{d_i - d_s} \qquad \text{while } d < d_i,

with :math:`d_s` the safety distance [m] (the distance is never driven below it: at
:math:`d = d_s` the pair may not approach, below it must move apart, at up to :math:`\xi` per
:math:`d_s - d_i`), :math:`d_i > d_s` the influence distance [m] (a pair further than this is
not constrained) and :math:`\xi > 0` the damper speed [m/s] (the approach speed allowed at
:math:`d_i`). As rows of :math:`G u \le h`:

.. math::

    G_p = -n^T \big(J_{p_1} - J_{p_2}\big), \qquad h_p = \xi\, \frac{d - d_s}{d_i - d_s} .

Every pair keeps its row slot :math:`p` (its index in the model's pair list), so a warm start
carries over from tick to tick: an inactive pair (:math:`d \ge d_i`) gets :math:`G_p = 0`,
:math:`h_p = 1`, which every :math:`u` satisfies. The normal stays the separating direction
when the shapes overlap (:math:`d < 0`), so a penetrating pair is pushed apart, not held in.

The arrays (packed once by :class:`CollisionModel`; ``C`` capsules, ``O`` obstacles, ``P``
pairs, ``n`` joints, ``njoints`` Pinocchio joints including the universe; the index arrays may
also be float64 holding integers, as the compiled tick keeps them in its controller array,
:mod:`ftik.collision.record`):

* ``placements`` (njoints, 12): every joint's placement ``data.oMi`` (its rotation's 9 entries
  column by column, then its translation [m]); :meth:`ftik.Robot.joint_placements` is a view of
  Pinocchio's own storage, refreshed by ``computeJointJacobians``;
* ``cap_joint`` (C,) int64: the Pinocchio joint that carries each capsule (0: the base);
* ``cap_local`` (C, 6): its end points ``a``, ``b`` in that joint's frame [m];
* ``cap_radius`` (C,) [m];
* ``cap_reach`` (C,) [m]: half its segment's length plus its radius (the radius of the ball
  around the segment's midpoint that holds the capsule);
* ``cap_chain`` (C, n) bool: the joints on that joint's chain;
* ``obstacles`` (O, :data:`OBSTACLE_WIDTH`): one row per obstacle, its type code (column 0,
  :data:`SPHERE`, :data:`CAPSULE`, :data:`BOX`, :data:`HALFSPACE`), its parameters (sphere:
  centre, radius; capsule: a, b, radius; box: centre, rotation row by row, half extents;
  half-space: unit normal, offset), then a ball that holds it (columns 16-19: centre, radius),
  world frame [m];
* ``pairs`` (P, 3) int64: kind (:data:`SELF`: capsule ``i`` against capsule ``j``;
  :data:`OBSTACLE`: capsule ``i`` against obstacle ``j``), ``i``, ``j``;
* ``work`` (C, 9): scratch, each capsule's end points and midpoint in the world [m] for the
  current call.

Outputs: ``G`` (P, n) [m/rad], ``h`` (P,) [m/s], ``dist`` (P,) [m] and ``witness`` (P, 9):
:math:`p_1`, :math:`p_2`, :math:`n` (world).

**Far pairs are skipped cheaply.** Each capsule's world end points are computed once per call;
then a pair's distance is first bounded from below by balls (the capsule's around its midpoint,
the other capsule's or obstacle's; for a box, the exact distance from the box to that midpoint;
a half-space is always exact): a pair whose bound is already :math:`\ge d_i` is inactive
without its exact distance, and gets that bound in ``dist`` (a lower bound, :math:`\ge d_i`)
and its ``witness`` row untouched. ``dist`` is the exact signed distance of every pair closer
than :math:`d_i` (every active one, and every one whose bound does not clear it);
:func:`pair_distances` gives the exact distance of every pair (:func:`ftik.collision.clearance`
reports it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidInput
from .distance import capsule_box_core, capsule_capsule_core, capsule_halfspace_core
from .shapes import Box, Capsule, HalfSpace, Obstacle, Sphere

Array = NDArray[np.float64]

#: Obstacle type codes (column 0 of the obstacle array).
SPHERE, CAPSULE, BOX, HALFSPACE = 0, 1, 2, 3
#: Columns of the obstacle array: the type code, up to 15 parameters (a box's), then a bounding
#: sphere (centre, radius; columns 16-19).
OBSTACLE_WIDTH = 20
#: Pair kinds (column 0 of the pair array).
SELF, OBSTACLE = 0, 1

@nb.njit(cache=True, error_model="numpy", nogil=True)
def world_capsules(
    placements: Array, cap_joint: NDArray[np.int64], cap_local: Array, work: Array
) -> None:  # pragma: no cover - compiled
    """Every capsule's end points and their midpoint in the world frame [m] into ``work``
    (C, 9)."""
    for c in range(cap_joint.shape[0]):
        k = int(cap_joint[c])
        for e in range(2):
            x, y, z = cap_local[c, 3 * e], cap_local[c, 3 * e + 1], cap_local[c, 3 * e + 2]
            for r in range(3):  # rotation stored column by column
                work[c, 3 * e + r] = (placements[k, 9 + r] + placements[k, r] * x + placements[k, 3 + r] * y
                                      + placements[k, 6 + r] * z)
        for r in range(3):
            work[c, 6 + r] = 0.5 * (work[c, r] + work[c, 3 + r])


@nb.njit(cache=True, error_model="numpy", nogil=True)
def pair_bound(
    p: int, cap_reach: Array, obstacles: Array, pairs: NDArray[np.int64], work: Array
) -> float:  # pragma: no cover - compiled
    """A lower bound [m] of pair ``p``'s signed distance from bounding spheres (the capsule's
    around its midpoint; a box's own distance to that midpoint), or ``-inf`` for a half-space
    (its exact distance is as cheap)."""
    i, j = int(pairs[p, 1]), int(pairs[p, 2])
    mx, my, mz = work[i, 6], work[i, 7], work[i, 8]
    if int(pairs[p, 0]) == SELF:
        dx, dy, dz = mx - work[j, 6], my - work[j, 7], mz - work[j, 8]
        return math.sqrt(dx * dx + dy * dy + dz * dz) - cap_reach[i] - cap_reach[j]
    code = int(obstacles[j, 0])
    if code == HALFSPACE:
        return -np.inf
    if code == BOX:
        vx, vy, vz = mx - obstacles[j, 1], my - obstacles[j, 2], mz - obstacles[j, 3]
        out = 0.0
        for k in range(3):  # the midpoint in the box's frame, outside its slab k
            x = obstacles[j, 4 + k] * vx + obstacles[j, 7 + k] * vy + obstacles[j, 10 + k] * vz
            e = abs(x) - obstacles[j, 13 + k]
            if e > 0.0:
                out += e * e
        return math.sqrt(out) - cap_reach[i]
    dx, dy, dz = mx - obstacles[j, 16], my - obstacles[j, 17], mz - obstacles[j, 18]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - cap_reach[i] - obstacles[j, 19]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def pair_distance(
    p: int, cap_radius: Array, obstacles: Array, pairs: NDArray[np.int64], work: Array, witness: Array
) -> float:  # pragma: no cover - compiled
    """Signed distance [m] of pair ``p`` (closest points and normal into ``witness[p]``), from
    the capsules' world end points in ``work``."""
    i, j = int(pairs[p, 1]), int(pairs[p, 2])
    ax, ay, az, bx, by, bz = work[i, 0], work[i, 1], work[i, 2], work[i, 3], work[i, 4], work[i, 5]
    r = cap_radius[i]
    if int(pairs[p, 0]) == SELF:
        res = capsule_capsule_core(ax, ay, az, bx, by, bz, r, work[j, 0], work[j, 1], work[j, 2],
                                   work[j, 3], work[j, 4], work[j, 5], cap_radius[j])
    else:
        ob = obstacles
        code = int(ob[j, 0])
        if code == SPHERE:
            res = capsule_capsule_core(ax, ay, az, bx, by, bz, r, ob[j, 1], ob[j, 2], ob[j, 3],
                                       ob[j, 1], ob[j, 2], ob[j, 3], ob[j, 4])
        elif code == CAPSULE:
            res = capsule_capsule_core(ax, ay, az, bx, by, bz, r, ob[j, 1], ob[j, 2], ob[j, 3],
                                       ob[j, 4], ob[j, 5], ob[j, 6], ob[j, 7])
        elif code == BOX:
            res = capsule_box_core(ax, ay, az, bx, by, bz, r, ob[j, 1], ob[j, 2], ob[j, 3],
                                   ob[j, 4], ob[j, 5], ob[j, 6], ob[j, 7], ob[j, 8], ob[j, 9],
                                   ob[j, 10], ob[j, 11], ob[j, 12], ob[j, 13], ob[j, 14], ob[j, 15])
        else:
            res = capsule_halfspace_core(ax, ay, az, bx, by, bz, r, ob[j, 1], ob[j, 2], ob[j, 3], ob[j, 4])
    for k in range(9):
        witness[p, k] = res[k + 1]
    return res[0]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def pair_distances(
    placements: Array,
    cap_joint: NDArray[np.int64],
    cap_local: Array,
    cap_radius: Array,
    obstacles: Array,
    pairs: NDArray[np.int64],
    dist: Array,
    witness: Array,
    work: Array,
) -> None:  # pragma: no cover - compiled
    """The exact signed distance [m] of every pair into ``dist`` (P,), closest points and
    normals into ``witness`` (P, 9) (module doc)."""
    world_capsules(placements, cap_joint, cap_local, work)
    for p in range(pairs.shape[0]):
        dist[p] = pair_distance(p, cap_radius, obstacles, pairs, work, witness)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def collision_rows(
    jac6t: Array,
    placements: Array,
    cap_joint: NDArray[Any],
    cap_local: Array,
    cap_radius: Array,
    cap_reach: Array,
    cap_chain: NDArray[Any],
    obstacles: Array,
    pairs: NDArray[Any],
    d_s: float,
    d_i: float,
    xi: float,
    G: Array,
    h: Array,
    dist: Array,
    witness: Array,
    work: Array,
) -> int:  # pragma: no cover - compiled
    """The damper's rows ``G`` (P, n), ``h`` (P,) of every pair, its signed distance ``dist``
    (P,) and ``witness`` (P, 9) (module doc); the number of active rows.

    ``jac6t`` is Pinocchio's ``data.J`` transposed, (n, 6) (why: :mod:`ftik.solvers.tick.stages`),
    and ``placements`` its ``data.oMi`` as (njoints, 12), both after ``pin.computeJointJacobians``;
    ``d_s < d_i`` [m] and ``xi > 0`` [m/s] are not checked here (:func:`check_damper`).
    """
    n = jac6t.shape[0]
    world_capsules(placements, cap_joint, cap_local, work)
    scale = xi / (d_i - d_s)
    active = 0
    for p in range(pairs.shape[0]):
        bound = pair_bound(p, cap_reach, obstacles, pairs, work)
        if bound >= d_i:  # far: inactive without the exact distance, its witness left as it was
            d = bound
        else:
            d = pair_distance(p, cap_radius, obstacles, pairs, work, witness)
        dist[p] = d
        if d >= d_i:
            for col in range(n):
                G[p, col] = 0.0
            h[p] = 1.0
            continue
        active += 1
        h[p] = scale * (d - d_s)
        p1x, p1y, p1z = witness[p, 0], witness[p, 1], witness[p, 2]
        p2x, p2y, p2z = witness[p, 3], witness[p, 4], witness[p, 5]
        nx, ny, nz = witness[p, 6], witness[p, 7], witness[p, 8]
        # n . (p x w) = w . (n x p): the angular part of n^T J_p, one cross product per point
        m1x, m1y, m1z = ny * p1z - nz * p1y, nz * p1x - nx * p1z, nx * p1y - ny * p1x
        m2x, m2y, m2z = ny * p2z - nz * p2y, nz * p2x - nx * p2z, nx * p2y - ny * p2x
        i = int(pairs[p, 1])
        j = int(pairs[p, 2])
        self_pair = int(pairs[p, 0]) == SELF
        for col in range(n):
            lin = nx * jac6t[col, 0] + ny * jac6t[col, 1] + nz * jac6t[col, 2]
            wx, wy, wz = jac6t[col, 3], jac6t[col, 4], jac6t[col, 5]
            g = 0.0
            if cap_chain[i, col] != 0:
                g += lin - (m1x * wx + m1y * wy + m1z * wz)
            if self_pair and cap_chain[j, col] != 0:
                g -= lin - (m2x * wx + m2y * wy + m2z * wz)
            G[p, col] = -g
    return active


def check_damper(safety_distance: float, influence_distance: float, damper_speed: float) -> tuple[float, float, float]:
    """The damper's parameters ``(d_s [m], d_i [m], xi [m/s])`` as floats.

    Raises:
        InvalidInput: a non-finite value, ``d_s < 0``, ``d_i <= d_s`` or ``xi <= 0`` (named).
    """
    out = []
    for name, value in (
        ("safety_distance", safety_distance),
        ("influence_distance", influence_distance),
        ("damper_speed", damper_speed),
    ):
        if isinstance(value, (bool, np.bool_)):
            raise InvalidInput(f"{name} must be a number, got {value!r}")
        try:
            x = float(value)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"{name} must be a number, got {value!r}") from exc
        if not np.isfinite(x):
            raise InvalidInput(f"{name} must be finite, got {value!r}")
        out.append(x)
    d_s, d_i, xi = out
    if d_s < 0.0:
        raise InvalidInput(f"safety_distance must be >= 0 [m], got {d_s!r}")
    if d_i <= d_s:
        raise InvalidInput(f"influence_distance ({d_i!r} m) must be > safety_distance ({d_s!r} m)")
    if xi <= 0.0:
        raise InvalidInput(f"damper_speed must be > 0 [m/s], got {xi!r}")
    return d_s, d_i, xi


def obstacle_row(obstacle: Obstacle) -> Array:
    """One row of the obstacle array (module doc) for a world-frame shape."""
    row = np.zeros(OBSTACLE_WIDTH)
    if isinstance(obstacle, Sphere):
        row[0] = SPHERE
        row[1:4], row[4] = obstacle.center, obstacle.radius
        row[16:19], row[19] = obstacle.center, obstacle.radius
    elif isinstance(obstacle, Capsule):
        row[0] = CAPSULE
        row[1:4], row[4:7], row[7] = obstacle.a, obstacle.b, obstacle.radius
        row[16:19], row[19] = 0.5 * (obstacle.a + obstacle.b), 0.5 * obstacle.length + obstacle.radius
    elif isinstance(obstacle, Box):
        assert obstacle.rotation is not None  # set by Box.__post_init__
        row[0] = BOX
        row[1:4], row[4:13], row[13:16] = obstacle.center, obstacle.rotation.reshape(9), obstacle.half_extents
        row[16:19], row[19] = obstacle.center, float(np.linalg.norm(obstacle.half_extents))
    elif isinstance(obstacle, HalfSpace):
        row[0] = HALFSPACE
        row[1:4], row[4] = obstacle.normal, obstacle.offset
        row[19] = np.inf
    else:  # pragma: no cover - check_obstacles rejects it first
        raise InvalidInput(f"not an obstacle: {obstacle!r}")
    return row


@dataclass(frozen=True)
class CollisionModel:
    """The packed arrays of :func:`collision_rows` for one robot and one scene (module doc),
    built by :func:`ftik.collision.build_collision_model`.

    Attributes:
        names: Each pair's name, ``"first|second"`` (P,), in row order.
        capsules: The robot's capsules the arrays were packed from.
        obstacles_shapes: The scene's obstacles.
        nv: Number of joints ``n``.
    """

    cap_joint: NDArray[np.int64]
    cap_local: Array
    cap_radius: Array
    cap_reach: Array
    cap_chain: NDArray[np.bool_]
    obstacles: Array
    pairs: NDArray[np.int64]
    names: tuple[str, ...]
    capsules: tuple[Capsule, ...]
    obstacles_shapes: tuple[Obstacle, ...]
    nv: int

    @property
    def n_pairs(self) -> int:
        """Number of pairs ``P`` (rows)."""
        return int(self.pairs.shape[0])

    @property
    def arrays(self) -> tuple[Array, Array, Array, Array, Array, Array, Array]:
        """``(cap_joint, cap_local, cap_radius, cap_reach, cap_chain, obstacles, pairs)``, in the
        order of :func:`collision_rows`' model arguments, as the compiled tick's scene record
        holds them: fresh writable float64 arrays (indices and flags as floats holding integers),
        so a call with them runs the tick's own compiled specialisation."""
        parts = (self.cap_joint, self.cap_local, self.cap_radius, self.cap_reach, self.cap_chain, self.obstacles,
                 self.pairs)
        return tuple(np.array(a, dtype=np.float64) for a in parts)  # type: ignore[return-value]

    def work(self) -> Array:
        """A fresh scratch array (C, 9) for :func:`collision_rows`."""
        return np.zeros((self.cap_joint.shape[0], 9))

    def distances(self, placements: Array) -> tuple[Array, Array]:
        """Exact signed distance (P,) [m] and witness (P, 9) of every pair at the joint
        placements (njoints, 12) (:meth:`ftik.Robot.joint_placements`)."""
        dist = np.empty(self.n_pairs)
        witness = np.empty((self.n_pairs, 9))
        pair_distances(placements, self.cap_joint, self.cap_local, self.cap_radius, self.obstacles, self.pairs,
                       dist, witness, self.work())
        return dist, witness

    def rows(
        self,
        jac6: Array,
        placements: Array,
        safety_distance: float = 0.01,
        influence_distance: float = 0.04,
        damper_speed: float = 0.05,
    ) -> tuple[Array, Array, Array, Array]:
        """``G`` (P, n), ``h`` (P,), ``dist`` (P,), ``witness`` (P, 9) of :func:`collision_rows`
        for Pinocchio's joint Jacobians ``jac6`` (``data.J``, (6, n)) and the joint placements
        (njoints, 12), with the parameters checked (:func:`check_damper`); for tests and
        Python-level use. It runs the compiled tick's own collision stage on this model's
        record (:func:`ftik.collision.record.scene_rows`, the same arguments' types: one
        compiled specialisation serves both)."""
        from .record import Scene, scene_record, scene_rows

        d_s, d_i, xi = check_damper(safety_distance, influence_distance, damper_speed)
        rec = scene_record(self, d_s, d_i, xi)
        jac6t = np.ascontiguousarray(np.asarray(jac6, dtype=np.float64).reshape(6, -1).T)
        seen = np.array(placements, dtype=np.float64, order="C")
        seen.flags.writeable = False  # as the tick's view of Pinocchio's placements
        G = np.empty((self.n_pairs, self.nv))
        h = np.empty(self.n_pairs)
        scene_rows(jac6t, seen, rec, G, h)
        return G, h, Scene.DIST.view(rec).copy(), Scene.WITNESS.view(rec).copy()


def pack(
    capsules: Sequence[Capsule],
    cap_joint: Sequence[int],
    cap_local: Array,
    cap_chain: NDArray[np.bool_],
    obstacles: Sequence[Obstacle],
    pairs: Sequence[tuple[int, int, int]],
    names: Sequence[str],
    nv: int,
) -> CollisionModel:
    """A :class:`CollisionModel` from already checked parts (arrays made contiguous, read-only)."""
    obs = np.array([obstacle_row(o) for o in obstacles]).reshape(len(obstacles), OBSTACLE_WIDTH)
    local = np.ascontiguousarray(cap_local, dtype=np.float64).reshape(len(capsules), 6)
    radius = np.array([c.radius for c in capsules], dtype=np.float64).reshape(len(capsules))
    arrays = [
        np.ascontiguousarray(cap_joint, dtype=np.int64).reshape(len(capsules)),
        local,
        radius,
        0.5 * np.linalg.norm(local[:, 3:] - local[:, :3], axis=1) + radius,
        np.ascontiguousarray(cap_chain, dtype=np.bool_).reshape(len(capsules), nv),
        np.ascontiguousarray(obs),
        np.ascontiguousarray(pairs, dtype=np.int64).reshape(len(pairs), 3),
    ]
    for arr in arrays:
        arr.setflags(write=False)
    return CollisionModel(*arrays, tuple(names), tuple(capsules), tuple(obstacles), nv)  # type: ignore[arg-type, call-arg]
