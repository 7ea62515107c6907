"""Compiled KKT residuals of a candidate solution, checked on every solve (a few ns of work, so
numpy's per-call overhead would dominate)."""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray


@nb.njit(cache=True, nogil=True)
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
