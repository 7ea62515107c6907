"""The tick of a backend without a compiled solve: the QP built by the same stages, the
library called from Python, its answer settled by the same policy (two compiled calls around
the library's)."""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ...layout import put, vec
from ...problem import shape
from .._residuals import DESC_HEAD
from ..status import RAW_SKIPPED
from .degraded import SETTLED, conclude, degrade, shortcut
from .layouts import EXACT_BACKEND, Out
from .settle import over_budget, settle, settle_tick_answer, skip
from .stages import begin, finish, prepare

Array = NDArray[np.float64]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def build_tick(
    q: Array, jac6t: Array, placements: Array, ctrl: Array, state: Array, i: int, out: Array
) -> bool:  # pragma: no cover - compiled
    """Stages 1-3 of :mod:`ftik.solvers.tick.stages` into ``out``; whether the backend must
    solve its problem record ``Out.PROBLEM`` (``False``: inside a degraded stretch the tick was
    settled without it, call :func:`finish_tick` directly)."""
    prob = prepare(q, jac6t, placements, ctrl, i, out)
    if shortcut(ctrl, prob, out):
        degrade(EXACT_BACKEND, ctrl, prob, out, RAW_SKIPPED)
        return False
    return True


@nb.njit(cache=True, error_model="numpy", nogil=True)
def settle_tick(ctrl: Array, state: Array, out: Array, raw: int, have_x: bool) -> int:  # pragma: no cover
    """Settle the backend's answer (already in ``out.U``, ``out.DUAL``; raw code ``raw``), then
    stage 5; the status code."""
    prob = vec(out, Out.PROBLEM)
    raw = conclude(ctrl, state, prob, out, raw, have_x)
    if raw != SETTLED:
        degrade(EXACT_BACKEND, ctrl, prob, out, raw)
    return finish(ctrl, out)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def build_tick_ls(
    q: Array, jac6t: Array, placements: Array, ctrl: Array, state: Array, i: int, out: Array
) -> bool:  # pragma: no cover - compiled
    """:func:`build_tick` of the least-squares mode (its infeasible-stretch shortcut)."""
    prob = prepare(q, jac6t, placements, ctrl, i, out)
    return not skip(state, prob, out)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def settle_tick_ls(ctrl: Array, state: Array, out: Array, raw: int, have_x: bool) -> int:  # pragma: no cover
    """:func:`settle_tick` of the least-squares mode."""
    settle_tick_answer(state, vec(out, Out.PROBLEM), out, raw, have_x)
    return finish(ctrl, out)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def finish_tick(ctrl: Array, out: Array) -> int:  # pragma: no cover - compiled
    """Stage 5 of a tick settled without the backend; the status code."""
    return finish(ctrl, out)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def settle_solve(state: Array, out: Array, raw: int, have_x: bool) -> int:  # pragma: no cover - compiled
    """Settle one :meth:`ftik.Solver.solve` answer of a library backend (in ``out.U``,
    ``out.DUAL`` after :func:`open_solve`, which copied the problem into ``out``); the status
    code."""
    return settle(state, vec(out, Out.PROBLEM), out, raw, have_x)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def budget_solve(out: Array) -> bool:  # pragma: no cover - compiled
    """:func:`ftik.solvers.tick.settle.over_budget` on a solve's ``out`` (its problem's copy)."""
    return over_budget(vec(out, Out.PROBLEM), out)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def open_solve(prob: Array, out: Array) -> None:  # pragma: no cover - compiled
    """A fresh ``out`` for one library solve of ``prob``: the header, a copy of the record, the
    flags, ``U``, ``DUAL`` and ``DUAL_ROWS`` zeroed."""
    m, n, p = shape(prob)
    begin(out, n, m, p)[:] = prob
    vec(out, Out.U)[:] = 0.0
    vec(out, Out.DUAL)[:] = 0.0
    vec(out, Out.DUAL_ROWS)[:] = 0.0


@nb.njit(cache=True, error_model="numpy", nogil=True)
def put_answer(out: Array, x: Array, dual: Array, iterations: int) -> bool:  # pragma: no cover - compiled
    """Write a library's answer ``x`` (n,) and multiplier ``dual`` (m,; empty if none) into
    ``out``; whether ``x`` had the right length (else nothing is written)."""
    u = vec(out, Out.U)
    if x.shape[0] != u.shape[0]:
        return False
    u[:] = x
    lam = vec(out, Out.DUAL)
    if dual.shape[0] == lam.shape[0]:
        lam[:] = dual
    put(out, Out.ITERATIONS, float(iterations))
    return True


@nb.njit(cache=True, error_model="numpy", nogil=True)
def put_reduced(
    out: Array, lower: Array, x_free: Array, desc: NDArray[np.int64], iterations: int
) -> bool:  # pragma: no cover - compiled
    """Write a library's answer on the free joints ``x_free`` (nf,; indices ``desc[DESC_HEAD:]``,
    :func:`ftik.solvers.base.make_desc`) into ``out.U``, the locked joints at their lock value
    (``lower``); whether ``x_free`` had nf entries."""
    nf = desc.shape[0] - DESC_HEAD
    if x_free.shape[0] != nf:
        return False
    u = vec(out, Out.U)
    u[:] = lower
    for k in range(nf):
        u[desc[DESC_HEAD + k]] = x_free[k]
    put(out, Out.ITERATIONS, float(iterations))
    return True
