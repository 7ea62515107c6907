r"""Joint fault observer (13), fault detection (Algorithm 1) with statuses, and active probing.

Two estimators of the per-joint effectiveness :math:`\sigma_i` (1 healthy, 0 locked) run side by
side at every control tick; ``method`` chooses which one decides the verdicts.

``"paper"`` — the observer (13) of Li et al. 2020 with the signs of SPEC §5:

.. math::

    \epsilon \dot w      &= \operatorname{diag}(\hat\sigma)\, g - k_1 (w - \dot\theta)  \\
    \epsilon \dot{\hat\sigma} &= -k_2\, g \odot (w - \dot\theta)

with ``w`` (n,) the estimated joint velocity [rad/s], :math:`\dot\theta` the measured one and
``g`` the commanded acceleration direction, the bracket of (10)/(12)–(13),
:math:`g = -w + P_\Omega(w - k w - J^T\lambda)`. The controller here is an exact QP solver
rather than the PDNN, and its optimum is :math:`u = P_\Omega(-J^T\lambda)` with
:math:`\lambda` the QP multiplier (SPEC §4); so with :math:`-J^T\lambda = u_{cmd}` the bracket
becomes :math:`g = -w + P_\Omega(u_{cmd} + (1 - k) w)`, which for the paper's ``k = 1`` is exactly
:math:`g = u_{cmd} - w` (``bracket="command"``, the default). SPEC §5 measured that this works,
whereas ``g = u_cmd`` flags every moving healthy joint within 0.1 s. The literal bracket with the
tracking error in place of :math:`\lambda` (``bracket="error"``,
:math:`\lambda = (r - r_d)/\epsilon`, SPEC §3) is offered for comparison only: with a controller
that keeps ``|r - r_d|`` at 1e-8 m it carries no information about the command.

With :math:`e = \dot\theta - w` and :math:`\tilde\sigma = \sigma - \hat\sigma`, and a plant
obeying the paper's model (12) :math:`\epsilon\ddot\theta = \operatorname{diag}(\sigma) g`, the
Lyapunov function :math:`V = |e|^2/2 + |\tilde\sigma|^2/(2 k_2)` (proof of Theorem 2) has
:math:`\epsilon\dot V = -k_1 |e|^2`: from (12)–(13) the error obeys
:math:`\epsilon\dot e = \operatorname{diag}(\tilde\sigma) g - k_1 e`, and the cross term
:math:`e^T\operatorname{diag}(\tilde\sigma) g` cancels only with the :math:`\hat\sigma` law above.
The paper's distance system (15) has the opposite sign on its :math:`\tilde\Lambda` term, and
its :math:`\hat\Lambda` law ((13), (16)) is the one that cancels against that (wrong) (15); with
the paper's own law :math:`V` grows (tests/test_observer.py shows both).

Integration: :math:`\epsilon = 10^{-4}` s against a 1 ms tick makes forward Euler unstable (step
factor :math:`1 - \Delta t\, k_1/\epsilon = -99`). :func:`paper_observer_step` takes one
backward-Euler step per tick (or ``substeps`` of them), solved per joint by Newton's method on
the 2×2 system in :math:`(w^+, \hat\sigma^+)` with the measurement held over the tick.
Backward Euler keeps the Lyapunov decrease exactly in discrete time: for the error system,
:math:`V^+ - V = -h k_1 |e^+|^2 - |e^+ - e|^2/2 - |\tilde\sigma^+ - \tilde\sigma|^2/(2k_2) \le 0`
with :math:`h = \Delta t/\epsilon` (tests/test_observer.py checks this, and that the flipped sign
breaks it).

``"lsq"`` — a windowed least-squares estimate (SPEC §5) of the plant model
:math:`\dot\theta_i = \sigma_i u_i`:

.. math:: \hat\sigma_i = \frac{\sum_{w} u_i \dot\theta_i}{\sum_{w} u_i^2}

over the last ``window`` ticks, gated by :math:`\sum_w u_i^2 \ge (c\, \nu)^2` with ``noise``
:math:`\nu` [rad/s] the measurement-noise level and ``c = gate`` (12): for white noise the
estimate's standard deviation is :math:`\nu / \sqrt{\sum u_i^2} \le 1/c`, so a gated estimate is
good to 1/12 and an ungated joint is ``unexcited``. Unlike (13) it estimates a partial loss of
effectiveness (the paper's observer reads a 50 % loss as a lock) and its detection delay does
not grow like :math:`1/u^2`.

Detection (Algorithm 1, with statuses). Per joint a raw reading each tick: ``faulty`` when
:math:`\hat\sigma_i <` ``fault_threshold``, ``healthy`` when :math:`\hat\sigma_i >`
``healthy_threshold`` *and* the joint is excited, nothing in between (hysteresis). A verdict
changes once the same reading holds for ``confirm`` consecutive ticks. ``unexcited`` joints
(command too small to tell) become ``healthy`` or ``faulty``; ``healthy`` joints can become
``faulty``; ``faulty`` is final (the QP locks the joint, so it is never commanded again). A
``healthy`` joint that then goes quiet for ``stale_s`` (5 s) lapses back to ``unexcited``: a
lock while it is quiet cannot be seen, so "healthy" would be a claim about the past
(``first_excited_s`` and the verdict history in the report say when it was seen). Either reading needs excitation: for
``"lsq"`` the gate; for ``"paper"`` the evidence
:math:`E_i = \frac{k_2}{k_1 \epsilon}\int u_i^2\,dt` (forgetting time ``memory_s``) above
``2 ln(1/fault_threshold)``: :math:`E_i` is the log-decay (13) would have imposed on
:math:`\hat\sigma_i` by now had the joint been locked (quasi-steady, for a locked joint
:math:`\epsilon\dot{\hat\sigma} \approx -k_2 k_1 \hat\sigma u^2/(k_1+\hat\sigma)^2`).

Why ``"lsq"`` decides by default (measured on the paper's circle, benchmarks/observer_study.py):
both detect a lock of a well-commanded joint in 12–40 ms, but (13) needs time
:math:`\propto k_1\epsilon/(k_2 u^2)` (joint 5 at 3.7 mrad/s: 3.2 s to cross 0.7, 7.5 s to 0.5,
against 15 ms), reads a partial loss of effectiveness as a lock, and under measurement noise
:math:`\nu` its healthy estimates drift down at :math:`\approx k_2\nu^2/(k_1\epsilon)`
(1e-3 rad/s: 0.0093/s, a false alarm at 0.7 after ~38 s). Detection speed and noise drift both
scale with :math:`k_2/k_1`, so the gains cannot buy one without the other. The paper's estimate
is still computed and recorded (``paper_sigma{i}`` columns, ``sigma_final_paper``). One more
artefact of (13) with this plant: the actual velocity jumps with each new command instead of
following :math:`\epsilon\ddot\theta = \sigma g`, which raises a healthy joint's
:math:`\hat\sigma` by about :math:`h k_2 (\Delta u / (1 + h\hat\sigma + h k_1))^2` per jump:
negligible for smooth commands (1e-4 over a run), large when a fallback makes the command chatter.

A verdict reached in :meth:`FaultObserver.update` at tick time ``t`` uses the measurement of the
interval ``[t, t + dt]``; its time is recorded as ``t + dt``, the instant it is physically known,
and :func:`ftik.simulate` locks the joint from tick ``t + dt`` on.

Probing (``probe=True``): a joint still ``unexcited`` ``probe_delay`` seconds into the run gets a
small motion that leaves the end effector where it is. A joint whose Jacobian column is zero
(iiwa joint 7, the end effector lies on its axis) just gets ``probe_speed``; any other joint gets
:math:`e_j` projected onto the null space of ``J`` restricted to the probed joint and the joints
known healthy, scaled so that the probed joint moves at ``probe_speed`` (and no joint faster
than ``4 probe_speed``), then shortened to stay inside the box. A probe lasts until the joint's
status is known or ``probe_duration`` has passed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._validate import non_negative, positive
from ..exceptions import InvalidInput
from ..qp import FaultSetQP
from ..robot import Robot

Array = NDArray[np.float64]

#: Joint statuses, and the codes recorded in the ``status{i}`` columns.
STATUS_CODES = {"unexcited": 0.0, "healthy": 1.0, "faulty": 2.0}

Method = Literal["paper", "lsq"]
Bracket = Literal["command", "error"]


def _bracket(w: Array, base: Array, k: float, lower: Array, upper: Array) -> tuple[Array, Array]:
    r"""``g(w) = -w + P_Omega(base + (1 - k) w)`` and its derivative ``dg/dw`` (elementwise)."""
    arg = base + (1.0 - k) * w
    inside = (arg > lower) & (arg < upper)
    g = -w + np.minimum(np.maximum(arg, lower), upper)
    dg = np.where(inside, -k, -1.0)
    return g, dg


def paper_observer_step(
    w: Array,
    sigma: Array,
    measured: Array,
    base: Array,
    lower: Array,
    upper: Array,
    h: float,
    k: float = 1.0,
    k1: float = 10.0,
    k2: float = 10.0,
    *,
    sigma_sign: float = 1.0,
    tol: float = 1e-14,
    max_iter: int = 50,
) -> tuple[Array, Array, Array]:
    r"""One backward-Euler step of the observer (13) (SPEC §5 signs), solved per joint.

    Solves, for every joint independently (all arrays shape (n,)),

    .. math::

        w^+ &= w + h\,[\hat\sigma^+ g(w^+) - k_1 (w^+ - \dot\theta)] \\
        \hat\sigma^+ &= \hat\sigma - s\, h\, k_2\, g(w^+) (w^+ - \dot\theta)

    with :math:`g(w) = -w + P_\Omega(b + (1-k) w)` (``b = base``; ``b = u_cmd`` gives the
    paper's bracket with the controller's multiplier, see the module doc), :math:`h = \Delta t/
    \epsilon` and ``s = sigma_sign`` (+1 is the law whose Lyapunov function decreases; -1 exists
    only so that tests can show the other sign fails).

    Args:
        w: Estimated joint velocity at the start of the step [rad/s].
        sigma: Estimated effectiveness at the start of the step [-].
        measured: Measured joint velocity over the step [rad/s].
        base: ``b`` of the bracket [rad/s] (the command, or ``-J^T lambda``).
        lower, upper: The box Omega [rad/s].
        h: Step in units of eps, ``dt / eps`` [-], > 0.
        k, k1, k2: Gains of (13) [-].
        sigma_sign: Sign of the sigma law (+1 correct).
        tol: Newton stopping tolerance on the update.
        max_iter: Newton iteration cap.

    Returns:
        ``(w_new, sigma_new, g_new)``, each (n,): the new state and the bracket at ``w_new``.
    """
    y = measured
    # Initial guess: the exact solution with sigma frozen (linear in w when k = 1).
    g0, _ = _bracket(w, base, k, lower, upper)
    w1 = (w + h * sigma * (g0 + w) + h * k1 * y) / (1.0 + h * sigma + h * k1)
    g1, _ = _bracket(w1, base, k, lower, upper)
    s1 = sigma - sigma_sign * h * k2 * g1 * (w1 - y)
    for _ in range(max_iter):
        g1, dg = _bracket(w1, base, k, lower, upper)
        r1 = w1 - w - h * (s1 * g1 - k1 * (w1 - y))
        r2 = s1 - sigma + sigma_sign * h * k2 * g1 * (w1 - y)
        a11 = 1.0 - h * (s1 * dg - k1)
        a12 = -h * g1
        a21 = sigma_sign * h * k2 * (dg * (w1 - y) + g1)
        a22 = 1.0
        det = a11 * a22 - a12 * a21
        dw = (r1 * a22 - a12 * r2) / det
        ds = (a11 * r2 - a21 * r1) / det
        w1 = w1 - dw
        s1 = s1 - ds
        if float(np.max(np.abs(dw) / (1.0 + np.abs(w1)))) < tol and float(np.max(np.abs(ds))) < tol:
            break
    g1, _ = _bracket(w1, base, k, lower, upper)
    return w1, s1, g1


@dataclass
class _Probe:
    joint: int
    start_s: float
    zero_column: bool
    end_s: float | None = None
    outcome: str = "running"




def _count(value: int, name: str, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < least:
        raise InvalidInput(f"{name} must be an integer >= {least}, got {value!r}")
    return int(value)


class FaultObserver:
    """Fault observer for :func:`ftik.simulate` (implements :class:`ftik.simulate.Observer`).

    Args:
        method: Which estimate decides the verdicts: ``"lsq"`` (default; windowed least squares)
            or ``"paper"`` (the observer (13)). Both are computed and recorded either way.
        eps: Time scale of (13) [s], > 0 (paper: 1e-4).
        k: Gain inside the bracket [-], > 0 (paper: 1).
        k1: Velocity-error gain of (13) [-], > 0 (paper: 10).
        k2: Effectiveness-adaptation gain of (13) [-], > 0 (paper: 10).
        substeps: Backward-Euler steps of (13) per control tick, >= 1 (1: error in sigma against
            RK4 about 0.0016 for a locked joint commanded at 25 mrad/s, 0.007 at 50 mrad/s; it
            scales like 1/substeps).
        bracket: ``"command"`` (``g = -w + P_Omega(u_cmd + (1-k) w)``, = ``u_cmd - w`` for k = 1)
            or ``"error"`` (the literal bracket with ``lambda = (r - r_d)/eps``).
        window: Least-squares window [ticks], >= 2 (SPEC: 20).
        noise: Assumed measurement-noise level of the joint velocity [rad/s], > 0; scales the
            excitation gate ``sum(u^2) >= (gate * noise)^2``.
        gate: Gate factor ``c`` [-], > 0 (SPEC: 12; sigma is then known to about 1/c).
        fault_threshold: A reading below this is ``faulty`` [-], in (0, 1).
        healthy_threshold: A reading above this (and excited) is ``healthy`` [-], in
            (fault_threshold, 1).
        confirm: Consecutive ticks a reading must hold before the verdict changes, >= 1.
        memory_s: Forgetting time of the paper method's excitation evidence [s], > 0.
        stale_s: A ``healthy`` verdict lapses back to ``unexcited`` after the joint has gone this
            long without excitation [s], > 0 (a joint that locks while quiet must not stay
            "healthy" on the strength of old evidence); ``None`` keeps it for good.
        probe: Probe unexcited joints with null-space motion.
        probe_speed: Probe velocity of the probed joint [rad/s], > 0.
        probe_duration: Longest probe of one joint [s], > 0.
        probe_delay: Probe only joints still unexcited this long into the run [s], >= 0.
        probe_joints: Joints that may be probed (names or 0-based indices); ``None`` = all.
        measurement_noise: Standard deviation of white Gaussian noise added to the measured
            joint velocity before the observer sees it [rad/s], >= 0 (studies; 0 = exact).
        rng: Seed or generator of that noise.

    Raises:
        InvalidInput: any parameter out of range.
    """

    def __init__(
        self,
        method: Method = "lsq",
        *,
        eps: float = 1e-4,
        k: float = 1.0,
        k1: float = 10.0,
        k2: float = 10.0,
        substeps: int = 1,
        bracket: Bracket = "command",
        window: int = 20,
        noise: float = 1e-3,
        gate: float = 12.0,
        fault_threshold: float = 0.7,
        healthy_threshold: float = 0.85,
        confirm: int = 10,
        memory_s: float = 10.0,
        stale_s: float | None = 5.0,
        probe: bool = False,
        probe_speed: float = 0.05,
        probe_duration: float = 0.2,
        probe_delay: float = 0.1,
        probe_joints: Sequence[int | str] | None = None,
        measurement_noise: float = 0.0,
        rng: int | np.random.Generator | None = None,
    ) -> None:
        if method not in ("paper", "lsq"):
            raise InvalidInput(f"method must be 'paper' or 'lsq', got {method!r}")
        if bracket not in ("command", "error"):
            raise InvalidInput(f"bracket must be 'command' or 'error', got {bracket!r}")
        self.method: Method = method
        self.bracket: Bracket = bracket
        self.eps = positive(eps, "eps")
        self.k = positive(k, "k")
        self.k1 = positive(k1, "k1")
        self.k2 = positive(k2, "k2")
        self.substeps = _count(substeps, "substeps", 1)
        self.window = _count(window, "window", 2)
        self.noise = positive(noise, "noise")
        self.gate = positive(gate, "gate")
        self.fault_threshold = positive(fault_threshold, "fault_threshold")
        self.healthy_threshold = positive(healthy_threshold, "healthy_threshold")
        if not self.fault_threshold < self.healthy_threshold < 1.0:
            raise InvalidInput(
                "need 0 < fault_threshold < healthy_threshold < 1, "
                f"got {fault_threshold!r}, {healthy_threshold!r}"
            )
        self.confirm = _count(confirm, "confirm", 1)
        self.memory_s = positive(memory_s, "memory_s")
        self.stale_s = None if stale_s is None else positive(stale_s, "stale_s")
        self.probe_enabled = bool(probe)
        self.probe_speed = positive(probe_speed, "probe_speed")
        self.probe_duration = positive(probe_duration, "probe_duration")
        self.probe_delay = non_negative(probe_delay, "probe_delay")
        self.probe_joints = None if probe_joints is None else list(probe_joints)
        self.measurement_noise = non_negative(measurement_noise, "measurement_noise")
        if rng is not None and not isinstance(rng, (int, np.integer, np.random.Generator)):
            raise InvalidInput(f"rng must be a seed, a numpy Generator or None, got {type(rng).__name__}")
        self._rng_arg = rng
        self.n = 0

    # ----------------------------------------------------------------- protocol

    def reset(self, robot: Robot, dt: float) -> None:
        """Start a run on ``robot`` with control period ``dt`` [s]."""
        self.dt = positive(dt, "dt")
        self.robot = robot
        n = self.n = robot.nq
        self.names = list(robot.joint_names)
        self.h = self.dt / self.eps
        rng = self._rng_arg
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        # paper observer state
        self.w = np.zeros(n)
        self.sigma_paper = np.ones(n)
        self.g = np.zeros(n)
        self.evidence = np.zeros(n)
        self._forget = float(np.exp(-self.dt / self.memory_s))
        self._evidence_gain = self.k2 / (self.k1 * self.eps) * self.dt
        self._evidence_min = 2.0 * float(np.log(1.0 / self.fault_threshold))
        # least-squares state
        self._u_buf = np.zeros((self.window, n))
        self._y_buf = np.zeros((self.window, n))
        self._tick = 0
        self._gate_sq = (self.gate * self.noise) ** 2
        self.sigma_lsq = np.full(n, np.nan)
        self.excited = np.zeros(n, dtype=bool)
        # verdicts
        self.status = ["unexcited"] * n
        self._last_excited: dict[int, float] = {}
        self._cand = [""] * n
        self._cand_count = [0] * n
        self.history: list[list[tuple[float, str]]] = [[(0.0, "unexcited")] for _ in range(n)]
        self.detection_time: dict[int, float] = {}
        self.first_excited: dict[int, float] = {}
        self._y = np.zeros(n)
        self.t = 0.0
        # probing
        self.probes: list[_Probe] = []
        self._active: dict[int, _Probe] = {}
        self._tried: set[int] = set()
        allowed = range(n) if self.probe_joints is None else robot.joint_indices(self.probe_joints)
        self._probe_allowed = set(allowed)

    def update(self, t: float, qp: FaultSetQP, command: Array, measured: Array, error: Array) -> None:
        """One tick: ``command`` (n,) sent [rad/s] (probe included), ``measured`` (n,) joint
        velocity [rad/s] over ``[t, t + dt]``, ``error`` (3,) = ``r - r_d`` [m]; ``qp`` gives
        ``J`` and the box Omega."""
        self.t = t
        u = np.asarray(command, dtype=float)
        y = np.asarray(measured, dtype=float)
        if self.measurement_noise > 0.0:
            y = y + self.measurement_noise * self.rng.standard_normal(self.n)
        self._y = y
        lower, upper = np.asarray(qp.lower), np.asarray(qp.upper)
        # (13), one implicit step
        if self.bracket == "command":
            base = u
        else:
            err = np.asarray(error, dtype=float)
            jac = np.asarray(qp.jacobian)[: err.size]  # position rows (a pose task has 6)
            base = -jac.T @ (err / self.eps)
        h = self.h / self.substeps
        for _ in range(self.substeps):
            self.w, self.sigma_paper, self.g = paper_observer_step(
                self.w, self.sigma_paper, y, base, lower, upper, h, self.k, self.k1, self.k2
            )
        self.evidence = self._forget * self.evidence + self._evidence_gain * u * u
        # windowed least squares
        slot = self._tick % self.window
        self._u_buf[slot] = u
        self._y_buf[slot] = y
        self._tick += 1
        suu = np.einsum("ij,ij->j", self._u_buf, self._u_buf)
        suy = np.einsum("ij,ij->j", self._u_buf, self._y_buf)
        gated = suu >= self._gate_sq
        self.sigma_lsq = np.where(gated, suy / np.where(gated, suu, 1.0), self.sigma_lsq)
        # verdicts
        t_known = t + self.dt
        if self.method == "lsq":
            self.excited = gated
            sig = self.sigma_lsq
        else:
            self.excited = self.evidence >= self._evidence_min
            sig = self.sigma_paper
        for i in range(self.n):
            if self.excited[i]:
                self._last_excited[i] = t_known
                if i not in self.first_excited:
                    self.first_excited[i] = t_known
            elif (self.stale_s is not None and self.status[i] == "healthy"
                  and t_known - self._last_excited.get(i, 0.0) > self.stale_s):
                self.status[i] = "unexcited"  # old evidence no longer says anything about now
                self.history[i].append((t_known, "unexcited"))
            s = float(sig[i])
            if not self.excited[i]:
                reading = ""
            elif s < self.fault_threshold:
                reading = "faulty"
            elif s > self.healthy_threshold:
                reading = "healthy"
            else:
                reading = ""
            if reading and reading == self._cand[i]:
                self._cand_count[i] += 1
            else:
                self._cand[i], self._cand_count[i] = reading, (1 if reading else 0)
            cur = self.status[i]
            if not reading or reading == cur or cur == "faulty" or self._cand_count[i] < self.confirm:
                continue
            self.status[i] = reading
            self.history[i].append((t_known, reading))
            if reading == "faulty":
                self.detection_time[i] = t_known
        self._finish_probes(t_known)

    def faulty_joints(self) -> list[int]:
        """0-based indices of the joints judged faulty so far."""
        return [i for i, s in enumerate(self.status) if s == "faulty"]

    def probe(self, t: float, qp: FaultSetQP, command: Array) -> Array:
        """``command`` (n,) [rad/s] plus the probing motion of this tick (unchanged if none)."""
        if not self.probe_enabled or t < self.probe_delay - 1e-12:
            return command
        self._start_probes(t, qp)
        if not self._active:
            return command
        lower, upper = np.asarray(qp.lower), np.asarray(qp.upper)
        out = np.array(command, dtype=float)
        jac = np.asarray(qp.jacobian)
        for j, pr in self._active.items():
            d = self._probe_direction(jac, j, lower, upper, pr.zero_column)
            if d is not None:
                out = out + self._fit_in_box(out, d * self.probe_speed, lower, upper)
        return out

    def columns(self) -> dict[str, float]:
        """Per-tick values: ``sigma{i}`` (the estimate deciding the verdicts; the least-squares
        one is NaN until the joint is first excited), ``west_err{i}`` = measured - w of (13)
        [rad/s], the other estimate (``paper_sigma{i}`` or ``lsq_sigma{i}``) and ``status{i}``
        (0 unexcited, 1 healthy, 2 faulty)."""
        lsq = self.method == "lsq"
        main, other = (self.sigma_lsq, self.sigma_paper) if lsq else (self.sigma_paper, self.sigma_lsq)
        other_name = "paper_sigma" if self.method == "lsq" else "lsq_sigma"
        err = self._y - self.w
        out: dict[str, float] = {}
        for i in range(self.n):
            out[f"sigma{i + 1}"] = float(main[i])
        for i in range(self.n):
            out[f"west_err{i + 1}"] = float(err[i])
        for i in range(self.n):
            out[f"{other_name}{i + 1}"] = float(other[i])
        for i in range(self.n):
            out[f"status{i + 1}"] = STATUS_CODES[self.status[i]]
        return out

    def report(self, robot: Robot) -> dict[str, Any]:
        """End-of-run verdicts (JSON-serialisable) merged into ``Trajectory.meta``.

        Keys: ``joint_status`` {name: status}; ``detection_time_s`` {name: time first judged
        faulty [s]}; ``sigma_final`` {name: estimate of the deciding method, ``None`` if never
        estimated}; ``observer`` (method, parameters, both final estimates, verdict history,
        first-excitation times, probes).
        """
        names = list(robot.joint_names)

        def fin(a: Array) -> dict[str, float | None]:
            return {names[i]: (float(a[i]) if np.isfinite(a[i]) else None) for i in range(self.n)}

        main = self.sigma_lsq if self.method == "lsq" else self.sigma_paper
        return {
            "joint_status": {names[i]: self.status[i] for i in range(self.n)},
            "detection_time_s": {names[i]: round(t, 12) for i, t in sorted(self.detection_time.items())},
            "sigma_final": fin(main),
            "observer": {
                "method": self.method,
                "params": {
                    "eps": self.eps, "k": self.k, "k1": self.k1, "k2": self.k2, "substeps": self.substeps,
                    "bracket": self.bracket,
                    "window": self.window, "noise": self.noise, "gate": self.gate,
                    "fault_threshold": self.fault_threshold, "healthy_threshold": self.healthy_threshold,
                    "confirm": self.confirm, "memory_s": self.memory_s, "stale_s": self.stale_s,
                    "probe": self.probe_enabled,
                    "probe_speed": self.probe_speed, "probe_duration": self.probe_duration,
                    "probe_delay": self.probe_delay, "measurement_noise": self.measurement_noise,
                },
                "sigma_final_paper": fin(self.sigma_paper),
                "sigma_final_lsq": fin(self.sigma_lsq),
                "verdicts": {
                    names[i]: [[round(t, 12), s] for t, s in self.history[i]] for i in range(self.n)
                },
                "first_excited_s": {names[i]: round(t, 12) for i, t in sorted(self.first_excited.items())},
                "probes": [
                    {"joint": names[p.joint], "start_s": round(p.start_s, 12),
                     "end_s": None if p.end_s is None else round(p.end_s, 12), "outcome": p.outcome,
                     "kind": "zero-column" if p.zero_column else "null-space"}
                    for p in self.probes
                ],
            },
        }

    # ----------------------------------------------------------------- probing

    def _start_probes(self, t: float, qp: FaultSetQP) -> None:
        jac = np.asarray(qp.jacobian)
        lower, upper = np.asarray(qp.lower), np.asarray(qp.upper)
        free = lower < upper
        scale = max(1.0, float(np.abs(jac).max()))
        busy_nullspace = any(not p.zero_column for p in self._active.values())
        for j in range(self.n):
            if j in self._active or j in self._tried or j not in self._probe_allowed:
                continue
            if self.status[j] != "unexcited" or not free[j]:
                continue
            zero = float(np.abs(jac[:, j]).max()) <= 1e-12 * scale
            if not zero and (busy_nullspace or self._probe_direction(jac, j, lower, upper, False) is None):
                continue  # one null-space probe at a time, and only where the EE can stay put
            pr = _Probe(j, t, zero)
            self._active[j] = pr
            self._tried.add(j)
            self.probes.append(pr)
            busy_nullspace = busy_nullspace or not zero

    def _finish_probes(self, t_known: float) -> None:
        for j in list(self._active):
            pr = self._active[j]
            if self.status[j] != "unexcited":
                pr.end_s, pr.outcome = t_known, self.status[j]
            elif t_known - pr.start_s >= self.probe_duration - 1e-12:
                pr.end_s, pr.outcome = t_known, "unresolved"
            else:
                continue
            del self._active[j]

    def _probe_direction(
        self, jac: Array, j: int, lower: Array, upper: Array, zero_column: bool
    ) -> Array | None:
        """Direction ``d`` (n,) [-] with ``d[j] = 1`` and ``J d = 0``: ``e_j`` for a zero Jacobian
        column, else ``e_j`` projected onto the null space of ``J`` restricted to joint j and the
        free joints known healthy (no joint above 4); ``None`` when joint j cannot move without
        moving the end effector."""
        if zero_column:
            d = np.zeros(self.n)
            d[j] = 1.0
            return d
        use = [i for i in range(self.n) if (i == j) or (self.status[i] == "healthy" and lower[i] < upper[i])]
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
