"""The identical problems: one closed-loop ``exact`` run of a scenario, every tick's QP kept."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftik.controllers import Controller, QPController
from ftik.exceptions import InfeasibleTicksWarning
from ftik.faults import FaultSchedule, KnownFaults
from ftik.paths import Path
from ftik.qp import FaultSetQP
from ftik.robot import Robot, load_robot
from ftik.scenarios import Scenario, get_scenario, run_scenario, scenario_options, scenario_start
from ftik.simulation import simulate
from ftik.solvers import Solver
from ftik.trajectory import Trajectory

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Recording:
    """The problems of one closed-loop ``exact`` run, fed identically to every solver.

    Attributes:
        scenario: The scenario.
        robot: The arm.
        path: The desired path.
        schedule: The plant's faults.
        t: Tick times [s], (T,).
        q: Joint angles at each tick [rad], (T, n).
        known: What the controller knew about the faults at each tick.
        targets: ``r_d(t + dt)`` [m], (T, 3), the position each tick aims at.
        qps: The tick's :class:`FaultSetQP`.
        reference: ``exact``'s solution of each [rad/s], (T, n): the closed-loop tick's on a
            feasible problem (its unique optimum), ``Solver("exact").solve``'s on an infeasible
            one (the least-squares fallback, what every backend's solve of that QP returns; the
            tick itself answered with the degraded mode, which depends on the ticks before).
        feasible: Whether each problem is feasible (``exact`` needed no fallback), (T,).
        q0: The start configuration [rad], (n,).
        path_size: The path's size [m] given (``None``: the scenario's).
    """

    scenario: Scenario
    robot: Robot
    path: Path
    schedule: FaultSchedule
    t: Array
    q: Array
    known: list[KnownFaults]
    targets: Array
    qps: list[FaultSetQP]
    reference: Array
    feasible: NDArray[np.bool_]
    q0: Array
    path_size: float | None = None

    @property
    def row_active(self) -> NDArray[np.bool_]:
        """Whether each recorded QP has an active collision row (a pair within the influence
        distance: a non-zero row of ``G``), (T,); all ``False`` for a scenario without a scene."""
        return np.array([qp.p > 0 and bool(np.any(qp.G != 0.0)) for qp in self.qps], dtype=bool)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.scenario.dt

    def __len__(self) -> int:
        return len(self.qps)

    def closed_loop(self, controller: Controller, duration: float | None) -> Trajectory:
        """The scenario's closed loop with ``controller`` on this recording's robot, start and path
        (:func:`ftik.run_scenario`), ``duration`` [s] (``None``: the whole scenario)."""
        return run_scenario(self.scenario.name, controller, robot=self.robot, duration=duration, q0=self.q0,
                            path_size=self.path_size)  # fmt: skip


def record_problems(
    scenario: str,
    duration: float | None = None,
    robot: Robot | None = None,
    q0: ArrayLike | None = None,
    path_size: float | None = None,
) -> Recording:
    """Run ``scenario`` in closed loop with ``exact`` and record every tick's QP.

    The run is :func:`ftik.simulate` with the scenario's path, faults, ``aware`` flag, controller
    options (the paper's box, without the arm's acceleration windows, on a ``paper-*`` scenario,
    as :func:`ftik.run_scenario` runs it) and scene (its obstacles and self-collision pairs:
    ``exact``'s collision rows, so each recorded QP carries its rows ``G``, ``h``) but no
    observer (its verdicts would make the problems depend on the observer); its ``on_tick`` hook
    keeps each tick's QP, what the controller knew and ``exact``'s answer, so they are exactly
    the problems that run solved.

    Args:
        scenario: Scenario name.
        duration: Simulate only this long [s]; default the scenario's.
        robot: Defaults to the iiwa7 (on another arm the faults count along its end effector's
            chain, as in :func:`ftik.run_scenario`).
        q0: Start configuration [rad], (nq,); default :func:`ftik.scenarios.scenario_start`.
        path_size: The path's size [m] (circle radius, square side); default the scenario's.

    Raises:
        InvalidInput: an unknown scenario, faults the arm's chain cannot take, a bad ``q0``.
    """
    sc = get_scenario(scenario)
    robot = robot or load_robot(sc.robot)
    faults = sc.chain_faults(robot)
    start = scenario_start(sc, robot)[0] if q0 is None else robot.check_configuration(q0, "q0")
    path = sc.path(robot.position(start), path_size)
    known: list[KnownFaults] = []
    qps: list[FaultSetQP] = []
    ref: list[Array] = []
    feas: list[bool] = []

    def keep(k: int, t: float, q: Array, kn: KnownFaults, step: Any) -> None:
        assert step.qp is not None and step.solution is not None
        known.append(kn)
        qps.append(step.qp)
        ref.append(step.solution.x)
        feas.append(step.solution.feasible)

    with warnings.catch_warnings():  # infeasible ticks are part of the record (``feasible``), reported
        warnings.simplefilter("ignore", InfeasibleTicksWarning)
        traj = simulate(
            robot,
            path,
            faults,
            QPController(robot, "exact", **scenario_options(sc, "exact")),
            dt=sc.dt,
            duration=sc.duration if duration is None else duration,
            q0=start,
            aware=sc.aware,
            on_tick=keep,
        )
    # an unreachable tick's controller answer is its degraded mode's (it depends on the ticks
    # before); what every backend's Solver.solve returns on that QP alone is the least-squares
    # fallback: the reference there is exact's
    solver = Solver("exact")
    for k, feasible in enumerate(feas):
        if not feasible:
            ref[k] = solver.solve(qps[k]).x
    schedule = FaultSchedule.of(faults, robot)
    targets = np.array([path.position(float(t) + sc.dt) for t in traj.t])
    return Recording(
        sc, robot, path, schedule, traj.t, traj.q, known, targets, qps, np.array(ref), np.array(feas, dtype=bool),
        start.copy(), path_size,
    )
