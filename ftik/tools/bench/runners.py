"""Per-controller timing passes over the recorded problems, picked by the controller object:

- :class:`QPRunner` — a :class:`ftik.QPController` (any :class:`ftik.Solver`: a registered backend
  or a baseline wrapped as one): a per-problem :meth:`Solver.solve` pass, the library's **bare
  call** on the same problems when :mod:`ftik.tools.bench.bare` has one, and a tick pass
  (:meth:`QPController.step` at the recorded states);
- :class:`PinkRunner` — a :class:`~ftik.controllers.pink.PinkController`: pink's own
  ``solve_ik`` per problem, and ``Configuration.update`` + ``solve_ik`` per tick;
- :class:`MinkRunner` — a :class:`~ftik.controllers.mink.MinkController`: ftik's checked call of
  mink's ``solve_ik`` per problem beside the bare ``mink.solve_ik`` on the same configuration
  (the bare call: their ratio is ftik's glue), and ``MinkController.step`` per tick;
- :class:`PeerRunner` — a :class:`~ftik.controllers.placo.PlacoController` or
  :class:`~ftik.controllers.drake.DrakeController`: as for mink, ftik's checked call per problem
  beside the library's bare call on the same state (placo's ``solver.solve``, Drake's
  ``DoDifferentialInverseKinematics``), and the controller's ``step`` per tick;
- :class:`ClosedLoopRunner` — any other :class:`ftik.Controller` (the closed-loop PDNN): no
  per-problem answer, its ticks timed in its closed loop;
- :class:`FloorRunner` — the FK+J floor: one ``pinocchio.computeFrameJacobian`` per recorded ``q``.

:func:`runner_for` picks the runner. Every runner keeps all its samples (ns) per timed pass.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ftik.controllers import Controller, QPController
from ftik.controllers.baselines import BaselineSolver
from ftik.controllers.drake import DrakeController  # these import their library only when one is built
from ftik.controllers.mink import MinkController, MinkIK
from ftik.controllers.pink import PinkController
from ftik.controllers.placo import PlacoController, step_box
from ftik.qp import FaultSetQP
from ftik.solvers import registered_solvers
from ftik.trajectory import Trajectory

from .record import Recording
from .results import DEVIATION_BOUND, BenchRecord, Stats, TimingSplit

Array = NDArray[np.float64]
#: A bare call: the library's own API on a :class:`FaultSetQP`, returning ``u`` [rad/s] (n,).
BareCall = Callable[[FaultSetQP], Array]

#: Caveats printed with a controller's row, by name.
NOTES = {
    "pinv": "no bounds: violations reported, not clipped",
    "unaware-qp": "identical problems: x is the locked plant's motion, compared with exact of the true problem; "
    "closed loop = the plant locks what the unaware QP commands",
    "pink": "soft FrameTask (cost), locks frozen by a custom pink Limit imposing ftik's box; "
    "pink's Jlog6-based task Jacobian differs from J at O(|r_d - r|)",
    "mink": "soft FrameTask (cost) on the MuJoCo model, mink's ConfigurationLimit (gain beta dt) + VelocityLimit, "
    "DofFreezingTask for locks; answers checked against ftik's box (rejected: failure); "
    "mink's jlog-based task Jacobian differs from J at O(|r_d - r|); with a scene, mink's CollisionAvoidanceLimit "
    "on the same capsules and obstacles as MuJoCo geoms (gain xi dt^2/(d_i - d_s): ftik's damper where d > d_s; "
    "no push-apart at d <= d_s, parent-child pairs dropped)",
    "placo": "hard position task, URDF joint limits (reached within one step: no beta slow-down) + velocity limits, "
    "locks masked (mask_dof); raises on an infeasible problem (tick failed, command 0); answers checked against "
    "placo's own box",
    "drake": "DoDifferentialInverseKinematics on a MultibodyPlant, translational velocity only, URDF position limits "
    "(reached within one step), locks as velocity bounds [0, 0], OSQP eps 1e-10; out of reach it scales the "
    "motion down (kStuck under 1 %) instead of a least-squares motion; answers checked against Drake's own box",
    "pdnn-rest": "identical problems: the recorded QPs hold no repetitive-motion shift, so the solve and deviation "
    "columns are the pdnn backend's; the tick and the closed loop are this controller's",
    "pdnn-accel": "identical problems: the recorded QPs hold the recording's acceleration windows, not this "
    "controller's, so the solve and deviation columns are the pdnn backend's; the tick and the closed loop are "
    "this controller's",
    "pdnn-ode": "closed loop only: no per-problem answer, deviation from exact N/A; "
    "tick = ClosedLoopPDNN.advance timed by ftik.simulate",
}


def bare_calls() -> dict[str, tuple[str, Callable[[], BareCall]]]:
    """Backend name -> (bare-call name, factory of the bare call), from ``ftik.tools.bench.bare``:
    its ``BARE_CALLS`` (name -> factory) and, when present, ``FTIK_TO_BARE`` (backend name ->
    the ``BARE_CALLS`` name it is timed against; without it a backend's own name is looked up).
    ``{}`` while that module is not there (the bare-call column is then empty)."""
    try:
        module = importlib.import_module("ftik.tools.bench.bare")
    except ImportError:
        return {}
    calls: dict[str, Callable[[], BareCall]] = dict(getattr(module, "BARE_CALLS", {}))
    mapping: dict[str, str] = {name: name for name in calls}
    mapping.update(getattr(module, "FTIK_TO_BARE", {}))
    return {backend: (bare, calls[bare]) for backend, bare in mapping.items() if bare in calls}


def _err(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:300]


def _us(ns: NDArray[np.int64]) -> Array:
    return ns.astype(float) / 1e3


class Runner:
    """One controller's measurements: fills :attr:`record` and the sample arrays (ns, one row per
    timed pass). The base runs nothing (a controller that could not be set up)."""

    #: Whether it has a per-problem pass (and takes part in the interleaved timed passes).
    per_problem = False

    def __init__(self, name: str, kind: str, rec: Recording, repeat: int) -> None:
        self.record = BenchRecord(name, kind, problems=len(rec), notes=[NOTES[name]] if name in NOTES else [])
        self.rec = rec
        self.solve_ns = np.zeros((repeat, len(rec)), dtype=np.int64)
        self.tick_ns = np.zeros((repeat, len(rec)), dtype=np.int64)
        self.bare_ns: NDArray[np.int64] | None = None
        self.iterations: list[int] = []
        self.timed = False

    @property
    def name(self) -> str:
        return self.record.solver

    def fail(self, exc: BaseException, where: str) -> None:
        if self.record.error is None:
            self.record.error = f"{where}: {_err(exc)}"

    def warmup(self) -> None:
        """Untimed pass over every problem and tick."""

    def timed_pass(self, rep: int) -> None:
        """Timed pass ``rep`` over every problem, then every tick."""

    def closed_loop(self, duration: float | None) -> Trajectory | None:
        """The controller's own closed loop of the scenario (``None``: nothing to run)."""
        return None

    def accuracy(self, xs: list[Array], found: list[bool]) -> None:
        """Fill the identical-problem accuracy columns from the first pass's answers."""
        dev = res = viol = locked_v = rows = 0.0
        for qp, ref, feasible, x in zip(self.rec.qps, self.rec.reference, self.rec.feasible, xs, strict=True):
            dev = max(dev, float(np.max(np.abs(x - ref))))
            if feasible:
                res = max(res, qp.equality_residual(x))
            viol = max(viol, qp.bound_violation(x))
            rows = max(rows, qp.row_violation(x))
            lk = qp.locked
            if lk.any():
                locked_v = max(locked_v, float(np.max(np.abs(x[lk]))))
        r = self.record
        r.max_deviation_from_exact, r.max_equality_residual = dev, res
        r.max_bound_violation, r.max_locked_velocity = viol, locked_v
        r.within_bound = dev <= DEVIATION_BOUND
        r.max_row_violation = rows if self.rec.scenario.watches_collisions else None
        r.failures = int(sum(not f for f in found))

    def finish(self, floor: Stats | None) -> None:
        """Turn the samples into the record's statistics (after every timed pass)."""
        r = self.record
        if not self.timed or r.error is not None:
            return
        solve, tick = _us(self.solve_ns), _us(self.tick_ns)
        r.set_stats("solve", Stats.of(solve))
        r.set_stats("tick", Stats.of(tick))
        feas = self.rec.feasible
        r.feasible_ticks = TimingSplit.of(int(feas.sum()), solve[:, feas], tick[:, feas])
        r.infeasible_ticks = TimingSplit.of(int((~feas).sum()), solve[:, ~feas], tick[:, ~feas])
        if self.rec.scenario.watches_collisions:
            act = self.rec.row_active
            r.active_row_ticks = TimingSplit.of(int(act.sum()), solve[:, act], tick[:, act])
        if self.bare_ns is not None:
            bare = _us(self.bare_ns)
            r.set_stats("bare", Stats.of(bare))
            sel = feas if feas.any() else np.ones_like(feas)
            r.bare_overhead = float(np.median(solve[:, sel]) / max(float(np.median(bare[:, sel])), 1e-12))
        self.finish_iterations()
        self.finish_floor(floor)

    def finish_iterations(self) -> None:
        its = [i for i in self.iterations if i >= 0]
        st = Stats.of(np.array(its)) if its else None
        if st is not None:
            self.record.median_iterations, self.record.p99_iterations = st.median, st.p99
            self.record.max_iterations = st.max

    def finish_floor(self, floor: Stats | None) -> None:
        r = self.record
        if floor is not None and r.median_tick_us is not None and r.p99_tick_us is not None:
            r.tick_over_floor = r.median_tick_us / floor.median
            r.p99_tick_over_floor = r.p99_tick_us / floor.p99


class QPRunner(Runner):
    """A :class:`ftik.QPController`: solve pass, bare-call pass (when there is one), tick pass.

    Args:
        name: The name the user gave.
        controller: The controller; its :attr:`~ftik.QPController.solver` is the one solved with.
        rec: The recorded problems.
        repeat: Timed passes.
        bare: ``(name, factory)`` of the library's bare call for this backend, or ``None``.
    """

    per_problem = True

    def __init__(
        self,
        name: str,
        controller: QPController,
        rec: Recording,
        repeat: int,
        bare: tuple[str, Callable[[], BareCall]] | None,
    ) -> None:
        registered = name in registered_solvers() and not isinstance(controller.solver, BaselineSolver)
        super().__init__(name, "backend" if registered else "baseline", rec, repeat)
        self.controller = controller
        self.solver = controller.solver
        self.record.tolerances = self.solver.tolerances
        self.record.description = self.solver.spec.description
        self.backend_s: list[float] = []
        self.bare = None if bare is None else bare[1]
        if bare is not None:
            self.bare_ns = np.zeros_like(self.solve_ns)
            self.record.bare_call, self.record.bare_failures = bare[0], 0

    def warmup(self) -> None:
        t0 = time.perf_counter()
        try:
            self._solve_pass(None)
            self._bare_pass(None)
            self._tick_pass(None)
        except Exception as exc:  # noqa: BLE001 - one failing solver must not stop the bench
            self.fail(exc, "warm-up")
        self.record.warmup_s = time.perf_counter() - t0

    def timed_pass(self, rep: int) -> None:
        if self.record.error is not None:
            return
        try:
            self._solve_pass(rep)
            self._bare_pass(rep)
            self._tick_pass(rep)
            self.timed = True
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, f"timed pass {rep}")

    def _solve_pass(self, rep: int | None) -> None:
        solver, out = self.solver, self.solve_ns
        solver.reset()
        clock = time.perf_counter_ns
        xs: list[Array] = []
        found: list[bool] = []
        for i, qp in enumerate(self.rec.qps):
            t0 = clock()
            sol = solver.solve(qp)
            t1 = clock()
            if rep is not None:
                out[rep, i] = t1 - t0
                if rep == 0:
                    xs.append(sol.x)
                    found.append(sol.found)
                    self.backend_s.append(sol.backend_time_s)
                    self.iterations.append(-1 if sol.iterations is None else int(sol.iterations))
        if rep == 0:
            self.accuracy(xs, found)
            self.record.median_backend_us = float(np.nanmedian(self.backend_s)) * 1e6

    def _bare_pass(self, rep: int | None) -> None:
        """The library's bare call on the same problems; a fresh call object per pass (the bare
        counterpart of :meth:`Solver.reset`), created outside the clock."""
        if self.bare is None:
            return
        try:
            call = self.bare()
        except Exception as exc:  # noqa: BLE001 - e.g. the library is not installed: leave the column empty
            self.record.notes.append(f"bare call unavailable: {_err(exc)}")
            self.bare, self.bare_ns, self.record.bare_failures = None, None, None
            self.record.bare_call = None
            return
        out = self.bare_ns
        assert out is not None
        clock = time.perf_counter_ns
        xs: list[Array | None] = []
        for i, qp in enumerate(self.rec.qps):
            t0 = clock()
            try:
                x = call(qp)
            except Exception:  # noqa: BLE001 - a library may raise on an infeasible problem
                x = None
            t1 = clock()
            if rep is not None:
                out[rep, i] = t1 - t0
                if rep == 0:
                    xs.append(x)
        if rep == 0:
            dev, fails = 0.0, 0
            for x, ref, feasible in zip(xs, self.rec.reference, self.rec.feasible, strict=True):
                if x is None or not np.all(np.isfinite(x)):
                    fails += 1
                elif feasible:
                    dev = max(dev, float(np.max(np.abs(np.asarray(x) - ref))))
            self.record.bare_max_deviation_from_exact, self.record.bare_failures = dev, fails

    def _tick_pass(self, rep: int | None) -> None:
        ctrl, rec, out = self.controller, self.rec, self.tick_ns
        ctrl.reset(rec.path, rec.dt, rec.q[0])
        clock = time.perf_counter_ns
        step = ctrl.step
        for k in range(len(rec)):
            q, t, known = rec.q[k], float(rec.t[k]), rec.known[k]
            t0 = clock()
            step(q, t, known)
            t1 = clock()
            if rep is not None:
                out[rep, k] = t1 - t0

    def closed_loop(self, duration: float | None) -> Trajectory:
        rec = self.rec
        return rec.closed_loop(self.controller, duration)


class PinkRunner(Runner):
    """pink's ``solve_ik`` on the recorded states (see :class:`ftik.controllers.pink.PinkIK`)."""

    per_problem = True

    def __init__(self, name: str, controller: PinkController, rec: Recording, repeat: int) -> None:
        super().__init__(name, "baseline", rec, repeat)
        self.controller = controller
        self.ik = controller.ik
        self.ik.dt = rec.dt
        self.record.tolerances = dict(controller.tolerances)
        self.record.description = controller.description

    def warmup(self) -> None:
        t0 = time.perf_counter()
        try:
            self._pass(None)
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, "warm-up")
        self.record.warmup_s = time.perf_counter() - t0

    def timed_pass(self, rep: int) -> None:
        if self.record.error is not None:
            return
        try:
            self._pass(rep)
            self.timed = True
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, f"timed pass {rep}")

    def _pass(self, rep: int | None) -> None:
        rec, ik, clock = self.rec, self.ik, time.perf_counter_ns
        ik.dt = rec.dt
        xs: list[Array] = []
        found: list[bool] = []
        n = rec.robot.nq
        for k, qp in enumerate(rec.qps):
            ik.update(rec.q[k], rec.targets[k], qp.lower, qp.upper)
            t0 = clock()
            try:
                x, ok = ik.solve(), True
            except Exception:  # noqa: BLE001 - pink's NoSolutionFound or the QP solver's errors
                x, ok = np.zeros(n), False
            t1 = clock()
            t2 = clock()
            ik.update(rec.q[k], rec.targets[k], qp.lower, qp.upper)
            try:
                ik.solve()
            except Exception:  # noqa: BLE001
                pass
            t3 = clock()
            if rep is not None:
                self.solve_ns[rep, k] = t1 - t0
                self.tick_ns[rep, k] = t3 - t2
                if rep == 0:
                    xs.append(x)
                    found.append(ok)
        if rep == 0:
            self.accuracy(xs, found)

    def closed_loop(self, duration: float | None) -> Trajectory:
        rec = self.rec
        return rec.closed_loop(self.controller, duration)


class MinkRunner(Runner):
    """mink on the recorded states (see :class:`ftik.controllers.mink.MinkIK`): per problem,
    ftik's checked call (``solve``) and, on the same configuration, the bare ``mink.solve_ik``
    (``bare``); per tick, :meth:`MinkController.step` (``tick``)."""

    per_problem = True

    def __init__(self, name: str, controller: MinkController, rec: Recording, repeat: int) -> None:
        super().__init__(name, "baseline", rec, repeat)
        self.controller = controller
        self.ik = controller.ik
        self.record.tolerances = dict(controller.tolerances)
        self.record.description = controller.description
        self.bare_ns = np.zeros_like(self.solve_ns)
        self.record.bare_call, self.record.bare_failures = "mink.solve_ik", 0

    def warmup(self) -> None:
        t0 = time.perf_counter()
        try:
            self._pass(None)
            self._tick_pass(None)
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, "warm-up")
        self.record.warmup_s = time.perf_counter() - t0

    def timed_pass(self, rep: int) -> None:
        if self.record.error is not None:
            return
        try:
            self._pass(rep)
            self._tick_pass(rep)
            self.timed = True
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, f"timed pass {rep}")

    def _pass(self, rep: int | None) -> None:
        rec, ik, clock = self.rec, self.ik, time.perf_counter_ns
        ik.set_dt(rec.dt)
        n = rec.robot.nq
        xs: list[Array] = []
        found: list[bool] = []
        bare: list[Array | None] = []
        out, bare_out = self.solve_ns, self.bare_ns
        assert bare_out is not None
        for k, qp in enumerate(rec.qps):
            known = rec.known[k]
            ik.update(rec.q[k], rec.targets[k], known)
            if k % 2:  # alternate which call goes first, so neither always finds the caches warm
                t2 = clock()
                xb = _bare(ik)
                t3 = clock()
            t0 = clock()
            x = ik.solve(qp.lower, qp.upper, known.mask)
            t1 = clock()
            if not k % 2:
                t2 = clock()
                xb = _bare(ik)
                t3 = clock()
            if rep is not None:
                out[rep, k] = t1 - t0
                bare_out[rep, k] = t3 - t2
                if rep == 0:
                    xs.append(np.zeros(n) if x is None else x)
                    found.append(x is not None)
                    bare.append(xb)
        if rep == 0:
            self.accuracy(xs, found)
            dev, fails = 0.0, 0
            for xb, ref, feasible in zip(bare, rec.reference, rec.feasible, strict=True):
                if xb is None or not np.all(np.isfinite(xb)):
                    fails += 1
                elif feasible:
                    dev = max(dev, float(np.max(np.abs(xb - ref))))
            self.record.bare_max_deviation_from_exact, self.record.bare_failures = dev, fails

    def _tick_pass(self, rep: int | None) -> None:
        ctrl, rec, out = self.controller, self.rec, self.tick_ns
        ctrl.reset(rec.path, rec.dt, rec.q[0])
        clock = time.perf_counter_ns
        step = ctrl.step
        for k in range(len(rec)):
            q, t, known = rec.q[k], float(rec.t[k]), rec.known[k]
            t0 = clock()
            step(q, t, known)
            t1 = clock()
            if rep is not None:
                out[rep, k] = t1 - t0

    def closed_loop(self, duration: float | None) -> Trajectory:
        rec = self.rec
        return rec.closed_loop(self.controller, duration)


def _bare(ik: MinkIK) -> Array | None:
    """mink's bare ``solve_ik`` at the last update, ``None`` when it raises."""
    try:
        return ik.bare()
    except Exception:  # noqa: BLE001 - mink's NoSolutionFound or the QP solver's errors
        return None


class PeerRunner(Runner):
    """placo or Drake on the recorded states: per problem, ftik's checked call (``solve``: the
    controller's ``ik.solve`` against the peer's own box, :func:`ftik.controllers.placo.step_box`,
    after an untimed ``ik.update``) and, on the same state, the library's own tick as its user
    writes it (``bare``: ``ik.update`` + ``ik.bare()``: state, its kinematics, target, solve; its
    answer turned into ``u`` outside the clock); per tick, the controller's ``step`` (``tick``:
    that and ftik's box and Pinocchio kinematics for the record)."""

    per_problem = True

    def __init__(self, name: str, controller: PlacoController | DrakeController, rec: Recording, repeat: int,
                 bare_call: str) -> None:  # fmt: skip
        super().__init__(name, "baseline", rec, repeat)
        self.controller = controller
        self.ik = controller.ik
        self.record.tolerances = dict(controller.tolerances)
        self.record.description = controller.description
        self.bare_ns = np.zeros_like(self.solve_ns)
        self.record.bare_call, self.record.bare_failures = bare_call, 0
        robot = rec.robot
        self.boxes = [step_box(robot, rec.q[k], rec.known[k], rec.dt) for k in range(len(rec))]

    def warmup(self) -> None:
        t0 = time.perf_counter()
        try:
            self._pass(None)
            self._tick_pass(None)
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, "warm-up")
        self.record.warmup_s = time.perf_counter() - t0

    def timed_pass(self, rep: int) -> None:
        if self.record.error is not None:
            return
        try:
            self._pass(rep)
            self._tick_pass(rep)
            self.timed = True
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, f"timed pass {rep}")

    def _pass(self, rep: int | None) -> None:
        rec, ik, clock = self.rec, self.ik, time.perf_counter_ns
        ik.set_dt(rec.dt)
        n = rec.robot.nq
        xs: list[Array] = []
        found: list[bool] = []
        bare: list[Array | None] = []
        out, bare_out = self.solve_ns, self.bare_ns
        assert bare_out is not None
        for k in range(len(rec)):
            q, target, known = rec.q[k], rec.targets[k], rec.known[k]
            lower, upper = self.boxes[k]
            if k % 2:  # alternate which call goes first, so neither always finds the caches warm
                t2 = clock()
                raw = _peer_tick(ik, q, target, known)
                t3 = clock()
            ik.update(q, target, known)
            t0 = clock()
            x = ik.solve(lower, upper, known.mask)
            t1 = clock()
            if not k % 2:
                t2 = clock()
                raw = _peer_tick(ik, q, target, known)
                t3 = clock()
            if rep is not None:
                out[rep, k] = t1 - t0
                bare_out[rep, k] = t3 - t2
                if rep == 0:
                    xs.append(np.zeros(n) if x is None else x)
                    found.append(x is not None)
                    bare.append(None if raw is None else ik.velocity(raw))
        if rep == 0:
            self.accuracy(xs, found)
            dev, fails = 0.0, 0
            for xb, ref, feasible in zip(bare, rec.reference, rec.feasible, strict=True):
                if xb is None or not np.all(np.isfinite(xb)):
                    fails += 1
                elif feasible:
                    dev = max(dev, float(np.max(np.abs(xb - ref))))
            self.record.bare_max_deviation_from_exact, self.record.bare_failures = dev, fails

    def finish(self, floor: Stats | None) -> None:
        super().finish(floor)
        self.record.bare_overhead = None  # the bare column is the peer's whole tick, not the same call

    def _tick_pass(self, rep: int | None) -> None:
        ctrl, rec, out = self.controller, self.rec, self.tick_ns
        ctrl.reset(rec.path, rec.dt, rec.q[0])
        clock = time.perf_counter_ns
        step = ctrl.step
        for k in range(len(rec)):
            q, t, known = rec.q[k], float(rec.t[k]), rec.known[k]
            t0 = clock()
            step(q, t, known)
            t1 = clock()
            if rep is not None:
                out[rep, k] = t1 - t0

    def closed_loop(self, duration: float | None) -> Trajectory:
        rec = self.rec
        return rec.closed_loop(self.controller, duration)


def _peer_tick(ik: Any, q: Array, target: Array, known: Any) -> Any:
    """The peer's own tick, as its user writes it: ``ik.update`` (its state, kinematics, target,
    masks or limits) and its bare call; ``None`` when that raises (placo's QPError)."""
    ik.update(q, target, known)
    try:
        return ik.bare()
    except Exception:  # noqa: BLE001 - placo raises RuntimeError on an infeasible problem
        return None


class ClosedLoopRunner(Runner):
    """A controller with no per-problem answer (the closed-loop PDNN (10)): closed loop only, its
    ticks timed by itself (``Step.solve_time_s``, as :func:`ftik.simulate` records it)."""

    def __init__(self, name: str, controller: Controller, rec: Recording, repeat: int) -> None:
        super().__init__(name, "closed-loop", rec, repeat)
        self.controller = controller
        self.record.problems = None
        doc = (type(controller).__doc__ or type(controller).__name__).strip().splitlines()[0]
        self.record.description = str(getattr(controller, "description", "") or doc)
        tol = getattr(controller, "tolerances", None)
        self.record.tolerances = dict(tol) if tol else None

    def warmup(self) -> None:
        """A short untimed closed loop (numba compiles or loads its cache there)."""
        t0 = time.perf_counter()
        try:
            self.rec.closed_loop(self.controller, 0.02)
        except Exception as exc:  # noqa: BLE001
            self.fail(exc, "warm-up")
        self.record.warmup_s = time.perf_counter() - t0

    def closed_loop(self, duration: float | None) -> Trajectory:
        rec = self.rec
        traj = rec.closed_loop(self.controller, duration)
        tick = traj.solve_time_s * 1e6
        r = self.record
        r.set_stats("tick", Stats.of(tick))
        fb = traj.fallback
        r.feasible_ticks = TimingSplit.of(int((~fb).sum()), None, tick[~fb])
        r.infeasible_ticks = TimingSplit.of(int(fb.sum()), None, tick[fb])
        self.iterations = [int(i) for i in traj.iterations]
        self.finish_iterations()
        self.tick_ns = np.round(tick * 1e3).astype(np.int64)[None, :]
        self.timed = True
        return traj


class FloorRunner:
    """The FK+J floor: one ``pinocchio.computeFrameJacobian`` (forward kinematics included) at each
    recorded ``q``, on its own ``pin.Data`` (the robot's is left alone)."""

    def __init__(self, rec: Recording, repeat: int) -> None:
        robot = rec.robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.frame = robot.frame_id
        self.q = [np.ascontiguousarray(q) for q in rec.q]
        self.ns = np.zeros((repeat, len(rec)), dtype=np.int64)

    def timed_pass(self, rep: int | None) -> None:
        model, data, frame, out = self.model, self.data, self.frame, self.ns
        jacobian, ref = pin.computeFrameJacobian, pin.LOCAL_WORLD_ALIGNED
        clock = time.perf_counter_ns
        for k, q in enumerate(self.q):
            t0 = clock()
            jacobian(model, data, q, frame, ref)
            t1 = clock()
            if rep is not None:
                out[rep, k] = t1 - t0

    def stats(self) -> Stats | None:
        return Stats.of(_us(self.ns))


def runner_for(
    name: str,
    controller: Controller,
    rec: Recording,
    repeat: int,
    bare: dict[str, tuple[str, Callable[[], BareCall]]],
) -> Runner:
    """The runner for ``controller``, by what it is (not by its name)."""
    if isinstance(controller, QPController):
        return QPRunner(name, controller, rec, repeat, bare.get(name))
    if isinstance(controller, PinkController):
        return PinkRunner(name, controller, rec, repeat)
    if isinstance(controller, MinkController):
        return MinkRunner(name, controller, rec, repeat)
    if isinstance(controller, PlacoController):
        return PeerRunner(name, controller, rec, repeat, "placo update_kinematics + solve")
    if isinstance(controller, DrakeController):
        return PeerRunner(name, controller, rec, repeat, "drake SetPositions + DiffIK")
    return ClosedLoopRunner(name, controller, rec, repeat)
