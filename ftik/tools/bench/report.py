"""What the bench prints and writes: ratios, the tables (Markdown and rich), ``bench.json`` and
``bench.png``, and the machine it ran on."""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from ftik import __version__

from .results import BenchRecord, BenchResult, TimingSplit

# --------------------------------------------------------------------------------------------
# Machine


def machine_info() -> dict[str, Any]:
    """Platform, CPU model (``/proc/cpuinfo``), Python, numpy and solver package versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in FsPath("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions: dict[str, str] = {}
    for pkg in ("pin", "qpsolvers", "quadprog", "osqp", "proxsuite", "clarabel", "daqp", "numba", "pin-pink", "scipy",
                "mujoco", "mink", "placo", "drake"):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            continue
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "loadavg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "ftik": __version__,
        "packages": versions,
    }


def machine_line(machine: dict[str, Any]) -> str:
    """One line: CPU · platform · Python · numpy."""
    load = machine.get("loadavg_1min")
    return (
        f"{machine['cpu']} ({machine['cpu_count']} CPUs) · {machine['platform']} · "
        f"Python {machine['python']} · numpy {machine['numpy']}"
        + ("" if load is None else f" · load avg {load:.2f} at start")
    )


# --------------------------------------------------------------------------------------------
# Ratios


def compute_ratios(records: list[BenchRecord]) -> dict[str, Any]:
    """Each median over the fastest registered backend's median (filled into the records), and
    pink, mink and the PDNN against the fastest ftik tick / QP backend."""
    backends = [r for r in records if r.kind == "backend" and r.median_solve_us is not None]
    out: dict[str, Any] = {}
    if not backends:
        return out
    fast_solve = min(backends, key=lambda r: r.median_solve_us or np.inf)
    fast_tick = min(backends, key=lambda r: r.median_tick_us or np.inf)
    out["fastest_solve"] = {"solver": fast_solve.solver, "median_us": fast_solve.median_solve_us}
    out["fastest_tick"] = {"solver": fast_tick.solver, "median_us": fast_tick.median_tick_us}
    for rr in records:
        if rr.median_solve_us is not None and fast_solve.median_solve_us:
            rr.solve_ratio = rr.median_solve_us / fast_solve.median_solve_us
        if rr.median_tick_us is not None and fast_tick.median_tick_us:
            rr.tick_ratio = rr.median_tick_us / fast_tick.median_tick_us
        if rr.solver == "pink" and rr.median_solve_us is not None and fast_tick.median_tick_us:
            out["pink_solve_ik_over_fastest_tick"] = rr.median_solve_us / fast_tick.median_tick_us
            if rr.median_tick_us is not None:
                out["pink_tick_over_fastest_tick"] = rr.median_tick_us / fast_tick.median_tick_us
        if rr.solver == "mink" and rr.median_tick_us is not None and fast_tick.median_tick_us:
            out["mink_tick_over_fastest_tick"] = rr.median_tick_us / fast_tick.median_tick_us
            fa, ma = fast_tick.active_row_ticks, rr.active_row_ticks
            if fa is not None and ma is not None and fa.median_tick_us and ma.median_tick_us is not None:
                out["mink_tick_over_fastest_tick_active_rows"] = {
                    "ticks": ma.ticks, "median": ma.median_tick_us / fa.median_tick_us,
                    "p99": (ma.p99_tick_us or np.nan) / (fa.p99_tick_us or np.nan)}
            if rr.median_bare_us is not None:
                out["mink_solve_ik_over_fastest_tick"] = rr.median_bare_us / fast_tick.median_tick_us
        if rr.solver in ("placo", "drake") and rr.median_tick_us is not None and fast_tick.median_tick_us:
            # ftik's fastest whole tick against the peer's whole tick and against its bare call
            # (the library's own update + solve: what a user of it pays without ftik's record)
            out[f"{rr.solver}_tick_over_fastest_tick"] = rr.median_tick_us / fast_tick.median_tick_us
            if rr.median_bare_us is not None:
                out[f"{rr.solver}_bare_over_fastest_tick"] = rr.median_bare_us / fast_tick.median_tick_us
        if rr.solver == "pdnn" and rr.median_solve_us is not None:
            qp = [b for b in backends if b.solver != "pdnn"]
            if qp:
                best = min(qp, key=lambda b: b.median_solve_us or np.inf)
                out["pdnn_solve_over_fastest_qp_backend"] = {
                    "vs": best.solver,
                    "ratio": rr.median_solve_us / (best.median_solve_us or np.inf),
                }
    return out


# --------------------------------------------------------------------------------------------
# Tables


def _fmt(v: Any, spec: str = ".2e") -> str:
    if v is None:
        return "N/A"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def _us(*values: float | None) -> str:
    if all(v is None for v in values):
        return "N/A"
    return " / ".join("N/A" if v is None else f"{v:.1f}" for v in values)


def _tol(t: dict[str, Any] | None) -> str:
    if not t:
        return "-"
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in t.items())


def table_rows(result: BenchResult) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the main result table (plain strings; shared by rich and markdown)."""
    header = [
        "solver",
        "tolerances",
        "max dev. from exact [rad/s]",
        "max |Ju-v| [m/s]",
        "max bound viol. [rad/s]",
        "solve med/p95/p99 [µs]",
        "solve ×fastest",
        "bare call: med/p99 [µs]",
        "solve ×bare",
        "tick med/p99 [µs]",
        "tick ×fastest",
        "tick ×FK+J med/p99",
        "closed-loop max err [m]",
        "closed-loop limit overshoot pos [rad] / vel [rad/s]",
        "failures",
    ]
    scene = _has_scene(result)
    if scene:
        header[5:5] = ["max row viol. [m/s]"]
        header[-1:-1] = ["closed-loop min clearance [mm] (pair; rows watched)"]
    rows = []
    for r in result.records:
        dev = _fmt(r.max_deviation_from_exact)
        if r.within_bound is False:
            dev += " ✗"
        solve = "N/A" if r.median_solve_us is None else _us(r.median_solve_us, r.p95_solve_us, r.p99_solve_us)
        bare = "N/A" if r.median_bare_us is None else f"{r.bare_call}: {_us(r.median_bare_us, r.p99_bare_us)}"
        tick = "N/A" if r.median_tick_us is None else _us(r.median_tick_us, r.p99_tick_us)
        floor = (
            "N/A"
            if r.tick_over_floor is None
            else f"{r.tick_over_floor:.1f} / {_fmt(r.p99_tick_over_floor, '.1f')}"
        )
        f1, f2 = r.failures, r.closed_loop_failed_ticks
        fails = "N/A" if f1 is None and f2 is None else f"{_fmt(f1)} / {_fmt(f2)}"
        name = r.solver + (" (error)" if r.error else "")
        lim = r.limit_violation
        over = "N/A" if lim is None else f"{lim['position_rad']:.2g} / {lim['velocity_rad_s']:.2g}"
        rows.append(
            [
                name,
                _tol(r.tolerances),
                dev,
                _fmt(r.max_equality_residual),
                _fmt(r.max_bound_violation),
                solve,
                _fmt(r.solve_ratio, ".2f"),
                bare,
                _fmt(r.bare_overhead, ".2f"),
                tick,
                _fmt(r.tick_ratio, ".2f"),
                floor,
                _fmt(r.max_position_error_m),
                over,
                fails,
            ]
        )
        if scene:
            rows[-1][5:5] = [_fmt(r.max_row_violation)]
            rows[-1][-1:-1] = [_clearance(r, wide=True)]
    return header, rows


def _has_scene(result: BenchResult) -> bool:
    """Whether the bench's scenario has obstacles or self-collision (a closed loop reported a clearance)."""
    return any(r.min_clearance_m is not None for r in result.records)


def _clearance(r: BenchRecord, wide: bool = False) -> str:
    """The closed loop's smallest clearance [mm] (and, ``wide``, its pair and the pairs watched)."""
    if r.min_clearance_m is None:
        return "N/A"
    out = f"{r.min_clearance_m * 1e3:.2f}"
    return f"{out} ({r.closest_pair}; {r.collision_pairs})" if wide else out


def _split(s: TimingSplit | None, prefix: str) -> str:
    if s is None or s.ticks == 0:
        return "-" if s is not None else "N/A"
    return _us(getattr(s, f"median_{prefix}_us"), getattr(s, f"p99_{prefix}_us"), getattr(s, f"max_{prefix}_us"))


def _its(r: BenchRecord) -> str:
    if r.median_iterations is None:
        return "N/A"
    return f"{r.median_iterations:g} / {_fmt(r.p99_iterations, 'g')} / {_fmt(r.max_iterations, 'g')}"


def tail_rows(result: BenchResult) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the worst-tick table: p99.9 and max, feasible and infeasible ticks apart,
    iterations."""
    header = [
        "solver",
        "solve p99.9/max [µs]",
        "tick p99.9/max [µs]",
        "feasible ticks: n, solve med/p99/max [µs]",
        "feasible: tick med/p99/max [µs]",
        "infeasible ticks: n, solve med/p99/max [µs]",
        "infeasible: tick med/p99/max [µs]",
        "iterations med/p99/max",
        "bare call: max dev. from exact (feasible) [rad/s] / failures",
    ]
    rows = []
    for r in result.records:
        fe, inf = r.feasible_ticks, r.infeasible_ticks
        rows.append(
            [
                r.solver,
                _us(r.p999_solve_us, r.max_solve_us),
                _us(r.p999_tick_us, r.max_tick_us),
                ("N/A" if fe is None else f"{fe.ticks}: {_split(fe, 'solve')}"),
                _split(fe, "tick"),
                ("N/A" if inf is None else f"{inf.ticks}: {_split(inf, 'solve')}"),
                _split(inf, "tick"),
                _its(r),
                "N/A" if r.bare_call is None else f"{_fmt(r.bare_max_deviation_from_exact)} / {_fmt(r.bare_failures)}",
            ]
        )
    return header, rows


def _max_over_joints(values: list[float] | None, names: list[str], spec: str = ".3g") -> str:
    if values is None:
        return "-"
    j = int(np.argmax(values))
    return "0" if values[j] == 0.0 else f"{values[j]:{spec}} ({names[j]})"


def smoothness_rows(result: BenchResult) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the closed-loop smoothness table: per controller, the tracking error
    and, over the joints, the largest peak commanded acceleration, its ratio to ``qdd_max``, the
    largest peak jerk and the most acceleration sign flips and reversals per second, feasible and
    unreachable ticks apart, the lock ticks and the path's end left out; then the peak acceleration
    over every tick (locks and the path's end in) and the path's own stop over ``qdd_max``.
    ``-``: no such ticks; N/A: no closed loop."""
    header = [
        "solver",
        "closed-loop max err [m]",
        "ticks feasible / unreachable",
        "peak |acc| [rad/s²] feasible",
        "unreachable",
        "peak |acc| / qdd_max feasible",
        "unreachable",
        "peak |jerk| [rad/s³] feasible",
        "unreachable",
        "acc sign flips [1/s] feasible",
        "unreachable",
        "acc reversals [1/s] feasible",
        "unreachable",
        "peak |acc| [rad/s²], lock ticks in",
        "peak |acc| / qdd_max at the path's end",
    ]
    rows = []
    for r in result.records:
        sm = r.smoothness
        if sm is None:
            rows.append([r.solver, _fmt(r.max_position_error_m)] + ["N/A"] * (len(header) - 2))
            continue
        names, fe, un = sm.joint_names, sm.without_onsets.feasible, sm.without_onsets.unreachable
        rows.append(
            [
                r.solver,
                _fmt(r.max_position_error_m),
                f"{fe.ticks} / {un.ticks}",
                _max_over_joints(fe.peak_accel_rad_s2, names),
                _max_over_joints(un.peak_accel_rad_s2, names),
                _max_over_joints(fe.peak_accel_over_limit, names, ".2f"),
                _max_over_joints(un.peak_accel_over_limit, names, ".2f"),
                _max_over_joints(fe.peak_jerk_rad_s3, names),
                _max_over_joints(un.peak_jerk_rad_s3, names),
                _max_over_joints(fe.accel_flips_per_s, names),
                _max_over_joints(un.accel_flips_per_s, names),
                _max_over_joints(fe.accel_reversals_per_s, names),
                _max_over_joints(un.accel_reversals_per_s, names),
                _max_over_joints(sm.with_onsets.run.peak_accel_rad_s2, names),
                _max_over_joints(sm.end_peak_accel_over_limit, names, ".2f"),
            ]
        )
    return header, rows


def _lock_note(result: BenchResult) -> str:
    times = next((r.smoothness.onset_times_s for r in result.records if r.smoothness is not None), [])
    locks = ", ".join(f"{t:g}" for t in times)
    end = next((r.smoothness for r in result.records if r.smoothness is not None and r.smoothness.end_tick is not None),
               None)
    stop = ("" if end is None else
            f"the path's end (t = {end.end_time_s:g} s: the path stops there"
            + ("" if end.path_speed_m_s is None else f" from {end.path_speed_m_s:.3g} m/s")
            + ", its desired velocity stepping to zero in one tick) is left out except in the last two columns, "
            "the last giving its own peak; ")
    return (
        "Smoothness of the closed loops' commanded joint velocity: acc = (qd_cmd[k+1] - qd_cmd[k]) / dt, jerk its "
        "difference / dt, a flip = a sign change of acc from one tick to the next with |acc| > 1 rad/s² on both "
        "sides, a reversal = a sign change between the samples with |acc| > 1 rad/s² (those in between skipped), "
        "per joint per second of the ticks counted; each cell is the largest over the joints (which one in "
        "brackets); feasible and unreachable (fallback) ticks apart; " + stop
        + (f"lock ticks (the tick where a fault starts: t = {locks} s) left out except in the 'lock ticks in' column."
           if locks else "no lock ticks.")
    )


def _markdown(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
    return lines


def markdown_table(result: BenchResult) -> str:
    """The result table in Markdown, the worst-tick table, the closed-loop smoothness table, then
    the machine line, the command and the notes."""
    lines = _markdown(*table_rows(result))
    lines.append("")
    lines += _markdown(*tail_rows(result))
    lines.append("")
    lines += _markdown(*smoothness_rows(result))
    lines.append("")
    lines += footnotes(result)
    return "\n".join(lines)


def footnotes(result: BenchResult) -> list[str]:
    """Machine, command, timing conventions and ratio lines under the table."""
    floor = result.floor
    out = [
        f"Machine: {machine_line(result.machine)}",
        f"Command: `{result.command}`",
        f"{result.problems} problems ({result.scenario} on {result.robot}, {result.duration_s:g} s at "
        f"dt={result.dt:g} s, "
        f"{result.infeasible_problems} infeasible), {result.repeat} timed passes after a warm-up pass. "
        "solve = Solver.solve on a prebuilt QP (QP build not included); bare call = the library's own API "
        "on the same QP (ftik.tools.bench.bare), solve ×bare = ftik's adapter overhead (medians, feasible problems); "
        "tick = Controller.step (FK + Jacobian + box + QP build + solve). ✗ = deviation above "
        f"{result.deviation_bound:g}. failures = identical problems / closed-loop ticks.",
        _lock_note(result),
    ]
    if floor is not None:
        out.append(
            f"FK+J floor (one pinocchio.computeFrameJacobian, same run): median {floor.median:.2f} µs, "
            f"p99 {floor.p99:.2f} µs, max {floor.max:.1f} µs; tick ×FK+J = median/median and p99/p99."
        )
    rt = result.ratios
    if "fastest_tick" in rt:
        out.append(
            f"Fastest tick: {rt['fastest_tick']['solver']} {rt['fastest_tick']['median_us']:.1f} µs median; "
            f"fastest solve: {rt['fastest_solve']['solver']} {rt['fastest_solve']['median_us']:.1f} µs."
        )
    if "pink_solve_ik_over_fastest_tick" in rt:
        out.append(
            f"pink solve_ik / fastest ftik tick = {rt['pink_solve_ik_over_fastest_tick']:.2f}× "
            f"(pink update+solve_ik / fastest tick = "
            f"{rt.get('pink_tick_over_fastest_tick', float('nan')):.2f}×)."
        )
    if "mink_tick_over_fastest_tick" in rt:
        mink = next(r for r in result.records if r.solver == "mink")
        glue = "N/A" if mink.bare_overhead is None else f"{mink.bare_overhead:.2f}×"
        out.append(
            f"mink tick (MinkController.step) / fastest ftik tick = {rt['mink_tick_over_fastest_tick']:.2f}× "
            f"(mink solve_ik alone / fastest tick = {rt.get('mink_solve_ik_over_fastest_tick', float('nan')):.2f}×; "
            f"ftik's checked call / mink's bare solve_ik = {glue})."
        )
    if "mink_tick_over_fastest_tick_active_rows" in rt:
        act = rt["mink_tick_over_fastest_tick_active_rows"]
        out.append(
            f"On the {act['ticks']} ticks with an active collision row: mink tick / fastest ftik tick = "
            f"{act['median']:.2f}× (median), {act['p99']:.2f}× (p99)."
        )
    for peer, bare in (("placo", "update_kinematics + solve"), ("drake", "SetPositions + DiffIK")):
        if f"{peer}_tick_over_fastest_tick" in rt:
            out.append(
                f"{peer} tick / fastest ftik tick = {rt[f'{peer}_tick_over_fastest_tick']:.2f}× ({peer}'s own tick, "
                f"{bare}, / fastest ftik tick = {rt.get(f'{peer}_bare_over_fastest_tick', float('nan')):.2f}×)."
            )
    if "pdnn_solve_over_fastest_qp_backend" in rt:
        p = rt["pdnn_solve_over_fastest_qp_backend"]
        out.append(f"pdnn median solve / fastest QP backend ({p['vs']}) = {p['ratio']:.2f}×.")
    if not any(r.median_bare_us is not None for r in result.records):
        out.append("Bare calls: none measured (ftik.tools.bench.bare not installed or without these backends).")
    for s in result.skipped:
        out.append(f"Skipped {s['solver']}: {s['reason']}")
    for r in result.records:
        if r.error:
            out.append(f"{r.solver}: {r.error}")
    return out


#: The width the default tables fit [characters] (``--wide`` prints every column).
NARROW_WIDTH = 100


def _g(v: float | None, digits: int = 2) -> str:
    """``v`` in ``digits`` significant digits (``6.1e-14``, ``3.8``), ``-`` for none."""
    if v is None or not np.isfinite(v):
        return "-"
    return f"{v:.{digits}g}".replace("e-0", "e-").replace("e+0", "e")


def _t(v: float | None) -> str:
    """A time [µs]: one decimal below 10, else whole (``3.8``, ``120``, ``8400``)."""
    if v is None or not np.isfinite(v):
        return "-"
    return f"{v:.1f}" if v < 10 else f"{v:.0f}"


def narrow_rows(result: BenchResult) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the default table, which fits :data:`NARROW_WIDTH` columns: accuracy,
    the tick and its ratio, the closed loop's error and failures (the rest: ``--wide``, and every
    figure in ``bench.json``)."""
    header = ["solver", "dev. exact\n[rad/s]", "solve µs\nmed/p99", "tick µs\nmed/p99", "tick\n×fastest",
              "closed-loop\nerror [m]", "fails\nQP/CL"]  # fmt: skip
    scene = _has_scene(result)
    if scene:
        header[-1:-1] = ["clearance\n[mm]"]
    rows = []
    for r in result.records:
        dev = _g(r.max_deviation_from_exact) + (" ✗" if r.within_bound is False else "")
        solve = "N/A" if r.median_solve_us is None else f"{_t(r.median_solve_us)} / {_t(r.p99_solve_us)}"
        tick = "N/A" if r.median_tick_us is None else f"{_t(r.median_tick_us)} / {_t(r.p99_tick_us)}"
        f1, f2 = r.failures, r.closed_loop_failed_ticks
        fails = "N/A" if f1 is None and f2 is None else f"{_g(f1, 3)} / {_g(f2, 3)}"
        rows.append([r.solver + (" (error)" if r.error else ""), dev, solve, tick, _g(r.tick_ratio),
                     _g(r.max_position_error_m), fails])  # fmt: skip
        if scene:
            rows[-1][-1:-1] = [_clearance(r)]
    return header, rows


def narrow_smoothness_rows(result: BenchResult) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the default smoothness table (:data:`NARROW_WIDTH` columns): over the
    joints, the largest peak acceleration over ``qdd_max`` and the most sign flips per second,
    feasible and unreachable ticks apart, the lock ticks and the path's end left out."""
    header = ["solver", "ticks\nfeasible/unreach.", "peak |acc|/qdd_max\nfeasible", "\nunreach.",
              "flips [1/s]\nfeasible", "\nunreach."]  # fmt: skip
    rows = []
    for r in result.records:
        sm = r.smoothness
        if sm is None:
            rows.append([r.solver] + ["N/A"] * (len(header) - 1))
            continue
        fe, un = sm.without_onsets.feasible, sm.without_onsets.unreachable

        def worst(values: list[float] | None) -> str:
            return "-" if not values else _g(max(values))

        rows.append([r.solver, f"{fe.ticks} / {un.ticks}", worst(fe.peak_accel_over_limit),
                     worst(un.peak_accel_over_limit), worst(fe.accel_flips_per_s),
                     worst(un.accel_flips_per_s)])  # fmt: skip
    return header, rows


def _table(title: str, header: list[str], rows: list[list[str]], caption: str = "", styles: list[Any] | None = None,
           wrap: bool = True) -> Any:  # fmt: skip
    from rich.table import Table
    from rich.text import Text

    table = Table(title=title, caption=Text(caption) if caption else None, caption_justify="left")
    for h in header:  # Text: printed as written ("[m]" is no markup)
        table.add_column(Text(h), overflow="fold", no_wrap=not wrap)
    for k, row in enumerate(rows):
        table.add_row(*map(Text, row), style=None if styles is None else styles[k])
    return table


def rich_table(result: BenchResult, wide: bool = False) -> Any:
    """The result as :class:`rich.table.Table` s. By default one table that fits
    :data:`NARROW_WIDTH` columns (:func:`narrow_rows`); ``wide``: every column (tolerances dropped,
    short headers), the worst ticks, and the tolerances each solver ran with."""
    from rich.console import Group

    styles = ["red" if (r.within_bound is False or r.error) else None for r in result.records]
    if not wide:
        header, rows = narrow_rows(result)
        return _table(f"ftik bench {result.scenario} on {result.robot}", header, rows,
                      "every column: ftik bench --wide, and bench.json", styles, wrap=False)  # fmt: skip
    header, rows = table_rows(result)
    short = [
        "solver",
        "dev. exact",
        "|Ju-v|",
        "bound viol.",
        "solve µs med/p95/p99",
        "×",
        "bare µs med/p99",
        "×bare",
        "tick µs med/p99",
        "×",
        "×FK+J",
        "CL max err [m]",
        "CL limit over",
        "fail",
    ]
    if _has_scene(result):
        short[4:4] = ["row viol."]
        short[-1:-1] = ["CL clearance mm (pair; pairs)"]
    title = f"ftik bench {result.scenario} on {result.robot}"
    table = _table(title, short, [[row[0], *row[2:]] for row in rows], styles=styles)
    tols = _table("tolerances (published with the results)", ["solver", "tolerances"], [row[:2] for row in rows])
    t_header, t_rows = tail_rows(result)
    tail = _table("worst ticks: p99.9 / max, feasible and infeasible ticks apart", t_header, t_rows,
                  "\n".join(footnotes(result)))  # fmt: skip
    return Group(table, tail, tols)


def rich_smoothness_table(result: BenchResult, wide: bool = False) -> Any:
    """:func:`smoothness_rows` (``wide``) or :func:`narrow_smoothness_rows` as a
    :class:`rich.table.Table` (cells printed as written)."""
    title = "closed loop: smoothness of the commanded motion (max over joints)"
    if not wide:
        header, rows = narrow_smoothness_rows(result)
        return _table(title, header, rows, "lock ticks and the path's own stop left out; the stop's own peak, jerk "
                      "and reversals: --wide", wrap=False)  # fmt: skip
    header, rows = smoothness_rows(result)
    return _table(title, header, rows, _lock_note(result))


# --------------------------------------------------------------------------------------------
# Files


def write_json(result: BenchResult, path: FsPath) -> FsPath:
    """Write ``result`` (:meth:`BenchResult.to_dict`, without the raw timing samples)."""
    path.write_text(json.dumps(result.to_dict(), indent=2, default=float) + "\n")
    return path


def _mpl_at_least(version: str, major: int, minor: int) -> bool:
    parts = version.split(".")
    try:
        return (int(parts[0]), int(parts[1])) >= (major, minor)
    except (ValueError, IndexError):
        return True


def _smoothness_panel(ax: Any, recs: list[BenchRecord], y: Any) -> None:
    """Closed-loop peak |acc| / qdd_max (max over joints, lock ticks and the path's end left out),
    feasible and unreachable ticks as bars, the path's own stop as a cross; the most acceleration
    sign flips per second written beside."""

    def worst(values: list[float] | None) -> float:
        return float(max(values)) if values else np.nan

    for offset, part, color in ((-0.2, "feasible", "tab:green"), (0.2, "unreachable", "tab:purple")):
        ratio = [np.nan if r.smoothness is None else worst(getattr(r.smoothness.without_onsets, part)
                                                                .peak_accel_over_limit) for r in recs]  # fmt: skip
        ax.barh(y + offset, np.maximum(ratio, 1e-6), 0.4, color=color, label=f"{part} ticks")
        for i, r in enumerate(recs):
            if r.smoothness is None:
                continue
            flips = getattr(r.smoothness.without_onsets, part).accel_flips_per_s
            if flips and np.isfinite(ratio[i]):
                ax.annotate(f"{max(flips):.3g} flips/s", (max(ratio[i], 1e-6), i + offset), fontsize=6,
                            xytext=(3, 0), textcoords="offset points", va="center")  # fmt: skip
    end = [np.nan if r.smoothness is None else worst(r.smoothness.end_peak_accel_over_limit) for r in recs]
    if np.isfinite(end).any():
        ax.plot(np.maximum(end, 1e-6), y, "x", color="0.3", label="the path's end (its own stop)")
    ax.axvline(1.0, color="0.3", ls="--", lw=0.8, label="qdd_max")
    ax.set(xscale="log", yticks=y, yticklabels=[r.solver for r in recs],
           xlabel="max over joints of peak |acc| / qdd_max",
           title="closed loop: commanded acceleration (lock ticks and the path's end left out)")  # fmt: skip
    ax.set_ylim(len(recs) - 0.5, -0.5)
    ax.legend(fontsize=8, loc="lower right")


def plot_bench(result: BenchResult, path: FsPath) -> FsPath:
    """Three panels: accuracy (deviation from exact, closed-loop error), per-call time (solve
    box plots, bare-call and tick medians, the FK+J floor) and the closed loops' smoothness
    (peak commanded acceleration over ``qdd_max`` and sign flips, feasible and unreachable ticks
    apart)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = result.records
    names = [r.solver for r in recs]
    y = np.arange(len(recs))
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(18, 0.45 * len(recs) + 2.5), constrained_layout=True)
    tiny = 1e-17
    dev = [
        max(r.max_deviation_from_exact or 0.0, tiny) if r.max_deviation_from_exact is not None else np.nan
        for r in recs
    ]
    err = [r.max_position_error_m if r.max_position_error_m is not None else np.nan for r in recs]
    ax1.barh(y - 0.2, dev, 0.4, label="max |u - u_exact| [rad/s] (identical problems)", color="tab:blue")
    ax1.barh(y + 0.2, err, 0.4, label="closed-loop max EE error [m]", color="tab:orange")
    ax1.axvline(result.deviation_bound, color="tab:blue", ls="--", lw=0.8)
    ax1.set(xscale="log", yticks=y, yticklabels=names, title="accuracy (0 drawn at 1e-17, N/A left blank)")
    ax1.invert_yaxis()
    ax1.legend(fontsize=8, loc="upper right")
    data, pos = [], []
    for i, r in enumerate(recs):
        s = result.samples.get(r.solver, {}).get("solve_us") or []
        if s:
            data.append(s)
            pos.append(i)
    if data:
        # matplotlib >= 3.10 spells vert=False as orientation="horizontal"
        horizontal: dict[str, Any] = (
            {"orientation": "horizontal"} if _mpl_at_least(matplotlib.__version__, 3, 10) else {"vert": False}
        )
        ax2.boxplot(data, positions=pos, whis=(1, 99), showfliers=False, widths=0.6, **horizontal)
    ticks = [(r.median_tick_us, i) for i, r in enumerate(recs) if r.median_tick_us is not None]
    worst = [(r.max_tick_us, i) for i, r in enumerate(recs) if r.max_tick_us is not None]
    bare = [(r.median_bare_us, i) for i, r in enumerate(recs) if r.median_bare_us is not None]
    if ticks:
        ax2.scatter(*zip(*ticks, strict=True), marker="D", color="tab:red", zorder=3, label="full tick, median")
    if worst:
        ax2.scatter(*zip(*worst, strict=True), marker="|", s=120, color="tab:red", zorder=3, label="full tick, max")
    if bare:
        ax2.scatter(*zip(*bare, strict=True), marker="o", color="tab:green", zorder=3, label="bare call, median")
    if result.floor is not None:
        ax2.axvline(result.floor.median, color="0.3", ls=":", lw=1.0, label=f"FK+J floor {result.floor.median:.1f} µs")
    ax2.set(
        xscale="log",
        yticks=y,
        yticklabels=names,
        xlabel="µs",
        title="solve time per problem (box: quartiles, whiskers p1–p99)",
    )
    ax2.set_ylim(len(recs) - 0.5, -0.5)
    ax2.legend(fontsize=8, loc="lower right")
    _smoothness_panel(ax3, recs, y)
    fig.suptitle(f"ftik bench {result.scenario} on {result.robot} — {machine_line(result.machine)}", fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
