r"""The compiled entry points every backend with a compiled solve runs: a controller tick in
either degraded mode, one checked :meth:`ftik.Solver.solve`, one unchecked run.

There is one of each for all of them (pdnn's two integrators and ``exact``): the entries branch
on the state's backend code (``State.BACKEND``, :mod:`ftik.solvers.tick.layouts`) to the
backend's own pieces, which every backend module provides as njit functions:

* its step, ``step(prob, state, out) -> (raw, answer)``: its solve of the record ``prob``
  (:mod:`ftik.problem`, unit weights) warm from ``state``, writing ``out``'s ``U``, ``DUAL``
  (and ``DUAL_ROWS``), ``ITERATIONS``, ``WARM_STARTED``, ``EXTRAS``; the raw code
  (:mod:`ftik.solvers.status`) and whether ``U`` is an answer to check
  (:func:`ftik.solvers.pdnn_backend.newton_step`, :func:`ftik.solvers.pdnn_backend.euler_step`,
  :func:`ftik.solvers.exact_backend.exact_step`);
* its solve of the smooth degraded mode's problem (:func:`ftik.solvers.damped.damped_solve`,
  which branches on the same code);
* what it does to ``out`` once a solve is settled (pdnn reports its multiplier divided by its
  gain: :func:`ftik.solvers.pdnn_backend.scale_dual`; ``exact`` nothing).

Why a branch and not one entry per backend. numba compiles every njit function into a module of
its own that holds, and optimises again, the code of everything it calls; an entry holds the
whole tick. Twelve entries (three backends, four kinds) re-optimised and re-emitted the whole
tick twelve times; four entries that branch do it four times, and the stages are still compiled
once each. A compiled function cannot take another as an argument instead: numba does not cache
a kernel that calls a function it was handed through a call it did not inline (the function's
address is a "dynamic global" of the caller's code), and inlining every such template into each
entry is what made the entries twelve. The branch costs nothing measurable at run time (one
predictable comparison per piece); its price is that the first compile of an entry compiles all
three backends' steps.

:func:`solve_step` is where the problem's weights are applied (:func:`ftik.problem.unit_weights`)
around the backend's step, so no backend handles them itself.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ...layout import get, put, vec
from ...problem import shape, unit_weights, unweigh
from ..exact_backend import exact_step
from ..pdnn_backend import euler_step, newton_step, scale_dual
from ..status import RAW_OPTIMAL, RAW_SKIPPED
from .degraded import SETTLED, conclude, degrade, shortcut
from .layouts import PDNN_EULER, PDNN_NEWTON, Out, State
from .settle import hold, settle, settle_tick_answer, skip
from .stages import begin, finish, prepare

Array = NDArray[np.float64]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def solve_step(prob: Array, state: Array, out: Array) -> tuple[int, bool]:  # pragma: no cover - compiled
    """The state's backend's step on ``prob`` with its weights applied (module doc)."""
    backend = int(get(state, State.BACKEND))
    unit = unit_weights(prob)
    if backend == PDNN_NEWTON:
        raw, answer = newton_step(unit, state, out)
    elif backend == PDNN_EULER:
        raw, answer = euler_step(unit, state, out)
    else:
        raw, answer = exact_step(unit, state, out)
    unweigh(prob, vec(out, Out.U))
    return raw, answer


@nb.njit(cache=True, error_model="numpy", nogil=True)
def post(state: Array, out: Array) -> None:  # pragma: no cover - compiled
    """What the state's backend does to a settled ``out`` (module doc)."""
    backend = int(get(state, State.BACKEND))
    if backend == PDNN_NEWTON or backend == PDNN_EULER:
        scale_dual(state, out)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def smooth_tick(
    q: Array, jac6t: Array, placements: Array, ctrl: Array, state: Array, i: int, out: Array
) -> int:  # pragma: no cover - compiled
    """A controller tick with the smooth degraded mode: the stages before the solve
    (:func:`ftik.solvers.tick.stages.prepare`), the backend's step, its settle stage
    (:func:`ftik.solvers.tick.degraded.conclude`) or the degraded tick, the stage after; the
    status code."""
    prob = prepare(q, jac6t, placements, ctrl, i, out)
    raw = RAW_SKIPPED
    if not shortcut(ctrl, prob, out):
        raw, answer = solve_step(prob, state, out)
        raw = conclude(ctrl, state, prob, out, raw, answer)
        if raw == SETTLED:
            post(state, out)
            return finish(ctrl, out)
    degrade(int(get(state, State.BACKEND)), ctrl, prob, out, raw)
    return finish(ctrl, out)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def ls_tick(
    q: Array, jac6t: Array, placements: Array, ctrl: Array, state: Array, i: int, out: Array
) -> int:  # pragma: no cover - compiled
    """A controller tick with the least-squares fallback on unreachable ticks
    (``degraded="least-squares"``)."""
    prob = prepare(q, jac6t, placements, ctrl, i, out)
    if not skip(state, prob, out):
        raw, answer = solve_step(prob, state, out)
        settle_tick_answer(state, prob, out, raw, answer)
        post(state, out)
    return finish(ctrl, out)


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _open(prob: Array, out: Array) -> Array:  # pragma: no cover - compiled
    """A fresh ``out`` for one solve of ``prob``, its problem record a copy of ``prob``; returns
    that copy (writable, as a tick's: one compiled specialisation of everything downstream
    serves both, where the caller's read-only record would need its own)."""
    m, n, p = shape(prob)
    rec = begin(out, n, m, p)
    rec[:] = prob  # the same layout, header included
    return rec


@nb.njit(cache=True, error_model="numpy", nogil=True)
def checked_solve(prob: Array, state: Array, out: Array) -> int:  # pragma: no cover - compiled
    """One :meth:`ftik.Solver.solve`: the backend's step on ``prob`` and the settle stage into a
    fresh ``out`` (:class:`~ftik.solvers.tick.layouts.Out`); the settled status code."""
    own = _open(prob, out)
    raw, answer = solve_step(own, state, out)
    status = settle(state, own, out, raw, answer)
    post(state, out)
    return status


@nb.njit(cache=True, error_model="numpy", nogil=True)
def raw_run(prob: Array, state: Array, out: Array) -> int:  # pragma: no cover - compiled
    """The backend's own answer, unchecked (:meth:`ftik.solvers.base.Backend.run`): its step
    alone, the multiplier held on an optimum and dropped otherwise; the raw code."""
    own = _open(prob, out)
    raw, _ = solve_step(own, state, out)
    hold(state, vec(out, Out.DUAL), raw == RAW_OPTIMAL)
    post(state, out)
    put(out, Out.RAW, float(raw))
    return raw


__all__ = ["checked_solve", "ls_tick", "post", "raw_run", "smooth_tick", "solve_step"]
