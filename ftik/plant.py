"""The simulated arm: velocity-controlled joints with a zero-order hold, joint faults, and what
its sensors report.

``q(t + dt) = q(t) + dt * qd`` with ``qd`` what the faults make of the command
(:class:`ftik.FaultSchedule`), so a locked joint keeps its angle exactly (``q + 0.0 == q``).
The measured joint velocity handed to a fault observer is ``qd`` plus white Gaussian noise of
standard deviation ``measurement_noise`` [rad/s] (0: exact).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ._validate import non_negative
from .exceptions import InvalidInput
from .faults import FaultSchedule, ScheduleState

Array = NDArray[np.float64]


@dataclass
class Plant:
    """Ideal velocity-controlled arm with joint faults and noisy velocity measurements.

    Attributes:
        measurement_noise: Standard deviation of the noise on the measured joint velocity
            [rad/s], >= 0.
        seed: Seed or generator of that noise (``None``: fresh entropy).
    """

    measurement_noise: float = 0.0
    seed: int | np.random.Generator | None = None
    _rng: np.random.Generator = field(init=False, repr=False)
    _schedule: FaultSchedule = field(init=False, repr=False)
    _dt: float = field(init=False, repr=False, default=1e-3)

    def __post_init__(self) -> None:
        self.measurement_noise = non_negative(self.measurement_noise, "measurement_noise")
        seed = self.seed
        ok = isinstance(seed, (int, np.integer, np.random.Generator)) and not isinstance(seed, bool)
        if seed is not None and not ok:
            raise InvalidInput(f"seed must be an int, a numpy Generator or None, got {type(seed).__name__}")

    def reset(self, schedule: FaultSchedule, dt: float) -> None:
        """Start a run with these faults and control period ``dt`` [s] (re-seeds the noise)."""
        self._schedule = schedule
        self._dt = float(dt)
        seed = self.seed
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    def faults_at(self, t: float, n: int) -> ScheduleState:
        """The faults active at ``t`` [s]."""
        return self._schedule.state(t, n)

    def apply(self, state: ScheduleState, command: Array) -> tuple[Array, Array]:
        """``(actual, measured)`` joint velocity [rad/s] (n,) for one tick of ``command``."""
        actual = state.actual_velocity(command)
        if self.measurement_noise > 0.0:
            return actual, actual + self.measurement_noise * self._rng.standard_normal(actual.shape[0])
        return actual, actual

    def integrate(self, q: Array, actual: Array) -> Array:
        """Joint angles [rad] one tick later."""
        return q + self._dt * actual
