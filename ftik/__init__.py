"""ftik: fault-tolerant inverse kinematics for redundant arms (Li, Li, Li & Cao, IEEE TII 2020)."""

from __future__ import annotations

from .controller import Controller
from .exceptions import (
    FtikError,
    InfeasibleProblem,
    InfeasibleTicksWarning,
    InvalidInput,
    SolverFailed,
    SolverNotFound,
    UnknownRobot,
)
from .faults import FaultSchedule, JointFault, JointLock, LossOfEffectiveness
from .paths import CallablePath, Circle, Path, Polyline, square
from .qp import FaultSetQP, Solution, build_qp, velocity_bounds
from .robot import Robot, load_robot
from .scenarios import SCENARIOS, run_scenario  # noqa: E402
from .simulate import simulate  # noqa: E402  (the function shadows its module's name)
from .solvers import Solver, available_solvers, registered_solvers, solve
from .trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "SCENARIOS",
    "CallablePath",
    "Circle",
    "Controller",
    "FaultSchedule",
    "JointFault",
    "JointLock",
    "LossOfEffectiveness",
    "Path",
    "Polyline",
    "Trajectory",
    "run_scenario",
    "simulate",
    "square",
    "FaultSetQP",
    "FtikError",
    "InfeasibleProblem",
    "InfeasibleTicksWarning",
    "InvalidInput",
    "Robot",
    "Solution",
    "Solver",
    "SolverFailed",
    "SolverNotFound",
    "UnknownRobot",
    "available_solvers",
    "build_qp",
    "load_robot",
    "registered_solvers",
    "solve",
    "velocity_bounds",
]
