"""Adapter overhead: ``Solver(name).solve(qp)`` against the library's bare call (docs/design.md, metrics).

Records the paper-circle QPs once (closed loop with ``exact``), then for every pair (ftik
backend, bare call from :data:`ftik.tools.bench.bare.FTIK_TO_BARE`) replays them through both in
the same process, interleaved tick by tick (the order alternates every tick so neither side
always runs with a warmer cache), after one untimed warm-up pass. Prints median / p99 / max
[µs] of each and the ratio of medians, and the largest difference between the two answers.

    PYTHONPATH=. python benchmarks/adapter_overhead.py [--duration 3] [--passes 2] [name | name=bare ...]

Measured 2026-12-16 (2 shared cores, load average ~5, so p99/max are scheduler noise; medians
[µs] of 9003 interleaved pairs, ``--passes 3``), ratio ftik / bare:

=============== ========== ===== ===== ============================= ===========
ftik backend    bare call  ftik  bare  after (issue 12 adapters)     before
=============== ========== ===== ===== ============================= ===========
daqp-native     daqp.solve 14.0  16.4  0.85                          3.66
daqp-native     daqp.Model 12.7   9.3  1.36                          5.51
quadprog-native quadprog   20.9  17.7  1.18 (before: ``quadprog``)   5.50
proxqp-native   proxqp     30.6  26.9  1.14                          3.57
osqp-native     osqp       67.7  65.7  1.03 (before: ``osqp``)       13.3
clarabel-native clarabel   53.7  56.2  0.96 (before: ``clarabel``)   19.0
=============== ========== ===== ===== ============================= ===========

The bare calls pass the full QP (a lock as ``lo = hi``); ftik's adapters solve the reduced one,
which is why some ratios fall below 1.

``proxqp-native`` since the hostile-input work (issue 14), measured 2026-12-16 on the same 2
shared cores (load average 2.4-4, another session running), ``--duration 3 --passes 2`` (6002
interleaved pairs), medians / p99 [µs]:

=================== ===================== ============== ============== =====
proxqp-native       bare call             ftik           bare           ratio
=================== ===================== ============== ============== =====
numpy row scaling   ``proxqp``            63.3 / 175     27.4 / 68      2.31
numpy row scaling   ``proxqp-bounded``    64.8 / 952     33.5 / 73      1.94
compiled scale_rows ``proxqp``            37.5 / 75      26.9 / 55      1.39
compiled scale_rows ``proxqp-bounded``    37.5 / 96      31.9 / 69      1.18
=================== ===================== ============== ============== =====

The 2.3x was not ProxQP's work: the power-of-two row scaling (ten small numpy operations on a
3 x 6 array, ~17 µs a tick on this machine, more than the ``update`` + ``solve`` glue) now runs
as one compiled call (:func:`ftik.solvers.qpsolvers_backend.scale_rows`, bitwise the same
scaled QP). What remains against ``proxqp`` is mostly one ProxQP iteration: the adapter runs
with the preconditioner off (on, the hostile set's worst solve took 0.6-0.8 s), 3.0 iterations a
tick on the paper circle against the bare call's 2.0-2.25 with ProxQP's default Ruiz
equilibration. ``proxqp-bounded`` is the bare call with the adapter's settings (preconditioner
off; both pass ``max_iter_in = 50``), so its ratio is glue only: the locked-joint elimination,
the scaling, the answer check and the :class:`ftik.Solution`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import ftik
from ftik.tools.bench import record_problems
from ftik.tools.bench.bare import BARE_CALLS, FTIK_TO_BARE

DEFAULT = [
    "daqp-native",
    "quadprog-native",
    "proxqp-native",
    "proxqp-native=proxqp-bounded",
    "osqp-native",
    "clarabel-native",
    "daqp",
    "quadprog",
]


def compare(name: str, bare_name: str, qps: list[ftik.FaultSetQP], passes: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Times [s] of ftik's and the bare call per tick (all passes), and max |x_ftik - x_bare|."""
    solver = ftik.Solver(name)
    bare = BARE_CALLS[bare_name]()
    for qp in qps:  # warm-up: JIT, caches, solver workspaces
        solver.solve(qp)
        bare(qp)
    t_ftik, t_bare, diff = [], [], 0.0
    clock = time.perf_counter
    for p in range(passes):
        for k, qp in enumerate(qps):
            if (k + p) % 2 == 0:
                t0 = clock()
                sol = solver.solve(qp)
                t1 = clock()
                x = bare(qp)
                t2 = clock()
                t_ftik.append(t1 - t0)
                t_bare.append(t2 - t1)
            else:
                t0 = clock()
                x = bare(qp)
                t1 = clock()
                sol = solver.solve(qp)
                t2 = clock()
                t_bare.append(t1 - t0)
                t_ftik.append(t2 - t1)
            diff = max(diff, float(np.max(np.abs(sol.x - x))))
    return np.array(t_ftik), np.array(t_bare), diff


def stats(t: np.ndarray) -> str:
    """``median / p99 / max`` in µs."""
    us = t * 1e6
    return f"{np.median(us):7.2f} {np.percentile(us, 99):7.2f} {us.max():8.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "names", nargs="*", default=None, help="ftik backends, or backend=bare pairs (default: the native ones)"
    )
    parser.add_argument("--duration", type=float, default=3.0, help="paper-circle seconds to record")
    parser.add_argument("--passes", type=int, default=2, help="timed passes over the recording")
    args = parser.parse_args()
    pairs = [(*item.split("="),) if "=" in item else (item, FTIK_TO_BARE[item]) for item in args.names or DEFAULT]
    pairs = [(n, b) for n, b in pairs if n in ftik.available_solvers()]
    rec = record_problems("paper-circle", duration=args.duration)
    print(f"paper-circle, {len(rec)} QPs x {args.passes} passes; times in µs (median p99 max)")
    head = f"{'ftik: med  p99   max':>26s} {'bare: med  p99   max':>26s}"
    print(f"{'ftik backend':16s} {'bare call':11s} {head}  ratio  max|dx|")
    for name, bare_name in pairs:
        t_f, t_b, diff = compare(name, bare_name, rec.qps, args.passes)
        ratio = float(np.median(t_f) / np.median(t_b))
        print(f"{name:16s} {bare_name:11s} {stats(t_f):>26s} {stats(t_b):>26s}  {ratio:5.2f}  {diff:.1e}")


if __name__ == "__main__":
    main()
