"""ftik: fault-tolerant inverse kinematics for redundant arms (Li, Li, Li & Cao, IEEE TII 2020)."""

from __future__ import annotations

from .exceptions import (
    FtikError,
    InfeasibleProblem,
    InvalidInput,
    SolverFailed,
    SolverNotFound,
    UnknownRobot,
)
from .qp import FaultSetQP, Solution, build_qp, velocity_bounds
from .robot import Robot, load_robot
from .solvers import Solver, available_solvers, registered_solvers, solve

__version__ = "0.1.0"

__all__ = [
    "FaultSetQP",
    "FtikError",
    "InfeasibleProblem",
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
