"""The ``ftik`` command line: ``ftik run``, ``ftik bench``, ``ftik campaign``, ``ftik view``,
``ftik scenarios``, ``ftik solvers``."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from ftik._validate import positive
from ftik.exceptions import FtikError, InfeasibleTicksWarning
from ftik.plant import Plant

console = Console()


def prepare_out_dir(out: Path, force: bool) -> Path:
    """Create ``out``; refuse to overwrite earlier results unless ``force``.

    Raises:
        FtikError: ``out`` holds results and ``force`` is off, or cannot be created/written.
    """
    if out.exists() and not out.is_dir():
        raise FtikError(f"output path {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise FtikError(f"output directory {out} already holds results; pass --force to overwrite, or --out elsewhere")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".ftik-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise FtikError(f"cannot write to output directory {out}: {exc.strerror or exc}") from exc
    return out


def progress_bar() -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f}%"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


def cmd_run(args: argparse.Namespace) -> int:
    from ftik.robot import load_robot
    from ftik.scenarios import get_scenario, run_scenario
    from ftik.tools import plots

    sc = get_scenario(args.scenario)
    if args.dt is not None:
        positive(args.dt, "--dt")  # refuse before creating the output directory
    plant = make_plant(args)  # refuse bad plant options before creating the output directory
    options = controller_options(args, plant, args.dt if args.dt is not None else sc.dt)
    robot = load_robot(args.robot, ee_frame=args.ee_frame)
    bind = getattr(plant, "bind", None)
    if callable(bind):  # the MuJoCo plant builds its model now: a robot it cannot model is refused here
        bind(robot)
    out = prepare_out_dir(Path(args.out or f"ftik-out/{sc.name}"), args.force)
    with progress_bar() as bar:
        task = bar.add_task(f"{sc.name} [{args.solver}]", total=1)

        def report(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        with warnings.catch_warnings():  # the result table below reports infeasible ticks itself
            warnings.simplefilter("ignore", InfeasibleTicksWarning)
            traj = run_scenario(
                sc.name,
                args.solver,
                dt=args.dt,
                robot=robot,
                progress=report,
                aware=False if args.unaware else None,
                probe=args.probe,
                plant=plant,
                **options,
            )
    traj.to_csv(out / "trajectory.csv")
    traj.write_summary(out / "summary.json")
    extra = {k: traj.meta[k] for k in ("plant", "kp", "lead_s", "lag_s", "effectiveness") if k in traj.meta}
    if extra:  # the plant and feedback of a non-default run, and the observer's effectiveness estimates
        import json

        summary_path = out / "summary.json"
        summary_path.write_text(json.dumps({**json.loads(summary_path.read_text()), **extra}, indent=2) + "\n")
    files = [
        out / "trajectory.csv",
        out / "summary.json",
        plots.plot_joints(traj, out / "joints.png"),
        plots.plot_path(traj, robot, out / "path.png"),
    ]
    obs = plots.plot_observer(traj, out / "observer.png")
    if obs is not None:
        files.append(obs)
    s = traj.summary()
    table = Table(title=f"ftik run {sc.name}", show_header=False)
    table.add_row("scenario", sc.description)
    knows = "knows" if s["controller_knows_faults"] else "does not know"
    table.add_row("solver / dt", f"{s['solver']} / {s['dt']} s, controller {knows} the faults")
    table.add_row("faults", ", ".join(f"{f['joint']} {f['kind']} @ {f['time_s']:g} s" for f in s["faults"]))
    table.add_row("max EE error", f"{s['max_position_error_m']:.3e} m   (paper: {sc.paper_result})")
    table.add_row("rms EE error", f"{s['rms_position_error_m']:.3e} m")
    table.add_row("infeasible ticks", f"{s['fallback_ticks']} of {s['ticks']} (least-squares fallback)")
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
    table.add_row("files", "\n".join(str(f) for f in files))
    console.print(table)
    if s["fallback_ticks"]:
        console.print(
            f"[yellow]warning:[/] {s['fallback_ticks']} ticks could not meet the path (task infeasible "
            "with these faults); the least-squares-feasible motion was used there."
        )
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


def controller_options(args: argparse.Namespace, plant: Plant | None, dt: float) -> dict[str, Any]:
    """QPController options from ``--kp`` and ``--lag-aware`` (which aims the feed-forward past
    the plant's delay and inverts its lag, ftik.controllers.qp; default kp min(50, 0.5/dt) there)."""
    out: dict[str, Any] = {}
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

    return run_bench_cli(args, console, progress_bar, prepare_out_dir)


def cmd_campaign(args: argparse.Namespace) -> int:
    """``ftik campaign``: every lock set on the paper's paths on Dask (see :mod:`ftik.tools.campaign`)."""
    from ftik.exceptions import InvalidInput
    from ftik.tools import campaign

    try:
        times = [float(t) for t in args.lock_times.split(",") if t.strip()]
    except ValueError as exc:
        raise InvalidInput(f"--lock-times must be comma-separated seconds, got {args.lock_times!r}") from exc
    paths = [p.strip() for p in args.paths.split(",") if p.strip()]
    campaign.build_grid(paths, args.max_locked, times, args.lock_mode, args.dt, args.duration, args.observer,
                        probe=args.probe)
    if args.workers < 1:
        raise InvalidInput(f"--workers must be >= 1, got {args.workers}")
    out = prepare_out_dir(Path(args.out or "ftik-out/campaign"), args.force)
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
    for path, o in s["observer"].items():
        table.add_row(
            f"{path}: observer",
            f"{o['detected']} of {o['locked_joints']} locks detected, "
            f"{o['unexcited_locked']} unexcited, {o['false_alarms']} false alarms",
        )
    table.add_row("observer arm", s["observer_arm"])
    table.add_row("wall time", f"{s['wall_time_s']:.1f} s (sum of runs {s['run_time_sum_s']:.1f} s)")
    table.add_row("files", "\n".join(str(f) for f in files))
    console.print(table)
    if s["errors"]:
        console.print(f"[yellow]warning:[/] {len(s['errors'])} runs failed; see summary.json")
    return 1 if s["errors"] else 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    from ftik.scenarios import SCENARIOS

    table = Table("scenario", "dt [s]", "description", "paper")
    for s in SCENARIOS.values():
        table.add_row(s.name, f"{s.dt:g}", s.description, s.paper_result)
    console.print(table)
    return 0


def cmd_solvers(args: argparse.Namespace) -> int:
    from ftik.solvers import Solver, available_solvers, backend_spec, registered_solvers

    table = Table("solver", "installed", "tolerances", "description")
    avail = set(available_solvers())
    for name in registered_solvers():
        spec = backend_spec(name) if name in avail else None
        tol = str(Solver(name).tolerances) if spec else f"pip install {_pkg(name)}"
        table.add_row(name, "yes" if spec else "no", tol, spec.description if spec else "")
    console.print(table)
    return 0


def _pkg(name: str) -> str:
    from ftik.solvers.registry import _REGISTRY

    return str(_REGISTRY[name].package)


def cmd_view(args: argparse.Namespace) -> int:
    """``ftik view DIR``: replay a run in a browser 3-D view until Ctrl-C (see :mod:`ftik.tools.viewer`)."""
    import webbrowser

    from ftik.tools.viewer import replay

    handle = replay(args.dir, port=args.port, speed=args.speed)
    console.print(f"replaying [bold]{args.dir}[/] at {handle.url}  (Ctrl-C to stop)")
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
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario, print its result, write CSV/JSON/PNG")
    r.add_argument("scenario", help="scenario name (see `ftik scenarios`)")
    r.add_argument("--solver", default="exact", help="QP backend (see `ftik solvers`) or pdnn-ode")
    r.add_argument("--dt", type=float, default=None, help="control period [s] (default: the scenario's)")
    r.add_argument("--out", default=None, help="output directory (default ./ftik-out/SCENARIO)")
    r.add_argument("--force", action="store_true", help="overwrite an output directory that holds results")
    r.add_argument("--unaware", action="store_true", help="hide the faults from the controller (baseline)")
    r.add_argument("--robot", default="iiwa7", help="iiwa7 (default), panda, xarm7, or a URDF path with --ee-frame")
    r.add_argument("--ee-frame", default=None, help="end-effector frame name (needed for a URDF path)")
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
    c.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a local cluster)")
    c.add_argument("--workers", type=int, default=2, help="workers of the local cluster")
    c.add_argument("--out", default=None, help="output directory (default ./ftik-out/campaign)")
    c.add_argument("--force", action="store_true", help="overwrite an output directory that holds results")
    c.set_defaults(func=cmd_campaign)
    sub.add_parser("scenarios", help="list scenarios").set_defaults(func=cmd_scenarios)
    sub.add_parser("solvers", help="list QP backends and their tolerances").set_defaults(func=cmd_solvers)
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
        console.print(f"[red]ftik: error:[/] {exc}", soft_wrap=True)  # one line, never wrapped at 80 columns
        return 2
    except KeyboardInterrupt:
        console.print("[red]interrupted[/]")
        return 130


if __name__ == "__main__":
    sys.exit(main())
