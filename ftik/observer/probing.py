r"""Active probing of unexcited joints: a small motion that leaves the end effector where it is.

A joint still ``unexcited`` ``delay`` seconds into the run gets a small motion. A joint whose
Jacobian column is zero (iiwa joint 7, the end effector lies on its axis) just gets ``speed``; any
other joint gets :math:`e_j` projected onto the null space of ``J`` restricted to the probed joint
and the joints known healthy, scaled so that the probed joint moves at ``speed`` (and no joint
faster than ``4 speed``), then shortened to stay inside the box. One null-space probe runs at a
time (zero-column probes run beside it).

Two policies:

* **once** (``watch_s=None``, the :class:`ProbeConfig` default): each joint still
  ``unexcited`` after ``delay`` is probed once, until its status is known or ``duration`` has
  passed. A joint found healthy then, which locks later while its own command stays below the
  gate, is never seen (issue 15: joints 6 and 7 locked at 5 s on the paper circle).
* **watch** (``watch_s`` a time; :meth:`ProbeConfig.watching`, what ``FaultObserver(probe=True)``
  uses): a joint that has gone ``watch_s`` without excitation (natural or probed) is probed
  again, whatever its verdict (except ``faulty``), until its estimate has been excited for
  ``confirm`` consecutive ticks (enough for the verdict machine to confirm ``healthy`` or say
  ``faulty``), or ``duration``. Natural motion that excites a joint resets its clock, so a
  well-commanded joint is never probed; successive probes of a joint alternate direction, so
  probing does not make it drift. A lock of a quiet joint is then seen within about ``watch_s``
  plus the probe's time to a verdict (window fill and ``confirm``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import non_negative, positive
from ..exceptions import InvalidInput
from ..qp import FaultSetQP
from ..robot import Robot

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ProbeConfig:
    """Parameters of the prober.

    Attributes:
        speed: Probe velocity of the probed joint [rad/s], > 0.
        duration: Longest probe of one joint [s], > 0.
        delay: Probe only joints still unexcited this long into the run [s], >= 0.
        joints: Joints that may be probed (names or 0-based indices); ``None`` = all.
        watch_s: ``None``: probe each joint at most once (module doc); a time [s], > 0: keep
            watching, probing any joint that has gone this long unexcited.
        confirm: Watch policy: a probe ends once the joint has been excited this many
            consecutive ticks, >= 1 (the verdicts' ``confirm``).

    Raises:
        InvalidInput: any parameter out of range.
    """

    speed: float = 0.05
    duration: float = 0.2
    delay: float = 0.1
    joints: Sequence[int | str] | None = None
    watch_s: float | None = None
    confirm: int = 10

    @classmethod
    def watching(cls, watch_s: float = 0.15, speed: float = 0.02, **kw: Any) -> ProbeConfig:
        """The watch policy (module doc) with the defaults of ``FaultObserver(probe=True)``:
        re-probe after 0.15 s unexcited at 0.02 rad/s (a lock found within ~0.2 s at 1 kHz;
        the speed is 7x the excitation gate at 1e-3 rad/s noise and keeps the end-effector
        deviation while a probed joint is locked at ``|J_j| 0.02 dt``)."""
        return cls(speed=speed, watch_s=watch_s, **kw)

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed", positive(self.speed, "probe speed"))
        object.__setattr__(self, "duration", positive(self.duration, "probe duration"))
        object.__setattr__(self, "delay", non_negative(self.delay, "probe delay"))
        if self.joints is not None:
            if isinstance(self.joints, (str, bytes)) or not isinstance(self.joints, Sequence):
                raise InvalidInput(f"probe joints must be a sequence of names or indices, got {self.joints!r}")
            object.__setattr__(self, "joints", tuple(self.joints))
        if self.watch_s is not None:
            object.__setattr__(self, "watch_s", positive(self.watch_s, "probe watch_s"))
        if isinstance(self.confirm, bool) or not isinstance(self.confirm, (int, np.integer)) or self.confirm < 1:
            raise InvalidInput(f"probe confirm must be an integer >= 1, got {self.confirm!r}")


@dataclass
class Probe:
    """One probe: ``joint`` (0-based), ``start_s``/``end_s`` [s], whether the joint has a zero
    Jacobian column, and its ``outcome`` (``running``, the status found, or ``unresolved``)."""

    joint: int
    start_s: float
    zero_column: bool
    end_s: float | None = None
    outcome: str = "running"
    sign: float = 1.0


class Prober:
    """Adds probing motion to the command for joints the verdicts still call ``unexcited``."""

    def __init__(self, config: ProbeConfig | None = None) -> None:
        self.config = ProbeConfig() if config is None else config
        if not isinstance(self.config, ProbeConfig):
            raise InvalidInput(f"config must be a ProbeConfig, got {config!r}")
        self.n = 0
        self.probes: list[Probe] = []
        self._active: dict[int, Probe] = {}
        self._tried: set[int] = set()
        self._allowed: set[int] = set()
        self._last_excited: dict[int, float] = {}
        self._run: list[int] = []
        self._sign: dict[int, float] = {}

    def reset(self, robot: Robot) -> None:
        """Start a run on ``robot`` (resolves the allowed joints)."""
        n = self.n = robot.nq
        self.probes = []
        self._active = {}
        self._tried = set()
        self._last_excited = {}
        self._run = [0] * n
        self._sign = {}
        joints = self.config.joints
        self._allowed = set(range(n) if joints is None else robot.joint_indices(list(joints)))

    def probe(self, t: float, qp: FaultSetQP, command: Array, status: Sequence[str]) -> Array:
        """``command`` (n,) [rad/s] plus the probing motion of this tick (unchanged if none);
        ``status`` the current verdicts."""
        if t < self.config.delay - 1e-12:
            return command
        self._start(t, qp, status)
        if not self._active:
            return command
        lower, upper = np.asarray(qp.lower), np.asarray(qp.upper)
        out = np.array(command, dtype=float)
        jac = np.asarray(qp.jacobian)
        for j, pr in self._active.items():
            d = self._direction(jac, j, lower, upper, pr.zero_column, status)
            if d is not None:
                out = out + self._fit_in_box(out, d * (pr.sign * self.config.speed), lower, upper)
        return out

    def finish(self, t_known: float, status: Sequence[str],
               excited: Sequence[bool] | NDArray[np.bool_] | None = None) -> None:
        """End the probes whose joint is now resolved, or that have run ``duration``; ``excited``
        (n,) whether each joint's estimate was excited this tick (the watch policy's clock)."""
        watch = self.config.watch_s is not None
        if excited is not None:
            for j in range(self.n):
                if excited[j]:
                    self._last_excited[j] = t_known
                    self._run[j] += 1
                else:
                    self._run[j] = 0
        for j in list(self._active):
            pr = self._active[j]
            timeout = t_known - pr.start_s >= self.config.duration - 1e-12
            if status[j] == "pending":  # faulty, neither locked nor known yet (FaultObserver): go on
                if not timeout:
                    continue
                pr.end_s, pr.outcome = t_known, "unresolved"
            elif status[j] == "faulty" or (not watch and status[j] != "unexcited"):
                pr.end_s, pr.outcome = t_known, status[j]
            elif watch and self._run[j] >= self.config.confirm and status[j] == "healthy":
                pr.end_s, pr.outcome = t_known, "healthy"
            elif timeout:
                pr.end_s, pr.outcome = t_known, "unresolved"
            else:
                continue
            del self._active[j]

    def report(self, names: Sequence[str]) -> list[dict[str, Any]]:
        """The probes of the run (JSON-serialisable)."""
        return [
            {"joint": names[p.joint], "start_s": round(p.start_s, 12),
             "end_s": None if p.end_s is None else round(p.end_s, 12), "outcome": p.outcome,
             "kind": "zero-column" if p.zero_column else "null-space"}
            for p in self.probes
        ]

    def _start(self, t: float, qp: FaultSetQP, status: Sequence[str]) -> None:
        jac = np.asarray(qp.jacobian)
        lower, upper = np.asarray(qp.lower), np.asarray(qp.upper)
        free = lower < upper
        scale = max(1.0, float(np.abs(jac).max()))
        busy_nullspace = any(not p.zero_column for p in self._active.values())
        watch = self.config.watch_s
        for j in range(self.n):
            if j in self._active or j not in self._allowed or not free[j]:
                continue
            if watch is None:
                if j in self._tried or status[j] != "unexcited":
                    continue
            elif status[j] == "faulty" or (j in self._last_excited and t - self._last_excited[j] < watch - 1e-12):
                continue
            zero = float(np.abs(jac[:, j]).max()) <= 1e-12 * scale
            if not zero and (busy_nullspace or self._direction(jac, j, lower, upper, False, status) is None):
                continue  # one null-space probe at a time, and only where the EE can stay put
            sign = self._sign.get(j, 1.0)
            self._sign[j] = -sign  # alternate: successive probes do not make the joint drift
            pr = Probe(j, t, zero, sign=sign)
            self._active[j] = pr
            self._tried.add(j)
            self.probes.append(pr)
            busy_nullspace = busy_nullspace or not zero

    def _direction(
        self, jac: Array, j: int, lower: Array, upper: Array, zero_column: bool, status: Sequence[str]
    ) -> Array | None:
        """Direction ``d`` (n,) [-] with ``d[j] = 1`` and ``J d = 0``: ``e_j`` for a zero Jacobian
        column, else ``e_j`` projected onto the null space of ``J`` restricted to joint j and the
        free joints known healthy (no joint above 4); ``None`` when joint j cannot move without
        moving the end effector."""
        if zero_column:
            d = np.zeros(self.n)
            d[j] = 1.0
            return d
        use = [i for i in range(self.n) if (i == j) or (status[i] == "healthy" and lower[i] < upper[i])]
        sub = jac[:, use]
        e = np.zeros(len(use))
        pos = use.index(j)
        e[pos] = 1.0
        d_sub = e - np.linalg.pinv(sub) @ (sub @ e)
        if d_sub[pos] < 1e-3:
            return None
        d_sub = d_sub / d_sub[pos]
        peak = float(np.abs(d_sub).max())
        if peak > 4.0:
            d_sub = d_sub * (4.0 / peak)
        d = np.zeros(self.n)
        d[use] = d_sub
        return d

    @staticmethod
    def _fit_in_box(command: Array, delta: Array, lower: Array, upper: Array) -> Array:
        """``a * delta`` with the largest ``a`` in [0, 1] (trying both signs of ``delta``) that
        keeps ``command + a * delta`` inside ``[lower, upper]``."""
        best = np.zeros_like(delta)
        best_a = 0.0
        for sgn in (1.0, -1.0):
            d = sgn * delta
            a = 1.0
            for i in np.flatnonzero(d):
                room = (upper[i] - command[i]) if d[i] > 0 else (lower[i] - command[i])
                a = min(a, max(0.0, room / d[i]))
            if a > best_a + 1e-12:
                best_a, best = a, a * d
        return best
