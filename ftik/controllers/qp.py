r"""The QP controller: one control tick of fault-tolerant IK is kinematics, box, QP (6), solve.

The task velocity handed to the QP is closed-loop IK aimed at the next tick's target,

.. math:: v = \frac{r_d(t + \Delta t) - r(q)}{\Delta t} \quad (\text{default, ``kp=None``})

i.e. the secant feed-forward of the path plus feedback with gain :math:`1/\Delta t`, so that
with a zero-order-hold plant the only tracking error left is the second-order kinematic
remainder. With ``kp`` set, the classical :math:`v = v_d(t) + k_p (r_d(t) - r(q))` is used.

**Lag-aware feed-forward** (``lead_s``, off by default; needs ``kp``): a plant whose joints
follow the command ``D`` late (an actuation delay plus a first-order velocity loop of time
constant :math:`\tau` lag a ramp by :math:`D = d\,\Delta t + \tau`, :class:`ftik.Plant`) makes
the feed-forward of the classical law arrive ``D`` late: on the paper circle (42 mm/s) that is a
steady error of about ``|v_d| D`` (2.5e-4 m for 1 tick + 5 ms). With ``lead_s = D`` the
feed-forward is aimed ahead, :math:`v = v_d(t + D) + k_p (r_d(t) - r(q))`, which the joints then
deliver on time; what is left is the start from rest (the first ``D`` of motion is lost and
recovered by the feedback at rate ``kp``: 2.2e-4 m on the circle with the realistic plant) and
the curvature term :math:`|\dot v_d| D^2/2`. ``lag_s`` = :math:`\tau` also passes the
feed-forward through the lag's inverse, :math:`v_{ff} + \tau\, \dot v_{ff}` (a backward
difference, from rest at the start of the run), so the velocity loop recovers the start's lost
motion at once (and stops it on time at the path's end); only the delay's ticks stay lost. With
the lag inverted, the lead is the delay alone: use ``lead_s = delay_ticks * dt`` and
``lag_s = lag``, or ``lead_s = delay + lag`` without the inversion (then the start from rest and
an abrupt stop each cost about ``|v_d| D``).

With ``task="pose"`` the QP tracks the full 6-D pose (beyond the paper, which names it future
work): the 6×n frame Jacobian, the orientation error :math:`\log_3(R_d R^T)` (base frame, as
``pin.log3``) divided by ``dt`` as angular velocity (times ``kp`` instead with the feedback
law, so that a plant with a delay does not make the orientation loop diverge), and rows
weighted by
``diag(w_p I_3, w_o I_3)``. The weights leave a feasible QP's solution unchanged and decide
the trade-off of the least-squares fallback when the pose cannot be met.

Beyond the paper, off by default:

* **Repetitive motion** (``rest_gain=c`` [1/s]): minimum-norm IK is not cyclic (joints creep by
  mrad per turn of a closed path); the objective :math:`\|u + c (q - q_{rest})\|^2` pulls the
  redundant motion toward ``rest`` (default: the run's start configuration; a locked joint's
  rest is its lock angle, so its term vanishes). With :math:`w = u + d`, :math:`d = c (q -
  q_{rest})`, it is the same problem family as (6): :math:`J w = v + J d`,
  :math:`u_{lo} + d \le w \le u_{hi} + d` — every backend, the PDNN and the fallback solve it
  unchanged, and ``J u = v`` is still met exactly.

**The arm's limits, by default** (``accel_limit="robot"``): a real controller (a KUKA's among
them) stops the arm on a command beyond its joints' acceleration limits, so from the second
tick on the box is intersected with :math:`|u - u_{prev}| \le \ddot q_{max} \Delta t` and,
from the third, with the jerk window :math:`|u - 2 u_{prev} + u_{prev2}| \le \dddot q_{max}
\Delta t^2` (the robot's :attr:`~ftik.Robot.qdd_max`, :attr:`~ftik.Robot.qddd_max`; ``u_prev``
the previous tick's planned velocity), through every backend and the fallback. A number (or
(n,) array) sets other acceleration limits (no jerk window); ``None`` none (the paper's
configuration). Where a window and the box do not meet (a lock or a position limit just became
active) the joint's own bound wins, the nearest one to the window, and the tick's
``accel_clamped`` column counts such joints: a joint whose lock the controller is told stops at
once (it is braked), the others follow within their limits.

**One tick.** Every configuration above runs the same way: ``pin.computeJointJacobians``, then
one compiled call of the solver's tick (:mod:`ftik.solvers.tick`: task, box, shift, solve,
settle, finish) on the controller's declared array (:class:`~ftik.solvers.tick.layouts.Ctrl`:
its constants, what it knows of the faults, its targets sampled ahead) and the solver's state.
The configuration is data in that array; :meth:`QPController.step` has one path. A backend
without a compiled solve gets the QP from the same stages and its answer settled by the same
policy (:meth:`ftik.Solver.tick_function`).

**At any clock time.** On the grid ``t = k dt`` the targets come from rows sampled ahead
(:attr:`ftik.QPController.SAMPLE_AHEAD` ticks at a time). A real-time loop passes its own clock's
reading, jittered off the grid: then the row is written for that ``t`` by the path's compiled
target row (:func:`ftik.paths.path_kernel`: :class:`ftik.Circle`, :class:`ftik.Polyline` and
:func:`ftik.square`, the same floating-point operations as the sampling, so the commanded target
is exactly the path's), one more compiled call; a user's path is evaluated in Python on such a
tick. The returned :class:`Step` holds the command; its other fields (the position, status,
columns, the QP, the solution) are read from the tick's array when first read.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._lazy import lazy_slot, plain
from .._validate import as_matrix, as_vector, non_negative, positive
from ..collision import CollisionModel, build_collision_model, check_damper
from ..collision.placements import placements_copy, placements_view
from ..collision.record import scene_record
from ..collision.shapes import Obstacle, check_scene
from ..exceptions import InvalidInput
from ..faults import KnownFaults
from ..parts.base import Part, RowsPart
from ..paths import Path, RowFn, path_kernel, sample_positions, sample_velocities
from ..qp import FaultSetQP, Solution, record_index
from ..robot import Robot
from ..solvers import Solver
from ..solvers.status import BLOCKED, INFEASIBLE, OPTIMAL, STATUS, TIME_LIMIT
from ..solvers.tick.layouts import Ctrl
from .base import Step

Array = NDArray[np.float64]


class QPController:
    """Fault-tolerant IK by the fault-set QP (6), solved by any backend (implements
    :class:`ftik.Controller`).

    Args:
        robot: The arm.
        solver: Backend name or a :class:`ftik.Solver` (keeps warm starts across ticks); default
            ``"pdnn"``, the paper's network (7), as ``ftik run``'s.
        beta: Joint-position-limit gain [1/s] of the box, > 0; ``beta * dt < 1`` keeps the
            discrete plant inside its limits (checked at :meth:`reset`).
        kp: Feedback gain [1/s], > 0; ``None`` aims each tick at the next target (module doc).
        task: ``"position"`` (the paper's 3-D task) or ``"pose"`` (6-D, fixed tool orientation).
        orientation: Desired tool orientation (3, 3) for the pose task; ``None`` holds the
            orientation at the start of each run.
        weights: ``(w_position, w_orientation)`` row weights of the pose task [1, m/rad], > 0.
        rest_gain: Gain ``c`` [1/s] of the repetitive-motion objective (module doc), > 0;
            ``None`` for the paper's minimum-norm objective.
        rest: Rest configuration ``q_rest`` [rad] (n,); default the run's ``q0``.
        accel_limit: ``"robot"`` (default): the robot's acceleration and jerk limits on every
            tick after the first (module doc); joint acceleration limits [rad/s²], scalar or
            (n,), > 0 (no jerk window); ``None`` for none, the paper's configuration (the
            degraded mode still bounds unreachable ticks).
        degraded: What an unreachable tick commands (module doc): ``"smooth"`` (default), the
            damped least-squares motion inside the acceleration and jerk windows of the robot's
            :attr:`~ftik.Robot.qdd_max`, :attr:`~ftik.Robot.qddd_max`, aimed at the target at
            no more than ``speed_limit``; or ``"least-squares"``, the lexicographic
            least-squares-feasible motion of the fault-set QP (the paper's fallback, unbounded
            accelerations).
        speed_limit: The degraded mode's cap on the position correction [m/s], > 0 (default
            0.25, the "reduced speed" of ISO 10218-1).
        approach_accel: The degraded mode's correction slows down to stop at the target within
            this acceleration [m/s²], > 0 (no overshoot under the joints' limits).
        turn_limit, turn_accel: The same for the pose task's orientation [rad/s, rad/s²], > 0.
        damping: The degraded mode's damping ``mu`` [m²/rad²], > 0: the larger, the smoother
            and the slower near a singular pose.
        lead_s: Aim the feed-forward this far ahead [s], >= 0 (module doc: the plant's delay
            plus lag); 0 (default) for none; needs ``kp``.
        lag_s: Invert a first-order joint velocity loop of this time constant in the
            feed-forward [s], >= 0 (module doc); 0 (default) for none; needs ``kp``.
        obstacles: Shapes fixed in the world the arm keeps clear of (:class:`ftik.Sphere`,
            :class:`ftik.Box`, :class:`ftik.HalfSpace`, :class:`ftik.Capsule`): one velocity
            damper row per capsule of :attr:`ftik.Robot.capsules` and obstacle (module doc);
            ``()`` (default) for none.
        self_collision: Also keep the robot's :attr:`~ftik.Robot.self_collision_pairs` apart.
        safety_distance: The damper's ``d_s`` [m], >= 0: a watched pair is never driven closer.
        influence_distance: Its ``d_i`` [m], > ``d_s``: a pair further apart is not constrained.
        damper_speed: Its ``xi`` [m/s], > 0: the approach speed allowed at ``d_i``.
        joint_weights: The objective's per-joint weights ``w`` (n,) or a number, each in [1e-6,
            1e6] (``min u^T diag(w) u``; the degraded mode's and the fallback's motions stay
            unweighted); ``None`` for the paper's ``|u|^2``.
        parts: Parts the problem is composed of (:mod:`ftik.parts`): a built-in part sets the
            options it stands for (``Posture`` the rest term, ``AccelerationLimit``,
            ``CollisionAvoidance``, ``JointWeights``; an option set both ways is refused), a
            :class:`ftik.parts.RowsPart` adds rows computed in Python every tick.
        dt: Control period [s] until :meth:`reset` sets the run's, > 0.
        **solver_options: Options for the backend when ``solver`` is a name.

    Raises:
        InvalidInput: any option of the wrong type or out of range (named); solver options
            given with a :class:`ftik.Solver` instance.
        SolverNotFound: an unknown backend, or its package is missing.
    """

    def __init__(
        self,
        robot: Robot,
        solver: str | Solver = "pdnn",
        *,
        beta: float = 2.0,
        kp: float | None = None,
        task: str = "position",
        orientation: Array | None = None,
        weights: tuple[float, float] = (1.0, 1.0),
        rest_gain: float | None = None,
        rest: Array | None = None,
        accel_limit: float | Array | str | None = "robot",
        lead_s: float = 0.0,
        lag_s: float = 0.0,
        degraded: str = "smooth",
        speed_limit: float = 0.25,
        approach_accel: float = 0.2,
        turn_limit: float = 0.5,
        turn_accel: float = 1.0,
        damping: float = 1e-2,
        obstacles: Sequence[Obstacle] = (),
        self_collision: bool = False,
        safety_distance: float = 0.01,
        influence_distance: float = 0.04,
        damper_speed: float = 0.05,
        joint_weights: ArrayLike | None = None,
        parts: Sequence[Part] = (),
        dt: float = 1e-3,
        **solver_options: Any,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidInput(f"robot must be a ftik.Robot (ftik.load_robot), got {type(robot).__name__}")
        self.parts = tuple(parts)
        given = {"rest_gain": rest_gain, "rest": rest, "accel_limit": accel_limit, "obstacles": obstacles,
                 "self_collision": self_collision, "safety_distance": safety_distance,
                 "influence_distance": influence_distance, "damper_speed": damper_speed,
                 "joint_weights": joint_weights}  # fmt: skip
        defaults = {"rest_gain": None, "rest": None, "accel_limit": "robot", "obstacles": (), "self_collision": False,
                    "safety_distance": 0.01, "influence_distance": 0.04, "damper_speed": 0.05,
                    "joint_weights": None}  # fmt: skip
        merged = _merge_parts(self.parts, robot, given, defaults)
        rest_gain, rest, accel_limit = merged["rest_gain"], merged["rest"], merged["accel_limit"]
        obstacles, self_collision = merged["obstacles"], merged["self_collision"]
        safety_distance, influence_distance = merged["safety_distance"], merged["influence_distance"]
        damper_speed, joint_weights = merged["damper_speed"], merged["joint_weights"]
        self._row_parts = tuple(p for p in self.parts if isinstance(p, RowsPart))
        self._user_rows = sum(int(p.count) for p in self._row_parts)
        if isinstance(solver, Solver):
            if solver_options:
                raise InvalidInput(f"solver options {sorted(solver_options)} need a solver name, not a Solver")
            self.solver = solver
        elif isinstance(solver, str):
            self.solver = Solver(solver, **solver_options)
        else:
            raise InvalidInput(f"solver must be a backend name or a ftik.Solver, got {type(solver).__name__}")
        self.robot = robot
        self.name = self.solver.name
        self.obstacles, self.self_collision = check_scene(obstacles, self_collision)
        self.damper = check_damper(safety_distance, influence_distance, damper_speed)
        self.collision_model: CollisionModel | None = None
        if self.obstacles or self.self_collision:
            self.collision_model = build_collision_model(robot, self.obstacles, self_collision=self.self_collision)
        self._p = (0 if self.collision_model is None else self.collision_model.n_pairs) + self._user_rows
        self.joint_weights: Array | None = None
        if joint_weights is not None:
            w = np.broadcast_to(np.asarray(joint_weights, dtype=float), (robot.nq,)) if np.ndim(joint_weights) == 0 \
                else as_vector(joint_weights, robot.nq, "joint_weights")  # fmt: skip
            if not np.all((w >= 1e-6) & (w <= 1e6)):
                raise InvalidInput(f"joint_weights must lie in [1e-06, 1e+06], got {w.tolist()}")
            self.joint_weights = np.array(w, dtype=float)
        self.dt = positive(dt, "dt")
        self.beta = positive(beta, "beta")
        self.kp = None if kp is None else positive(kp, "kp")
        self.lead_s = non_negative(lead_s, "lead_s")
        self.lag_s = non_negative(lag_s, "lag_s")
        if (self.lead_s > 0.0 or self.lag_s > 0.0) and self.kp is None:
            raise InvalidInput("lead_s and lag_s need kp (the feed-forward of the default law is its next target)")
        if task not in ("position", "pose"):
            raise InvalidInput(f"task must be 'position' or 'pose', got {task!r}")
        self.task = task
        self.m = 6 if task == "pose" else 3
        self.orientation: Array | None = None
        self._hold_start = task == "pose" and orientation is None
        if orientation is not None:
            rot = as_matrix(orientation, (3, 3), "orientation")
            if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
                raise InvalidInput("orientation must be a rotation matrix")
            self.orientation = rot
        if not isinstance(weights, (tuple, list)) or len(weights) != 2:
            raise InvalidInput(f"weights must be a pair (w_position, w_orientation), got {weights!r}")
        w_p, w_o = (positive(w, "weight") for w in weights)
        self.row_weights = np.r_[np.full(3, w_p), np.full(3, w_o)]
        self.rest_gain = None if rest_gain is None else positive(rest_gain, "rest_gain")
        self._rest_arg = None if rest is None else as_vector(rest, robot.nq, "rest")
        self.rest: Array | None = self._rest_arg
        if degraded not in ("smooth", "least-squares"):
            raise InvalidInput(f"degraded must be 'smooth' or 'least-squares', got {degraded!r}")
        self.degraded = degraded
        self.speed_limit = positive(speed_limit, "speed_limit")
        self.turn_limit = positive(turn_limit, "turn_limit")
        self.approach_accel = positive(approach_accel, "approach_accel")
        self.turn_accel = positive(turn_accel, "turn_accel")
        self.damping = positive(damping, "damping")
        self.accel_limit: Array | None = None
        self.jerk_limit = False  # the robot's jerk window too (accel_limit="robot")
        if isinstance(accel_limit, str):
            if accel_limit != "robot":
                raise InvalidInput(f"accel_limit must be a number, an (n,) array or 'robot', got {accel_limit!r}")
            self.accel_limit = np.array(robot.qdd_max)
            self.jerk_limit = True
        elif accel_limit is not None:
            try:
                acc = np.broadcast_to(np.asarray(accel_limit, dtype=float), (robot.nq,)).copy()
            except (TypeError, ValueError) as exc:
                raise InvalidInput(f"accel_limit must be a number or ({robot.nq},) array, got {accel_limit!r}") from exc
            if not np.all(np.isfinite(acc) & (acc > 0.0)):
                raise InvalidInput(f"accel_limit must be finite and > 0, got {accel_limit!r}")
            self.accel_limit = acc
        self._n = robot.nq
        self._width = 6  # a target row: r_d(t + dt) or v_ff(t + lead), then r_d(t)
        self.path: Path | None = None
        self._ctrl = np.zeros(0)
        self._rd = np.zeros((self.SAMPLE_AHEAD + 1, self._width))  # a view into self._ctrl after reset
        self._rd_k0 = 0  # rows of self._rd: tick k in [k0, k0 + SAMPLE_AHEAD), then a spare
        self._rd_t: list[float] = [float("nan")] * (self.SAMPLE_AHEAD + 1)  # tick times of the rows
        self._next_row, self._next_t = 0, float("nan")  # the row of the tick expected next
        self._row_fn: RowFn | None = None  # the path's compiled target row (off the grid), if it has one
        self._known: KnownFaults | None = None
        self._bind()

    def _bind(self) -> None:
        """Take the solver's tick and state and Pinocchio's arrays (at construction, reset and
        unpickling: views are rebuilt, never copied)."""
        robot = self.robot
        self._model, self._data = robot.model, robot.data
        live = placements_view(robot.model, robot.data)
        self._placements = live if live is not None else placements_copy(robot.data)
        self._live = live is not None  # else a copy, refreshed every tick
        # the tick reads it read-only either way (one compiled type): a read-only view of the copy
        seen = self._placements.view()
        seen.flags.writeable = False
        # data.J transposed, (nv, 6), one C-ordered type for every nv (ftik.solvers.tick.stages);
        # a view of the same memory ((6,) when nv = 1)
        self._views = (robot.data.J.reshape(6, -1).T, seen)
        self._tick, self._state, idx = self.solver.tick_function(self.m, self._n, self.degraded == "smooth", self._p)
        self._idx, self._out_size = idx, idx.size
        self._command, self._position, self._iterations = idx.command, idx.position, idx.iterations
        self._status, self._clamped, self._rot_err = idx.status, idx.clamped, idx.rotation_error
        self._clearance = idx.clearance
        self._has_columns = self.m == 6 or self.accel_limit is not None or bool(self._p)  # (_columns)
        self._problem_idx = record_index(self._n, self.m, self._p)  # the tick's problem record (_qp)
        if self._ctrl.size:
            self._rd = Ctrl.TARGETS.view(self._ctrl)
        self._spare = self._rd[-1]  # the row of a tick off the grid
        kernel = None if self.path is None else path_kernel(self.path)
        self._row_fn = None if kernel is None else kernel.row
        self._row_params = np.zeros(0) if kernel is None else kernel.row_params(
            self.dt if self.kp is None else self.lead_s, self.kp is not None)  # as _targets' rows

    def __getstate__(self) -> dict[str, Any]:
        # views into Pinocchio's data, into self._ctrl and the solver's state do not survive
        # pickling as views: they are rebuilt after unpickling (a copy would go stale)
        state = dict(self.__dict__)
        for key in ("_views", "_model", "_data", "_rd", "_spare", "_tick", "_state", "_idx", "_placements", "_row_fn"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind()

    @property
    def tolerances(self) -> dict[str, float]:
        """The backend's tolerances."""
        return self.solver.tolerances

    @property
    def collision_pairs(self) -> tuple[str, ...]:
        """The pairs the controller keeps apart, ``"capsule|obstacle"`` or ``"capsule|capsule"``,
        in row order (one inequality row each); ``()`` without obstacles or self-collision."""
        return () if self.collision_model is None else self.collision_model.names

    def meta(self) -> dict[str, Any]:
        """What a trajectory records about this controller."""
        out: dict[str, Any] = {
            "solver": self.name,
            "tolerances": self.tolerances,
            "beta": self.beta,
            "kp": self.kp,
            "task": self.task,
        }
        if self.rest_gain is not None:
            out["rest_gain"] = self.rest_gain
        if self.accel_limit is not None:
            out["accel_limit"] = "robot" if self.jerk_limit else self.accel_limit.tolist()
        if self.lead_s or self.lag_s:
            out["lead_s"], out["lag_s"] = self.lead_s, self.lag_s
        out["degraded"] = self.degraded
        if self.collision_model is not None:
            out["collision"] = {
                "pairs": len(self.collision_pairs), "self_collision": self.self_collision,
                "obstacles": [type(o).__name__ for o in self.obstacles], "safety_distance_m": self.damper[0],
                "influence_distance_m": self.damper[1], "damper_speed_m_s": self.damper[2],
            }  # fmt: skip
        if self.degraded == "smooth":
            out["degraded_mode"] = {
                "speed_limit_m_s": self.speed_limit, "approach_accel_m_s2": self.approach_accel,
                "turn_limit_rad_s": self.turn_limit, "turn_accel_rad_s2": self.turn_accel, "damping": self.damping,
                "qdd_max": self.robot.qdd_max.tolist(),
                "qddd_max": self.robot.qddd_max.tolist(),
            }  # fmt: skip
        return out

    def reset(self, path: Path, dt: float, q0: Array) -> None:
        """Start a run: forget warm starts, take the run's ``dt`` [s] (``beta * dt < 1``) and
        write the controller's array (:class:`~ftik.solvers.tick.layouts.Ctrl`)."""
        self.dt = positive(dt, "dt")
        if self.beta * self.dt >= 1.0:
            raise InvalidInput(
                f"beta * dt = {self.beta * self.dt:.3g} must be < 1 to keep the joints inside their limits"
            )
        robot = self.robot
        q0 = as_vector(q0, robot.nq, "q0")
        self.path = path
        if self._hold_start:
            self.orientation = robot.frame(q0)[:3, :3]
        self.rest = np.array(q0, dtype=float) if self._rest_arg is None else self._rest_arg
        self._rd_t = [float("nan")] * (self.SAMPLE_AHEAD + 1)
        self._next_t = float("nan")
        self._known = None
        scene = (np.zeros(0) if self.collision_model is None else scene_record(self.collision_model, *self.damper))
        ctrl = self._ctrl = Ctrl.new(n=self._n, m=self.m, rows=self.SAMPLE_AHEAD + 1, width=self._width, p=self._p,
                                     record=scene.shape[0], k=self._user_rows)  # fmt: skip
        Ctrl.WEIGHTS.view(ctrl)[:] = 1.0 if self.joint_weights is None else self.joint_weights
        Ctrl.WEIGHTED.set(ctrl, float(self.joint_weights is not None and bool(np.any(self.joint_weights != 1.0))))
        for part in self._row_parts:
            part.reset(robot)
        Ctrl.SCENE.view(ctrl)[:] = scene
        Ctrl.EE_JOINT.set(ctrl, float(robot.model.frames[robot.frame_id].parentJoint))
        for field, value in (
            (Ctrl.DT, self.dt), (Ctrl.BETA, self.beta), (Ctrl.POSE, self.task == "pose"),
            (Ctrl.KP, self.kp or 0.0), (Ctrl.LAG_S, self.lag_s), (Ctrl.REST_GAIN, self.rest_gain or 0.0),
            (Ctrl.ACCEL, self.accel_limit is not None), (Ctrl.JERK, self.jerk_limit),
            (Ctrl.DEGRADE, self.degraded == "smooth"),
            (Ctrl.SPEED_LIMIT, self.speed_limit), (Ctrl.TURN_LIMIT, self.turn_limit), (Ctrl.DAMPING, self.damping),
            (Ctrl.APPROACH_ACCEL, self.approach_accel), (Ctrl.TURN_ACCEL, self.turn_accel),
        ):  # fmt: skip
            field.set(ctrl, float(value))
        placement = robot.model.frames[robot.frame_id].placement
        for field, array in (
            (Ctrl.Q_MIN, robot.q_min), (Ctrl.Q_MAX, robot.q_max), (Ctrl.QD_MAX, robot.qd_max),
            (Ctrl.EE_OFFSET, placement.translation), (Ctrl.EE_ROTATION, placement.rotation),
            (Ctrl.ORIENTATION, np.eye(3) if self.orientation is None else self.orientation),
            (Ctrl.ROW_WEIGHTS, self.row_weights[: self.m]), (Ctrl.REST, self.rest), (Ctrl.EFFECTIVENESS, 1.0),
            (Ctrl.ACCEL_STEP, 0.0 if self.accel_limit is None else self.accel_limit * self.dt),
            (Ctrl.QDD_MAX, robot.qdd_max), (Ctrl.QDDD_MAX, robot.qddd_max), (Ctrl.CHAIN, robot.ee_chain),
            (Ctrl.MASK, ~robot.ee_chain),
        ):  # fmt: skip
            field.view(ctrl)[...] = array
        self._bind()
        self.solver.reset()

    #: Ticks of the path sampled ahead at a time (vectorised, see :func:`ftik.paths.sample_positions`).
    SAMPLE_AHEAD = 1024

    def _target_row(self, t: float) -> int:
        """Row of the controller's targets for the tick at ``t`` [s]: samples taken ahead on the
        tick grid ``t = k dt``; off the grid, the spare last row, freshly written (by the path's
        compiled row, :func:`ftik.paths.path_kernel`, else in Python). Sets the row expected next
        (``self._next_row`` for ``t + dt == self._next_t``)."""
        if self.path is None:
            raise InvalidInput("call reset(path, dt, q0) before step()")
        dt = self.dt
        if type(t) is not float:  # (a numpy scalar's round() costs ten times a float's)
            if not isinstance(t, (int, np.integer, np.floating)) or isinstance(t, bool):
                raise InvalidInput(f"t must be a time [s] (a number), got {t!r}")
            t = float(t)
        try:
            k = round(t / dt)
        except (ValueError, OverflowError):  # round(nan), round(inf)
            raise InvalidInput(f"t must be a finite time [s], got {t!r}") from None
        if float(k) * dt != t:  # off the grid t = k dt (the first of the samples below): no sampling ahead
            row = self._row_fn
            if row is not None:
                row(self._row_params, t, self._spare)
            else:
                self._spare[:] = self._targets(np.array([t], dtype=np.float64))[0]
            self._next_t = _NAN
            return self.SAMPLE_AHEAD
        i = k - self._rd_k0
        if not (0 <= i < self.SAMPLE_AHEAD and self._rd_t[i] == t):
            times = np.arange(k, k + self.SAMPLE_AHEAD, dtype=np.float64) * dt
            self._rd_k0, self._rd_t = k, [*times.tolist(), float("nan")]
            self._rd[:-1] = self._targets(times)
            i = 0
        self._next_row, self._next_t = i + 1, self._rd_t[i + 1]
        return i

    def _targets(self, times: Array) -> Array:
        """Target rows for the ticks at ``times`` [s] (N,), (N, 6): ``r_d(t + dt)`` (or with ``kp``
        the feed-forward ``v_d(t + lead)``), then ``r_d(t)``."""
        assert self.path is not None
        now = sample_positions(self.path, times)
        if self.kp is None:
            return np.hstack([sample_positions(self.path, times + self.dt), now])
        return np.hstack([sample_velocities(self.path, times + self.lead_s), now])

    def task_velocity(self, t: float, position: Array) -> Array:
        """Task velocity [m/s] handed to the QP at time ``t`` for the end effector at
        ``position`` [m] (the position rows of the tick's target; without the lag inversion's
        memory, which only the tick keeps)."""
        row = self._targets(np.array([float(t)]))[0]
        if self.kp is None:
            return (row[:3] - position) / self.dt
        return row[:3] + self.kp * (row[3:6] - position)

    def _set_known(self, known: KnownFaults) -> None:
        """Write what the controller knows of the faults into its array."""
        if not isinstance(known, KnownFaults) or known.mask.shape != (self._n,):
            raise InvalidInput(f"known must be the KnownFaults of {self._n} joints (ftik.faults.known_faults)")
        ctrl = self._ctrl
        Ctrl.MASK.view(ctrl)[:] = known.mask | ~self.robot.ee_chain  # off-chain joints pinned, as locked ones
        eff = known.effectiveness
        Ctrl.EFFECTIVENESS.view(ctrl)[:] = 1.0 if eff is None else eff
        Ctrl.WEAK.set(ctrl, 0.0 if eff is None else 1.0)
        self._known = known

    def step(self, q: Array, t: float, known: KnownFaults) -> Step:
        """Compute the joint-velocity command at ``q`` [rad], time ``t`` [s].

        One Pinocchio call and one compiled call of the solver's tick (module doc). Weakened
        joints (``known.effectiveness``): the QP plans the *actual* velocity within the reduced
        range and the command is divided back (:func:`ftik.qp.command_for`).
        """
        if t == self._next_t:  # the tick after the last one: the next sampled target
            i = self._next_row
            self._next_row = i + 1
            self._next_t = self._rd_t[i + 1]
        else:
            i = self._target_row(t)
        if known is not self._known:
            self._set_known(known)
        if self._row_parts:
            self._write_rows(q, t)
        views = self._views
        _joint_jacobians(self._model, self._data, q)
        if not self._live:
            self._placements[...] = placements_copy(self._data)
        out = np.empty(self._out_size)
        t0 = _clock()
        code = self._tick(q, views[0], views[1], self._ctrl, self._state, i, out)
        elapsed = _clock() - t0
        budget = self.solver.time_limit_s
        if budget is not None and elapsed > budget and code != OPTIMAL:
            self.solver.over_budget_tick(self._ctrl, out)
            code = int(out[self._status])
        st = _new_object(TickStep)  # the rest of its fields read from ``out`` when first read
        st.command, st.solve_time_s, st._code, st._out, st._owner, st._made = out[self._command], elapsed, code, out, \
            self, 0  # fmt: skip
        return st


    def _write_rows(self, q: Array, t: float) -> None:
        """The Python parts' rows at ``q`` into the controller's array (checked: shapes, finite)."""
        g, h = Ctrl.USER_G.view(self._ctrl), Ctrl.USER_H.view(self._ctrl)
        row = 0
        for part in self._row_parts:
            gp, hp = part.rows(self.robot, q, t)
            count = int(part.count)
            gp = np.asarray(gp, dtype=float)
            hp = np.asarray(hp, dtype=float)
            if gp.shape != (count, self._n) or hp.shape != (count,):
                raise InvalidInput(
                    f"{type(part).__name__}.rows must return G ({count}, {self._n}) and h ({count},), "
                    f"got {gp.shape} and {hp.shape}"
                )
            if not (np.all(np.isfinite(gp)) and np.all(np.isfinite(hp))):
                raise InvalidInput(f"{type(part).__name__}.rows returned non-finite entries at t = {t}")
            g[row : row + count] = gp
            h[row : row + count] = hp
            row += count


def _merge_parts(
    parts: tuple[Part, ...], robot: Robot, given: dict[str, Any], defaults: dict[str, Any]
) -> dict[str, Any]:
    """The controller's options with its parts' (:mod:`ftik.parts`); an option both a part and
    the call set, or two parts, is refused."""
    merged = dict(given)
    by: dict[str, str] = {}
    for part in parts:
        if not isinstance(part, Part):
            raise InvalidInput(f"parts must be ftik.parts.Part objects, got {type(part).__name__}")
        for key, value in part.options(robot).items():
            if key in by:
                raise InvalidInput(f"{key!r} is set by both {by[key]} and {type(part).__name__}")
            if not _same(given[key], defaults[key]):
                raise InvalidInput(f"{key!r} is set both as an option and by {type(part).__name__}")
            merged[key] = value
            by[key] = type(part).__name__
    return merged


def _same(a: Any, b: Any) -> bool:
    """Whether an option still has its default value."""
    if a is None or b is None or isinstance(a, (str, bool, tuple)) or isinstance(b, (str, bool, tuple)):
        return a is b or (type(a) is type(b) and a == b)
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


_STATUS = STATUS
_new_object = object.__new__
_joint_jacobians = pin.computeJointJacobians
_clock = time.perf_counter
_FALLBACK = frozenset((INFEASIBLE, TIME_LIMIT, BLOCKED))
_NAN = float("nan")


def _columns(owner: QPController, out: Array) -> dict[str, float] | None:
    """A tick's extra columns (``out`` its array): the pose task's rotation error, the acceleration
    window's clamped joints, the collision rows' clearance."""
    if not owner._has_columns:
        return None
    columns: dict[str, float] | None = None
    if owner.m == 6:
        err = out[owner._rot_err]
        columns = {"erx": float(err[0]), "ery": float(err[1]), "erz": float(err[2])}
    if owner.accel_limit is not None:
        columns = {**(columns or {}), "accel_clamped": float(out[owner._clamped])}
    if owner._p:
        columns = {**(columns or {}), "clearance": float(out[owner._clearance])}
    return columns


def _qp(st: TickStep) -> FaultSetQP:
    """The task's QP of a tick (:attr:`TickStep.qp`)."""
    out, idx = st._out, st._owner._idx
    qp = FaultSetQP.from_record(out[idx.problem], st._owner._problem_idx)  # the problem as solved
    if out[idx.shifted]:  # the task's own: target, box and row bounds before the shift
        qp = FaultSetQP.trusted(qp.jacobian, out[idx.target], out[idx.lower], out[idx.upper],
                                qp.G if qp.p else None, out[idx.row_bound] if qp.p else None)  # fmt: skip
    return qp


def _solution(st: TickStep) -> Solution:
    """The solver's answer of a tick (:attr:`TickStep.solution`)."""
    owner = st._owner
    return owner.solver.tick_solution(st._out, owner._idx, st.solve_time_s)


class TickStep(Step):
    """A tick's :class:`Step`: ``command`` a view into the tick's array (:class:`~ftik.solvers.
    tick.layouts.Out`); the other fields, the :class:`ftik.FaultSetQP` and the
    :class:`ftik.Solution` among them, made from it on first read (a controller at 1 kHz should
    not pay for what nobody reads)."""

    __slots__ = ("_out", "_owner", "_code", "_made")
    _out: Array
    _owner: QPController
    _code: int
    _made: int

    position = lazy_slot(Step, "position", 1, lambda st: st._out[st._owner._position],
                         "End-effector position at ``q`` [m] (3,).")  # fmt: skip
    status = lazy_slot(Step, "status", 2, lambda st: _STATUS[st._code], "The tick's status (:class:`Step`).")
    fallback = lazy_slot(Step, "fallback", 4, lambda st: st._code in _FALLBACK,
                         "Whether the task was unreachable (:class:`Step`).")  # fmt: skip
    iterations = lazy_slot(Step, "iterations", 8, lambda st: int(st._out[st._owner._iterations]),
                           "Solver iterations.")  # fmt: skip
    columns = lazy_slot(Step, "columns", 16, lambda st: _columns(st._owner, st._out),
                        "Extra per-tick values (rotation error, clamped joints, clearance).")  # fmt: skip
    qp = lazy_slot(Step, "qp", 32, _qp, "The task's QP (the box after the known faults and the acceleration window; "
                   "without the repetitive-motion shift).")  # fmt: skip
    solution = lazy_slot(Step, "solution", 64, _solution, "The solver's answer (of the shifted problem with the "
                         "repetitive-motion objective; its ``x`` the planned velocity ``u``).")  # fmt: skip

    def recorded(self) -> tuple[Array | None, str, bool, int, dict[str, float] | None]:
        """:meth:`ftik.Step.recorded` read from the tick's array in one call (a field assigned
        before is the value assigned)."""
        if self._made & 31:  # a field read or assigned before: through the fields
            return self.position, self.status, self.fallback, self.iterations, self.columns
        out, owner, code = self._out, self._owner, self._code
        return out[owner._position], _STATUS[code], code in _FALLBACK, int(out[owner._iterations]), \
            _columns(owner, out)  # fmt: skip

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        return plain(self, Step)


