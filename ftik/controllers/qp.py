r"""The QP controller: one control tick of fault-tolerant IK is kinematics, box, QP (6), solve.

The task velocity handed to the QP is closed-loop IK aimed at the next tick's target,

.. math:: v = \frac{r_d(t + \Delta t) - r(q)}{\Delta t} \quad (\text{default, ``kp=None``})

i.e. the secant feed-forward of the path plus feedback with gain :math:`1/\Delta t`, so that
with a zero-order-hold plant the only tracking error left is the second-order kinematic
remainder. With ``kp`` set, the classical :math:`v = v_d(t) + k_p (r_d(t) - r(q))` is used.

With ``task="pose"`` the QP tracks the full 6-D pose (beyond the paper, which names it future
work): the 6×n frame Jacobian, the orientation error :math:`\log_3(R_d R^T)` (base frame,
``pin.log3``) divided by ``dt`` as angular velocity, and rows weighted by
``diag(w_p I_3, w_o I_3)``. The weights leave a feasible QP's solution unchanged and decide
the trade-off of the least-squares fallback when the pose cannot be met.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._validate import as_matrix, positive
from ..exceptions import InvalidInput
from ..faults import KnownFaults
from ..paths import Path
from ..qp import FaultSetQP, command_for, fault_box
from ..robot import Robot
from ..solvers import Solver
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
        dt: float = 1e-3,
        **solver_options: Any,
    ) -> None:
        self.robot = robot
        self.solver = solver if isinstance(solver, Solver) else Solver(solver, **solver_options)
        self.name = self.solver.name
        self.dt = positive(dt, "dt")
        self.beta = positive(beta, "beta")
        self.kp = None if kp is None else positive(kp, "kp")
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
        self.path: Path | None = None

    @property
    def tolerances(self) -> dict[str, float]:
        """The backend's tolerances."""
        return self.solver.tolerances

    def meta(self) -> dict[str, Any]:
        """What a trajectory records about this controller."""
        return {"solver": self.name, "tolerances": self.tolerances, "beta": self.beta, "kp": self.kp, "task": self.task}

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
        self.solver.reset()

    def task_velocity(self, t: float, position: Array) -> Array:
        """Task velocity [m/s] handed to the QP at time ``t``."""
        path = self.path
        assert path is not None, "call reset(path, dt, q0) first"
        if self.kp is None:
            return (path.position(t + self.dt) - position) / self.dt
        return path.velocity(t) + self.kp * (path.position(t) - position)

    def step(self, q: Array, t: float, known: KnownFaults) -> Step:
        """Compute the joint-velocity command at ``q`` [rad], time ``t`` [s].

        Weakened joints (``known.effectiveness``): the QP plans the *actual* velocity within the
        reduced range and the command is divided back (:func:`ftik.qp.command_for`).
        """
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
        qp = FaultSetQP.trusted(jac, target, lower, upper)
        sol = self.solver.solve(qp)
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

