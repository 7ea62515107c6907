"""ftik: fault-tolerant inverse kinematics for redundant arms (Li, Li, Li & Cao, IEEE TII 2020)."""

from __future__ import annotations

from . import (  # noqa: I001  (so ftik.observer.FaultObserver works after `import ftik`)
    _numba_cache,  # noqa: F401, I001  (first: every kernel's cache is keyed by its module's dependencies)
    _numba_link,  # noqa: F401  (a kernel's callees are optimised inside it, not once more on their own)
    compiling,  # noqa: F401  (says so when a call compiles kernels)
    observer,
    parts,
    scenarios,
)
from .collision import Box, Capsule, HalfSpace, Sphere
from .configurations import random_configurations, start_configuration
from .controllers import ClosedLoopPDNN, Controller, QPController, Step, make_controller
from .exceptions import (
    FtikError,
    ImplausibleLimitWarning,
    InfeasibleProblem,
    InfeasibleTicksWarning,
    InvalidInput,
    MissingDependency,
    SolverFailed,
    SolverNotFound,
    UnknownRobot,
)
from .faults import FaultSchedule, JointFault, JointLock, KnownFaults, LossOfEffectiveness, known_faults
from .observer import FaultObserver
from .paths import CallablePath, Circle, Path, Polyline, square
from .plant import Plant
from .qp import FaultSetQP, Solution, build_qp, fault_box, velocity_bounds
from .robot import Robot, load_robot
from .scenarios import SCENARIOS, run_scenario
from .simulation import simulate
from .solvers import Solver, available_solvers, registered_solvers, solve
from .trajectory import RunSummary, Trajectory

__version__ = "0.1.0"

__all__ = [
    "SCENARIOS",
    "Box",
    "Capsule",
    "HalfSpace",
    "Sphere",
    "CallablePath",
    "Circle",
    "ClosedLoopPDNN",
    "Controller",
    "FaultObserver",
    "KnownFaults",
    "Plant",
    "QPController",
    "Step",
    "fault_box",
    "known_faults",
    "make_controller",
    "FaultSchedule",
    "JointFault",
    "JointLock",
    "LossOfEffectiveness",
    "Path",
    "Polyline",
    "RunSummary",
    "Trajectory",
    "run_scenario",
    "simulate",
    "square",
    "FaultSetQP",
    "FtikError",
    "ImplausibleLimitWarning",
    "InfeasibleProblem",
    "InfeasibleTicksWarning",
    "InvalidInput",
    "MissingDependency",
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
    "random_configurations",
    "start_configuration",
    "velocity_bounds",
    "observer",
    "parts",
    "scenarios",
]
