"""A simulated run: per-tick arrays, its summary, CSV/JSON output."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import InvalidInput

Array = NDArray[np.float64]


#: ``meta`` entries a summary carries over when the run has them (in this order).
SUMMARY_FROM_META = ("task", "tolerances", "joint_status", "detection_time_s", "sigma_final", "limit_violation")


@dataclass(frozen=True)
class RunSummary:
    """Headline figures of one run (:meth:`Trajectory.run_summary`), typed until they become JSON
    (:meth:`to_dict`, what ``summary.json`` holds).

    Attributes:
        scenario, robot, solver: From the run's ``meta`` (``None`` when absent).
        dt: Control period [s].
        duration_s: Simulated time [s].
        ticks: Control ticks (t = 0 included).
        max_position_error_m, rms_position_error_m, final_position_error_m: ``|x - xd|`` [m].
        faults: The fault schedule (JSON form).
        controller_knows_faults: Whether the controller was told the faults (``meta["aware"]``).
        fallback_ticks: Ticks whose task was unreachable (the least-squares fallback).
        failed_ticks: Ticks neither optimal nor a fallback.
        median_solve_us, p99_solve_us: Solve time per tick [µs].
        wall_time_s: Wall time of the loop [s].
        max_orientation_error_rad: Pose task: largest orientation error (base frame, log3) [rad].
        max_abs_error_per_axis: Pose task: largest error per axis (``x_m`` .. ``rz_rad``).
        from_meta: The :data:`SUMMARY_FROM_META` entries the run's ``meta`` has (task,
            tolerances, verdicts, detection times, final estimates, limit violation).
    """

    scenario: str | None
    robot: str | None
    solver: str | None
    dt: float | None
    duration_s: float
    ticks: int
    max_position_error_m: float
    rms_position_error_m: float
    final_position_error_m: float
    faults: list[dict[str, Any]]
    controller_knows_faults: bool | None
    fallback_ticks: int
    failed_ticks: int
    median_solve_us: float
    p99_solve_us: float
    wall_time_s: float | None
    max_orientation_error_rad: float | None = None
    max_abs_error_per_axis: dict[str, float] | None = None
    from_meta: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: every field by name (the pose fields only for a pose task), then the
        ``from_meta`` entries."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "from_meta" or (f.name in ("max_orientation_error_rad", "max_abs_error_per_axis")
                                          and value is None):
                continue
            out[f.name] = value
        out.update(self.from_meta)
        return out


@dataclass
class Trajectory:
    """One closed-loop run, one row per control tick ``k = 0..N`` (t = 0 included).

    Attributes:
        t: Tick times [s], shape (N+1,).
        q: Joint angles at each tick [rad], (N+1, n).
        qd: Actual joint velocity applied from each tick to the next [rad/s], (N+1, n)
            (the last row is the command computed at the final tick, not applied).
        qd_cmd: Commanded joint velocity [rad/s], (N+1, n).
        x: Actual end-effector position [m], (N+1, 3), base frame.
        xd: Desired end-effector position [m], (N+1, 3).
        status: Solver status per tick, (N+1,) of str.
        solve_time_s: Solve time per tick [s], (N+1,).
        fallback: Whether the least-squares fallback was used, (N+1,) bool.
        iterations: Solver iterations per tick (-1 when not reported), (N+1,).
        joint_names: Names of the n joints.
        columns: Extra per-tick columns (e.g. ``sigma1``), each (N+1,).
        meta: Run description (robot, solver, dt, faults, ...), JSON-serialisable.
    """

    t: Array
    q: Array
    qd: Array
    qd_cmd: Array
    x: Array
    xd: Array
    status: NDArray[np.str_]
    solve_time_s: Array
    fallback: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    joint_names: list[str]
    columns: dict[str, Array] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def position_error(self) -> Array:
        """``|x - xd|`` per tick [m], (N+1,)."""
        return np.linalg.norm(self.x - self.xd, axis=1)

    def run_summary(self) -> RunSummary:
        """Headline figures of the run, as a typed :class:`RunSummary`."""
        err = self.position_error
        st = self.solve_time_s * 1e6
        rot_max: float | None = None
        per_axis: dict[str, float] | None = None
        if "erx" in self.columns:  # pose task: orientation error (base frame, log3) [rad]
            rot = np.column_stack([self.columns[c] for c in ("erx", "ery", "erz")])
            rot_max = float(np.linalg.norm(rot, axis=1).max())
            axes = np.abs(np.hstack([self.x - self.xd, rot])).max(axis=0)
            per_axis = dict(zip(("x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad"), map(float, axes)))
        meta = self.meta
        return RunSummary(
            scenario=meta.get("scenario"),
            robot=meta.get("robot"),
            solver=meta.get("solver"),
            dt=meta.get("dt"),
            duration_s=float(self.t[-1] - self.t[0]),
            ticks=int(self.t.size),
            max_position_error_m=float(err.max()),
            rms_position_error_m=float(np.sqrt(np.mean(err**2))),
            final_position_error_m=float(err[-1]),
            faults=meta.get("faults", []),
            controller_knows_faults=meta.get("aware"),
            fallback_ticks=int(self.fallback.sum()),
            failed_ticks=int(np.sum((self.status != "optimal") & ~self.fallback)),
            median_solve_us=float(np.median(st)),
            p99_solve_us=float(np.percentile(st, 99)),
            wall_time_s=meta.get("wall_time_s"),
            max_orientation_error_rad=rot_max,
            max_abs_error_per_axis=per_axis,
            from_meta={key: meta[key] for key in SUMMARY_FROM_META if key in meta},
        )

    def summary(self) -> dict[str, Any]:
        """Headline figures of the run, JSON-serialisable (:meth:`run_summary` as a dict)."""
        return self.run_summary().to_dict()

    def header(self) -> list[str]:
        """CSV header: ``t,q1..qn,qd1..qdn,x,y,z,xd,yd,zd`` then extra columns."""
        n = self.q.shape[1]
        return (
            ["t"]
            + [f"q{i}" for i in range(1, n + 1)]
            + [f"qd{i}" for i in range(1, n + 1)]
            + ["x", "y", "z", "xd", "yd", "zd"]
            + list(self.columns)
        )

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per tick (SI units: s, rad, rad/s, m; base frame)."""
        path = Path(path)
        cols = [self.t[:, None], self.q, self.qd, self.x, self.xd] + [c[:, None] for c in self.columns.values()]
        data = np.hstack(cols)
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.header())
            w.writerows([repr(float(v)) for v in row] for row in data)
        return path

    @classmethod
    def from_csv(cls, path: str | Path, joint_names: list[str] | None = None) -> Trajectory:
        """Read a trajectory written by :meth:`to_csv` (the inverse of it).

        The CSV holds ``t``, ``q``, ``qd``, ``x``, ``xd`` and the extra columns; what it does not
        hold comes back as: ``qd_cmd = qd``, status ``"optimal"``, solve time NaN, no fallback,
        iterations -1, and ``meta`` empty (``summary.json`` carries the run's description).

        Args:
            path: The CSV file.
            joint_names: Names of the joints; default ``q1..qn`` from the header.

        Raises:
            InvalidInput: the file lacks ``t``, ``q1..``, ``x, y, z`` or ``xd, yd, zd``, has no
                rows, or holds non-numeric, NaN or infinite values.
        """
        path = Path(path)
        with path.open(newline="") as f:
            header = [name.strip() for name in next(csv.reader(f), [])]
        cols = {name: i for i, name in enumerate(header)}
        n = 0
        while f"q{n + 1}" in cols:
            n += 1
        required = ["t", "x", "y", "z", "xd", "yd", "zd"]
        missing = [c for c in required if c not in cols] or ([] if n else ["q1.."])
        if missing:
            raise InvalidInput(f"{path} lacks columns {missing}; header: {header}")
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float)
        except ValueError as exc:
            raise InvalidInput(f"cannot read {path}: {exc}") from exc
        if data.shape[0] == 0:
            raise InvalidInput(f"{path} has no rows")
        if not np.all(np.isfinite(data)):
            raise InvalidInput(f"{path} holds NaN or infinite values")

        def pick(names: list[str]) -> Array:
            return np.ascontiguousarray(data[:, [cols[c] for c in names]])

        qd_names = [f"qd{i}" for i in range(1, n + 1)]
        qd = pick(qd_names) if all(c in cols for c in qd_names) else np.zeros((data.shape[0], n))
        known = {"t", *required, *(f"q{i}" for i in range(1, n + 1)), *qd_names}
        ticks = data.shape[0]
        return cls(
            t=data[:, cols["t"]].copy(),
            q=pick([f"q{i}" for i in range(1, n + 1)]),
            qd=qd,
            qd_cmd=qd.copy(),
            x=pick(["x", "y", "z"]),
            xd=pick(["xd", "yd", "zd"]),
            status=np.full(ticks, "optimal"),
            solve_time_s=np.full(ticks, np.nan),
            fallback=np.zeros(ticks, dtype=bool),
            iterations=np.full(ticks, -1, dtype=np.int64),
            joint_names=list(joint_names) if joint_names is not None else [f"q{i}" for i in range(1, n + 1)],
            columns={name: data[:, i].copy() for name, i in cols.items() if name not in known},
        )

    def write_summary(self, path: str | Path) -> Path:
        """Write :meth:`summary` as JSON."""
        path = Path(path)
        path.write_text(json.dumps(self.summary(), indent=2) + "\n")
        return path
