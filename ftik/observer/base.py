"""What :func:`ftik.simulate` needs from a fault observer (:class:`Observer`)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..qp import FaultSetQP
from ..robot import Robot

Array = NDArray[np.float64]


class Observer(Protocol):
    """What :func:`ftik.simulate` needs from a fault observer (e.g. :class:`ftik.observer.FaultObserver`)."""

    def reset(self, robot: Robot, dt: float) -> None:
        """Start a run."""
        ...

    def update(self, t: float, qp: FaultSetQP, command: Array, measured: Array, error: Array) -> None:
        """One tick: the QP solved, the command sent, the measured joint velocity [rad/s]
        and the EE error ``r - r_d`` [m]."""
        ...

    def faulty_joints(self) -> list[int]:
        """Joints judged faulty so far (locked in the QP box from the next tick on).

        An observer may also have ``weakened() -> dict[int, float]``: joints judged faulty but
        not locked, with their estimated effectiveness; :func:`ftik.simulate` then tells the
        controller those factors (optional, not part of the protocol's required methods)."""
        ...

    def probe(self, t: float, qp: FaultSetQP, command: Array) -> Array:
        """Command with any probing motion added (return ``command`` unchanged for none)."""
        ...

    def columns(self) -> dict[str, float]:
        """Per-tick values to record (e.g. ``sigma1``)."""
        ...

    def report(self, robot: Robot) -> dict[str, Any]:
        """End-of-run verdicts, merged into the trajectory's ``meta``."""
        ...
