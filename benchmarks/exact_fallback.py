"""Per-call time of the exact solver and of the least-squares fallback, on closed-loop QPs.

Feasible QPs: :func:`ftik.tools.bench.record_problems` of ``paper-circle`` (docs/design.md, scenarios), the first
``--circle`` seconds. Rows:

- ``solve exact (feasible tick)``: ``ftik.Solver("exact").solve(qp)``, the registry's whole
  feasible tick (backend + residual checks), warm-started in order. Every ratio is against its
  median, measured in the same process.
- ``ExactBackend.run``: the backend alone, warm-started in order.
- ``dual_newton_kernel``: the bare njit kernel called from Python (warm multiplier carried by
  hand; includes numba's dispatch), if present.
- ``dual_newton_kernel in njit``: the kernel called from an njit loop (what a fused per-tick
  kernel pays); no per-call clock there, so the sequence is cut into chunks of 50 consecutive
  QPs (warm state carried across chunks), each chunk timed from Python; the row's figures are
  over the chunks' mean per-solve times (robust to the odd descheduling spike).

Infeasible QPs: the paper-circle path with only joint 4 (index 3) locked at 5 s, simulated
with ``exact`` for ``--lock`` seconds; the QPs the :class:`ftik.QPController` built in that
closed loop and handed to the fallback are kept (in tick order, through ``simulate``'s
``on_tick``). (That run becomes infeasible only at
t ≈ 12.9 s, when the circle leaves what the six remaining joints can follow inside their box.)

- ``fallback cold``: ``least_squares_motion(qp)``.
- ``fallback warm``: ``least_squares_motion(qp, state)`` with one :class:`FallbackState`
  carried tick to tick, if the module has it.
- ``solve exact (infeasible tick)``: ``Solver("exact").solve(qp)`` on those QPs (the backend
  fails, then the registry calls the fallback without state).

``--before REV`` also loads ``ftik/solvers/{exact,exact_backend,fallback}.py`` as they were at git
revision ``REV`` (e.g. ``38f6847``, the numpy/scipy versions) and times their backend run and
fallback on the same QPs in the same process, so the before/after ratios are like for like.

Each call is timed with ``time.perf_counter_ns``; every row gets one untimed pass first (numba
compile / cache load), then ``--repeat`` timed passes whose times are pooled.

Run: ``PYTHONPATH=. python benchmarks/exact_fallback.py [--circle 3] [--lock 14] [--repeat 3]
[--before 38f6847]``
"""

from __future__ import annotations

import argparse
import inspect
import time
from collections.abc import Callable, Sequence

import numba as nb
import numpy as np

import ftik
from ftik.scenarios import get_scenario
from ftik.solvers import exact as ex
from ftik.solvers import fallback as fb
from ftik.solvers.exact_backend import ExactBackend
from ftik.tools.bench import record_problems


def infeasible_sequence(duration: float) -> list[ftik.FaultSetQP]:
    """The fallback QPs of paper-circle with joint index 3 locked at 5 s, in tick order (the QPs
    the ``exact`` controller built in the closed loop, collected through ``on_tick``)."""
    sc = get_scenario("paper-circle")
    robot = ftik.load_robot("iiwa7")
    path = sc.make_path(robot.position(sc.q0))
    out: list[ftik.FaultSetQP] = []

    def keep(k: int, t: float, q: np.ndarray, known: object, step: ftik.Step) -> None:
        if step.fallback and step.qp is not None:
            out.append(step.qp)

    ftik.simulate(robot, path, [ftik.JointLock(3, 5.0)], "exact", dt=sc.dt, duration=duration, q0=sc.q0, on_tick=keep)
    return out


def timed(fn: Callable[[ftik.FaultSetQP], object], qps: Sequence[ftik.FaultSetQP], repeat: int,
          reset: Callable[[], None] | None = None) -> np.ndarray:
    """Per-call times [µs] of ``fn`` over ``qps`` in order, ``repeat`` pooled passes after one
    untimed pass; ``reset`` runs before every pass (warm state starts cold each pass)."""
    clock = time.perf_counter_ns
    times = []
    for p in range(repeat + 1):
        if reset is not None:
            reset()
        for qp in qps:
            t0 = clock()
            fn(qp)
            t1 = clock()
            if p:
                times.append(t1 - t0)
    return np.array(times, dtype=float) * 1e-3


@nb.njit(nogil=True)
def _loop(jacs: np.ndarray, vs: np.ndarray, los: np.ndarray, his: np.ndarray, lam: np.ndarray, u: np.ndarray,
          start: int, stop: int) -> int:  # pragma: no cover - compiled
    """Solve QPs ``start..stop`` in order with the kernel (warm multiplier carried)."""
    bad = 0
    for k in range(start, stop):
        code, _ = ex.dual_newton_kernel(jacs[k], vs[k], los[k], his[k], lam, u, ex.TOLERANCE, 100)
        if code != 0:
            lam[:] = 0.0
            bad += 1
    return bad


def njit_loop(qps: Sequence[ftik.FaultSetQP], repeat: int, chunk: int = 50) -> np.ndarray:
    """Mean per-solve time [µs] of each chunk of ``chunk`` QPs solved by an njit loop."""
    fields = ("jacobian", "target_velocity", "lower", "upper")
    jacs, vs, los, his = (np.array([getattr(q, f) for q in qps]) for f in fields)
    lam, u = np.zeros(jacs.shape[1]), np.zeros(jacs.shape[2])
    _loop(jacs, vs, los, his, lam, u, 0, len(qps))  # compile
    out = []
    for _ in range(repeat):
        lam[:] = 0.0
        for start in range(0, len(qps) - chunk + 1, chunk):
            t0 = time.perf_counter_ns()
            _loop(jacs, vs, los, his, lam, u, start, start + chunk)
            out.append((time.perf_counter_ns() - t0) / chunk)
    return np.array(out) * 1e-3


def load_before(rev: str) -> tuple[object, object]:
    """``(ExactBackend class, least_squares_motion)`` of git revision ``rev``, loaded as private
    modules of ``ftik.solvers`` (their relative imports point at each other, not at today's)."""
    import importlib.util
    import pathlib
    import subprocess
    import sys
    import tempfile

    root = pathlib.Path(__file__).resolve().parents[1]
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="ftik_before_"))
    mods = {}
    for name in ("exact", "exact_backend", "fallback"):
        text = subprocess.run(["git", "-C", str(root), "show", f"{rev}:ftik/solvers/{name}.py"],
                              check=True, capture_output=True, text=True).stdout
        text = text.replace("from .exact import", "from ._before_exact import")
        path = tmp / f"_before_{name}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(f"ftik.solvers._before_{name}", path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        mods[name] = mod
    return mods["exact_backend"].ExactBackend, mods["fallback"].least_squares_motion


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--circle", type=float, default=3.0, help="seconds of paper-circle (feasible QPs)")
    ap.add_argument("--lock", type=float, default=14.0, help="seconds of the joint-4-lock run")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", default=None, help="git revision whose exact/fallback to time too")
    args = ap.parse_args()

    rec = record_problems("paper-circle", duration=args.circle)
    circle = rec.qps
    lockq = infeasible_sequence(args.lock)
    print(f"feasible QPs: {len(circle)} (paper-circle {args.circle} s); infeasible QPs: {len(lockq)}")

    rows: list[tuple[str, np.ndarray]] = []
    solver = ftik.Solver("exact")
    rows.append(("solve exact (feasible tick)", timed(solver.solve, circle, args.repeat, solver.reset)))
    backend = ExactBackend()
    rows.append(("ExactBackend.run", timed(backend.run, circle, args.repeat, backend.reset)))
    if hasattr(ex, "dual_newton_kernel"):
        kern = ex.dual_newton_kernel
        lam = np.zeros(3)
        u = np.zeros(7)

        def call(qp: ftik.FaultSetQP) -> object:
            code, it = kern(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, lam, u, ex.TOLERANCE, 100)
            if code != ex.OPTIMAL:
                lam[:] = 0.0
            return code

        def zero() -> None:
            lam[:] = 0.0

        rows.append(("dual_newton_kernel", timed(call, circle, args.repeat, zero)))
        rows.append(("dual_newton_kernel in njit", njit_loop(circle, max(args.repeat, 3))))
    if lockq:
        rows.append(("fallback cold", timed(fb.least_squares_motion, lockq, args.repeat)))
        if "state" in inspect.signature(fb.least_squares_motion).parameters:
            box: list[fb.FallbackState] = []

            def fresh() -> None:
                box[:] = [fb.FallbackState()]

            def warm(qp: ftik.FaultSetQP) -> object:
                return fb.least_squares_motion(qp, box[0])

            rows.append(("fallback warm", timed(warm, lockq, args.repeat, fresh)))
        s2 = ftik.Solver("exact")
        rows.append(("solve exact (infeasible tick)", timed(s2.solve, lockq, args.repeat, s2.reset)))

    if args.before:
        old_backend_cls, old_fallback = load_before(args.before)
        ob = old_backend_cls()  # type: ignore[operator]
        rows.append((f"before {args.before}: ExactBackend.run", timed(ob.run, circle, args.repeat, ob.reset)))
        if lockq:
            rows.append((f"before {args.before}: fallback", timed(old_fallback, lockq, args.repeat)))  # type: ignore[arg-type]
        after = {name: float(np.median(t)) for name, t in rows}
        for new, old in (("ExactBackend.run", f"before {args.before}: ExactBackend.run"),
                         ("fallback warm", f"before {args.before}: fallback"),
                         ("fallback cold", f"before {args.before}: fallback")):
            if new in after and old in after:
                print(f"{new} / {old}: {after[new] / after[old]:.4f} (speed-up {after[old] / after[new]:.0f}x)")

    base = float(np.median(rows[0][1]))
    print(f"{'row':32s} {'calls':>7s} {'median':>9s} {'p99':>9s} {'max':>9s} {'/feasible tick':>15s}")
    for name, t in rows:
        med = float(np.median(t))
        print(f"{name:32s} {t.size:7d} {med:9.2f} {np.percentile(t, 99):9.2f} {t.max():9.1f} {med / base:15.2f}")
    print("times in µs; ratio = row median / 'solve exact (feasible tick)' median, same process")


if __name__ == "__main__":
    main()
