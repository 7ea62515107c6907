"""What :func:`ftik.simulate` needs from a fault observer: the :class:`Observer` base class (the six
methods every observer has, and optional members declared with their defaults), the
:class:`ObserverLike` protocol an observer written against the six methods alone satisfies, and
:func:`as_observer`, which gives such an object the defaults.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidInput
from ..qp import FaultSetQP
from ..robot import Robot

Array = NDArray[np.float64]

#: The methods every observer has (what :func:`as_observer` checks).
REQUIRED = ("reset", "update", "faulty_joints", "probe", "columns", "report")


class ColumnBlock(NamedTuple):
    """An observer's per-tick columns for one run, written in place (:meth:`Observer.column_block`).

    Attributes:
        names: Column names, one per row of ``values``.
        values: (len(names), ticks) float64, NaN until written; update ``k`` of the run writes
            column ``k``.
    """

    names: tuple[str, ...]
    values: Array


class Observer(ABC):
    """A fault observer :func:`ftik.simulate` runs beside the controller (e.g.
    :class:`ftik.observer.FaultObserver`).

    Per tick the loop calls :meth:`probe` (after the controller's step, before the plant moves),
    then :meth:`update` with what the plant measured; what the observer found reaches the
    controller through :meth:`faulty_joints` and :meth:`weakened` from the next tick on.

    Subclasses implement the six abstract methods; the others have defaults. An object that has
    the six methods but does not subclass this (:class:`ObserverLike`) works too
    (:func:`as_observer`).
    """

    @abstractmethod
    def reset(self, robot: Robot, dt: float) -> None:
        """Start a run on ``robot`` with control period ``dt`` [s]."""

    @abstractmethod
    def update(self, t: float, qp: FaultSetQP, command: Array, measured: Array, error: Array) -> None:
        """One tick at ``t`` [s]: the QP solved (its Jacobian and box), the command sent (n,)
        [rad/s], the joint velocity measured over ``[t, t + dt]`` (n,) [rad/s] and the EE error
        ``r - r_d`` (3,) [m]."""

    @abstractmethod
    def faulty_joints(self) -> list[int]:
        """Joints judged faulty so far (locked in the QP box from the next tick on)."""

    @abstractmethod
    def probe(self, t: float, qp: FaultSetQP, command: Array) -> Array:
        """Command with any probing motion added (return ``command`` unchanged for none)."""

    @abstractmethod
    def columns(self) -> dict[str, float]:
        """Per-tick values to record (e.g. ``sigma1``), as of the last update."""

    @abstractmethod
    def report(self, robot: Robot) -> dict[str, Any]:
        """End-of-run verdicts, merged into the trajectory's ``meta`` (JSON-serialisable)."""

    def weakened(self) -> dict[int, float]:
        """Joints judged faulty but not locked, with their estimated effectiveness [-]:
        :func:`ftik.simulate` tells the controller these factors. Default: none."""
        return {}

    def feedback_revision(self) -> int | None:
        """A number that changes whenever :meth:`faulty_joints` or :meth:`weakened` may answer
        differently, so the loop asks them only then; ``None`` (default): unknown, they are asked
        every tick."""
        return None

    def column_block(self, ticks: int) -> ColumnBlock | None:
        """Preallocate this run's per-tick columns (after :meth:`reset`): the block :meth:`update`
        ``k`` writes column ``k`` of, for ``ticks`` updates. ``None`` (default): the loop records
        :meth:`columns` after every update."""
        return None


class ObserverLike(Protocol):
    """An observer written against the six methods alone (see :class:`Observer` for their meaning)."""

    def reset(self, robot: Robot, dt: float) -> None: ...

    def update(self, t: float, qp: FaultSetQP, command: Array, measured: Array, error: Array) -> None: ...

    def faulty_joints(self) -> list[int]: ...

    def probe(self, t: float, qp: FaultSetQP, command: Array) -> Array: ...

    def columns(self) -> dict[str, float]: ...

    def report(self, robot: Robot) -> dict[str, Any]: ...


class _Adapted(Observer):
    """An :class:`ObserverLike` with the :class:`Observer` defaults (its own ``weakened()``, if it
    has one, is kept: the optional method of the protocol before the base class)."""

    def __init__(self, inner: ObserverLike) -> None:
        self.inner = inner
        own = getattr(inner, "weakened", None)
        self._weakened: Callable[[], dict[int, float]] | None = own if callable(own) else None

    def reset(self, robot: Robot, dt: float) -> None:
        self.inner.reset(robot, dt)

    def update(self, t: float, qp: FaultSetQP, command: Array, measured: Array, error: Array) -> None:
        self.inner.update(t, qp, command, measured, error)

    def faulty_joints(self) -> list[int]:
        return self.inner.faulty_joints()

    def probe(self, t: float, qp: FaultSetQP, command: Array) -> Array:
        return self.inner.probe(t, qp, command)

    def columns(self) -> dict[str, float]:
        return self.inner.columns()

    def report(self, robot: Robot) -> dict[str, Any]:
        return self.inner.report(robot)

    def weakened(self) -> dict[int, float]:
        return {} if self._weakened is None else dict(self._weakened())


def as_observer(observer: Observer | ObserverLike) -> Observer:
    """``observer`` as an :class:`Observer`: itself, or an object with the six methods given the
    base class's defaults.

    Raises:
        InvalidInput: the object lacks some of the six methods.
    """
    if isinstance(observer, Observer):
        return observer
    missing = [m for m in REQUIRED if not callable(getattr(observer, m, None))]
    if missing:
        raise InvalidInput(f"observer {observer!r} lacks the Observer methods {missing}")
    return _Adapted(observer)
