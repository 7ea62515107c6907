r"""One control tick of fault-tolerant IK: kinematics, box, QP (6), solve.

The task velocity handed to the QP is closed-loop IK aimed at the next tick's target,

.. math:: v = \frac{r_d(t + \Delta t) - r(q)}{\Delta t} \quad (\text{default, ``kp=None``})

i.e. the secant feed-forward of the path plus feedback with gain :math:`1/\Delta t`, so that
with a zero-order-hold plant the only tracking error left is the second-order kinematic
remainder. With ``kp`` set, the classical :math:`v = v_d(t) + k_p (r_d(t) - r(q))` is used.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import positive
from .paths import Path
from .qp import FaultSetQP, Solution
from .robot import Robot
from .solvers import Solver

Array = NDArray[np.float64]


@dataclass
class TickResult:
    """What one tick computed. ``command`` (n,) [rad/s] is what is sent to the joints."""

    command: Array
    solution: Solution
    qp: FaultSetQP
    position: Array
    jacobian: Array


class Controller:
    """Fault-tolerant IK controller for one robot.

    Args:
        robot: The arm.
        solver: Backend name or a :class:`ftik.Solver` (keeps warm starts across ticks).
        dt: Control period [s].
        beta: Joint-position-limit gain [1/s] of the box (SPEC §2); ``beta * dt < 1`` keeps the
            discrete plant inside its limits.
        kp: Feedback gain [1/s]; ``None`` aims each tick at the next target (see module doc).
        solver_options: Options for the backend when ``solver`` is a name.
    """

    def __init__(
        self,
        robot: Robot,
        solver: str | Solver = "exact",
        dt: float = 1e-3,
        beta: float = 2.0,
        kp: float | None = None,
        **solver_options: Any,
    ) -> None:
        self.robot = robot
        self.solver = solver if isinstance(solver, Solver) else Solver(solver, **solver_options)
        self.dt = positive(dt, "dt")
        self.beta = positive(beta, "beta")
        self.kp = None if kp is None else positive(kp, "kp")

    def box(self, q: Array, locked: list[int], scale: Array | None = None) -> tuple[Array, Array]:
        """Joint-velocity box at ``q`` (SPEC §2), ``scale`` (n,) shrinking weakened joints."""
        r = self.robot
        vmax = r.qd_max if scale is None else r.qd_max * scale
        lower = np.maximum(np.minimum(self.beta * (r.q_min - q), vmax), -vmax)
        upper = np.maximum(np.minimum(self.beta * (r.q_max - q), vmax), -vmax)
        lower[locked] = 0.0
        upper[locked] = 0.0
        return lower, upper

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
        position, jac = self.robot.kinematics(q)
        locked = [] if locked is None else list(locked)
        scale = None
        if effectiveness is not None and (effectiveness < 1.0).any():
            scale = np.where(effectiveness > 0.0, effectiveness, 0.0)
            locked = sorted(set(locked) | set(np.flatnonzero(effectiveness <= 0.0).tolist()))
        lower, upper = self.box(q, locked, scale)
        qp = FaultSetQP.trusted(jac, self.task_velocity(path, t, position), lower, upper)
        sol = self.solver.solve(qp)
        command = sol.x
        if scale is not None:
            command = np.where(scale > 0.0, sol.x / np.where(scale > 0.0, scale, 1.0), 0.0)
        return TickResult(command, sol, qp, position, jac)
