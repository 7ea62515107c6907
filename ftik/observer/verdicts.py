r"""Fault detection (Algorithm 1 of Li et al. 2020, with statuses): from an effectiveness estimate
and its excitation to a per-joint verdict ``unexcited`` / ``healthy`` / ``faulty``.

Per joint a raw reading each tick: ``faulty`` when :math:`\hat\sigma_i <` ``fault_threshold``,
``healthy`` when :math:`\hat\sigma_i >` ``healthy_threshold`` *and* the joint is excited, nothing
in between (hysteresis). Either reading needs excitation (the estimator says when, see
:mod:`ftik.observer.estimators`). A verdict changes once the same reading holds for ``confirm``
consecutive ticks. ``unexcited`` joints (command too small to tell) become ``healthy`` or
``faulty``; ``healthy`` joints can become ``faulty``; ``faulty`` is final (the QP locks the joint,
so it is never commanded again). A ``healthy`` joint that then goes quiet for ``stale_s`` (5 s)
lapses back to ``unexcited``: a lock while it is quiet cannot be seen, so "healthy" would be a
claim about the past (``first_excited`` and the verdict ``history`` say when it was seen).

Times: the caller passes the instant the tick's measurement is physically known (``t + dt`` for
the measurement of ``[t, t + dt]``); verdicts, first excitation and detection are stamped with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .._validate import positive
from ..exceptions import InvalidInput
from ._checks import count

Status = Literal["unexcited", "healthy", "faulty"]

#: Joint statuses, and the codes recorded in the ``status{i}`` columns.
STATUS_CODES: dict[str, float] = {"unexcited": 0.0, "healthy": 1.0, "faulty": 2.0}


@dataclass(frozen=True)
class VerdictConfig:
    """Parameters of the verdict machine.

    Attributes:
        fault_threshold: A reading below this is ``faulty`` [-], in (0, 1).
        healthy_threshold: A reading above this (and excited) is ``healthy`` [-], in
            (fault_threshold, 1).
        confirm: Consecutive ticks a reading must hold before the verdict changes, >= 1.
        stale_s: A ``healthy`` verdict lapses back to ``unexcited`` after the joint has gone this
            long without excitation [s], > 0 (a joint that locks while quiet must not stay
            "healthy" on the strength of old evidence); ``None`` keeps it for good.
        sure_z: A joint whose refined estimate lies more than ``sure_z`` standard deviations
            below ``fault_threshold`` (and whose windowed estimate is excited) is ``faulty`` at
            once, without ``confirm`` [-], > 0
            (:meth:`VerdictMachine.update`'s ``sure``; the least-squares observer's refined
            estimate restarts within a tick or two of a lock, so this cuts the ~17 ms of
            window fill + confirm to ~3 ms); ``None`` for the confirmed path only.

    Raises:
        InvalidInput: any parameter out of range.
    """

    fault_threshold: float = 0.7
    healthy_threshold: float = 0.85
    confirm: int = 10
    stale_s: float | None = 5.0
    sure_z: float | None = 6.0

    def __post_init__(self) -> None:
        fault = positive(self.fault_threshold, "fault_threshold")
        healthy = positive(self.healthy_threshold, "healthy_threshold")
        if not fault < healthy < 1.0:
            raise InvalidInput(
                "need 0 < fault_threshold < healthy_threshold < 1, "
                f"got {self.fault_threshold!r}, {self.healthy_threshold!r}"
            )
        object.__setattr__(self, "fault_threshold", fault)
        object.__setattr__(self, "healthy_threshold", healthy)
        object.__setattr__(self, "confirm", count(self.confirm, "confirm", 1))
        if self.stale_s is not None:
            object.__setattr__(self, "stale_s", positive(self.stale_s, "stale_s"))
        if self.sure_z is not None:
            object.__setattr__(self, "sure_z", positive(self.sure_z, "sure_z"))


class VerdictMachine:
    """Per-joint statuses from an estimate and its excitation, tick by tick.

    Attributes (after :meth:`reset`):
        status: Current status per joint.
        history: Per joint, the ``(time [s], status)`` changes, starting with ``(0, "unexcited")``.
        detection_time: {joint index: time first judged faulty [s]}.
        first_excited: {joint index: time first excited [s]}.
    """

    def __init__(self, config: VerdictConfig | None = None) -> None:
        self.config = VerdictConfig() if config is None else config
        if not isinstance(self.config, VerdictConfig):
            raise InvalidInput(f"config must be a VerdictConfig, got {config!r}")
        self.reset(0)

    def reset(self, n: int) -> None:
        """Start a run with ``n`` joints, all ``unexcited``."""
        self.n = n
        self.status: list[Status] = ["unexcited"] * n
        self.history: list[list[tuple[float, Status]]] = [[(0.0, "unexcited")] for _ in range(n)]
        self.detection_time: dict[int, float] = {}
        self.first_excited: dict[int, float] = {}
        self._last_excited: dict[int, float] = {}
        self._cand: list[Status | None] = [None] * n
        self._cand_count = [0] * n
        self._run = [0] * n  # consecutive excited ticks

    def update(self, t_known: float, sigma: NDArray[np.float64], excited: NDArray[np.bool_],
               sure: NDArray[np.bool_] | None = None) -> None:
        """One tick: ``sigma`` (n,) the deciding estimate [-], ``excited`` (n,) whether it is backed
        by excitation, both as known at ``t_known`` [s]; ``sure`` (n,) joints whose evidence of a
        fault is conclusive (``faulty`` now, no ``confirm``, once also ``excited`` for 2 ticks
        in a row: every reading needs current excitation). Detection times are kept rounded to 1e-12 s."""
        cfg = self.config
        fault_thr, healthy_thr, confirm, stale_s = (
            cfg.fault_threshold, cfg.healthy_threshold, cfg.confirm, cfg.stale_s
        )
        status, history = self.status, self.history
        # Python scalars: indexing numpy arrays element by element costs more than this loop's work
        sigma_l: list[float] = np.asarray(sigma, dtype=np.float64).tolist()
        excited_l: list[bool] = np.asarray(excited, dtype=np.bool_).tolist()
        sure_l: list[bool] | None = None if sure is None else np.asarray(sure, dtype=np.bool_).tolist()
        for i in range(self.n):
            excited_i = excited_l[i]
            self._run[i] = self._run[i] + 1 if excited_i else 0
            if excited_i:
                self._last_excited[i] = t_known
                if i not in self.first_excited:
                    self.first_excited[i] = t_known
            elif (stale_s is not None and status[i] == "healthy"
                  and t_known - self._last_excited.get(i, 0.0) > stale_s):
                status[i] = "unexcited"  # old evidence no longer says anything about now
                history[i].append((t_known, "unexcited"))
            s = sigma_l[i]
            reading: Status | None
            if not excited_i:
                reading = None
            elif s < fault_thr:
                reading = "faulty"
            elif s > healthy_thr:
                reading = "healthy"
            else:
                reading = None
            if reading is not None and reading == self._cand[i]:
                self._cand_count[i] += 1
            else:
                self._cand[i], self._cand_count[i] = reading, (1 if reading is not None else 0)
            cur = status[i]
            if sure_l is not None and sure_l[i] and self._run[i] >= 2 and cur != "faulty":
                status[i] = "faulty"
                history[i].append((t_known, "faulty"))
                self.detection_time[i] = round(t_known, 12)
                continue
            if reading is None or reading == cur or cur == "faulty" or self._cand_count[i] < confirm:
                continue
            status[i] = reading
            history[i].append((t_known, reading))
            if reading == "faulty":
                self.detection_time[i] = round(t_known, 12)

    def faulty_joints(self) -> list[int]:
        """0-based indices of the joints judged faulty so far."""
        return [i for i, s in enumerate(self.status) if s == "faulty"]
