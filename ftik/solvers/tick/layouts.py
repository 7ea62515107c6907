"""The three arrays a compiled tick works on, declared once (:mod:`ftik.layout`).

* :class:`Ctrl` — the controller's array (:class:`ftik.QPController`): its constants (period,
  gains, limits, the end effector's placement on its joint), what it knows about the faults,
  the per-run state of its stages (previous command, feed-forward) and the targets sampled
  ahead, one row per tick, and the collision scene it watches. Dimensions: ``n`` joints, ``m``
  task rows (3 position, 6 pose), ``rows`` target rows of ``width`` = 6 entries: the point aimed
  at (``r_d(t + dt)`` for the default secant aim, the feed-forward velocity ``v_d(t + lead)``
  with ``kp``), then ``r_d(t)``; ``p`` the tick's inequality rows: the scene's pairs, then
  ``k`` rows of Python parts; ``record`` the size of the :class:`ftik.collision.record.Scene`
  record.
* :class:`State` — the solver's persistent array (:class:`ftik.Solver`, one per QP shape): the
  held warm start, the least-squares fallback's warm state, whether the last tick was
  infeasible, and the backend's options (``k`` of them, named by the backend's
  :class:`Options` layout).
* :class:`Out` — what one tick (or one :meth:`ftik.Solver.solve`) produces, fresh every tick:
  the command, the QP it solved (a problem record, :mod:`ftik.problem`), the solution's
  residuals and codes.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from ...layout import Array, Layout, constant
from ...problem import record_size

#: ``State.BACKEND``: the backends with a compiled solve. Every one of them runs the same compiled
#: entries (:mod:`ftik.solvers.tick.template`), which branch on this code to its pieces.
PDNN_NEWTON = constant(0)
PDNN_EULER = constant(1)
EXACT_BACKEND = constant(2)
NO_BACKEND = constant(-1)


class Ctrl(Layout):
    """The controller's array (module doc)."""

    DT = (), "s", "control period"
    BETA = (), "1/s", "joint-position-limit gain of the box"
    POSE = (), "", "1: the 6-D pose task, 0: the paper's position task"
    KP = (), "1/s", "feedback gain; 0: aim each tick at the next target, (r_d(t+dt) - r)/dt"
    LAG_S = (), "s", "time constant of the joints' velocity loop inverted in the feed-forward (0: none)"
    REST_GAIN = (), "1/s", "gain of the repetitive-motion objective |u + c (q - q_rest)|^2 (0: off)"
    ACCEL = (), "", "1: intersect the box with the acceleration window around the previous command"
    JERK = (), "", "1: and with the robot's jerk window (accel_limit='robot')"
    WEAK = (), "", "1: some known joint is weakened (EFFECTIVENESS scales its limits and command)"
    Q_MIN = ("n",), "rad", "joint position lower limits"
    Q_MAX = ("n",), "rad", "joint position upper limits"
    QD_MAX = ("n",), "rad/s", "joint velocity limits"
    EE_JOINT = (), "", "Pinocchio index of the end effector's parent joint (its row of the placements)"
    EE_OFFSET = (3,), "m", "end effector's position in its parent joint's frame"
    EE_ROTATION = (3, 3), "", "end effector's orientation in its parent joint's frame"
    ORIENTATION = (3, 3), "", "desired tool orientation R_d (pose task)"
    ROW_WEIGHTS = ("m",), "", "task row weights (pose: w_p I_3, w_o I_3)"
    REST = ("n",), "rad", "rest configuration of the repetitive-motion objective"
    ACCEL_STEP = ("n",), "rad/s", "acceleration limit times dt: the window's half-width"
    CHAIN = ("n",), "", "1.0 at the joints that move the end effector (Robot.ee_chain), 0 off its chain"
    MASK = ("n",), "", "1.0 where a joint is pinned at 0: known locked, or off the end effector's chain"
    EFFECTIVENESS = ("n",), "", "known effectiveness of each joint (1 healthy)"
    DEGRADE = (), "", "1: smooth degraded mode on unreachable ticks, 0: the least-squares fallback"
    QDD_MAX = ("n",), "rad/s^2", "joint acceleration limits of the degraded mode's window"
    QDDD_MAX = ("n",), "rad/s^3", "joint jerk limits of the degraded mode's window"
    SPEED_LIMIT = (), "m/s", "degraded mode: the position correction's speed cap"
    TURN_LIMIT = (), "rad/s", "degraded mode: the orientation correction's cap (pose task)"
    APPROACH_ACCEL = (), "m/s^2", "degraded mode: the correction slows down to stop at the target (sqrt(2 a e))"
    TURN_ACCEL = (), "rad/s^2", "degraded mode: the same for the orientation (pose task)"
    DAMPING = (), "m^2/rad^2", "degraded mode: damping mu of min |u|^2 + |J u - v|^2 / mu"
    TICKS = (), "", "ticks since the run's start (the windows need one, then two, previous commands)"
    U_PREV = ("n",), "rad/s", "previous tick's planned velocity (acceleration window)"
    U_PREV2 = ("n",), "rad/s", "the one before (jerk window)"
    DEGRADED = (), "", "1: the last tick was unreachable (degraded mode)"
    RECOVER = (), "", "1: tracking again after degraded ticks, the windows kept until they stop binding"
    DLS_LAMBDA = ("m",), "", "warm start of the degraded mode's damped least squares"
    DLS_MU = ("p",), "", "its row multipliers (p: the tick's inequality rows)"
    DLS_ACTIVE = ("p",), "", "its active rows"
    FF_PREV = (3,), "m/s", "previous tick's feed-forward velocity (lag inversion; 0 at the start)"
    TARGETS = ("rows", "width"), "m, m/s", "targets sampled ahead, one row per tick"
    SCENE = ("record",), "", "the collision scene, a ftik.collision.record.Scene record (its pairs: the first rows)"
    USER_G = ("k", "n"), "", "rows G of the Python parts (ftik.parts.RowsPart), written before each tick"
    USER_H = ("k",), "", "their right-hand sides h"
    WEIGHTS = ("n",), "", "the objective's joint weights w (ftik.parts.JointWeights)"
    WEIGHTED = (), "", "1: some weight is not 1"


class State(Layout):
    """The solver's persistent array (module doc)."""

    WARM = (), "", "1: keep the multiplier as the next warm start"
    HELD_M = (), "", "rows of the held multiplier (0: none held, the next solve starts cold)"
    LAMBDA = ("m",), "", "held multiplier"
    LAMBDA_ROWS = ("p",), "", "held multipliers of the inequality rows"
    ACTIVE = ("p",), "", "held active set of the inequality rows (1 active)"
    HELD_U = (), "", "1: HELD_X holds the previous primal state (the plain network's u)"
    HELD_X = ("n",), "rad/s", "held primal state"
    STRETCH = (), "", "1: the last tick was infeasible (the fallback is tried first)"
    FB_VALID = (), "", "1: the fallback's warm state holds the last infeasible tick's"
    FB_STATUS = ("n",), "", "fallback's active set: -1 at lower, +1 at upper, 0 free"
    FB_X = ("n",), "rad/s", "fallback's stage-1 solution"
    FB_LAMBDA = ("m",), "", "fallback's stage-2 multiplier"
    FB_DLS = ("m",), "", "with rows: the damped fallback's equality multiplier"
    FB_MU = ("p",), "", "with rows: the damped fallback's row multipliers"
    FB_ACTIVE = ("p",), "", "with rows: the damped fallback's active rows"
    BACKEND = (), "", "which compiled backend this state is for (PDNN_NEWTON, PDNN_EULER, EXACT_BACKEND; -1 none)"
    OPTIONS = ("k",), "", "the backend's options, named by its Options layout"


class Out(Layout):
    """One tick's results (module doc). ``PROBLEM`` is the problem as solved (a record of
    :mod:`ftik.problem`): the box after the known faults and the acceleration window, and with
    the repetitive-motion objective the shifted problem of :mod:`ftik.solvers.tick.stages`
    (``SHIFTED`` = 1); ``TARGET``, ``LOWER``, ``UPPER`` and ``ROW_BOUND`` are the task's own,
    unshifted. Dimensions ``n``, ``m``, ``p`` (inequality rows) and ``record`` (the size of a
    problem record of those)."""

    U = ("n",), "rad/s", "planned joint velocity: the QP's solution (or the fallback motion)"
    COMMAND = ("n",), "rad/s", "command sent: U divided by the known effectiveness of weakened joints"
    DUAL = ("m",), "", "equality multiplier of the solved QP (convention of ftik.solvers.exact)"
    DUAL_ROWS = ("p",), "", "multipliers of the inequality rows (>= 0; 0 on inactive rows)"
    PROBLEM = ("record",), "", "the problem as solved, a ftik.problem.Problem record"
    TARGET = ("m",), "m/s", "task target velocity"
    LOWER = ("n",), "rad/s", "box lower bounds"
    UPPER = ("n",), "rad/s", "box upper bounds"
    ROW_BOUND = ("p",), "", "right-hand sides h of the task's rows G u <= h (unshifted)"
    SHIFT = ("n",), "rad/s", "repetitive-motion shift d = c (q - q_rest) (0 where locked)"
    FALLBACK_U = ("n",), "rad/s", "least-squares fallback motion, when computed (FALLBACK_RAN)"
    POSITION = (3,), "m", "end-effector position"
    AXES = ("n", 3), "", "joint axes in the world frame (Pinocchio's angular columns; 0 off the end effector's chain)"
    ROTATION_ERROR = (3,), "rad", "log3(R_d R^T), pose task"
    FEEDFORWARD = ("m",), "m/s", "the target's feed-forward part (the path's own velocity; 0 for the orientation)"
    ERROR = ("m",), "m", "the target's error part: r_d(t) - r, then the orientation error (weighted rows)"
    SHIFTED = (), "", "1: the QP solved is the shifted one"
    STATUS = (), "", "settled status code (ftik.solvers.tick.settle)"
    RAW = (), "", "what the backend reported, before the check (raw code)"
    ITERATIONS = (), "", "backend iterations (-1: not reported)"
    EQUALITY = (), "m/s", "max |J u - v| of U on the solved QP"
    BOUND = (), "rad/s", "bound violation of U on the solved QP"
    ROW_VIOLATION = (), "", "max(G u - h, 0) of U on the solved QP"
    CLEARANCE = (), "m", "the scene's smallest signed distance this tick (inf: no pair; >= d_i: none near)"
    CLOSEST = (), "", "the pair it is (its row; -1: no pair)"
    SHORTFALL = (), "m/s", "fallback's max |J u - v| (FALLBACK_RAN)"
    FALLBACK_RAN = (), "", "1: the fallback was computed this tick"
    CLAMPED = (), "", "joints whose box and acceleration window did not intersect"
    DEGRADED = (), "", "1: the command is the degraded mode's (the task was unreachable)"
    WARM_STARTED = (), "", "1: the backend started from the held warm start"
    EXTRAS = (4,), "", "backend-specific figures, named by the backend (e.g. pdnn's fast time)"


class Options(IntEnum):
    """Base of a backend's options: one member per option, in storage order in
    ``State.OPTIONS`` (declared ``NAME = unit, doc``; the value is the index). Compiled code
    reads ``vec(state, State.OPTIONS)[ExactOptions.TOL]``; Python packs and reads them by name
    (:meth:`pack`, :meth:`record`)."""

    unit: str
    doc: str

    def __new__(cls, unit: str = "", doc: str = "") -> Options:
        value = len(cls.__members__)
        obj = int.__new__(cls, value)
        obj._value_ = value
        obj.unit = unit
        obj.doc = doc
        return obj

    @classmethod
    def pack(cls, **values: float) -> Array:
        """The options as stored, from keyword values named like the members (lower case); every
        member must be given."""
        missing = [o.name.lower() for o in cls if o.name.lower() not in values]
        extra = sorted(set(values) - {o.name.lower() for o in cls})
        if missing or extra:
            raise TypeError(f"{cls.__name__}: missing {missing}, unknown {extra}")
        return np.array([float(values[o.name.lower()]) for o in cls])

    @classmethod
    def record(cls, packed: Array) -> dict[str, float]:
        """The stored options by name."""
        return {o.name.lower(): float(packed[o]) for o in cls}


#: Compiled-side copies of the declarations (numba reads global tuples as constants).
CTRL_TABLE = Ctrl.table()
STATE_TABLE = State.table()
OUT_TABLE = Out.table()


def out_sizes(n: int, m: int, p: int) -> dict[str, int]:
    """The dimension sizes of an :class:`Out` array for a problem of these sizes."""
    return {"n": n, "m": m, "p": p, "record": record_size(n, m, p)}
