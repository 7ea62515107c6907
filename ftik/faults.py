"""Joint faults and their schedule.

A fault acts on the *plant*: it changes what a joint actually does with its velocity command
from its onset time on. Each kind maps the commanded velocity to the actual one, and tells the
controller (when the controller knows the fault) how much of the joint's range is left:

- :class:`JointLock` — the paper's fault: actual velocity 0, angle frozen exactly.
- :class:`LossOfEffectiveness` — actual velocity ``s · commanded``, ``0 <= s < 1``.

A new kind (a joint that runs away, say) subclasses :class:`JointFault` and implements
:meth:`~JointFault.actual_velocity` and :attr:`~JointFault.effectiveness`.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .exceptions import InvalidInput

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointFault:
    """Base class. ``joint`` by name or 0-based index; ``time_s`` onset [s], >= 0."""

    joint: int | str
    time_s: float = 0.0

    kind = "fault"

    def __post_init__(self) -> None:
        j = self.joint
        if isinstance(j, (bool, np.bool_)) or not isinstance(j, (int, np.integer, str)):
            raise InvalidInput(f"a fault's joint is a name or a 0-based index, got {j!r}")
        if isinstance(j, (int, np.integer)) and j < 0:
            raise InvalidInput(f"a fault's joint index must be >= 0, got {j!r}")
        number = isinstance(self.time_s, (int, float)) and not isinstance(self.time_s, bool)
        t = float(self.time_s) if number else np.nan
        if not np.isfinite(t) or t < 0:
            raise InvalidInput(f"fault time must be finite and >= 0 s, got {self.time_s!r}")

    @property
    def effectiveness(self) -> float:
        """Fraction of the commanded velocity the joint delivers once the fault is active."""
        raise NotImplementedError

    def actual_velocity(self, commanded: float) -> float:
        """Actual joint velocity [rad/s] for a command [rad/s] while the fault is active."""
        return self.effectiveness * commanded

    def to_dict(self, robot: object | None = None) -> dict[str, object]:
        """JSON form ``{"joint": "joint3", "kind": "lock", "time_s": 5.0}``."""
        name = self.joint
        if robot is not None and isinstance(self.joint, int):
            name = robot.joint_names[self.joint]  # type: ignore[attr-defined]
        return {"joint": name, "kind": self.kind, "time_s": float(self.time_s)}


@dataclass(frozen=True)
class JointLock(JointFault):
    """The joint stops dead at ``time_s`` and its angle stays exactly where it was."""

    kind = "lock"

    @property
    def effectiveness(self) -> float:
        return 0.0

    def actual_velocity(self, commanded: float) -> float:
        return 0.0


@dataclass(frozen=True)
class LossOfEffectiveness(JointFault):
    """The joint delivers ``factor`` times its command from ``time_s`` on (0 <= factor < 1)."""

    factor: float = 0.5
    kind = "loss_of_effectiveness"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (isinstance(self.factor, (int, float)) and 0.0 <= self.factor < 1.0):
            raise InvalidInput(f"loss-of-effectiveness factor must be in [0, 1), got {self.factor!r}")

    @property
    def effectiveness(self) -> float:
        return float(self.factor)

    def to_dict(self, robot: object | None = None) -> dict[str, object]:
        return {**super().to_dict(robot), "factor": float(self.factor)}


@dataclass(frozen=True)
class ScheduleState:
    """The faults active at one time: ``locked`` indices, ``effectiveness`` (n,) (read-only),
    ``frozen`` mask of joints with zero effectiveness, and whether every active fault is linear
    (lock or loss of effectiveness, so ``actual = effectiveness * command``)."""

    locked: list[int]
    effectiveness: Array
    frozen: NDArray[np.bool_]
    linear: bool
    active: dict[int, JointFault]
    #: Whether some joint is neither healthy nor locked (0 < effectiveness < 1).
    weakened: bool

    def actual_velocity(self, commanded: Array) -> Array:
        """What the joints do with ``commanded`` (n,) [rad/s]."""
        if self.linear:
            return self.effectiveness * commanded
        out = np.array(commanded, dtype=float)
        for j, f in self.active.items():
            out[j] = f.actual_velocity(float(commanded[j]))
        return out


class FaultSchedule:
    """Several faults, resolved against a robot's joint names.

    Faults take effect at the first control tick whose time is at or after their onset; the
    controller (when it knows the faults) and the plant see them at the same tick. A joint with
    several faults follows the latest one that has started.

    Args:
        faults: Faults in any order.
        robot: Resolves joint names; needed when faults name joints by name.
    """

    def __init__(self, faults: Iterable[JointFault] = (), robot: object | None = None) -> None:
        items = list(faults)
        for f in items:
            if not isinstance(f, JointFault):
                raise InvalidInput(f"faults must be JointFault objects (e.g. JointLock('joint3', 5.0)), got {f!r}")
        self.faults: list[JointFault] = sorted(items, key=lambda f: float(f.time_s))
        self.robot = robot
        n = robot.nq if robot is not None else None  # type: ignore[attr-defined]
        self.indices: list[int] = []
        for f in self.faults:
            if robot is not None:
                self.indices.append(robot.joint_index(f.joint))  # type: ignore[attr-defined]
            elif isinstance(f.joint, int):
                self.indices.append(f.joint)
            else:
                raise InvalidInput(f"fault on joint {f.joint!r}: pass robot= to resolve joint names")
        self._n = n
        self._times = [float(f.time_s) for f in self.faults]
        self._cache: dict[tuple[int, int], ScheduleState] = {}

    def __len__(self) -> int:
        return len(self.faults)

    def __iter__(self) -> Iterator[JointFault]:
        return iter(self.faults)

    def _active(self, t: float, tol: float) -> dict[int, JointFault]:
        out: dict[int, JointFault] = {}
        for j, f in zip(self.indices, self.faults):
            if t >= float(f.time_s) - tol:
                out[j] = f
        return out

    def state(self, t: float, n: int, tol: float = 1e-9) -> ScheduleState:
        """Everything a simulation tick needs at time ``t`` (cached: the faults are sorted, so the
        active set is fixed by how many have started)."""
        started = bisect.bisect_right(self._times, t + tol)
        key = (started, n)
        if key not in self._cache:
            active = self._active(t, tol)
            eff = np.ones(n)
            for j, f in active.items():
                eff[j] = f.effectiveness
            locked = sorted(j for j, f in active.items() if isinstance(f, JointLock))
            linear = all(isinstance(f, (JointLock, LossOfEffectiveness)) for f in active.values())
            eff.setflags(write=False)
            weakened = bool(np.any((eff > 0.0) & (eff < 1.0)))
            self._cache[key] = ScheduleState(locked, eff, eff == 0.0, linear, active, weakened)
        return self._cache[key]

    def effectiveness(self, t: float, n: int, tol: float = 1e-9) -> Array:
        """Per-joint effectiveness at time ``t`` [s], shape (n,): 1 healthy, 0 locked."""
        s = np.ones(n)
        for j, f in self._active(t, tol).items():
            s[j] = f.effectiveness
        return s

    def locked(self, t: float, tol: float = 1e-9) -> list[int]:
        """0-based indices of joints locked at time ``t``."""
        return sorted(j for j, f in self._active(t, tol).items() if isinstance(f, JointLock))

    def actual_velocity(self, t: float, commanded: Array, tol: float = 1e-9) -> Array:
        """What the joints do with the command at time ``t``, shape (n,) [rad/s]."""
        out = np.array(commanded, dtype=float)
        for j, f in self._active(t, tol).items():
            out[j] = f.actual_velocity(float(commanded[j]))
        return out

    def known(self, t: float, n: int, observed: Iterable[int] = ()) -> KnownFaults:
        """What a fault-aware controller knows at ``t``: these faults plus ``observed`` joints."""
        return known_faults(self.state(t, n), n, observed)

    def to_list(self) -> list[dict[str, object]]:
        """JSON form of every fault."""
        return [f.to_dict(self.robot) for f in self.faults]

    @classmethod
    def of(cls, faults: FaultSchedule | Sequence[JointFault] | None, robot: object) -> FaultSchedule:
        """Accept a schedule, a list of faults or ``None``."""
        if isinstance(faults, FaultSchedule):
            return cls(faults.faults, robot)
        if isinstance(faults, JointFault):
            return cls([faults], robot)
        if faults is None:
            return cls([], robot)
        if isinstance(faults, (str, bytes)) or not hasattr(faults, "__iter__"):
            raise InvalidInput(f"faults must be a list of JointFault objects, got {faults!r}")
        return cls(list(faults), robot)


@dataclass(frozen=True)
class KnownFaults:
    """What a controller knows about the faults at one tick (the one place this is derived:
    :func:`known_faults`).

    Attributes:
        locked: Sorted 0-based indices of joints to hold still (locks and zero effectiveness).
        mask: The same as a read-only bool mask, shape (n,).
        effectiveness: Read-only (n,) effectiveness of weakened joints (``0 < s < 1``; 1 for
            healthy, 0 for locked), or ``None`` when no known joint is weakened.
    """

    locked: tuple[int, ...]
    mask: NDArray[np.bool_]
    effectiveness: Array | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.mask.shape[0])


def known_faults(state: ScheduleState | None, n: int, observed: Iterable[int] = ()) -> KnownFaults:
    """Combine the faults a controller is told about (``state``, ``None`` for an unaware one)
    with the joints an observer has found faulty (``observed``), for ``n`` joints.

    A joint known to have zero effectiveness is locked; weakened joints keep their factor.
    """
    mask = np.zeros(n, dtype=np.bool_)
    eff = None
    if state is not None:
        mask[state.locked] = True
        mask |= state.frozen
        if state.weakened:
            eff = state.effectiveness
    for j in observed:
        mask[int(j)] = True
    if eff is not None:
        eff = np.where(mask, 0.0, eff)
        eff.setflags(write=False)
    mask.setflags(write=False)
    return KnownFaults(tuple(int(j) for j in np.flatnonzero(mask)), mask, eff)


def no_faults(n: int) -> KnownFaults:
    """Nothing known: every joint healthy."""
    return known_faults(None, n)
