r"""The free-set preconditioned PDNN (``PdnnBackend(method="newton")``, the default).

The network (7) with its ``lambda``-equation preconditioned on the current free set, integrated
in fast time with an exact line search: a few steps per tick on every problem met so far, where
the paper's plain network (:mod:`ftik.solvers.pdnn.euler`) needs ``kappa(J_F)^2`` of them. Its
step (direction, line search, Farkas certificate) and its face polish are the code ``exact``
runs (:mod:`ftik.solvers.dual_newton_core`), called with the network's gain ``k``, its
tolerance, its dead-column rule and its own stopping rule.

With ``F(lambda) = {j : lo_j < z_j < hi_j}``, ``z = -J^T lambda / k``, the free joints, and
``M(lambda) = J_F J_F^T / k + mu I`` (``mu = MU_REL trace(J_U J_U^T) / k``, ``MU_REL = 1e-13``),

.. math::

    \epsilon \dot u = -u + P_\Omega(u - k u - J^T\lambda), \qquad
    \epsilon \dot\lambda = M(\lambda)^{-1} (J u - v_d).                    \tag{7'}

*Same fixed point.* The ``u``-equation is that of (7). ``M`` is symmetric positive definite
(``mu > 0``), so ``M^{-1} g = 0`` iff ``g = J u - v_d = 0``: the equilibria of (7') are exactly
those of (7), the KKT points (8) of (6), whatever ``mu`` and the free set are. Only the path
and the speed differ.

*Lyapunov function.* Given ``lambda``, the ``u``-subsystem's equilibrium is
``u(lambda) = P_Omega(-J^T lambda / k)`` (a projection is a fixed point of
``u -> P(u - k(u + J^T lambda / k))`` iff it minimises ``(k/2)|u|^2 + lambda^T J u`` on the box).
The dual ``q(lambda) = min_box (k/2)|u|^2 + lambda^T (J u - v_d)`` is concave, C^1 and piecewise
quadratic (one piece per clip pattern), with ``grad q = J u(lambda) - v_d = g``. On the slow
manifold ``u = u(lambda)``, ``dq/dtau = g^T M^{-1} g >= 0``: (7') is a preconditioned gradient
ascent of ``q``, and ``-dg/dlambda = J_F J_F^T / k`` on a piece, so with ``mu -> 0`` a unit step
along ``M^{-1} g`` is the semismooth Newton step for ``g(lambda) = 0`` (``exact``'s iteration).

*Integration* (one "step" = one update of ``lambda``; semi-implicit Euler in fast time):

1. ``u``-half-step: ``u = P_Omega(-J^T lambda / k)``, the ``u``-subsystem's equilibrium; for
   ``k = 1`` this is exactly one explicit Euler step of the ``u``-equation with unit step
   (``u + 1 * (P(u - u - J^T lambda) - u)``). Then ``g = J u - v_d``.
2. ``lambda``-step: ``lambda += t_k d`` with ``d = M^{-1} g`` (LDLᵀ of the m×m ``M`` on the
   current free set) and ``t_k`` from an *exact line search*: ``t_k = argmax_{t >= 0}
   q(lambda + t d)``. ``phi'(t) = d^T (J u(lambda + t d) - v_d)`` is piecewise linear and
   non-increasing with at most ``2n`` breakpoints (a joint's ``z_j`` crossing a bound); they are
   sorted and the root is interpolated exactly on its segment. On the right free set
   ``t_k = 1``.
   The fast time travelled is ``tau = sum_k t_k`` (``info["network_time_s"] = eps * tau``).

*Why the number of steps is bounded.* (a) Every step maximises ``q`` along an ascent direction
(``d^T g = g^T M^{-1} g > 0``), so ``q(lambda_k)`` increases monotonically; ``M`` is uniformly
positive definite and bounded (``mu I <= M <= (trace / k + mu) I``), so the directions are
gradient-related and, with exact line search, every limit point of ``lambda_k`` maximises ``q``
(Bertsekas, Nonlinear Programming, Prop. 1.2.1). (b) ``q`` is a single quadratic ``Q_F`` on each
piece; if the current piece's closure contains a dual optimum ``lambda*`` and ``J_F`` has full
row rank, ``lambda*`` maximises ``Q_F``, the Newton ray from any point of the piece passes
through it, and the exact line search lands on it in **one step** (up to the relative
perturbation ``k mu / sigma_min(J_F)^2``). (c) If ``J_F`` on the optimum's free
set has full row rank (the generic case; then ``lambda*`` is unique and, by (a), ``lambda_k ->
lambda*``), a neighbourhood of ``lambda*`` meets only the finitely many polyhedral pieces whose
closure contains it, so (b) ends the run after finitely many steps (one more step absorbs the
``mu`` perturbation). In practice the exact line search crosses all breakpoints between the warm
start and the optimal pattern at once. Where ``J_F`` is rank-deficient at the optimum,
``lambda*`` is not unique and may be huge; the face polish below ends the run. Measured
(``benchmarks/pdnn_methods.py --methods newton``): paper circle warm median 1 step, max 2;
``random_iiwa_qps`` cold max 3; ``hard_iiwa_qps`` cold median 2, p99 9, max 18 (15 of the 300
end in the face polish). The cap ``NEWTON_MAX_ITER = 200`` turns anything beyond into status
``"max_iter"`` (never a false ``"optimal"``).

*Floating-point safeguards* (each keeps the fixed point; none fires on a well-posed problem):

- ``mu`` keeps ``M`` invertible when fewer than ``m`` joints are free or the arm is singular;
  the exact line search then moves along the (near-)null direction only up to the breakpoints
  that matter.
- A column of ``J`` shorter than ``DEAD_REL = 1e-12`` of the longest (the position Jacobian of a
  joint whose axis passes through the end effector is ~1e-17, rounding of the kinematics) moves
  ``J u`` by less than rounding; its ``z_j`` would be that rounding times ``|lambda|``. Such a
  joint is held at ``clip(0)``, its value at the optimum up to that rounding.
- A search ray on which ``phi'`` stays positive past the last breakpoint is a Farkas direction:
  with the certificate the run ends ``"infeasible"``; without it (a rounding-level slope on a
  feasible problem) the step stops at the last breakpoint instead of throwing ``lambda`` away.
- Near a singular free set ``lambda*`` can be ~1e10, and ``z = -J^T lambda / k`` then carries
  ``|lambda| * 1e-16`` of rounding that no step removes. When the residual has not halved in
  ``STALL_STEPS = 3`` steps (or at the cap, or when no ascent is left), ``u`` is recovered on
  the identified face by the shared polish (:func:`ftik.solvers.dual_newton_core.polish`:
  bound and dead joints held, the free ones the minimum-norm solution of ``J_F u_F = v_d -
  J_A u_A`` by a Jacobi SVD, a free joint that leaves its box held at its bound and the face
  solved again). It is accepted only as a certified KKT point: inside the box, ``max|J u - v_d|
  <= tol`` (plus the rounding of evaluating ``J u``), and a multiplier ``lambda'`` at which
  ``u_F = -J_F^T lambda' / k`` and the first-order optimality gap is at most ``5 tol (1 +
  |u|^2)`` (so ``|u|^2 <= |u*|^2 + 10 tol (1 + |u|^2)``); ``lambda`` is then ``lambda'`` and
  ``info["polished"]`` says so. The certificate is what makes it safe: a wrong face is
  rejected.
- If that polish fails and the run was warm-started, ``lambda`` restarts once from 0 (the
  fixed point does not depend on the start): a warm start from an unrelated tick can leave
  ``lambda`` on a rounding plateau that a cold start never meets.

*Stopping rule.* ``max|g| <= tol`` and the duality gap ``-lambda^T g / k <= tol``. By weak
duality ``(k/2)|u|^2 + lambda^T g = q(lambda) <= (k/2)|u*|^2``, so then ``|u|^2 <= |u*|^2 +
2 tol``: the returned ``u`` is within ``2 tol`` of the optimal cost, not merely feasible. ``u`` is
in the box exactly (locked joints exactly 0) and ``P(u - k u - J^T lambda) = u`` holds exactly.

The Farkas certificate (``certify``) is tested on every ``g`` and on every unbounded search
ray. The compiled kernel is :func:`pdnn_solve_kernel` (njit, callable from other njit code).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ...layout import constant
from ..dual_newton_core import (
    POLISHED,
    RAY_INFEASIBLE,
    SINGULAR,
    Array,
    BoolArray,
    certifies_infeasible,
    dual_point,
    newton_step,
    polish,
)  # fmt: skip
from .status import CAPPED, DIVERGED, INFEASIBLE, OPTIMAL

#: Default KKT residual tolerance [rad/s, m/s].
TOLERANCE = 1e-10
#: ``polish``'s flag as a numpy bool (a Python bool would be a numba literal: one more compile).
_YES = constant(True)
#: Default step cap of the preconditioned network (measured worst case: module doc).
NEWTON_MAX_ITER = 200
#: Tikhonov floor of the preconditioner, relative to ``trace(J_U J_U^T) / k``.
MU_REL = 1e-13
#: A Jacobian column shorter than this fraction of the longest is treated as exactly zero.
DEAD_REL = 1e-12
#: The face polish's certified gap may be at most this times ``tol (1 + |u|^2)``: then
#: ``|u|^2 <= |u*|^2 + 10 tol (1 + |u|^2)``.
POLISH_GAP_FACTOR = 5.0
#: Steps without halving the residual after which the face polish is tried.
STALL_STEPS = 3


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _col_norm2(jac: Array, j: int) -> float:  # pragma: no cover - compiled
    s = 0.0
    for i in range(jac.shape[0]):
        s += jac[i, j] * jac[i, j]
    return s


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _polish_face(
    jac: Array, v: Array, lo: Array, hi: Array, z: Array, lam: Array, k: float, dead: BoolArray, tol: float, u: Array
) -> bool:  # pragma: no cover - compiled
    """The shared face polish (:func:`ftik.solvers.dual_newton_core.polish`) at the network's
    ``z`` (n,) and ``lam`` (m,), in ``exact``'s convention (``lambda / k``), with the equality
    bound ``tol`` and the gap bound ``POLISH_GAP_FACTOR tol``. On a certified optimum writes
    ``u`` and ``lam = k lambda'`` (the certified multiplier in the network's scale) and returns
    True; else leaves both unchanged."""
    m = lam.shape[0]
    lam_e = np.empty(m)
    for i in range(m):
        lam_e[i] = lam[i] / k
    if polish(jac, v, lo, hi, z, lam_e, dead, tol, POLISH_GAP_FACTOR * tol, _YES, u, lam_e) != POLISHED:
        return False
    for i in range(m):
        lam[i] = k * lam_e[i]
    return True


@nb.njit(cache=True, error_model="numpy", nogil=True)
def pdnn_solve_kernel(
    jac: Array,
    v: Array,
    lo: Array,
    hi: Array,
    u: Array,
    lam: Array,
    k: float = 1.0,
    tol: float = TOLERANCE,
    max_iter: int = NEWTON_MAX_ITER,
    certify: bool = True,
) -> tuple[int, int, float, float, bool]:  # pragma: no cover - compiled
    r"""The free-set preconditioned PDNN (module doc) to its fixed point.

    Callable from other ``numba.njit`` code (and from Python); allocates only small scratch
    arrays. ``jac``, ``v``, ``lo``, ``hi`` are only read (read-only arrays are accepted).

    Args:
        jac: ``J`` (m, n) [m/rad], C-contiguous float64.
        v: ``v_d`` (m,) [m/s].
        lo, hi: The box (n,) [rad/s], ``lo <= hi`` (``lo == hi``: a locked joint).
        u: (n,) output: the projected point ``u = P_Omega(-J^T lambda / k)`` at the final
            ``lambda`` (in the box exactly; locked joints exactly at their bound), or the face
            polish's certified optimum. Its input value is not read: given ``lambda`` the fast
            ``u``-subsystem's equilibrium is computed exactly.
        lam: (m,) in/out: the warm ``lambda`` of (7) on input (zeros for a cold start), the final
            one on output (the multiplier of :mod:`ftik.solvers.exact` is ``lam / k``; after a
            polish the certified one).
        k: The network's ``k`` (> 0).
        tol: Stop when ``max|J u - v| <= tol`` [m/s] and the duality gap
            ``-lambda^T (J u - v) / k <= tol`` (then ``|u|^2 <= |u*|^2 + 2 tol``).
        max_iter: Cap on steps (each step: one preconditioned Euler step with exact line search).
        certify: Stop with code 3 when a Farkas certificate proves ``J u = v`` unreachable in
            the box (tested on ``g = J u - v`` every step, and on an unbounded search ray).

    Returns:
        ``(code, steps, residual, tau, polished)``: ``code`` 0 optimal, 1 step cap hit (or no
        progress left), 2 non-finite state, 3 infeasible (certified); ``steps`` the number of
        ``lambda`` updates; ``residual`` the final ``max|J u - v|`` [m/s]; ``tau`` the fast time
        travelled, ``sum_k t_k``; ``polished`` whether ``u`` came from the face polish. On
        ``code != 0`` the caller should not reuse ``(u, lam)`` as a warm start.
    """
    m, n = jac.shape
    ik = 1.0 / k
    z = np.empty(n)
    a = np.empty(n)
    g = np.empty(m)
    d = np.empty(m)
    mat = np.empty((m, m))
    # Tikhonov floor of the preconditioner, relative to the unlocked Gram's trace: it keeps the
    # factorisation defined on a rank-deficient free set (< m free joints or a singular arm) and
    # is far below sigma_min^2 of any free set the accuracy tests cover.
    tr = 0.0
    cmax = 0.0
    for j in range(n):
        cn = _col_norm2(jac, j)
        cmax = max(cmax, cn)
        if lo[j] < hi[j]:
            tr += cn
    mu = MU_REL * tr * ik
    # A column below DEAD_REL of the largest (the position Jacobian of a joint whose axis passes
    # through the end effector is ~1e-17, rounding of the kinematics) moves J u by less than
    # rounding: its u_j = clip(-J_j^T lambda / k) is rounding noise times |lambda|, which is huge
    # near a singular pose. Such a joint is held at clip(0) (its value at the exact optimum up
    # to that rounding) and left out of the free set.
    dead_tol = DEAD_REL * DEAD_REL * cmax
    dead = np.zeros(n, dtype=np.bool_)
    for j in range(n):
        dead[j] = lo[j] < hi[j] and _col_norm2(jac, j) <= dead_tol
    steps = 0
    tau = 0.0
    code = CAPPED
    polished = False
    restarted = True  # a restart from lambda = 0 only helps a warm start (below)
    for i in range(m):
        if lam[i] != 0.0:
            restarted = False
    best = math.inf
    since = 0
    re = 0.0
    while True:
        # u-half-step: the u-subsystem's equilibrium for the current lambda, u = P(-J^T lam / k)
        # (for k = 1 exactly one explicit Euler step of (7) with unit step), and g = J u - v.
        re, gap = dual_point(jac, v, lo, hi, lam, ik, dead, z, u, g)
        if not (math.isfinite(re) and math.isfinite(gap)):
            code = DIVERGED
            break
        if re <= tol and gap <= tol:
            code = OPTIMAL
            break
        # Stall guard: near a singular free set the multiplier can be huge, and z = -J^T lam / k
        # then carries |lam| * 1e-16 of rounding that no further step removes. When the residual
        # has not halved in STALL_STEPS steps, recover u on the identified face stably.
        if re < 0.5 * best:
            best = re
            since = 0
        else:
            since += 1
        if since >= STALL_STEPS or steps >= max_iter:
            since = 0
            if _polish_face(jac, v, lo, hi, z, lam, k, dead, tol, u):
                code = OPTIMAL
                polished = True
                break
            if not restarted and steps < max_iter:
                # A warm start from an unrelated tick can leave lambda where the rounding
                # floor is far above tol: restart once from lambda = 0 (same fixed point)
                restarted = True
                best = math.inf
                for i in range(m):
                    lam[i] = 0.0
                continue
        if steps >= max_iter:
            break
        if certify and certifies_infeasible(jac, v, lo, hi, g):
            code = INFEASIBLE
            break
        if mu == 0.0:  # nothing can move (every joint locked, or J_U = 0) and g != 0: stuck
            break
        # lambda-step: d = (J_F J_F^T / k + mu I)^{-1} g on the current free set (no Gram
        # floor: mat stands in for the unread Gram), then the exact line search along d
        t, outcome = newton_step(jac, v, lo, hi, z, g, dead, ik, mu, mat, 0.0, mat, d, a)
        if outcome == SINGULAR:
            code = DIVERGED
            break
        if outcome == RAY_INFEASIBLE:
            if certify:
                code = INFEASIBLE
                break
            # the network's own behaviour on an infeasible problem: lambda runs away
            t = max(t, 1.0)
        # RAY_FLAT: q grows along d by rounding only (no certificate): stop at the last
        # breakpoint, where q is within rounding of its supremum on the ray, rather than
        # throwing lambda to infinity, which would drown the free joints' z in rounding
        if t == 0.0:  # no ascent left in floating point: last resort, the face polish
            if _polish_face(jac, v, lo, hi, z, lam, k, dead, tol, u):
                code = OPTIMAL
                polished = True
            break
        for i in range(m):
            lam[i] += t * d[i]
        tau += t
        steps += 1
    if polished:
        re = 0.0
        for i in range(m):
            e = -v[i]
            for j in range(n):
                e += jac[i, j] * u[j]
            re = max(re, abs(e))
    return code, steps, re, tau, polished
