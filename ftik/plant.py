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

The tick is compiled: the ideal plant's is the zero-order hold alone (:func:`hold_kernel`); a
realistic one composes its stages in one call (:func:`tick_kernel`: :func:`actuate_stage`, the
delay line and the lag; the hold; :func:`measure_stage`, the encoder and the noise), with the
per-run options in one record of dtype :data:`PLANT_PARAMS`; the noise is drawn ahead in blocks from the plant's own
generator (the same stream as one draw per tick), tick by tick from a generator the caller owns.
A subclass (another simulator behind the same seam) overrides :meth:`Plant.reset`,
:meth:`Plant.faults_at`, :meth:`Plant.sensed` and :meth:`Plant.advance`; :func:`ftik.simulate`
calls only those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ._validate import non_negative
from .exceptions import InvalidInput
from .faults import FaultSchedule, ScheduleState

Array = NDArray[np.float64]

#: The per-run options of the compiled tick (from the :class:`Plant` fields and ``dt``).
PLANT_PARAMS = np.dtype(
    [
        ("dt", np.float64),  # control period [s]
        ("delay_ticks", np.int64),
        ("lag", np.bool_),  # lag_s > 0
        ("lag_mean", np.float64),  # lag_s (1 - exp(-dt / lag_s)) / dt: tick-mean weight of v0 - c
        ("lag_keep", np.float64),  # exp(-dt / lag_s), as 1 - (1 - exp(-dt / lag_s))
        ("encoder_resolution", np.float64),  # [rad], 0: exact
        ("measurement_noise", np.float64),  # [rad/s], 0: none
    ],
    align=True,
)

#: Ticks of noise drawn at once from the plant's own generator.
NOISE_BLOCK = 256


@nb.njit(cache=True, nogil=True)
def actuate_stage(command: Array, frozen: NDArray[np.bool_], params: NDArray[np.void], queue: Array,
                  head: NDArray[np.int64], lag_v: Array, applied: Array) -> None:  # pragma: no cover - compiled
    """What reaches the joints over the tick, into ``applied`` (n,) [rad/s]: ``command`` (n,)
    [rad/s] through the delay line (``queue`` (delay_ticks, n), a ring starting at ``head[0]``,
    zeros at first), then the exact tick mean of the first-order velocity loops (state ``lag_v``
    (n,) [rad/s], advanced to the end of the tick; a ``frozen`` joint's loop stops)."""
    p = params[0]
    n = command.shape[0]
    if p.delay_ticks > 0:
        h = head[0]
        for i in range(n):
            applied[i] = queue[h, i]
            queue[h, i] = command[i]
        head[0] = (h + 1) % p.delay_ticks
    else:
        for i in range(n):
            applied[i] = command[i]
    if p.lag:
        for i in range(n):
            c = applied[i]
            v0 = lag_v[i]
            applied[i] = c + (v0 - c) * p.lag_mean
            lag_v[i] = 0.0 if frozen[i] else c + (v0 - c) * p.lag_keep


@nb.njit(cache=True, nogil=True)
def hold_kernel(q: Array, applied: Array, scale: Array, dt: float, q_next: Array, actual: Array
                ) -> None:  # pragma: no cover - compiled
    """The zero-order hold through the faults: ``actual = scale * applied`` (n,) [rad/s]
    (``scale`` the faults' effectiveness, or ones when ``applied`` is already the faults'
    output) and ``q_next = q + dt * actual`` [rad]. The whole tick of the ideal plant."""
    for i in range(q.shape[0]):
        a = scale[i] * applied[i]
        actual[i] = a
        q_next[i] = q[i] + dt * a


@nb.njit(cache=True, nogil=True)
def measure_stage(q: Array, q_next: Array, actual: Array, params: NDArray[np.void], noise: Array,
                  measured: Array) -> None:  # pragma: no cover - compiled
    """What the velocity sensor reports over the tick, into ``measured`` (n,) [rad/s]: the
    difference of the encoder readings at ``q`` and ``q_next`` over ``dt`` (``actual`` without an
    encoder), plus ``measurement_noise * noise``."""
    p = params[0]
    res = p.encoder_resolution
    for i in range(q.shape[0]):
        m = (np.rint(q_next[i] / res) * res - np.rint(q[i] / res) * res) / p.dt if res > 0.0 else actual[i]
        measured[i] = m + p.measurement_noise * noise[i] if p.measurement_noise > 0.0 else m


@nb.njit(cache=True, nogil=True)
def actuate_kernel(command: Array, frozen: NDArray[np.bool_], params: NDArray[np.void], queue: Array,
                   head: NDArray[np.int64], lag_v: Array, applied: Array) -> None:  # pragma: no cover - compiled
    """:func:`actuate_stage` alone (a tick whose faults map the command themselves)."""
    actuate_stage(command, frozen, params, queue, head, lag_v, applied)


@nb.njit(cache=True, nogil=True)
def tick_kernel(
    q: Array, command: Array, scale: Array, frozen: NDArray[np.bool_], actuate: bool, params: NDArray[np.void],
    queue: Array, head: NDArray[np.int64], lag_v: Array, noise: Array, q_next: Array, actual: Array,
    measured: Array,
) -> None:  # pragma: no cover - compiled
    """A realistic plant's tick in one call: :func:`actuate_stage` (when ``actuate``), the hold
    (:func:`hold_kernel`) and :func:`measure_stage` (``measured`` may be ``actual`` itself)."""
    applied = np.empty(command.shape[0])
    if actuate:
        actuate_stage(command, frozen, params, queue, head, lag_v, applied)
    else:
        applied[:] = command
    hold_kernel(q, applied, scale, params[0].dt, q_next, actual)
    measure_stage(q, q_next, actual, params, noise, measured)


@nb.njit(cache=True, nogil=True)
def quantise_kernel(q: Array, resolution: float, out: Array) -> None:  # pragma: no cover - compiled
    """``out`` (n,) = ``q`` rounded to multiples of ``resolution`` [rad] (half to even, as ``np.round``)."""
    for i in range(q.shape[0]):
        out[i] = np.rint(q[i] / resolution) * resolution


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
    _params: NDArray[np.void] = field(init=False, repr=False)
    _queue: Array = field(init=False, repr=False)
    _head: NDArray[np.int64] = field(init=False, repr=False)
    _v: Array = field(init=False, repr=False)
    _noise: Array = field(init=False, repr=False)
    _noise_next: int = field(init=False, repr=False, default=0)
    _ones: Array = field(init=False, repr=False)
    _dynamic: bool = field(init=False, repr=False, default=False)
    _exact: bool = field(init=False, repr=False, default=True)

    def __post_init__(self) -> None:
        self.measurement_noise = non_negative(self.measurement_noise, "measurement_noise")
        self.lag_s = non_negative(self.lag_s, "lag_s")
        self.encoder_resolution = non_negative(self.encoder_resolution, "encoder_resolution")
        d = self.delay_ticks
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 0:
            raise InvalidInput(f"delay_ticks must be an integer >= 0, got {d!r}")
        self.delay_ticks = int(d)
        seed = self.seed
        ok = isinstance(seed, (int, np.integer, np.random.Generator)) and not isinstance(seed, bool)
        if seed is not None and not ok:
            raise InvalidInput(f"seed must be an int, a numpy Generator or None, got {type(seed).__name__}")
        self._params = np.zeros(1, dtype=PLANT_PARAMS)
        self._dt = 1e-3
        self._dynamic = self.delay_ticks > 0 or self.lag_s > 0.0
        self._exact = self.encoder_resolution == 0.0 and self.measurement_noise == 0.0
        self._allocate(0)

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
        joints start at rest, the delay line empty). ``n`` joints (default: the first command's)."""
        self._schedule = schedule
        self._dt = float(dt)
        seed = self.seed
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        p = self._params
        p["dt"], p["delay_ticks"], p["lag"] = self._dt, self.delay_ticks, self.lag_s > 0.0
        if self.lag_s > 0.0:
            alpha = 1.0 - math.exp(-self._dt / self.lag_s)
            p["lag_mean"] = self.lag_s * alpha / self._dt
            p["lag_keep"] = 1.0 - alpha
        p["encoder_resolution"], p["measurement_noise"] = self.encoder_resolution, self.measurement_noise
        self._dynamic = self.delay_ticks > 0 or self.lag_s > 0.0
        self._exact = self.encoder_resolution == 0.0 and self.measurement_noise == 0.0
        self._allocate(0 if n is None else int(n))

    def _allocate(self, n: int) -> None:
        """Zeroed run buffers for ``n`` joints (delay line, velocity loops, noise block)."""
        self._queue = np.zeros((self.delay_ticks, n))
        self._head = np.zeros(1, dtype=np.int64)
        self._v = np.zeros(n)
        # a generator the caller passed may be shared: draw from it tick by tick, never ahead
        block = 1 if isinstance(self.seed, np.random.Generator) else NOISE_BLOCK
        self._noise = np.zeros((max(block, 1), n))
        self._noise_next = block if self.measurement_noise > 0.0 else 0
        self._ones = np.ones(n)
        self._ones.setflags(write=False)  # as the schedule's effectiveness: one compiled signature

    def faults_at(self, t: float, n: int) -> ScheduleState:
        """The faults active at ``t`` [s]."""
        return self._schedule.state(t, n)

    def sensed(self, q: Array) -> Array:
        """The joint angles the controller reads [rad] (``q`` itself without quantisation)."""
        res = self.encoder_resolution
        if res == 0.0:
            return q
        out = np.empty(q.shape[0])
        quantise_kernel(np.asarray(q, dtype=np.float64), res, out)
        return out

    def advance(self, q: Array, state: ScheduleState, command: Array) -> tuple[Array, Array, Array]:
        """One tick of ``command`` [rad/s] from angles ``q`` [rad]: ``(q_next, actual, measured)``
        with ``actual`` the joints' mean velocity over the tick and ``measured`` what the
        velocity sensor reports [rad/s], all (n,)."""
        cmd = np.asarray(command, dtype=np.float64)
        q = np.asarray(q, dtype=np.float64)
        n = cmd.shape[0]
        if not cmd.shape == q.shape == state.frozen.shape == (n,):  # the compiled tick trusts them
            raise InvalidInput(f"advance needs q, command and the faults' state for the same joints, got "
                               f"{q.shape}, {cmd.shape} and {state.frozen.shape}")
        if self._v.shape[0] != n:  # the first tick of a run reset without n
            self._allocate(n)
        q_next, actual = np.empty(n), np.empty(n)
        actuate = self._dynamic
        if state.linear:
            scale = state.effectiveness
            if self._exact and not actuate:  # the paper's plant: a zero-order hold
                hold_kernel(q, cmd, scale, self._dt, q_next, actual)
                return q_next, actual, actual
        else:  # faults of other kinds map what reaches the joints themselves
            if actuate:
                applied = np.empty(n)
                actuate_kernel(cmd, state.frozen, self._params, self._queue, self._head, self._v, applied)
                cmd, actuate = applied, False
            cmd, scale = np.asarray(state.actual_velocity(cmd), dtype=np.float64), self._ones
        noise = self._noise
        k = 0
        if self.measurement_noise > 0.0:  # this tick's row of the block, drawn when used up
            k = self._noise_next
            if k == noise.shape[0]:
                self._rng.standard_normal(out=noise)
                k = 0
            self._noise_next = k + 1
        measured = actual if self._exact else np.empty(n)
        tick_kernel(q, cmd, scale, state.frozen, actuate, self._params, self._queue, self._head, self._v, noise[k],
                    q_next, actual, measured)
        return q_next, actual, measured
