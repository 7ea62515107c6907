"""The paper's scenarios (:ref:`design-scenarios`) with its parameters as defaults.

The scenarios were written for the paper's 7-joint iiwa; on another arm (:func:`run_scenario`
with ``robot=``):

* a fault's 0-based joint index counts along the end effector's chain (the ancestors of its
  frame; every joint on an arm without branches), so "joint3" is the chain's third joint; a
  scenario that locks a joint the chain does not have is refused, naming the scenarios that fit;
* the path starts at the end effector, wherever the start configuration puts it (a circle's
  centre is ``r(0) - (radius, 0, 0)``); its size (the circle's radius, the square's side, 0.2 m
  in the paper) is ``path_size`` (``ftik run --path-size``), for an arm whose workspace the
  paper's 0.2 m does not fit;
* the start configuration is ``q0``, else the arm's entry of :data:`HOME`, else
  :func:`ftik.start_configuration` (seed 0), which :func:`scenario_start` says.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ._validate import positive
from .collision.scenes import BALL, TABLE
from .collision.shapes import Obstacle
from .configurations import start_configuration
from .controllers import CONTROLLERS, POSITION_ONLY, SCENE_CONTROLLERS, Controller, make_controller
from .exceptions import InvalidInput
from .faults import JointFault, JointLock, LossOfEffectiveness
from .paths import Circle, Path, square
from .plant import Plant
from .robot import Robot, load_robot
from .simulation import Observer, TickHook, simulate
from .trajectory import Trajectory

Array = NDArray[np.float64]

#: The size [m] of the paper's paths: its circle's radius and its square's side.
PAPER_PATH_SIZE = 0.2

#: The paper's initial configuration [rad] (Section IV).
THETA0 = 1.5 * np.array([np.pi / 8, np.pi / 6, 0.0, -np.pi / 3, 0.0, -np.pi / 8, np.pi / 6])

#: Initial configurations [rad] of the other arms for the position scenarios: bent elbow, EE in
#: front of the base, so the paper's 0.2 m circle and square stay inside the workspace with
#: margin (checked by tests/test_arms.py).
HOME = {
    "iiwa7": THETA0,
    "panda": np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]),
    "xarm7": np.array([0.0, 0.2, 0.0, 1.2, 0.0, 1.0, 0.0]),
}

#: circle-6d start on the iiwa [rad]: EE at (0.6, 0.1, 0.6) m, tool axis pointing straight down,
#: found by damped least squares with a null-space pull towards q = 0. From the paper's r(0) no
#: fixed tool orientation keeps the wrist centre inside the reachable shell all around the
#: circle (best margin 6 mm), so the 6-D circle starts higher up, where it is reachable.
Q0_CIRCLE_6D = np.array(
    [
        0.1426098846598724,
        0.5557590879992321,
        0.0437765549589546,
        -0.8996775751717451,
        -0.023246277240012693,
        1.6865544801072472,
        2.360946347199952e-10,
    ]
)


def physics_plant() -> Plant:
    """The plant of the physics scenarios: :class:`ftik.physics.MujocoPlant` with its defaults
    (the MuJoCo arm of the robot the run uses; ``pip install "ftik[physics]"``).

    Raises:
        MissingDependency: MuJoCo is not installed (names the extra).
    """
    from .physics import MujocoPlant, require_mujoco

    require_mujoco()
    return MujocoPlant()


#: Feedback gain [1/s] of the realistic-detection scenario (see its description and the README):
#: with the plant's 6 ms of delay + lag, the loop stays well damped (kp * 6 ms = 0.3) and an
#: undetected lock's error, ~|J_j u_j| / kp, stays below 1e-4 m for the 20 ms a detection takes.
REALISTIC_KP = 50.0
#: The paper's scenarios run its controller: no acceleration or jerk window (``QPController``'s
#: default ``accel_limit="robot"`` keeps every tick within the arm's limits, beyond the paper).
PAPER_OPTIONS: tuple[tuple[str, Any], ...] = (("accel_limit", None),)
#: The detection scenarios' feedback on the realistic plant. They run within the arm's limits
#: (the controller's default), which no motion from rest meets on the paper's path: it starts and
#: stops at full speed in one tick, so the first ~0.2 s (and the last tick) are degraded ticks,
#: the arm catching up within its acceleration limits (realistic-detection: 2.96e-3 m at 0.04 s,
#: then <= 1e-4 m; ``docs/design.md``, the arm's limits).
DETECTION_OPTIONS: tuple[tuple[str, Any], ...] = (("kp", REALISTIC_KP), ("lead_s", 1e-3), ("lag_s", 5e-3))


class PathMaker(Protocol):
    """Builds a scenario's path from its start point ``r0`` [m], (3,), and its size [m] (a
    circle's radius, a square's side)."""

    def __call__(self, r0: Array, size: float = PAPER_PATH_SIZE, /) -> Path: ...


@dataclass(frozen=True)
class Scenario:
    """A named run: path, faults and timing.

    Attributes:
        name: CLI name.
        description: One line.
        make_path: Builds the path from the start point ``r(0)`` [m] and a size [m]
            (:class:`PathMaker`; the size defaults to :data:`PAPER_PATH_SIZE`).
        faults: Joint faults, by 0-based index along the end effector's chain (module doc).
        duration: [s]. dt: default control period [s].
        q0: Initial joint angles [rad]; default :data:`THETA0`.
        aware: Whether the controller knows the faults.
        observer: Whether the scenario runs the fault observer.
        task: ``"position"`` (paper) or ``"pose"`` (6-D, tool orientation held at its start).
        paper_result: What the paper reports, for the result table.
        plant: Builds the scenario's plant (:class:`ftik.Plant`); ``None`` for the ideal plant
            (every paper scenario). A plant with a ``controller_options(dt)`` method (the MuJoCo
            plant) also sets the options of a named QP controller the scenario leaves unset.
        probe: Whether the scenario's observer probes (the watch policy).
        controller_options: Options of the named controller, as ``(name, value)`` pairs.
        path_size: The path's size [m] (circle radius, square side): the paper's 0.2 m.
        robot: The arm the scenario is written for (:func:`ftik.load_robot`'s name), loaded when
            :func:`run_scenario` gets no ``robot``.
        obstacles: World-frame shapes the QP controller keeps clear of (its collision rows), and
            whose clearance every run reports (``min_clearance_m`` in its summary).
        self_collision: Whether the arm's self-collision pairs are kept apart and reported too.
    """

    name: str
    description: str
    make_path: PathMaker
    faults: tuple[JointFault, ...]
    duration: float = 30.0
    dt: float = 1e-3
    q0: Array = field(default_factory=lambda: THETA0.copy())
    aware: bool = True
    observer: bool = False
    paper_result: str = ""
    task: str = "position"
    plant: Callable[[], Plant] | None = None
    probe: bool = False
    controller_options: tuple[tuple[str, Any], ...] = ()
    path_size: float = PAPER_PATH_SIZE
    robot: str = "iiwa7"
    obstacles: tuple[Obstacle, ...] = ()
    self_collision: bool = False

    @property
    def watches_collisions(self) -> bool:
        """Whether the scenario has obstacles or self-collision pairs."""
        return bool(self.obstacles) or self.self_collision

    def path(self, r0: Array, size: float | None = None) -> Path:
        """The scenario's path from ``r0`` [m], of ``size`` [m] (default :attr:`path_size`)."""
        return self.make_path(r0, self.path_size if size is None else positive(size, "path_size"))

    def chain_faults(self, robot: Robot) -> list[JointFault]:
        """The scenario's faults on ``robot``: each 0-based index taken along the end effector's
        chain (the same joints on an arm without branches).

        Raises:
            InvalidInput: a fault on a joint the chain does not have (the scenarios that fit named).
        """
        chain = np.flatnonzero(robot.ee_chain)
        beyond = sorted({int(f.joint) + 1 for f in self.faults if int(f.joint) >= chain.size})
        if beyond:
            fit = [s.name for s in SCENARIOS.values() if fits(s, robot)]
            raise InvalidInput(
                f"scenario {self.name!r} faults the end effector's chain joints {beyond}; {robot.name} has "
                f"{chain.size} chain joints ({', '.join(robot.joint_names[j] for j in chain)}); scenarios that "
                f"fit: {fit or 'none'}"
            )
        return [dataclasses.replace(f, joint=int(chain[int(f.joint)])) for f in self.faults]


def fits(sc: Scenario, robot: Robot) -> bool:
    """Whether every fault of ``sc`` is on a joint of ``robot``'s end-effector chain."""
    return all(int(f.joint) < int(robot.ee_chain.sum()) for f in sc.faults)


def paper_circle(r0: Array, size: float = PAPER_PATH_SIZE, /) -> Path:
    """The paper's circle (a :class:`PathMaker`): radius ``size`` [m] in the X-Y plane through
    ``r0`` [m] (centre ``r0 - (size, 0, 0)``), one counter-clockwise turn in 30 s."""
    return Circle(r0, size, 30.0, "xy")


def joint2_lock(name: str, description: str, paper_result: str, **options: Any) -> Scenario:
    """A collision scenario: :func:`paper_circle` with the chain's second joint locking at 5 s,
    the controller aware; ``options`` are the :class:`Scenario`'s others (its ``obstacles``,
    ``self_collision``, ``robot``, ``q0``)."""
    return Scenario(name, description, paper_circle, (JointLock(1, 5.0),), paper_result=paper_result, **options)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "paper-circle",
            "circle r=0.2 m in the X-Y plane, one CCW turn in 30 s; joint3 locks at 5 s, joint5 at 10 s, joint7 at 0 s",
            lambda r0, size=PAPER_PATH_SIZE: Circle(r0, size, 30.0, "xy"),
            (JointLock(2, 5.0), JointLock(4, 10.0), JointLock(6, 0.0)),
            paper_result="EE error < 2e-4 m",
            controller_options=PAPER_OPTIONS,
        ),
        Scenario(
            "paper-square",
            "square of side 0.2 m from r(0) along -x,-y,+x,+y, 7.5 s per edge; "
            "joint3 locks at 10 s, joint6 at 15 s, joint7 at 0 s",
            lambda r0, size=PAPER_PATH_SIZE: square(r0, size, 30.0),
            (JointLock(2, 10.0), JointLock(5, 15.0), JointLock(6, 0.0)),
            paper_result="EE error < 2e-4 m",
            controller_options=PAPER_OPTIONS,
        ),
        Scenario(
            "paper-detection",
            "circle r=0.2 m; joints 3 and 7 locked from t=0, controller unaware, fault observer on (k=1, k1=10, k2=10)",
            lambda r0, size=PAPER_PATH_SIZE: Circle(r0, size, 30.0, "xy"),
            (JointLock(2, 0.0), JointLock(6, 0.0)),
            aware=False,
            observer=True,
            paper_result="EE error < 3e-4 m; sigma3 and sigma7 do not converge",
            controller_options=PAPER_OPTIONS,
        ),
        Scenario(
            "paper-experiment",
            "circle r=0.2 m at 10 Hz, 300 samples; joint7 locks at sample 30, joint3 at 60, joint6 at 100",
            lambda r0, size=PAPER_PATH_SIZE: Circle(r0, size, 30.0, "xy"),
            (JointLock(6, 3.0), JointLock(2, 6.0), JointLock(5, 10.0)),
            dt=0.1,
            paper_result="real robot: per-axis error about 6e-3 m",
            controller_options=PAPER_OPTIONS,
        ),
        Scenario(
            "circle-joint4-lock",
            "paper circle with joint4 locked at 1 s: the circle is out of reach from ~1.07 s on "
            "(docs/design.md, infeasible ticks), so most later ticks are infeasible (degraded mode)",
            lambda r0, size=PAPER_PATH_SIZE: Circle(r0, size, 30.0, "xy"),
            (JointLock(3, 1.0),),
            paper_result="beyond the paper: unreachable stretches, reported as fallback ticks",
        ),
        joint2_lock(
            "table-joint2-lock",
            "paper circle, joint2 locks at 5 s; a table top in front of the arm (x from 0.50 m, top at z = 0.21 m) "
            "that the wrist enters after the lock without collision rows; the rows keep 10 mm of clearance",
            "beyond the paper: clearance >= 10 mm on every tick; with accel_limit=None the path met on every tick",
            obstacles=(TABLE,),
        ),
        joint2_lock(
            "sphere-joint2-lock",
            "paper circle, joint2 locks at 5 s; a 6 cm ball on the elbow's way after the lock: the rows keep 10 mm "
            "of clearance, and the path gives way where it cannot be met outside the ball (blocked ticks)",
            "beyond the paper: clearance >= 10 mm; the path blocked, then tracked again",
            obstacles=(BALL,),
        ),
        joint2_lock(
            "self-panda-joint2-lock",
            "paper circle on the Franka panda from its home, panda_joint2 locks at 5 s: without rows the hand swings "
            "into the shoulder (panda_link2|panda_hand); the self-collision rows keep 10 mm apart",
            "beyond the paper: the path met, self-clearance >= 10 mm",
            q0=HOME["panda"].copy(),
            robot="panda",
            self_collision=True,
        ),
        Scenario(
            "circle-6d",
            "6-D pose: circle r=0.2 m in a horizontal plane, tool pointing down held fixed; joint3 locks at 10 s",
            lambda r0, size=PAPER_PATH_SIZE: Circle(r0, size, 30.0, "xy"),
            (JointLock(2, 10.0),),
            q0=Q0_CIRCLE_6D.copy(),
            task="pose",
            paper_result="beyond the paper (orientation tracking is its future work)",
        ),
        Scenario(
            "realistic-detection",
            "paper circle with the paper's locks (joint3 at 5 s, joint5 at 10 s, joint7 at 0 s) on the realistic plant "
            "(1-tick delay, 5 ms velocity loop, 6e-8 rad encoder, 1e-3 rad/s velocity noise); controller unaware, "
            "fault observer with the plant's actuator model and watch probing; kp = 50 with a lag-aware feed-forward",
            lambda r0, size=PAPER_PATH_SIZE: Circle(r0, size, 30.0, "xy"),
            (JointLock(2, 5.0), JointLock(4, 10.0), JointLock(6, 0.0)),
            aware=False,
            observer=True,
            probe=True,
            plant=Plant.realistic,
            controller_options=DETECTION_OPTIONS,
            paper_result="beyond the paper: EE error <= 1e-4 m once up to the path's speed (0.2 s), every lock "
            "faulty, no false alarm",
        ),
        Scenario(
            "realistic-weakened",
            "paper circle on the realistic plant (as realistic-detection) with no lock: joint2 keeps 90 % of its "
            "effectiveness from 5 s on; controller unaware, fault observer with the plant's actuator model and watch "
            "probing; kp = 50 with a lag-aware feed-forward",
            lambda r0, size=PAPER_PATH_SIZE: Circle(r0, size, 30.0, "xy"),
            (LossOfEffectiveness(1, 5.0, factor=0.9),),
            aware=False,
            observer=True,
            probe=True,
            plant=Plant.realistic,
            controller_options=DETECTION_OPTIONS,
            paper_result="beyond the paper: joint2 weakened within 2 s, sigma within 0.01 of 0.9, nothing else flagged",
        ),
        Scenario(
            "physics-detection",
            "paper circle with the paper's locks (joint3 at 5 s, joint5 at 10 s, joint7 at 0 s) on the MuJoCo arm "
            "(published iiwa7 masses, servo drives with a 2 ms command filter and a 1-tick delay, brakes, encoder "
            "noise; pip install \"ftik[physics]\"); controller unaware, fault observer with the plant's actuator "
            "model and watch probing; kp = 50 with a lag-aware feed-forward (the plant's controller_options)",
            lambda r0, size=PAPER_PATH_SIZE: Circle(r0, size, 30.0, "xy"),
            (JointLock(2, 5.0), JointLock(4, 10.0), JointLock(6, 0.0)),
            aware=False,
            observer=True,
            probe=True,
            plant=physics_plant,
            paper_result="beyond the paper: joints 3, 5, 7 faulty within 0.3 s of their locks, no false alarm",
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    """Look up a scenario by name."""
    if name not in SCENARIOS:
        raise InvalidInput(f"unknown scenario {name!r}; scenarios: {sorted(SCENARIOS)}")
    return SCENARIOS[name]


def scenario_start(sc: Scenario, robot: Robot) -> tuple[Array, str]:
    """The start configuration [rad] of ``sc`` on ``robot`` when none is given, and where it comes
    from: the scenario's own on the iiwa, the arm's :data:`HOME`, else
    :func:`ftik.start_configuration` with seed 0 (the scenario's task)."""
    if robot.name == sc.robot and robot.nq == sc.q0.shape[0]:
        return sc.q0.copy(), f"the scenario's q0 for the {robot.name}"
    home = HOME.get(robot.name)
    if home is not None and home.shape == (robot.nq,) and np.all((home >= robot.q_min) & (home <= robot.q_max)):
        return home.copy(), f"ftik.scenarios.HOME[{robot.name!r}]"
    task = sc.task
    return start_configuration(robot, seed=0, task=task), f"ftik.start_configuration(robot, seed=0, task={task!r})"


def scenario_options(scenario: Scenario, controller: str) -> dict[str, Any]:
    """The options the named ``controller`` gets from ``scenario`` (:func:`run_scenario` gives
    them before a plant's own): a QP backend (``QPController``) the scenario's
    ``controller_options`` (the paper's box on a ``paper-*`` scenario) and its scene, a baseline
    with collision limits of its own (:data:`ftik.controllers.SCENE_CONTROLLERS`) the scene, any
    other controller none."""
    options: dict[str, Any] = {}
    if controller not in CONTROLLERS:
        options.update(scenario.controller_options)
    elif controller not in SCENE_CONTROLLERS:
        return options
    if scenario.obstacles or scenario.self_collision:
        options.update(obstacles=scenario.obstacles, self_collision=scenario.self_collision)
    return options


def run_scenario(
    name: str,
    controller: Controller | str = "pdnn",
    dt: float | None = None,
    robot: Robot | None = None,
    duration: float | None = None,
    aware: bool | None = None,
    observer: Observer | None = None,
    probe: bool = False,
    q0: Array | None = None,
    *,
    plant: Plant | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_tick: TickHook | None = None,
    path_size: float | None = None,
    **controller_options: Any,
) -> Trajectory:
    """Run a named scenario and return its :class:`Trajectory`.

    Args:
        name: See :data:`SCENARIOS`.
        controller: A :class:`ftik.Controller`, or a name for
            :func:`ftik.controllers.make_controller` (a QP backend, ``"pdnn-ode"``, ``"pink"``,
            ``"pinv"``, ``"unaware-qp"``), built with the scenario's task; default ``"pdnn"``.
            A QP backend and ``"mink"`` (:data:`ftik.controllers.SCENE_CONTROLLERS`) also get
            the scenario's obstacles and self-collision; the other baselines have no collision
            limits and run without them.
        dt: Control period [s]; default the scenario's.
        robot: Defaults to the iiwa7; on another arm the faults count along its end effector's
            chain (module doc).
        duration: Simulate only this long [s]; default the scenario's (the path is unchanged).
        aware: Override whether the controller knows the faults.
        observer: A fault observer to run (see :class:`ftik.observer.base.Observer`); scenarios with
            ``observer=True`` get a default :class:`ftik.observer.FaultObserver`.
        probe: Let that default observer probe unexcited joints (null-space motion).
        q0: Initial joint angles [rad]; default :func:`scenario_start` (the scenario's on the
            iiwa, :data:`HOME`, else :func:`ftik.start_configuration`).
        plant: The plant; default the scenario's (the ideal plant unless it names one). A plant
            with ``set_obstacles`` and no obstacles of its own
            (:meth:`ftik.physics.MujocoPlant.set_obstacles`) gets the scenario's. A plant
            with ``controller_options(dt)`` (:meth:`ftik.physics.MujocoPlant.controller_options`)
            sets the options of a named QP controller that neither the scenario nor
            ``controller_options`` set (the MuJoCo plant's delay makes the default law unstable).
        progress, on_tick: As for :func:`ftik.simulate`.
        path_size: The path's size [m] (circle radius, square side); default the paper's 0.2 m.
        **controller_options: Options of the named controller (e.g. solver tolerances).

    Raises:
        InvalidInput: unknown scenario, a pose scenario with a position-only controller, a fault
            on a joint the arm's chain does not have, a ``q0`` outside the joint limits.
    """
    sc = get_scenario(name)
    robot = robot or load_robot(sc.robot)
    faults = sc.chain_faults(robot)
    source = "given"
    if q0 is None:
        q0, source = scenario_start(sc, robot)
    q0 = robot.check_configuration(q0, "q0")
    path = sc.path(robot.position(q0), path_size)
    if plant is None and sc.plant is not None:
        plant = sc.plant()
    set_obstacles = getattr(plant, "set_obstacles", None)  # a plant that simulates contact (the MuJoCo plant)
    if sc.obstacles and callable(set_obstacles) and not getattr(plant, "obstacles", ()):
        set_obstacles(sc.obstacles)
    probe = probe or sc.probe
    if isinstance(controller, str):
        for key, value in scenario_options(sc, controller).items():
            controller_options.setdefault(key, value)
        if controller not in CONTROLLERS:
            matched = getattr(plant, "controller_options", None)  # then the plant's (the MuJoCo plant)
            if callable(matched) and "kp" not in controller_options:
                for key, value in matched(sc.dt if dt is None else dt).items():
                    controller_options.setdefault(key, value)
        if sc.task != "position":
            if controller in POSITION_ONLY:
                raise InvalidInput(
                    f"scenario {name!r} tracks the 6-D pose; {controller!r} tracks position only: use a QP backend"
                )
            controller_options.setdefault("task", sc.task)
        controller = make_controller(controller, robot, **controller_options)
    elif controller_options:
        raise InvalidInput(f"options {sorted(controller_options)} need a controller name, not a controller object")
    if observer is None and (sc.observer or probe):
        from .observer import FaultObserver

        observer = FaultObserver(probe=probe) if plant is None else FaultObserver.for_plant(plant, probe=probe)
    traj = simulate(
        robot,
        path,
        faults,
        controller,
        dt=sc.dt if dt is None else dt,
        duration=sc.duration if duration is None else duration,
        q0=q0,
        aware=sc.aware if aware is None else aware,
        observer=observer,
        plant=plant,
        progress=progress,
        on_tick=on_tick,
        meta={"scenario": sc.name, "paper_result": sc.paper_result, "probe": probe, "q0_source": source,
              "path_size_m": sc.path_size if path_size is None else float(path_size)},
    )
    if sc.watches_collisions:
        if getattr(controller, "collision_model", None) is None:
            warnings.warn(f"scenario {name!r} has obstacles or self-collision pairs, but this controller "
                          f"({type(controller).__name__}) keeps no collision rows: the run reports its clearance only",
                          UserWarning, stacklevel=2)  # fmt: skip
        record_clearance(traj, robot, sc.obstacles, sc.self_collision)
    return traj


def record_clearance(traj: Trajectory, robot: Robot, obstacles: tuple[Obstacle, ...], self_collision: bool) -> None:
    """Add the run's clearance to ``traj``, computed from its joint angles (every controller
    alike, whatever it knew of the obstacles): the column ``min_clearance`` [m] (the smallest
    signed distance over the scene's pairs at each tick, :func:`ftik.collision.clearance.clearance`)
    and, in ``meta``, ``min_clearance_m``, ``closest_pair`` and ``min_clearance_at_s``."""
    from .collision.clearance import clearance

    dist, closest = clearance(robot, traj.q, obstacles, self_collision=self_collision)
    k = int(np.argmin(dist))
    traj.columns["min_clearance"] = dist
    traj.meta.update({"min_clearance_m": float(dist[k]), "closest_pair": closest[k],
                      "min_clearance_at_s": float(traj.t[k]),
                      "obstacles": [o.name or type(o).__name__ for o in obstacles],
                      "self_collision": self_collision})  # fmt: skip
