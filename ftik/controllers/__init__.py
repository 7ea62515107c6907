"""Controllers: the control laws :func:`ftik.simulate` runs through its one plant loop.

- :class:`QPController` — the fault-set QP (6) with any backend (the paper's PDNN (7), exact, the
  off-the-shelf QP solvers);
- :class:`ClosedLoopPDNN` — the paper's closed-loop network (10), a stiff ODE;
- :class:`~ftik.controllers.pink.PinkController` — pink's ``solve_ik`` on the same task;
- :class:`~ftik.controllers.mink.MinkController` — mink's ``solve_ik`` on the same task, on the
  MuJoCo model of the robot (``pip install "ftik[physics]"``);
- :class:`~ftik.controllers.placo.PlacoController` — placo's ``KinematicsSolver`` with a hard
  position task (``pip install "ftik[placo]"``);
- :class:`~ftik.controllers.drake.DrakeController` — Drake's ``DoDifferentialInverseKinematics``
  (``pip install "ftik[drake]"``);
- :func:`~ftik.controllers.baselines.pinv_controller`,
  :func:`~ftik.controllers.baselines.unaware_controller` — the baselines.

A new controller implements :class:`Controller` (``reset`` and ``step``); nothing needs
registering to run it.
"""

from __future__ import annotations

from typing import Any

from ..exceptions import SolverNotFound
from ..robot import Robot
from .base import Controller, Step
from .pdnn_ode import PDNN_ODE_GAIN, ClosedLoopPDNN
from .qp import QPController

#: Controller names of :func:`make_controller` besides the QP backends. ``pdnn-euler``: the
#: paper's plain network (7) (``QPController(robot, "pdnn", method="euler")``); ``pdnn-rest``
#: and ``pdnn-accel``: ``pdnn`` with the repetitive-motion objective (``rest_gain`` 0.5 /s) and
#: acceleration limits (``accel_limit`` 10 rad/s²) of :ref:`design-beyond`.
CONTROLLERS = ("pdnn-ode", "pink", "pinv", "unaware-qp", "pdnn-euler", "pdnn-rest", "pdnn-accel", "mink", "placo",
               "drake")  # fmt: skip
#: Of those, the ones that track position only (no ``task="pose"``).
POSITION_ONLY = ("pdnn-ode", "pink", "mink", "placo", "drake")
#: Of those, the ones that take a collision scene of their own (``obstacles=``,
#: ``self_collision=``: mink's ``CollisionAvoidanceLimit``, :mod:`ftik.controllers.mink`);
#: :func:`ftik.run_scenario` gives them the scenario's, as it does a QP backend.
SCENE_CONTROLLERS = ("mink",)


def make_controller(name: str, robot: Robot, **options: Any) -> Controller:
    """A controller by name, for the CLI and the scenario table.

    Args:
        name: A QP backend (:func:`ftik.available_solvers`: a :class:`QPController` with it),
            ``"pdnn-ode"`` (:class:`ClosedLoopPDNN` with ``gain`` defaulting to
            :data:`PDNN_ODE_GAIN` ``/ eps``), ``"pink"``, ``"mink"``, ``"placo"``, ``"drake"``,
            ``"pinv"``, ``"unaware-qp"``,
            ``"pdnn-euler"``, ``"pdnn-rest"`` or ``"pdnn-accel"`` (see :data:`CONTROLLERS`).
        robot: The arm.
        **options: The controller's own options (solver options for a QP backend).

    Raises:
        SolverNotFound: unknown name, or its package is missing.
    """
    if name == "pdnn-ode":
        options.setdefault("gain", PDNN_ODE_GAIN / float(options.get("eps", 1e-4)))
        return ClosedLoopPDNN(robot, **options)
    if name == "pink":
        from .pink import PinkController

        return PinkController(robot, **options)
    if name == "mink":
        from .mink import MinkController

        return MinkController(robot, **options)
    if name == "placo":
        from .placo import PlacoController

        return PlacoController(robot, **options)
    if name == "drake":
        from .drake import DrakeController

        return DrakeController(robot, **options)
    if name == "pdnn-euler":
        return QPController(robot, "pdnn", method="euler", **options)
    if name == "pdnn-rest":
        return QPController(robot, "pdnn", rest_gain=options.pop("rest_gain", 0.5), **options)
    if name == "pdnn-accel":
        return QPController(robot, "pdnn", accel_limit=options.pop("accel_limit", 10.0), **options)
    if name in ("pinv", "unaware-qp"):
        from .baselines import pinv_controller, unaware_controller

        return (pinv_controller if name == "pinv" else unaware_controller)(robot, **options)
    try:
        return QPController(robot, name, **options)
    except SolverNotFound as exc:
        raise SolverNotFound(f"{exc}; other controllers: {list(CONTROLLERS)}", name, exc.package) from exc


__all__ = [
    "CONTROLLERS",
    "PDNN_ODE_GAIN",
    "POSITION_ONLY",
    "SCENE_CONTROLLERS",
    "ClosedLoopPDNN",
    "Controller",
    "QPController",
    "Step",
    "make_controller",
]
