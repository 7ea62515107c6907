r"""mink's ``solve_ik`` on the fault-set task, as a controller (``pip install "ftik[physics]"``).

The task written the way a mink user would, on the same MuJoCo model of the same robot the
physics plant simulates (:func:`ftik.physics.build_model`, here without the plant's drives and
brakes: mink's ``Configuration.update`` runs ``mj_makeConstraint`` whenever a model has
equalities): a :class:`mink.FrameTask` on the end-effector site with ``position_cost=1``,
``orientation_cost=0`` and ``gain=1``, its target each tick the current orientation with the
position :math:`r_d(t + \Delta t)`, so that its first-order dynamics :math:`J \Delta q = -e` ask
for exactly ftik's :math:`v = (r_d(t + \Delta t) - r)/\Delta t`; the limits are mink's own,

* :class:`mink.ConfigurationLimit` with ``gain = beta * dt``:
  :math:`\Delta q \le \beta\,\Delta t\,(q_{max} - q)`, ftik's position bound
  :math:`u \le \beta (q_{max} - q)` (and the same below);
* :class:`mink.VelocityLimit` with the robot's velocity limits (MuJoCo's model carries none),
  times the effectiveness of a joint the controller knows weakened;

and a known lock is a :class:`mink.DofFreezingTask` in ``constraints=`` (held exactly). The box
mink's QP imposes is then ftik's :math:`\Omega` (:func:`ftik.qp.fault_box`). As for pink, the
task is a *cost*, :math:`\tfrac12|J_e \Delta q + e|^2 + \tfrac12\mu|\Delta q|^2` (``μ`` =
``damping``), not the equality of (6): where the path is reachable its answer is the minimum-norm
motion up to the damping's bias and the task Jacobian's :math:`O(|e|)` difference from
:math:`J` (mink's is :math:`-J_{\log}(T_{tb}) J_b`); where it is not, its least-squares motion.

**Obstacles and self-collision** (``obstacles=``, ``self_collision=``: the scene a
:class:`ftik.QPController` gets, so ``ftik bench`` compares like with like). The arm's capsules
(:attr:`ftik.Robot.capsules`) and the obstacles are the MuJoCo geoms of the physics plant's model
(:func:`ftik.physics.build_model` with ``obstacles``; for self-collision the capsules also touch
each other), and one :class:`mink.CollisionAvoidanceLimit` watches, as geom pairs, the pairs
ftik's rows watch (:func:`ftik.collision.pair_names`: every moving capsule against every
obstacle, then :attr:`ftik.Robot.self_collision_pairs`), with
``minimum_distance_from_collisions`` = ``safety_distance`` :math:`d_s` and
``collision_detection_distance`` = ``influence_distance`` :math:`d_i`. mink bounds the step
:math:`\Delta q`, :math:`-\Delta d \le \gamma (d - d_s)/\Delta t` (``gain`` :math:`\gamma`), so
``gain`` = :math:`\xi \Delta t^2/(d_i - d_s)` makes its row ftik's velocity damper
:math:`\dot d \ge -\xi (d - d_s)/(d_i - d_s)` wherever :math:`d > d_s`. Where they differ, by
mink's design:

* at :math:`d \le d_s` mink's bound is 0 (:math:`\dot d \ge 0`: no approach), ftik's pushes the
  pair apart (:math:`\dot d \ge \xi (d_s - d)/(d_i - d_s)`), penetrating or not. Once a pair
  penetrates (:math:`d < 0`) mink flips its row's sign; on mink 1.3 with MuJoCo 3 that undoes
  the flip of ``mj_geomDistance``'s witness points, so the row keeps the separating direction
  (``tests/test_mink.py`` checks it on a sphere; the sign was the subject of mink PR #105);
* mink drops a pair whose bodies are parent and child, or welded together
  (:attr:`MinkIK.dropped_pairs`: on the iiwa7, ``link1`` against an obstacle, ``link1``'s body
  being the world's child), and measures distances with MuJoCo's ``mj_geomDistance``.

**Checked answers.** mink returns whatever its QP solver says was found, and a solver can say
so wrongly (through qpsolvers, DAQP answered ``found=True`` with a 7.5e-5 constraint residual on
an infeasible problem, daqp issue 82). :func:`check_answer` accepts a velocity only when it is
finite, inside ftik's box to :data:`BOX_TOL` and exactly zero on known locks (to the same
tolerance); otherwise the tick is ``"failed"`` and the command is 0 (the arm holds), as for a
solver error. An accepted answer that misses the task velocity by more than
:data:`REACH_TOL` is marked ``fallback`` (the path is out of reach: mink's soft task gave its
least-squares motion, what ftik's fallback computes).

Timing: :meth:`MinkIK.solve` is ``mink.solve_ik`` plus that check (``Configuration.update`` and
the target not included); :func:`mink.solve_ik` itself on the same configuration, tasks and
limits is the bare call ``ftik bench`` sets it against; :meth:`MinkController.step` is the whole
tick (box, update, target, limits, solve, check, and the Pinocchio kinematics the trajectory and
the observer read).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import NDArray

from .._validate import positive
from ..collision import CollisionModel, build_collision_model, check_damper
from ..collision.shapes import Obstacle, check_scene, obstacle_label
from ..exceptions import InvalidInput, SolverNotFound
from ..faults import KnownFaults
from ..paths import Path
from ..qp import FaultSetQP, command_for, fault_box
from ..robot import Robot
from .base import Step

Array = NDArray[np.float64]

#: mink's Levenberg–Marquardt damping ``μ`` on ``Δq`` (as pink's): small enough that the soft
#: task's solution stays near the exact optimum, large enough to keep its Hessian regular.
MINK_DAMPING = 1e-10
#: The QP solver mink hands its problem to (through qpsolvers), with ftik's DAQP tolerances.
MINK_QP_SOLVER = "daqp"
MINK_SOLVER_OPTIONS: dict[str, float] = {"primal_tol": 1e-12, "dual_tol": 1e-12, "iter_limit": 1000}
#: Largest box violation (and locked-joint velocity) an answer may have [rad/s]: DAQP's primal
#: tolerance on ``Δq`` (1e-12 rad) over a 1 ms tick, with margin.
BOX_TOL = 1e-8
#: An accepted answer with ``|J u - v| > REACH_TOL (1 + |v|)`` [m/s] did not reach the task.
REACH_TOL = 1e-4


def mink_available() -> bool:
    """Whether ``import mink`` (and MuJoCo) work (``pip install "ftik[physics]"``)."""
    try:
        import mink  # noqa: F401
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def check_answer(u: Array | None, lower: Array, upper: Array, locked: NDArray[np.bool_]) -> bool:
    """Whether ``u`` (n,) [rad/s] is an answer ftik accepts (module doc): finite, inside
    ``[lower, upper]`` (n,) to :data:`BOX_TOL`, and within :data:`BOX_TOL` of 0 on ``locked``."""
    if u is None or u.shape != lower.shape or u.dtype != np.float64:
        return False
    return bool(_answer_ok(u, lower, upper, locked, BOX_TOL))


@nb.njit(cache=True, nogil=True)
def _answer_ok(u: Array, lower: Array, upper: Array, locked: NDArray[np.bool_], tol: float) -> bool:  # pragma: no cover
    for j in range(u.shape[0]):
        x = u[j]
        if not np.isfinite(x) or x < lower[j] - tol or x > upper[j] + tol or (locked[j] and abs(x) > tol):
            return False
    return True


class MinkIK:
    """``mink.solve_ik`` on the fault-set task (module doc).

    Args:
        robot: The arm.
        dt: Control period [s] (mink's ``Δq = u dt``; :meth:`set_dt` changes it).
        beta: Joint-position-limit gain [1/s] (``ConfigurationLimit(gain=beta * dt)``).
        qp_solver: The qpsolvers backend mink calls.
        damping: mink's damping ``μ`` on ``Δq``.
        obstacles: World-frame shapes the arm keeps clear of, through mink's
            ``CollisionAvoidanceLimit`` (module doc); ``()`` for none.
        self_collision: Also keep the robot's :attr:`~ftik.Robot.self_collision_pairs` apart.
        safety_distance, influence_distance, damper_speed: ftik's damper ``d_s`` [m], ``d_i``
            [m] and ``xi`` [m/s] (:class:`ftik.QPController`'s), as mink's limit's minimum
            distance, detection distance and gain (module doc).
        **solver_options: Passed to the QP solver through ``solve_ik`` (default
            :data:`MINK_SOLVER_OPTIONS` for DAQP).

    Raises:
        SolverNotFound: mink or MuJoCo is not installed (names ``pip install "ftik[physics]"``).
        InvalidInput: bad obstacles or damper distances (named), a robot without capsules.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        *,
        beta: float = 2.0,
        qp_solver: str = MINK_QP_SOLVER,
        damping: float = MINK_DAMPING,
        obstacles: Obstacle | tuple[Obstacle, ...] | list[Obstacle] = (),
        self_collision: bool = False,
        safety_distance: float = 0.01,
        influence_distance: float = 0.04,
        damper_speed: float = 0.05,
        **solver_options: Any,
    ) -> None:
        try:
            import mink
        except ImportError as exc:
            raise SolverNotFound('the mink baseline needs mink and MuJoCo: pip install "ftik[physics]"', "mink",
                                 "mink") from exc  # fmt: skip
        from ..physics import build_model, dynamics_of
        from ..physics.model import ArmDynamics, LinkInertia

        self._mink = mink
        self.robot = robot
        self.beta = positive(beta, "beta")
        self.qp_solver = qp_solver
        self.damping = positive(damping, "damping")
        if not solver_options and qp_solver == MINK_QP_SOLVER:
            solver_options = dict(MINK_SOLVER_OPTIONS)
        self.solver_options = solver_options
        try:
            dynamics = dynamics_of(robot)
        except InvalidInput:  # a robot without masses: IK never reads them
            n = robot.nq
            dynamics = ArmDynamics(tuple(LinkInertia(1.0, np.zeros(3), 1e-3 * np.eye(3)) for _ in range(n)),
                                   np.zeros(n), np.zeros(n), np.zeros(n), np.ones(n), "placeholder (kinematics only)")
        self.obstacles, self.self_collision = check_scene(obstacles, self_collision)
        self.damper = check_damper(safety_distance, influence_distance, damper_speed)
        self.physics = build_model(robot, dynamics, servo=False, brakes=False, obstacles=self.obstacles)
        if self.self_collision:
            self.physics = dataclasses.replace(self.physics, model=_self_collision_model(self.physics))
        model = self.physics.model
        #: ftik's names of the pairs mink watches, and of those it drops (module doc).
        self.collision_pairs: tuple[str, ...] = ()
        self.dropped_pairs: tuple[str, ...] = ()
        self._geom_pairs: list[tuple[list[str], list[str]]] = []
        if self.obstacles or self.self_collision:
            self._geom_pairs, names = _geom_pairs(robot, self.obstacles, self.self_collision)
            watched = set(mink.CollisionAvoidanceLimit(model, self._geom_pairs).geom_id_pairs)
            keys = [tuple(sorted((_geom_id(model, a[0]), _geom_id(model, b[0])))) for a, b in self._geom_pairs]
            self.collision_pairs = tuple(n for n, k in zip(names, keys, strict=True) if k in watched)
            self.dropped_pairs = tuple(n for n, k in zip(names, keys, strict=True) if k not in watched)
        self.collision_limit: Any = None
        self.configuration = mink.Configuration(model)
        self.task = mink.FrameTask(robot.ee_frame, "site", position_cost=1.0, orientation_cost=0.0, gain=1.0,
                                   lm_damping=0.0)  # fmt: skip
        self._dofs = [int(model.jnt_dofadr[model.joint(name).id]) for name in robot.joint_names]
        self._velocity_limits: dict[bytes, Any] = {}
        self._freezing: dict[tuple[int, ...], Any] = {}
        self.limits: list[Any] = []
        self.constraints: list[Any] = []
        self.set_dt(dt)
        numeric = {k: float(v) for k, v in solver_options.items()
                   if isinstance(v, (int, float)) and not isinstance(v, bool)}  # fmt: skip
        self.tolerances: dict[str, float] = {"damping": self.damping, **numeric}
        rows = f" + CollisionAvoidanceLimit ({len(self.collision_pairs)} pairs)" if self.collision_pairs else ""
        self.description = (f"mink {_version('mink')} solve_ik, FrameTask(position) on the MuJoCo model, "
                            f"ConfigurationLimit + VelocityLimit{rows}, DofFreezingTask for locks, via {qp_solver}")

    def set_dt(self, dt: float) -> None:
        """Use control period ``dt`` [s] (``beta * dt`` must be <= 1: mink's limit gain)."""
        self.dt = positive(dt, "dt")
        gain = self.beta * self.dt
        if gain > 1.0:
            raise InvalidInput(f"beta * dt = {gain:.3g} must be <= 1 (mink's ConfigurationLimit gain)")
        self.configuration_limit = self._mink.ConfigurationLimit(self.physics.model, gain=gain)
        if self._geom_pairs:
            d_s, d_i, xi = self.damper
            self.collision_limit = self._mink.CollisionAvoidanceLimit(
                self.physics.model, self._geom_pairs, gain=xi * self.dt**2 / (d_i - d_s),
                minimum_distance_from_collisions=d_s, collision_detection_distance=d_i,
            )

    def _velocity_limit(self, known: KnownFaults) -> Any:
        eff = np.ones(self.robot.nq) if known.effectiveness is None else np.where(known.mask, 1.0, known.effectiveness)
        key = eff.tobytes()
        limit = self._velocity_limits.get(key)
        if limit is None:
            vmax = self.robot.qd_max * eff
            limit = self._velocity_limits[key] = self._mink.VelocityLimit(
                self.physics.model, {name: float(v) for name, v in zip(self.robot.joint_names, vmax)}
            )
        return limit

    def _frozen(self, known: KnownFaults) -> list[Any]:
        if not known.locked:
            return []
        task = self._freezing.get(known.locked)
        if task is None:
            task = self._freezing[known.locked] = self._mink.DofFreezingTask(
                self.physics.model, dof_indices=[self._dofs[j] for j in known.locked]
            )
        return [task]

    def update(self, q: Array, target_position: Array, known: KnownFaults) -> None:
        """Move the configuration to ``q`` [rad] (mink's forward kinematics) and set the tick's
        target position [m], velocity limits and frozen joints."""
        self.configuration.update(q)
        pose = self.configuration.get_transform_frame_to_world(self.robot.ee_frame, "site")
        se3 = self._mink.SE3
        self.task.set_target(se3.from_rotation_and_translation(pose.rotation(), np.asarray(target_position, float)))
        self.limits = [self.configuration_limit, self._velocity_limit(known)]
        if self.collision_limit is not None:
            self.limits.append(self.collision_limit)
        self.constraints = self._frozen(known)

    def bare(self) -> Array:
        """``mink.solve_ik`` at the last :meth:`update`, as a mink user calls it: ``u`` [rad/s] (n,).

        Raises:
            mink.NoSolutionFound: the QP solver reported no solution.
        """
        u: Array = self._mink.solve_ik(self.configuration, [self.task], self.dt, self.qp_solver,
                                       damping=self.damping, limits=self.limits, constraints=self.constraints,
                                       **self.solver_options)  # fmt: skip
        return u

    def solve(self, lower: Array, upper: Array, locked: NDArray[np.bool_]) -> Array | None:
        """:meth:`bare` and ftik's :func:`check_answer` against the box ``[lower, upper]`` (n,)
        [rad/s] and the ``locked`` mask: the velocity, or ``None`` when mink found none or its
        answer is rejected."""
        try:
            u = self.bare()
        except Exception:  # noqa: BLE001 - mink's NoSolutionFound, or the QP solver's own errors
            return None
        return u if check_answer(u, lower, upper, locked) else None


class MinkController:
    """:class:`MinkIK` as a controller (implements :class:`ftik.Controller`): the box is
    :func:`ftik.qp.fault_box` of what the controller knows, the target ``r_d(t + dt)``.

    Args:
        robot: The arm.
        beta: Joint-position-limit gain [1/s] of the box.
        **mink_options: Passed to :class:`MinkIK` (``qp_solver``, ``damping``, the scene:
            ``obstacles``, ``self_collision`` and the damper's distances, solver options).

    Attributes:
        collision_model: ftik's :class:`~ftik.collision.CollisionModel` of the scene mink's
            ``CollisionAvoidanceLimit`` watches (``None`` without one): the pairs
            :func:`ftik.run_scenario` reports the clearance of.

    Raises:
        SolverNotFound: mink or MuJoCo is not installed (names ``pip install "ftik[physics]"``).
        InvalidInput: a bad scene (see :class:`MinkIK`).
    """

    def __init__(self, robot: Robot, *, beta: float = 2.0, **mink_options: Any) -> None:
        self.robot = robot
        self.beta = positive(beta, "beta")
        self.name = "mink"
        self.ik = MinkIK(robot, beta=self.beta, **mink_options)
        self.tolerances = {"qp_solver": self.ik.qp_solver, **self.ik.tolerances}
        self.description = self.ik.description
        self.collision_model: CollisionModel | None = None
        if self.ik.collision_pairs:
            ik = self.ik
            self.collision_model = build_collision_model(robot, ik.obstacles, self_collision=ik.self_collision,
                                                         pairs=ik.collision_pairs)  # fmt: skip
        self._path: Path | None = None
        self._dt = self.ik.dt

    def meta(self) -> dict[str, Any]:
        """What a trajectory records about this controller."""
        out: dict[str, Any] = {"solver": self.name, "tolerances": self.tolerances, "beta": self.beta,
                               "task": "position"}  # fmt: skip
        if self.ik.collision_pairs:
            d_s, d_i, xi = self.ik.damper
            out["collision"] = {"pairs": len(self.ik.collision_pairs), "dropped_pairs": list(self.ik.dropped_pairs),
                                "self_collision": self.ik.self_collision,
                                "obstacles": [type(o).__name__ for o in self.ik.obstacles], "safety_distance_m": d_s,
                                "influence_distance_m": d_i, "damper_speed_m_s": xi}  # fmt: skip
        return out

    def reset(self, path: Path, dt: float, q0: Array) -> None:
        """Start a run with control period ``dt`` [s] (mink's ``Δq = u dt``)."""
        self._dt = positive(dt, "dt")
        if self.beta * self._dt >= 1.0:
            raise InvalidInput(
                f"beta * dt = {self.beta * self._dt:.3g} must be < 1 to keep the joints inside their limits"
            )
        self.ik.set_dt(self._dt)
        self._path = path

    def step(self, q: Array, t: float, known: KnownFaults) -> Step:
        """``solve_ik`` at ``q``, checked (module doc): ``"optimal"``; ``fallback`` when the path
        is out of reach; ``"failed"`` (command 0) when there is no acceptable answer."""
        path = self._path
        assert path is not None, "call reset(path, dt, q0) first"
        lower, upper = fault_box(self.robot, q, known, self.beta)
        target = path.position(t + self._dt)
        self.ik.update(q, target, known)
        t0 = time.perf_counter()
        planned = self.ik.solve(lower, upper, known.mask)
        elapsed = time.perf_counter() - t0
        position, jac = self.robot.kinematics_unchecked(q)  # for the record and the observer
        velocity = (target - position) / self._dt
        qp = FaultSetQP.trusted(jac, velocity, lower, upper)
        if planned is None:
            return Step(np.zeros(self.robot.nq), position, qp, None, "failed", False, elapsed)
        reached = float(np.abs(jac @ planned - velocity).max()) <= REACH_TOL * (1.0 + float(np.abs(velocity).max()))
        status = "optimal" if reached else "infeasible"
        return Step(command_for(planned, known), position, qp, None, status, not reached, elapsed)


def _geom_id(model: Any, name: str) -> int:
    import mujoco

    return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name))


def _geom_pairs(
    robot: Robot, obstacles: tuple[Obstacle, ...], self_collision: bool
) -> tuple[list[tuple[list[str], list[str]]], tuple[str, ...]]:
    """ftik's pairs of the scene (:func:`ftik.collision.build_collision_model`'s, in row order)
    as mink's geom pairs (one geom on each side: the plant model's ``capsule/<k>/<label>`` and
    ``obstacle/<label>`` geoms), and their ftik names."""
    from ..collision.damper import OBSTACLE

    scene = build_collision_model(robot, obstacles, self_collision=self_collision)
    caps = robot.capsules
    capsule = [f"capsule/{k}/{c.label}" for k, c in enumerate(caps)]
    obstacle = [f"obstacle/{obstacle_label(o, k)}" for k, o in enumerate(obstacles)]
    pairs = [([capsule[int(i)]], [obstacle[int(j)] if int(kind) == OBSTACLE else capsule[int(j)]])
             for kind, i, j in scene.pairs]  # fmt: skip
    return pairs, tuple(scene.names)


def _self_collision_model(physics: Any) -> Any:
    """``physics``'s model with the arm's capsules touching each other too (mink keeps a geom pair
    only when ``contype`` and ``conaffinity`` match): the capsules added where the model has no
    obstacles (and so no geometry), every capsule's ``conaffinity`` set, recompiled."""
    import mujoco

    from ..physics.model import ARM_CONTACT, _add_arm_capsules

    spec, robot = physics.spec, physics.robot
    if not physics.obstacles:
        bodies = {0: spec.worldbody}
        bodies.update({i + 1: spec.body(f"{name}_body") for i, name in enumerate(robot.joint_names)})
        _add_arm_capsules(mujoco, robot, bodies)
    for geom in spec.geoms:
        if geom.name.startswith("capsule/"):
            geom.conaffinity = ARM_CONTACT
    return spec.compile()


def _version(package: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return "?"
