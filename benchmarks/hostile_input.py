"""Hostile input (issue 14): seeded random cases at every public entry point, classified.

Entry points: ``FaultSetQP``, ``build_qp``, ``ftik.solve`` on every available backend, the
``Robot`` methods (``position``, ``jacobian``, ``kinematics``, ``frame``, ``joint_index``), the
paths and faults (``Circle``, ``Polyline``, ``square``, ``JointLock``,
``LossOfEffectiveness``), short ``ftik.simulate`` runs, the CLI (``ftik.tools.cli.main``
with bad arguments) and ``ftik.load_robot`` on malformed URDF files (:data:`MALFORMED_URDFS`, each
with the words its message must hold, then random mutations of valid files: attributes deleted or
set to garbage, elements removed or repeated, the text cut short; random ``ee_frame``, ``joints``
and ``velocity_limits``), also through ``ftik run --robot``; the obstacles (``Sphere``,
``Capsule``, ``Box``, ``HalfSpace`` with bad centres, points, radii, half extents, normals,
rotations, names) and the scenes that take them (``QPController`` and three of its ticks,
``build_qp``, ``ftik.collision.clearance``, ``Robot.with_capsules``: scenes that are not
sequences of shapes, capsules on unknown frames, bad self-collision pairs, a ``self_collision``
that is not a bool or asks a robot without pairs, bad damper distances, ``d_s >= d_i``).

Outcome classes per case:

* ``optimal`` / ``infeasible+fallback`` / ``time_limit+fallback`` / ``failed`` — an answer
  (for a solve: its status; a simulation: its worst tick);
* ``answered`` — a non-solver call returned (finite output);
* ``invalid`` — a clear :class:`ftik.FtikError` (``InvalidInput`` ...); for the CLI exit code 2
  with ``ftik: error:`` or argparse's ``usage:``, no traceback;
* ``crash`` — any other exception (or a CLI traceback / other exit code).

Flags counted on top (expected 0 everywhere): ``nan`` (non-finite output), ``locked_moved`` (a
joint with ``lower == upper`` not returned exactly at its bound, or a locked joint moving in a
simulation), ``printed`` (anything written to file descriptors 1/2 during a library call: C
solvers print there, not to ``sys.stdout``); for the obstacles and scenes, whose generator
knows which fields it broke: ``accepted_bad`` (bad input answered), ``unnamed`` (an
``InvalidInput`` that names none of the broken fields), ``refused_good`` (good input refused).

Solve cases are in the documented range of ``FaultSetQP`` (0 or 1e-150 <= |x| <= 1e12):
magnitudes log-uniform over the whole range, zero and repeated Jacobian rows, locked joints at
non-zero values, pinned boxes, reachable and unreachable targets. Each backend keeps one
:class:`ftik.Solver` over all its cases (warm state carried from one hostile problem to the next,
as in a controller); ``pdnn`` goes through ``ftik.solve`` (a cold solve per call). The solve time
reported is the wall time of the call, after one warm-up call per backend (imports, numba
compilation).

Run: ``python benchmarks/hostile_input.py [--scale 1.0] [--seed 0] [--json out.json]``; scale 1
is the full set (>= 10 000 cases), ``tests/test_hostile.py`` runs a small slice of it.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import json
import os
import sys
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import ftik
from ftik.qp import MAX_MAGNITUDE, MIN_MAGNITUDE
from ftik.scenarios import THETA0

Array = NDArray[np.float64]

#: Cases per entry point at ``scale=1`` (solve: per backend).
FULL_COUNTS = {"FaultSetQP": 2000, "build_qp": 1000, "solve": 600, "Robot": 1200, "paths+faults": 1200,
               "simulate": 120, "cli": 300, "urdf": 1500, "shapes": 2000, "scene": 600}
NONFINITE = (np.nan, np.inf, -np.inf)
_LIBC = ctypes.CDLL(None)


@dataclass
class Tally:
    """Counts of one entry point (or backend)."""

    cases: int = 0
    outcomes: Counter[str] = field(default_factory=Counter)
    flags: Counter[str] = field(default_factory=Counter)
    max_time_s: float = 0.0
    examples: list[str] = field(default_factory=list)  # first few crashes / flags, for debugging
    slowest: str = ""  # the case that took max_time_s
    failures: list[str] = field(default_factory=list)  # the first few ``failed`` cases, to say what they are

    def add(self, outcome: str, flags: tuple[str, ...] = (), seconds: float = 0.0, note: str = "") -> None:
        self.cases += 1
        self.outcomes[outcome] += 1
        for f in flags:
            self.flags[f] += 1
        if seconds > self.max_time_s:
            self.max_time_s, self.slowest = seconds, note[:400]
        if (outcome == "crash" or flags) and len(self.examples) < 5:
            self.examples.append(f"{outcome} {flags}: {note}"[:400])
        if outcome == "failed" and len(self.failures) < 5:
            self.failures.append(note[:400])

    def as_dict(self) -> dict[str, Any]:
        return {"cases": self.cases, "outcomes": dict(self.outcomes), "flags": dict(self.flags),
                "max_time_s": self.max_time_s, "examples": self.examples, "slowest": self.slowest,
                "failures": self.failures}


class FdCapture:
    """Capture what C code writes to file descriptors 1 and 2 (one temporary file reused)."""

    def __init__(self) -> None:
        self._tmp = tempfile.TemporaryFile()

    @contextlib.contextmanager
    def __call__(self) -> Iterator[list[str]]:
        out: list[str] = []
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        self._tmp.seek(0)
        self._tmp.truncate()
        os.dup2(self._tmp.fileno(), 1)
        os.dup2(self._tmp.fileno(), 2)
        try:
            yield out
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            _LIBC.fflush(None)  # C stdio buffers (printf) before the descriptors go back
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            self._tmp.seek(0)
            out.append(self._tmp.read().decode(errors="replace"))


# --- generators ---------------------------------------------------------------------------------


def in_range(rng: np.random.Generator, shape: tuple[int, ...] | int, zero: float = 0.2) -> Array:
    """Values in the documented range: 0 with probability ``zero``, else sign * 10**U(-150, 12)
    (the two edges 1e-150 and 1e12 exactly 5% of the time each)."""
    mag = 10.0 ** rng.uniform(np.log10(MIN_MAGNITUDE), np.log10(MAX_MAGNITUDE), shape)
    u = rng.random(shape)
    mag = np.where(u < 0.05, MIN_MAGNITUDE, np.where(u > 0.95, MAX_MAGNITUDE, mag))
    val = np.clip(mag, MIN_MAGNITUDE, MAX_MAGNITUDE) * rng.choice([-1.0, 1.0], shape)
    return np.where(rng.random(shape) < zero, 0.0, val)


def sanitize(x: Array) -> Array:
    """Flush to 0 below 1e-150 and clip to +-1e12: a derived value back into the range."""
    return np.where(np.abs(x) < MIN_MAGNITUDE, 0.0, np.clip(x, -MAX_MAGNITUDE, MAX_MAGNITUDE))


def hostile_qp(rng: np.random.Generator) -> ftik.FaultSetQP:
    """One in-range QP meant to hurt (module doc)."""
    n, m = int(rng.integers(1, 9)), int(rng.choice([1, 2, 3, 3, 3, 6]))
    kind = rng.integers(4)
    if kind == 0:  # whole range, entry by entry
        jac = in_range(rng, (m, n))
    elif kind == 1:  # row scales far apart: rows of 1e-100 next to rows of 1e3
        jac = rng.uniform(-1, 1, (m, n)) * (10.0 ** rng.uniform(-140, 11, (m, 1)))
    elif kind == 2:  # physical scale, degenerate structure
        jac = rng.uniform(-1, 1, (m, n))
        if m > 1:
            jac[-1] = jac[0] * rng.choice([1.0, -1.0, 1e-9])
        jac[rng.integers(m)] = 0.0
    else:  # near rank-deficient: a tiny perturbation of a rank-1 matrix
        jac = np.outer(rng.uniform(-1, 1, m), rng.uniform(-1, 1, n)) + in_range(rng, (m, n), 0.5) * 1e-13
    jac = sanitize(jac)
    a, b = np.abs(in_range(rng, n, 0.1)), np.abs(in_range(rng, n, 0.1))
    lo, hi = -a, b
    one_sided = rng.random(n) < 0.15  # both bounds positive: 0 is outside the box
    lo[one_sided], hi[one_sided] = np.minimum(a, b)[one_sided], np.maximum(a, b)[one_sided]
    locked = rng.random(n) < 0.3
    pin = np.where(rng.random(n) < 0.5, 0.0, in_range(rng, n, 0.0))  # locks at non-zero values too
    lo[locked] = hi[locked] = pin[locked]
    if rng.random() < 0.5:  # reachable: J at a point of the box
        v = jac @ (lo + (hi - lo) * rng.random(n))
    else:
        v = in_range(rng, m) * rng.choice([0.0, 1.0])
    return ftik.FaultSetQP(jac, sanitize(np.nan_to_num(v)), lo, hi)


def garbage(rng: np.random.Generator, n: int) -> Any:
    """Something that is not a valid (n,) float vector, or just barely is."""
    k = int(rng.integers(12))
    options: list[Callable[[], Any]] = [
        lambda: None, lambda: "seven", lambda: [str(i) for i in range(n)], lambda: np.zeros(n + 1),
        lambda: np.zeros((n, 1)), lambda: np.zeros(n) + 1j, lambda: np.full(n, rng.choice(NONFINITE)),
        lambda: {"q": 1}, lambda: np.zeros(max(n - 1, 0)), lambda: np.array([object()] * n),
        lambda: in_range(rng, n) * 1e10, lambda: np.full(n, 1e300),
    ]
    return options[k]()


def qp_args(rng: np.random.Generator) -> tuple[Any, Any, Any, Any]:
    """Arguments for ``FaultSetQP``: valid, out of range, non-finite, mis-shaped, mistyped."""
    n, m = int(rng.integers(1, 9)), int(rng.integers(1, 4))
    jac, v = in_range(rng, (m, n)), in_range(rng, m)
    lo, hi = -np.abs(in_range(rng, n)), np.abs(in_range(rng, n))
    args: list[Any] = [jac, v, lo, hi]
    for _ in range(int(rng.integers(0, 3))):
        i = int(rng.integers(4))
        k = rng.integers(6)
        a = np.array(np.real(args[i]), dtype=float) if isinstance(args[i], np.ndarray) else args[i]
        if k == 0 and isinstance(a, np.ndarray) and a.size:
            a.flat[rng.integers(a.size)] = rng.choice([*NONFINITE, 1e13, 1e-151, 5e-324, -1e300])
        elif k == 1 and i >= 2:
            a = args[5 - i] if i == 2 else args[2]  # swapped bounds: lower > upper
        elif k == 2:
            a = garbage(rng, n)
        elif k == 3:
            a = [] if rng.random() < 0.5 else np.zeros((0, n))
        elif k == 4 and isinstance(a, np.ndarray):
            a = a.astype(np.float32) if rng.random() < 0.5 else a.tolist()
        args[i] = a
    return args[0], args[1], args[2], args[3]


def joint_ref(rng: np.random.Generator, robot: ftik.Robot) -> Any:
    """A joint reference: name, index, or nonsense."""
    pool: list[Any] = [*robot.joint_names, *range(robot.nq), -1, robot.nq, True, 2.0, None, "wrist", "",
                       np.int64(3), "JOINT1", [1], 1e9]
    return pool[int(rng.integers(len(pool)))]


def q_value(rng: np.random.Generator, robot: ftik.Robot) -> Any:
    """Joint angles: inside the limits, outside them, huge, or garbage."""
    k = rng.random()
    if k < 0.5:
        return robot.q_min + (robot.q_max - robot.q_min) * rng.random(robot.nq)
    if k < 0.7:
        return rng.uniform(-10, 10, robot.nq)
    return garbage(rng, robot.nq)


# --- runners --------------------------------------------------------------------------------


def _call(fn: Callable[[], Any], cap: FdCapture) -> tuple[str, Any, float, str, bool]:
    """Run ``fn`` under fd capture: (class, result, seconds, error text, printed)."""
    with cap() as out, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        try:
            res, cls, err = fn(), "answered", ""
        except ftik.FtikError as exc:
            res, cls, err = None, "invalid", str(exc)
        except Exception as exc:  # noqa: BLE001 - the point: anything else is a crash
            res, cls, err = None, "crash", f"{type(exc).__name__}: {exc}"
        dt = time.perf_counter() - t0
    return cls, res, dt, err, bool(out and out[0].strip())


def _finite(obj: Any) -> bool:
    """Every float in a nested result is finite."""
    if isinstance(obj, np.ndarray):
        return obj.dtype.kind not in "fc" or bool(np.all(np.isfinite(obj)))
    if isinstance(obj, (tuple, list)):
        return all(_finite(o) for o in obj)
    if isinstance(obj, float):
        return bool(np.isfinite(obj))
    return True


def solve_class(sol: ftik.Solution) -> str:
    """Outcome class of one solution."""
    if sol.status == "optimal":
        return "optimal"
    if sol.fallback:
        return "time_limit+fallback" if sol.status == "time_limit" else "infeasible+fallback"
    return "failed"


def run_solve(rng: np.random.Generator, count: int, cap: FdCapture, tallies: dict[str, Tally]) -> None:
    """``count`` hostile in-range QPs on every available backend (the same QPs for each)."""
    qps = [hostile_qp(rng) for _ in range(count)]
    # warm-up: feasible, infeasible (fallback kernels), locked and one-row problems compile or
    # import every path once, so that the max below is a solve's, not a compiler's
    warm = [ftik.FaultSetQP(np.ones((3, 7)), np.zeros(3), -np.ones(7), np.ones(7)),
            ftik.FaultSetQP(np.ones((3, 7)), np.ones(3) * 100.0, -np.ones(7), np.ones(7)),
            ftik.FaultSetQP(np.eye(3, 7), np.ones(3), np.r_[-np.ones(6), 0.5], np.r_[np.ones(6), 0.5]),
            ftik.FaultSetQP(np.ones((1, 2)), np.ones(1), -np.ones(2), np.ones(2))]
    for name in ftik.available_solvers():
        tally = tallies[f"solve[{name}]"] = Tally()
        solver = ftik.Solver(name)
        for w in warm:
            solver.solve(w)
            ftik.solve(w, name)

        def one(qp: ftik.FaultSetQP, name: str = name, solver: ftik.Solver = solver) -> ftik.Solution:
            return ftik.solve(qp, name) if name == "pdnn" else solver.solve(qp)  # pdnn: only via ftik.solve

        for k, qp in enumerate(qps):
            cls, sol, dt, err, printed = _call(lambda qp=qp: one(qp), cap)
            flags: list[str] = ["printed"] if printed else []
            if cls == "answered":
                cls = solve_class(sol)
                if not np.all(np.isfinite(sol.x)):
                    flags.append("nan")
                lk = qp.locked
                if np.any(sol.x[lk] != qp.lower[lk]):
                    flags.append("locked_moved")
                scale = 1.0 + max(float(np.abs(qp.lower).max()), float(np.abs(qp.upper).max()))
                if not sol.bound_violation <= 1e-7 * scale:
                    flags.append("out_of_box")
            elif cls == "invalid":
                cls = "crash"  # in-range data: InvalidInput is a bug too
            tally.add(cls, tuple(flags), dt, f"case {k}: {err or (sol.status, sol.info)} {qp!r}")


def run_api(rng: np.random.Generator, counts: dict[str, int], cap: FdCapture, tallies: dict[str, Tally],
            robot: ftik.Robot) -> None:
    """FaultSetQP, build_qp, Robot methods, paths and faults."""
    t = tallies["FaultSetQP"] = Tally()
    for _ in range(counts["FaultSetQP"]):
        args = qp_args(rng)
        cls, res, dt, err, printed = _call(lambda a=args: ftik.FaultSetQP(*a), cap)
        t.add(cls, ("printed",) if printed else (), dt, err)
    t = tallies["build_qp"] = Tally()
    for _ in range(counts["build_qp"]):
        q = q_value(rng, robot)
        v = in_range(rng, 3) if rng.random() < 0.8 else garbage(rng, 3)
        locked = [joint_ref(rng, robot) for _ in range(int(rng.integers(0, 4)))]
        beta = rng.choice([2.0, 0.0, -1.0, np.nan, 1e12, 1e-150])
        jac = None if rng.random() < 0.7 else (in_range(rng, (3, 7)) if rng.random() < 0.5 else garbage(rng, 7))
        cls, res, dt, err, printed = _call(partial(ftik.build_qp, robot, q, v, locked, beta, jac), cap)
        t.add(cls, ("printed",) if printed else (), dt, err)
    t = tallies["Robot"] = Tally()
    methods: list[tuple[str, Callable[[Any], Any]]] = [
        ("position", robot.position), ("jacobian", robot.jacobian), ("kinematics", robot.kinematics),
        ("frame", robot.frame), ("joint_index", robot.joint_index),
    ]
    for _ in range(counts["Robot"]):
        name, fn = methods[int(rng.integers(len(methods)))]
        arg = joint_ref(rng, robot) if name == "joint_index" else q_value(rng, robot)
        cls, res, dt, err, printed = _call(lambda fn=fn, arg=arg: fn(arg), cap)
        flags = (["printed"] if printed else []) + (["nan"] if cls == "answered" and not _finite(res) else [])
        t.add(cls, tuple(flags), dt, f"{name}({arg!r}): {err}")
    t = tallies["paths+faults"] = Tally()
    start = robot.position(THETA0)
    for _ in range(counts["paths+faults"]):
        fn = _path_or_fault(rng, robot, start)
        cls, res, dt, err, printed = _call(fn, cap)
        flags = (["printed"] if printed else []) + (["nan"] if cls == "answered" and not _finite(res) else [])
        t.add(cls, tuple(flags), dt, err)


def _number(rng: np.random.Generator, typical: float) -> Any:
    """A scalar parameter: typical, scaled, zero, negative, non-finite, huge, or a string."""
    pool: list[Any] = [typical, typical * 10.0 ** rng.uniform(-6, 6), 0.0, -typical, *NONFINITE, 1e300, 5e-324, "x",
                       None, typical]
    return pool[int(rng.integers(len(pool)))]


def _path_or_fault(rng: np.random.Generator, robot: ftik.Robot, start: Array) -> Callable[[], Any]:
    """A constructor call (and an evaluation of the result) with random, often bad, arguments."""
    k = int(rng.integers(5))
    st = start + rng.uniform(-0.5, 0.5, 3) if rng.random() < 0.8 else garbage(rng, 3)
    times = [0.0, float(rng.uniform(0, 40)), -1.0, 1e9]

    def evaluate(path: Any) -> Any:
        return [np.concatenate([path.position(t), path.velocity(t)]) for t in times]

    if k == 0:
        plane = str(rng.choice(["xy", "yz", "zx", "xz", "ab", ""]))
        return lambda: evaluate(ftik.Circle(st, _number(rng, 0.2), _number(rng, 30.0), plane))
    if k == 1:
        verts = np.asarray(start) + rng.uniform(-0.3, 0.3, (int(rng.integers(0, 6)), 3))
        if rng.random() < 0.3 and verts.size:
            verts[rng.integers(verts.shape[0])] = rng.choice([*NONFINITE, 1e300])
        if rng.random() < 0.2 and verts.shape[0] > 1:
            verts[1] = verts[0]  # a zero-length segment
        return lambda: evaluate(ftik.Polyline(verts, _number(rng, 10.0)))
    if k == 2:
        dirs = tuple(str(d) for d in rng.choice(["-x", "-y", "+x", "+y", "+z", "up", ""], 4))
        return lambda: evaluate(ftik.square(st, _number(rng, 0.2), _number(rng, 30.0), dirs))  # type: ignore[arg-type]
    if k == 3:
        return lambda: ftik.JointLock(joint_ref(rng, robot), _number(rng, 5.0))
    return lambda: ftik.LossOfEffectiveness(joint_ref(rng, robot), _number(rng, 5.0), factor=_number(rng, 0.5))


def run_simulate(rng: np.random.Generator, count: int, cap: FdCapture, tally: Tally, robot: ftik.Robot) -> None:
    """Short closed-loop runs: random faults, reach, dt, backend, observer and noise."""
    solvers = [s for s in ftik.available_solvers() if s != "pdnn"] + ["pdnn"]
    for k in range(count):
        dt = float(10.0 ** rng.uniform(-3, np.log10(0.05)))
        duration = float(rng.uniform(0.05, 0.4))
        radius = float(rng.choice([0.05, 0.2, 0.5, 1.5]))
        path = ftik.Circle(robot.position(THETA0), radius, float(rng.uniform(0.5, 30.0)), str(rng.choice(["xy", "zx"])))
        faults: list[ftik.JointFault] = []
        for j in rng.choice(robot.nq, int(rng.integers(0, 8)), replace=False):
            when = float(rng.uniform(0.0, duration))
            if rng.random() < 0.7:
                faults.append(ftik.JointLock(int(j), when))
            else:
                faults.append(ftik.LossOfEffectiveness(int(j), when, factor=float(rng.uniform(0.1, 0.9))))
        solver = solvers[k % len(solvers)]
        observer = ftik.FaultObserver() if rng.random() < 0.3 else None
        plant = ftik.Plant(measurement_noise=1e-3, seed=k) if rng.random() < 0.3 else None
        ctrl = ftik.QPController(robot, solver=solver)

        run = partial(ftik.simulate, robot, path, faults, ctrl, q0=THETA0, dt=dt, duration=duration,
                      aware=observer is None, observer=observer, plant=plant)
        cls, traj, sec, err, printed = _call(run, cap)
        flags = ["printed"] if printed else []
        if cls == "answered":
            s = traj.summary()
            cls = "failed" if s["failed_ticks"] else ("infeasible+fallback" if s["fallback_ticks"] else "optimal")
            err = (f"{s['failed_ticks']} failed / {s['fallback_ticks']} fallback of {s['ticks']} ticks, dt {dt:.3g} s, "
                   f"radius {radius} m, {len(faults)} faults, observer {observer is not None}, "
                   f"noise {plant is not None}")  # fmt: skip
            if not all(np.all(np.isfinite(a)) for a in (traj.q, traj.qd, traj.x)):
                flags.append("nan")
            for f in faults:
                if f.kind == "lock":
                    after = traj.t >= f.time_s + dt - 1e-12  # from the first tick after the lock
                    col = traj.q[after, robot.joint_index(f.joint)]
                    if col.size and np.any(col != col[0]):
                        flags.append("locked_moved")
        tally.add(cls, tuple(flags), sec, f"run {k} [{solver}]: {err}")


#: Bad values per CLI option (every generated command line holds at least one).
CLI_BAD: dict[str, list[str]] = {
    "--dt": ["nan", "-0.01", "0", "inf", "1e9", "fast", "", "-inf", "1e-300"],
    "--solver": ["no-such-solver", "", "EXACT"],
    "--duration": ["nan", "-1", "0", "inf", "x"],
    "--repeat": ["0", "-3", "two", "1.5"],
    "--paths": ["triangle", ",", "", "circle,hexagon"],
    "--max-locked": ["0", "9", "-1", "two"],
    "--lock-times": ["0,forty", "45", ",", "nan", "-5", "1e9"],
    "--workers": ["0", "-2", "many"],
    "--robot": ["no-such-robot", "/nonexistent.urdf"],
    "--scenario": ["no-such-scenario", ""],
    "--lock-mode": ["sideways"],
    "--observer": ["maybe"],
}
CLI_OPTIONS = {"run": ["--dt", "--solver", "--robot"], "bench": ["--duration", "--repeat", "--scenario", "--dt"],
               "campaign": ["--paths", "--max-locked", "--lock-times", "--workers", "--dt", "--duration",
                            "--lock-mode", "--observer"]}


def cli_argv(rng: np.random.Generator, out: Path) -> list[str]:
    """A command line with at least one bad value."""
    cmd = str(rng.choice([*CLI_OPTIONS, "run", "run", "view", "bogus", ""]))
    if cmd == "view":
        return ["view", str(out / "missing")] + (["--speed", str(rng.choice(["0", "-1", "nan"]))]
                                                 if rng.random() < 0.5 else [])
    if cmd not in CLI_OPTIONS:
        return [cmd] if cmd else []
    argv = [cmd]
    if cmd == "run":
        argv.append(str(rng.choice(["paper-experiment", "paper-circle", "no-such-scenario", ""])))
    opts = list(rng.choice(CLI_OPTIONS[cmd], int(rng.integers(1, 4)), replace=False))
    for opt in opts:
        argv += [opt, str(rng.choice(CLI_BAD[opt]))]
    if rng.random() < 0.2:
        argv.append("--no-such-flag")
    return argv + ["--out", str(out / "o")]


def run_cli(rng: np.random.Generator, count: int, tally: Tally) -> None:
    """``main(argv)`` on bad command lines: exit 2, ``ftik: error:`` or ``usage:``, no traceback."""
    from ftik.tools.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(count):
            argv = cli_argv(rng, Path(tmp))
            out, err = io.StringIO(), io.StringIO()
            t0 = time.perf_counter()
            code: Any
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    code = main(argv)
                except SystemExit as exc:
                    code = exc.code
                except Exception as exc:  # noqa: BLE001 - a crash of the CLI
                    code = f"{type(exc).__name__}: {exc}"
            text = out.getvalue() + err.getvalue()
            clean = code == 2 and ("ftik: error:" in text or "usage:" in text) and "Traceback" not in text
            cls = "invalid" if clean else ("answered" if code == 0 else "crash")
            tail = text[text.find("ftik: error:"):].strip() if "ftik: error:" in text else ""
            flags = ("multi_line_error",) if "\n" in tail else ()  # the message itself: one line
            tally.add(cls, flags, time.perf_counter() - t0, f"{argv} -> {code!r}: {text[-300:]!r}")


# --- malformed URDF files -------------------------------------------------------------------


def _limit(lower: str = "-2", upper: str = "2", velocity: str = "1.5") -> str:
    return f'<limit lower="{lower}" upper="{upper}" velocity="{velocity}" effort="10"/>'


def _joint(name: str, parent: str, child: str, kind: str = "revolute", axis: str = "0 0 1", lim: str | None = None,
           origin: str = "0 0 0.2") -> str:  # fmt: skip
    lim = _limit() if lim is None and kind in ("revolute", "prismatic") else (lim or "")
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{origin}"/><axis xyz="{axis}"/>{lim}</joint>')  # fmt: skip


def _robot(*joints: str, links: tuple[str, ...] = ("base", "l1", "l2", "tool")) -> str:
    return '<?xml version="1.0"?><robot name="arm">' + "".join(f'<link name="{n}"/>' for n in links) + "".join(joints) \
        + "</robot>"


def _arm(j2: str | None = None, tool: str | None = None) -> str:
    """A valid three-link arm (``base - j1 - l1 - j2 - l2 - tool_joint - tool``) with joint
    ``j2`` or the tool joint replaced."""
    return _robot(_joint("j1", "base", "l1"), j2 if j2 is not None else _joint("j2", "l1", "l2", axis="0 1 0"),
                  tool if tool is not None else _joint("tool_joint", "l2", "tool", "fixed"))  # fmt: skip


#: Malformed URDF files: ``(case, text, ee_frame, words the InvalidInput message must hold)``.
MALFORMED_URDFS: list[tuple[str, str, str, str]] = [
    ("missing <limit>", _arm(_joint("j2", "l1", "l2", lim="<!-- none -->")), "tool",
     "Joint [j2] is of type REVOLUTE but it does not specify limits"),
    ("prismatic without limits", _arm(_joint("j2", "l1", "l2", "prismatic", lim="<!-- none -->")), "tool",
     "Joint [j2] is of type PRISMATIC without limits"),
    ("no velocity attribute", _arm(_joint("j2", "l1", "l2", lim='<limit lower="-1" upper="1" effort="1"/>')), "tool",
     "joint [j2]: limit has no velocity"),
    ("zero velocity", _arm(_joint("j2", "l1", "l2", lim=_limit(velocity="0"))), "tool",
     "velocity limits missing, zero or negative at j2 (0)"),
    ("negative velocity", _arm(_joint("j2", "l1", "l2", lim=_limit(velocity="-3"))), "tool",
     "joint 'j2' has velocity -3 < 0"),
    ("continuous, no velocity", _arm(_joint("j2", "l1", "l2", "continuous")), "tool",
     "velocity limits missing, zero or negative at j2 (inf)"),
    ("lower above upper", _arm(_joint("j2", "l1", "l2", lim=_limit("1", "-1"))), "tool",
     "lower position limit above the upper one at j2 [1, -1]"),
    ("limit not a number", _arm(_joint("j2", "l1", "l2", lim=_limit("abc"))), "tool",
     "joint [j2]: lower value (abc) is not a valid float"),
    ("limit NaN", _arm(_joint("j2", "l1", "l2", lim=_limit("nan"))), "tool", "j2"),
    ("unknown joint type", _arm(_joint("j2", "l1", "l2", "spherical")), "tool",
     "Joint [j2] has no known type [spherical]"),
    ("planar joint", _arm(_joint("j2", "l1", "l2", "planar")), "tool",
     "other than one degree of freedom: j2 (JointModelPlanar"),
    ("floating joint", _arm(_joint("j2", "l1", "l2", "floating")), "tool",
     "other than one degree of freedom: j2 (JointModelFreeFlyer"),
    ("zero axis", _arm(_joint("j2", "l1", "l2", axis="0 0 0")), "tool", "joints ['j2'] have a zero or non-finite axis"),
    ("axis NaN", _arm(_joint("j2", "l1", "l2", axis="nan 0 1")), "tool", "Malformed axis element for joint [j2]"),
    ("duplicate joint names", _arm(_joint("j1", "l1", "l2")), "tool", "joint 'j1' is not unique"),
    ("duplicate link names", _robot(_joint("j1", "base", "l1"), links=("base", "l1", "l1")), "l1",
     "link 'l1' is not unique"),
    ("parent link missing", _arm(_joint("j2", "nowhere", "l2")), "tool",
     "parent link [nowhere] of joint [j2] not found"),
    ("two roots", _robot(_joint("j1", "base", "l1"), links=("base", "l1", "stray")), "l1",
     "Two root links found: [base] and [stray]"),
    ("frame fixed to the base", _robot(_joint("j1", "base", "l1"), _joint("plate_joint", "base", "plate", "fixed"),
                                       links=("base", "l1", "plate")), "plate",
     "no joint moves the end-effector frame 'plate'"),
    ("end-effector frame missing", _arm(), "gripper", "has no frame 'gripper'"),
    ("a frozen joint named like a link", _robot(_joint("j1", "base", "l1"), _joint("j2", "l1", "l2"),
                                                _joint("tool_joint", "l2", "tool", "fixed"),
                                                _joint("base", "l2", "finger"),
                                                links=("base", "l1", "l2", "tool", "finger")), "tool",
     "joints named like links: ['base']"),
    ("bad XML: unclosed tag", _arm()[:-30], "tool", "XML_ERROR"),
    ("bad XML: not XML", "this is not a robot", "tool", "XML_ERROR_PARSING_TEXT"),
    ("empty file", "", "tool", "XML_ERROR_EMPTY_DOCUMENT"),
    ("no links", '<robot name="x"></robot>', "tool", "No link elements found in urdf file"),
    ("binary garbage", "\x00\xff\x13garbage\x01", "tool", "could not parse URDF"),
]  # fmt: skip


def _mutate(rng: np.random.Generator, text: str) -> str:
    """One random corruption of a URDF text (module doc)."""
    import re

    k = int(rng.integers(6))
    attrs = list(re.finditer(r'(\w+)="([^"]*)"', text))
    if k == 0 and attrs:  # an attribute deleted
        m = attrs[int(rng.integers(len(attrs)))]
        return text[: m.start()] + text[m.end():]
    if k == 1 and attrs:  # an attribute's value replaced by garbage
        m = attrs[int(rng.integers(len(attrs)))]
        bad = str(rng.choice(["nan", "inf", "-inf", "-1", "0", "1e400", "x", "", "1 2", "continuous", "ball",
                              "0 0 0", "-0", "1e-320", "base", "l1", "\u00e9\u00e8"]))  # fmt: skip
        return text[: m.start(2)] + bad + text[m.end(2):]
    elems = list(re.finditer(r"<(joint|link|limit|axis|origin|parent|child)\b[^>]*?(/>|>.*?</\1>)", text, re.S))
    if k == 2 and elems:  # an element removed
        m = elems[int(rng.integers(len(elems)))]
        return text[: m.start()] + text[m.end():]
    if k == 3 and elems:  # an element repeated
        m = elems[int(rng.integers(len(elems)))]
        return text[: m.end()] + m.group(0) + text[m.end():]
    if k == 4:  # the text cut short
        return text[: int(rng.integers(0, max(1, len(text))))]
    return text.replace('type="revolute"', f'type="{rng.choice(["continuous", "prismatic", "fixed", "planar"])}"', 1)


def _urdf_call(path: Path, rng: np.random.Generator, frames: list[str], joints: list[str]) -> Callable[[], Any]:
    """``load_robot`` on ``path`` with random options, then a kinematics call on what it returns."""
    ee = str(rng.choice([*frames, "", "nowhere", "tool"])) if frames else "tool"
    pick = int(rng.integers(6))
    keep: Any = None if pick < 3 else ("all" if pick == 3 else list(rng.permutation(joints)[: rng.integers(0, 4)]))
    options: list[Any] = [2.0, 0.0, -1.0, np.inf, "fast", {"j2": 1.0}, {"zz": 1.0}, [1.0], None]
    vel = None if rng.random() < 0.7 else options[int(rng.integers(len(options)))]

    def call() -> Any:
        robot = ftik.load_robot(path, ee_frame=ee, joints=keep, velocity_limits=vel)
        q = ftik.start_configuration(robot, samples=20)
        return robot.kinematics(q)

    return call


def run_urdf(rng: np.random.Generator, count: int, cap: FdCapture, tally: Tally, tmp: Path) -> None:
    """``load_robot`` on :data:`MALFORMED_URDFS` (each must be ``invalid`` with its words) and on
    ``count`` random mutations of the shipped iiwa's and a small arm's URDF (``invalid`` or a
    robot whose kinematics are finite); a few through ``ftik run --robot``."""
    base_texts = [(ftik.robot.robots_dir() / "iiwa7.urdf").read_text(), _arm()]
    for k, (case, text, ee, words) in enumerate(MALFORMED_URDFS):
        path = tmp / f"case{k}.urdf"
        path.write_bytes(text.encode("latin-1"))
        cls, res, dt, err, printed = _call(lambda path=path, ee=ee: ftik.load_robot(path, ee_frame=ee), cap)
        flags = (["printed"] if printed else []) + ([] if cls != "invalid" or words in err else ["unexplained"])
        tally.add("crash" if cls == "answered" else cls, tuple(flags), dt, f"{case}: {err or res!r}")
    for k in range(count):
        text = base_texts[k % 2]
        for _ in range(int(rng.integers(1, 4))):
            text = _mutate(rng, text)
        path = tmp / f"mutant{k}.urdf"
        path.write_text(text)
        import re

        frames = re.findall(r'<link name="([^"]*)"', text)
        joints = re.findall(r'<joint name="([^"]*)"', text)
        cls, res, dt, err, printed = _call(_urdf_call(path, rng, frames, joints), cap)
        flags = (["printed"] if printed else []) + (["nan"] if cls == "answered" and not _finite(res) else [])
        tally.add(cls, tuple(flags), dt, f"mutant {k}: {err}")
    from ftik.tools.cli import main

    for k in range(min(count, 10)):
        case, text, ee, words = MALFORMED_URDFS[k * 3 % len(MALFORMED_URDFS)]
        path = tmp / f"cli{k}.urdf"
        path.write_bytes(text.encode("latin-1"))
        out = io.StringIO()
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                code: Any = main(["run", "circle-joint4-lock", "--robot", str(path), "--ee-frame", ee,
                                  "--out", str(tmp / f"out{k}")])  # fmt: skip
            except SystemExit as exc:
                code = exc.code
            except Exception as exc:  # noqa: BLE001 - a crash of the CLI
                code = f"{type(exc).__name__}: {exc}"
        text_out = out.getvalue()
        clean = code == 2 and "ftik: error:" in text_out and "Traceback" not in text_out
        tail = text_out[text_out.find("ftik: error:"):].strip()
        flags = ("multi_line_error",) if "\n" in tail else ()
        tally.add("invalid" if clean else "crash", flags, time.perf_counter() - t0, f"cli {case}: {text_out[-300:]!r}")


# --- obstacles, capsules and the collision options ---------------------------------------------


def _pick(rng: np.random.Generator, pool: list[Any]) -> Any:
    """One item of ``pool`` (of any types: ``rng.choice`` would make it an array first)."""
    return pool[int(rng.integers(len(pool)))]


def _bad_point(rng: np.random.Generator) -> Any:
    """Not a finite (3,) point."""
    pool: list[Any] = [np.full(3, np.nan), np.array([0.1, np.inf, 0.0]), np.array([-np.inf, 0.0, 0.0]), np.zeros(2),
                       np.zeros(4), np.zeros((3, 1)), "origin", None, [0.1, "y", 0.2], {"x": 1}, np.zeros(3) + 1j,
                       [object()] * 3]  # fmt: skip
    return pool[int(rng.integers(len(pool)))]


def _bad_length(rng: np.random.Generator) -> Any:
    """Not a finite number > 0 [m]."""
    pool: list[Any] = [0.0, -0.05, -1e-300, np.nan, np.inf, -np.inf, "5 cm", None, True, [0.1], 1j]
    return pool[int(rng.integers(len(pool)))]


def _rotation(rng: np.random.Generator) -> Array:
    """A random rotation matrix (determinant +1)."""
    m, r = np.linalg.qr(rng.normal(size=(3, 3)))
    m = m * np.sign(np.diag(r))
    return m if np.linalg.det(m) > 0 else -m


def _bad_rotation(rng: np.random.Generator) -> Any:
    """Not a rotation matrix: a reflection, a scaled or sheared matrix, non-finite, mis-shaped."""
    rot = _rotation(rng)
    pool: list[Any] = [-rot, 2.0 * rot, rot + 1e-3 * rng.normal(size=(3, 3)), np.zeros((3, 3)),
                       np.full((3, 3), np.nan), np.eye(2), np.eye(4), rot[:2], "identity", np.eye(3).tolist()[:2],
                       np.where(np.eye(3) > 0, np.inf, 0.0)]  # fmt: skip
    return pool[int(rng.integers(len(pool)))]


#: The fields of each obstacle shape: ``(field, valid value maker, bad value maker)``.
def _shape_fields(rng: np.random.Generator, near: Array) -> dict[str, list[tuple[str, Any, Callable[[], Any]]]]:
    c = near + rng.uniform(-0.3, 0.3, 3)
    return {
        "Sphere": [("center", c, partial(_bad_point, rng)), ("radius", float(rng.uniform(0.01, 0.2)),
                                                              partial(_bad_length, rng))],
        "Capsule": [("a", c, partial(_bad_point, rng)), ("b", c + rng.uniform(-0.2, 0.2, 3), partial(_bad_point, rng)),
                    ("radius", float(rng.uniform(0.01, 0.1)), partial(_bad_length, rng))],
        "Box": [("center", c, partial(_bad_point, rng)),
                ("half_extents", rng.uniform(0.01, 0.3, 3),
                 lambda: _pick(rng, [np.array([0.1, 0.0, 0.1]), np.array([0.1, -0.2, 0.1]), _bad_point(rng)])),
                ("rotation", _rotation(rng) if rng.random() < 0.5 else None, partial(_bad_rotation, rng))],
        "HalfSpace": [("normal", rng.normal(size=3),
                       lambda: _pick(rng, [np.zeros(3), np.full(3, 1e-13), _bad_point(rng)])),
                      ("offset", float(rng.uniform(-0.2, 0.3)),
                       lambda: [np.nan, np.inf, "low", None, True][int(rng.integers(5))])],
    }  # fmt: skip


def random_obstacle(rng: np.random.Generator, near: Array, bad: float = 0.5) -> tuple[Callable[[], Any], list[str]]:
    """A call constructing one obstacle of a random shape near ``near`` [m], and the fields
    (``"Sphere.radius"``...) it breaks (each field broken with probability ``bad``; also a
    non-string ``name`` or a ``frame`` on a capsule obstacle, left for the scene to refuse)."""
    shape = str(rng.choice(["Sphere", "Capsule", "Box", "HalfSpace"]))
    kwargs: dict[str, Any] = {}
    broken: list[str] = []
    for name, good, make_bad in _shape_fields(rng, near)[shape]:
        kwargs[name] = good
        if rng.random() < bad / 2:
            kwargs[name] = make_bad()
            broken.append(f"{shape}.{name}")
    if rng.random() < 0.05:
        kwargs["name"] = _pick(rng, [3, None, b"x"])
        broken.append(f"{shape}.name")
    elif rng.random() < 0.2:
        kwargs["name"] = str(rng.choice(["", "table", "wall", "table"]))  # repeated names get #k labels
    return partial(getattr(ftik, shape), **kwargs), broken


def random_capsules(rng: np.random.Generator, robot: ftik.Robot) -> tuple[Any, Any, list[str]]:
    """``robot.with_capsules`` arguments: some of its own capsules, capsules on frames it has or
    not (unknown names, ``frame=None``), non-capsules, and self-collision pairs (valid, out of
    range, a capsule with itself, garbage); and what is broken (``"capsules[k]"``, ``"pair"``)."""
    own = list(robot.capsules)
    frames = [f.name for f in robot.model.frames]
    caps: list[Any] = []
    broken: list[str] = []
    for k in range(int(rng.integers(1, 6))):
        u = rng.random()
        if u < 0.5:
            caps.append(own[int(rng.integers(len(own)))])
        elif u < 0.8:
            frame = str(rng.choice(frames))
            a, b = rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.1, 0.1, 3)
            caps.append(ftik.Capsule(a, b, float(rng.uniform(0.01, 0.1)), frame))
        else:
            bad = [ftik.Capsule(np.zeros(3), np.zeros(3), 0.05, str(rng.choice(["link99", "", "wrist", "LINK1"]))),
                   ftik.Capsule(np.zeros(3), np.zeros(3), 0.05), ftik.Sphere(np.zeros(3), 0.1), "link1", None]
            caps.append(bad[int(rng.integers(len(bad)))])
            broken.append(f"capsules[{k}]")
    pairs: Any = None
    if rng.random() < 0.5:
        n = len(caps)
        pool: list[Any] = [[(0, n - 1)] if n > 1 else [], [(0, n)], [(1, 1)], [(0,)], [("a", "b")], [(0.0, 1.0)],
                           "0,1", [(-1, 0)], [(True, 0)], 7]  # fmt: skip
        pairs = pool[int(rng.integers(len(pool)))]
        if not (isinstance(pairs, list) and all(isinstance(p, tuple) and len(p) == 2 and p[0] != p[1] and
                                                all(type(i) is int and 0 <= i < n for i in p) for p in pairs)):
            broken.append("pair")
    return caps, pairs, broken


def random_damper(rng: np.random.Generator) -> tuple[dict[str, Any], list[str]]:
    """The damper's options (``safety_distance``, ``influence_distance``, ``damper_speed``), some
    left out, some bad (non-finite, negative, strings, ``d_s >= d_i``), and the fields broken."""
    out: dict[str, Any] = {}
    broken: list[str] = []
    typical = {"safety_distance": 0.01, "influence_distance": 0.04, "damper_speed": 0.05}
    for name, value in typical.items():
        u = rng.random()
        if u < 0.3:
            continue
        if u < 0.8:
            out[name] = float(value * 10.0 ** rng.uniform(-1, 1))
        else:
            bad = [np.nan, np.inf, -value, "x", None, True, [value]] + ([0.0] if name != "safety_distance" else [])
            out[name] = bad[int(rng.integers(len(bad)))]
            broken.append(name)
    d_s, d_i = out.get("safety_distance", 0.01), out.get("influence_distance", 0.04)
    if not broken and rng.random() < 0.2:  # d_s >= d_i
        out["safety_distance"], out["influence_distance"] = (d_i, d_i) if rng.random() < 0.5 else (d_i + 0.01, d_i)
        broken.append("influence_distance")
    elif type(d_s) is float and type(d_i) is float and np.isfinite(d_s) and np.isfinite(d_i) and d_i <= d_s:
        broken.append("influence_distance")  # scaled past each other (or past a default)
    return out, broken


def _named(err: str, fields: list[str]) -> bool:
    """Whether an InvalidInput's message names one of the broken ``fields`` (``capsules[k]`` and
    ``pair`` by their index or word)."""
    return any(f in err or (f == "pair" and "pair" in err) for f in fields)


def _classify(t: Tally, cls: str, err: str, broken: list[str], printed: bool, note: str, dt: float,
              extra: tuple[str, ...] = ()) -> None:
    """Bad input (``broken`` non-empty) must be ``invalid`` naming a broken field; good input must
    be answered."""
    flags = list(extra) + (["printed"] if printed else [])
    if broken and cls == "answered":
        flags.append("accepted_bad")
    elif broken and cls == "invalid" and not _named(err, broken):
        flags.append("unnamed")
    elif not broken and cls == "invalid":
        flags.append("refused_good")
    t.add(cls, tuple(flags), dt, f"{note} broken={broken}: {err}")


def run_shapes(rng: np.random.Generator, count: int, cap: FdCapture, tally: Tally) -> None:
    """Each obstacle shape with random, often bad, fields (module doc): bad ones refused naming the
    field, good ones built."""
    near = np.array([0.5, 0.0, 0.4])
    for k in range(count):
        make, broken = random_obstacle(rng, near)
        cls, res, dt, err, printed = _call(make, cap)
        _classify(tally, cls, err, broken, printed, f"shape {k}: {make}", dt)


#: The damper's options (``clearance`` takes none).
DAMPER_FIELDS = ("safety_distance", "influence_distance", "damper_speed")


def fixed_scene_cases(shapes: tuple[Any, ...]) -> list[tuple[str, str, dict[str, Any], list[str]]]:
    """Every kind of bad scene once (then :func:`run_scene`'s random ones): ``(label, robot
    ("iiwa7" or "lone": one capsule, no self-collision pairs), options, broken fields)``."""
    ok = {"obstacles": shapes}
    return [
        ("good", "iiwa7", ok, []),
        ("good, self-collision", "iiwa7", {**ok, "self_collision": True}, []),
        ("obstacles a number", "iiwa7", {"obstacles": 3}, ["obstacles"]),
        ("obstacles None", "iiwa7", {"obstacles": None}, ["obstacles"]),
        ("obstacles a string", "iiwa7", {"obstacles": "table"}, ["obstacles"]),
        ("obstacles an array", "iiwa7", {"obstacles": np.zeros(3)}, ["obstacles"]),
        ("obstacle None", "iiwa7", {"obstacles": [*shapes, None]}, [f"obstacles[{len(shapes)}]"]),
        ("obstacle on a frame", "iiwa7", {"obstacles": [ftik.Capsule(np.zeros(3), np.ones(3), 0.1, "link3")]},
         ["obstacles[0]"]),
        ("self_collision a string", "iiwa7", {"self_collision": "yes"}, ["self_collision"]),
        ("self_collision 1", "iiwa7", {"self_collision": 1}, ["self_collision"]),
        ("self_collision None", "iiwa7", {"self_collision": None}, ["self_collision"]),
        ("self_collision an array", "iiwa7", {"self_collision": np.array([True])}, ["self_collision"]),
        ("self_collision without pairs", "lone", {**ok, "self_collision": True}, ["self_collision"]),
        ("d_s = d_i", "iiwa7", {**ok, "safety_distance": 0.04}, ["influence_distance"]),
        ("d_s > d_i", "iiwa7", {**ok, "safety_distance": 0.03, "influence_distance": 0.02}, ["influence_distance"]),
        ("d_s < 0", "iiwa7", {**ok, "safety_distance": -0.01}, ["safety_distance"]),
        ("d_i NaN", "iiwa7", {**ok, "influence_distance": np.nan}, ["influence_distance"]),
        ("xi 0", "iiwa7", {**ok, "damper_speed": 0.0}, ["damper_speed"]),
        ("xi a string", "iiwa7", {**ok, "damper_speed": "fast"}, ["damper_speed"]),
        ("damper without a scene", "iiwa7", {"safety_distance": 0.05}, ["influence_distance"]),
    ]  # fmt: skip


def fixed_capsule_cases(robot: ftik.Robot) -> list[tuple[str, Any, Any, list[str]]]:
    """Every kind of bad ``with_capsules`` once: ``(label, capsules, pairs, broken fields)``."""
    own = list(robot.capsules[:3])
    return [
        ("good", own, [(0, 2)], []),
        ("unknown frame", [*own, ftik.Capsule(np.zeros(3), np.zeros(3), 0.05, "link99")], None, ["capsules[3]"]),
        ("frame None", [ftik.Capsule(np.zeros(3), np.zeros(3), 0.05)], None, ["capsules[0]"]),
        ("not a capsule", [*own, ftik.Sphere(np.zeros(3), 0.1)], None, ["capsules[3]"]),
        ("a string", "link1", None, ["capsules"]),
        ("pair out of range", own, [(0, 3)], ["pair"]),
        ("pair with itself", own, [(1, 1)], ["pair"]),
        ("pair of floats", own, [(0.0, 1.0)], ["pair"]),
        ("pairs a string", own, "0,1", ["pair"]),
    ]


def _scene_entries(robot: ftik.Robot, path: ftik.Path, known: ftik.KnownFaults) -> dict[str, Callable[..., Any]]:
    """The entry points that take a scene: ``entry(robot, **options)``."""

    def ticks(target: ftik.Robot, **options: Any) -> Any:
        ctrl = ftik.QPController(target, "exact", **options)
        ctrl.reset(path, 1e-3, THETA0)
        return [ctrl.step(THETA0, 1e-3 * i, known).command for i in range(3)]

    def qp(target: ftik.Robot, **options: Any) -> Any:
        out = ftik.build_qp(target, THETA0, np.array([0.01, 0.0, -0.02]), **options)
        return out.G, out.h, out.lower, out.upper

    def clearance(target: ftik.Robot, **options: Any) -> Any:
        return ftik.collision.clearance(target, THETA0, options.get("obstacles", ()),
                                        self_collision=options.get("self_collision", False))[0]

    return {"QPController": ticks, "build_qp": qp, "clearance": clearance}


def run_scene(rng: np.random.Generator, count: int, cap: FdCapture, tally: Tally, robot: ftik.Robot) -> None:
    """Scenes through the entry points that take them, each with random obstacles (some bad),
    capsules, self-collision and damper options: ``QPController`` (then a few ticks of a circle at
    the paper's start), ``build_qp``, ``ftik.collision.clearance`` and ``Robot.with_capsules``;
    bad input refused naming the field, good input running with finite commands."""
    start = robot.position(THETA0)
    solvers = ["exact", "pdnn"]
    path = ftik.Circle(start, 0.1, 5.0, "xy")
    known = ftik.known_faults(None, robot.nq, ())
    warm = (ftik.Sphere(start + np.array([0.0, 0.0, 0.15]), 0.1), ftik.HalfSpace(np.array([0.0, 0.0, 1.0]), 0.0))
    for solver in solvers:  # compile or load every kernel once, outside the cases (their times are a call's)
        for sc in (False, True):
            ctrl = ftik.QPController(robot, solver, obstacles=warm, self_collision=sc)
            ctrl.reset(path, 1e-3, THETA0)
            ctrl.step(THETA0, 0.0, known)
    ftik.build_qp(robot, THETA0, np.zeros(3), obstacles=warm, self_collision=True)
    ftik.collision.clearance(robot, THETA0, warm)
    lone = robot.with_capsules(robot.capsules[3:4])  # one capsule: no self-collision pairs
    entries = _scene_entries(robot, path, known)
    for label, make_robot, options, broken in fixed_scene_cases(warm):  # every kind of bad scene, each entry
        target = lone if make_robot == "lone" else robot
        for name, entry in entries.items():
            fields = [b for b in broken if name != "clearance" or b not in DAMPER_FIELDS]
            call = partial(entry, target, **(options if name != "clearance" else
                                             {k: v for k, v in options.items() if k not in DAMPER_FIELDS}))
            cls, res, dt, err, printed = _call(call, cap)
            _classify(tally, cls, err, fields, printed, f"fixed {label} via {name}", dt)
    for label, caps, pairs, broken in fixed_capsule_cases(robot):
        cls, res, dt, err, printed = _call(partial(robot.with_capsules, caps, pairs), cap)
        _classify(tally, cls, err, broken, printed, f"fixed with_capsules {label}", dt)
    for k in range(count):
        broken: list[str] = []
        obstacles: list[Any] = []
        for _ in range(int(rng.integers(0, 4))):
            make, bad = random_obstacle(rng, start, bad=0.15)
            try:
                obstacles.append(make())
            except ftik.InvalidInput:
                continue  # its own refusal is run_shapes'
        u = rng.random()
        if u < 0.05:  # not a sequence of shapes
            obstacles_arg: Any = _pick(rng, ["table", 3, None, np.zeros(3)])
            broken.append("obstacles")
        elif u < 0.12:
            obstacles_arg = [*obstacles, [None, "wall", 1.0, robot.capsules[2]][int(rng.integers(4))]]
            broken.append(f"obstacles[{len(obstacles)}]")
        else:
            obstacles_arg = obstacles
        target = robot
        if rng.random() < 0.3:
            caps, pairs, bad = random_capsules(rng, robot)
            cls, res, dt, err, printed = _call(lambda caps=caps, pairs=pairs: robot.with_capsules(caps, pairs), cap)
            _classify(tally, cls, err, bad, printed, f"scene {k}: with_capsules({caps!r}, {pairs!r})", dt)
            if cls != "answered":
                continue
            target = res
        self_collision: Any = bool(rng.random() < 0.4)
        if rng.random() < 0.05:
            self_collision = _pick(rng, ["yes", 1, None, np.array([True])])
            broken.append("self_collision")
        elif self_collision and not target.self_collision_pairs:
            broken.append("self_collision")  # asked for pairs a robot does not have
        damper, bad = random_damper(rng)
        broken += bad
        entry = int(rng.integers(3))
        if entry == 0:
            solver = solvers[k % len(solvers)]

            def ticks(target: ftik.Robot = target, obstacles: Any = obstacles_arg, sc: Any = self_collision,
                      damper: dict[str, Any] = damper, solver: str = solver) -> Any:  # fmt: skip
                ctrl = ftik.QPController(target, solver, obstacles=obstacles, self_collision=sc, **damper)
                ctrl.reset(path, 1e-3, THETA0)
                return [ctrl.step(THETA0, 1e-3 * i, known).command for i in range(3)]

            call: Callable[[], Any] = ticks
        elif entry == 1:
            call = partial(ftik.build_qp, target, THETA0, np.array([0.01, 0.0, -0.02]), obstacles=obstacles_arg,
                           self_collision=self_collision, **damper)  # fmt: skip
        else:
            broken = [b for b in broken if b not in ("safety_distance", "influence_distance", "damper_speed")]
            call = partial(ftik.collision.clearance, target, THETA0, obstacles_arg, self_collision=self_collision)
        cls, res, dt, err, printed = _call(call, cap)
        if cls != "answered":
            flags: tuple[str, ...] = ()
        elif entry == 2:  # the clearance: inf for a scene without pairs (documented), never NaN
            flags = ("nan",) if np.any(np.isnan(res[0])) else ()
        else:
            flags = () if _finite(res if entry == 0 else (res.G, res.h, res.lower, res.upper)) else ("nan",)
        _classify(tally, cls, err, broken, printed, f"scene {k} entry {entry}: {obstacles_arg!r} "
                  f"self_collision={self_collision!r} {damper}", dt, flags)  # fmt: skip


def run(scale: float = 1.0, seed: int = 0, parts: tuple[str, ...] | None = None) -> dict[str, Tally]:
    """Every entry point at ``scale`` times :data:`FULL_COUNTS` (at least 1 case each)."""
    counts = {k: max(1, round(v * scale)) for k, v in FULL_COUNTS.items()}
    rng = np.random.default_rng(seed)
    cap = FdCapture()
    robot = ftik.load_robot("iiwa7")
    tallies: dict[str, Tally] = {}
    want = set(parts or ("api", "solve", "simulate", "cli", "urdf", "collision"))
    if "api" in want:
        run_api(np.random.default_rng(rng.integers(2**32)), counts, cap, tallies, robot)
    if "solve" in want:
        run_solve(np.random.default_rng(rng.integers(2**32)), counts["solve"], cap, tallies)
    if "simulate" in want:
        tallies["simulate"] = Tally()
        run_simulate(np.random.default_rng(rng.integers(2**32)), counts["simulate"], cap, tallies["simulate"], robot)
    if "cli" in want:
        tallies["cli"] = Tally()
        run_cli(np.random.default_rng(rng.integers(2**32)), counts["cli"], tallies["cli"])
    if "urdf" in want:
        tallies["urdf"] = Tally()
        with tempfile.TemporaryDirectory() as tmp:
            run_urdf(np.random.default_rng(rng.integers(2**32)), counts["urdf"], cap, tallies["urdf"], Path(tmp))
    if "collision" in want:
        tallies["shapes"], tallies["scene"] = Tally(), Tally()
        run_shapes(np.random.default_rng(rng.integers(2**32)), counts["shapes"], cap, tallies["shapes"])
        run_scene(np.random.default_rng(rng.integers(2**32)), counts["scene"], cap, tallies["scene"], robot)
    return tallies


#: The outcome classes, in the tables' order.
CLASSES = ("optimal", "infeasible+fallback", "time_limit+fallback", "failed", "answered", "invalid", "crash")


def _totals(tallies: dict[str, Tally]) -> tuple[int, Counter[str], Counter[str]]:
    """Cases, outcome classes and flags summed over every entry point."""
    totals: Counter[str] = Counter()
    flags: Counter[str] = Counter()
    for t in tallies.values():
        totals.update(t.outcomes)
        flags.update(t.flags)
    return sum(t.cases for t in tallies.values()), totals, flags


def report(tallies: dict[str, Tally]) -> str:
    """A table: cases, outcome classes, flags and max time per entry point / backend."""
    head = f"{'entry point':26s} {'cases':>6s} " + " ".join(f"{c[:12]:>12s}" for c in CLASSES) + "   max [ms]  flags"
    rows = [head]
    n, totals, flags = _totals(tallies)
    for name, t in tallies.items():
        rows.append(f"{name:26s} {t.cases:6d} " + " ".join(f"{t.outcomes.get(c, 0):12d}" for c in CLASSES)
                    + f"   {1e3 * t.max_time_s:8.2f}  {dict(t.flags) or ''}")
    rows.append(f"{'total':26s} {n:6d} " + " ".join(f"{totals.get(c, 0):12d}" for c in CLASSES)
                + f"              {dict(flags) or 'no flags'}")
    return "\n".join(rows)


def markdown(tallies: dict[str, Tally]) -> list[str]:
    """:func:`report` as a Markdown table (the results page's), one row per entry point; the
    flags (expected none) in the last column."""
    heads = ["optimal", "infeasible + fallback", "time limit + fallback", "failed", "answered", "invalid input",
             "crash"]  # fmt: skip
    lines = ["| entry point | cases | " + " | ".join(heads) + " | flags | max [ms] |",
             "|---" * (len(heads) + 4) + "|"]  # fmt: skip
    n, totals, flags = _totals(tallies)
    for name, t in tallies.items():
        shown = ", ".join(f"{k} {v}" for k, v in sorted(t.flags.items())) or "-"
        lines.append(f"| {name} | {t.cases} | " + " | ".join(str(t.outcomes.get(c, 0)) for c in CLASSES)
                     + f" | {shown} | {1e3 * t.max_time_s:.2f} |")  # fmt: skip
    shown = ", ".join(f"{k} {v}" for k, v in sorted(flags.items())) or "none"
    lines.append(f"| **total** | {n} | " + " | ".join(str(totals.get(c, 0)) for c in CLASSES) + f" | {shown} |  |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scale", type=float, default=1.0, help="fraction of the full case counts")
    ap.add_argument("--seed", type=int, default=0, help="seed of every generator")
    ap.add_argument("--parts", default="api,solve,simulate,cli,urdf,collision", help="comma-separated subset")
    ap.add_argument("--json", default=None, help="write the tallies here")
    ap.add_argument("--markdown", action="store_true", help="print the table as Markdown (the results page's)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    tallies = run(args.scale, args.seed, tuple(args.parts.split(",")))
    print("\n".join(markdown(tallies)) if args.markdown else report(tallies))
    print(f"wall {time.perf_counter() - t0:.1f} s, seed {args.seed}, scale {args.scale:g}")
    for name, t in tallies.items():
        for ex in t.examples:
            print(f"  {name}: {ex}")
        for ex in t.failures:
            print(f"  {name} failed: {ex}")
    if args.json:
        Path(args.json).write_text(json.dumps({k: t.as_dict() for k, t in tallies.items()}, indent=2) + "\n")


if __name__ == "__main__":
    main()
