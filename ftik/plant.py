r"""The simulated arm: velocity-controlled joints, joint faults, and what its sensors report.

**Ideal plant** (the default, the paper's): the command is applied at once and exactly with a
zero-order hold, ``q(t + dt) = q(t) + dt * qd`` with ``qd`` what the faults make of the command
(:class:`ftik.FaultSchedule`), so a locked joint keeps its angle exactly (``q + 0.0 == q``); the
controller reads the true angles and the observer the true velocity.

**Realistic plant** (options, each off by default; :meth:`Plant.realistic` gives documented
values for an industrial arm):

* ``delay_ticks`` — the command reaches the joints this many ticks late (bus and servo cycle);
* ``lag_s`` — each joint's velocity loop is first order with this time constant
  :math:`\tau`: over a tick with held input :math:`c` the velocity goes from :math:`v_0` to
  :math:`c + (v_0 - c) e^{-\Delta t/\tau}` and the joint moves
  :math:`c \Delta t + (v_0 - c)\tau (1 - e^{-\Delta t/\tau})` (exact);
* ``encoder_resolution`` [rad] — the controller reads angles rounded to this step, and the
  observer's velocity is the difference of two readings over ``dt``;
* ``measurement_noise`` [rad/s] — white Gaussian noise on the measured joint velocity.

Faults act on the joint's actual motion over the tick (a lock: none; a loss of
effectiveness: that fraction of it).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ._validate import non_negative
from .exceptions import InvalidInput
from .faults import FaultSchedule, ScheduleState

Array = NDArray[np.float64]


@dataclass
class Plant:
    """Velocity-controlled arm with joint faults (module doc).

    Attributes:
        measurement_noise: Standard deviation of the noise on the measured joint velocity
            [rad/s], >= 0.
        seed: Seed or generator of that noise (``None``: fresh entropy).
        delay_ticks: Actuation delay [ticks], >= 0.
        lag_s: Time constant of the joints' velocity loops [s], >= 0 (0: instantaneous).
        encoder_resolution: Angle quantisation of the readings [rad], >= 0 (0: exact).
    """

    measurement_noise: float = 0.0
    seed: int | np.random.Generator | None = None
    delay_ticks: int = 0
    lag_s: float = 0.0
    encoder_resolution: float = 0.0
    _rng: np.random.Generator = field(init=False, repr=False)
    _schedule: FaultSchedule = field(init=False, repr=False)
    _dt: float = field(init=False, repr=False, default=1e-3)
    _queue: deque[Array] = field(init=False, repr=False, default_factory=deque)
    _v: Array | None = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        self.measurement_noise = non_negative(self.measurement_noise, "measurement_noise")
        self.lag_s = non_negative(self.lag_s, "lag_s")
        self.encoder_resolution = non_negative(self.encoder_resolution, "encoder_resolution")
        d = self.delay_ticks
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 0:
            raise InvalidInput(f"delay_ticks must be an integer >= 0, got {d!r}")
        seed = self.seed
        ok = isinstance(seed, (int, np.integer, np.random.Generator)) and not isinstance(seed, bool)
        if seed is not None and not ok:
            raise InvalidInput(f"seed must be an int, a numpy Generator or None, got {type(seed).__name__}")

    @classmethod
    def realistic(cls, seed: int | None = 0) -> Plant:
        """Values typical of an industrial arm at 1 kHz: 1 tick of delay, a 5 ms velocity loop,
        a 20-bit encoder after a 100:1 gear (6e-8 rad), 1e-3 rad/s velocity noise."""
        return cls(measurement_noise=1e-3, seed=seed, delay_ticks=1, lag_s=5e-3,
                   encoder_resolution=2 * math.pi / 2**20 / 100)

    @property
    def ideal(self) -> bool:
        """No delay, lag or quantisation (noise aside)."""
        return self.delay_ticks == 0 and self.lag_s == 0.0 and self.encoder_resolution == 0.0

    def describe(self) -> dict[str, float]:
        """The options, for a trajectory's ``meta``."""
        return {"measurement_noise": self.measurement_noise, "delay_ticks": self.delay_ticks,
                "lag_s": self.lag_s, "encoder_resolution": self.encoder_resolution}

    def reset(self, schedule: FaultSchedule, dt: float, n: int | None = None) -> None:
        """Start a run with these faults and control period ``dt`` [s] (re-seeds the noise; the
        joints start at rest, the delay line empty)."""
        self._schedule = schedule
        self._dt = float(dt)
        seed = self.seed
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._queue = deque()
        self._v = None if n is None else np.zeros(n)

    def faults_at(self, t: float, n: int) -> ScheduleState:
        """The faults active at ``t`` [s]."""
        return self._schedule.state(t, n)

    def sensed(self, q: Array) -> Array:
        """The joint angles the controller reads [rad] (``q`` itself without quantisation)."""
        res = self.encoder_resolution
        return q if res == 0.0 else np.round(q / res) * res

    def advance(self, q: Array, state: ScheduleState, command: Array) -> tuple[Array, Array, Array]:
        """One tick of ``command`` [rad/s] from angles ``q`` [rad]: ``(q_next, actual, measured)``
        with ``actual`` the joints' mean velocity over the tick and ``measured`` what the
        velocity sensor reports [rad/s], all (n,)."""
        dt = self._dt
        if self.ideal:
            actual = state.actual_velocity(command)
            q_next = q + dt * actual
        else:
            applied = command
            if self.delay_ticks:
                self._queue.append(np.array(command, dtype=float))
                applied = self._queue.popleft() if len(self._queue) > self.delay_ticks else np.zeros_like(command)
            if self.lag_s > 0.0:
                v0 = np.zeros_like(command) if self._v is None or self._v.shape != command.shape else self._v
                alpha = 1.0 - math.exp(-dt / self.lag_s)
                mean = applied + (v0 - applied) * (self.lag_s * alpha / dt)
                self._v = applied + (v0 - applied) * (1.0 - alpha)
                applied = mean
            actual = state.actual_velocity(applied)
            if self.lag_s > 0.0 and self._v is not None:
                self._v = np.where(state.frozen, 0.0, self._v)  # a locked joint's loop is stopped
            q_next = q + dt * actual
        if self.encoder_resolution > 0.0:
            measured = (self.sensed(q_next) - self.sensed(q)) / dt
        else:
            measured = actual
        if self.measurement_noise > 0.0:
            measured = measured + self.measurement_noise * self._rng.standard_normal(actual.shape[0])
        return q_next, actual, measured
