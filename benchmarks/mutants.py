"""Curated one-line mutants of ftik: does the test suite catch the bugs we would plausibly write?

Each mutant is a file, an exact snippet of it, its replacement (a sign, an off-by-one, a
transposed index, a tolerance 100x looser, a dropped case) and the tests that should catch it.
The runner copies the repository once into a temporary folder (numba's kernel cache included,
the in-tree one or the one under ``NUMBA_CACHE_DIR``: its keys are the sources' contents, so a
mutant recompiles only the kernels that depend on the mutated module), then for each mutant writes the mutated file, runs the named tests there
(``python -m pytest -x -q``) and restores the file:

- ``killed``: the tests failed;
- ``survived``: they passed (a gap in the suite: the mutant's ``why`` says what it breaks);
- ``STALE``: the snippet is not found exactly once (the code moved on: update the mutant; a
  stale mutant is neither killed nor survived and does not count in the score).

Usage::

    python benchmarks/mutants.py                 # every mutant (tens of minutes: each recompiles)
    python benchmarks/mutants.py --list          # the mutants and whether their snippets are current
    python benchmarks/mutants.py --only qp-box-beta,metrics-max-first --json ftik-out/mutants.json

Not part of the test suite (too long for CI); the score is quoted in docs/results/index.md.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutant:
    """One mutant: ``original`` in ``file`` becomes ``replacement``; ``tests`` should fail."""

    name: str
    file: str
    original: str
    replacement: str
    tests: tuple[str, ...]
    why: str


M = Mutant
MUTANTS = [
    # ---- the QP box
    M("qp-box-beta", "ftik/qp.py", "        lo = beta * (q_min[j] - q[j])", "        lo = beta * (q[j] - q_min[j])",
      ("tests/test_qp.py",), "the position-limit bound's sign"),
    M("qp-box-clip", "ftik/qp.py", "        upper[j] = min(max(hi, -vmax[j]), vmax[j])", "        upper[j] = max(hi, -vmax[j])",
      ("tests/test_qp.py",), "the velocity limit no longer caps the upper bound"),
    M("qp-box-locked", "ftik/qp.py", "            upper[j] = 0.0\n            continue", "            continue",
      ("tests/test_qp.py",), "a locked joint keeps its old upper bound"),
    M("qp-accel-window", "ftik/qp.py", "        hi = min(upper[j], u_prev[j] + dv[j])", "        hi = min(upper[j], u_prev[j] - dv[j])",
      ("tests/test_beyond_paper.py",), "the acceleration window's upper edge"),
    M("qp-accel-pin", "ftik/qp.py", "            lo = hi = upper[j] if u_prev[j] - dv[j] > upper[j] else lower[j]",
      "            lo = hi = lower[j] if u_prev[j] - dv[j] > upper[j] else upper[j]",
      ("tests/test_beyond_paper.py",), "an empty window pins the joint to the far bound"),
    M("qp-range", "ftik/qp.py", "    return a == 0.0 or (MIN_MAGNITUDE <= a <= MAX_MAGNITUDE)",
      "    return a == 0.0 or (MIN_MAGNITUDE <= a)", ("tests/test_hostile.py", "tests/test_qp.py"),
      "huge entries are accepted"),
    # ---- the backends
    M("exact-stop", "ftik/solvers/exact.py", "    stop = tol * (1.0 + vmax)", "    stop = 100.0 * tol * (1.0 + vmax)",
      ("tests/test_exact.py",), "exact's equality tolerance 100x looser"),
    M("exact-retry", "ftik/solvers/exact_backend.py", "    if code != OPTIMAL and warm:", "    if code != OPTIMAL and not warm:",
      ("tests/test_exact.py", "tests/test_solvers.py"), "no cold retry after a stale warm start"),
    M("pdnn-raw-codes", "ftik/solvers/pdnn/status.py", "CAPPED = RAW_MAX_ITER", "CAPPED = RAW_OPTIMAL",
      ("tests/test_pdnn.py",), "a step cap reported optimal"),
    M("pdnn-tol", "ftik/solvers/pdnn/newton.py", "TOLERANCE = 1e-10", "TOLERANCE = 1e-8",
      ("tests/test_pdnn.py",), "pdnn's KKT tolerance 100x looser"),
    # two lines, one bug: the old scale had both terms (either alone still bounds the rounding)
    M("certificate-scale", "ftik/solvers/dual_newton_core.py",
      "        scale += ca * max(abs(lo[j]), abs(hi[j]))\n    yv = 0.0\n    for i in range(m):\n        yv += y[i] * v[i]\n        scale += abs(y[i] * v[i])",
      "        scale += abs(c) * max(abs(lo[j]), abs(hi[j]))\n    yv = 0.0\n    for i in range(m):\n        yv += y[i] * v[i]\n    scale += abs(yv)",
      ("tests/test_certificate.py",), "the certificate's scale back to sum |c_j| max|box| + |y^T v| (the one its module doc rejects)"),
    M("certificate-scale-c", "ftik/solvers/dual_newton_core.py", "            ca += abs(p)", "            ca = abs(c)",
      ("tests/test_certificate.py", "tests/test_exact.py"), "the scale's column term alone back to |c_j|"),
    M("certificate-margin", "ftik/solvers/dual_newton_core.py", "CERTIFICATE_MARGIN = 1e-12", "CERTIFICATE_MARGIN = -1e-12",
      ("tests/test_certificate.py",), "a negative margin: rounding certifies"),
    M("scale-rows", "ftik/solvers/qpsolvers_backend.py", "        target[i] *= s", "        target[i] *= 2.0 * s",
      ("tests/test_solvers.py",), "the target scaled twice the Jacobian's row"),
    M("residual-bound", "ftik/solvers/_residuals.py", "        if xj - hi[j] > bound:\n            bound = xj - hi[j]",
      "        if xj - hi[j] > bound:\n            bound = hi[j] - xj", ("tests/test_solvers.py",),
      "the upper bound's violation negated"),
    M("accept-tolerance", "ftik/solvers/_residuals.py", "ACCEPT_TOLERANCE = 1e-6", "ACCEPT_TOLERANCE = 1e-4",
      ("tests/test_solvers.py",), "the registry accepts answers 100x further off"),
    # ---- settle and the degraded mode
    M("settle-infeasible", "ftik/solvers/tick/settle.py", "    if shortfall <= tol:\n        return OPTIMAL",
      "    if shortfall <= 100.0 * tol:\n        return OPTIMAL",
      ("tests/test_degraded_aim.py::test_verdict_at_the_feasibility_tolerance", "tests/test_fallback.py"), "infeasibility declared 100x later"),
    M("settle-stretch", "ftik/solvers/tick/settle.py", "    put(state, State.STRETCH, 1.0 if status == INFEASIBLE or status == BLOCKED else 0.0)",
      "    put(state, State.STRETCH, 0.0)",
      ("tests/test_tick.py::test_an_infeasible_stretch_is_the_fallback_alone_and_ends_when_feasible",),
      "an infeasible stretch never starts"),
    M("settle-clip", "ftik/solvers/tick/settle.py", "            u[j] = min(max(x, lo[j]), hi[j])", "            u[j] = x",
      ("tests/test_solvers.py", "tests/test_robustness.py"), "a failed backend's answer not clipped into the box"),
    M("degraded-aim-gain", "ftik/solvers/tick/degraded.py", "            vd[r] = ffw[r] + gain * err[r]", "            vd[r] = ffw[r] - gain * err[r]",
      ("tests/test_degraded_aim.py::test_aim_keeps_a_target_within_the_caps_and_caps_one_beyond",
       "tests/test_beyond_paper.py::test_the_default_degraded_mode_is_smooth_and_bounded"), "the degraded mode's correction pushes away from the target"),
    M("degraded-rate-cross", "ftik/solvers/tick/degraded.py",
      "            gy = az * cx - ax * cz + wz * lx - wx * lz",
      "            gy = ax * cz - az * cx + wz * lx - wx * lz",
      ("tests/test_degraded_singular.py::test_jacobian_rate_is_pinocchios_on_random_trees",
       "tests/test_degraded_singular.py::test_jacobian_rate_with_prismatic_joints"),
      "the Jacobian rate's cross product (axes sum x column) sign in one row"),
    M("degraded-rate-sum", "ftik/solvers/tick/degraded.py", "    for j in range(n):\n        ax += y[j] * axes[j, 0]",
      "    for j in range(n - 1):\n        ax += y[j] * axes[j, 0]",
      ("tests/test_degraded_singular.py::test_jacobian_rate_is_pinocchios_on_random_trees",
       "tests/test_degraded_singular.py::test_jacobian_rate_with_prismatic_joints"),
      "the Jacobian rate's axis sum (k <= j, taken down from the total) misses the last joint (range(n - 1))"),
    M("degraded-leaves-sign", "ftik/solvers/tick/degraded.py", "    return s * e > 0.0", "    return s * e < 0.0",
      ("tests/test_degraded_singular.py::test_a_stretched_arm_leaves_its_singular_pose_inward_only",),
      "approaching a singular pose taken for leaving it (the damping undone towards the singularity)"),
    M("degraded-undamp-scale", "ftik/solvers/tick/degraded.py", "                comp[a] += (mu / lam[i]) * d * w[a, i]",
      "                comp[a] += (mu / (lam[i] + mu)) * d * w[a, i]",
      ("tests/test_degraded_singular.py::test_undamping_scales_the_leaving_directions_only",),
      "the step's undamping scales by mu / (sigma^2 + mu), not mu / sigma^2: a stretched arm still creeps out"),
    M("robot-window-jerk", "ftik/solvers/tick/stages.py", "        dj[j] = qddd[j] * dt * dt", "        dj[j] = qddd[j] * dt",
      ("tests/test_smoothness.py",), "the jerk window 1/dt wider"),
    M("recover-free", "ftik/solvers/tick/stages.py", "            if abs(acc) > 0.5 * qdd[j] * dt or", "            if abs(acc) > 50.0 * qdd[j] * dt or",
      ("tests/test_smoothness.py",), "the recovery phase ends while the windows still bind"),
    # ---- the tick's kinematics
    M("task-secant", "ftik/solvers/tick/stages.py", "            target[r] = (row[r] - pos[r]) / dt", "            target[r] = (row[3 + r] - pos[r]) / dt",
      ("tests/test_tick.py", "tests/test_simulate.py"), "aimed at the current target instead of the next"),
    M("task-cross", "ftik/solvers/tick/stages.py", "        jac[1, j] = jac6t[j, 1] - (pos[2] * wx - pos[0] * wz)",
      "        jac[1, j] = jac6t[j, 1] + (pos[2] * wx - pos[0] * wz)", ("tests/test_tick.py", "tests/test_branches.py"),
      "the position Jacobian's cross product sign in one row"),
    M("task-chain", "ftik/solvers/tick/stages.py", "        if chain[j] == 0.0:", "        if chain[j] == 2.0:",
      ("tests/test_branches.py",), "joints off the end effector's chain move it"),
    M("finish-weak", "ftik/solvers/tick/stages.py", "            cmd[j] = u[j] / eff[j] if eff[j] > 0.0 else 0.0", "            cmd[j] = u[j] * eff[j] if eff[j] > 0.0 else 0.0",
      ("tests/test_beyond_paper.py", "tests/test_paths_faults.py"), "a weakened joint's command not divided by its effectiveness"),
    M("shift-target", "ftik/solvers/tick/stages.py", "        target[r] = target[r] + acc", "        target[r] = target[r] - acc",
      ("tests/test_beyond_paper.py",), "the repetitive-motion shift of the target's sign"),
    # ---- the observer
    M("observer-threshold", "ftik/observer/kernels.py", "        if ex and s < p.fault_threshold:", "        if ex and s <= p.healthy_threshold:",
      ("tests/test_observer_kernels.py",), "a faulty reading below the healthy threshold"),
    M("observer-confirm", "ftik/observer/kernels.py", "cur == Code.FAULTY or cand_run[i] < p.confirm:", "cur == Code.FAULTY or cand_run[i] < p.confirm - 1:",
      ("tests/test_observer_kernels.py",), "a verdict confirmed one tick early"),
    M("observer-clip", "ftik/observer/kernels.py", "    return m if (m <= hi or m != m) else hi", "    return m if (m <= hi or m != m) else lo",
      ("tests/test_observer_kernels.py",), "the observer's clip to the low bound from above"),
    # ---- the plant
    M("plant-hold", "ftik/plant.py", "        q_next[i] = q[i] + dt * a", "        q_next[i] = q[i] + dt * applied[i]",
      ("tests/test_plant.py",), "the hold ignores the faults' effectiveness"),
    M("plant-delay", "ftik/plant.py", "        head[0] = (h + 1) % p.delay_ticks", "        head[0] = h % p.delay_ticks",
      ("tests/test_plant.py",), "the delay line never advances"),
    M("plant-lag", "ftik/plant.py", "            applied[i] = c + (v0 - c) * p.lag_mean", "            applied[i] = c + (v0 - c) * p.lag_keep",
      ("tests/test_plant.py",), "the lag's tick mean taken at the tick's end"),
    # ---- metrics
    M("metrics-max-first", "ftik/trajectory.py", "            max_position_error_m=float(err.max()),",
      "            max_position_error_m=float(err[1:].max()),", ("tests/test_metrics.py",), "the max error skips tick 0"),
    M("metrics-rms", "ftik/trajectory.py", "            rms_position_error_m=float(np.sqrt(np.mean(err**2))),",
      "            rms_position_error_m=float(np.sqrt(np.mean(err[:-1] ** 2))),", ("tests/test_metrics.py",),
      "the rms error drops the last tick"),
    M("metrics-acc", "ftik/trajectory.py", "        acc[1:] = np.diff(cmd, axis=0) / step[:, None]", "        acc[1:-1] = np.diff(cmd, axis=0)[:-1] / step[:-1, None]",
      ("tests/test_metrics.py", "tests/test_smoothness.py"), "the last acceleration sample dropped"),
    M("metrics-flip", "ftik/trajectory.py", "        flip[2:] = (np.sign(acc[2:]) * np.sign(acc[1:-1]) < 0) & big[2:] & big[1:-1]",
      "        flip[2:] = (np.sign(acc[2:]) * np.sign(acc[1:-1]) < 0) & big[2:]", ("tests/test_metrics.py", "tests/test_smoothness.py"),
      "a flip needs only one side above the threshold"),
    # ---- the command line
    M("cli-rms-row", "ftik/tools/cli.py", """    table.add_row("rms EE error", f"{s['rms_position_error_m']:.3e} m")""",
      """    table.add_row("rms EE error", f"{s['max_position_error_m']:.3e} m")""", ("tests/test_cli.py::test_run_writes_what_the_library_computes",),
      "the table prints the max error in the rms row"),
    M("cli-infeasible-row", "ftik/tools/cli.py", """f"{s['fallback_ticks']} of {s['ticks']} ({unreachable}{blocked})\"""",
      """f"{s['failed_ticks']} of {s['ticks']} ({unreachable}{blocked})\"""", ("tests/test_cli.py::test_run_writes_what_the_library_computes",),
      "the infeasible-ticks row counts the failed ticks"),
    M("cli-compact", "ftik/tools/cli.py", "    if 1e-2 <= abs(value) < 1e3:\n        return f\"{value:.3g}\"",
      "    if 1e-2 <= abs(value) < 1e3:\n        return f\"{value:.2g}\"", ("tests/test_cli.py::test_compact_figures_of_the_per_joint_table",),
      "per-joint figures printed with two digits, not three"),
]


def check(mutant: Mutant, root: Path) -> str | None:
    """``None`` if the mutant applies to ``root`` (its snippet occurs exactly once), else why not."""
    path = root / mutant.file
    if not path.is_file():
        return f"{mutant.file} not found"
    count = path.read_text().count(mutant.original)
    return None if count == 1 else f"snippet found {count} times in {mutant.file}"


def copy_repo(dest: Path) -> None:
    """The repository's sources, tests and numba cache (no git, no virtual environments)."""
    def ignore(folder: str, names: list[str]) -> set[str]:
        return {n for n in names if n in {".git", ".venv", "ftik-out", "docs", "build", "dist", ".mypy_cache",
                                          ".ruff_cache", ".pytest_cache"} or n.endswith(".pyc")}  # fmt: skip

    for part in ("ftik", "tests", "benchmarks", "robots"):
        shutil.copytree(ROOT / part, dest / part, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dest / name)
    cache = os.environ.get("NUMBA_CACHE_DIR")
    if cache:  # numba's cache of this checkout kept there: into the copy's own in-tree cache
        for folder in [ROOT / "ftik", *sorted(p for p in (ROOT / "ftik").rglob("*") if p.is_dir())]:
            kept = Path(cache) / f"{folder.name}_{hashlib.sha1(str(folder).encode()).hexdigest()}"
            if kept.is_dir():
                shutil.copytree(kept, dest / folder.relative_to(ROOT) / "__pycache__", dirs_exist_ok=True)


def run(mutant: Mutant, root: Path, timeout: float) -> tuple[str, float, str]:
    """``(outcome, seconds, last lines)`` of one mutant in the copy at ``root``."""
    why = check(mutant, root)
    if why is not None:
        return "STALE", 0.0, why
    path = root / mutant.file
    original = path.read_text()
    path.write_text(original.replace(mutant.original, mutant.replacement, 1))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # the copy's in-tree cache
    env["PYTHONPATH"] = str(root)
    t0 = time.perf_counter()
    try:
        res = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *mutant.tests],
                             cwd=root, env=env, capture_output=True, text=True, timeout=timeout)  # fmt: skip
        outcome = "killed" if res.returncode not in (0, 5) else ("survived" if res.returncode == 0 else "error")
        tail = "\n".join((res.stdout + res.stderr).strip().splitlines()[-3:])
    except subprocess.TimeoutExpired:
        outcome, tail = "killed", f"timed out after {timeout:g} s"  # a mutant that hangs the tests is caught
    finally:
        path.write_text(original)
    return outcome, time.perf_counter() - t0, tail


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", default=None, help="comma-separated mutant names")
    p.add_argument("--list", action="store_true", help="list the mutants and whether their snippets apply")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds per mutant before it counts as killed")
    p.add_argument("--json", default=None, help="also write the results here")
    args = p.parse_args(argv)
    chosen = MUTANTS if args.only is None else [m for m in MUTANTS if m.name in args.only.split(",")]
    names = [m.name for m in MUTANTS]
    assert len(set(names)) == len(names), "mutant names must be unique"
    if args.list:
        for m in chosen:
            print(f"{m.name:22s} {check(m, ROOT) or 'ok':40s} {m.file}: {m.why}")
        return 0
    results = []
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so the copy below is removed
    with tempfile.TemporaryDirectory(prefix="ftik-mutants-") as tmp:
        root = Path(tmp)
        copy_repo(root)
        for k, m in enumerate(chosen, 1):
            outcome, seconds, tail = run(m, root, args.timeout)
            results.append({"name": m.name, "file": m.file, "outcome": outcome, "seconds": round(seconds, 1),
                            "why": m.why, "tests": list(m.tests), "tail": tail})  # fmt: skip
            print(f"[{k}/{len(chosen)}] {outcome:8s} {seconds:6.0f} s  {m.name}: {m.why}", flush=True)
            if outcome in ("survived", "error", "STALE"):
                print("    " + tail.replace("\n", "\n    "), flush=True)
    counted = [r for r in results if r["outcome"] in ("killed", "survived")]
    killed = sum(r["outcome"] == "killed" for r in counted)
    stale = sum(r["outcome"] == "STALE" for r in results)
    errors = sum(r["outcome"] == "error" for r in results)
    score = killed / len(counted) if counted else float("nan")
    print(f"killed {killed} of {len(counted)} ({100 * score:.0f} %); {stale} stale, {errors} errors "
          f"(python benchmarks/mutants.py{'' if args.only is None else ' --only ' + args.only})")  # fmt: skip
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"killed": killed, "counted": len(counted), "stale": stale,
                                               "errors": errors, "results": results}, indent=2) + "\n")  # fmt: skip
    return 0 if not stale and not errors else 1


if __name__ == "__main__":
    sys.exit(main())
