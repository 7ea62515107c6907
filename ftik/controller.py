r"""One control tick of fault-tolerant IK: kinematics, box, QP (6), solve.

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

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ._validate import as_matrix, positive
from .exceptions import InvalidInput
from .paths import Path
from .qp import FaultSetQP, Solution
from .robot import Robot
from .solvers import Solver

Array = NDArray[np.float64]


@dataclass(slots=True)
class TickResult:
    """What one tick computed. ``command`` (n,) [rad/s] is what is sent to the joints."""

    command: Array
    solution: Solution
    qp: FaultSetQP
    position: Array
    jacobian: Array
    orientation_error: Array | None = None


@nb.njit(cache=True, nogil=True)
def _box(
    q: Array, beta: float, q_min: Array, q_max: Array, vmax: Array, locked: NDArray[np.bool_]
) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """``clip(beta (q_min - q), -vmax, vmax)``, ``clip(beta (q_max - q), -vmax, vmax)``, zero
    where locked (compiled: seven joints, so numpy's per-call overhead would dominate)."""
    n = q.shape[0]
    lower = np.empty(n)
    upper = np.empty(n)
    for j in range(n):
        if locked[j]:
            lower[j] = 0.0
            upper[j] = 0.0
            continue
        lo = beta * (q_min[j] - q[j])
        hi = beta * (q_max[j] - q[j])
        lower[j] = min(max(lo, -vmax[j]), vmax[j])
        upper[j] = min(max(hi, -vmax[j]), vmax[j])
    return lower, upper


class Controller:
    """Fault-tolerant IK controller for one robot.

    Args:
        robot: The arm.
        solver: Backend name or a :class:`ftik.Solver` (keeps warm starts across ticks).
        dt: Control period [s].
        beta: Joint-position-limit gain [1/s] of the box (SPEC §2); ``beta * dt < 1`` keeps the
            discrete plant inside its limits.
        kp: Feedback gain [1/s]; ``None`` aims each tick at the next target (see module doc).
        task: ``"position"`` (the paper's 3-D task) or ``"pose"`` (6-D, fixed tool orientation).
        orientation: Desired tool orientation (3, 3) for the pose task.
        weights: ``(w_position, w_orientation)`` row weights of the pose task [1, m/rad].
        solver_options: Options for the backend when ``solver`` is a name.
    """

    def __init__(
        self,
        robot: Robot,
        solver: str | Solver = "exact",
        dt: float = 1e-3,
        beta: float = 2.0,
        kp: float | None = None,
        task: str = "position",
        orientation: Array | None = None,
        weights: tuple[float, float] = (1.0, 1.0),
        **solver_options: Any,
    ) -> None:
        self.robot = robot
        self.solver = solver if isinstance(solver, Solver) else Solver(solver, **solver_options)
        self.dt = positive(dt, "dt")
        self.beta = positive(beta, "beta")
        self.kp = None if kp is None else positive(kp, "kp")
        if task not in ("position", "pose"):
            raise InvalidInput(f"task must be 'position' or 'pose', got {task!r}")
        self.task = task
        self.orientation = None
        if task == "pose":
            if orientation is None:
                raise InvalidInput("the pose task needs the desired tool orientation (3, 3)")
            rot = as_matrix(orientation, (3, 3), "orientation")
            if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
                raise InvalidInput("orientation must be a rotation matrix")
            self.orientation = rot
        w_p, w_o = (positive(w, "weight") for w in weights)
        self.row_weights = np.r_[np.full(3, w_p), np.full(3, w_o)]

    def box(self, q: Array, locked: list[int], scale: Array | None = None) -> tuple[Array, Array]:
        """Joint-velocity box at ``q`` (SPEC §2), ``scale`` (n,) shrinking weakened joints."""
        r = self.robot
        vmax = r.qd_max if scale is None else r.qd_max * scale
        mask = np.zeros(r.nq, dtype=np.bool_)
        mask[locked] = True
        return _box(q, self.beta, r.q_min, r.q_max, vmax, mask)

    def task_velocity(self, path: Path, t: float, position: Array) -> Array:
        """Task velocity [m/s] handed to the QP at time ``t``."""
        if self.kp is None:
            return (path.position(t + self.dt) - position) / self.dt
        return path.velocity(t) + self.kp * (path.position(t) - position)

    def tick(
        self,
        q: Array,
        t: float,
        path: Path,
        locked: list[int] | None = None,
        effectiveness: Array | None = None,
    ) -> TickResult:
        """Compute the joint-velocity command at ``q`` [rad], time ``t`` [s].

        Args:
            locked: Joints the controller treats as locked.
            effectiveness: Known per-joint effectiveness (n,) of weakened joints: the QP plans
                the *actual* velocity within the reduced range and the command is divided back.
        """
        locked = [] if locked is None else list(locked)
        rot_err = None
        if self.task == "pose":
            assert self.orientation is not None
            position, rot, jac6 = self.robot.pose_kinematics(q)
            rot_err = pin.log3(self.orientation @ rot.T)
            v6 = np.r_[self.task_velocity(path, t, position), rot_err / self.dt]
            jac, target = self.row_weights[:, None] * jac6, self.row_weights * v6
        else:
            position, jac = self.robot.kinematics_unchecked(q)
            target = self.task_velocity(path, t, position)
        scale = None
        if effectiveness is not None and (effectiveness < 1.0).any():
            scale = np.where(effectiveness > 0.0, effectiveness, 0.0)
            locked = sorted(set(locked) | set(np.flatnonzero(effectiveness <= 0.0).tolist()))
        lower, upper = self.box(q, locked, scale)
        qp = FaultSetQP.trusted(jac, target, lower, upper)
        sol = self.solver.solve(qp)
        command = sol.x
        if scale is not None:
            command = np.where(scale > 0.0, sol.x / np.where(scale > 0.0, scale, 1.0), 0.0)
        return TickResult(command, sol, qp, position, jac, rot_err)
