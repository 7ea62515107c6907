"""The MuJoCo plant's per-tick arithmetic on seven-element arrays, compiled (numpy's per-call cost
would be several times the physics step's): the drives' delay line, references and controls
(:func:`drive_tick`), and the encoder readings (:func:`sense_tick`). The maths is in
:mod:`ftik.physics.plant`; the constants of a run are one :class:`DriveConstants`."""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


#: Rows of :attr:`DriveConstants.joints` (per joint) ...
KP, KD, DAMPING, FRICTION, QD_MAX = range(5)
#: ... of :attr:`DriveConstants.phases` (per physics substep) ...
T_MID, E_MID, C_MID = range(3)
#: ... and of :attr:`DriveConstants.scalars`.
FRICTION_EPS, LAG, DT, E_END, C_END = range(5)
#: Rows of the drives' state (4, n) that :func:`drive_tick` reads and updates: the reference
#: filter's position [rad] and velocity [rad/s], the factor on the delayed command, and the
#: velocity a non-linear fault made of it [rad/s] (used instead when asked).
Q_F, V_F, SCALE, OVERRIDE = range(4)


class DriveConstants(NamedTuple):
    """What the drives keep fixed during a run, in three arrays whose rows the constants above
    name (three arguments for the compiled tick instead of thirteen: a call's cost grows with them):

    - ``joints`` (5, n): ``KP`` position gains [N m/rad], ``KD`` velocity gains [N m s/rad],
      ``DAMPING`` viscous damping fed forward [N m s/rad] and ``FRICTION`` Coulomb friction fed
      forward [N m] (the model's times the compensation), ``QD_MAX`` the velocity limits the
      reference is clipped to [rad/s];
    - ``phases`` (3, nsub): ``T_MID`` the physics substeps' mid-times from the tick's start [s],
      ``E_MID`` and ``C_MID`` ``exp(-t/lag)`` and ``lag (1 - exp(-t/lag))`` there (0 without a
      filter);
    - ``scalars`` (5,): ``FRICTION_EPS`` the velocity scale of the Coulomb feed-forward,
      ``F tanh(v / eps)`` [rad/s], ``LAG`` the command-filter time constant [s] (0: none), ``DT``
      the control period [s], ``E_END``, ``C_END`` the two factors at ``DT``.
    """

    joints: Array
    phases: Array
    scalars: Array


@nb.njit(cache=True, nogil=True)
def drive_tick(
    joints: Array,
    phases: Array,
    scalars: Array,
    state: Array,
    queue: Array,
    slot: int,
    command: Array,
    use_override: bool,
    q: Array,
    mass: Array,
    ctrl: Array,
) -> int:  # pragma: no cover - compiled
    """One tick of the drives (``joints``, ``phases``, ``scalars``: a :class:`DriveConstants`;
    ``state`` (4, n): rows ``Q_F``, ``V_F``, ``SCALE``, ``OVERRIDE``): ``command`` (n,) [rad/s]
    into the delay line ``queue`` (delay + 1, n) at ``slot``; the command leaving it times
    ``SCALE`` (or ``OVERRIDE``, already mapped by the faults, when ``use_override``), clipped to
    ``±QD_MAX``, is the held velocity ``a`` of the tick; fills ``ctrl`` (nsub, n) with the servo
    actuators' controls at each substep and moves the reference filter state ``q_f = Q_F`` [rad],
    ``v_f = V_F`` [rad/s] to the tick's end. Returns the next slot.

    Following-error limit: the reference first waits for a joint ``q`` (n,) [rad] that has fallen
    behind it, in the direction it moves, by more than ``(QD_MAX - |v_f|) / K`` (``K = KP / KD``,
    the position gain; at least 1 % of ``QD_MAX / K``), so that reference velocity and catching up
    together ask about the velocity limit at most (a saturated drive would otherwise overshoot its
    speed limit; a real one stops on a following error).

    Reference (first-order filter of ``a`` from ``q_f``, ``v_f``, at time ``t``): velocity
    ``a + (v_f - a) e``, position ``q_f + a t + (v_f - a) c``, acceleration
    ``-(v_f - a) e / lag``. The actuator force is ``kp (ctrl - q) - kd qd``, so
    ``ctrl = pos + (kd vel + ff) / kp`` gives ``kp (pos - q) + kd (vel - qd) + ff`` with the
    feed-forward ``ff = M acc + damping vel + friction tanh(vel / eps)`` (``mass`` (n, n) the
    joint-space inertia at the tick's start).
    """
    n = command.shape[0]
    q_f, v_f = state[Q_F], state[V_F]
    for j in range(n):
        queue[slot, j] = command[j]
        vmax = joints[QD_MAX, j]
        lag_max = max(vmax - abs(v_f[j]), 0.01 * vmax) * joints[KD, j] / joints[KP, j]
        if v_f[j] >= 0.0 and q_f[j] - q[j] > lag_max:  # ahead of the joint in its direction: wait
            q_f[j] = q[j] + lag_max
        elif v_f[j] <= 0.0 and q[j] - q_f[j] > lag_max:
            q_f[j] = q[j] - lag_max
    nxt = (slot + 1) % queue.shape[0]
    a = np.empty(n)
    for j in range(n):
        x = state[OVERRIDE, j] if use_override else queue[nxt, j] * state[SCALE, j]
        a[j] = min(max(x, -joints[QD_MAX, j]), joints[QD_MAX, j])
    acc = np.empty(n)
    vel = np.empty(n)
    lag, eps = scalars[LAG], scalars[FRICTION_EPS]
    for s in range(ctrl.shape[0]):
        e, cc, t = phases[E_MID, s], phases[C_MID, s], phases[T_MID, s]
        for j in range(n):
            dv = v_f[j] - a[j]
            vel[j] = a[j] + dv * e
            acc[j] = -dv * e / lag if lag > 0.0 else 0.0
        for j in range(n):
            tau = 0.0
            for k in range(n):
                tau += mass[j, k] * acc[k]
            tau += joints[DAMPING, j] * vel[j] + joints[FRICTION, j] * np.tanh(vel[j] / eps)
            pos = q_f[j] + a[j] * t + (v_f[j] - a[j]) * cc
            ctrl[s, j] = pos + (joints[KD, j] * vel[j] + tau) / joints[KP, j]
    dt, e_end, c_end = scalars[DT], scalars[E_END], scalars[C_END]
    for j in range(n):
        dv = v_f[j] - a[j]
        q_f[j] += a[j] * dt + dv * c_end
        v_f[j] = a[j] + dv * e_end
    return nxt


@nb.njit(cache=True, nogil=True)
def sense_tick(
    qpos: Array,
    q: Array,
    normal: Array,
    noise: float,
    resolution: float,
    previous: Array,
    dt: float,
    out: Array,
) -> None:  # pragma: no cover - compiled
    """After the physics steps of a tick from angles ``q`` (n,) [rad], the rows of ``out`` (4, n):
    ``q_next`` = ``qpos``; ``actual`` = the mean velocity ``(q_next - q) / dt`` [rad/s];
    ``reading`` = the encoder's ``q_next + noise * normal`` rounded to ``resolution`` [rad] (0: not
    rounded); ``measured`` = ``(reading - previous) / dt`` [rad/s], the velocity a controller
    derives from its readings."""
    for j in range(q.shape[0]):
        x = qpos[j]
        out[0, j] = x
        out[1, j] = (x - q[j]) / dt
        r = x + noise * normal[j]
        if resolution > 0.0:
            r = np.round(r / resolution) * resolution
        out[2, j] = r
        out[3, j] = (r - previous[j]) / dt
