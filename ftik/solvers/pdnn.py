r"""The primal–dual neural network (7) of Li et al. 2020 as a QP backend (``"pdnn"``).

The network

.. math::

    \epsilon \dot u = -u + P_\Omega(u - k u - J^T\lambda), \qquad
    \epsilon \dot\lambda = J u - v_d                                        \tag{7}

has as equilibria exactly the KKT points (8) of the fault-set QP (6): ``P_Omega(u - k u -
J^T lambda) = u`` and ``J u = v_d``. For any ``k > 0`` the fixed point ``u`` is the optimum of
(6) and ``lambda / k`` its multiplier in the convention of :mod:`ftik.solvers.exact`
(``u = clip(-J^T lambda_exact, u_lo, u_hi)``).

Two integrators of the same network (``method=``)
-------------------------------------------------
``"newton"`` (default): the free-set preconditioned network below, a few steps per tick on every
problem met so far (SPEC §3, "Conditioning"). ``"euler"``: the paper's network (7) as it stands,
explicit Euler with a fixed step (section "Plain Euler"), kept selectable for comparison: its step
count grows like ``kappa(J_F)^2`` and it cannot finish near-singular problems.

Preconditioned network (``method="newton"``)
--------------------------------------------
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
2. ``lambda``-step: ``lambda += t_k d`` with ``d = M^{-1} g`` (Cholesky of the m×m ``M`` on the
   current free set) and ``t_k`` from an *exact line search*: ``t_k = argmax_{t >= 0}
   q(lambda + t d)``. ``phi'(t) = d^T (J u(lambda + t d) - v_d)`` is piecewise linear and
   non-increasing with at most ``2n`` breakpoints (a joint's ``z_j`` crossing a bound); they are
   walked in order and the root is interpolated exactly. On the right free set ``t_k = 1``.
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
(``benchmarks/pdnn_methods.py``): paper circle warm median 1 step, max 2; ``random_iiwa_qps``
cold max 3; ``hard_iiwa_qps`` cold median 2, p99 8, max 18. The cap ``NEWTON_MAX_ITER = 200``
turns anything beyond into status ``"max_iter"`` (never a false ``"optimal"``).

*Floating-point safeguards* (each keeps the fixed point; none fires on a well-posed problem):

- ``mu`` keeps ``M`` invertible when fewer than ``m`` joints are free or the arm is singular;
  the exact line search then moves along the (near-)null direction only up to the breakpoints
  that matter.
- A column of ``J`` shorter than ``DEAD_REL = 1e-12`` of the longest (the position Jacobian of a
  joint whose axis passes through the end effector is ~1e-17, rounding of the kinematics) moves
  ``J u`` by less than rounding; its ``z_j`` would be that rounding times ``|lambda|``. Such a
  joint is held at ``clip(0)``, its value at the optimum up to that rounding.
- A search ray on which ``phi'`` stays positive past the last breakpoint is a Farkas direction:
  with the certificate below the run ends ``"infeasible"``; without it (a rounding-level slope on
  a feasible problem) the step stops at the last breakpoint instead of throwing ``lambda`` away.
- Near a singular free set ``lambda*`` can be ~1e10, and ``z = -J^T lambda / k`` then carries
  ``|lambda| * 1e-16`` of rounding that no step removes. When the residual has not halved in
  ``STALL_STEPS = 3`` steps (or at the cap, or when no ascent is left), ``u`` is recovered on
  the identified face: joints with ``z_j`` outside their box at ``clip(z_j)``, the others the
  minimum-norm least-squares solution of ``J_F u_F = v_d - J_A u_A`` (LAPACK, backward stable; a
  free joint that this puts outside its box is held at the bound and the solve repeated). It is
  accepted only as a verified KKT point: inside the box, ``max|J u - v_d| <= tol``, and an
  explicit multiplier ``lambda'`` (``lambda`` corrected by the minimum-norm ``delta`` that
  reproduces ``u_F``, plus, when ``J_F^T`` has a one-dimensional null space, the smallest shift
  along it that puts every bound joint beyond its bound) at which ``u = P(-J^T lambda' / k)``
  holds to rounding and ``|lambda'^T (J u - v_d)| / k <= 5 tol`` (so ``|u|^2 <= |u*|^2 + 10
  tol``); ``info["polished"]``, :func:`_polish_face`. The check is what makes it safe: tried
  after *every* step it still returns the optimum on all 450 generated problems, cold and
  warm-chained (measured); a wrong face is rejected.

- If that polish fails and the run was warm-started, ``lambda`` restarts once from 0 (the
  fixed point does not depend on the start): a warm start from an unrelated tick can leave
  ``lambda`` on a rounding plateau that a cold start never meets.

*Stopping rule.* ``max|g| <= tol`` and the duality gap ``-lambda^T g / k <= tol``. By weak
duality ``(k/2)|u|^2 + lambda^T g = q(lambda) <= (k/2)|u*|^2``, so then ``|u|^2 <= |u*|^2 +
2 tol``: the returned ``u`` is within ``2 tol`` of the optimal cost, not merely feasible. ``u`` is
in the box exactly (locked joints exactly 0) and ``P(u - k u - J^T lambda) = u`` holds exactly.

The compiled core is :func:`pdnn_solve_kernel` (njit, callable from other njit code).

Plain Euler (``method="euler"``, the paper's network)
------------------------------------------------------
As a solver the network runs in its own *fast time* ``tau = t / eps``, where (7) reads
``du/dtau = -u + P(...)``, ``dlambda/dtau = J u - v_d``: ``eps`` drops out of the trajectory's
shape and of its fixed point and only sets the real-time constant (the analog network would
need ``eps * tau`` seconds; reported as ``info["network_time_s"]``). The fast-time system is
integrated by **explicit Euler** with step ``h``:

.. math::

    w_k = P_\Omega((1-k)u_k - J^T\lambda_k), \quad
    u_{k+1} = u_k + h (w_k - u_k), \quad \lambda_{k+1} = \lambda_k + h (J u_k - v_d).

This is the trajectory of (7) itself (no preconditioning, no acceleration): each step is a real
time step ``eps * h`` of the network. Linearised on a fixed free set, a singular value ``sigma``
of ``J_F`` gives the eigenvalues ``mu`` of ``mu^2 + k mu + sigma^2 = 0``; explicit Euler is
stable for ``h < min(2, 2/k, k / sigma_max^2)``. The step is
``h = step * min(k / lambda_max(J_U J_U^T), 2 / max(1, k))`` with ``J_U`` the columns of the
joints that are not locked (locked joints are always clipped, so they never enter the feedback
loop) and ``step = 0.88`` by default: the fastest-converging fraction on the iiwa (on the paper
circle's 30 000 QPs the mean step count is lowest at 0.88, the median at 0.85–0.88; the largest
stable step converges more slowly because its complex modes barely contract). ``lambda_max``
comes from closed-form eigenvalues for ``m <= 3``, from LAPACK otherwise. The initial command is
projected into the box (a choice of initial state, so that a locked joint starts, and stays, at
exactly 0).

Convergence is linear; the slowest mode contracts by about ``step * sigma_min^2 / sigma_max^2``
of the free Jacobian per step, so the step count grows like ``kappa(J_F)^2``: ~125 steps per tick
warm-started on the paper circle (cold ~250), but ~10^5 for a random ``J`` with ``kappa ~ 100``
and more than 10^7 for a nearly singular free set, where the cap ``max_iter`` ends the run with
status ``"max_iter"`` (never a silently wrong ``"optimal"``). One step is one fused pass over the
joints (~18 ns for 3×7 with ``m = 3`` unrolled).

Its stopping rule (the KKT residual of (8)): stop at the first iterate with ``max(max|u - w|,
max|J u - v_d|) <= tol`` (both absolute, in rad/s and m/s), where ``w = P_Omega((1-k)u - J^T
lambda)``. The backend returns ``w``, the *projected* point: it lies in the box exactly, so
locked joints (``lower == upper``) are exactly their bound value (0), and ``max|J w - v_d| <=
tol (1 + ||J||_inf)``. With ``k = 1`` the projection equation holds exactly at ``(w, lambda)``.
The default ``tol = 1e-10`` keeps ``w`` within 1e-6 of the exact optimum on the iiwa's problems
and on random well-posed ones (the error is about ``tol / sigma_min^2`` of the free Jacobian).

Statuses and infeasibility (both methods)
-----------------------------------------
``"optimal"`` (stopping rule met), ``"max_iter"`` (the cap was hit),
``"infeasible"``, ``"diverged"`` (a non-finite state). On an infeasible problem (7) never
converges: ``lambda`` grows without bound while ``u`` settles at ``argmin_box g^T J u`` with
``g = J u - v_d`` the shortfall. Rather than spend the whole cap, the loop tests a Farkas
certificate (``detect_infeasible``, on by default; every 32 steps for ``"euler"``, every step and
on every unbounded search ray for ``"newton"``): if
``sum_j min(c_j lo_j, c_j hi_j) > g^T v_d`` for ``c = J^T g`` (by a relative margin 1e-9), no point
of the box meets ``J u = v_d``, and the run stops with ``"infeasible"``. This is a stopping test
only — it does not alter the trajectory — and it can never fire on a feasible problem. Either way
the status is not ``"optimal"`` and the registry substitutes the least-squares fallback. A
non-converged state is not kept for warm starting.

The loops are compiled by numba with ``cache=True``; the first call compiles them (or loads
them from the cache). Call :func:`warmup` to pay that cost up front and measure it.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

BoolArray = NDArray[np.bool_]

#: Default KKT residual tolerance [rad/s, m/s].
TOLERANCE = 1e-10
#: Default iteration cap (fast-time Euler steps). A cold start on the iiwa needs ~10^2–10^3.
MAX_ITER = 100_000
#: Default step as a fraction of the explicit-Euler stability bound.
STEP = 0.88
#: Default step cap of the preconditioned network (measured worst case: module doc).
NEWTON_MAX_ITER = 200
#: Tikhonov floor of the preconditioner, relative to ``trace(J_U J_U^T) / k``.
MU_REL = 1e-13
#: A Jacobian column shorter than this fraction of the longest is treated as exactly zero.
DEAD_REL = 1e-12
#: Relative singular-value cut-off of the least-squares solves in the face polish.
POLISH_RCOND = 1e-14
#: A shifted multiplier in the face polish is accepted while ``|lambda'^T (J x - v)| / k`` is at
#: most this times ``tol``: then ``|x|^2 <= |u*|^2 + 10 tol`` (1e-9, the SPEC §7 margin).
POLISH_GAP_FACTOR = 5.0
#: Steps without halving the residual after which the face polish is tried.
STALL_STEPS = 3

_OPTIMAL, _MAX_ITER, _DIVERGED, _INFEASIBLE = 0, 1, 2, 3
_STATUS = {_OPTIMAL: "optimal", _MAX_ITER: "max_iter", _DIVERGED: "diverged", _INFEASIBLE: "infeasible"}
#: Iterations between two evaluations of the infeasibility certificate.
CERTIFICATE_EVERY = 32
#: Relative margin the certificate must clear (rounding can never fake it).
CERTIFICATE_MARGIN = 1e-9


@nb.njit(cache=True)
def _lambda_max_gram(jac: Array, lo: Array, hi: Array) -> float:  # pragma: no cover - compiled
    """Largest eigenvalue of ``J_U J_U^T`` (U: joints with ``lo < hi``)."""
    m, n = jac.shape
    g = np.zeros((m, m))
    for j in range(n):
        if lo[j] < hi[j]:
            for a in range(m):
                for b in range(a, m):
                    g[a, b] += jac[a, j] * jac[b, j]
    for a in range(m):
        for b in range(a):
            g[a, b] = g[b, a]
    if m == 1:
        return g[0, 0]
    if m == 2:
        tr = g[0, 0] + g[1, 1]
        d = 0.5 * (g[0, 0] - g[1, 1])
        return 0.5 * tr + math.sqrt(d * d + g[0, 1] * g[0, 1])
    if m == 3:
        # closed-form eigenvalues of a symmetric 3x3 matrix (trigonometric method)
        p1 = g[0, 1] ** 2 + g[0, 2] ** 2 + g[1, 2] ** 2
        q = (g[0, 0] + g[1, 1] + g[2, 2]) / 3.0
        p2 = (g[0, 0] - q) ** 2 + (g[1, 1] - q) ** 2 + (g[2, 2] - q) ** 2 + 2.0 * p1
        if p2 <= 1e-300:
            return q
        p = math.sqrt(p2 / 6.0)
        b00, b11, b22 = (g[0, 0] - q) / p, (g[1, 1] - q) / p, (g[2, 2] - q) / p
        b01, b02, b12 = g[0, 1] / p, g[0, 2] / p, g[1, 2] / p
        det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
        r = min(1.0, max(-1.0, 0.5 * det))
        # 1e-12 relative margin: the bound must not fall below the true value by rounding
        return (q + 2.0 * p * math.cos(math.acos(r) / 3.0)) * (1.0 + 1e-12)
    return np.linalg.eigvalsh(g)[-1] * (1.0 + 1e-12)


@nb.njit(cache=True)
def pdnn_kernel(
    jac: Array,
    v: Array,
    lo: Array,
    hi: Array,
    u0: Array,
    lam0: Array,
    k: float,
    step: float,
    tol: float,
    max_iter: int,
    certify: bool = True,
) -> tuple[Array, Array, Array, int, float, float, int, float]:  # pragma: no cover - compiled
    """Explicit Euler of (7) in fast time until the KKT residual of (8) is below ``tol``.

    Args:
        jac: ``J`` (m, n) [m/rad]. v: ``v_d`` (m,) [m/s]. lo, hi: box (n,) [rad/s].
        u0, lam0: initial state (n,), (m,); ``u0`` is first projected into the box.
        k: the network's ``k`` (> 0). step: fraction of the stability bound for ``h``.
        tol: KKT residual tolerance. max_iter: cap on Euler steps.
        certify: every ``CERTIFICATE_EVERY`` steps, test the Farkas certificate of
            infeasibility with ``y = -(J u - v)`` and stop with status 3 if it holds.

    Returns:
        ``(u, w, lam, iterations, res_projection, res_equality, status_code, h)`` where ``u`` is
        the final state, ``w = P((1-k)u - J^T lam)`` the projected point, the residuals
        ``max|u - w|`` and ``max|J u - v|`` at the final state.
    """
    m, n = jac.shape
    u = np.minimum(np.maximum(u0, lo), hi)  # the initial command, projected into the box
    lam = lam0.copy()
    w = np.empty(n)
    g = np.empty(m)
    lmax = _lambda_max_gram(jac, lo, hi)
    hcap = 2.0 / max(1.0, k)
    h = step * (min(k / lmax, hcap) if lmax > 0.0 else hcap)
    one_k = 1.0 - k
    it = 0
    rp = 0.0
    re = 0.0
    status = _MAX_ITER
    # One fused pass over the joints per step computes w = P((1-k)u - J^T lam) and g = J u - v
    # at the same (old) state, then both are updated: explicit Euler. m = 3 (position tasks) keeps
    # lambda and g in registers (3x faster than the generic loop).
    if m == 3:
        j0, j1, j2 = jac[0], jac[1], jac[2]
        l0, l1, l2 = lam[0], lam[1], lam[2]
        g0 = g1 = g2 = 0.0
        while True:
            rp = 0.0
            g0, g1, g2 = -v[0], -v[1], -v[2]
            for j in range(n):
                uj = u[j]
                z = one_k * uj - (j0[j] * l0 + j1[j] * l1 + j2[j] * l2)
                if z < lo[j]:
                    z = lo[j]
                elif z > hi[j]:
                    z = hi[j]
                w[j] = z
                d = abs(uj - z)
                if d > rp:
                    rp = d
                g0 += j0[j] * uj
                g1 += j1[j] * uj
                g2 += j2[j] * uj
            re = max(abs(g0), abs(g1), abs(g2))
            if rp <= tol and re <= tol:
                status = _OPTIMAL
                break
            if it >= max_iter:
                break
            if (it & 255) == 255 and not math.isfinite(l0 + l1 + l2 + re):
                status = _DIVERGED
                break
            if certify and it % CERTIFICATE_EVERY == CERTIFICATE_EVERY - 1:
                g[0], g[1], g[2] = g0, g1, g2
                if _certifies_infeasible(jac, v, lo, hi, g):
                    status = _INFEASIBLE
                    break
            for j in range(n):
                u[j] += h * (w[j] - u[j])
            l0 += h * g0
            l1 += h * g1
            l2 += h * g2
            it += 1
        lam[0], lam[1], lam[2] = l0, l1, l2
    else:
        while True:
            rp = 0.0
            for i in range(m):
                g[i] = -v[i]
            for j in range(n):
                uj = u[j]
                z = one_k * uj
                for i in range(m):
                    z -= jac[i, j] * lam[i]
                    g[i] += jac[i, j] * uj
                if z < lo[j]:
                    z = lo[j]
                elif z > hi[j]:
                    z = hi[j]
                w[j] = z
                d = abs(uj - z)
                if d > rp:
                    rp = d
            re = 0.0
            for i in range(m):
                if abs(g[i]) > re:
                    re = abs(g[i])
            if rp <= tol and re <= tol:
                status = _OPTIMAL
                break
            if it >= max_iter:
                break
            if (it & 255) == 255 and not (math.isfinite(re) and np.all(np.isfinite(lam))):
                status = _DIVERGED
                break
            if certify and it % CERTIFICATE_EVERY == CERTIFICATE_EVERY - 1:
                if _certifies_infeasible(jac, v, lo, hi, g):
                    status = _INFEASIBLE
                    break
            for j in range(n):
                u[j] += h * (w[j] - u[j])
            for i in range(m):
                lam[i] += h * g[i]
            it += 1
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(lam)) and np.all(np.isfinite(u))):
        status = _DIVERGED
    return u, w, lam, it, rp, re, status, h


@nb.njit(cache=True)
def _certifies_infeasible(jac: Array, v: Array, lo: Array, hi: Array, g: Array) -> bool:  # pragma: no cover
    r"""Farkas: no ``u`` in the box has ``J u = v`` if, for ``c = J^T g``,
    :math:`\sum_j \min(c_j lo_j, c_j hi_j) > g^T v` (every box point has ``g^T J u = c^T u`` at least
    the left side). On an infeasible problem (7) drives ``u`` to ``argmin_box g^T J u`` with
    ``g = J u - v`` the limiting shortfall, where the inequality holds by ``|g|^2``; on a feasible one
    it can never hold. Required with a relative margin ``CERTIFICATE_MARGIN``."""
    m, n = jac.shape
    lhs = 0.0
    scale = 0.0
    for j in range(n):
        c = 0.0
        for i in range(m):
            c += jac[i, j] * g[i]
        a, b = c * lo[j], c * hi[j]
        lhs += min(a, b)
        scale += max(abs(a), abs(b))
    gv = 0.0
    for i in range(m):
        gv += g[i] * v[i]
    scale += abs(gv)
    return lhs - gv > CERTIFICATE_MARGIN * scale and scale > 0.0


@nb.njit(cache=True)
def _slope(
    jac: Array, v: Array, lo: Array, hi: Array, z: Array, c: Array, d: Array, t: float
) -> float:  # pragma: no cover - compiled
    r"""``phi'(t) = d^T (J u(t) - v)`` with ``u_j(t) = clip(z_j + t c_j, lo_j, hi_j)``: the derivative
    of the dual ``q`` along the ray ``lambda + t d`` (piecewise linear, non-increasing in ``t``)."""
    m, n = jac.shape
    f = 0.0
    for i in range(m):
        f -= d[i] * v[i]
    for j in range(n):
        y = z[j] + t * c[j]
        if y < lo[j]:
            y = lo[j]
        elif y > hi[j]:
            y = hi[j]
        a = 0.0
        for i in range(m):
            a += jac[i, j] * d[i]
        f += a * y
    return f


@nb.njit(cache=True)
def _exact_line_search(
    jac: Array, v: Array, lo: Array, hi: Array, z: Array, c: Array, d: Array
) -> tuple[float, bool]:  # pragma: no cover - compiled
    r"""Maximise the concave piecewise-quadratic ``phi(t) = q(lambda + t d)`` over ``t >= 0``.

    ``phi'`` is piecewise linear with breakpoints where some ``z_j + t c_j`` crosses ``lo_j`` or
    ``hi_j`` (at most ``2n``); walk them in increasing order until ``phi'`` changes sign, then
    interpolate linearly (exact on that segment). Returns ``(t, unbounded)``: ``unbounded`` when
    ``phi' > 0`` beyond the last breakpoint, where every joint that moves is clipped and ``phi``
    grows linearly for ever (``d`` is then a Farkas direction, see :func:`_certifies_infeasible`);
    ``t`` is then the last breakpoint (0 if none).
    """
    n = z.shape[0]
    t0 = 0.0
    f0 = _slope(jac, v, lo, hi, z, c, d, 0.0)
    if not f0 > 0.0:  # no ascent left along d (rounding floor): stay
        return 0.0, False
    for _ in range(2 * n + 1):
        t1 = math.inf
        for j in range(n):
            cj = c[j]
            if cj != 0.0 and lo[j] < hi[j]:
                b = (lo[j] - z[j]) / cj
                if t0 < b < t1:
                    t1 = b
                b = (hi[j] - z[j]) / cj
                if t0 < b < t1:
                    t1 = b
        if t1 == math.inf:
            return t0, True
        f1 = _slope(jac, v, lo, hi, z, c, d, t1)
        if f1 <= 0.0:
            return t0 + (t1 - t0) * (f0 / (f0 - f1)), False
        t0, f0 = t1, f1
    return t0, False  # not reached: at most 2n breakpoints


@nb.njit(cache=True, inline="always")
def _sign_violation(xj: float, lo: float, hi: float, skip: bool, zj: float, slack: float) -> float:  # pragma: no cover
    """How far a joint held at a bound is from satisfying its KKT sign (> 0: violated)."""
    if skip or lo == hi:
        return 0.0
    if xj == lo:
        return zj - lo - slack
    return hi - slack - zj


@nb.njit(cache=True)
def _null_vector(jac: Array, free: BoolArray) -> Array:  # pragma: no cover - compiled
    """The unit vector spanning the null space of ``J_F^T`` if that space is one-dimensional
    (singular values below 1e-14 of the largest count as zero), else an empty array."""
    m, n = jac.shape
    nf = 0
    for j in range(n):
        nf += free[j]
    jf = np.zeros((m, max(nf, 1)))
    c = 0
    for j in range(n):
        if free[j]:
            jf[:, c] = jac[:, j]
            c += 1
    uu, sv, _ = np.linalg.svd(jf)
    rank = 0
    for i in range(sv.shape[0]):
        if sv[i] > 1e-14 * sv[0]:
            rank += 1
    if nf == 0 or rank != m - 1:
        return np.empty(0)
    return uu[:, m - 1].copy()


@nb.njit(cache=True)
def _polish_face(
    jac: Array, v: Array, lo: Array, hi: Array, z: Array, lam: Array, k: float, dead: BoolArray, tol: float, u: Array
) -> bool:  # pragma: no cover - compiled
    r"""Primal recovery on the face the network identified, verified by the KKT conditions (8).

    Joints with ``z_j`` outside ``(lo_j, hi_j)`` (and locked or dead ones) are held at
    ``clip(z_j)`` (the set A), the others (F) take the minimum-norm least-squares solution of
    ``J_F u_F = v - J_A u_A`` (LAPACK ``gelsd``, backward stable: no ``|lambda|`` rounding). On the
    optimal face this is ``P(-J^T lambda*)`` evaluated stably. Accepted only if

    * ``u_F`` is inside its box and ``max|J u - v| <= tol``, and
    * the multiplier is consistent: with ``delta`` the minimum-norm least-squares solution of
      ``J_F^T delta = u_F - z_F`` (which must hold, to rounding) and ``z' = z + J^T delta`` (= ``-J^T lambda' / k`` for
      ``lambda' = lambda - k delta``), every joint of A that is not locked or dead lies beyond its
      bound, ``z'_j <= lo_j`` at ``lo`` and ``z'_j >= hi_j`` at ``hi`` (to rounding of ``z``).
      Then ``u = P(-J^T lambda' / k)`` up to that rounding: a KKT point, the optimum.

    Writes ``u`` and returns True on acceptance; else ``u`` is left unchanged.
    """
    m, n = jac.shape
    free = np.zeros(n, dtype=np.bool_)
    x = np.empty(n)
    for j in range(n):
        free[j] = lo[j] < z[j] < hi[j] and not dead[j]
        x[j] = min(max(z[j], lo[j]), hi[j])
    delta = np.zeros(m)
    # A free joint whose least-squares value leaves its box sits on the bound at the optimum
    # (z_j within rounding of it, a degenerate joint): hold it there and solve again. Each pass
    # fixes at least one joint, so at most n passes; the KKT check below rejects a wrong face.
    for _ in range(n + 1):
        nf = 0
        for j in range(n):
            nf += free[j]
        r = v.copy()
        for j in range(n):
            if not free[j]:
                for i in range(m):
                    r[i] -= jac[i, j] * x[j]
        if nf == 0:
            break
        jf = np.empty((m, nf))
        c = 0
        for j in range(n):
            if free[j]:
                jf[:, c] = jac[:, j]
                c += 1
        sol = np.linalg.lstsq(jf, r, POLISH_RCOND)[0]
        moved = False
        c = 0
        for j in range(n):
            if free[j]:
                if sol[c] < lo[j] or sol[c] > hi[j]:
                    x[j] = lo[j] if sol[c] < lo[j] else hi[j]
                    free[j] = False
                    moved = True
                else:
                    x[j] = sol[c]
                c += 1
        if moved:
            continue
        dz = np.empty(nf)
        c = 0
        for j in range(n):
            if free[j]:
                dz[c] = x[j] - z[j]
                c += 1
        # minimum-norm correction; the checks below (not this solve) decide acceptance
        delta[:] = np.linalg.lstsq(np.ascontiguousarray(jf.T), dz, POLISH_RCOND)[0]
        break
    for i in range(m):
        e = -v[i]
        for j in range(n):
            e += jac[i, j] * x[j]
        if not abs(e) <= tol:
            return False
    # KKT sign check at z' = z + J^T delta; where J_F^T has a one-dimensional null space (rank
    # m - 1: an elbow or wrist straight) the multiplier is free along its null vector w, and the
    # check asks for one shift s with every bound joint beyond its bound at z' - s J^T w.
    zp = np.empty(n)
    slack = np.empty(n)
    ok = True
    for j in range(n):
        zj = z[j]
        sl = 1e-9  # plus the rounding that |lambda| puts into z_j
        for i in range(m):
            zj += jac[i, j] * delta[i]
            sl += 8e-16 * abs(jac[i, j] * lam[i]) / k
        zp[j], slack[j] = zj, sl
        if free[j] and not abs(zj - x[j]) <= sl:  # x_F = -J_F^T lambda' / k must hold: no KKT point
            return False
        if _sign_violation(x[j], lo[j], hi[j], free[j] or dead[j], zj, sl) > 0.0:
            ok = False
    if not ok:
        w = _null_vector(jac, free)
        if w.shape[0] == 0:
            return False
        s_lo, s_hi = -math.inf, math.inf
        for j in range(n):
            if free[j] or dead[j] or lo[j] == hi[j]:
                continue
            a = 0.0
            for i in range(m):
                a += jac[i, j] * w[i]
            # at lo: zp_j - s a <= lo_j + slack; at hi: zp_j - s a >= hi_j - slack
            if x[j] == lo[j]:
                b, sign = zp[j] - lo[j] - slack[j], 1.0  # need s a >= b
            else:
                b, sign = hi[j] - slack[j] - zp[j], -1.0  # need s a <= -b, i.e. -s a >= b
            a *= sign
            if a > 0.0:
                s_lo = max(s_lo, b / a)
            elif a < 0.0:
                s_hi = min(s_hi, b / a)
            elif b > 0.0:
                return False
        if not s_lo <= s_hi:
            return False
        shift = min(max(0.0, s_lo), s_hi)  # the smallest shift that satisfies every sign
        # Re-verify at the explicit multiplier lambda' = lambda - k delta + k shift w: with a
        # large shift the rounding of J_F^T w (assumed 0 above) could otherwise fake the check.
        lamp = np.empty(m)
        for i in range(m):
            lamp[i] = lam[i] - k * delta[i] + k * shift * w[i]
        gap = 0.0
        for i in range(m):
            e = -v[i]
            for j in range(n):
                e += jac[i, j] * x[j]
            gap += abs(lamp[i] * e)
        # lambda'^T (J x - v) bounds (k/2)|x|^2 - (k/2)|u*|^2 once the KKT signs hold at lambda'
        if not gap / k <= POLISH_GAP_FACTOR * tol:
            return False
        for j in range(n):
            zj = 0.0
            sl = 1e-9
            for i in range(m):
                zj -= jac[i, j] * lamp[i] / k
                sl += 8e-16 * abs(jac[i, j] * lamp[i]) / k
            if dead[j] or lo[j] == hi[j]:
                continue
            sl *= 2.0  # the shift may sit on the boundary of the first check's slack
            if free[j] and not abs(zj - x[j]) <= sl:
                return False
            if not free[j] and _sign_violation(x[j], lo[j], hi[j], False, zj, sl) > 0.0:
                return False
    u[:] = x
    return True


@nb.njit(cache=True, inline="always")
def _col_norm2(jac: Array, j: int) -> float:  # pragma: no cover - compiled
    s = 0.0
    for i in range(jac.shape[0]):
        s += jac[i, j] * jac[i, j]
    return s


@nb.njit(cache=True)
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
    r"""The free-set preconditioned PDNN (module doc, "Preconditioned network") to its fixed point.

    Callable from other ``numba.njit`` code (and from Python); allocates only small scratch
    arrays. ``jac``, ``v``, ``lo``, ``hi`` are only read (read-only arrays are accepted).

    Args:
        jac: ``J`` (m, n) [m/rad], C-contiguous float64.
        v: ``v_d`` (m,) [m/s].
        lo, hi: The box (n,) [rad/s], ``lo <= hi`` (``lo == hi``: a locked joint).
        u: (n,) output: the projected point ``u = P_Omega(-J^T lambda / k)`` at the final
            ``lambda`` (in the box exactly; locked joints exactly at their bound). Its input value
            is not read: given ``lambda`` the fast ``u``-subsystem's equilibrium is computed
            exactly.
        lam: (m,) in/out: the warm ``lambda`` of (7) on input (zeros for a cold start), the final
            one on output (the multiplier of :mod:`ftik.solvers.exact` is ``lam / k``).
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
    c = np.empty(n)
    g = np.empty(m)
    d = np.empty(m)
    gram = np.empty((m, m))
    # Tikhonov floor of the preconditioner, relative to the unlocked Gram's trace: it keeps the
    # Cholesky factorisation defined on a rank-deficient free set (< m free joints or a
    # singular arm) and is far below sigma_min^2 of any free set the §7 accuracy test covers.
    tr = 0.0
    cmax = 0.0
    for j in range(n):
        cn = 0.0
        for i in range(m):
            cn += jac[i, j] * jac[i, j]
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
    code = _MAX_ITER
    polished = False
    restarted = True  # a restart from lambda = 0 only helps a warm start (below)
    for i in range(m):
        if lam[i] != 0.0:
            restarted = False
    best = math.inf
    since = 0
    while True:
        # u-half-step: the u-subsystem's equilibrium for the current lambda, u = P(-J^T lam / k)
        # (for k = 1 exactly one explicit Euler step of (7) with unit step), and g = J u - v.
        for i in range(m):
            g[i] = -v[i]
        for j in range(n):
            s = 0.0
            for i in range(m):
                s += jac[i, j] * lam[i]
            zj = -s * ik
            if dead[j]:
                zj = 0.0
            z[j] = zj
            uj = min(max(zj, lo[j]), hi[j])
            u[j] = uj
            for i in range(m):
                g[i] += jac[i, j] * uj
        re = 0.0
        gap = 0.0
        for i in range(m):
            re = max(re, abs(g[i]))
            gap -= lam[i] * g[i]
        gap *= ik
        if not (math.isfinite(re) and math.isfinite(gap)):
            code = _DIVERGED
            break
        if re <= tol and gap <= tol:
            code = _OPTIMAL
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
                code = _OPTIMAL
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
        if certify and _certifies_infeasible(jac, v, lo, hi, g):
            code = _INFEASIBLE
            break
        if mu == 0.0:  # nothing can move (every joint locked, or J_U = 0) and g != 0: stuck
            break
        # lambda-step direction: (J_F J_F^T / k + mu I)^{-1} g on the current free set F, by a
        # Cholesky factorisation in place (lower triangle of gram).
        for a in range(m):
            for b in range(a + 1):
                s = mu if a == b else 0.0
                for j in range(n):
                    if lo[j] < z[j] < hi[j] and not dead[j]:
                        s += jac[a, j] * jac[b, j] * ik
                gram[a, b] = s
        for a in range(m):
            for b in range(a + 1):
                s = gram[a, b]
                for p in range(b):
                    s -= gram[a, p] * gram[b, p]
                if a == b:
                    gram[a, a] = math.sqrt(max(s, mu))  # SPD by construction; guard rounding
                else:
                    gram[a, b] = s / gram[b, b]
        for a in range(m):  # forward substitution L y = g
            s = g[a]
            for p in range(a):
                s -= gram[a, p] * d[p]
            d[a] = s / gram[a, a]
        for a in range(m - 1, -1, -1):  # back substitution L^T d = y
            s = d[a]
            for p in range(a + 1, m):
                s -= gram[p, a] * d[p]
            d[a] = s / gram[a, a]
        for j in range(n):
            s = 0.0
            for i in range(m):
                s += jac[i, j] * d[i]
            c[j] = 0.0 if dead[j] else -s * ik  # a dead joint's z stays 0 along the ray too
        t, unbounded = _exact_line_search(jac, v, lo, hi, z, c, d)
        if unbounded:
            if _certifies_infeasible(jac, v, lo, hi, d):
                if certify:
                    code = _INFEASIBLE
                    break
                # the network's own behaviour on an infeasible problem: lambda runs away
                t = max(t, 1.0)
            # else q grows along d by rounding only (no certificate): stop at the last breakpoint
            # (t0 below), where q is within rounding of its supremum on the ray, rather than
            # throwing lambda to infinity, which would drown the free joints' z in rounding
        if t == 0.0:  # no ascent left in floating point: last resort, the face polish
            if _polish_face(jac, v, lo, hi, z, lam, k, dead, tol, u):
                code = _OPTIMAL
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
