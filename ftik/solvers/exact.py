r"""Exact reference solver for (6): semismooth Newton on the m-D dual, then a primal polish.

For a unit Hessian and a box, the primal minimiser for a multiplier :math:`\lambda` is
:math:`u(\lambda) = \mathrm{clip}(-J^T\lambda, u_{lo}, u_{hi})`, and the QP reduces to the
piecewise-linear equation :math:`g(\lambda) = J u(\lambda) - v_d = 0` in :math:`m` (3 or 6)
unknowns (SPEC §4). ``g`` is the gradient of the concave, piecewise-quadratic dual

.. math:: d(\lambda) = \tfrac12\|u(\lambda)\|^2 + \lambda^T (J u(\lambda) - v_d).

**Newton phase (finds the active set).** Each iteration takes the direction
:math:`s = (J_F J_F^T + \mu (J J^T + I))^{-1} g` on the free set ``F`` (``mu`` = :data:`MU`
``(tr JJ^T + 1)`` only keeps a rank-deficient free set solvable; LDLᵀ of the m×m matrix), then
maximises ``d`` exactly along it by walking the breakpoints where a component of
:math:`-J^T\lambda` crosses a bound (:math:`\varphi'(t) = s^T g(\lambda + t s)` is piecewise
linear and non-increasing). If ``d`` grows without bound along ``s`` the problem is infeasible:
then :math:`\min_{u \in \Omega} s^T (J u - v_d) > 0` is a Farkas certificate, accepted only
with a margin of :data:`CERTIFICATE_MARGIN` of its scale (never a false "infeasible" from
rounding; an uncertified flat direction just steps to its last breakpoint).

**Polish (decides "optimal").** The Newton iterate is exact in the dual, but its primal
``u(lambda)`` is not: ``J clip(-J^T lambda)`` carries rounding ``~eps |J| |lambda|``, and near a
straight elbow or wrist (free Jacobian close to rank 2) ``|lambda|`` reaches 1e10 and more, so
the old rounding floor ``1e-15 |J| |lambda|`` in the stopping test let residuals of 1e-8 and
wrong active sets through (issue 13). So once ``|g|`` is small (or the free set has stopped
changing) the free set ``F`` of ``-J^T lambda`` is handed to a primal solve: the bound joints
``A`` stay at their bound, and the free ones take the minimum-norm solution of
:math:`J_F u_F = v_d - J_A u_A` by a one-sided Jacobi SVD of :math:`J_F^T` (rank-revealing,
backward stable: the residual is ``O(eps |J| |u|)`` whatever the conditioning), with the
multiplier :math:`\lambda = -(J_F J_F^T)^+ (v_d - J_A u_A)` from the same SVD. The answer is
reported ``OPTIMAL`` only if all KKT conditions of (6) hold at the returned ``(u, lambda)``:

1. box: ``lo <= u <= hi`` exactly (bound joints are assigned their bound; a free joint that the
   primal solve puts a rounding step outside its box is clipped, and (2) judges the clip);
2. equality: ``max|J u - v_d| <= tol (1 + max|v_d|) + 8 eps max|J| sum|u|`` evaluated on the
   returned ``u`` (the second term is the rounding of evaluating ``J u`` itself; unlike the old
   floor it does not grow with ``lambda``);
3. stationarity on free joints, ``u_F = -J_F^T lambda``, holds by construction (same SVD);
4. a certified optimality gap: with ``q_j = u_j + J_j^T lambda`` (the slope of ``|u|^2/2`` when
   joint ``j`` moves inward and the free joints keep ``J u`` fixed), every feasible ``u'``
   has ``|u'|^2/2 >= |u|^2/2 - sum_j wrong_j (hi_j - lo_j)`` by convexity, where ``wrong_j`` is
   the part of ``q_j`` with the wrong sign (``q_j > 0`` at an upper bound, ``< 0`` at a lower);
   that sum must be below :data:`GAP_TOLERANCE` ``(1 + |u|^2)``. With a full-rank ``J_F``,
   ``|q_j| <= DUAL_SLACK eps (|u_F| |y_j| + |u_j|)`` (``y_j = J_F^+ J_j``) is its rounding and
   counts as zero: releasing joint ``j`` along ``d_j = (e_j, -y_j)`` gains at most
   ``q_j^2 / (2 |d_j|^2) = O(eps^2 |u|^2)``. When ``lambda`` is not unique (rank-deficient
   ``J_F``), the Newton multiplier's part in ``null(J_F^T)`` completes it, and the Newton
   multiplier itself is tried as a second candidate (its signs are right by construction, its
   stationarity error on ``F`` enters the gap instead).

The bound in (4) is rigorous for the problem whose target is ``J u`` (within (2) of ``v_d``);
relative to ``v_d`` itself the optimal value moves by ``-lambda^T (J u - v_d)``, which for
``|lambda|`` of 1e10 and more (a free Jacobian near rank 2) is the problem's own conditioning,
not the solver's error. If the polish cannot certify, the Newton iteration continues (the
active set is not yet right); only a Newton iterate whose own residual ``J clip(-J^T lambda) -
v_d`` meets (2) with no floor is accepted uncertified (its (4) holds by construction and (3) up
to the rounding of ``J^T lambda``). A failed check is never turned into "optimal".

On a warm start (``lam != 0`` on entry, e.g. the previous tick's multiplier) the polish is
tried before any Newton step: tick to tick the active set rarely changes, so one SVD certifies
the new optimum (~1.1-1.5 µs per solve in an njit loop on the paper circle).

The compiled core ``dual_newton_kernel(jac, v, lo, hi, lam, u, tol, max_iter) -> (code,
iterations)`` is numba ``njit`` (``cache=True``, ``nogil``), callable from other njit code, with
:data:`OPTIMAL`, :data:`INFEASIBLE`, :data:`MAX_ITER`, :data:`FAILED` as codes;
:func:`dual_newton` is the Python entry.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Default stopping tolerance on ``max |J u - v_d|`` [m/s], relative to ``1 + max|v_d|``.
TOLERANCE = 1e-13
#: Relative regularisation of the Newton matrix (keeps rank-deficient free sets solvable).
MU = 1e-12
#: Newton iterates whose ``max|g|`` is below this times the stopping threshold plus the dual
#: rounding floor ``eps |J| |lambda|`` are handed to the polish.
POLISH_GATE = 1e3
#: Slack of the dual sign test (4), in units of ``eps (|J_j| |lambda| + |u_j|)``.
DUAL_SLACK = 64.0
#: Bound on the certified first-order optimality gap of ``|u|^2/2`` (module doc, condition 4),
#: relative to ``1 + |u|^2``.
GAP_TOLERANCE = 1e-11
#: Relative margin a Farkas certificate must clear to report "infeasible".
CERTIFICATE_MARGIN = 1e-12
#: Relative singular-value cutoff of the polish's rank-revealing solve.
RCOND = 1e-15
#: Machine epsilon.
EPS = float(np.finfo(np.float64).eps)

#: :func:`dual_newton_kernel` return codes.
OPTIMAL = 0
INFEASIBLE = 1
MAX_ITER = 2
FAILED = 3
#: Status strings of the codes, indexed by code.
STATUS = ("optimal", "infeasible", "max_iter", "failed")


@nb.njit(cache=True, nogil=True)
def _ldl_solve(a: Array, b: Array, x: Array) -> bool:  # pragma: no cover - compiled
    """Solve ``a x = b`` for a symmetric positive definite (m, m) ``a`` by LDLᵀ, in place on
    ``a`` (destroyed). Returns ``False`` on a non-positive pivot (then ``x`` is unusable)."""
    m = a.shape[0]
    for j in range(m):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k] * a[k, k]
        if not d > 0.0:
            return False
        a[j, j] = d
        for i in range(j + 1, m):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k] * a[k, k]
            a[i, j] = s / d
    for i in range(m):  # L y = b
        s = b[i]
        for k in range(i):
            s -= a[i, k] * x[k]
        x[i] = s
    for i in range(m):  # D
        x[i] /= a[i, i]
    for i in range(m - 1, -1, -1):  # L^T x = y
        s = x[i]
        for k in range(i + 1, m):
            s -= a[k, i] * x[k]
        x[i] = s
    return True


@nb.njit(cache=True, nogil=True)
def jacobi_svd(w: Array, vm: Array, sweeps: int) -> int:  # pragma: no cover - compiled
    """One-sided Jacobi SVD, in place: on return the columns of ``w`` (k, p) are mutually
    orthogonal and ``w_in = w_out vm^T`` with ``vm`` (p, p) orthogonal (so the singular values
    are the column norms of ``w_out``). High relative accuracy; ``sweeps`` caps the sweeps.
    Returns the sweeps done."""
    k, p = w.shape
    for i in range(p):
        for j in range(p):
            vm[i, j] = 1.0 if i == j else 0.0
    for sweep in range(sweeps):
        rotated = False
        for a in range(p - 1):
            for b in range(a + 1, p):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(k):
                    alpha += w[i, a] * w[i, a]
                    beta += w[i, b] * w[i, b]
                    gamma += w[i, a] * w[i, b]
                # converged pair (a few ulps of cosine): rotating further only stirs rounding
                if abs(gamma) <= 4.0 * EPS * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = np.sign(zeta) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta)) if zeta != 0.0 else 1.0
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                for i in range(k):
                    wa = w[i, a]
                    wb = w[i, b]
                    w[i, a] = c * wa - s * wb
                    w[i, b] = s * wa + c * wb
                for i in range(p):
                    va = vm[i, a]
                    vb = vm[i, b]
                    vm[i, a] = c * va - s * vb
                    vm[i, b] = s * va + c * vb
        if not rotated:
            return sweep
    return sweeps


@nb.njit(cache=True, nogil=True)
def _polish(
    jac: Array, v: Array, lo: Array, hi: Array, z: Array, lam_n: Array, tol: float, u: Array, lam: Array
) -> int:  # pragma: no cover - compiled
    """Primal solve on the active set of ``z = -J^T lambda_N`` and the KKT check of the module
    doc (``lam_n`` is the Newton multiplier). Returns 0 when every check passes (then ``u`` and
    ``lam`` are written), else the failed check: 1 non-finite, 2 equality, 3 sign."""
    m, n = jac.shape
    cols = np.empty(n, dtype=np.int64)
    nf = 0
    ut = np.empty(n)
    free = np.zeros(n, dtype=np.bool_)
    for j in range(n):
        if z[j] > lo[j] and z[j] < hi[j]:
            cols[nf] = j
            nf += 1
            ut[j] = 0.0
            free[j] = True
        else:
            ut[j] = lo[j] if z[j] <= lo[j] else hi[j]
    r = np.empty(m)
    vmax = 0.0
    for i in range(m):
        acc = v[i]
        for j in range(n):
            if not free[j]:
                acc -= jac[i, j] * ut[j]
        r[i] = acc
        vmax = max(vmax, abs(v[i]))
    # J_F^T = W V^T with orthogonal columns W_i (|W_i|^2 = s2_i): one-sided Jacobi
    w = np.zeros((max(nf, 1), m))
    for a in range(nf):
        for i in range(m):
            w[a, i] = jac[i, cols[a]]
    vm = np.empty((m, m))
    jacobi_svd(w, vm, 40)
    s2 = np.zeros(m)
    smax2 = 0.0
    for i in range(m):
        acc = 0.0
        for a in range(nf):
            acc += w[a, i] * w[a, i]
        s2[i] = acc
        smax2 = max(smax2, acc)
    keep = np.zeros(m, dtype=np.bool_)
    rank = 0
    smin2 = smax2
    for i in range(m):
        if s2[i] > RCOND * RCOND * smax2 and s2[i] > 0.0:
            keep[i] = True
            rank += 1
            smin2 = min(smin2, s2[i])
    vr = np.zeros(m)  # V_i^T r
    for i in range(m):
        acc = 0.0
        for h in range(m):
            acc += vm[h, i] * r[h]
        vr[i] = acc
    lt = np.zeros(m)
    for a in range(nf):
        ut[cols[a]] = 0.0
    for i in range(m):
        if not keep[i]:
            continue
        c = vr[i] / s2[i]
        for a in range(nf):
            ut[cols[a]] += c * w[a, i]
        for h in range(m):
            lt[h] -= c * vm[h, i]
    if rank < m:
        # lambda is not unique: add the Newton multiplier's part in null(J_F^T) (span of the
        # dropped V_i), which leaves stationarity on F unchanged
        for i in range(m):
            if keep[i]:
                continue
            c = 0.0
            for h in range(m):
                c += vm[h, i] * lam_n[h]
            for h in range(m):
                lt[h] += c * vm[h, i]
    for a in range(nf):  # (1) free joints inside their box: clip a rounding-level excursion
        j = cols[a]  # (a joint at a bound with a zero multiplier); (2) then judges the clip
        if not np.isfinite(ut[j]):
            return 1
        ut[j] = min(max(ut[j], lo[j]), hi[j])
    jmax = 0.0
    usum = 0.0
    uf2 = 0.0
    for j in range(n):
        usum += abs(ut[j])
        if free[j]:
            uf2 += ut[j] * ut[j]
    res = 0.0
    for i in range(m):  # (2) equality on the returned u
        acc = -v[i]
        for j in range(n):
            acc += jac[i, j] * ut[j]
            jmax = max(jmax, abs(jac[i, j]))
        res = max(res, abs(acc))
    if not res <= tol * (1.0 + vmax) + 8.0 * EPS * jmax * usum:
        return 2
    ufn = np.sqrt(uf2)
    u2 = 0.0
    for j in range(n):
        u2 += ut[j] * ut[j]
    gap = 0.0
    for j in range(n):  # (4) signs on bound joints (locked joints have no sign condition)
        if free[j] or lo[j] == hi[j]:
            continue
        # q = u_j + J_j^T lambda: the slope of |u|^2/2 when u_j moves inward and the free joints
        # keep J u fixed (by y_j = J_F^+ J_j); with a full-rank J_F its rounding is
        # ~ eps |u_F| |y_j|, and a wrong sign can gain at most |q| (hi_j - lo_j)
        q = ut[j]
        y2 = 0.0
        for i in range(m):
            q += jac[i, j] * lt[i]
            if keep[i]:
                c = 0.0
                for h in range(m):
                    c += vm[h, i] * jac[h, j]
                y2 += c * c / s2[i]
        slack = DUAL_SLACK * EPS * (ufn * np.sqrt(y2) + abs(ut[j])) if rank == m else 0.0
        wrong = q - slack if ut[j] == hi[j] else -q - slack
        if wrong > 0.0:
            gap += wrong * (hi[j] - lo[j])
    gap_tol = GAP_TOLERANCE * (1.0 + u2)
    if gap <= gap_tol:
        for j in range(n):
            u[j] = ut[j]
        for i in range(m):
            lam[i] = lt[i]
        return 0
    # second candidate multiplier: the Newton iterate's own, whose signs on bound joints are
    # right by construction (clip); its stationarity error on F enters the bound instead
    gap = 0.0
    for j in range(n):
        if free[j]:
            gap += abs(ut[j] - z[j]) * (hi[j] - lo[j])
    if gap <= gap_tol:
        for j in range(n):
            u[j] = ut[j]
        return 0
    return 3


@nb.njit(cache=True, nogil=True)
def _line_search(
    a: Array, z0: Array, lo: Array, hi: Array, sv: float
) -> tuple[float, int]:  # pragma: no cover - compiled
    """Maximiser ``t > 0`` of ``d(lambda + t s)`` with ``a = J^T s`` (n,), ``z0 = -J^T lambda``,
    ``sv = s^T v``. ``phi'(t) = sum_j a_j clip(z0_j - t a_j) - sv`` is piecewise linear and
    non-increasing with kinks where ``z0_j - t a_j`` meets a bound: evaluate it at the sorted
    kinks and interpolate inside the interval where it changes sign.

    Returns ``(t, flag)``: flag 0 = found, 1 = unbounded with a certified Farkas direction
    (infeasible), 2 = flat past the last kink ``t`` up to rounding (not certified).
    """
    n = a.shape[0]
    kinks = np.empty(2 * n)
    nk = 0
    for j in range(n):
        if a[j] != 0.0:
            for b in (lo[j], hi[j]):
                t = (z0[j] - b) / a[j]
                if t > 0.0 and np.isfinite(t):
                    # insertion sort: at most 2n kinks
                    k = nk
                    while k > 0 and kinks[k - 1] > t:
                        kinks[k] = kinks[k - 1]
                        k -= 1
                    kinks[k] = t
                    nk += 1
    t_a = 0.0
    d_a = -sv
    for j in range(n):
        d_a += a[j] * min(max(z0[j], lo[j]), hi[j])
    if not d_a > 0.0:
        return 0.0, 0
    for k in range(nk):
        t_b = kinks[k]
        d_b = -sv
        for j in range(n):
            d_b += a[j] * min(max(z0[j] - t_b * a[j], lo[j]), hi[j])
        if d_b <= 0.0:
            return t_a + d_a * (t_b - t_a) / (d_a - d_b), 0
        t_a = t_b
        d_a = d_b
    # past the last kink every moving component is clipped: phi' is constant = d_a > 0, the
    # minimum over the box of s^T (J u - v); certify it against the rounding of that sum
    scale = abs(sv)
    for j in range(n):
        scale += abs(a[j]) * max(abs(lo[j]), abs(hi[j]))
    if d_a > CERTIFICATE_MARGIN * scale:
        return t_a, 1
    return t_a, 2


@nb.njit(cache=True, nogil=True)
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
    prev = np.zeros(n, dtype=np.bool_)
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
        for j in range(n):
            acc = 0.0
            for i in range(m):
                acc -= jac[i, j] * lam[i]
            z[j] = acc
            u[j] = min(max(acc, lo[j]), hi[j])
        gmax = 0.0
        for i in range(m):
            acc = -v[i]
            for j in range(n):
                acc += jac[i, j] * u[j]
            g[i] = acc
            gmax = max(gmax, abs(acc))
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
            if _polish(jac, v, lo, hi, z, lam, tol, u, lam) == 0:
                return OPTIMAL, it
            if gmax <= stop:
                # the polish could not certify (|lambda| so large that J^T lambda is only known
                # to ~eps |J| |lambda|), but the iterate itself meets (1), (2) without any
                # floor, (4) by construction and (3) up to the rounding of J^T lambda
                return OPTIMAL, it
        if it == max_iter:
            break
        for i in range(m):
            for k in range(i + 1):
                acc = 0.0
                for j in range(n):
                    if prev[j]:
                        acc += jac[i, j] * jac[k, j]
                mat[i, k] = acc + reg * jjt[i, k]
                mat[k, i] = mat[i, k]
            mat[i, i] += reg
        if not _ldl_solve(mat, g, s):
            return FAILED, it
        sv = 0.0
        for i in range(m):
            sv += s[i] * v[i]
        for j in range(n):
            acc = 0.0
            for i in range(m):
                acc += jac[i, j] * s[i]
            a[j] = acc
        t, flag = _line_search(a, z, lo, hi, sv)
        if flag == 1:
            return INFEASIBLE, it + 1
        # flag 2: phi' stays at a rounding-level positive value past the last kink, i.e. d is
        # flat there: the last kink is as good a maximiser as any (no infeasibility claim)
        if t == 0.0:  # no ascent left along s: rounding level; one more polish try, then stop
            if _polish(jac, v, lo, hi, z, lam, tol, u, lam) == 0:
                return OPTIMAL, it + 1
            return MAX_ITER, it + 1
        for i in range(m):
            lam[i] += t * s[i]
    return MAX_ITER, max_iter


def as_kernel_array(a: Array) -> Array:
    """``a`` as C-contiguous float64 (no copy when it already is; read-only arrays are fine)."""
    if a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=np.float64)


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
