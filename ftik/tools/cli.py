"""The ``ftik`` command line: ``ftik run``, ``ftik bench``, ``ftik campaign``, ``ftik view``,
``ftik scenarios``, ``ftik solvers``, ``ftik --version``.

Output is plain text through rich with markup off, so a message is printed exactly as written
(``pip install 'ftik[viewer]'``, units such as ``[m]``). Every name and option is checked before
anything runs or any progress bar is drawn; the run's numba kernels are then compiled (first run
only) or loaded from the cache behind a status line, before the progress bar.

Output directories: a command writes its result files (:data:`RESULT_FILES`) into ``--out DIR``
(default ``ftik-out/<name>``). Into a directory that does not exist or is empty it writes; in
its own default directory it replaces its earlier results with a note saying so (re-running
the quick start just works); a directory given with ``--out`` that holds earlier results, or a
directory that holds files ftik did not write, is refused unless ``--force`` (which replaces
the result files and leaves any other file alone).
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table
from rich.text import Text

from ftik import __version__
from ftik._validate import positive
from ftik.exceptions import FtikError, InfeasibleTicksWarning, SolverNotFound
from ftik.plant import Plant
from ftik.tools.robot_options import add_robot_arguments, describe, robot_from_args, start_suggestion
from ftik.trajectory import Smoothness

#: Where everything is printed: markup off, so text in square brackets is printed as written.
console = Console(markup=False, highlight=False)

#: The solver of ``ftik run`` when ``--solver`` is not given: the paper's primal-dual neural
#: network (7) on the fault-set QP (6).
DEFAULT_SOLVER = "pdnn"

#: The files each command writes into its output directory: what counts as its earlier results.
RESULT_FILES = {
    "run": ("trajectory.csv", "summary.json", "joints.png", "path.png", "observer.png"),
    "bench": ("bench.json", "bench.png"),
    "campaign": ("runs.parquet", "summary.json", "max_error.png"),
}


def error(message: str) -> None:
    """Print ``ftik: error: message`` on one line (never wrapped), markup-free."""
    console.print(Text.assemble(("ftik: error: ", "bold red"), message), soft_wrap=True)


def note(message: str, label: str = "note", style: str = "cyan") -> None:
    """Print ``label: message``, markup-free."""
    console.print(Text.assemble((f"{label}: ", style), message))


def _names(paths: Sequence[Path], limit: int = 4) -> str:
    names = [p.name for p in paths[:limit]] + (["…"] if len(paths) > limit else [])
    return ", ".join(names)


def check_out_dir(out: Path, force: bool, results: Sequence[str], default: bool = False) -> list[Path]:
    """Whether ``out`` may take a command's results, decided before anything runs (nothing is
    created or removed here).

    Args:
        out: The output directory.
        force: ``--force``: replace earlier results (other files are left alone).
        results: The names of the files the command writes (:data:`RESULT_FILES`).
        default: ``out`` is the command's default directory (no ``--out``): its earlier results
            are replaced.

    Returns:
        The earlier result files :func:`prepare_out_dir` removes.

    Raises:
        FtikError: ``out`` is a file or under one; it holds earlier results (a directory given
            with ``--out``) or files ftik did not write, and ``force`` is off.
    """
    if out.exists() and not out.is_dir():
        raise FtikError(f"output path {out} exists and is not a directory")
    parent = out
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise FtikError(f"cannot write to output directory {out}: {parent} is a file")
    if not out.is_dir():
        return []
    entries = sorted(out.iterdir())
    ours = [p for p in entries if p.name in results and p.is_file()]
    foreign = [p for p in entries if p not in ours]
    if force or (default and not foreign):
        return ours
    if ours and foreign:
        raise FtikError(f"output directory {out} holds earlier results and files ftik did not write "
                        f"({_names(foreign)}); move those, give another --out, or pass --force to replace "
                        "the results (other files are left alone)")  # fmt: skip
    if ours:
        raise FtikError(f"output directory {out} already holds results ({_names(ours)}); pass --force to "
                        "overwrite them, or --out elsewhere")  # fmt: skip
    raise FtikError(f"output directory {out} is not empty and holds no ftik results ({_names(foreign)}); "
                    "give a new or empty --out, or pass --force to write ftik's files beside them "
                    "(they are left alone)")  # fmt: skip


def prepare_out_dir(out: Path, replace: Sequence[Path] = ()) -> Path:
    """Create ``out`` (checked by :func:`check_out_dir`) and remove the earlier result files
    ``replace``.

    Raises:
        FtikError: ``out`` cannot be created or written.
    """
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".ftik-write-test"
        probe.write_text("")
        probe.unlink()
        for old in replace:
            old.unlink(missing_ok=True)
    except OSError as exc:
        raise FtikError(f"cannot write to output directory {out}: {exc.strerror or exc}") from exc
    return out


def output_dir(given: str | None, default: str, force: bool, command: str) -> Callable[[], Path]:
    """Check the output directory of ``command`` now; the returned call creates it (and replaces
    earlier results, with a note) once the run is about to write.

    Raises:
        FtikError: as :func:`check_out_dir`.
    """
    out = Path(given or default)
    replace = check_out_dir(out, force, RESULT_FILES[command], default=given is None)

    def create() -> Path:
        prepare_out_dir(out, replace)
        if replace and given is None:
            note(f"replaced the earlier results in {out} (give --out DIR to keep runs apart)")
        return out

    return create


def progress_bar() -> Progress:
    """The progress bar of a run (markup off: the description is printed as written)."""
    return Progress(
        TextColumn("{task.description}", style="bold", markup=False),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f}%"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


# --------------------------------------------------------------------------------------------
# Kernels: compiled on the first run, loaded from numba's cache later


@dataclass(frozen=True)
class KernelReport:
    """What getting a run's kernels ready took.

    Attributes:
        seconds: Wall time of the warm-up run [s].
        compiled: Kernels numba compiled (not in its cache, or the cache was stale).
        loaded: Kernels numba loaded from its cache.
    """

    seconds: float
    compiled: int
    loaded: int


def kernel_counts() -> tuple[int, int]:
    """``(compiled, loaded)``: how many of ftik's numba kernels this process has compiled and
    loaded from numba's on-disk cache so far (numba's dispatcher cache statistics)."""
    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # pragma: no cover - numba is a dependency
        return 0, 0
    compiled = loaded = 0
    for name, module in list(sys.modules.items()):
        if name != "ftik" and not name.startswith("ftik."):
            continue
        for obj in list(vars(module).values()):
            if isinstance(obj, CPUDispatcher) and getattr(obj, "__module__", None) == name:
                stats = obj.stats
                compiled += sum(stats.cache_misses.values())
                loaded += sum(stats.cache_hits.values())
    return compiled, loaded


#: A warm-up that takes longer than this shows the "compiling kernels" status line [s].
STATUS_DELAY_S = 0.4
#: Ticks of the warm-up run.
WARMUP_TICKS = 3


def kernels(count: int) -> str:
    """``1 kernel``, ``3 kernels``."""
    return f"{count} kernel{'' if count == 1 else 's'}"


def _short(kernel: str) -> str:
    """``ftik.solvers.tick.stages.task`` as ``tick.stages.task``."""
    return kernel.removeprefix("ftik.").removeprefix("solvers.")


@contextmanager
def compiling_status(delay: float = STATUS_DELAY_S) -> Iterator[None]:
    """While the block runs, say when numba compiles: on a terminal a spinner (shown once the
    block has run ``delay`` seconds, so a warm start, which only loads cached kernels, shows
    nothing) naming how many kernels it has compiled and which one it is on; elsewhere one line
    at the first compile. Replaces the library's log line (:mod:`ftik.compiling`)."""
    from ftik import compiling

    if not console.is_terminal:
        said: list[bool] = []

        def first(done: int, kernel: str) -> None:
            if not said:
                said.append(True)
                note("compiling numba kernels (first run of this configuration only; they are cached) …")

        with compiling.watch(first):
            yield
        return
    from rich.live import Live
    from rich.spinner import Spinner

    spinner = Spinner("dots", text=Text("loading the kernels from numba's cache …"))

    def started(done: int, kernel: str) -> None:
        spinner.update(text=Text(f"compiling numba kernels, first run only (cached for later runs): {done} compiled, "
                                 f"now {_short(kernel)} …"))  # fmt: skip

    with Live(Text(""), console=console, transient=True, refresh_per_second=8) as live, compiling.watch(started):
        timer = threading.Timer(delay, lambda: live.update(spinner))
        timer.daemon = True
        timer.start()
        try:
            yield
        finally:
            timer.cancel()


def warm_up(run: Callable[[], object], quiet: bool = False) -> KernelReport:
    """Call ``run`` (a few ticks of the real run's own configuration: it compiles exactly the
    kernels the run uses, or loads them from numba's cache) behind :func:`compiling_status`,
    then say what it compiled (unless ``quiet``)."""
    before = kernel_counts()
    t0 = time.perf_counter()
    with compiling_status(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a few ticks' warnings; the run itself reports its own
        run()
    seconds = time.perf_counter() - t0
    after = kernel_counts()
    report = KernelReport(seconds, after[0] - before[0], after[1] - before[1])
    if report.compiled and not quiet:
        note(f"compiled {kernels(report.compiled)} in {report.seconds:.1f} s (first run only: numba caches "
             "them, later runs load them in well under a second)")  # fmt: skip
    return report


# --------------------------------------------------------------------------------------------
# ftik run


def check_solver(name: str) -> str:
    """``name`` if it is a ``--solver`` ftik knows (a QP backend or a controller; whether its
    package is installed is checked when it is built).

    Raises:
        SolverNotFound: unknown name (the message lists the known ones).
    """
    from ftik.controllers import CONTROLLERS
    from ftik.solvers import registered_solvers

    backends = registered_solvers()
    if name in backends or name in CONTROLLERS:
        return name
    raise SolverNotFound(f"unknown solver {name!r}; QP backends: {', '.join(backends)}; controllers: "
                         f"{', '.join(CONTROLLERS)} (see `ftik solvers`)", name)  # fmt: skip


def check_ticks(duration: float, dt: float) -> int:
    """The ticks of a run of ``duration`` [s] at ``dt`` [s], checked as :func:`ftik.simulate`
    checks them (so a bad ``--dt`` is refused before anything runs).

    Raises:
        InvalidInput: fewer than one tick, or more than :data:`ftik.simulation.MAX_TICKS`.
    """
    from ftik.exceptions import InvalidInput
    from ftik.simulation import MAX_TICKS

    ticks = int(round(duration / dt))
    if ticks < 1:
        raise InvalidInput(f"--dt {dt:g} s is longer than the scenario ({duration:g} s): not one tick")
    if ticks > MAX_TICKS:
        raise InvalidInput(f"--dt {dt:g} s gives {ticks} ticks over the scenario's {duration:g} s, "
                           f"more than {MAX_TICKS}")
    return ticks


def compact(value: float | None) -> str:
    """A figure in at most 8 characters (``-1.4e-11``): 3 significant digits from 0.01 to 1000,
    the integer to 9999, else 2 (``1.1e5``); ``-`` for none."""
    if value is None or not math.isfinite(value):
        return "-"
    if value == 0.0:
        return "0"
    if 1e3 <= abs(value) < 1e4:
        return f"{value:.0f}"
    if 1e-2 <= abs(value) < 1e3:
        return f"{value:.3g}"
    mantissa, exponent = f"{value:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _worst(values: list[float] | None) -> int | None:
    return None if values is None else max(range(len(values)), key=lambda i: values[i])


def smoothness_rows(sm: Smoothness) -> list[tuple[str, str]]:
    """Headline rows of the run table: the peak commanded acceleration over ``qdd_max`` and the
    sign flips, worst joint, feasible and unreachable ticks apart, the lock ticks and the path's
    end left out; then the path's end and the locks, each with its own peak."""
    names = sm.joint_names
    split = sm.without_onsets
    accel, flips, reversals = [], [], []
    for label, fig in (("feasible", split.feasible), ("unreachable", split.unreachable)):
        reversals.append(_most(label, fig.accel_reversals_per_s, names))
        j = _worst(fig.peak_accel_rad_s2)
        if j is None or fig.peak_accel_rad_s2 is None:
            accel.append(f"{label}: no ticks")
        else:
            over = fig.peak_accel_over_limit
            ratio = "" if over is None else f" = {times_limit(over[j])} qdd_max"
            when = "" if fig.peak_accel_time_s is None else f" at {fig.peak_accel_time_s[j]:.3f} s"
            accel.append(f"{label}: {fig.peak_accel_rad_s2[j]:.3g} rad/s²{ratio} ({names[j]}{when})")
        flips.append(_most(label, fig.accel_flips_per_s, names))
    lock = ", ".join(f"{t:g}" for t in sm.onset_times_s)
    left_out = ["the path's end"] if sm.end_tick is not None else []
    left_out += [f"lock ticks (t = {lock} s)"] if lock else []
    label = "peak accel" + (" (path's own stop excluded)" if sm.end_tick is not None else "")
    rows = [(label, "; ".join(accel) + (f"; {' and '.join(left_out)} left out" if left_out else ""))]
    j = _worst(sm.end_peak_accel_rad_s2)
    if j is not None and sm.end_peak_accel_rad_s2 is not None:
        peak = _peak(sm.end_peak_accel_rad_s2, sm.end_peak_accel_over_limit, j)
        rows.append(("  at the path's end", f"{peak} ({names[j]}; {path_end(sm)})"))
    j = _worst(sm.lock_peak_accel_rad_s2)
    if j is not None and sm.lock_peak_accel_rad_s2 is not None:
        peak = _peak(sm.lock_peak_accel_rad_s2, sm.lock_peak_accel_over_limit, j)
        rows.append(("  at the locks", f"{peak} ({names[j]}; the one velocity step: a locked joint stops at once)"))
    threshold = f"{sm.flip_threshold_rad_s2:g} rad/s²"
    rows.append(("accel sign flips", "; ".join(flips) + f" (tick to tick, |acc| > {threshold} both sides)"))
    rows.append(("accel reversals", "; ".join(reversals) + f" (sign changes of |acc| > {threshold}, the "
                                                           "samples in between skipped)"))  # fmt: skip
    return rows


def weakened_text(weakened: dict[str, dict[str, Any]]) -> str:
    """The observer's weakened joints (its report's ``weakened``), one line each: the estimate,
    its 95 % interval, when it was flagged and what the controller plans with."""
    lines = []
    for name, w in weakened.items():
        interval = w.get("interval95")
        ci = "" if not interval else f" (95 %: {interval[0]:.4f}..{interval[1]:.4f})"
        sigma = "-" if w.get("sigma") is None else f"{w['sigma']:.4f}"
        told = "" if w.get("told") is None else f"; the controller plans with {w['told']:.4f}"
        lines.append(f"{name}: sigma {sigma}{ci}, flagged at {w['flagged_s']:g} s{told}")
    return "\n".join(lines)


def _peak(peaks: list[float], ratios: list[float] | None, j: int) -> str:
    ratio = "" if ratios is None else f" = {times_limit(ratios[j])} qdd_max"
    return f"{peaks[j]:.3g} rad/s²{ratio}"


def times_limit(ratio: float) -> str:
    """A ratio to a limit: ``2.31×``, and below 0.01 ``4.2e-3×`` (not ``0.00×``)."""
    return f"{ratio:.2f}×" if ratio >= 0.01 or ratio == 0.0 else f"{ratio:.1e}×"


def path_end(sm: Smoothness) -> str:
    """How the run's path ends, in words: ``the path stops at t = 30 s from 0.0419 m/s: its
    desired velocity steps to zero in one tick``."""
    if sm.end_tick is None or sm.end_time_s is None:
        return "the run ends before the path does"
    end = sm.end_time_s if sm.path_end_s is None else sm.path_end_s
    ahead = "" if not sm.preview_s else (f"; the controller looks {sm.preview_s:g} s ahead, so its stop counts "
                                         f"from t = {sm.end_time_s:g} s")
    if sm.path_speed_m_s is not None and sm.path_speed_m_s == 0.0:
        return f"the path ends at rest at t = {end:g} s{ahead}"
    speed = "" if sm.path_speed_m_s is None else f" from {sm.path_speed_m_s:.3g} m/s"
    return f"the path stops at t = {end:g} s{speed}: its desired velocity steps to zero in one tick{ahead}"


def _most(label: str, per_s: list[float] | None, names: list[str]) -> str:
    k = _worst(per_s)
    if k is None or per_s is None:
        return f"{label}: no ticks"
    if per_s[k] == 0.0:
        return f"{label}: none"
    return f"{label}: max {per_s[k]:.3g} /s ({names[k]})"


def smoothness_table(sm: Smoothness) -> Table:
    """Per joint (columns): the peak commanded acceleration, its ratio to ``qdd_max``, the peak
    jerk and the acceleration sign flips per second, feasible and unreachable ticks apart, the
    lock ticks and the path's end left out; and the peak acceleration of the path's end and of the
    lock ticks themselves."""
    from rich import box

    split = sm.without_onsets
    fe, un = split.feasible, split.unreachable
    lock = ", ".join(f"{t:g}" for t in sm.onset_times_s)
    caption = ("acc = (qd_cmd[k+1] - qd_cmd[k]) / dt, jerk = its difference / dt, flips = sign changes of acc from "
               f"one tick to the next with |acc| > {sm.flip_threshold_rad_s2:g} rad/s² on both sides, reversals = "
               "sign changes between the samples above that (the ones in between skipped), per second of those "
               "ticks; feasible and unreachable (fallback) ticks apart"
               + (f"; the path's end left out ({path_end(sm)}), its own peak in 'path's end'"
                  if sm.end_tick is not None else "")
               + (f"; lock ticks (t = {lock} s) left out, their own peak in 'locks'" if lock else ""))  # fmt: skip
    table = Table(title="peak commanded motion per joint", caption=caption, caption_justify="left",
                  box=box.SIMPLE_HEAD, show_edge=False, padding=(0, 0, 0, 1))  # fmt: skip
    table.add_column("", no_wrap=True)
    for name in sm.joint_names:
        table.add_column(name, justify="right", no_wrap=True)

    def row(label: str, values: list[float] | None) -> None:
        table.add_row(label, *(compact(None if values is None else values[j]) for j in range(len(sm.joint_names))))

    row("qdd_max [rad/s²]", sm.qdd_max_rad_s2)
    groups = (("|acc| [rad/s²]", "peak_accel_rad_s2"), ("|acc| / qdd_max", "peak_accel_over_limit"),
              ("|jerk| [rad/s³]", "peak_jerk_rad_s3"), ("acc flips [1/s]", "accel_flips_per_s"),
              ("acc reversals [1/s]", "accel_reversals_per_s"))
    apart = {"peak_accel_rad_s2": (sm.end_peak_accel_rad_s2, sm.lock_peak_accel_rad_s2),
             "peak_accel_over_limit": (sm.end_peak_accel_over_limit, sm.lock_peak_accel_over_limit)}
    for title, key in groups:
        table.add_row(title, end_section=False)
        row("  feasible", getattr(fe, key))
        row("  unreachable", getattr(un, key))
        end, locks = apart.get(key, (None, None))
        if end is not None:
            row("  path's end", end)
        if locks is not None:
            row("  locks", locks)
    return table


def cmd_run(args: argparse.Namespace) -> int:
    from ftik.scenarios import get_scenario, run_scenario
    from ftik.tools import plots

    # every name and option first: nothing runs, is created or drawn before they are all valid
    sc = get_scenario(args.scenario)
    solver = check_solver(args.solver)
    if args.dt is not None:
        positive(args.dt, "--dt")
    plant = make_plant(args)
    options = controller_options(args, plant, args.dt if args.dt is not None else sc.dt)
    choice = robot_from_args(args, sc.robot)
    robot = choice.robot
    sc.chain_faults(robot)  # a scenario whose faults the arm's chain cannot take is refused now
    q0, q0_source, suggestion = start_suggestion(sc, choice)
    bind = getattr(plant, "bind", None)
    if callable(bind):  # the MuJoCo plant builds its model now: a robot it cannot model is refused here
        bind(robot)
    dt = sc.dt if args.dt is None else args.dt
    ticks = check_ticks(sc.duration, dt)
    create_out = output_dir(args.out, f"ftik-out/{sc.name}", args.force, "run")
    aware = False if args.unaware else None

    def run(duration: float | None, run_plant: Plant | None, progress: Callable[[int, int], None] | None = None
            ) -> Any:  # fmt: skip
        return run_scenario(sc.name, solver, dt=args.dt, robot=robot, duration=duration, progress=progress,
                            aware=aware, probe=args.probe, plant=run_plant, q0=q0, path_size=choice.path_size,
                            **options)  # fmt: skip

    # a few ticks of the same run (its own controller, plant and observer): compiles what it uses,
    # and refuses what only building the controller can tell (a missing package, a pose scenario
    # with a position-only controller) before the progress bar
    if suggestion is not None:
        note(suggestion)
    warm_up(lambda: run(min(WARMUP_TICKS, ticks) * dt, make_plant(args)))
    out = create_out()
    with progress_bar() as bar:
        task = bar.add_task(f"{sc.name} on {robot.name} [{solver}]", total=1)

        def report(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        with warnings.catch_warnings():  # the result table below reports infeasible ticks itself
            warnings.simplefilter("ignore", InfeasibleTicksWarning)
            traj = run(None, plant, report)
    rs = traj.run_summary(robot.qdd_max)
    traj.to_csv(out / "trajectory.csv")
    traj.write_summary(out / "summary.json", robot.qdd_max)
    extra = {k: traj.meta[k] for k in ("plant", "kp", "lead_s", "lag_s", "effectiveness") if k in traj.meta}
    extra.update(ee_frame=robot.ee_frame, joints=robot.joint_names, q0_rad=[float(v) for v in q0],
                 q0_source=q0_source, path_size_m=traj.meta.get("path_size_m"))  # fmt: skip
    if extra:  # the arm and its start, the plant and feedback of a non-default run, the observer's estimates
        import json

        summary_path = out / "summary.json"
        summary_path.write_text(json.dumps({**json.loads(summary_path.read_text()), **extra}, indent=2) + "\n")
    files = [
        out / "trajectory.csv",
        out / "summary.json",
        plots.plot_joints(traj, out / "joints.png", qdd_max=robot.qdd_max),
        plots.plot_path(traj, robot, out / "path.png"),
    ]
    obs = plots.plot_observer(traj, out / "observer.png")
    if obs is not None:
        files.append(obs)
    s = rs.to_dict()
    table = Table(title=f"ftik run {sc.name} on {robot.name}", show_header=False)
    table.add_row("scenario", sc.description)
    table.add_row("robot", describe(robot))
    size = sc.path_size if choice.path_size is None else choice.path_size
    table.add_row("start", f"q0 = [{', '.join(f'{v:.4g}' for v in q0)}] rad ({q0_source}); "
                  f"path size {size:g} m")  # fmt: skip
    knows = "knows" if s["controller_knows_faults"] else "does not know"
    degraded = f", degraded mode {traj.meta['degraded']}" if "degraded" in traj.meta else ""
    table.add_row("solver / dt", f"{s['solver']} / {s['dt']} s, controller {knows} the faults{degraded}")
    table.add_row("faults", ", ".join(f"{f['joint']} {f['kind']}" + (f" to {f['factor']:g}" if "factor" in f else "")
                                      + f" @ {f['time_s']:g} s" for f in s["faults"]))
    table.add_row("max EE error", f"{s['max_position_error_m']:.3e} m   (paper: {sc.paper_result})")
    table.add_row("rms EE error", f"{s['rms_position_error_m']:.3e} m")
    unreachable = "unreachable: the degraded mode" if "degraded" in traj.meta else "unreachable"
    blocked = f"; {s['blocked_ticks']} of them blocked by the rows" if s["blocked_ticks"] else ""
    table.add_row("infeasible ticks", f"{s['fallback_ticks']} of {s['ticks']} ({unreachable}{blocked})")
    if "min_clearance_m" in s:
        watched = ", ".join(s.get("obstacles") or []) + (" + self-collision" if s.get("self_collision") else "")
        safety = (traj.meta.get("collision") or {}).get("safety_distance_m")
        table.add_row("clearance", f"min {1e3 * s['min_clearance_m']:.2f} mm ({s['closest_pair']} at "
                      f"{s['min_clearance_at_s']:.2f} s; watched: {watched.lstrip(' +')}"
                      + ("" if safety is None else f"; safety distance {1e3 * safety:g} mm") + ")")  # fmt: skip
    if rs.smoothness is not None:
        for label, text in smoothness_rows(rs.smoothness):
            table.add_row(label, text)
    table.add_row("solve time", f"median {s['median_solve_us']:.1f} µs, p99 {s['p99_solve_us']:.1f} µs")
    table.add_row("wall time", f"{s['wall_time_s']:.2f} s")
    if traj.meta.get("kp") is not None:
        table.add_row("feedback", f"kp {traj.meta['kp']:g} /s, feed-forward lead {traj.meta.get('lead_s', 0.0):g} s, "
                      f"lag inverted {traj.meta.get('lag_s', 0.0):g} s")
    if "plant" in traj.meta:
        table.add_row("plant", ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}"
                                         for k, v in traj.meta["plant"].items()))  # fmt: skip
    if "joint_status" in s:
        table.add_row("joint status", ", ".join(f"{k}: {v}" for k, v in s["joint_status"].items()))
    if s.get("weakened"):
        table.add_row("weakened", weakened_text(s["weakened"]))
    table.add_row("files", "\n".join(str(f) for f in files))
    console.print(table)
    if rs.smoothness is not None:
        console.print(smoothness_table(rs.smoothness))
    if s["fallback_ticks"]:
        mode = traj.meta.get("degraded")
        how = {"smooth": "a smooth degraded motion (damped least squares inside the acceleration and jerk limits)",
               "least-squares": "the least-squares-feasible motion"}.get(str(mode), "the controller's best effort")
        smaller = "" if robot.name == "iiwa7" else " On another arm than the iiwa the path may leave its workspace: " \
            "try a smaller --path-size or another --q0."
        note(f"{s['fallback_ticks']} ticks could not meet the path (task infeasible with these faults); "
             f"{how} was used there.{smaller}", label="warning", style="yellow")  # fmt: skip
    return 0


#: ``--plant`` choices: the ideal plant (the paper's), :meth:`ftik.Plant.realistic` and the
#: MuJoCo arm (:class:`ftik.physics.MujocoPlant`).
PLANTS = ("ideal", "realistic", "mujoco")


def make_plant(args: argparse.Namespace) -> Plant | None:
    """The plant of ``ftik run``: ``None`` (the scenario's own; ideal for the paper's scenarios)
    unless ``--plant`` or a plant option is given; options override the chosen base plant."""
    angle_noise = getattr(args, "angle_noise", None)
    if args.plant == "mujoco":
        return _mujoco_plant(args)
    if angle_noise is not None:
        raise FtikError("--angle-noise is the MuJoCo plant's encoder noise: use it with --plant mujoco "
                        "(--noise is the kinematic plants' velocity noise)")  # fmt: skip
    over = {k: v for k, v in (("delay_ticks", args.delay_ticks), ("lag_s", args.lag),
                              ("encoder_resolution", args.encoder_resolution),
                              ("measurement_noise", args.noise)) if v is not None}
    if args.plant is None and not over:
        return None
    base = Plant.realistic(seed=args.seed) if args.plant == "realistic" else Plant(seed=args.seed)
    fields = {"measurement_noise": base.measurement_noise, "delay_ticks": base.delay_ticks, "lag_s": base.lag_s,
              "encoder_resolution": base.encoder_resolution, **over}
    return Plant(seed=args.seed, **fields)


def _mujoco_plant(args: argparse.Namespace) -> Plant:
    """``--plant mujoco``: :class:`ftik.physics.MujocoPlant` with the plant options given."""
    from ftik.physics import MujocoPlant, ServoConfig, require_mujoco

    require_mujoco()
    if args.noise is not None:
        raise FtikError("the MuJoCo plant's noise is on the encoder angles: use --angle-noise RAD "
                        "(7.07e-7 rad gives 1e-3 rad/s of velocity noise at 1 kHz), not --noise")  # fmt: skip
    kw: dict[str, Any] = {"seed": args.seed}
    if args.delay_ticks is not None:
        kw["delay_ticks"] = args.delay_ticks
    if args.encoder_resolution is not None:
        kw["encoder_resolution"] = args.encoder_resolution
    if getattr(args, "angle_noise", None) is not None:
        kw["angle_noise"] = args.angle_noise
    if args.lag is not None:
        kw["servo"] = ServoConfig(lag_s=args.lag)
    return MujocoPlant(**kw)


#: ``--solver`` names that are not a :class:`ftik.QPController` (the QP options do not apply).
NOT_QP = ("pdnn-ode", "pink", "mink")


def controller_options(args: argparse.Namespace, plant: Plant | None, dt: float) -> dict[str, Any]:
    """QPController options from ``--kp``, ``--lag-aware`` (which aims the feed-forward past the
    plant's delay and inverts its lag, ftik.controllers.qp; default kp min(50, 0.5/dt) there) and
    ``--degraded``.

    Raises:
        FtikError: one of them with a controller that is not a QP controller, or a bad value.
    """
    given = [flag for flag, value in (("--kp", args.kp), ("--lag-aware", args.lag_aware or None),
                                      ("--degraded", getattr(args, "degraded", None))) if value is not None]
    solver = getattr(args, "solver", None)
    if given and solver in NOT_QP:
        raise FtikError(f"{', '.join(given)} set(s) the QP controller's options; {solver!r} is not a QP controller "
                        "(use a QP backend such as pdnn or exact, or pdnn-euler, pdnn-rest, pdnn-accel, pinv, "
                        "unaware-qp)")  # fmt: skip
    out: dict[str, Any] = {}
    if getattr(args, "degraded", None) is not None:
        out["degraded"] = args.degraded
    if args.kp is not None:
        out["kp"] = positive(args.kp, "--kp")
    if args.lag_aware:
        if plant is None:
            raise FtikError("--lag-aware needs a plant with a delay or lag (--plant realistic, --delay-ticks, --lag)")
        out.setdefault("kp", min(50.0, 0.5 / dt))  # kp dt <= 0.5: well damped at coarse periods
        out["lead_s"] = float(plant.delay_ticks) * dt
        out["lag_s"] = float(plant.lag_s)
    return out


def cmd_bench(args: argparse.Namespace) -> int:
    from ftik.tools.bench import run_bench_cli

    return run_bench_cli(args, console, progress_bar,
                         lambda given, default, force: output_dir(given, default, force, "bench"))


def cmd_campaign(args: argparse.Namespace) -> int:
    """``ftik campaign``: every lock set on the paper's paths on Dask (see :mod:`ftik.tools.campaign`)."""
    from ftik.exceptions import InvalidInput
    from ftik.tools import campaign

    campaign.require_campaign()  # the extra first: nothing runs without Dask and pyarrow
    try:
        times = [float(t) for t in args.lock_times.split(",") if t.strip()]
    except ValueError as exc:
        raise InvalidInput(f"--lock-times must be comma-separated seconds, got {args.lock_times!r}") from exc
    paths = [p.strip() for p in args.paths.split(",") if p.strip()]
    factor = 0.0 if args.loss is None else args.loss
    campaign.build_grid(paths, args.max_locked, times, args.lock_mode, args.dt, args.duration, args.observer,
                        probe=args.probe, factor=factor)
    if args.workers < 1:
        raise InvalidInput(f"--workers must be >= 1, got {args.workers}")
    create_out = output_dir(args.out, "ftik-out/campaign", args.force, "campaign")
    out = create_out()
    with progress_bar() as bar:
        task = bar.add_task("campaign", total=1)
        res = campaign.run_campaign(
            paths,
            args.max_locked,
            times,
            args.lock_mode,
            args.dt,
            args.duration,
            args.observer,
            probe=args.probe,
            factor=factor,
            scheduler=args.scheduler,
            n_workers=args.workers,
            progress=lambda done, total, _row: bar.update(task, completed=done, total=total),
        )
    files = res.write(out)
    s = res.summary()
    table = Table(title=f"ftik campaign: {s['runs']} runs on {s['scheduler']}", show_header=False)
    for path, f in s["feasibility"].items():
        table.add_row(f"{path}: tolerated", f"{f['n_tolerated']} sets: " + " ".join(f["tolerated"]))
        table.add_row(f"{path}: infeasible", f"{f['n_infeasible']} sets, minimal: " + " ".join(f["minimal_infeasible"]))
    kind = "locks" if factor == 0.0 else f"losses to {factor:g}"
    for path, o in s["observer"].items():
        weak = f" ({o['detected_weakened']} judged weakened)" if factor else ""
        table.add_row(
            f"{path}: observer",
            f"{o['detected']} of {o['locked_joints']} {kind} detected{weak}, "
            f"{o['unexcited_locked']} unexcited, {o['false_alarms']} false alarms, "
            f"{o['false_weakened']} healthy joints judged weakened",
        )
    for key, m in s["smoothness"].items():
        table.add_row(f"{key.replace(':off', ': aware').replace(':on', ': observer')}: peak accel",
                      campaign_accel_text(m))
    table.add_row("observer arm", s["observer_arm"])
    table.add_row("wall time", f"{s['wall_time_s']:.1f} s (sum of runs {s['run_time_sum_s']:.1f} s)")
    table.add_row("files", "\n".join(str(f) for f in files))
    console.print(table)
    if s["errors"]:
        note(f"{len(s['errors'])} runs failed; see summary.json", label="warning", style="yellow")
    return 1 if s["errors"] else 0


def campaign_accel_text(m: dict[str, Any]) -> str:
    """One arm's commanded acceleration in the campaign table (its summary's ``smoothness``
    entry): the worst run with the path's own stop and the lock ticks excluded, then those."""
    if m["max_peak_accel_over_limit"] is None:
        return "no runs"
    end = m["max_end_accel_over_limit"]
    locks = m["max_lock_accel_over_limit"]
    excluded = "path's own stop" + ("" if locks is None else " and lock ticks")
    return (f"max {m['max_peak_accel_over_limit']:.2f}× qdd_max, {excluded} excluded "
            f"({m['worst_run']}; median {m['median_peak_accel_over_limit']:.2f}×, {m['runs_above_limit']} of "
            f"{m['runs']} runs above 1×)"
            + ("" if end is None else f"; at the path's end (t = 30 s, it stops from full speed) up to {end:.2f}×")
            + ("" if locks is None else f"; at the locks up to {locks:.2f}×"))


def warmup_configurations(args: argparse.Namespace) -> list[tuple[str, str, str | None]]:
    """``(scenario, solver, degraded mode)`` of every run ``ftik warmup`` prepares, every name
    checked first (a controller that is not a QP controller has no degraded mode).

    Raises:
        FtikError: an unknown scenario, solver or mode.
    """
    from ftik.scenarios import get_scenario
    from ftik.solvers import available_solvers

    scenarios = args.scenarios or ["paper-circle"]
    for name in scenarios:
        get_scenario(name)
    given = [s.strip() for s in args.solvers.split(",") if s.strip()]
    solvers = available_solvers() if args.all else [check_solver(s) for s in given]
    modes = [m.strip() for m in args.degraded.split(",") if m.strip()]
    for mode in modes:
        if mode not in DEGRADED_MODES:
            raise FtikError(f"unknown degraded mode {mode!r}; modes: {', '.join(DEGRADED_MODES)}")
    out: list[tuple[str, str, str | None]] = []
    for scenario in scenarios:
        for solver in solvers:
            for mode in ([None] if solver in NOT_QP else modes):
                if (scenario, solver, mode) not in out:
                    out.append((scenario, solver, mode))
    return out


#: ``--degraded`` choices of a QP controller.
DEGRADED_MODES = ("smooth", "least-squares")


def cmd_warmup(args: argparse.Namespace) -> int:
    """``ftik warmup``: compile (or load) the kernels of the given runs now, so that the runs
    themselves start at once (a few ticks of each run's own configuration, as ``ftik run``'s
    warm-up before its progress bar)."""
    from ftik.robot import load_robot
    from ftik.scenarios import get_scenario, run_scenario

    configurations = warmup_configurations(args)
    robots = {"iiwa7": load_robot("iiwa7")}
    total = KernelReport(0.0, 0, 0)
    for k, (scenario, solver, mode) in enumerate(configurations, 1):
        options: dict[str, Any] = {} if mode is None else {"degraded": mode}
        sc = get_scenario(scenario)
        duration = WARMUP_TICKS * sc.dt
        try:
            robot = robots[sc.robot] if sc.robot in robots else robots.setdefault(sc.robot, load_robot(sc.robot))
            report = warm_up(partial(run_scenario, scenario, solver, robot=robot, duration=duration, **options),
                             quiet=True)  # fmt: skip
        except FtikError as exc:  # a configuration this scenario refuses (a pose task for a position-only peer)
            note(f"[{k}/{len(configurations)}] {scenario} [{solver}]: skipped ({exc})")
            continue
        total = KernelReport(total.seconds + report.seconds, total.compiled + report.compiled,
                             total.loaded + report.loaded)  # fmt: skip
        what = f"{scenario} [{solver}{'' if mode is None else ', ' + mode}]"
        done = f"compiled {kernels(report.compiled)}" if report.compiled else "nothing to compile"
        console.print(f"[{k}/{len(configurations)}] {what}: {done} ({report.seconds:.1f} s)")
    console.print(f"ready: {kernels(total.compiled)} compiled, {total.loaded} loaded from the cache, "
                  f"{total.seconds:.1f} s")
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    from ftik.scenarios import SCENARIOS

    table = Table("scenario", "dt [s]", "description", "paper")
    for s in SCENARIOS.values():
        table.add_row(s.name, f"{s.dt:g}", s.description, s.paper_result)
    console.print(table)
    return 0


#: What each controller name of :data:`ftik.controllers.CONTROLLERS` runs (``ftik solvers``).
CONTROLLER_DESCRIPTIONS = {
    "pdnn-ode": "the paper's closed-loop network (10) integrated as a stiff ODE (ClosedLoopPDNN)",
    "pink": "pink's solve_ik on the same task (soft FrameTask, ftik's box as a pink limit)",
    "mink": "mink's solve_ik on the same task, on the robot's MuJoCo model",
    "pinv": "baseline: column-removed pseudoinverse J_F^+ v (locked joints at 0, no velocity or position bounds)",
    "unaware-qp": "baseline: the fault-unaware QP (plans with every joint free, the plant locks them)",
    "pdnn-euler": "the paper's plain network (7), forward Euler (QPController pdnn, method='euler')",
    "pdnn-rest": "pdnn with the repetitive-motion objective (rest_gain 0.5 /s)",
    "pdnn-accel": "pdnn with acceleration limits on every tick (accel_limit 10 rad/s²)",
}


def _option(key: str, value: Any) -> str:
    if isinstance(value, float) and value.is_integer() and "iter" in key:
        return f"{key}={int(value)}"  # an iteration cap is a count
    if isinstance(value, float):
        return f"{key}={value:g}"
    return f"{key}={value}"


def controller_tolerances(name: str) -> dict[str, Any] | None:
    """The tolerances a controller of :data:`ftik.controllers.CONTROLLERS` runs with by default,
    read from its parts' defaults without building it (building pink or mink sets up their
    libraries and models; a baseline's or library backend's :class:`ftik.Solver` compiles the
    settle stage on a cold cache); ``None`` for a name this table does not know.
    ``tests/test_cli.py`` checks them against the built controllers."""
    from ftik.solvers import backend_spec

    if name in ("pdnn-euler", "pdnn-rest", "pdnn-accel"):  # QPController(robot, "pdnn", ...)
        return dict(backend_spec("pdnn").factory(**({"method": "euler"} if name == "pdnn-euler" else {})).tolerances)
    if name == "pinv":
        from ftik.controllers.baselines import PinvBackend

        return dict(PinvBackend().tolerances)
    if name == "unaware-qp":
        from ftik.controllers.baselines import FaultUnawareBackend

        return dict(FaultUnawareBackend(np.zeros(0)).tolerances)
    if name == "pdnn-ode":
        import inspect

        from ftik.controllers import PDNN_ODE_GAIN, ClosedLoopPDNN

        defaults = inspect.signature(ClosedLoopPDNN).parameters
        eps = float(defaults["eps"].default)
        return {"eps": eps, "k": float(defaults["k"].default), "gain": PDNN_ODE_GAIN / eps}  # make_controller's
    if name == "pink":
        from ftik.controllers.pink import PINK_DAMPING, PINK_QP_SOLVER

        return {"qp_solver": PINK_QP_SOLVER, "damping": PINK_DAMPING}
    if name == "mink":
        from ftik.controllers.mink import MINK_DAMPING, MINK_QP_SOLVER, MINK_SOLVER_OPTIONS

        return {"qp_solver": MINK_QP_SOLVER, "damping": MINK_DAMPING, **MINK_SOLVER_OPTIONS}
    return None


#: The packages a controller needs beyond ftik's own dependencies, and how to install them.
CONTROLLER_PACKAGES = {"pink": (("pink",), "pip install pin-pink"),
                       "mink": (("mink", "mujoco"), 'pip install "ftik[physics]"')}  # fmt: skip


def solver_rows() -> list[tuple[str, str, str, str, str]]:
    """``(name, kind, installed, tolerances, description)`` of every ``--solver`` name: the
    registered QP backends, then the controllers; the default marked ``(default)``. Nothing is
    built or compiled: backends are made without a :class:`ftik.Solver`, controllers are read
    from :func:`controller_tolerances` (a controller it does not know is built)."""
    import importlib.util

    from ftik.controllers import CONTROLLERS
    from ftik.solvers import available_solvers, backend_spec, registered_solvers
    from ftik.solvers.registry import _REGISTRY

    def tolerances(values: dict[str, Any]) -> str:
        return ", ".join(_option(k, v) for k, v in values.items()) or "-"

    def label(name: str) -> str:
        return name + (" (default)" if name == DEFAULT_SOLVER else "")

    rows = []
    avail = set(available_solvers())
    for name in registered_solvers():
        if name in avail:
            spec = backend_spec(name)
            rows.append((label(name), "QP backend", "yes", tolerances(spec.factory().tolerances), spec.description))
        else:
            rows.append((label(name), "QP backend", "no", f"pip install {_REGISTRY[name].package}", ""))
    for name in CONTROLLERS:
        description = CONTROLLER_DESCRIPTIONS.get(name, "")
        modules, install = CONTROLLER_PACKAGES.get(name, ((), ""))
        if any(importlib.util.find_spec(m) is None for m in modules):
            rows.append((label(name), "controller", "no", install, description))
            continue
        values = controller_tolerances(name)
        if values is None:
            values, error = built_tolerances(name)
            if error is not None:  # its package is missing: the message names it
                rows.append((label(name), "controller", "no", error, description))
                continue
        rows.append((label(name), "controller", "yes", tolerances(values), description))
    return rows


def built_tolerances(name: str) -> tuple[dict[str, Any], str | None]:
    """The tolerances of the controller ``name`` built on the iiwa7, or the message of the
    :class:`ftik.FtikError` building it raised."""
    from ftik.controllers import make_controller
    from ftik.robot import load_robot

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ctrl = make_controller(name, load_robot("iiwa7"))
    except FtikError as exc:
        return {}, str(exc)
    return dict(getattr(ctrl, "tolerances", {}) or {}), None


def cmd_solvers(args: argparse.Namespace) -> int:
    """``ftik solvers``: every ``--solver`` name, whether it is installed, what it runs with."""
    table = Table("solver", "kind", "installed", "tolerances", "description",
                  title=f"--solver names (ftik run's default: {DEFAULT_SOLVER})")
    for row in solver_rows():
        table.add_row(*row)
    console.print(table)
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """``ftik view DIR``: replay a run in a browser 3-D view until Ctrl-C (see :mod:`ftik.tools.viewer`)."""
    import webbrowser

    from ftik.tools.viewer import replay

    handle = replay(args.dir, port=args.port, speed=args.speed)
    console.print(f"replaying {args.dir} at {handle.url}  (Ctrl-C to stop)")
    if not args.no_browser:
        webbrowser.open(handle.url)
    try:
        handle.serve_forever()
    except KeyboardInterrupt:
        console.print("viewer stopped")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``ftik`` argument parser with its subcommands (the docs' CLI page is generated from it)."""
    p = argparse.ArgumentParser(prog="ftik", description="Fault-tolerant inverse kinematics of redundant arms")
    p.add_argument("--version", action="version", version=f"ftik {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario, print its result, write CSV/JSON/PNG",
                       description="Run a scenario in closed loop, print its result table (tracking error, "
                       "infeasible ticks, smoothness of the commanded motion) and write trajectory.csv, "
                       "summary.json, joints.png and path.png into --out.")  # fmt: skip
    r.add_argument("scenario", help="scenario name (see `ftik scenarios`)")
    r.add_argument("--solver", default=DEFAULT_SOLVER,
                   help="QP backend or controller (see `ftik solvers`; default: %(default)s, the paper's "
                   "primal-dual neural network)")  # fmt: skip
    r.add_argument("--degraded", choices=DEGRADED_MODES, default=None,
                   help="QP controller: what an unreachable tick commands: a smooth motion inside the "
                   "robot's acceleration and jerk limits (the default) or the paper's least-squares fallback")
    r.add_argument("--dt", type=float, default=None, help="control period [s] (default: the scenario's)")
    r.add_argument("--out", default=None,
                   help="output directory (default ./ftik-out/SCENARIO, where a re-run replaces ftik's earlier "
                   "results; a directory given here that holds results or other files is refused without --force)")
    r.add_argument("--force", action="store_true",
                   help="write into an output directory that holds results (replaced) or other files (left alone)")
    r.add_argument("--unaware", action="store_true", help="hide the faults from the controller (baseline)")
    add_robot_arguments(r)
    r.add_argument(
        "--probe", action="store_true", help="run the fault observer and probe unexcited joints with null-space motion"
    )
    r.add_argument("--plant", choices=PLANTS, default=None,
                   help="simulated arm: ideal (the paper's: command applied at once, exact sensors), realistic "
                   "(1-tick delay, 5 ms velocity loop, 6e-8 rad encoder, 1e-3 rad/s velocity noise) or mujoco "
                   "(physics: published iiwa7 masses, servo drives with a 2 ms command filter, 1-tick delay, "
                   "brakes, encoder noise; the QP controller then runs lag-aware, kp min(50, 0.5/dt); "
                   "pip install \"ftik[physics]\"); default the scenario's (ideal except realistic-detection "
                   "and physics-detection)")
    r.add_argument("--delay-ticks", type=int, default=None, help="plant: actuation delay [ticks] (overrides --plant)")
    r.add_argument("--lag", type=float, default=None,
                   help="plant: joint velocity-loop time constant [s] (mujoco: the drives' command filter)")
    r.add_argument("--encoder-resolution", type=float, default=None, help="plant: angle quantisation [rad]")
    r.add_argument("--noise", type=float, default=None, help="plant: velocity measurement noise [rad/s]")
    r.add_argument("--angle-noise", type=float, default=None,
                   help="mujoco plant: white noise on each encoder reading [rad] (default 7.07e-7)")
    r.add_argument("--seed", type=int, default=0, help="plant: noise seed (default 0)")
    r.add_argument("--kp", type=float, default=None,
                   help="QP controller feedback gain [1/s] (default: aim at the next target, 1/dt)")
    r.add_argument("--lag-aware", action="store_true",
                   help="QP controller: feed-forward aimed past the plant's delay, lag inverted "
                   "(kp min(50, 0.5/dt) unless --kp)")
    r.set_defaults(func=cmd_run)
    b = sub.add_parser("bench", help="PDNN against the QP solvers: accuracy and timing on identical problems")
    from ftik.tools.bench import add_arguments as bench_arguments

    bench_arguments(b)
    b.set_defaults(func=cmd_bench)
    c = sub.add_parser("campaign", help="every set of locked joints on the paper's paths, on Dask")
    c.add_argument("--paths", default="circle,square", help="comma-separated: circle, square")
    c.add_argument("--max-locked", type=int, default=3, help="largest number of locked joints per run")
    c.add_argument("--lock-times", default="0,10,20", help="comma-separated lock times [s]")
    c.add_argument(
        "--lock-mode",
        choices=["simultaneous", "staggered"],
        default="simultaneous",
        help="simultaneous: a set's joints all lock at each lock time in turn; "
        "staggered: they lock one after another at the lock times",
    )
    c.add_argument("--dt", type=float, default=1e-2, help="control period [s] (default 0.01)")
    c.add_argument("--duration", type=float, default=30.0, help="simulated time per run [s]")
    c.add_argument(
        "--observer",
        choices=["both", "on", "off"],
        default="both",
        help="arms: aware controller (off), unaware + fault observer (on), or both",
    )
    c.add_argument("--probe", action="store_true",
                   help="observer arm: probe joints that go unexcited (null-space motion), so quiet locks are found")
    c.add_argument("--loss", type=float, default=None, metavar="FACTOR",
                   help="instead of locking, the sets' joints keep FACTOR of their effectiveness from the lock times "
                        "on (e.g. 0.9: the observer should judge them weakened)")
    c.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a local cluster)")
    c.add_argument("--workers", type=int, default=2, help="workers of the local cluster")
    c.add_argument("--out", default=None, help="output directory (default ./ftik-out/campaign)")
    c.add_argument("--force", action="store_true",
                   help="write into an output directory that holds results (replaced) or other files (left alone)")
    c.set_defaults(func=cmd_campaign)
    w = sub.add_parser("warmup", help="compile the kernels of the given runs now (first use only; they are cached)",
                       description="Compile, or load from numba's cache, every kernel the given runs need, so that "
                       "they start at once: every SCENARIO (default paper-circle) with every --solvers name (or "
                       "every installed QP backend with --all) and --degraded mode, a few ticks each.")  # fmt: skip
    w.add_argument("scenarios", nargs="*", help="scenario names (see `ftik scenarios`; default paper-circle)")
    w.add_argument("--solvers", default=DEFAULT_SOLVER,
                   help="comma-separated --solver names (default: %(default)s)")  # fmt: skip
    w.add_argument("--degraded", default="smooth",
                   help="comma-separated degraded modes of the QP controllers: smooth, least-squares "
                   "(default: %(default)s)")  # fmt: skip
    w.add_argument("--all", action="store_true", help="every installed QP backend (instead of --solvers)")
    w.set_defaults(func=cmd_warmup)
    sub.add_parser("scenarios", help="list scenarios").set_defaults(func=cmd_scenarios)
    sub.add_parser("solvers", help="list every --solver name: QP backends and controllers, installed or not, "
                   "with their tolerances").set_defaults(func=cmd_solvers)
    v = sub.add_parser("view", help="replay a run (trajectory.csv + summary.json) in a browser 3-D view")
    v.add_argument("dir", help="run folder, e.g. ftik-out/paper-circle")
    v.add_argument("--port", type=int, default=8080, help="port on 127.0.0.1 (next free one if taken)")
    v.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time")
    v.add_argument("--no-browser", action="store_true", help="print the address only, do not open a browser")
    v.set_defaults(func=cmd_view)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftik`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except FtikError as exc:
        error(str(exc))
        return 2
    except KeyboardInterrupt:
        console.print("interrupted", style="red")
        return 130


if __name__ == "__main__":
    sys.exit(main())
