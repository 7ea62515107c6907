"""Desired end-effector paths ``r_d(t)`` [m] and ``v_d(t)`` [m/s] in the base frame.

Every path is built from its start point (the robot's initial EE position, so there is no
initial error) and lasts ``duration`` seconds; after that it holds its final point.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, runtime_checkable

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_matrix, as_vector, positive
from .exceptions import InvalidInput

Array = NDArray[np.float64]

#: Plane name -> (first in-plane axis, second in-plane axis); the circle turns from the first
#: towards the second (counter-clockwise seen from the plane normal, first × second).
PLANES = {
    "xy": (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])),
    "yz": (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])),
    "zx": (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])),
}


@runtime_checkable
class Path(Protocol):
    """A desired EE path. ``start`` (3,) [m], ``duration`` [s]."""

    @property
    def start(self) -> Array:
        """Start point [m], shape (3,)."""
        ...

    @property
    def duration(self) -> float:
        """Duration [s]; the path holds its last point afterwards."""
        ...

    def position(self, t: float) -> Array:
        """Desired position ``r_d(t)`` [m], shape (3,)."""
        ...

    def velocity(self, t: float) -> Array:
        """Desired velocity ``v_d(t)`` [m/s], shape (3,)."""
        ...


def _plane(plane: str) -> tuple[Array, Array]:
    if plane not in PLANES:
        raise InvalidInput(f"unknown plane {plane!r}; planes: {sorted(PLANES)}")
    return PLANES[plane]


@dataclass(frozen=True)
class Circle:
    """``turns`` turns (default one) of a circle at constant speed over ``duration``, starting
    (and ending) at ``start``.

    The centre is ``start - radius * e1`` where ``(e1, e2)`` are the plane's axes, so the paper's
    circle (plane ``"xy"``) has centre ``r(0) - (radius, 0, 0)``. ``ccw=True`` turns from ``e1``
    towards ``e2``.

    Args:
        start: Start point [m], shape (3,).
        radius: Radius [m], > 0.
        duration: Time for one turn [s], > 0.
        plane: ``"xy"``, ``"yz"`` or ``"zx"``.
        ccw: Counter-clockwise about the plane normal.
        turns: Number of turns in ``duration``, >= 1 (a repeated task).
    """

    start: Array
    radius: float = 0.2
    duration: float = 30.0
    plane: str = "xy"
    ccw: bool = True
    turns: int = 1
    centre: Array = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", as_vector(self.start, 3, "start"))
        object.__setattr__(self, "radius", positive(self.radius, "radius"))
        object.__setattr__(self, "duration", positive(self.duration, "duration"))
        e1, _ = _plane(self.plane)
        object.__setattr__(self, "centre", self.start - self.radius * e1)
        if not isinstance(self.ccw, (bool, np.bool_)):
            raise InvalidInput(f"ccw must be True or False, got {self.ccw!r}")
        if isinstance(self.turns, bool) or not isinstance(self.turns, (int, np.integer)) or self.turns < 1:
            raise InvalidInput(f"turns must be an integer >= 1, got {self.turns!r}")
        # a subnormal duration (or a huge radius) overflows the angular rate or the speed: the
        # phase becomes inf and math.cos raises (issue 14)
        if not math.isfinite(2.0 * math.pi * float(self.turns) / self.duration * self.radius):
            raise InvalidInput(
                f"radius {self.radius!r} m over duration {self.duration!r} s overflows the path speed"
            )

    def _phase(self, t: float) -> tuple[float, float]:
        w = 2.0 * np.pi * self.turns / self.duration * (1.0 if self.ccw else -1.0)
        return w * min(max(t, 0.0), self.duration), (w if 0.0 <= t < self.duration else 0.0)

    def position(self, t: float) -> Array:
        e1, e2 = PLANES[self.plane]
        phi, _ = self._phase(t)
        c, s = math.cos(phi), math.sin(phi)
        return self.centre + (self.radius * c) * e1 + (self.radius * s) * e2

    def velocity(self, t: float) -> Array:
        e1, e2 = PLANES[self.plane]
        phi, w = self._phase(t)
        return (-self.radius * w * math.sin(phi)) * e1 + (self.radius * w * math.cos(phi)) * e2

    def positions(self, ts: Array) -> Array:
        """``r_d`` at many times [s] (N,) at once, shape (N, 3) [m] (vectorised :meth:`position`)."""
        e1, e2 = PLANES[self.plane]
        w = 2.0 * np.pi * self.turns / self.duration * (1.0 if self.ccw else -1.0)
        phi = w * np.clip(ts, 0.0, self.duration)
        return self.centre + np.outer(self.radius * np.cos(phi), e1) + np.outer(self.radius * np.sin(phi), e2)

    def velocities(self, ts: Array) -> Array:
        """``v_d`` at many times [s] (N,) at once, shape (N, 3) [m/s] (vectorised :meth:`velocity`,
        the same floating-point operations)."""
        e1, e2 = PLANES[self.plane]
        w = 2.0 * np.pi * self.turns / self.duration * (1.0 if self.ccw else -1.0)
        phi = w * np.clip(ts, 0.0, self.duration)
        wv = np.where((ts >= 0.0) & (ts < self.duration), w, 0.0)
        return np.outer(-self.radius * wv * np.sin(phi), e1) + np.outer(self.radius * wv * np.cos(phi), e2)


@dataclass(frozen=True)
class Polyline:
    """Straight segments through ``vertices`` at one constant speed over ``duration``.

    Args:
        vertices: Points [m], shape (k, 3), k >= 2; the first is the start.
        duration: Total time [s], > 0.
    """

    vertices: Array
    duration: float
    start: Array = field(init=False)
    _cum: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = as_matrix(self.vertices, (None, 3), "vertices")
        if pts.shape[0] < 2:
            raise InvalidInput(f"a polyline needs at least 2 vertices, got {pts.shape[0]}")
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if np.any(seg <= 0.0):
            raise InvalidInput("polyline has repeated consecutive vertices (zero-length segment)")
        duration = positive(self.duration, "duration")
        if not (np.all(np.isfinite(seg)) and np.isfinite(seg.sum() / duration)):
            # vertices ~1e154 m apart overflow the segment lengths (squares), and then the positions
            # become NaN; a tiny duration overflows the speed (issue 14)
            raise InvalidInput("polyline segment lengths or speed overflow: vertices or duration out of scale")
        object.__setattr__(self, "vertices", pts)
        object.__setattr__(self, "duration", positive(self.duration, "duration"))
        object.__setattr__(self, "start", pts[0].copy())
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seg)]))

    @property
    def speed(self) -> float:
        """Constant speed along the path [m/s]."""
        return float(self._cum[-1] / self.duration)

    def _locate(self, t: float) -> tuple[int, float]:
        s = self.speed * min(max(t, 0.0), self.duration)
        i = min(int(np.searchsorted(self._cum, s, side="right")) - 1, len(self._cum) - 2)
        return i, s - self._cum[i]

    def position(self, t: float) -> Array:
        i, ds = self._locate(t)
        d = self.vertices[i + 1] - self.vertices[i]
        return self.vertices[i] + d * (ds / np.linalg.norm(d))

    def velocity(self, t: float) -> Array:
        if not 0.0 <= t < self.duration:
            return np.zeros(3)
        i, _ = self._locate(t)
        d = self.vertices[i + 1] - self.vertices[i]
        return d / np.linalg.norm(d) * self.speed

    def positions(self, ts: Array) -> Array:
        """``r_d`` at many times [s] (N,) at once, shape (N, 3) [m] (vectorised :meth:`position`)."""
        s = self.speed * np.clip(ts, 0.0, self.duration)
        i = np.minimum(np.searchsorted(self._cum, s, side="right") - 1, len(self._cum) - 2)
        d = self.vertices[i + 1] - self.vertices[i]
        return self.vertices[i] + d * ((s - self._cum[i]) / np.linalg.norm(d, axis=1))[:, None]

    def velocities(self, ts: Array) -> Array:
        """``v_d`` at many times [s] (N,) at once, shape (N, 3) [m/s] (:meth:`velocity` per
        segment, the same floating-point operations)."""
        s = self.speed * np.clip(ts, 0.0, self.duration)
        i = np.minimum(np.searchsorted(self._cum, s, side="right") - 1, len(self._cum) - 2)
        d = np.diff(self.vertices, axis=0)
        per_segment = np.array([d[k] / np.linalg.norm(d[k]) * self.speed for k in range(d.shape[0])])
        return np.where(((ts >= 0.0) & (ts < self.duration))[:, None], per_segment[i], 0.0)


def square(
    start: ArrayLike,
    side: float = 0.2,
    duration: float = 30.0,
    directions: tuple[str, str, str, str] = ("-x", "-y", "+x", "+y"),
) -> Polyline:
    """A square with ``start`` as a corner, edges along ``directions`` (default -x, -y, +x, +y,
    which stays inside the iiwa's workspace from the paper's start; the paper does not give
    them), constant speed."""
    axes = {"x": 0, "y": 1, "z": 2}
    p = [as_vector(start, 3, "start")]
    side = positive(side, "side")
    if isinstance(directions, str) or len(directions) < 1:
        raise InvalidInput(f"directions must be a sequence of edges like ('-x', '-y', '+x', '+y'), got {directions!r}")
    for d in directions:
        if not isinstance(d, str) or len(d) != 2 or d[0] not in "+-" or d[1] not in axes:
            raise InvalidInput(f"square edge direction must look like '+x' or '-y', got {d!r}")
        step = np.zeros(3)
        step[axes[d[1]]] = side if d[0] == "+" else -side
        p.append(p[-1] + step)
    return Polyline(np.array(p), duration)


@dataclass(frozen=True)
class CallablePath:
    """A user path from a function ``t -> r_d(t)``; ``v_d`` by central differences unless given.

    Raises ``InvalidInput`` at construction if ``position(0)`` is not a finite (3,) vector.
    """

    func: Callable[[float], ArrayLike]
    duration: float
    dfunc: Callable[[float], ArrayLike] | None = None
    start: Array = field(init=False)

    def __post_init__(self) -> None:
        for name in ("func", "dfunc"):
            f = getattr(self, name)
            if not (callable(f) or (name == "dfunc" and f is None)):
                raise InvalidInput(f"{name} must be a function of time, got {f!r}")
        object.__setattr__(self, "duration", positive(self.duration, "duration"))
        object.__setattr__(self, "start", as_vector(self.func(0.0), 3, "path position at t=0"))

    def position(self, t: float) -> Array:
        return as_vector(self.func(min(max(t, 0.0), self.duration)), 3, f"path position at t={t}")

    def velocity(self, t: float) -> Array:
        if not 0.0 <= t < self.duration:
            return np.zeros(3)
        if self.dfunc is not None:
            return as_vector(self.dfunc(t), 3, f"path velocity at t={t}")
        h = 1e-6
        return (self.position(t + h) - self.position(max(t - h, 0.0))) / (t + h - max(t - h, 0.0))


def sample_velocities(path: Path, ts: Array) -> Array:
    """``path.velocity`` at the times ``ts`` [s] (N,), shape (N, 3) [m/s]: vectorised where the
    path offers ``velocities(ts)``, one call per time else."""
    many = getattr(path, "velocities", None)
    if callable(many):
        out = np.asarray(many(ts), dtype=np.float64)
        if out.shape == (ts.shape[0], 3) and np.isfinite(out).all():
            return out
    return np.array([path.velocity(float(t)) for t in ts], dtype=np.float64).reshape(ts.shape[0], 3)


def sample_positions(path: Path, ts: Array) -> Array:
    """``path.position`` at the times ``ts`` [s] (N,), shape (N, 3) [m]: vectorised where the
    path offers ``positions(ts)`` (:class:`Circle`, :class:`Polyline`), one call per time else.
    Controllers sample ahead with it instead of calling ``position`` every tick."""
    many = getattr(path, "positions", None)
    if callable(many):
        out = np.asarray(many(ts), dtype=np.float64)
        if out.shape == (ts.shape[0], 3) and np.isfinite(out).all():
            return out
    return np.array([path.position(float(t)) for t in ts], dtype=np.float64).reshape(ts.shape[0], 3)


# ---------------------------------------------------------------- compiled targets
#
# A controller whose clock is off the tick grid t = k dt (a real-time loop's jittered clock)
# needs a path's target at a time it cannot sample ahead. For ftik's own path types the target
# row is one compiled call on a parameter vector written once (:func:`path_kernel`): the same
# floating-point operations, in the same order, as the vectorised ``positions``/``velocities``
# (the segments' norms and velocities are computed by numpy itself, once), so the row equals
# what sampling would give, bit for bit. A user-defined path is evaluated in Python.

#: ``row(params, t, out)``: the target row of the tick at ``t`` [s] into ``out`` (6,):
#: ``r_d(t + ahead)`` [m] (or ``v_d(t + ahead)`` [m/s] when ``velocity``), then ``r_d(t)`` [m];
#: ``params`` = ``ahead`` [s], ``velocity`` (0 or 1), then the path's (:class:`PathKernel`).
RowFn = Callable[[NDArray[np.float64], float, NDArray[np.float64]], None]


class PathKernel(NamedTuple):
    """A path's compiled target row (:data:`RowFn`) and the path's parameters (flat)."""

    row: RowFn
    params: Array

    def row_params(self, ahead: float, velocity: bool) -> Array:
        """The parameters of :attr:`row` for a target ``ahead`` [s] ahead, a velocity or a
        position."""
        return np.concatenate([[float(ahead), float(velocity)], self.params])


def path_kernel(path: object) -> PathKernel | None:
    """The compiled target row of ``path`` when it is exactly a :class:`Circle` or a
    :class:`Polyline` (``square`` included), else ``None`` (a subclass may override ``position``:
    it is evaluated in Python)."""
    if type(path) is Circle:
        e1, e2 = PLANES[path.plane]
        w = 2.0 * np.pi * path.turns / path.duration * (1.0 if path.ccw else -1.0)
        return PathKernel(_circle_row, np.concatenate([path.centre, e1, e2, [path.radius, w, path.duration]]))
    if type(path) is Polyline:
        pts = path.vertices
        d = np.diff(pts, axis=0)
        speed = path.speed
        per_segment = np.array([d[k] / np.linalg.norm(d[k]) * speed for k in range(d.shape[0])])
        params = np.concatenate([[speed, path.duration, float(pts.shape[0])], path._cum, pts.ravel(),
                                 np.linalg.norm(d, axis=1), per_segment.ravel()])  # fmt: skip
        return PathKernel(_polyline_row, params)
    return None


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _circle_at(p: Array, t: float, velocity: bool, out: Array, at: int) -> None:  # pragma: no cover - compiled
    """:meth:`Circle.positions` (or ``velocities``) at ``t`` [s] into ``out[at:at + 3]``; ``p`` =
    centre (3), e1 (3), e2 (3), radius, angular rate w, duration."""
    radius, w, duration = p[9], p[10], p[11]
    phi = w * min(max(t, 0.0), duration)
    c, s = np.cos(phi), np.sin(phi)
    if velocity:
        wv = w if 0.0 <= t < duration else 0.0
        a, b = -radius * wv * s, radius * wv * c
        for j in range(3):
            out[at + j] = a * p[3 + j] + b * p[6 + j]
    else:
        a, b = radius * c, radius * s
        for j in range(3):
            out[at + j] = p[j] + a * p[3 + j] + b * p[6 + j]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _circle_row(p: Array, t: float, out: Array) -> None:  # pragma: no cover - compiled
    """The circle's target row (:data:`RowFn`)."""
    _circle_at(p[2:], t + p[0], p[1] != 0.0, out, 0)
    _circle_at(p[2:], t, False, out, 3)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _polyline_at(p: Array, t: float, velocity: bool, out: Array, at: int) -> None:  # pragma: no cover - compiled
    """:meth:`Polyline.positions` (or ``velocities``) at ``t`` [s] into ``out[at:at + 3]``; ``p``
    = speed, duration, k, the cumulative lengths (k), the vertices (k, 3), the segments' norms
    (k - 1), their velocities (k - 1, 3)."""
    speed, duration, k = p[0], p[1], int(p[2])
    cum, pts = 3, 3 + k
    norms, per_segment = pts + 3 * k, pts + 4 * k - 1
    s = speed * min(max(t, 0.0), duration)
    i = 0  # searchsorted(cum, s, side="right") - 1, at most k - 2
    while i < k - 2 and p[cum + i + 1] <= s:
        i += 1
    if velocity:
        moving = 0.0 <= t < duration
        for j in range(3):
            out[at + j] = p[per_segment + 3 * i + j] if moving else 0.0
    else:
        f = (s - p[cum + i]) / p[norms + i]
        for j in range(3):
            a, b = p[pts + 3 * i + j], p[pts + 3 * (i + 1) + j]
            out[at + j] = a + (b - a) * f


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _polyline_row(p: Array, t: float, out: Array) -> None:  # pragma: no cover - compiled
    """The polyline's target row (:data:`RowFn`)."""
    _polyline_at(p[2:], t + p[0], p[1] != 0.0, out, 0)
    _polyline_at(p[2:], t, False, out, 3)
