r"""Exact reference solver for (6): semismooth Newton on the m-D dual, then a primal polish.

For a unit Hessian and a box, the primal minimiser for a multiplier :math:`\lambda` is
:math:`u(\lambda) = \mathrm{clip}(-J^T\lambda, u_{lo}, u_{hi})`, and the QP reduces to the
piecewise-linear equation :math:`g(\lambda) = J u(\lambda) - v_d = 0` in :math:`m` (3 or 6)
unknowns. ``g`` is the gradient of the concave, piecewise-quadratic dual

.. math:: d(\lambda) = \tfrac12\|u(\lambda)\|^2 + \lambda^T (J u(\lambda) - v_d).

The numerical pieces are those of :mod:`ftik.solvers.dual_newton_core`, shared with pdnn's
preconditioned network; this module is ``exact``'s policy on top of them (``k = 1``, no dead
columns, its tolerance and iteration cap, when to polish).

**Newton phase (finds the active set).** Each iteration takes the direction
:math:`s = (J_F J_F^T + \mu (J J^T + I))^{-1} g` on the free set ``F`` (``mu`` = :data:`MU`
``(tr JJ^T + 1)`` only keeps a rank-deficient free set solvable), then maximises ``d`` exactly
along it (:func:`ftik.solvers.dual_newton_core.newton_step`). If ``d`` grows without bound along
``s`` and the Farkas certificate holds for ``s``, the problem is infeasible (never a false
"infeasible" from rounding; an uncertified flat direction just steps to its last breakpoint).

**Polish (decides "optimal").** The Newton iterate is exact in the dual, but its primal
``u(lambda)`` is not: ``J clip(-J^T lambda)`` carries rounding ``~eps |J| |lambda|``, and near a
straight elbow or wrist (free Jacobian close to rank 2) ``|lambda|`` reaches 1e10 and more, so
a stopping test with a rounding floor ``1e-15 |J| |lambda|`` let residuals of 1e-8 and wrong
active sets through (issue 13). So once ``max|g|`` is below :data:`POLISH_GATE` times the
stopping threshold plus the rounding floor ``eps max|J| max|lambda|`` (or the free set has
stopped changing) the face of ``-J^T lambda`` is handed to
:func:`ftik.solvers.dual_newton_core.polish`: the minimum-norm primal solve on that face and
its KKT certification, with the equality bound ``tol (1 + max|v_d|)`` and the gap bound
:data:`GAP_TOLERANCE` ``(1 + |u|^2)``. The answer is reported ``OPTIMAL`` only if the polish
certifies it. If it cannot, the Newton iteration continues (the active set is not yet right);
only a Newton iterate whose own residual ``J clip(-J^T lambda) - v_d`` meets the equality bound
with no floor is accepted uncertified (the sign conditions hold by construction, stationarity
up to the rounding of ``J^T lambda``). A failed check is never turned into "optimal".

On a warm start (``lam != 0`` on entry, e.g. the previous tick's multiplier) the polish is
tried before any Newton step: tick to tick the active set rarely changes, so one SVD certifies
the new optimum (a median of ~1.0 µs per solve in an njit loop on the paper circle, 0 Newton
steps; ``python benchmarks/dual_newton_core.py``).

The compiled solver ``dual_newton_kernel(jac, v, lo, hi, lam, u, tol, max_iter) -> (code,
iterations)`` is numba ``njit`` (``cache=True``, ``nogil``), callable from other njit code, with
:data:`OPTIMAL`, :data:`INFEASIBLE`, :data:`MAX_ITER`, :data:`FAILED` as codes;
:func:`dual_newton` is the Python entry.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..layout import constant
from .dual_newton_core import (
    CERTIFICATE_MARGIN,
    DUAL_SLACK,
    EPS,
    POLISHED,
    RAY_INFEASIBLE,
    RCOND,
    SINGULAR,
    dual_point,
    jacobi_svd,
    moves,
    newton_step,
    polish,
)  # fmt: skip
from .status import RAW_FAILED, RAW_INFEASIBLE, RAW_MAX_ITER, RAW_OPTIMAL

__all__ = [
    "CERTIFICATE_MARGIN", "DUAL_SLACK", "EPS", "FAILED", "GAP_TOLERANCE", "INFEASIBLE", "MAX_ITER", "MU", "OPTIMAL",
    "POLISH_GATE", "RCOND", "STATUS", "TOLERANCE", "as_kernel_array", "dual_newton", "dual_newton_kernel", "jacobi_svd",
]  # fmt: skip

Array = NDArray[np.float64]

#: Default stopping tolerance on ``max |J u - v_d|`` [m/s], relative to ``1 + max|v_d|``.
TOLERANCE = 1e-13
#: Relative regularisation of the Newton matrix (keeps rank-deficient free sets solvable).
MU = 1e-12
#: Newton iterates whose ``max|g|`` is below this times the stopping threshold plus the dual
#: rounding floor ``eps |J| |lambda|`` are handed to the polish.
POLISH_GATE = 1e3
#: Bound on the certified first-order optimality gap of ``|u|^2/2``
#: (:mod:`ftik.solvers.dual_newton_core`, condition 4), relative to ``1 + |u|^2``.
GAP_TOLERANCE = 1e-11

#: :func:`dual_newton_kernel` return codes (raw codes of :mod:`ftik.solvers.status`).
OPTIMAL = RAW_OPTIMAL
INFEASIBLE = RAW_INFEASIBLE
MAX_ITER = RAW_MAX_ITER
FAILED = RAW_FAILED
#: ``polish``'s flag as a numpy bool (a Python bool would be a numba literal: one more compile).
_NO = constant(False)
#: Status strings of the codes, indexed by code.
STATUS = ("optimal", "infeasible", "max_iter", "failed")


@nb.njit(cache=True, error_model="numpy", nogil=True)
def dual_newton_kernel(
    jac: Array, v: Array, lo: Array, hi: Array, lam: Array, u: Array, tol: float, max_iter: int
) -> tuple[int, int]:  # pragma: no cover - compiled
    """Solve (6) exactly (module doc); numba njit, callable from other njit code.

    Args:
        jac: Jacobian ``J`` (m, n) float64 [m/rad]; may be read-only.
        v: Target ``v_d`` (m,) float64 [m/s]; may be read-only.
        lo, hi: Box (n,) float64 [rad/s], ``lo <= hi``; may be read-only.
        lam: Multiplier (m,) float64, in/out: the warm start on entry (zeros for a cold start),
            the KKT multiplier on ``OPTIMAL`` (else the last Newton iterate).
        u: Output buffer (n,) float64: the optimum on ``OPTIMAL`` (else ``clip(-J^T lam)``).
        tol: Equality tolerance relative to ``1 + max|v|`` (e.g. :data:`TOLERANCE`).
        max_iter: Newton iteration cap.

    Returns:
        ``(code, iterations)``; ``code`` is :data:`OPTIMAL`, :data:`INFEASIBLE` (certified),
        :data:`MAX_ITER` or :data:`FAILED` (non-finite data, or a Newton matrix that is not
        positive definite); :data:`STATUS` maps it to a string.
    """
    m, n = jac.shape
    z = np.empty(n)
    g = np.empty(m)
    a = np.empty(n)
    s = np.empty(m)
    mat = np.empty((m, m))
    flags = np.zeros(2 * n, dtype=np.bool_)  # one allocation for both
    prev = flags[:n]  # free set of the previous iterate
    dead = flags[n:]  # none: exact keeps every column, however short
    jjt = np.empty((m, m))
    tr = 0.0
    jmax = 0.0
    vmax = 0.0
    for i in range(m):
        vmax = max(vmax, abs(v[i]))
        for k in range(m):
            acc = 0.0
            for j in range(n):
                acc += jac[i, j] * jac[k, j]
            jjt[i, k] = acc
        tr += jjt[i, i]
        for j in range(n):
            jmax = max(jmax, abs(jac[i, j]))
    if not (np.isfinite(tr) and np.isfinite(vmax)):
        return FAILED, 0
    for i in range(m):
        if not np.isfinite(lam[i]):
            lam[i] = 0.0
    reg = MU * (tr + 1.0)
    stop = tol * (1.0 + vmax)
    changed = True
    for it in range(max_iter + 1):
        lmax = 0.0
        for i in range(m):
            lmax = max(lmax, abs(lam[i]))
        gmax, _ = dual_point(jac, v, lo, hi, lam, 1.0, dead, z, u, g)
        if not np.isfinite(gmax):
            return FAILED, it
        same = not changed
        changed = False
        for j in range(n):
            f = z[j] > lo[j] and z[j] < hi[j]
            if f != prev[j]:
                changed = True
            prev[j] = f
        # a warm start (lam != 0 on entry) usually has the new optimum's active set already:
        # the polish then certifies it without a Newton step
        if gmax <= POLISH_GATE * (stop + EPS * jmax * lmax) or (same and it > 0) or (it == 0 and lmax > 0.0):
            if polish(jac, v, lo, hi, z, lam, dead, stop, GAP_TOLERANCE, _NO, u, lam) == POLISHED:
                return OPTIMAL, it
            if gmax <= stop:
                # the polish could not certify (|lambda| so large that J^T lambda is only known
                # to ~eps |J| |lambda|), but the iterate itself meets the box and the equality
                # without any floor, the signs by construction and stationarity up to the
                # rounding of J^T lambda
                return OPTIMAL, it
        if it == max_iter:
            break
        t, outcome = newton_step(jac, v, lo, hi, z, g, dead, 1.0, reg, jjt, reg, mat, s, a)
        if outcome == SINGULAR:
            return FAILED, it
        if outcome == RAY_INFEASIBLE:
            return INFEASIBLE, it + 1
        # RAY_FLAT: d grows along s by rounding only past the last kink, i.e. it is flat there:
        # the last kink is as good a maximiser as any (no infeasibility claim)
        if t == 0.0 or not moves(lam, t, s):
            # no ascent left along s, or a step below the rounding of lambda (a warm start with a
            # huge multiplier from an unrelated problem ends here, not at the cap): one more
            # polish try, then stop
            if polish(jac, v, lo, hi, z, lam, dead, stop, GAP_TOLERANCE, _NO, u, lam) == POLISHED:
                return OPTIMAL, it + 1
            return MAX_ITER, it + 1
        for i in range(m):
            lam[i] += t * s[i]
    return MAX_ITER, max_iter


def as_kernel_array(a: Array) -> Array:
    """``a`` as a writable C-contiguous float64 array (no copy when it already is). A read-only
    array (a :class:`~ftik.FaultSetQP`'s) is copied: the kernels never write their problem
    arrays, but numba compiles a kernel once per argument type, read-only included, and the
    compiled tick passes writable views; so a Python call loads the tick's specialisation instead
    of compiling its own."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


def dual_newton(
    jac: Array,
    v: Array,
    lo: Array,
    hi: Array,
    lam0: Array | None = None,
    tol: float = TOLERANCE,
    max_iter: int = 100,
) -> tuple[Array, Array, str, int]:
    """Solve (6) exactly (Python entry of :func:`dual_newton_kernel`).

    Args:
        jac: Jacobian (m, n). v: target (m,). lo, hi: box (n,), ``lo <= hi``.
        lam0: Warm-start multiplier (m,) (not modified).
        tol: Equality tolerance relative to ``1 + max|v|`` (module doc, condition 2).
        max_iter: Newton iteration cap.

    Returns:
        ``(u, lam, status, iterations)`` with status ``"optimal"`` (every KKT condition of the
        module doc holds), ``"infeasible"`` (certified: no ``u`` in the box meets ``J u = v``),
        ``"max_iter"`` or ``"failed"``.
    """
    jac, v, lo, hi = (as_kernel_array(np.asarray(x)) for x in (jac, v, lo, hi))
    lam = np.zeros(jac.shape[0]) if lam0 is None else np.array(lam0, dtype=np.float64)
    u = np.empty(jac.shape[1])
    code, it = dual_newton_kernel(jac, v, lo, hi, lam, u, float(tol), int(max_iter))
    return u, lam, STATUS[code], it
