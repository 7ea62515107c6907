"""The two dual-Newton kernels, today's against a git revision's, in one process.

``exact``'s :func:`ftik.solvers.exact.dual_newton_kernel` and pdnn's preconditioned
:func:`ftik.solvers.pdnn.pdnn_solve_kernel` (default options: ``exact`` tol 1e-13, cap 100;
pdnn ``k = 1``, tol 1e-10, cap 200, certificate on), each called from an njit loop (what a
compiled tick pays: no Python dispatch). With ``--before REV`` the same kernels are also loaded
from ``ftik/solvers/exact.py`` and ``ftik/solvers/pdnn.py`` as they were at revision ``REV``
(private modules; their relative imports resolve to today's package, so ``REV`` must predate
the split of ``pdnn.py`` and import against today's modules: ``ca20427``, whose kernels are
those of the release before), and every variant takes its turn on every problem, so that load
from other processes hits them alike.

Problem sets:

* ``circle``: the QPs of ``ftik.tools.bench.record_problems("paper-circle", duration=...)``
  (closed loop with ``exact``, 1 kHz), solved in order, warm-started from the previous
  problem's multiplier (kept on ``optimal``, zeroed otherwise), as a tick does;
* ``lock``: the same for ``circle-joint4-lock`` (more than half of its ticks infeasible);
* ``random`` / ``hard``: ``tests/qp_problems.random_iiwa_qps()`` (150) and ``hard_iiwa_qps()``
  (300), cold;
* ``hard-frame``: ``hard_iiwa_qps(frame_jacobian=True)`` (the same draws with the Jacobian of
  ``computeFrameJacobian``, a 2e-16 difference), cold: the set on which ``exact`` used to stall
  on problem 267.

Per problem the solve is repeated ``--reps`` times inside one njit call from the same
starting multiplier, and the per-solve time is that call's wall time / reps [µs]. Printed per
set and variant: codes (counts), iterations (median, p99, max), per-solve time (median, p99).

Run: ``python benchmarks/dual_newton_core.py [--before ca20427] [--duration 3] [--reps 20]
[--sets circle,lock,random,hard,hard-frame]``
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import pathlib
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from types import ModuleType

import numba as nb
import numpy as np

import ftik

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
import qp_problems  # noqa: E402

Problem = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def load_revision(rev: str) -> tuple[ModuleType, ModuleType]:
    """``(exact, pdnn)`` modules of git revision ``rev``, loaded as private modules of
    ``ftik.solvers`` (``_before_exact``, ``_before_pdnn``)."""
    root = pathlib.Path(__file__).resolve().parents[1]
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="ftik_core_before_"))
    mods = []
    for name in ("exact", "pdnn"):
        text = subprocess.run(["git", "-C", str(root), "show", f"{rev}:ftik/solvers/{name}.py"],
                              check=True, capture_output=True, text=True).stdout
        path = tmp / f"_before_{name}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(f"ftik.solvers._before_{name}", path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        mods.append(mod)
    return mods[0], mods[1]


def exact_runner(kernel: Callable[..., tuple[int, int]]) -> Callable[..., tuple[int, int]]:
    """An njit ``run(jac, v, lo, hi, lam, u, reps) -> (code, iterations)``: ``reps`` solves by
    ``kernel`` (exact's signature) from the multiplier ``lam`` holds on entry; ``lam`` and ``u``
    hold the last solve's answer."""

    @nb.njit(nogil=True)
    def run(jac, v, lo, hi, lam, u, reps):  # type: ignore[no-untyped-def]  # pragma: no cover
        lam0 = lam.copy()
        code, it = 0, 0
        for _ in range(reps):
            lam[:] = lam0
            code, it = kernel(jac, v, lo, hi, lam, u, 1e-13, 100)
        return code, it

    return run


def pdnn_runner(kernel: Callable[..., tuple[int, int, float, float, bool]]) -> Callable[..., tuple[int, int]]:
    """As :func:`exact_runner` for pdnn's preconditioned kernel (default options); the code is
    mapped to exact's (0 optimal, 1 infeasible, 2 cap, 3 diverged)."""

    @nb.njit(nogil=True)
    def run(jac, v, lo, hi, lam, u, reps):  # type: ignore[no-untyped-def]  # pragma: no cover
        lam0 = lam.copy()
        code, steps = 0, 0
        for _ in range(reps):
            lam[:] = lam0
            code, steps, _, _, _ = kernel(jac, v, lo, hi, u, lam, 1.0, 1e-10, 200, True)
        return (0, 2, 3, 1)[code], steps

    return run


def as_problems(qps: list[ftik.FaultSetQP]) -> list[Problem]:
    return [(q.jacobian, q.target_velocity, q.lower, q.upper) for q in qps]


def problem_set(name: str, duration: float) -> tuple[list[Problem], bool]:
    """The problems of set ``name`` and whether they are solved warm, in order."""
    if name in ("circle", "lock"):
        from ftik.tools.bench import record_problems

        rec = record_problems("paper-circle" if name == "circle" else "circle-joint4-lock", duration=duration)
        return as_problems(rec.qps), True
    if name == "random":
        return as_problems(qp_problems.random_iiwa_qps()), False
    if name == "hard":
        return as_problems(qp_problems.hard_iiwa_qps()), False
    if name == "hard-frame":
        return as_problems(qp_problems.hard_iiwa_qps(frame_jacobian=True)), False
    raise SystemExit(f"unknown set {name!r}")


def run_set(runners: dict[str, Callable[..., tuple[int, int]]], probs: list[Problem], warm: bool,
            reps: int) -> dict[str, dict[str, np.ndarray]]:
    """Every runner on every problem, taking turns; per runner ``code``, ``it`` and ``us``."""
    m, n = probs[0][0].shape
    res = {k: {"code": np.zeros(len(probs), np.int64), "it": np.zeros(len(probs), np.int64),
               "us": np.zeros(len(probs))} for k in runners}
    lams = {k: np.zeros(m) for k in runners}
    u = np.zeros(n)
    for run in runners.values():  # compile / cache load outside the timings
        run(*probs[0], np.zeros(m), u, 1)
    for i, prob in enumerate(probs):
        for name, run in runners.items():
            lam = lams[name]
            if not warm or lam.shape != (prob[0].shape[0],):
                lam = lams[name] = np.zeros(prob[0].shape[0])
            t0 = time.perf_counter_ns()
            code, it = run(*prob, lam, u, reps)
            res[name]["us"][i] = (time.perf_counter_ns() - t0) * 1e-3 / reps
            res[name]["code"][i], res[name]["it"][i] = code, it
            if code != 0:
                lam[:] = 0.0
    return res


def report(label: str, res: dict[str, dict[str, np.ndarray]]) -> None:
    print(f"\n{label}")
    print(f"  {'kernel':22s} {'optimal':>7s} {'infeas':>6s} {'cap':>4s} {'fail':>4s} | "
          f"{'it med':>6s} {'p99':>5s} {'max':>4s} | {'µs med':>7s} {'p99':>7s}")
    for name, r in res.items():
        c, it, us = r["code"], r["it"], r["us"]
        counts = [int(np.sum(c == k)) for k in range(4)]
        print(f"  {name:22s} {counts[0]:7d} {counts[1]:6d} {counts[2]:4d} {counts[3]:4d} | {np.median(it):6.0f} "
              f"{np.percentile(it, 99):5.0f} {it.max():4d} | {np.median(us):7.3f} {np.percentile(us, 99):7.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", default=None, help="git revision whose kernels to time too")
    ap.add_argument("--duration", type=float, default=3.0, help="seconds of each closed-loop recording")
    ap.add_argument("--reps", type=int, default=20, help="solves per problem and timing")
    ap.add_argument("--sets", default="circle,lock,random,hard,hard-frame")
    args = ap.parse_args()
    from ftik.solvers import exact, pdnn

    runners = {"exact": exact_runner(exact.dual_newton_kernel), "pdnn": pdnn_runner(pdnn.pdnn_solve_kernel)}
    if args.before:
        old_exact, old_pdnn = load_revision(args.before)
        runners = {
            f"exact @{args.before}": exact_runner(old_exact.dual_newton_kernel), "exact": runners["exact"],
            f"pdnn @{args.before}": pdnn_runner(old_pdnn.pdnn_solve_kernel), "pdnn": runners["pdnn"],
        }
    for name in args.sets.split(","):
        probs, warm = problem_set(name, args.duration)
        label = f"{name}: {len(probs)} QPs, {'warm, in order' if warm else 'cold'}; codes 0 optimal, 1 infeasible, " \
                "2 cap, 3 failed; time per solve in an njit loop"
        report(label, run_set(runners, probs, warm, args.reps))


if __name__ == "__main__":
    main()
