"""Compiled KKT residuals of a candidate solution, checked on every solve (a few ns of work, so
numpy's per-call overhead would dominate)."""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

#: A backend's "optimal" answer is checked, not trusted: its equality residual [m/s] (relative to
#: ``1 + max|v_d|``) and bound violation [rad/s] must both be below this, else the tick goes
#: through the infeasibility check like a failure (qpsolvers' DAQP once returned "success" with
#: x = 0 on an infeasible QP). Used by the registry and by the fused ticks alike.
ACCEPT_TOLERANCE = 1e-6


@nb.njit(cache=True, error_model="numpy", nogil=True)
def residuals(
    jac: NDArray[np.float64],
    v: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    x: NDArray[np.float64],
) -> tuple[float, float, float, bool]:  # pragma: no cover - compiled
    """``(max|J x - v|, max(lo - x, x - hi, 0), max|v|, all finite)``."""
    m, n = jac.shape
    finite = True
    bound = 0.0
    for j in range(n):
        xj = x[j]
        if not np.isfinite(xj):
            finite = False
        if lo[j] - xj > bound:
            bound = lo[j] - xj
        if xj - hi[j] > bound:
            bound = xj - hi[j]
    eq = 0.0
    vmax = 0.0
    for i in range(m):
        acc = -v[i]
        for j in range(n):
            acc += jac[i, j] * x[j]
        if abs(acc) > eq:
            eq = abs(acc)
        if abs(v[i]) > vmax:
            vmax = abs(v[i])
    return eq, bound, vmax, finite


@nb.njit(cache=True, error_model="numpy", nogil=True)
def accept(
    jac: NDArray[np.float64],
    v: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    x: NDArray[np.float64],
    tol: float,
) -> tuple[float, float, bool]:  # pragma: no cover - compiled
    """The registry's plausibility check in one call: ``(max|J x - v|, bound violation, ok)``,
    ``ok`` when x is finite, ``max|J x - v| <= tol (1 + max|v|)`` and the violation ``<= tol``."""
    eq, bound, vmax, finite = residuals(jac, v, lo, hi, x)
    return eq, bound, finite and eq <= tol * (1.0 + vmax) and bound <= tol


#: Entries of a :func:`pack_free` descriptor before the free joint indices.
DESC_HEAD = 10


@nb.njit(cache=True, error_model="numpy", nogil=True)
def pack_free(
    jac: NDArray[np.float64],
    v: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    buf: NDArray[np.float64],
    desc: NDArray[np.int64],
) -> bool:  # pragma: no cover - compiled
    """Write the QP with its locked joints eliminated into a backend's flat buffer ``buf``.

    Writes, and returns ``True``, only if ``(lo, hi)`` has exactly the workspace's free joints
    (``lo < hi``; nf of them, indices ``desc[DESC_HEAD:]``) and ``J`` its m rows. ``desc`` says
    where each piece goes in ``buf`` (offset -1: not wanted) and which joints are free (one array:
    each compiled argument costs ~0.1 µs to unbox):

    ``[J, row stride, column stride, t, t again, lo_f, hi_f, -lo_f, -hi_f, m, *free indices]``,
    with ``J_f`` (m, nf) at ``buf[desc[0] + i desc[1] + k desc[2]]`` and
    ``t = v - J_locked lo_locked`` (m,), the others (nf,) contiguous from their offset.
    """
    m, n = jac.shape
    nf = desc.shape[0] - DESC_HEAD
    if m != desc[9]:  # never write another shape's data into this buffer
        return False
    count = 0
    for j in range(n):
        if lo[j] < hi[j]:
            count += 1
    if count != nf:
        return False
    for k in range(nf):  # nf free joints, all of them among the workspace's: the same set
        j = desc[DESC_HEAD + k]
        if j >= n or not lo[j] < hi[j]:
            return False
    j0, rs, cs = desc[0], desc[1], desc[2]
    for k in range(nf):
        j = desc[DESC_HEAD + k]
        for i in range(m):
            buf[j0 + i * rs + k * cs] = jac[i, j]
        if desc[5] >= 0:
            buf[desc[5] + k] = lo[j]
        if desc[6] >= 0:
            buf[desc[6] + k] = hi[j]
        if desc[7] >= 0:
            buf[desc[7] + k] = -lo[j]
        if desc[8] >= 0:
            buf[desc[8] + k] = -hi[j]
    for i in range(m):
        acc = v[i]
        for j in range(n):
            if not lo[j] < hi[j] and lo[j] != 0.0:  # a lock at a non-zero velocity moves the target
                acc -= jac[i, j] * lo[j]
        if desc[3] >= 0:
            buf[desc[3] + i] = acc
        if desc[4] >= 0:
            buf[desc[4] + i] = acc
    return True


@nb.njit(cache=True, error_model="numpy", nogil=True)
def expand_accept(
    x: NDArray[np.float64],
    x_free: NDArray[np.float64],
    desc: NDArray[np.int64],
    jac: NDArray[np.float64],
    v: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    tol: float,
) -> tuple[float, float, bool]:  # pragma: no cover - compiled
    """Write ``x_free`` (nf,) into ``x`` (n,, holding the lock values) at the free indices
    ``desc[DESC_HEAD:]``, then :func:`accept` ``x``, in one call (a compiled function that
    returns a new array costs ~1 µs more than one filling the caller's). Not ok if ``x_free``
    does not have nf entries."""
    nf = desc.shape[0] - DESC_HEAD
    if x_free.shape[0] != nf or x.shape[0] != lo.shape[0]:
        return np.inf, np.inf, False
    for k in range(nf):
        x[desc[DESC_HEAD + k]] = x_free[k]
    return accept(jac, v, lo, hi, x, tol)
