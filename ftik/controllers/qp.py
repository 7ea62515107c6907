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
work): the 6×n frame Jacobian, the orientation error :math:`\log_3(R_d R^T)` (base frame,
``pin.log3``) divided by ``dt`` as angular velocity, and rows weighted by
``diag(w_p I_3, w_o I_3)``. The weights leave a feasible QP's solution unchanged and decide
the trade-off of the least-squares fallback when the pose cannot be met.

Beyond the paper (SPEC §7b), both off by default so the paper's figures stay:

* **Repetitive motion** (``rest_gain=c`` [1/s]): minimum-norm IK is not cyclic (joints creep by
  mrad per turn of a closed path); the objective :math:`\|u + c (q - q_{rest})\|^2` pulls the
  redundant motion toward ``rest`` (default: the run's start configuration; a locked joint's
  rest is its lock angle, so its term vanishes). With :math:`w = u + d`, :math:`d = c (q -
  q_{rest})`, it is the same problem family as (6): :math:`J w = v + J d`,
  :math:`u_{lo} + d \le w \le u_{hi} + d` — every backend, the PDNN and the fallback solve it
  unchanged, and ``J u = v`` is still met exactly.
* **Acceleration limits** (``accel_limit`` [rad/s²], scalar or (n,)): the box is intersected
  with :math:`|u - u_{prev}| \le a_{max} \Delta t` (``u_prev`` the previous tick's planned
  velocity), through every backend and the fallback. Where the intersection is empty (a lock or
  a position limit just became active) the joint's own bound wins, the nearest one to the
  acceleration window, and the tick's ``accel_clamped`` column counts such joints.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._validate import as_matrix, as_vector, non_negative, positive
from ..exceptions import InvalidInput
from ..faults import KnownFaults
from ..paths import Path, sample_positions
from ..qp import FaultSetQP, Solution, command_for, fault_box
from ..robot import Robot
from ..solvers import Solver
from ..solvers.base import RawResult
from ..solvers.fused import INFEASIBLE_TICK, FusedKernel, TickLayout, build_tick, control_constants, target_rows
from .base import Step

Array = NDArray[np.float64]


class QPController:
    """Fault-tolerant IK by the fault-set QP (6), solved by any backend (implements
    :class:`ftik.Controller`).

    Args:
        robot: The arm.
        solver: Backend name or a :class:`ftik.Solver` (keeps warm starts across ticks).
        beta: Joint-position-limit gain [1/s] of the box (SPEC §2); ``beta * dt < 1`` keeps the
            discrete plant inside its limits (checked at :meth:`reset`).
        kp: Feedback gain [1/s]; ``None`` aims each tick at the next target (see module doc).
        task: ``"position"`` (the paper's 3-D task) or ``"pose"`` (6-D, fixed tool orientation).
        orientation: Desired tool orientation (3, 3) for the pose task; ``None`` holds the
            orientation at the start of each run.
        weights: ``(w_position, w_orientation)`` row weights of the pose task [1, m/rad].
        rest_gain: Gain ``c`` [1/s] of the repetitive-motion objective (module doc); ``None``
            for the paper's minimum-norm objective.
        rest: Rest configuration ``q_rest`` [rad] (n,); default the run's ``q0``.
        accel_limit: Joint acceleration limits [rad/s²], scalar or (n,), > 0; ``None`` for none.
        lead_s: Aim the feed-forward this far ahead [s], >= 0 (module doc: the plant's delay
            plus lag); 0 (default) for none; needs ``kp``.
        lag_s: Invert a first-order joint velocity loop of this time constant in the
            feed-forward [s], >= 0 (module doc); 0 (default) for none; needs ``kp``.
        dt: Control period [s] until :meth:`reset` sets the run's.
        **solver_options: Options for the backend when ``solver`` is a name.
    """

    def __init__(
        self,
        robot: Robot,
        solver: str | Solver = "exact",
        *,
        beta: float = 2.0,
        kp: float | None = None,
        task: str = "position",
        orientation: Array | None = None,
        weights: tuple[float, float] = (1.0, 1.0),
        rest_gain: float | None = None,
        rest: Array | None = None,
        accel_limit: float | Array | None = None,
        lead_s: float = 0.0,
        lag_s: float = 0.0,
        dt: float = 1e-3,
        **solver_options: Any,
    ) -> None:
        self.robot = robot
        self.solver = solver if isinstance(solver, Solver) else Solver(solver, **solver_options)
        self.name = self.solver.name
        self.dt = positive(dt, "dt")
        self.beta = positive(beta, "beta")
        self.kp = None if kp is None else positive(kp, "kp")
        self.lead_s = non_negative(lead_s, "lead_s")
        self.lag_s = non_negative(lag_s, "lag_s")
        if (self.lead_s > 0.0 or self.lag_s > 0.0) and self.kp is None:
            raise InvalidInput("lead_s and lag_s need kp (the feed-forward of the default law is its next target)")
        self._ff_prev: Array | None = None
        if task not in ("position", "pose"):
            raise InvalidInput(f"task must be 'position' or 'pose', got {task!r}")
        self.task = task
        self.orientation: Array | None = None
        self._hold_start = task == "pose" and orientation is None
        if orientation is not None:
            rot = as_matrix(orientation, (3, 3), "orientation")
            if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
                raise InvalidInput("orientation must be a rotation matrix")
            self.orientation = rot
        w_p, w_o = (positive(w, "weight") for w in weights)
        self.row_weights = np.r_[np.full(3, w_p), np.full(3, w_o)]
        self.rest_gain = None if rest_gain is None else positive(rest_gain, "rest_gain")
        self._rest_arg = None if rest is None else as_vector(rest, robot.nq, "rest")
        self.rest: Array | None = self._rest_arg
        self.accel_limit: Array | None = None
        if accel_limit is not None:
            acc = np.broadcast_to(np.asarray(accel_limit, dtype=float), (robot.nq,)).copy()
            if not np.all(np.isfinite(acc) & (acc > 0.0)):
                raise InvalidInput(f"accel_limit must be finite and > 0, got {accel_limit!r}")
            self.accel_limit = acc
        self._u_prev = np.zeros(robot.nq)
        _load_fallback_kernels()
        #: The backend's compiled tick (:mod:`ftik.solvers.fused`), for the paper's position task
        #: (minimum norm, the default law, no acceleration limit) with a plain :class:`Solver`.
        backend: Any = self.solver.backend
        fused: FusedKernel | None = getattr(backend, "fused", None)
        fusable = kp is None and task == "position" and rest_gain is None and accel_limit is None
        self._fused = fused if fusable and type(self.solver) is Solver and isinstance(fused, FusedKernel) else None
        #: Otherwise the paper's position tick still builds its QP in one compiled call.
        self._built = fusable
        self._n = robot.nq
        self._out_size = TickLayout(robot.nq).size
        self._slices = TickLayout(robot.nq).slices()
        self._model, self._data = robot.model, robot.data
        self._views: tuple[Array, Array, Array, Array] | None = None  # Pinocchio's arrays, taken at reset
        self._ctrl = np.zeros(0)
        self.path: Path | None = None
        self._rd_k0 = 0  # rows of self._rd: r_d(k dt + dt) for k in [k0, k0 + SAMPLE_AHEAD), then a spare
        self._rd_t: list[float] = [float("nan")] * (self.SAMPLE_AHEAD + 1)  # times of the rows, a NaN last
        self._rd = np.zeros((self.SAMPLE_AHEAD + 1, 3))  # a view into self._ctrl after reset
        self._next_row, self._next_tt = 0, float("nan")  # the row of the tick expected next
        self._in_stretch = False  # the last tick was infeasible (a guess for this one, never trusted)

    def __getstate__(self) -> dict[str, Any]:
        # views into Pinocchio's data and into self._ctrl do not survive pickling as views:
        # they are rebuilt from the robot and the array after unpickling (a copy would go stale)
        state = dict(self.__dict__)
        for key in ("_views", "_model", "_data", "_rd"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        robot = self.robot
        self._model, self._data = robot.model, robot.data
        self._views = robot.joint_jacobian_views() if self.path is not None else None
        if self._ctrl.size:
            self._rd = target_rows(self._ctrl, robot.nq)
        else:
            self._rd = np.zeros((self.SAMPLE_AHEAD + 1, 3))

    @property
    def tolerances(self) -> dict[str, float]:
        """The backend's tolerances."""
        return self.solver.tolerances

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
            out["accel_limit"] = self.accel_limit.tolist()
        if self.lead_s or self.lag_s:
            out["lead_s"], out["lag_s"] = self.lead_s, self.lag_s
        return out

    def reset(self, path: Path, dt: float, q0: Array) -> None:
        """Start a run: forget warm starts, take the run's ``dt`` [s] (``beta * dt < 1``)."""
        self.dt = positive(dt, "dt")
        if self.beta * self.dt >= 1.0:
            raise InvalidInput(
                f"beta * dt = {self.beta * self.dt:.3g} must be < 1 to keep the joints inside their limits"
            )
        self.path = path
        if self._hold_start:
            self.orientation = self.robot.frame(q0)[:3, :3]
        self.rest = np.array(q0, dtype=float) if self._rest_arg is None else self._rest_arg
        self._u_prev = np.zeros(self.robot.nq)
        self._ff_prev = None
        self._rd_t = [float("nan")] * (self.SAMPLE_AHEAD + 1)
        self._next_tt = float("nan")
        self._in_stretch = False
        robot = self.robot
        self._model, self._data, self._views = robot.model, robot.data, robot.joint_jacobian_views()
        self._ctrl = control_constants(
            self.dt, self.beta, robot.q_min, robot.q_max, robot.qd_max, self._views[3], self.SAMPLE_AHEAD + 1
        )
        self._rd = target_rows(self._ctrl, robot.nq)
        self.solver.reset()

    #: Ticks of the path sampled ahead at a time (vectorised, see :func:`ftik.paths.sample_positions`).
    SAMPLE_AHEAD = 1024

    def _target_row(self, t: float) -> int:
        """Row of ``self._rd`` holding ``r_d(t + dt)`` [m]: samples taken ahead on the tick grid
        ``t = k dt``; off the grid, the spare last row, freshly written. Sets the row expected
        next (``self._next_row`` for ``t + dt == self._next_tt``)."""
        dt = self.dt
        tt = t + dt
        k = round(t / dt)
        i = k - self._rd_k0
        if not (0 <= i < self.SAMPLE_AHEAD and self._rd_t[i] == tt):
            assert self.path is not None, "call reset(path, dt, q0) first"
            times = np.arange(k, k + self.SAMPLE_AHEAD, dtype=np.float64) * dt + dt
            if times[0] != tt:  # off the grid t = k dt: no sampling ahead
                self._rd[-1] = self.path.position(tt)
                self._next_tt = float("nan")
                return self.SAMPLE_AHEAD
            self._rd_k0, self._rd_t = k, [*times.tolist(), float("nan")]
            self._rd[:-1] = sample_positions(self.path, times)
            i = 0
        self._next_row, self._next_tt = i + 1, self._rd_t[i + 1]
        return i

    def _target_position(self, t: float) -> Array:
        """``r_d(t + dt)`` [m] (3,)."""
        return self._rd[self._target_row(t)].copy()

    def task_velocity(self, t: float, position: Array) -> Array:
        """Task velocity [m/s] handed to the QP at time ``t``."""
        path = self.path
        assert path is not None, "call reset(path, dt, q0) first"
        if self.kp is None:
            return (self._target_position(t) - position) / self.dt
        ff = path.velocity(t + self.lead_s)
        if self.lag_s > 0.0:
            prev = np.zeros_like(ff) if self._ff_prev is None else self._ff_prev
            self._ff_prev = ff
            ff = ff + (self.lag_s / self.dt) * (ff - prev)
        return ff + self.kp * (path.position(t) - position)

    def step(self, q: Array, t: float, known: KnownFaults) -> Step:
        """Compute the joint-velocity command at ``q`` [rad], time ``t`` [s].

        Weakened joints (``known.effectiveness``): the QP plans the *actual* velocity within the
        reduced range and the command is divided back (:func:`ftik.qp.command_for`).
        """
        fused = self._fused
        if fused is not None and known.effectiveness is None:
            # The paper's position tick, fused (the 1 kHz path, written out flat): Pinocchio's
            # computeJointJacobians, then the backend's compiled tick (ftik.solvers.fused:
            # kinematics, target, box, solve and check in one call).
            tt = t + self.dt
            if tt == self._next_tt:  # the tick after the last one: the next sampled target
                i = self._next_row
                self._next_row = i + 1
                self._next_tt = self._rd_t[i + 1]
            else:
                i = self._target_row(t)
            views = self._views
            assert views is not None, "call reset(path, dt, q0) first"
            _joint_jacobians(self._model, self._data, q)
            out = np.empty(self._out_size)
            if self._in_stretch:  # the last tick was infeasible: the fallback first
                step = self._stretch_tick(q, views, known, i, out)
                if step is not None:
                    return step
            t0 = _clock()
            code = fused.kernel(q, views[0], views[1], views[2], known.mask, self._ctrl, i, fused.state, out)
            elapsed = _clock() - t0
            if code < 0:
                return self._settle(out, code, t0, elapsed)
            st = _new_object(TickStep)  # a checked optimum (TickStep.optimal, inlined)
            n = self._n
            st.command, st.position, st.status, st.fallback = out[:n], out[n : n + 3], "optimal", False
            st.solve_time_s, st.iterations, st.columns, st._out, st._owner = elapsed, code, None, out, self
            st._qp = st._sol = _UNBUILT
            return st
        if self._built and known.effectiveness is None:
            return self._built_step(q, t, known)
        columns = None
        if self.task == "pose":
            assert self.orientation is not None
            position, rot, jac6 = self.robot.pose_kinematics(q)
            rot_err = pin.log3(self.orientation @ rot.T)
            v6 = np.r_[self.task_velocity(t, position), rot_err / self.dt]
            jac, target = self.row_weights[:, None] * jac6, self.row_weights * v6
            columns = {"erx": float(rot_err[0]), "ery": float(rot_err[1]), "erz": float(rot_err[2])}
        else:
            position, jac = self.robot.kinematics_unchecked(q)
            target = self.task_velocity(t, position)
        lower, upper = fault_box(self.robot, q, known, self.beta)
        if self.accel_limit is not None:
            lower, upper, clamped = acceleration_box(lower, upper, self._u_prev, self.accel_limit * self.dt)
            columns = {**(columns or {}), "accel_clamped": float(clamped)}
        qp = FaultSetQP.trusted(jac, target, lower, upper)
        if self.rest_gain is None:
            sol = self.solver.solve(qp)
        else:  # solve in w = u + d (module doc), report u
            assert self.rest is not None
            d = np.where(known.mask, 0.0, self.rest_gain * (q - self.rest))
            sol = self.solver.solve(FaultSetQP.trusted(jac, target + jac @ d, lower + d, upper + d))
            sol.x = np.clip(sol.x - d, lower, upper)  # the shift is undone up to rounding
        self._u_prev = sol.x
        return Step(
            command_for(sol.x, known),
            position,
            qp,
            sol,
            sol.status,
            sol.fallback,
            sol.solve_time_s,
            -1 if sol.iterations is None else sol.iterations,
            columns,
        )

    def _built_step(self, q: Array, t: float, known: KnownFaults) -> Step:
        """The paper's position tick for a backend without a fused kernel: Pinocchio's
        ``computeJointJacobians`` and the QP built in one compiled call
        (:func:`ftik.solvers.fused.build_tick`, the same QP the fused tick builds), then
        :meth:`ftik.Solver.solve`."""
        i = self._target_row(t)
        views = self._views
        assert views is not None, "call reset(path, dt, q0) first"
        _joint_jacobians(self._model, self._data, q)
        out = np.empty(self._out_size)
        build_tick(q, views[0], views[1], views[2], known.mask, self._ctrl, i, out)
        _, _, jac, tgt, lo, hi, _, _, _, _ = self._slices
        n = self._n
        qp = FaultSetQP.trusted(out[jac].reshape(3, n), out[tgt], out[lo], out[hi])
        sol = self.solver.solve(qp)
        return Step(sol.x, out[n : n + 3], qp, sol, sol.status, sol.fallback, sol.solve_time_s,
                    -1 if sol.iterations is None else sol.iterations)  # fmt: skip

    def _stretch_tick(
        self, q: Array, views: tuple[Array, Array, Array, Array], known: KnownFaults, i: int, out: Array
    ) -> Step | None:
        """A tick inside an infeasible stretch (the last tick was infeasible): the fallback
        alone, in one compiled call that also builds the QP; its shortfall certifies
        infeasibility, so the backend is not called (``raw_status == "skipped"``). ``None``
        when the QP has become feasible: the backend then solves it (and the stretch ends)."""
        t0 = _clock()
        tick = (q, views[0], views[1], views[2], known.mask, self._ctrl, i)
        if not self.solver.fallback_tick(out, self._n, tick):
            self._in_stretch = False
            return None
        return TickStep.fallback_of(out, self, _clock() - t0, 0.0, "skipped")

    def _settle(self, out: Array, code: int, t0: float, elapsed: float) -> Step:
        """Finish a fused tick the kernel did not certify optimal: straight to the fallback (one
        more compiled call) when the backend certified the QP infeasible, else through
        :meth:`ftik.Solver.solve` (warm/cold retry, fallback) as usual."""
        solver = self.solver
        if code == INFEASIBLE_TICK and solver.fallback_tick(out, self._n):
            self._in_stretch = True  # the next ticks try the fallback first
            return TickStep.fallback_of(out, self, _clock() - t0, elapsed, "infeasible")
        step = TickStep.optimal(out, self, elapsed, 0)
        qp = step.qp
        assert qp is not None
        if code == INFEASIBLE_TICK:
            sol = solver.resolve(qp, RawResult(None, "infeasible", None, None), t0, elapsed)
        else:
            sol = solver.solve(qp)
        return Step(sol.x, step.position, qp, sol, sol.status, sol.fallback, sol.solve_time_s,
                    -1 if sol.iterations is None else sol.iterations)  # fmt: skip


class TickStep(Step):
    """A fused tick's :class:`Step`: views into the tick's flat array (:class:`TickLayout`), the
    :class:`ftik.FaultSetQP` and :class:`ftik.Solution` built on first read (a controller at
    1 kHz should not pay for objects nobody reads)."""

    __slots__ = ("_out", "_owner", "_qp", "_sol", "_fb")
    _fb: tuple[float, str]  # a fallback tick's backend time [s] and raw status
    _out: Array
    _owner: QPController
    _qp: FaultSetQP | None
    _sol: Solution | None

    @classmethod
    def optimal(cls, out: Array, owner: QPController, elapsed: float, iterations: int) -> TickStep:
        """The step of a checked optimum in ``out``; ``elapsed`` [s] the kernel's wall time."""
        self = _new_object(cls)
        n = owner._n
        self.command, self.position, self.status, self.fallback = out[:n], out[n : n + 3], "optimal", False
        self.solve_time_s, self.iterations, self.columns, self._out, self._owner = elapsed, iterations, None, out, owner
        self._qp = self._sol = _UNBUILT
        return self

    @classmethod
    def fallback_of(cls, out: Array, owner: QPController, solve_s: float, backend_s: float, raw: str) -> TickStep:
        """The step of a tick the compiled fallback answered (``status == "infeasible"``);
        ``solve_s`` [s] the tick's solve, ``backend_s`` [s] the backend's part of it."""
        self = cls.optimal(out, owner, solve_s, -1)
        self.status, self.fallback, self._fb = "infeasible", True, (backend_s, raw)
        return self

    @property
    def qp(self) -> FaultSetQP | None:
        qp = self._qp
        if qp is _UNBUILT:
            out, owner = self._out, self._owner
            _, _, jac, tgt, lo, hi, _, _, _, _ = owner._slices
            qp = self._qp = FaultSetQP.trusted(out[jac].reshape(3, owner._n), out[tgt], out[lo], out[hi])
        return qp

    @qp.setter
    def qp(self, value: FaultSetQP | None) -> None:
        self._qp = value

    @property
    def solution(self) -> Solution | None:
        sol = self._sol
        if sol is _UNBUILT and self.fallback:
            backend_s, raw = self._fb
            sol = self._sol = self._owner.solver.fallback_solution(self._out, self._owner._n, self.solve_time_s,
                                                                   backend_s, raw)  # fmt: skip
        elif sol is _UNBUILT:
            out, solver, elapsed = self._out, self._owner.solver, self.solve_time_s
            _, _, _, _, _, _, dual, ieq, ibound, _ = self._owner._slices
            late = solver.time_limit_s is not None and elapsed > solver.time_limit_s
            sol = self._sol = Solution(
                self.command, True, solver.name, "optimal", elapsed, float(out[ieq]), float(out[ibound]), True, False,
                self.iterations, out[dual], "optimal", elapsed, solver.tolerances_view,
                {"over_budget": elapsed} if late else {},
            )  # fmt: skip
        return sol

    @solution.setter
    def solution(self, value: Solution | None) -> None:
        self._sol = value


_new_object = object.__new__
_joint_jacobians = pin.computeJointJacobians
_clock = time.perf_counter
_UNBUILT: Any = object()


def acceleration_box(lower: Array, upper: Array, u_prev: Array, dv: Array) -> tuple[Array, Array, int]:
    """``[lower, upper] ∩ [u_prev - dv, u_prev + dv]`` per joint [rad/s], and how many joints had
    an empty intersection (their own bound nearest to the window wins: SPEC §7b)."""
    lo = np.maximum(lower, u_prev - dv)
    hi = np.minimum(upper, u_prev + dv)
    empty = lo > hi
    if empty.any():
        above = u_prev - dv > upper  # the window lies above the box: pin to the upper bound
        lo = np.where(empty, np.where(above, upper, lower), lo)
        hi = np.where(empty, np.where(above, upper, lower), hi)
    return lo, hi, int(empty.sum())


_FALLBACK_LOADED = False


def _load_fallback_kernels() -> None:
    """Load the compiled least-squares fallback once per process, at the first controller, so
    that a run's first infeasible tick does not pay numba's cache load (~0.1 s; a compile, on a
    fresh machine, is paid here too)."""
    global _FALLBACK_LOADED
    if not _FALLBACK_LOADED:
        from ..solvers.fallback import least_squares_motion

        jac = np.eye(3, 7)
        least_squares_motion(FaultSetQP.trusted(jac, np.full(3, 2.0), -np.ones(7), np.ones(7)))
        _FALLBACK_LOADED = True
