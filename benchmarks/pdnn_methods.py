"""PDNN variants side by side: steps and solve time on the paper circle and the generator sets.

For each variant (``--methods``, default both: the preconditioned default and the paper's plain
Euler network) and each problem set, in one process:

* ``paper-circle``: the QPs of ``ftik.tools.bench.record_problems("paper-circle", duration=...)``
  (closed loop with ``exact``, 1 kHz), solved in order by one warm :class:`ftik.Solver` per
  variant, as a controller would call it;
* ``random`` / ``hard``: ``tests/qp_problems.random_iiwa_qps()`` (150) and ``hard_iiwa_qps()``
  (300), each solved cold (``Solver.reset()`` before every problem) and judged by
  ``check_answer(qp, sol.x, reference_optimum(qp))`` (docs/design.md, metrics).

Printed per set and variant: steps (median, p99, max), solve time of exactly ``solver.solve(qp)``
with ``time.perf_counter_ns`` (median, p99, max) [µs], the p99/median ratio, the count of
answers that are not "optimal" or fail the §7 check (``bad``; ``bad*`` against the best
candidate that meets ``J u = v`` to rounding, since ``reference_optimum`` may pick one that buys
a lower ``|u|^2`` with up to 1e-9 of residual) and of runs over 5000 steps. The
variants take turns on every problem, so that load from other processes on the machine hits them alike; medians and
ratios measured in this one process are what to compare, absolute µs are machine-dependent.

Run: ``python benchmarks/pdnn_methods.py [--duration 30] [--methods newton,euler] [--sets circle,random,hard]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

import ftik

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from qp_problems import check_answer, hard_iiwa_qps, random_iiwa_qps, reference_optimum  # noqa: E402
from test_pdnn import exact_residual_reference  # noqa: E402


def make_solver(method: str) -> ftik.Solver:
    """``Solver("pdnn")`` with the variant ``method`` (``"default"``: no option passed)."""
    return ftik.Solver("pdnn") if method == "default" else ftik.Solver("pdnn", method=method)


def run_set(
    methods: list[str],
    qps: list[ftik.FaultSetQP],
    warm: bool,
    refs: list[np.ndarray] | None,
    strict_refs: list[np.ndarray] | None = None,
) -> dict[str, dict[str, np.ndarray | int]]:
    """Solve ``qps`` with one solver per method, taking turns on each problem.

    Args:
        methods: Variant names. qps: The problems, in order.
        warm: Keep warm state along the sequence (controller use) or reset before each problem.
        refs: Reference optima for the §7 check, or ``None`` to count only non-"optimal" statuses.
        strict_refs: Exact-residual references (``tests/test_pdnn.exact_residual_reference``):
            ``bad_strict`` counts the answers that fail the §7 check against them.

    Returns:
        Per method: ``steps`` (T,), ``ns`` (T,) wall time of ``solve``, ``bad``, ``bad_strict``.
    """
    solvers = {m: make_solver(m) for m in methods}
    for s in solvers.values():  # compile / cache load and first-call costs out of the timings
        s.solve(qps[0])
        s.reset()
    steps = {m: np.zeros(len(qps), dtype=np.int64) for m in methods}
    ns = {m: np.zeros(len(qps), dtype=np.int64) for m in methods}
    bad = dict.fromkeys(methods, 0)
    bad_strict = dict.fromkeys(methods, 0)
    for i, qp in enumerate(qps):
        for m, s in solvers.items():
            if not warm:
                s.reset()
            t0 = time.perf_counter_ns()
            sol = s.solve(qp)
            ns[m][i] = time.perf_counter_ns() - t0
            steps[m][i] = sol.iterations or 0
            failed = sol.status != "optimal"
            wrong = failed or (refs is not None and check_answer(qp, sol.x, refs[i]) is not None)
            bad[m] += int(wrong)
            strict = failed or (strict_refs is not None and check_answer(qp, sol.x, strict_refs[i]) is not None)
            bad_strict[m] += int(strict)
    return {m: {"steps": steps[m], "ns": ns[m], "bad": bad[m], "bad_strict": bad_strict[m]} for m in methods}


def report(name: str, res: dict[str, dict[str, np.ndarray | int]]) -> None:
    """One line per method: steps and solve-time quantiles, failures."""
    base = None
    print(f"\n{name}")
    print(f"  {'method':8s} {'steps med':>9s} {'p99':>6s} {'max':>7s} | {'µs med':>7s} {'p99':>7s} {'max':>8s} "
          f"{'p99/med':>7s} {'med/first':>9s} | {'>5000':>5s} {'bad':>5s} {'bad*':>5s} of N")
    for m, r in res.items():
        steps, us = np.asarray(r["steps"]), np.asarray(r["ns"]) / 1e3
        med = float(np.median(us))
        base = med if base is None else base
        print(f"  {m:8s} {np.median(steps):9.0f} {np.percentile(steps, 99):6.0f} {steps.max():7d} | "
              f"{med:7.2f} {np.percentile(us, 99):7.2f} {us.max():8.1f} {np.percentile(us, 99) / med:7.2f} "
              f"{med / base:9.2f} | {int(np.sum(steps > 5000)):5d} {r['bad']:5d} {r['bad_strict']:5d} of {len(steps)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=30.0, help="seconds of the paper circle (1 kHz)")
    ap.add_argument("--methods", default="newton,euler", help="comma-separated; 'default' passes no option")
    ap.add_argument("--sets", default="circle,random,hard")
    args = ap.parse_args()
    methods = args.methods.split(",")
    sets = args.sets.split(",")
    from ftik.solvers.pdnn_backend import warmup

    t = time.perf_counter()
    warmup()
    print(f"numba compile / cache load: {time.perf_counter() - t:.2f} s")
    if "circle" in sets:
        from ftik.tools.bench import record_problems

        t = time.perf_counter()
        rec = record_problems("paper-circle", duration=args.duration)
        print(f"paper-circle: {len(rec)} QPs recorded in {time.perf_counter() - t:.1f} s "
              f"({int(rec.feasible.sum())} feasible)")
        report(f"paper-circle, {len(rec)} QPs, one warm Solver per method (1 kHz sequence)",
               run_set(methods, rec.qps, warm=True, refs=None))
    for label, gen in (("random", random_iiwa_qps), ("hard", hard_iiwa_qps)):
        if label not in sets:
            continue
        qps = gen()
        refs = [reference_optimum(qp) for qp in qps]
        strict = [exact_residual_reference(qp) for qp in qps]
        report(f"{label}_iiwa_qps, {len(qps)} QPs, cold (reset before each); bad = not optimal or fails the check "
               "against reference_optimum, bad* = against the exact-residual reference",
               run_set(methods, qps, warm=False, refs=refs, strict_refs=strict))


if __name__ == "__main__":
    main()
