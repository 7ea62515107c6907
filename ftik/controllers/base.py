"""What a controller is: the one seam between a control law and :func:`ftik.simulate`'s plant loop.

A controller turns the measured joint angles into a joint-velocity command once per tick:

.. code-block:: python

    class Controller(Protocol):
        def reset(self, path: Path, dt: float, q0: Array) -> None: ...
        def step(self, q: Array, t: float, known: KnownFaults) -> Step: ...

``known`` is what the controller is told about the faults (the schedule when it is fault-aware,
plus whatever the observer has found): :func:`ftik.faults.known_faults` derives it, in one
place, for every controller. The QP controller (:class:`ftik.QPController`), the closed-loop
PDNN (10) (:class:`ftik.ClosedLoopPDNN`), pink (:class:`ftik.controllers.pink.PinkController`)
and the baselines all implement it; so does any user class with these two methods.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..faults import KnownFaults
from ..paths import Path
from ..qp import FaultSetQP, Solution

Array = NDArray[np.float64]


@dataclass(slots=True)
class Step:
    """What one controller tick produced.

    Attributes:
        command: Joint-velocity command [rad/s], shape (n,), sent to the plant for one tick.
        position: End-effector position at ``q`` [m], shape (3,); :func:`ftik.simulate`
            computes it when ``None``.
        qp: The tick's fault-set QP, when the controller built one (the observer reads its
            Jacobian and box; :func:`ftik.simulate` builds one when ``None`` and an observer runs).
        solution: The QP backend's answer, when there is one.
        status: ``"optimal"``, ``"infeasible"`` (fallback used), ``"max_iter"`` or ``"failed"``.
        fallback: Whether the tick's task was unreachable within the box (the command is then
            the controller's best effort, e.g. the QP's least-squares fallback).
        solve_time_s: Time of the controller's solve [s] (NaN when not measured).
        iterations: Solver iterations or substeps (-1 when not reported).
        columns: Extra per-tick values to record in the trajectory (e.g. ``erx``).
    """

    command: Array
    position: Array | None = None
    qp: FaultSetQP | None = None
    solution: Solution | None = None
    status: str = "optimal"
    fallback: bool = False
    solve_time_s: float = float("nan")
    iterations: int = -1
    columns: dict[str, float] | None = None

    def recorded(self) -> tuple[Array | None, str, bool, int, dict[str, float] | None]:
        """``(position, status, fallback, iterations, columns)``: what :func:`ftik.simulate`
        records of every tick, in one call (a subclass may make them faster together)."""
        return self.position, self.status, self.fallback, self.iterations, self.columns


@runtime_checkable
class Controller(Protocol):
    """A control law :func:`ftik.simulate` can run (see the module doc)."""

    def reset(self, path: Path, dt: float, q0: Array) -> None:
        """Start a run along ``path`` with control period ``dt`` [s] from ``q0`` [rad] (n,)."""
        ...

    def step(self, q: Array, t: float, known: KnownFaults) -> Step:
        """The command at joint angles ``q`` [rad] (n,) and time ``t`` [s]."""
        ...
