"""Collision shapes: capsules on the robot's links, and the obstacles of a scene.

Every shape is a frozen dataclass checked on construction (an :class:`~ftik.InvalidInput` names
the field that is wrong); points are 3-vectors [m], stored as read-only float64 arrays. A
:class:`Capsule` with a ``frame`` is a part of the robot (its points are in that Pinocchio frame);
every other shape, and a capsule with ``frame=None``, is an obstacle fixed in the world frame.
Two shapes are equal when their fields are.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, fields
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_vector
from ..exceptions import InvalidInput

Array = NDArray[np.float64]

#: How far from a rotation a :class:`Box`'s ``rotation`` may be (``|R^T R - I|`` and ``|det R - 1|``).
ROTATION_TOLERANCE = 1e-6


def _point(value: ArrayLike, name: str) -> Array:
    arr = as_vector(value, 3, name).copy()
    arr.setflags(write=False)
    return arr


def _positive(value: float, name: str) -> float:
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInput(f"{name} must be a number > 0, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name} must be a number > 0, got {value!r}") from exc
    if not np.isfinite(x) or x <= 0.0:
        raise InvalidInput(f"{name} must be finite and > 0, got {value!r}")
    return x


def _name(value: object, what: str) -> str:
    if not isinstance(value, str):
        raise InvalidInput(f"{what}.name must be a string, got {value!r}")
    return value


class _Shape:
    """Field-wise equality and hashing for dataclasses holding numpy arrays."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))  # type: ignore[arg-type]

    def __hash__(self) -> int:
        return hash(tuple(_key(getattr(self, f.name)) for f in fields(self)))  # type: ignore[arg-type]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    return bool(a == b)


def _key(a: Any) -> Any:
    return a.tobytes() if isinstance(a, np.ndarray) else a


@dataclass(frozen=True, eq=False)
class Capsule(_Shape):
    """The points within ``radius`` of the segment from ``a`` to ``b`` (a sphere when ``a == b``).

    Attributes:
        a, b: End points of the segment [m], (3,), in ``frame`` (the world frame if ``None``).
        radius: [m], > 0.
        frame: A Pinocchio frame of the robot this capsule is a part of (a link, usually), or
            ``None`` for an obstacle fixed in the world frame.
        name: A label for reports (default: the frame's name for a robot part).

    Raises:
        InvalidInput: a point not a finite (3,) vector, a radius not finite and > 0, a frame that
            is not a string.
    """

    a: Array
    b: Array
    radius: float
    frame: str | None = None
    name: str = field(default="", kw_only=True)

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _point(self.a, "Capsule.a"))
        object.__setattr__(self, "b", _point(self.b, "Capsule.b"))
        object.__setattr__(self, "radius", _positive(self.radius, "Capsule.radius"))
        if self.frame is not None and not isinstance(self.frame, str):
            raise InvalidInput(f"Capsule.frame must be a frame name (str) or None, got {self.frame!r}")
        object.__setattr__(self, "name", _name(self.name, "Capsule"))

    @property
    def label(self) -> str:
        """``name``, else the frame's name, else ``"capsule"``."""
        return self.name or self.frame or "capsule"

    @property
    def length(self) -> float:
        """Length of the segment [m]."""
        return float(np.linalg.norm(self.b - self.a))


@dataclass(frozen=True, eq=False)
class Sphere(_Shape):
    """A ball in the world frame.

    Attributes:
        center: [m], (3,). radius: [m], > 0. name: A label for reports.

    Raises:
        InvalidInput: a centre not a finite (3,) vector, a radius not finite and > 0.
    """

    center: Array
    radius: float
    name: str = field(default="", kw_only=True)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, "Sphere.center"))
        object.__setattr__(self, "radius", _positive(self.radius, "Sphere.radius"))
        object.__setattr__(self, "name", _name(self.name, "Sphere"))


@dataclass(frozen=True, eq=False)
class Box(_Shape):
    """An oriented box in the world frame: the points ``center + rotation @ x`` with
    ``|x_k| <= half_extents[k]``.

    Attributes:
        center: [m], (3,).
        half_extents: Half of the box's size along its own axes [m], (3,), each > 0.
        rotation: (3, 3) rotation matrix from the box's axes to the world (its columns are the
            box's axes); ``None`` for an axis-aligned box (the identity).
        name: A label for reports.

    Raises:
        InvalidInput: non-finite or wrongly shaped fields, a half extent <= 0, a ``rotation``
            that is not a rotation (orthonormal with determinant +1, to
            :data:`ROTATION_TOLERANCE`).
    """

    center: Array
    half_extents: Array
    rotation: Array | None = None
    name: str = field(default="", kw_only=True)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, "Box.center"))
        half = _point(self.half_extents, "Box.half_extents")
        bad = np.flatnonzero(half <= 0.0)
        if bad.size:
            raise InvalidInput(f"Box.half_extents must be > 0, got half_extents[{int(bad[0])}] = {half[bad[0]]!r}")
        object.__setattr__(self, "half_extents", half)
        object.__setattr__(self, "rotation", _rotation(self.rotation))
        object.__setattr__(self, "name", _name(self.name, "Box"))


def _rotation(value: ArrayLike | None) -> Array:
    if value is None:
        rot = np.eye(3)
    else:
        try:
            rot = np.array(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"Box.rotation must be a (3, 3) rotation matrix, got {value!r}") from exc
        if rot.shape != (3, 3):
            raise InvalidInput(f"Box.rotation must have shape (3, 3), got {rot.shape}")
        if not np.all(np.isfinite(rot)):
            raise InvalidInput("Box.rotation has non-finite entries (NaN or inf)")
        err = float(np.abs(rot.T @ rot - np.eye(3)).max())
        det = float(np.linalg.det(rot))
        if err > ROTATION_TOLERANCE or abs(det - 1.0) > ROTATION_TOLERANCE:
            raise InvalidInput(
                f"Box.rotation must be a rotation matrix (R^T R = I, det R = +1): |R^T R - I| = {err:.3g}, "
                f"det R = {det:.6g}"
            )
    rot.setflags(write=False)
    return rot


@dataclass(frozen=True, eq=False)
class HalfSpace(_Shape):
    """The solid half of space ``normal @ x <= offset`` (a table top, a wall); free space is
    where ``normal @ x >= offset``.

    Attributes:
        normal: Unit normal pointing into free space, (3,); a non-unit normal is normalised on
            construction, ``offset`` with it (the same plane).
        offset: [m].
        name: A label for reports.

    Raises:
        InvalidInput: a non-finite or zero normal, a non-finite offset.
    """

    normal: Array
    offset: float
    name: str = field(default="", kw_only=True)

    def __post_init__(self) -> None:
        normal = as_vector(self.normal, 3, "HalfSpace.normal")
        norm = float(np.linalg.norm(normal))
        if not norm > 1e-12:
            raise InvalidInput(f"HalfSpace.normal must be non-zero, got {normal.tolist()}")
        if isinstance(self.offset, (bool, np.bool_)):
            raise InvalidInput(f"HalfSpace.offset must be a number, got {self.offset!r}")
        try:
            offset = float(self.offset)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"HalfSpace.offset must be a number, got {self.offset!r}") from exc
        if not np.isfinite(offset):
            raise InvalidInput(f"HalfSpace.offset must be finite, got {self.offset!r}")
        unit = normal / norm
        unit.setflags(write=False)
        object.__setattr__(self, "normal", unit)
        object.__setattr__(self, "offset", offset / norm)
        object.__setattr__(self, "name", _name(self.name, "HalfSpace"))


#: An obstacle of a scene, fixed in the world frame.
Obstacle = Capsule | Sphere | Box | HalfSpace
OBSTACLE_TYPES = (Capsule, Sphere, Box, HalfSpace)


def obstacle_label(obstacle: Obstacle, index: int) -> str:
    """The obstacle's ``name``, else its type and its index in the scene (``"box0"``)."""
    return obstacle.name or f"{type(obstacle).__name__.lower()}{index}"


def check_obstacles(obstacles: object) -> tuple[Obstacle, ...]:
    """``obstacles`` as a tuple of world-frame shapes.

    Raises:
        InvalidInput: not a sequence of :class:`Capsule` (with ``frame=None``), :class:`Sphere`,
            :class:`Box` or :class:`HalfSpace`.
    """
    if isinstance(obstacles, OBSTACLE_TYPES):
        obstacles = (obstacles,)
    if not isinstance(obstacles, Iterable) or isinstance(obstacles, (str, bytes, np.ndarray)):
        raise InvalidInput(f"obstacles must be a sequence of shapes, got {obstacles!r}")
    items = tuple(obstacles)
    for k, obs in enumerate(items):
        if not isinstance(obs, OBSTACLE_TYPES):
            raise InvalidInput(
                f"obstacles[{k}] must be a Capsule, Sphere, Box or HalfSpace, got {type(obs).__name__}"
            )
        if isinstance(obs, Capsule) and obs.frame is not None:
            raise InvalidInput(
                f"obstacles[{k}] is a capsule on frame {obs.frame!r}: an obstacle is fixed in the world "
                "(frame=None); the robot's own capsules are robot.capsules"
            )
    return cast(tuple[Obstacle, ...], items)


def check_scene(obstacles: object, self_collision: object) -> tuple[tuple[Obstacle, ...], bool]:
    """A scene's options as given to a controller: ``obstacles`` by :func:`check_obstacles` (one
    shape alone is a scene of one) and ``self_collision`` a bool.

    Raises:
        InvalidInput: bad obstacles (:func:`check_obstacles`), a ``self_collision`` that is not
            ``True`` or ``False`` (named).
    """
    if not isinstance(self_collision, (bool, np.bool_)):
        raise InvalidInput(f"self_collision must be True or False, got {self_collision!r}")
    return check_obstacles(obstacles), bool(self_collision)
