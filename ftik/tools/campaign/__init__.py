"""Fault campaign: every combination of locked joints on the paper's paths, on Dask.

The grid (issue 7) is

- **lock sets**: every set of 1..``max_locked`` joints out of the robot's n (for the iiwa and
  ``max_locked=3``: 7 + 21 + 35 = 63 sets);
- **lock times**: how a set's joints lock along the path is the ``lock_mode``:

  - ``"simultaneous"`` (default): one run per lock time ``t`` in ``lock_times``; every joint of
    the set locks at ``t``. With ``lock_times = (0, 10, 20)`` s that is 63 x 3 = 189 runs per
    path and arm: a lock from the start, a third and two thirds along the path.
  - ``"staggered"``: one run per set; its joints, in ascending joint order, lock one after the
    other at ``lock_times[0], lock_times[1], ...`` (a cascade of failures: the first at 0 s, the
    second at 10 s, the third at 20 s). Needs ``len(lock_times) >= max_locked``.

- **paths**: ``"circle"`` and ``"square"`` of SPEC §6 (30 s, from the paper's ``THETA0``);
- **arms**: ``observer=False`` — the controller knows the faults (``aware=True``, the paper's
  fault-tolerant planning); ``observer=True`` — the controller does not know them
  (``aware=False``) and a :class:`ftik.observer.FaultObserver` feeds its verdicts back into the
  QP box. The observer arm is skipped, and the summary says so, when :mod:`ftik.observer` cannot
  be imported.

Every run is a pure function of a small :class:`RunSpec` (:func:`run_one`), which loads the robot
inside the worker; the runs are mapped onto a Dask cluster: a ``distributed.LocalCluster`` on
this machine by default (2 worker processes, 1 thread each), or the scheduler at ``scheduler=``
(whose workers must have ftik installed) — the same code path either way.

Timing: the default campaign period is ``dt = 1e-2`` s (:data:`DEFAULT_DT`). The tracking error
at 10 ms is larger than at the paper's 1 ms (second-order remainder of the zero-order hold,
~1e-6 m on the healthy circle instead of ~1e-8 m), but the campaign asks *which faults the arm
tolerates*: a lock set either leaves ``J u = v_d`` reachable inside the box (no fallback tick)
or it does not, and that is a property of the lock set and its lock time, not of ``dt`` (the
most marginal case of the full grid, the square with joint 6 locked at 0 s, is infeasible for
the same ~25 ms at the 15 s corner at dt = 10, 5 and 1 ms, 2/5/25 fallback ticks). The full
grid (756 runs) took 1303 s on the 2-worker local cluster of a shared 2-core machine. Infeasible
runs are the expensive ones (every fallback tick solves a bounded least-squares problem).
"""

from __future__ import annotations

import itertools
import json
import math
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray

from ftik._validate import positive
from ftik.controllers import make_controller
from ftik.exceptions import FtikError, InfeasibleTicksWarning, InvalidInput
from ftik.faults import FaultSchedule, JointLock
from ftik.paths import Circle, Polyline, square
from ftik.paths import Path as EEPath
from ftik.robot import Robot, load_robot
from ftik.scenarios import THETA0
from ftik.simulation import MAX_TICKS, simulate

Array = NDArray[np.float64]

#: Paths of SPEC §6 by campaign name, built from the start point ``r(0)`` [m].
PATHS: dict[str, Callable[[Array], Circle | Polyline]] = {
    "circle": lambda r0: Circle(r0, 0.2, 30.0, "xy"),
    "square": lambda r0: square(r0, 0.2, 30.0),
}
#: Default lock times [s]: from the start, a third and two thirds along the 30 s paths.
DEFAULT_LOCK_TIMES = (0.0, 10.0, 20.0)
#: Default campaign control period [s] (see the module docstring).
DEFAULT_DT = 1e-2
#: Default simulated time per run [s] (the paths' duration).
DEFAULT_DURATION = 30.0
#: Position-limit gain [1/s] the campaign's controller uses (simulate's default).
BETA = 2.0

LockMode = Literal["simultaneous", "staggered"]
ObserverArms = Literal["both", "on", "off"]


@dataclass(frozen=True)
class RunSpec:
    """One campaign run, small enough to ship to a worker.

    Attributes:
        path: Name in :data:`PATHS`.
        locked: Locked joints by name, ascending joint order.
        lock_times_s: Lock time of each joint of ``locked`` [s], same length.
        observer: ``False``: controller knows the faults (aware); ``True``: unaware controller
            with the fault observer's verdicts fed back.
        dt: Control period [s].
        duration_s: Simulated time [s].
        solver: QP backend name.
        robot: Robot name for :func:`ftik.load_robot` (loaded inside the worker).
        observer_method: The observer's deciding estimate, ``"lsq"`` or ``"paper"``
            (:class:`ftik.observer.FaultObserver`).
    """

    path: str
    locked: tuple[str, ...]
    lock_times_s: tuple[float, ...]
    observer: bool
    dt: float = DEFAULT_DT
    duration_s: float = DEFAULT_DURATION
    solver: str = "exact"
    robot: str = "iiwa7"
    observer_method: str = "lsq"

    @property
    def label(self) -> str:
        """Short name of the lock set, e.g. ``"2+4"`` for joints 2 and 4 (1-based numbers)."""
        return set_label(self.locked)

    @property
    def faults(self) -> list[JointLock]:
        """The plant's faults."""
        return [JointLock(j, t) for j, t in zip(self.locked, self.lock_times_s, strict=True)]


def set_label(locked: Sequence[str]) -> str:
    """``("joint2", "joint4") -> "2+4"`` (names without a trailing number are kept whole)."""
    parts = []
    for name in locked:
        digits = name[len(name.rstrip("0123456789")):]
        parts.append(digits or name)
    return "+".join(parts)


def lock_sets(n_joints: int, max_locked: int) -> list[tuple[int, ...]]:
    """Every set of 1..``max_locked`` joint indices out of ``n_joints``, smaller sets first."""
    return [c for k in range(1, max_locked + 1) for c in itertools.combinations(range(n_joints), k)]


def observer_available() -> str | None:
    """``None`` when :class:`ftik.observer.FaultObserver` imports, else why not."""
    try:
        from ftik.observer import FaultObserver  # noqa: F401
    except ImportError as exc:
        return f"ftik.observer is not importable ({exc})"
    return None


def _same_time(t: float) -> Callable[[int], tuple[float, ...]]:
    return lambda k: (t,) * k


def _cascade(times: tuple[float, ...]) -> Callable[[int], tuple[float, ...]]:
    return lambda k: times[:k]


def build_grid(
    paths: Sequence[str] = ("circle", "square"),
    max_locked: int = 3,
    lock_times: Sequence[float] = DEFAULT_LOCK_TIMES,
    lock_mode: LockMode = "simultaneous",
    dt: float = DEFAULT_DT,
    duration: float = DEFAULT_DURATION,
    observer: ObserverArms = "both",
    solver: str = "exact",
    robot: Robot | None = None,
    observer_method: str = "lsq",
) -> list[RunSpec]:
    """The campaign's runs, validated before any worker starts.

    Args:
        paths: Names in :data:`PATHS`.
        max_locked: Largest lock set, 1..n.
        lock_times: Lock times [s], each in ``[0, duration)``.
        lock_mode: How a set's joints lock (see the module docstring).
        dt: Control period [s], ``0 < dt < 1/beta`` (0.5 s).
        duration: Simulated time per run [s].
        observer: Which arms: ``"both"``, ``"on"`` (observer only) or ``"off"`` (aware only).
        solver: QP backend name.
        robot: For the joint names; default the iiwa7.
        observer_method: ``"lsq"`` or ``"paper"`` (see :class:`ftik.observer.FaultObserver`).

    Raises:
        InvalidInput: unknown path, mode or arm; ``max_locked`` out of range; bad times or dt.
    """
    robot = robot or load_robot("iiwa7")
    paths = list(paths)
    if not paths:
        raise InvalidInput("no paths given; paths: " + ", ".join(PATHS))
    unknown = [p for p in paths if p not in PATHS]
    if unknown:
        raise InvalidInput(f"unknown paths {unknown}; paths: {sorted(PATHS)}")
    if len(set(paths)) != len(paths):
        raise InvalidInput(f"paths repeated: {paths}")
    if isinstance(max_locked, bool) or not isinstance(max_locked, (int, np.integer)):
        raise InvalidInput(f"max_locked must be an integer, got {max_locked!r}")
    if not 1 <= int(max_locked) <= robot.nq:
        raise InvalidInput(f"max_locked must be in 1..{robot.nq}, got {max_locked}")
    dt = positive(dt, "dt")
    duration = positive(duration, "duration")
    if BETA * dt >= 1.0:
        raise InvalidInput(f"dt = {dt:g} s is too coarse: the joint-limit gain needs dt < {1 / BETA:g} s")
    ticks = duration / dt
    if ticks < 1.0:
        raise InvalidInput(f"duration {duration:g} s is shorter than one tick of dt = {dt:g} s")
    if ticks > MAX_TICKS:
        raise InvalidInput(f"{ticks:.3g} ticks per run (duration / dt) exceeds {MAX_TICKS}")
    try:
        times = [float(t) for t in lock_times]
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"lock times must be numbers, got {lock_times!r}") from exc
    if not times:
        raise InvalidInput("no lock times given")
    bad = [t for t in times if not (math.isfinite(t) and 0.0 <= t < duration)]
    if bad:
        raise InvalidInput(f"lock times must be finite and in [0, {duration:g}) s, got {bad}")
    if len(set(times)) != len(times):
        raise InvalidInput(f"lock times repeated: {times}")
    if observer not in ("both", "on", "off"):
        raise InvalidInput(f"observer arms must be 'both', 'on' or 'off', got {observer!r}")
    arms = {"both": (False, True), "on": (True,), "off": (False,)}[observer]
    if observer_method not in ("lsq", "paper"):
        raise InvalidInput(f"observer method must be 'lsq' or 'paper', got {observer_method!r}")
    timings: list[Callable[[int], tuple[float, ...]]]
    if lock_mode == "simultaneous":
        timings = [_same_time(t) for t in times]
    elif lock_mode == "staggered":
        if len(times) < max_locked:
            raise InvalidInput(f"staggered locks need at least max_locked = {max_locked} lock times, "
                               f"got {times}")
        timings = [_cascade(tuple(sorted(times)))]
    else:
        raise InvalidInput(f"lock mode must be 'simultaneous' or 'staggered', got {lock_mode!r}")
    specs = []
    for arm in arms:
        for name in paths:
            for timing in timings:
                for idx in lock_sets(robot.nq, int(max_locked)):
                    locked = tuple(robot.joint_names[i] for i in idx)
                    times_k = timing(len(idx))
                    specs.append(RunSpec(name, locked, times_k, arm, dt, duration, solver, robot.name,
                                         observer_method))
    return specs


_local = threading.local()


def _worker_robot(name: str) -> Robot:
    """This thread's robot (a :class:`Robot` owns its ``pin.Data``, so one per thread)."""
    cache: dict[str, Robot] = getattr(_local, "robots", None) or {}
    _local.robots = cache
    if name not in cache:
        cache[name] = load_robot(name)
    return cache[name]


def reduced_sigma_min(robot: Robot, q: Array, locked_at: NDArray[np.bool_]) -> Array:
    """Smallest singular value [m/rad] of the position Jacobian with the locked columns removed.

    Args:
        robot: The arm.
        q: Joint angles per tick [rad], (T, n).
        locked_at: Which joints are locked at each tick, (T, n) bool.

    Returns:
        (T,) — 0 where fewer free joints than task rows remain.
    """
    jac = np.stack([robot.jacobian(qk) for qk in q])
    out = np.zeros(q.shape[0])
    masks, inverse = np.unique(locked_at, axis=0, return_inverse=True)
    inverse = np.asarray(inverse).reshape(-1)
    for m, mask in enumerate(masks):
        rows = np.flatnonzero(inverse == m)
        free = ~mask
        if free.sum() >= jac.shape[1]:
            out[rows] = np.linalg.svd(jac[rows][:, :, free], compute_uv=False)[:, -1]
    return out


def _detection(spec: RunSpec, report: dict[str, Any], names: list[str]) -> dict[str, Any]:
    """Verdict columns from the observer's report: per-joint status and delay, and counts."""
    status = report.get("joint_status") or {}
    times = report.get("detection_time_s") or {}
    if isinstance(status, (list, tuple)):
        status = dict(zip(names, status, strict=False))
    if isinstance(times, (list, tuple)):
        times = dict(zip(names, times, strict=False))
    lock_at = dict(zip(spec.locked, spec.lock_times_s, strict=True))
    row: dict[str, Any] = {}
    detected = unexcited = missed = false_alarms = 0
    delays = []
    for name in names:
        st = status.get(name)
        row[f"status_{name}"] = None if st is None else str(st)
        delay = None
        if name in lock_at:
            if st == "faulty":
                detected += 1
                t_det = times.get(name) if isinstance(times, dict) else None
                if t_det is not None and math.isfinite(float(t_det)):
                    delay = float(t_det) - lock_at[name]
                    delays.append(delay)
            elif st == "unexcited":
                unexcited += 1
            else:
                missed += 1
        elif st == "faulty":
            false_alarms += 1
        row[f"delay_{name}_s"] = delay
    row.update(n_detected=detected, n_unexcited_locked=unexcited, n_missed=missed,
               n_false_alarms=false_alarms, max_delay_s=max(delays) if delays else None)
    return row


def _base_row(spec: RunSpec) -> dict[str, Any]:
    return {
        "path": spec.path, "locked": list(spec.locked), "lock_set": spec.label, "n_locked": len(spec.locked),
        "lock_times_s": list(spec.lock_times_s), "observer": spec.observer, "aware": not spec.observer,
        "dt": spec.dt, "duration_s": spec.duration_s, "solver": spec.solver,
        "observer_method": spec.observer_method if spec.observer else None,
    }


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Simulate one campaign run and return its table row (a flat, JSON-ready dict).

    A pure function of ``spec``: it loads the robot in the calling process, so it can run on any
    Dask worker. An :class:`ftik.FtikError` (or any other exception) is recorded in the row's
    ``error`` field instead of being raised, so one bad run does not lose a campaign.

    Row fields: ``path``, ``locked`` (names), ``lock_set`` (label), ``n_locked``,
    ``lock_times_s``, ``observer``, ``aware``, ``dt``, ``duration_s``, ``ticks``,
    ``max_error_m``, ``rms_error_m``, ``final_error_m`` [m], ``fallback_ticks``, ``feasible``
    (no fallback tick), ``first_fallback_s`` [s], ``min_sigma_reduced`` [m/rad] (smallest
    singular value of the Jacobian without the columns locked at each tick, over the run),
    ``status_<joint>`` / ``delay_<joint>_s`` [s] and detection counts when the observer is on,
    ``wall_time_s`` [s], ``error``.
    """
    t0 = time.perf_counter()
    row = _base_row(spec)
    try:
        robot = _worker_robot(spec.robot)
        # cast: the frozen path dataclasses have read-only ``start``/``duration``, which mypy does not
        # match against the Path protocol's plain attributes
        path = cast(EEPath, PATHS[spec.path](robot.position(THETA0)))
        obs = None
        if spec.observer:
            from ftik.observer import FaultObserver

            obs = FaultObserver(spec.observer_method, probe=False)  # type: ignore[arg-type]
        with warnings.catch_warnings():  # infeasible runs are what the campaign looks for
            warnings.simplefilter("ignore", InfeasibleTicksWarning)
            ctrl = make_controller(spec.solver, robot, beta=BETA)
            traj = simulate(robot, path, spec.faults, ctrl, dt=spec.dt, duration=spec.duration_s,
                            q0=THETA0, aware=not spec.observer, observer=obs)
        err = traj.position_error
        sched = FaultSchedule(spec.faults, robot)
        locked_at = np.stack([sched.effectiveness(float(t), robot.nq) == 0.0 for t in traj.t])
        sig = reduced_sigma_min(robot, traj.q, locked_at)
        fb = np.flatnonzero(traj.fallback)
        row.update(
            ticks=int(traj.t.size), max_error_m=float(err.max()), rms_error_m=float(np.sqrt(np.mean(err**2))),
            final_error_m=float(err[-1]), fallback_ticks=int(fb.size), feasible=bool(fb.size == 0),
            first_fallback_s=float(traj.t[fb[0]]) if fb.size else None, min_sigma_reduced=float(sig.min()),
            finite=bool(np.all(np.isfinite(traj.q)) and np.all(np.isfinite(err))), error=None,
        )
        if obs is not None:
            row.update(_detection(spec, traj.meta, list(robot.joint_names)))
    except Exception as exc:  # noqa: BLE001 - recorded, the campaign goes on
        kind = "" if isinstance(exc, FtikError) else f"{type(exc).__name__}: "
        row.update(error=f"{kind}{exc}", feasible=None)
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _worker_check() -> str:
    """Run on a worker: the ftik version it imports (proves the workers can run the campaign)."""
    import ftik

    return str(ftik.__version__)


@dataclass
class CampaignResult:
    """What :func:`run_campaign` returns.

    Attributes:
        rows: One dict per run (see :func:`run_one`), in grid order.
        config: The campaign's parameters.
        wall_time_s: Wall time of the whole grid on the cluster [s] (cluster start excluded).
        observer_skipped: Why the observer arm did not run, or ``None``.
        scheduler: ``"LocalCluster(n workers)"`` or the scheduler address used.
    """

    rows: list[dict[str, Any]]
    config: dict[str, Any]
    wall_time_s: float
    observer_skipped: str | None = None
    scheduler: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Headline figures: tolerated / infeasible lock sets per path, detection, timing."""
        return summarize(self)

    def write(self, out: str | Path) -> list[Path]:
        """Write ``runs.parquet`` (or ``runs.csv`` without pyarrow), ``summary.json`` and
        ``max_error.png`` into the existing directory ``out``; return the paths."""
        out = Path(out)
        files = [write_table(self.rows, out / "runs"), out / "summary.json"]
        files[1].write_text(json.dumps(self.summary(), indent=2, default=_json_default) + "\n")
        files.append(plot_heatmap(self, out / "max_error.png"))
        return files


def _json_default(obj: Any) -> Any:
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def run_campaign(
    paths: Sequence[str] = ("circle", "square"),
    max_locked: int = 3,
    lock_times: Sequence[float] = DEFAULT_LOCK_TIMES,
    lock_mode: LockMode = "simultaneous",
    dt: float = DEFAULT_DT,
    duration: float = DEFAULT_DURATION,
    observer: ObserverArms = "both",
    solver: str = "exact",
    observer_method: str = "lsq",
    scheduler: str | None = None,
    n_workers: int = 2,
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    specs: Iterable[RunSpec] | None = None,
    connect_timeout_s: float = 10.0,
) -> CampaignResult:
    """Run the fault campaign on Dask and return its rows.

    Args:
        paths, max_locked, lock_times, lock_mode, dt, duration, observer, solver, observer_method:
            The grid, see :func:`build_grid` (dt [s], duration [s], lock times [s]).
        scheduler: Address of a running Dask scheduler (``"tcp://host:8786"``); ``None`` starts a
            ``distributed.LocalCluster`` of ``n_workers`` processes with 1 thread each.
        n_workers: Workers of the local cluster (ignored with ``scheduler``).
        progress: Called as ``progress(done, total, row)`` as each run finishes.
        specs: Run exactly these instead of the grid (the other grid arguments are ignored).
        connect_timeout_s: How long to try reaching ``scheduler`` [s].

    Raises:
        InvalidInput: bad grid arguments, before any worker starts.
        FtikError: the scheduler cannot be reached, or its workers cannot import ftik.
    """
    skipped = None
    if specs is None:
        skipped = observer_available() if observer in ("both", "on") else None
        arms: ObserverArms = observer
        if skipped is not None:
            if observer == "on":
                raise FtikError(f"observer arm requested but {skipped}")
            arms = "off"
        specs = build_grid(paths, max_locked, lock_times, lock_mode, dt, duration, arms, solver,
                           observer_method=observer_method)
    spec_list = list(specs)
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise InvalidInput(f"n_workers must be a positive integer, got {n_workers!r}")
    config = {
        "paths": list(paths), "max_locked": max_locked, "lock_times_s": [float(t) for t in lock_times],
        "lock_mode": lock_mode, "dt": dt, "duration_s": duration, "observer_arms": observer, "solver": solver,
        "observer_method": observer_method,
        "runs": len(spec_list),
    }
    timeout = positive(connect_timeout_s, "connect_timeout_s")
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    try:
        if scheduler is None:
            try:
                # dashboard ":0", not None: the scheduler binds its HTTP port even without a
                # dashboard, and the default 8787 may be taken by another cluster
                cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=40)
            except (RuntimeError, OSError, TimeoutError) as exc:
                raise FtikError(
                    f"could not start a local Dask cluster ({exc}); from a script, call run_campaign under "
                    "`if __name__ == '__main__':` (Dask starts its workers with the spawn method, which "
                    "re-imports the main module)") from exc
            client = Client(cluster)
            where = f"LocalCluster({n_workers} workers x 1 thread)"
        else:
            try:
                client = Client(scheduler, timeout=f"{timeout}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise FtikError(f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}") from exc
            where = str(scheduler)
        try:
            try:
                client.submit(_worker_check, pure=False).result(timeout=120)
            except Exception as exc:  # noqa: BLE001 - any worker-side failure means the same thing
                raise FtikError(f"the Dask workers at {where} cannot run ftik ({type(exc).__name__}: {exc}); "
                                "install ftik in the workers' environment") from exc
            t0 = time.perf_counter()
            futures = client.map(run_one, spec_list, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            rows: list[dict[str, Any] | None] = [None] * len(spec_list)
            done = 0
            for fut in as_completed(futures):
                i = index[fut.key]
                try:
                    row = fut.result()
                except Exception as exc:  # noqa: BLE001 - a worker died: record, go on
                    row = {**_base_row(spec_list[i]), "feasible": None, "wall_time_s": None,
                           "error": f"worker failure: {type(exc).__name__}: {exc}"}
                rows[i] = row
                done += 1
                if progress is not None:
                    progress(done, len(spec_list), row)
            wall = time.perf_counter() - t0
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
    return CampaignResult([r for r in rows if r is not None], config, wall, skipped, where)


# --- results --------------------------------------------------------------------------------


def _times_key(row: dict[str, Any]) -> str:
    """``"10"`` when the set's joints lock together at 10 s, else ``"0,10,20"`` (staggered)."""
    times = [float(t) for t in row["lock_times_s"]]
    if len(set(times)) == 1:
        return f"{times[0]:g}"
    return ",".join(f"{t:g}" for t in times)


def _column_key(row: dict[str, Any]) -> str:
    times = [float(t) for t in row["lock_times_s"]]
    return f"{row['path']}@{times[0]:g} s" if len(set(times)) == 1 else f"{row['path']}\nstaggered"


def summarize(result: CampaignResult) -> dict[str, Any]:
    """Summary of a campaign (written as ``summary.json``).

    Feasibility comes from the aware arm (the controller knows the faults, so a fallback tick
    means the lock set itself makes the path unreachable); a lock set is *tolerated* on a path
    when every one of its runs there had no fallback tick. ``minimal_infeasible`` lists the
    infeasible sets that contain no smaller infeasible set.
    """
    rows = result.rows
    ok = [r for r in rows if r.get("error") is None]
    out: dict[str, Any] = {
        "config": result.config, "scheduler": result.scheduler, "runs": len(rows),
        "errors": [{"path": r.get("path"), "locked": r.get("locked"), "observer": r.get("observer"),
                    "error": r.get("error")} for r in rows if r.get("error") is not None],
        "wall_time_s": result.wall_time_s,
        "run_time_sum_s": float(sum(r.get("wall_time_s") or 0.0 for r in ok)),
        "observer_arm": "skipped: " + result.observer_skipped if result.observer_skipped else "ran",
        "non_finite_runs": sum(1 for r in ok if not r.get("finite", True)),
        "feasibility": {}, "observer": {},
    }
    for path in result.config.get("paths", sorted({r["path"] for r in rows})):
        aware = [r for r in ok if r["path"] == path and not r["observer"]]
        if not aware:
            continue
        by_set: dict[str, list[dict[str, Any]]] = {}
        for r in aware:
            by_set.setdefault(r["lock_set"], []).append(r)
        tolerated = [s for s, rs in by_set.items() if all(r["feasible"] for r in rs)]
        infeasible = {s: [_times_key(r) for r in rs if not r["feasible"]] for s, rs in by_set.items()
                      if not all(r["feasible"] for r in rs)}
        bad_sets = [frozenset(s.split("+")) for s in infeasible]
        minimal = [s for s in infeasible
                   if not any(b < frozenset(s.split("+")) for b in bad_sets)]
        feas_err = [r["max_error_m"] for r in aware if r["feasible"]]
        always = [s for s, rs in by_set.items() if not any(r["feasible"] for r in rs)]
        depends = {s: {"infeasible_at_s": infeasible[s], "tolerated_at_s": [_times_key(r) for r in rs if r["feasible"]]}
                   for s, rs in by_set.items() if s in infeasible and s not in always}
        out["feasibility"][path] = {
            "tolerated": tolerated, "infeasible": infeasible, "minimal_infeasible": minimal,
            "infeasible_at_every_lock_time": always, "depends_on_lock_time": depends,
            "n_tolerated": len(tolerated), "n_infeasible": len(infeasible),
            "max_error_feasible_runs_m": max(feas_err) if feas_err else None,
            "min_sigma_reduced_tolerated": min((r["min_sigma_reduced"] for r in aware if r["feasible"]),
                                               default=None),
        }
        watched = [r for r in ok if r["path"] == path and r["observer"]]
        if watched:
            delays = [r[f"delay_{j}_s"] for r in watched for j in r["locked"]
                      if r.get(f"delay_{j}_s") is not None]
            feas = {(r["lock_set"], _times_key(r)): r["feasible"] for r in aware}
            agree = [r for r in watched if feas.get((r["lock_set"], _times_key(r))) is not None]
            out["observer"][path] = {
                "runs": len(watched), "locked_joints": sum(r["n_locked"] for r in watched),
                "feasible_runs": sum(1 for r in watched if r["feasible"]),
                "infeasible_only_with_observer": [f"{r['lock_set']}@{_times_key(r)}" for r in agree
                                                  if feas[(r["lock_set"], _times_key(r))] and not r["feasible"]],
                "missed_locks": [f"{r['lock_set']}@{_times_key(r)}: {j} judged {r[f'status_{j}']}" for r in watched
                                 for j in r["locked"] if r.get(f"status_{j}") not in ("faulty", "unexcited")],
                "detected": sum(r.get("n_detected", 0) for r in watched),
                "unexcited_locked": sum(r.get("n_unexcited_locked", 0) for r in watched),
                "missed": sum(r.get("n_missed", 0) for r in watched),
                "false_alarms": sum(r.get("n_false_alarms", 0) for r in watched),
                "median_delay_s": float(np.median(delays)) if delays else None,
                "max_delay_s": float(np.max(delays)) if delays else None,
                "max_error_feasible_runs_m": max((r["max_error_m"] for r in watched if r["feasible"]), default=None),
                "median_error_feasible_runs_m": (float(np.median([r["max_error_m"] for r in watched if r["feasible"]]))
                                                 if any(r["feasible"] for r in watched) else None),
            }
    return out


def _cell(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return " ".join(str(v) for v in value)
    return value


def write_table(rows: list[dict[str, Any]], stem: Path) -> Path:
    """Write the rows as ``stem.parquet`` (pyarrow) or, without pyarrow, ``stem.csv``."""
    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        import csv

        target = stem.with_suffix(".csv")
        with target.open("w", newline="") as f:
            w = csv.DictWriter(f, columns)
            w.writeheader()
            for r in rows:
                w.writerow({k: _cell(r.get(k)) for k in columns})
        return target
    target = stem.with_suffix(".parquet")
    table = pa.Table.from_pylist([{k: r.get(k) for k in columns} for r in rows])
    pq.write_table(table, target)
    return target


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """Read a campaign table written by :func:`write_table` back into rows (Parquet only keeps
    the types; CSV cells come back as strings)."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return list(pq.read_table(path).to_pylist())
    import csv

    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def plot_heatmap(result: CampaignResult, target: str | Path) -> Path:
    """Heatmap of log10 max EE error [m] per lock set (rows) x path and lock times (columns),
    one panel per arm; infeasible runs (fallback ticks) are marked with a cross."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in result.rows if r.get("error") is None]
    sets: list[str] = []
    cols: list[str] = []
    for r in ok:
        if r["lock_set"] not in sets:
            sets.append(r["lock_set"])
        c = _column_key(r)
        if c not in cols:
            cols.append(c)
    arms = sorted({bool(r["observer"]) for r in ok})
    fig, axes = plt.subplots(1, max(1, len(arms)), figsize=(2.5 + 0.8 * len(cols) * max(1, len(arms)),
                                                            1.5 + 0.16 * len(sets)),
                             squeeze=False, constrained_layout=True)
    im = None
    for ax, arm in zip(axes[0], arms or [False], strict=False):
        grid = np.full((len(sets), len(cols)), np.nan)
        infeasible = np.zeros_like(grid, dtype=bool)
        for r in ok:
            if bool(r["observer"]) != arm:
                continue
            i, j = sets.index(r["lock_set"]), cols.index(_column_key(r))
            grid[i, j] = np.log10(max(float(r["max_error_m"]), 1e-12))
            infeasible[i, j] = not r["feasible"]
        im = ax.imshow(grid, aspect="auto", cmap="viridis", vmin=-8, vmax=0, interpolation="nearest")
        yy, xx = np.nonzero(infeasible)
        ax.scatter(xx, yy, marker="x", color="red", s=12, linewidths=0.8)
        ax.set_xticks(range(len(cols)), [c.replace("@", "\nlock @ ") for c in cols], fontsize=7)
        ax.set_yticks(range(len(sets)), sets, fontsize=6)
        ax.set_title("observer, unaware controller" if arm else "controller knows the faults", fontsize=9)
        ax.set_ylabel("locked joints")
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), label="log10 max EE error [m]  (x: infeasible)", shrink=0.6)
    fig.suptitle(f"fault campaign: dt = {result.config.get('dt')} s, {len(ok)} runs", fontsize=10)
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return Path(target)
