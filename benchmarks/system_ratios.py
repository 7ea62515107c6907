"""Every controller configuration, the library loop and the whole system against the plain tick.

What a user deploys is not only the paper's plain position tick: a pose task, the
repetitive-motion objective, acceleration limits, ``kp`` with lead/lag feed-forward, a weakened
joint, the library API called per tick, and the closed loop of :func:`ftik.simulate` with the
fault observer, probing and a realistic plant. This script measures each of them against its
baseline **in one process** (ratios, so that the machine's speed cancels):

* tick figures replay the states of one closed-loop ``exact`` run of ``paper-circle`` (the
  problems ``ftik bench`` uses) through a fresh controller, one ``step`` per recorded tick, and
  report the median, p99 and max per tick [µs] and the median ratio to the plain ``pdnn`` tick;
* ``FK+J`` is one ``pinocchio.computeFrameJacobian`` on the same joint angles (the floor);
* the library loop is ``ftik.build_qp(robot, q, v, locked=...)`` + a warm ``Solver.solve`` per
  tick (v the tick's own target velocity), against ``QPController.step``;
* a real-time loop's clock: the same recorded states stepped at jittered times ``t_k + e_k``
  (``e_k`` uniform in +-5 µs, a real-time clock's jitter: off the grid ``t = k dt``, and small
  enough that the recorded states stay consistent with the targets, so each tick solves the
  same kind of QP), the circle's target from its compiled row; and the same with the circle
  given as a user path (``ftik.CallablePath``, evaluated in Python every tick), against the step
  on the grid;
* loop figures time whole runs per tick: the bare step loop (``step`` and ``q += dt * u``), the
  fault-aware ``simulate``, then with ``FaultObserver()`` (controller unaware), with watching
  probes, and the realistic plant with its observer and probes (the ``realistic-detection``
  setting);
* the infeasible tick is ``circle-joint4-lock`` replayed the same way, fallback ticks against
  feasible ones;
* ``--campaign`` adds ``ftik campaign``'s default grid: wall time against its ticks x FK+J / 2
  workers.

    python benchmarks/system_ratios.py [--duration 5] [--solver pdnn] [--campaign]
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

import ftik
from ftik.exceptions import InfeasibleTicksWarning
from ftik.faults import KnownFaults
from ftik.tools.bench import machine_info, machine_line, record_problems

#: The clock's jitter of the off-grid rows [s].
JITTER_S = 5e-6


def per_tick_ns(fn: Callable[[int], object], n: int, passes: int = 3) -> np.ndarray:
    """Times [ns] of ``fn(k)`` for k in range(n), ``passes`` timed passes after an untimed one;
    per tick the median over the passes, (n,)."""
    clock = time.perf_counter_ns
    out = np.zeros((passes, n))
    for p in range(passes + 1):
        for k in range(n):
            t0 = clock()
            fn(k)
            t1 = clock()
            if p:
                out[p - 1, k] = t1 - t0
    return np.median(out, axis=0)


def interleaved_ns(fns: list[Callable[[int], object]], n: int, passes: int = 3) -> list[np.ndarray]:
    """:func:`per_tick_ns` of each of ``fns``, called in turn at each k (so that a load drifting
    during the run weighs on all alike); per function (n,)."""
    clock = time.perf_counter_ns
    out = np.zeros((passes, len(fns), n))
    for p in range(passes + 1):
        for k in range(n):
            for j, fn in enumerate(fns):
                t0 = clock()
                fn(k)
                t1 = clock()
                if p:
                    out[p - 1, j, k] = t1 - t0
    return list(np.median(out, axis=0))


def stats(ns: np.ndarray) -> tuple[float, float, float]:
    """(median, p99, max) [µs]."""
    return float(np.median(ns)) / 1e3, float(np.percentile(ns, 99)) / 1e3, float(ns.max()) / 1e3


def replay(
    ctrl: Any, rec: Any, known: list[KnownFaults] | None = None, times: np.ndarray | None = None, path: Any = None
) -> Callable[[int], object]:
    """``k -> ctrl.step`` at the recorded state of tick k (the controller reset at k == 0), at the
    recorded time (or ``times[k]``), along the recorded path (or ``path``)."""
    kn = rec.known if known is None else known
    ts = [float(t) for t in (rec.t if times is None else times)]
    along = rec.path if path is None else path

    def tick(k: int) -> object:
        if k == 0:
            ctrl.reset(along, rec.dt, rec.q[0])
        return ctrl.step(rec.q[k], ts[k], kn[k])

    return tick


class Timed:
    """A controller that times its inner controller's ``step`` [ns] (the same small overhead for
    every configuration)."""

    def __init__(self, ctrl: Any) -> None:
        self.ctrl, self.ns = ctrl, []  # type: ignore[var-annotated]

    def reset(self, path: Any, dt: float, q0: Any) -> None:
        self.ctrl.reset(path, dt, q0)
        self.ns = []

    def step(self, q: Any, t: float, known: Any) -> Any:
        t0 = time.perf_counter_ns()
        out = self.ctrl.step(q, t, known)
        self.ns.append(time.perf_counter_ns() - t0)
        return out


def weakened(known: list[KnownFaults], joint: int, factor: float) -> list[KnownFaults]:
    """``known`` with ``joint`` weakened to ``factor`` (unless locked)."""
    out = []
    for kn in known:
        eff = np.ones(kn.n) if kn.effectiveness is None else kn.effectiveness.copy()
        if not kn.mask[joint]:
            eff[joint] = factor
        eff.setflags(write=False)
        out.append(KnownFaults(kn.locked, kn.mask, eff))
    return out


def loop_s(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time [s] of ``fn()`` over ``repeat`` calls (after one untimed)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="seconds of each scenario replayed/run")
    ap.add_argument("--solver", default="pdnn")
    ap.add_argument("--repeat", type=int, default=3, help="runs per loop figure (median)")
    ap.add_argument("--campaign", action="store_true", help="also time ftik campaign's default grid")
    args = ap.parse_args()
    warnings.simplefilter("ignore", InfeasibleTicksWarning)
    robot = ftik.load_robot("iiwa7")
    print(f"machine: {machine_line(machine_info())}")
    cmd = f"python benchmarks/system_ratios.py --duration {args.duration:g} --solver {args.solver}"
    print(f"command: {cmd} --repeat {args.repeat}{' --campaign' if args.campaign else ''}")
    rec = record_problems("paper-circle", args.duration, robot)
    n = len(rec)
    solver = args.solver

    model, data = robot.model, robot.data
    fid = model.getFrameId(robot.ee_frame)
    qs = [np.ascontiguousarray(q) for q in rec.q]
    fkj = per_tick_ns(lambda k: pin.computeFrameJacobian(model, data, qs[k], fid, pin.LOCAL_WORLD_ALIGNED), n)

    rows: list[tuple[str, np.ndarray]] = []
    sc = ftik.scenarios.get_scenario("paper-circle")
    path = sc.make_path(robot.position(sc.q0))
    dur = args.duration

    def closed_loop(make: Callable[[], Any], faults: list[Any] | None = None, scenario: str = "paper-circle",
                    duration: float | None = None) -> tuple[np.ndarray, Any]:
        """Per-tick ``step`` times [ns] of a closed-loop run (the controller's own trajectory),
        three runs, per tick the median; and the last run's trajectory."""
        s_ = ftik.scenarios.get_scenario(scenario)
        p_ = s_.make_path(robot.position(s_.q0))
        runs = []
        for _ in range(4):
            timed = Timed(make())
            traj = ftik.simulate(robot, p_, list(s_.faults) if faults is None else faults, timed, dt=s_.dt,
                                 duration=duration or dur, q0=s_.q0)
            runs.append(np.array(timed.ns, dtype=float))
        return np.median(np.array(runs[1:]), axis=0), traj

    plain, _ = closed_loop(lambda: ftik.QPController(robot, solver))
    rows.append((f"plain tick ({solver})", plain))
    weak_faults = [*sc.faults, ftik.LossOfEffectiveness("joint2", 0.0, factor=0.5)]
    configs: list[tuple[str, dict[str, Any], list[Any] | None]] = [
        ('task="pose"', {"task": "pose"}, None),
        ("rest_gain=0.5", {"rest_gain": 0.5}, None),
        ("accel_limit=10", {"accel_limit": 10.0}, None),
        ("kp=50, lead_s, lag_s", {"kp": 50.0, "lead_s": 1e-3, "lag_s": 5e-3}, None),
        ("weakened joint2 (0.5)", {}, weak_faults),
    ]
    for label, opts, faults in configs:
        rows.append((label, closed_loop(lambda opts=opts: ftik.QPController(robot, solver, **opts), faults)[0]))
    # the library API per tick, on the recorded states (each a QP of its own: no closed loop needed)
    # (each against the step, timed tick by tick in turn with it: a load that drifts during the
    # run weighs on both alike)
    for name in ("exact", solver):
        lib_solver = ftik.Solver(name)
        locked = [list(kn.locked) for kn in rec.known]
        targets = [qp.target_velocity.copy() for qp in rec.qps]

        def library(k: int, s: ftik.Solver = lib_solver, v: list = targets, lk: list = locked) -> object:
            return s.solve(ftik.build_qp(robot, qs[k], v[k], locked=lk[k]))

        ticks, lib = interleaved_ns([replay(ftik.QPController(robot, name), rec), library], n)
        rows.append((f"QPController.step ({name}, recorded states)", ticks))
        rows.append((f"build_qp + Solver.solve ({name})", lib))
    # a real-time loop's clock: off the grid t = k dt by a few µs (a quarter tick would make the
    # recorded states' commands jerk against the acceleration windows: other QPs, not the clock)
    jittered = np.asarray(rec.t, dtype=float) + np.random.default_rng(0).uniform(-JITTER_S, JITTER_S, n)
    jittered[0] = rec.t[0]
    user_path = ftik.CallablePath(rec.path.position, rec.path.duration, rec.path.velocity)
    on_grid, off_grid, in_python = interleaved_ns([
        replay(ftik.QPController(robot, solver), rec),
        replay(ftik.QPController(robot, solver), rec, times=jittered),
        replay(ftik.QPController(robot, solver), rec, times=jittered, path=user_path),
    ], n)  # fmt: skip
    rows.append((f"step on the grid ({solver}, in turn with the two below)", on_grid))
    rows.append((f"step at jittered clock times ({solver})", off_grid))
    rows.append((f"  the same, user path (Python target, {solver})", in_python))
    qp_args = [(qp.jacobian.copy(), qp.target_velocity.copy(), qp.lower.copy(), qp.upper.copy()) for qp in rec.qps]
    rows.append(("FaultSetQP(J, v, lo, hi)", per_tick_ns(lambda k: ftik.FaultSetQP(*qp_args[k]), n)))
    cold = ftik.Solver("exact", warm_start=False)
    rows.append(("exact solve of it (cold)", per_tick_ns(lambda k: cold.solve(rec.qps[k]), n)))
    inf_ticks, inf_traj = closed_loop(lambda: ftik.QPController(robot, solver), scenario="circle-joint4-lock",
                                      duration=max(args.duration, 3.0))
    unreachable = np.asarray(inf_traj.fallback, dtype=bool)
    rows.append(("circle-joint4-lock feasible ticks", inf_ticks[~unreachable]))
    rows.append(("circle-joint4-lock infeasible ticks", inf_ticks[unreachable]))

    print(f"\nper tick [µs]: QPController.step in closed loop ({args.duration:g} s of paper-circle, per tick the median"
          f" of 3 runs; the library loop and FK+J on {n} recorded states)")
    base = float(np.median(plain))
    print(f"{'what':40s} {'median':>8s} {'p99':>8s} {'max':>8s} {'/plain':>7s}   [µs]")
    print(
        f"{'FK+J (computeFrameJacobian)':40s} {stats(fkj)[0]:8.2f} {stats(fkj)[1]:8.2f} {stats(fkj)[2]:8.2f}"
        f" {float(np.median(fkj)) / base:7.2f}"
    )
    for label, ns in rows:
        med, p99, mx = stats(ns)
        print(f"{label:40s} {med:8.2f} {p99:8.2f} {mx:8.2f} {med * 1e3 / base:7.2f}")
    fk = float(np.median(fkj))
    med = dict((label, float(np.median(ns))) for label, ns in rows)
    print("\nratios (medians)")
    print(f"  plain tick / FK+J                         {base / fk:6.2f}")
    for label, _, _ in configs:
        print(f"  {label + ' / plain':40s} {med[label] / base:6.2f}")
    for name in ("exact", solver):
        r = med[f"build_qp + Solver.solve ({name})"] / med[f"QPController.step ({name}, recorded states)"]
        print(f"  {'library loop / step (' + name + ')':40s} {r:6.2f}")
    on_grid = med[f"step on the grid ({solver}, in turn with the two below)"]
    r = med[f"step at jittered clock times ({solver})"] / on_grid
    print(f"  {'jittered clock / on the grid (' + solver + ')':40s} {r:6.2f}")
    r = med[f"  the same, user path (Python target, {solver})"] / on_grid
    print(f"  {'  user path (Python) / on the grid':40s} {r:6.2f}")
    r = med["FaultSetQP(J, v, lo, hi)"] / med["exact solve of it (cold)"]
    print(f"  {'FaultSetQP(...) / exact cold solve':40s} {r:6.2f}")
    r = med["circle-joint4-lock infeasible ticks"] / med["circle-joint4-lock feasible ticks"]
    print(f"  {'infeasible / feasible tick':40s} {r:6.2f}")

    # whole loops
    dt = sc.dt
    T = int(round(dur / dt)) + 1
    schedule = ftik.FaultSchedule.of(list(sc.faults), robot)
    known_at = [ftik.faults.known_faults(schedule.state(k * dt, robot.nq), robot.nq, ()) for k in range(T)]
    ctrl = ftik.QPController(robot, solver)

    def bare() -> None:
        ctrl.reset(path, dt, sc.q0)
        q = np.array(sc.q0, dtype=float)
        for k in range(T):
            u = ctrl.step(q, k * dt, known_at[k]).command
            q = q + dt * np.where(known_at[k].mask, 0.0, u)

    def sim(
        aware: bool = True,
        kp: float | None = None,
        plant: Callable[[], Any] | None = None,
        observer: Callable[[], Any] | None = None,
    ) -> Callable[[], object]:
        def run() -> object:
            return ftik.simulate(
                robot,
                path,
                list(sc.faults),
                ftik.QPController(robot, solver, kp=kp),
                dt=dt,
                duration=dur,
                q0=sc.q0,
                aware=aware,
                plant=None if plant is None else plant(),
                observer=None if observer is None else observer(),
            )

        return run

    def realistic_observer() -> Any:
        return ftik.FaultObserver.for_plant(ftik.Plant.realistic(), probe=True)

    loops = [
        ("bare step loop", bare),
        ("simulate, fault-aware", sim()),
        ("+ FaultObserver() (unaware)", sim(aware=False, observer=ftik.FaultObserver)),
        ("+ FaultObserver(probe=True)", sim(aware=False, observer=lambda: ftik.FaultObserver(probe=True))),
        (
            "realistic plant + observer + probes",
            sim(aware=False, kp=50.0, plant=lambda: ftik.Plant.realistic(seed=0), observer=realistic_observer),
        ),
    ]
    print(f"\nwhole loops, {dur:g} s of paper-circle ({T} ticks), median of {args.repeat} runs")
    print(f"{'loop':40s} {'per tick [µs]':>14s} {'ratio':>8s}")
    walls = {}
    for label, fn in loops:
        walls[label] = loop_s(fn, args.repeat) / T
    ref = {
        "simulate, fault-aware": "bare step loop",
        "+ FaultObserver() (unaware)": "simulate, fault-aware",
        "+ FaultObserver(probe=True)": "simulate, fault-aware",
        "realistic plant + observer + probes": "simulate, fault-aware",
    }
    for label, _ in loops:
        against = ref.get(label)
        ratio = f"{walls[label] / walls[against]:8.2f}" if against else f"{'':8s}"
        print(f"{label:40s} {walls[label] * 1e6:14.2f} {ratio}  {'/ ' + against if against else ''}")

    if args.campaign:
        from ftik.tools.campaign import run_campaign

        t0 = time.perf_counter()
        result = run_campaign()
        wall = time.perf_counter() - t0
        ticks = sum(int(r.ticks or 0) for r in result.rows)
        floor = ticks * fk * 1e-9 / 2
        print(
            f"\ncampaign default grid ({len(result.rows)} runs, 2 workers): wall {wall:.1f} s "
            f"(grid alone {result.wall_time_s:.1f} s), {ticks} ticks, floor {floor:.2f} s, "
            f"wall / floor = {wall / floor:.1f}, grid / floor = {result.wall_time_s / floor:.1f}"
        )


if __name__ == "__main__":
    main()
