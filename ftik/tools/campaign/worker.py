"""One campaign run on a Dask worker: :func:`run_one` turns a :class:`RunSpec` into a
:class:`RunRow` (the robot is loaded inside the worker, one per thread)."""

from __future__ import annotations

import math
import threading
import time
import warnings
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ftik.controllers import make_controller
from ftik.exceptions import FtikError, InfeasibleTicksWarning
from ftik.faults import FaultSchedule
from ftik.observer import FaultObserver
from ftik.paths import Path as EEPath
from ftik.robot import Robot, load_robot
from ftik.scenarios import THETA0
from ftik.simulation import simulate

from .grid import BETA, PATHS, RunSpec
from .row import Detection, RunRow

Array = NDArray[np.float64]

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
    q = np.asarray(q, dtype=np.float64)
    if q.ndim == 2 and q.shape[1] == robot.nq and np.all(np.isfinite(q)):  # checked once, not per tick
        jac = np.stack([robot.kinematics_unchecked(qk)[1] for qk in q])
    else:  # robot.jacobian says what is wrong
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


def detection(spec: RunSpec, report: dict[str, Any], names: list[str]) -> Detection:
    """The observer's verdicts from its report: per-joint status and delay, and counts."""
    status = report.get("joint_status") or {}
    times = report.get("detection_time_s") or {}
    if isinstance(status, (list, tuple)):
        status = dict(zip(names, status, strict=False))
    if isinstance(times, (list, tuple)):
        times = dict(zip(names, times, strict=False))
    lock_at = dict(zip(spec.locked, spec.lock_times_s, strict=True))
    det = Detection()
    detected = unexcited = missed = false_alarms = 0
    delays = []
    for name in names:
        st = status.get(name)
        det.status[name] = None if st is None else str(st)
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
        det.delay_s[name] = delay
    det.n_detected, det.n_unexcited_locked, det.n_missed, det.n_false_alarms = detected, unexcited, missed, false_alarms
    det.max_delay_s = max(delays) if delays else None
    return det


def run_one(spec: RunSpec) -> RunRow:
    """Simulate one campaign run and return its :class:`RunRow`.

    A pure function of ``spec``: it loads the robot in the calling process, so it can run on any
    Dask worker. An :class:`ftik.FtikError` (or any other exception) is recorded in the row's
    ``error`` field instead of being raised, so one bad run does not lose a campaign.

    :meth:`RunRow.to_dict` gives its flat table row (``status_<joint>`` / ``delay_<joint>_s``
    columns and detection counts when the observer is on).
    """
    t0 = time.perf_counter()
    row = RunRow.of(spec)
    try:
        robot = _worker_robot(spec.robot)
        # cast: the frozen path dataclasses have read-only ``start``/``duration``, which mypy does not
        # match against the Path protocol's plain attributes
        path = cast(EEPath, PATHS[spec.path](robot.position(THETA0)))
        obs = None
        if spec.observer:
            obs = FaultObserver(spec.observer_method, probe=spec.probe)  # type: ignore[arg-type]
        with warnings.catch_warnings():  # infeasible runs are what the campaign looks for
            warnings.simplefilter("ignore", InfeasibleTicksWarning)
            ctrl = make_controller(spec.solver, robot, beta=BETA)
            traj = simulate(robot, path, spec.faults, ctrl, dt=spec.dt, duration=spec.duration_s,
                            q0=THETA0, aware=not spec.observer, observer=obs)
        err = traj.position_error
        sched = FaultSchedule(spec.faults, robot)
        locked_at = np.stack([sched.state(float(t), robot.nq).frozen for t in traj.t])
        sig = reduced_sigma_min(robot, traj.q, locked_at)
        fb = np.flatnonzero(traj.fallback)
        row.ticks = int(traj.t.size)
        row.max_error_m, row.rms_error_m = float(err.max()), float(np.sqrt(np.mean(err**2)))
        row.final_error_m = float(err[-1])
        row.fallback_ticks, row.feasible = int(fb.size), bool(fb.size == 0)
        row.first_fallback_s = float(traj.t[fb[0]]) if fb.size else None
        row.min_sigma_reduced = float(sig.min())
        row.finite = bool(np.all(np.isfinite(traj.q)) and np.all(np.isfinite(err)))
        if obs is not None:
            row.detection = detection(spec, traj.meta, list(robot.joint_names))
    except Exception as exc:  # noqa: BLE001 - recorded, the campaign goes on
        kind = "" if isinstance(exc, FtikError) else f"{type(exc).__name__}: "
        row.error, row.feasible = f"{kind}{exc}", None
    row.wall_time_s = time.perf_counter() - t0
    return row


def worker_check() -> str:
    """Run on a worker: the ftik version it imports (proves the workers can run the campaign)."""
    import ftik

    return str(ftik.__version__)


