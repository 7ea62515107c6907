"""Per-tick solve time of the PDNN backend beside the QP backends, on one sequence of QPs (6).

The sequence comes from a closed-loop run of the paper circle (docs/design.md, scenarios: iiwa, theta0, radius
0.2 m, one CCW turn in 30 s; joint 7 locked at 0 s, joint 3 at 5 s, joint 5 at 10 s) with the
exact solver, 1 kHz, ``v = dr_d/dt + Kp (r_d - r)`` (Kp = 20 s^-1) and the box of
:func:`ftik.velocity_bounds` (beta = 2 s^-1). Every backend then solves the same QPs in order with
one :class:`ftik.Solver` each (so warm starts are what a controller gets), each backend in its
own pass (``--interleave``: taking turns on every QP), each call timed with
``time.perf_counter_ns`` around exactly ``solver.solve(qp)``. ``pdnn`` is the default
(preconditioned, ``method="newton"``) network, ``pdnn:euler`` the paper's plain Euler network
(``Solver("pdnn", method="euler")``). ``pdnn .run`` is the default backend alone (without the
registry's per-call residual checks); ``pdnn kernel`` / ``euler kernel`` the bare numba loops,
timed the same way around ``pdnn_solve_kernel(...)`` / ``pdnn_kernel(...)`` (warm state carried by
hand).

numba compile time is reported apart: a fresh interpreter with an empty ``NUMBA_CACHE_DIR``
(true compile) and the in-process first call (a cache load when the cache is warm).

Run: ``python benchmarks/pdnn_tick.py [--ticks 30000] [--solvers exact,daqp,...]``
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import ftik
from ftik.solvers.pdnn import pdnn_kernel, pdnn_solve_kernel
from ftik.solvers.pdnn_backend import PdnnBackend, warmup

THETA0 = 1.5 * np.array([np.pi / 8, np.pi / 6, 0.0, -np.pi / 3, 0.0, -np.pi / 8, np.pi / 6])
FAULTS = {2: 5.0, 4: 10.0, 6: 0.0}
SOLVERS = ["exact", "pdnn", "pdnn:euler", "daqp", "daqp-native", "quadprog", "osqp"]


def make_solver(name: str) -> ftik.Solver:
    """``ftik.Solver(name)``; ``"pdnn:euler"`` is the pdnn backend with ``method="euler"``."""
    return ftik.Solver("pdnn", method="euler") if name == "pdnn:euler" else ftik.Solver(name)


def circle_sequence(ticks: int, dt: float = 1e-3, kp: float = 20.0) -> list[ftik.FaultSetQP]:
    """QPs of a closed-loop circle run solved with ``exact`` (first ``ticks`` ticks)."""
    robot = ftik.load_robot("iiwa7")
    r0 = robot.position(THETA0)
    centre = r0 - np.array([0.2, 0.0, 0.0])
    w = 2.0 * math.pi / 30.0
    solver = ftik.Solver("exact")
    q = THETA0.copy()
    out = []
    for i in range(ticks):
        t = i * dt
        rd = centre + 0.2 * np.array([math.cos(w * t), math.sin(w * t), 0.0])
        vd = 0.2 * w * np.array([-math.sin(w * t), math.cos(w * t), 0.0])
        r, jac = robot.kinematics(q)
        locked = [j for j, tf in FAULTS.items() if t >= tf - 1e-9]
        qp = ftik.build_qp(robot, q, vd + kp * (rd - r), locked, beta=2.0, jacobian=jac)
        out.append(qp)
        q = q + dt * solver.solve(qp).x
    return out


def time_solvers(
    names: list[str], qps: list[ftik.FaultSetQP], interleave: bool = False
) -> dict[str, tuple[np.ndarray, np.ndarray, list, list]]:
    """Per-call wall and CPU times [ns], solutions and statuses of one warm Solver per backend.

    By default each backend runs the whole sequence in its own pass (as in a controller that calls
    one solver: warm caches). With ``interleave`` the backends take turns on each QP, so that a
    change of machine load during the run hits them alike (caches are then colder for all).
    """
    solvers = {name: make_solver(name) for name in names}
    for solver in solvers.values():
        solver.solve(qps[0])  # import / first-call costs out of the timings
        solver.reset()
    times = {name: np.empty(len(qps), dtype=np.int64) for name in names}
    cpu = {name: np.empty(len(qps), dtype=np.int64) for name in names}
    xs: dict[str, list[np.ndarray]] = {name: [] for name in names}
    statuses: dict[str, list[str]] = {name: [] for name in names}
    order = ([(i, name) for i in range(len(qps)) for name in names] if interleave
             else [(i, name) for name in names for i in range(len(qps))])
    for i, name in order:
        qp, solver = qps[i], solvers[name]
        c0 = time.process_time_ns()
        t0 = time.perf_counter_ns()
        sol = solver.solve(qp)
        t1 = time.perf_counter_ns()
        cpu[name][i] = time.process_time_ns() - c0
        times[name][i] = t1 - t0
        xs[name].append(sol.x)
        statuses[name].append(sol.status)
    return {name: (times[name], cpu[name], xs[name], statuses[name]) for name in names}


def time_backend_run(qps: list[ftik.FaultSetQP]) -> np.ndarray:
    """Per-call times [ns] of ``PdnnBackend.run`` alone (no registry: residual checks, fallback)."""
    be = PdnnBackend()
    be.run(qps[0])
    be.reset()
    times = np.empty(len(qps), dtype=np.int64)
    for i, qp in enumerate(qps):
        t0 = time.perf_counter_ns()
        be.run(qp)
        times[i] = time.perf_counter_ns() - t0
    return times


def time_newton_kernel(qps: list[ftik.FaultSetQP]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-call wall, CPU times [ns] and step counts of the bare default kernel, warm by hand."""
    be = PdnnBackend()
    tol, k, cap, certify = be.tolerances["kkt_tol"], be.k, be.max_iter, be.detect_infeasible
    m, n = qps[0].m, qps[0].n
    u, lam = np.empty(n), np.zeros(m)
    times = np.empty(len(qps), dtype=np.int64)
    cpu = np.empty(len(qps), dtype=np.int64)
    iters = np.empty(len(qps), dtype=np.int64)
    qp = qps[0]  # compile / load this exact signature before timing
    pdnn_solve_kernel(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, u, lam.copy(), k, tol, cap, certify)
    for i, qp in enumerate(qps):
        c0 = time.process_time_ns()
        t0 = time.perf_counter_ns()
        code, it, _, _, _ = pdnn_solve_kernel(
            qp.jacobian, qp.target_velocity, qp.lower, qp.upper, u, lam, k, tol, cap, certify
        )
        t1 = time.perf_counter_ns()
        cpu[i] = time.process_time_ns() - c0
        times[i] = t1 - t0
        iters[i] = it
        if code != 0:
            lam[:] = 0.0
    return times, cpu, iters


def time_kernel(qps: list[ftik.FaultSetQP]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-call times [ns] and iteration counts of the bare Euler kernel, warm-started by hand."""
    be = PdnnBackend(method="euler")
    tol, k, step, cap = be.tolerances["kkt_tol"], be.k, be.step, be.max_iter
    m, n = qps[0].m, qps[0].n
    u, lam = np.zeros(n), np.zeros(m)
    times = np.empty(len(qps), dtype=np.int64)
    cpu = np.empty(len(qps), dtype=np.int64)
    iters = np.empty(len(qps), dtype=np.int64)
    certify = be.detect_infeasible
    qp = qps[0]  # compile / load this exact signature before timing
    pdnn_kernel(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, u, lam, k, step, tol, cap, certify)
    for i, qp in enumerate(qps):
        c0 = time.process_time_ns()
        t0 = time.perf_counter_ns()
        u_s, _, lam_s, it, _, _, code, _ = pdnn_kernel(
            qp.jacobian, qp.target_velocity, qp.lower, qp.upper, u, lam, k, step, tol, cap, certify
        )
        t1 = time.perf_counter_ns()
        cpu[i] = time.process_time_ns() - c0
        times[i] = t1 - t0
        iters[i] = it
        if code == 0:
            u, lam = u_s, lam_s
        else:
            u, lam = np.zeros(n), np.zeros(m)
    return times, cpu, iters


def cold_compile_seconds() -> float:
    """Compile time of the PDNN kernel in a fresh interpreter with an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        code = "from ftik.solvers.pdnn_backend import warmup; print(warmup())"
        cmd = [sys.executable, "-c", code]
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--ticks", type=int, default=30000, help="QPs in the sequence (1 kHz ticks)")
    ap.add_argument("--solvers", default=",".join(SOLVERS))
    ap.add_argument("--interleave", action="store_true", help="backends take turns on each QP (noisy machines)")
    args = ap.parse_args()

    cold = cold_compile_seconds()
    t = time.perf_counter()
    first = warmup()
    print(f"pdnn numba compile, empty cache (fresh process): {cold:.2f} s; "
          f"first call in this process (cache load): {first:.3f} s ({time.perf_counter() - t:.3f} s)")
    t = time.perf_counter()
    qps = circle_sequence(args.ticks)
    print(f"sequence: {len(qps)} QPs from the closed-loop paper circle ({time.perf_counter() - t:.1f} s)")

    names = args.solvers.split(",")
    if "exact" not in names:
        names.insert(0, "exact")
    results = time_solvers(names, qps, args.interleave)
    ktimes, kcpu, kiters = time_kernel(qps)
    ntimes, ncpu, niters = time_newton_kernel(qps)
    rtimes = time_backend_run(qps)
    ref = results["exact"][2]

    rows = []
    for name, (times, cpu, xs, statuses) in results.items():
        dev = max(float(np.max(np.abs(x - r))) for x, r in zip(xs, ref, strict=True))
        bad = sum(s != "optimal" for s in statuses)
        rows.append((name, np.median(times) / 1e3, np.percentile(times, 99) / 1e3, np.median(cpu) / 1e3, dev, bad))
    rows.append(("pdnn .run", np.median(rtimes) / 1e3, np.percentile(rtimes, 99) / 1e3, float("nan"),
                 float("nan"), 0))
    rows.append(("pdnn kernel", np.median(ntimes) / 1e3, np.percentile(ntimes, 99) / 1e3, np.median(ncpu) / 1e3,
                 float("nan"), 0))
    rows.append(("euler kernel", np.median(ktimes) / 1e3, np.percentile(ktimes, 99) / 1e3, np.median(kcpu) / 1e3,
                 float("nan"), 0))
    fastest_qp = min(r[1] for r in rows if not r[0].startswith(("pdnn", "euler")))
    print(f"\n{'solver':12s} {'median µs':>10s} {'p99 µs':>9s} {'x fastest':>9s} {'cpu med µs':>10s} "
          f"{'max |x - exact|':>16s} {'not optimal':>11s}")
    for name, med, p99, cpu_med, dev, bad in rows:
        dev_s = "—" if math.isnan(dev) else f"{dev:.2e}"
        cpu_s = "—" if math.isnan(cpu_med) else f"{cpu_med:.1f}"
        print(f"{name:12s} {med:10.1f} {p99:9.1f} {med / fastest_qp:9.2f} {cpu_s:>10s} {dev_s:>16s} {bad:11d}")
    print("(wall time with time.perf_counter_ns; 'cpu' is process_time_ns around the same call, less "
          "sensitive to other load on the machine)")
    print(f"\npdnn (newton) kernel steps per tick (warm): median {np.median(niters):.0f}, "
          f"p99 {np.percentile(niters, 99):.0f}, max {niters.max()}")
    print(f"euler kernel iterations per tick (warm): median {np.median(kiters):.0f}, "
          f"p99 {np.percentile(kiters, 99):.0f}, max {kiters.max()}; "
          f"ns per iteration (call overhead included) {np.median(ktimes / np.maximum(kiters, 1)):.1f}")
    print(f"fastest QP backend median: {fastest_qp:.1f} µs")


if __name__ == "__main__":
    main()
