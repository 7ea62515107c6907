"""A pure-numpy reference for the collision tests, by other means than ftik.collision.distance.

* Distances of separated shapes by exhaustive candidates: the closest points of two segments are
  the interior stationary point of their squared distance or a point of one of the four edges of
  the parameter square; a segment and a box by a dense scan of the segment refined by golden
  section (the squared distance to a box is convex along a segment).
* Signed distances of a capsule and a box, apart or overlapping, from the support functions:
  ``d = max_u (min_{x in A} u.x - max_{y in B} u.y)`` over unit directions ``u``, searched by a
  dense Fibonacci sphere then refined by Nelder-Mead on the two angles.
* Samples of the shapes' surfaces, for brute-force distances.
* A robot's capsules in the world frame from Pinocchio's frame placements (not ftik's damper).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize


def world_capsules(robot: Any, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Each of ``robot.capsules`` (an :class:`ftik.Robot`'s) at ``q`` as ``(a, b, radius)`` in the
    world frame [m], from Pinocchio's frame placements on a fresh ``data``."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    out = []
    for cap in robot.capsules:
        m = data.oMf[robot.model.getFrameId(cap.frame)]
        out.append((m.rotation @ cap.a + m.translation, m.rotation @ cap.b + m.translation, float(cap.radius)))
    return out

# ----------------------------------------------------------------------------- exact, separated


def point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    dd = d @ d
    t = 0.0 if dd == 0.0 else float(np.clip((p - a) @ d / dd, 0.0, 1.0))
    return float(np.linalg.norm(p - a - t * d))


def segment_segment(a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray) -> float:
    """Distance between two segments: min over the candidates (module doc)."""
    cands = [point_segment(a1, a2, b2), point_segment(b1, a2, b2), point_segment(a2, a1, b1), point_segment(b2, a1, b1)]
    d1, d2, r = b1 - a1, b2 - a2, a1 - a2
    m = np.array([[d1 @ d1, -(d1 @ d2)], [-(d1 @ d2), d2 @ d2]])
    if abs(np.linalg.det(m)) > 1e-14 * max(1.0, np.abs(m).max()) ** 2:
        s, t = np.linalg.solve(m, np.array([-(d1 @ r), d2 @ r]))
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0:
            cands.append(float(np.linalg.norm(a1 + s * d1 - a2 - t * d2)))
    return min(cands)


def box_signed(p: np.ndarray, center: np.ndarray, rot: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance of points ``p`` (N, 3) to a box (negative inside)."""
    q = np.abs((np.atleast_2d(p) - center) @ rot) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def segment_box(a: np.ndarray, b: np.ndarray, center: np.ndarray, rot: np.ndarray, half: np.ndarray) -> float:
    """Distance of a segment to a box (0 if they meet): dense scan then golden section."""
    ts = np.linspace(0.0, 1.0, 2001)
    pts = a + np.outer(ts, b - a)
    f = np.maximum(box_signed(pts, center, rot, half), 0.0)
    k = int(np.argmin(f))
    lo, hi = ts[max(k - 1, 0)], ts[min(k + 1, len(ts) - 1)]
    g = (np.sqrt(5.0) - 1.0) / 2.0

    def val(t: float) -> float:
        return float(np.maximum(box_signed(a + t * (b - a), center, rot, half), 0.0)[0])

    for _ in range(80):
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if val(x1) < val(x2):
            hi = x2
        else:
            lo = x1
    return min(val(0.5 * (lo + hi)), float(f[k]))


# ----------------------------------------------------------------------------- support functions


def _unit(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


def fibonacci(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    theta = np.arccos(1.0 - 2.0 * k / n)
    phi = np.pi * (1.0 + 5.0**0.5) * k
    return _unit(theta, phi)


def capsule_min(u: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """min over the capsule of u.x, for directions u (N, 3)."""
    return np.minimum(u @ a, u @ b) - r


def shape_max(u: np.ndarray, shape: tuple) -> np.ndarray:
    """max over the shape of u.y: ("sphere", c, R), ("capsule", a, b, r), ("box", c, R, h)."""
    kind = shape[0]
    if kind == "sphere":
        return u @ shape[1] + shape[2]
    if kind == "capsule":
        return np.maximum(u @ shape[1], u @ shape[2]) + shape[3]
    if kind == "box":
        return u @ shape[1] + np.abs(u @ shape[2]) @ shape[3]
    raise ValueError(kind)


def signed_distance(a: np.ndarray, b: np.ndarray, r: float, shape: tuple) -> float:
    """Signed distance of the capsule (a, b, r) and ``shape``, overlapping or not: of two
    capsules (a sphere is one), the distance of their segments minus the radii (exact in both
    regimes); of a half-space ("halfspace", m, o), the closed form; of a box, the support
    functions' search (:func:`support_distance`)."""
    kind = shape[0]
    if kind == "halfspace":
        m, o = shape[1], shape[2]
        return float(min(m @ a, m @ b) - o - r)
    if kind == "sphere":
        return point_segment(shape[1], a, b) - r - shape[2]
    if kind == "capsule":
        return segment_segment(a, b, shape[1], shape[2]) - r - shape[3]
    return support_distance(a, b, r, shape)[0]


def support_distance(a: np.ndarray, b: np.ndarray, r: float, shape: tuple) -> tuple[float, np.ndarray]:
    """Signed distance and normal of the capsule (a, b, r) and a convex ``shape`` by the
    support functions (module doc): 3000 directions, the best three refined."""

    def gap(u: np.ndarray) -> np.ndarray:
        return capsule_min(u, a, b, r) - shape_max(u, shape)

    dirs = fibonacci(3000)
    g = gap(dirs)
    best = float(g.max())
    best_u = dirs[int(np.argmax(g))]
    for k in np.argsort(g)[-3:]:
        u0 = dirs[k]
        th0, ph0 = np.arccos(np.clip(u0[2], -1, 1)), np.arctan2(u0[1], u0[0])
        res = minimize(lambda z: -gap(_unit(np.array([z[0]]), np.array([z[1]])))[0], [th0, ph0],
                       method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 400})
        if -res.fun > best:
            best = float(-res.fun)
            best_u = _unit(np.array([res.x[0]]), np.array([res.x[1]]))[0]
    return best, best_u


# ----------------------------------------------------------------------------- samples


def sample_capsule(a: np.ndarray, b: np.ndarray, r: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """Points on the capsule's surface (the segment plus a random unit offset times r)."""
    t = rng.uniform(0.0, 1.0, n)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return a + np.outer(t, b - a) + r * u


def sample_box(center: np.ndarray, rot: np.ndarray, half: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Points on the box's surface."""
    x = rng.uniform(-1.0, 1.0, (n, 3)) * half
    axis = rng.integers(0, 3, n)
    x[np.arange(n), axis] = np.where(rng.uniform(size=n) < 0.5, -1.0, 1.0) * half[axis]
    return center + x @ rot.T
