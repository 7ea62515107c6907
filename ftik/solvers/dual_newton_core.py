r"""The dual-Newton core that ``exact`` and pdnn's preconditioned network share.

Both solve the fault-set QP (6), :math:`\min \tfrac12\|u\|^2` s.t. :math:`J u = v_d`,
:math:`u_{lo} \le u \le u_{hi}` (``J`` (m, n), m = 3 or 6), through its dual. For a multiplier
:math:`\lambda` the primal minimiser is :math:`u(\lambda) = \mathrm{clip}(z, u_{lo}, u_{hi})` with
:math:`z = -J^T\lambda / k`, and

.. math:: d(\lambda) = \min_{u_{lo} \le u \le u_{hi}} \tfrac{k}{2}\|u\|^2 + \lambda^T (J u - v_d)

is concave, :math:`C^1` and piecewise quadratic (one piece per clip pattern) with gradient
:math:`g(\lambda) = J u(\lambda) - v_d`. ``exact`` uses ``k = 1``; pdnn's network (7) carries
``lambda`` scaled by its gain ``k`` (its multiplier of (6) is ``lambda / k``). The pieces here
take ``ik = 1 / k`` where it matters and are otherwise the same code for both:

- :func:`dual_point`: ``z``, ``u(lambda)``, ``g`` and the duality gap at ``lambda``;
- :func:`newton_step`: the Newton direction :math:`s = M^{-1} g` with
  :math:`M = J_F J_F^T / k + \rho_G J J^T + \rho I` on the free set ``F`` of ``z`` (LDLᵀ of the
  m×m matrix; the floors ``rho`` keep a rank-deficient free set solvable), then the exact
  maximiser of ``d`` along it (:func:`line_search`), and on a ray where ``d`` grows for ever the
  Farkas certificate;
- :func:`certifies_infeasible`: the one Farkas certificate, with one margin;
- :func:`polish`: the primal solve on the face that ``z`` identifies and its KKT certification.

What each solver sets (its own loop decides when to stop and when to polish):

====================  ===========================================  ================================================
\                     ``exact``                                    pdnn ``method="newton"``
====================  ===========================================  ================================================
``k``                 1                                            the network's gain
floors of ``M``       ``rho = rho_G = 1e-12 (tr JJ^T + 1)``        ``rho = 1e-13 tr(J_U J_U^T) / k``, ``rho_G = 0``
dead columns          none                                         shorter than 1e-12 of the longest
stop on the iterate   ``max|g| <= tol (1 + max|v_d|)``             ``max|g| <= tol`` and gap ``<= tol``
certificate           on an unbounded ray                          on every ``g`` and on an unbounded ray
polish tried          small ``g``, same free set, warm start       stall (no halving in 3 steps), cap, no ascent
polish equality       ``tol (1 + max|v_d|)``                       ``tol``
polish gap            ``1e-11 (1 + |u|^2)``, relative to ``J u``   ``5 tol (1 + |u|^2)``, relative to ``v_d``
no progress           the run ends (the backend retries cold)      stall guard, one restart from 0
====================  ===========================================  ================================================

(pdnn's plain Euler network uses only the certificate.)

Which of the two former implementations each piece keeps, and why
-----------------------------------------------------------------
*Line search* (``exact``'s). ``phi'(t) = s^T g(lambda + t s)`` is piecewise linear and
non-increasing; its kinks (a component of ``z`` crossing a bound) are computed once and sorted,
and ``phi'`` at a kink costs O(n) from the precomputed ``a = J^T s / k``. pdnn's walk searched
all joints for the next breakpoint and re-evaluated ``J^T d`` inside every slope (O(n^2 m) per
search against O(n^2)); both interpolate the root exactly on its segment, so only the cost and
rounding differ. From pdnn's: a locked joint (``lo == hi``) gives no kink (its clip is
constant).

*Certificate* (one inequality, a new scale). Both tested :math:`\min_{u \in \Omega} y^T(J u -
v_d) > 0` (no box point meets ``J u = v_d``), with margins 1e-12 (``exact``) and 1e-9 (pdnn) of
``sum_j |c_j| max(|lo_j|, |hi_j|) + |y^T v_d|``, ``c = J^T y``. That scale is not a bound on the
rounding of the test: near a singular arm ``c = J^T y`` cancels, and its rounding is ``eps
sum_i |J_ij y_i|``, not ``eps |c_j|`` (measured: ``exact`` warm-started from the 1e17 multiplier
of the problem before certified hard problem 145 of the ``computeFrameJacobian`` set
infeasible; it is feasible by construction). The kept scale is ``S = sum_j (sum_i |J_ij y_i|)
max(|lo_j|, |hi_j|) + sum_i |y_i v_i|``: the computed test is within ``(m + n + 2) eps S``
(< 4e-15 S) of the exact one, so the margin :data:`CERTIFICATE_MARGIN` = 1e-12 of ``S`` cannot
be faked by rounding. Of the two margins the smaller is kept, because the certificate has to
fire below the tighter solver's tolerance: ``exact`` (1e-13 relative) cannot meet the equality
on a problem infeasible by 1e-12..1e-9 and would iterate to its cap there. pdnn now ends such a
run ``"infeasible"`` where it used to accept a point within its own 1e-10 (targets pushed
1e-11 of their norm beyond the box's reach: 114 of 120 certified, 4 before); the registry's
least-squares fallback then answers, within its feasibility tolerance.

*Face polish* (``exact``'s, with three of pdnn's cases). The bound joints ``A`` of ``z`` stay at
their bound, the free ones take the minimum-norm solution of :math:`J_F u_F = v_d - J_A u_A` by
a one-sided Jacobi SVD of :math:`J_F^T` (:func:`jacobi_svd`; rank-revealing, backward stable,
high relative accuracy), and the same SVD gives the multiplier
:math:`\lambda = -(J_F J_F^T)^+ (v_d - J_A u_A)` and the sensitivities of the certificate below.
pdnn's polish called LAPACK's ``gelsd`` twice and an SVD for a null vector (median 9.8 µs per
call against 0.87 µs on the final faces of 100 generated problems) and accepted a sign error of
up to 1e-9 absolute, which is no bound on the optimality gap. Taken over from pdnn's:

1. *degenerate joints*: a free joint whose minimum-norm value leaves its box is clipped; if the
   clip breaks the equality the joint sits at its bound at the optimum (with a zero multiplier)
   and the face is solved again with it held there (each pass holds at least one more joint).
   This is what ``exact`` lacked on hard problem 267 with ``computeFrameJacobian``'s Jacobian
   (``tests/qp_problems.py``): there every Newton iterate either freed such a joint (clipped,
   the equality missed) or bound a joint that is free at the optimum, and the iteration stalled;
2. *a one-dimensional* :math:`\mathrm{null}(J_F^T)` (an elbow or wrist straight, rank m - 1):
   the multiplier is free along the null vector ``w``; its component along ``w`` is the one that
   minimises the certified gap (convex and piecewise linear in it; pdnn shifted it until every
   sign held, which makes that gap zero);
3. *dead columns*: a joint the caller declares dead is held at ``clip(z_j)`` (pdnn sets
   ``z_j = 0``) and enters the certificate like a bound joint, without a sign.

``u`` is returned only if every KKT condition of (6) holds at the returned ``(u, lambda)``:

1. box: ``lo <= u <= hi`` exactly (held joints at their bound or clip value; a free joint a
   rounding step outside its box is clipped, and (2) judges the clip);
2. equality: ``max|J u - v_d| <= eq_tol + 8 eps max|J| sum|u|`` on the returned ``u`` (the
   second term is the rounding of evaluating ``J u`` itself; it does not grow with ``lambda``);
3. stationarity on free joints, ``u_F = -J_F^T lambda``, by construction (same SVD);
4. a certified optimality gap: with ``q_j = u_j + J_j^T lambda`` (the slope of ``|u|^2/2`` when
   joint ``j`` moves and the free joints keep ``J u`` fixed), every feasible ``u'`` has
   ``|u'|^2/2 >= |u|^2/2 - sum_j wrong_j (hi_j - lo_j)`` by convexity, where ``wrong_j`` is the
   part of ``q_j`` with the wrong sign (``q_j > 0`` at an upper bound, ``< 0`` at a lower, ``|q_j|``
   for a held joint inside its box); that sum must be below ``gap_rel (1 + |u|^2)``. With a
   full-rank ``J_F``, ``|q_j| <= DUAL_SLACK eps (|u_F| |y_j| + |u_j|)`` (``y_j = J_F^+ J_j``) is
   its rounding and counts as zero: releasing joint ``j`` along ``d_j = (e_j, -y_j)`` gains at
   most ``q_j^2 / (2 |d_j|^2) = O(eps^2 |u|^2)``. When ``lambda`` is not unique (rank-deficient
   ``J_F``), the Newton multiplier's part in ``null(J_F^T)`` completes it; the Newton multiplier
   itself is the second candidate (its signs are right by construction, its stationarity error
   on ``F`` enters the gap instead), and for a one-dimensional null space the gap-minimising
   component (case 2 above) the third.

The bound in (4) is rigorous for the problem whose target is ``J u`` (within (2) of ``v_d``);
relative to ``v_d`` itself the optimal value moves by ``-lambda^T (J u - v_d)``. ``exact``
leaves that out: for ``|lambda|`` of 1e10 and more (a free Jacobian near rank 2) it is the
problem's own conditioning, not the solver's error. pdnn promises its bound relative to ``v_d``
(its stopping rule is weak duality at ``v_d``) and counts ``|lambda^T (J u - v_d)|`` in the gap
(``count_shift``; its old polish had the same term). A failed check is never turned into
"optimal".

Every function is numba ``njit`` (``cache=True``, ``nogil``), callable from other njit code;
scratch arrays are small and allocated per call. The small pieces are ``inline="always"``: as
separate calls (argument marshalling of a dozen arrays per call) they cost ``exact`` 0.1-0.25 µs
of a 0.5-1.5 µs solve (their callers' cache entries are keyed by the whole package,
:mod:`ftik._numba_cache`, so an edit here recompiles them).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Machine epsilon.
EPS = float(np.finfo(np.float64).eps)
#: Relative singular-value cutoff of the polish's rank-revealing solve.
RCOND = 1e-15
#: Slack of the polish's sign test (4), in units of ``eps (|u_F| |y_j| + |u_j|)``.
DUAL_SLACK = 64.0
#: Relative margin (of the scale ``S`` in the module doc) a Farkas certificate must clear.
CERTIFICATE_MARGIN = 1e-12
#: Sweeps the polish allows its Jacobi SVD (3-6 are typical).
SVD_SWEEPS = 40

#: :func:`newton_step` outcomes: a step ``t >= 0`` along ``s`` (``t = 0``: no ascent left);
#: a ray on which ``d`` grows for ever, certified infeasible (``t`` its last kink); the same
#: ray without a certificate (``d`` flat up to rounding, ``t`` its last kink); a Newton matrix
#: that is not positive definite (non-finite data).
STEP = 0
RAY_INFEASIBLE = 1
RAY_FLAT = 2
SINGULAR = 3

#: :func:`polish` outcomes: certified optimum (``u``, ``lambda`` written), non-finite solve,
#: equality (2) missed, gap (4) not certified.
POLISHED = 0
POLISH_NONFINITE = 1
POLISH_EQUALITY = 2
POLISH_GAP = 3


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def ldl_solve(a: Array, b: Array, x: Array) -> bool:  # pragma: no cover - compiled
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


@nb.njit(cache=True, error_model="numpy", nogil=True)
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


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def dual_point(
    jac: Array, v: Array, lo: Array, hi: Array, lam: Array, ik: float, dead: BoolArray, z: Array, u: Array, g: Array
) -> tuple[float, float]:  # pragma: no cover - compiled
    """The dual's point at ``lam`` (m,): writes ``z = -J^T lam / k`` (n,) (0 on ``dead`` joints),
    ``u = clip(z, lo, hi)`` (n,) [rad/s] and ``g = J u - v`` (m,) [m/s]. Returns ``(max|g|,
    -lam^T g / k)``: the residual and the duality gap (by weak duality ``(k/2)|u|^2 + lam^T g =
    d(lam) <= (k/2)|u*|^2``)."""
    m, n = jac.shape
    for i in range(m):
        g[i] = -v[i]
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += jac[i, j] * lam[i]
        zj = 0.0 if dead[j] else -s * ik
        z[j] = zj
        uj = min(max(zj, lo[j]), hi[j])
        u[j] = uj
        for i in range(m):
            g[i] += jac[i, j] * uj
    gmax = 0.0
    gap = 0.0
    for i in range(m):
        gmax = max(gmax, abs(g[i]))
        gap -= lam[i] * g[i]
    return gmax, gap * ik


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def certifies_infeasible(jac: Array, v: Array, lo: Array, hi: Array, y: Array) -> bool:  # pragma: no cover
    r"""Farkas: no ``u`` in the box has ``J u = v`` if, for ``c = J^T y`` (``y`` (m,), any scale),
    :math:`\sum_j \min(c_j lo_j, c_j hi_j) > y^T v` (every box point has ``y^T J u = c^T u`` at
    least the left side). Required with the margin :data:`CERTIFICATE_MARGIN` of ``S = sum_j
    (sum_i |J_ij y_i|) max(|lo_j|, |hi_j|) + sum_i |y_i v_i|``, which bounds the rounding of the
    test (module doc): it never fires on a feasible problem. On an infeasible one, ``y`` = the
    limiting shortfall ``J u - v`` of (7), or a search ray on which the dual grows for ever,
    passes by a margin of order ``|y|^2``."""
    m, n = jac.shape
    lhs = 0.0
    scale = 0.0
    for j in range(n):
        c = 0.0
        ca = 0.0
        for i in range(m):
            p = jac[i, j] * y[i]
            c += p
            ca += abs(p)
        lhs += min(c * lo[j], c * hi[j])
        scale += ca * max(abs(lo[j]), abs(hi[j]))
    yv = 0.0
    for i in range(m):
        yv += y[i] * v[i]
        scale += abs(y[i] * v[i])
    return lhs - yv > CERTIFICATE_MARGIN * scale and scale > 0.0


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def line_search(a: Array, z0: Array, lo: Array, hi: Array, sv: float) -> tuple[float, bool]:  # pragma: no cover
    """Maximiser ``t >= 0`` of the dual along a ray, with ``a = J^T s / k`` (n,), ``z0`` the
    current ``z`` (n,) (so ``z(t) = z0 - t a``) and ``sv = s^T v / k``. ``phi'(t) / k = sum_j a_j
    clip(z0_j - t a_j) - sv`` is piecewise linear and non-increasing with kinks where
    ``z0_j - t a_j`` meets a bound: evaluate it at the sorted kinks and interpolate inside the
    interval where it changes sign (exact on that segment).

    Returns ``(t, unbounded)``: ``unbounded`` when ``phi' > 0`` past the last kink, where every
    joint that moves is clipped and ``phi`` grows linearly for ever (``s`` is then a Farkas
    direction, see :func:`certifies_infeasible`), ``t`` that last kink (0 if none); ``t = 0``
    also when ``phi'(0) <= 0`` (no ascent along ``s``: rounding level).
    """
    n = a.shape[0]
    kinks = np.empty(2 * n)
    nk = 0
    for j in range(n):
        if a[j] != 0.0 and lo[j] < hi[j]:  # a locked joint's clip is constant: no kink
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
        return 0.0, False
    for k in range(nk):
        t_b = kinks[k]
        d_b = -sv
        for j in range(n):
            d_b += a[j] * min(max(z0[j] - t_b * a[j], lo[j]), hi[j])
        if d_b <= 0.0:
            return t_a + d_a * (t_b - t_a) / (d_a - d_b), False
        t_a = t_b
        d_a = d_b
    return t_a, True


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def newton_step(
    jac: Array, v: Array, lo: Array, hi: Array, z: Array, g: Array, dead: BoolArray, ik: float, rho: float,
    gram: Array, rho_gram: float, mat: Array, s: Array, a: Array,
) -> tuple[float, int]:  # pragma: no cover - compiled
    """One dual Newton step at the point ``z``, ``g`` of :func:`dual_point`.

    Writes the direction ``s = M^{-1} g`` (m,), ``M = J_F J_F^T / k + rho_gram * gram + rho I``
    on the free set ``F = {j not dead: lo_j < z_j < hi_j}`` (``gram`` (m, m), e.g. ``J J^T``,
    read only when ``rho_gram != 0``; ``mat`` (m, m) scratch), and ``a = J^T s / k`` (n,) (0 on
    dead joints), then searches the ray (:func:`line_search`).

    Returns ``(t, outcome)``: :data:`STEP` (move ``lambda += t s``; ``t = 0`` when no ascent is
    left), :data:`RAY_INFEASIBLE` (the dual grows for ever along ``s`` and
    :func:`certifies_infeasible` holds for ``s``), :data:`RAY_FLAT` (it grows by rounding only;
    ``t`` the last kink, as good a maximiser as any), :data:`SINGULAR` (``M`` not positive
    definite: non-finite data).
    """
    m, n = jac.shape
    for i in range(m):
        for h in range(i + 1):
            acc = 0.0
            for j in range(n):
                if lo[j] < z[j] < hi[j] and not dead[j]:
                    acc += jac[i, j] * jac[h, j]
            acc *= ik
            if rho_gram != 0.0:
                acc += rho_gram * gram[i, h]
            mat[i, h] = acc
            mat[h, i] = acc
        mat[i, i] += rho
    if not ldl_solve(mat, g, s):
        return 0.0, SINGULAR
    sv = 0.0
    for i in range(m):
        sv += s[i] * v[i]
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += jac[i, j] * s[i]
        a[j] = 0.0 if dead[j] else acc * ik
    t, unbounded = line_search(a, z, lo, hi, sv * ik)
    if not unbounded:
        return t, STEP
    if certifies_infeasible(jac, v, lo, hi, s):
        return t, RAY_INFEASIBLE
    return t, RAY_FLAT


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def moves(lam: Array, t: float, s: Array) -> bool:  # pragma: no cover - compiled
    """Whether the step ``lam + t s`` changes ``lam`` (m,) in floating point (it does not when
    ``t s`` is below the rounding of a huge ``lam``)."""
    for i in range(lam.shape[0]):
        if lam[i] + t * s[i] != lam[i]:
            return True
    return False


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _dot(x: Array, y: Array) -> float:  # pragma: no cover - compiled
    acc = 0.0
    for i in range(x.shape[0]):
        acc += x[i] * y[i]
    return acc


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _gap_along(
    q: Array, b: Array, hold: NDArray[np.int8], width: Array, shift0: float, shift1: float, sigma: float
) -> float:  # pragma: no cover - compiled
    """The certified gap (4) with the multiplier ``lambda + sigma w``: ``sum_j wrong_j(q_j +
    sigma b_j) width_j + |shift0 + sigma shift1|``; ``hold`` per joint: 0 free (stationary at
    ``sigma = 0``), 1 at its upper bound, -1 at its lower, 2 held inside its box, 3 no condition
    (locked); the last term is the target shift ``|lambda^T (J u - v)|`` (0 when not counted)."""
    gap = abs(shift0 + sigma * shift1)
    for j in range(q.shape[0]):
        h = hold[j]
        if h == 3:
            continue
        qs = q[j] + sigma * b[j]
        if h == 1:
            wrong = qs
        elif h == -1:
            wrong = -qs
        else:
            wrong = abs(qs)
        if wrong > 0.0:
            gap += wrong * width[j]
    return gap


@nb.njit(cache=True, error_model="numpy", nogil=True)
def polish(
    jac: Array, v: Array, lo: Array, hi: Array, z: Array, lam_n: Array, dead: BoolArray, eq_tol: float,
    gap_rel: float, count_shift: bool, u: Array, lam: Array,
) -> int:  # pragma: no cover - compiled
    """The primal solve on the face of ``z`` and its KKT certification (module doc).

    Args:
        jac, v, lo, hi: The QP (6): (m, n), (m,), (n,), (n,).
        z: ``-J^T lambda_N`` (n,) of the Newton iterate (``exact``'s convention, ``k = 1``;
            pdnn passes its ``z``, which is ``-J^T (lambda / k)``): free joints ``lo < z < hi``.
        lam_n: The Newton multiplier (m,) in the same convention; may be the same array as
            ``lam`` (it is read before ``lam`` is written).
        dead: Joints held at ``clip(z_j)`` whatever ``z_j`` (n,).
        eq_tol: Equality bound (2) [m/s], absolute, before the rounding of ``J u``.
        gap_rel: Gap bound (4), relative to ``1 + |u|^2``.
        count_shift: Count the target shift ``|lambda^T (J u - v)|`` in the gap (4), so that
            the bound holds relative to ``v`` itself, not only to ``J u`` (module doc).
        u: (n,) output: the certified optimum [rad/s] (untouched otherwise).
        lam: (m,) output: its multiplier (untouched otherwise).

    Returns:
        :data:`POLISHED`, or why not: :data:`POLISH_NONFINITE`, :data:`POLISH_EQUALITY`,
        :data:`POLISH_GAP`.
    """
    m, n = jac.shape
    cols = np.empty(n, dtype=np.int64)
    ut = np.empty(n)
    free = np.zeros(n, dtype=np.bool_)
    for j in range(n):
        free[j] = lo[j] < z[j] < hi[j] and not dead[j]
        ut[j] = min(max(z[j], lo[j]), hi[j])
    vm = np.empty((m, m))
    s2 = np.zeros(m)
    keep = np.zeros(m, dtype=np.bool_)
    lt = np.zeros(m)
    r = np.empty(m)  # the free joints' target; after the last pass, J u - v
    jmax = 0.0
    for i in range(m):
        for j in range(n):
            jmax = max(jmax, abs(jac[i, j]))
    nf = 0
    rank = 0
    solved = False
    # each pass that fails (2) after a clip holds the clipped joints at their bound: <= n passes
    for _ in range(n + 1):
        nf = 0
        for j in range(n):
            if free[j]:
                cols[nf] = j
                nf += 1
                ut[j] = 0.0
        for i in range(m):
            acc = v[i]
            for j in range(n):
                if not free[j]:
                    acc -= jac[i, j] * ut[j]
            r[i] = acc
        # J_F^T = W V^T with orthogonal columns W_i (|W_i|^2 = s2_i): one-sided Jacobi
        w = np.zeros((max(nf, 1), m))
        for f in range(nf):
            for i in range(m):
                w[f, i] = jac[i, cols[f]]
        jacobi_svd(w, vm, SVD_SWEEPS)
        smax2 = 0.0
        for i in range(m):
            acc = 0.0
            for f in range(nf):
                acc += w[f, i] * w[f, i]
            s2[i] = acc
            smax2 = max(smax2, acc)
        rank = 0
        for i in range(m):
            keep[i] = s2[i] > RCOND * RCOND * smax2 and s2[i] > 0.0
            rank += keep[i]
        for i in range(m):
            lt[i] = 0.0
        for i in range(m):
            if not keep[i]:
                continue
            acc = 0.0  # V_i^T r
            for h in range(m):
                acc += vm[h, i] * r[h]
            c = acc / s2[i]
            for f in range(nf):
                ut[cols[f]] += c * w[f, i]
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
        nc = 0  # the clipped joints go to the front of cols (nc <= f: cols[f] is read already)
        for f in range(nf):  # (1) free joints inside their box: clip a rounding-level excursion
            j = cols[f]  # (a joint at a bound with a zero multiplier); (2) then judges the clip
            if not np.isfinite(ut[j]):
                return POLISH_NONFINITE
            x = min(max(ut[j], lo[j]), hi[j])
            if x != ut[j]:
                cols[nc] = j
                nc += 1
            ut[j] = x
        usum = 0.0
        for j in range(n):
            usum += abs(ut[j])
        res = 0.0
        for i in range(m):  # (2) equality on the returned u
            acc = -v[i]
            for j in range(n):
                acc += jac[i, j] * ut[j]
            r[i] = acc
            res = max(res, abs(acc))
        if res <= eq_tol + 8.0 * EPS * jmax * usum:
            solved = True
            break
        if nc == 0:
            return POLISH_EQUALITY
        # the clip broke (2): those joints are at their bound at the optimum; hold them there
        for c in range(nc):
            free[cols[c]] = False
    if not solved:
        return POLISH_EQUALITY
    uf2 = 0.0
    u2 = 0.0
    for j in range(n):
        u2 += ut[j] * ut[j]
        if free[j]:
            uf2 += ut[j] * ut[j]
    ufn = np.sqrt(uf2)
    gap_tol = gap_rel * (1.0 + u2)
    # (4) with the SVD multiplier: q_j = u_j + J_j^T lambda on the held joints (locked joints
    # have no sign condition); the slope of |u|^2/2 when u_j moves and the free joints keep J u
    # fixed (by y_j = J_F^+ J_j); with a full-rank J_F its rounding is ~ eps |u_F| |y_j|, and a
    # wrong sign can gain at most |q| (hi_j - lo_j)
    gap = 0.0
    for j in range(n):
        if free[j] or lo[j] == hi[j]:
            continue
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
        if ut[j] == hi[j]:
            wrong = q - slack
        elif ut[j] == lo[j]:
            wrong = -q - slack
        else:  # held inside its box (a dead joint): either sign can gain
            wrong = abs(q) - slack
        if wrong > 0.0:
            gap += wrong * (hi[j] - lo[j])
    if count_shift:
        gap += abs(_dot(lt, r))
    if gap <= gap_tol:
        for j in range(n):
            u[j] = ut[j]
        for i in range(m):
            lam[i] = lt[i]
        return POLISHED
    # second candidate multiplier: the Newton iterate's own, whose signs on bound joints are
    # right by construction (clip); its stationarity error on F enters the bound instead
    gap = abs(_dot(lam_n, r)) if count_shift else 0.0
    for j in range(n):
        if free[j]:
            gap += abs(ut[j] - z[j]) * (hi[j] - lo[j])
    if gap <= gap_tol:
        for j in range(n):
            u[j] = ut[j]
        for i in range(m):
            lam[i] = lam_n[i]
        return POLISHED
    if rank != m - 1:
        return POLISH_GAP
    # third: a one-dimensional null(J_F^T) = span(w) leaves lambda's component sigma along w free;
    # take the sigma that minimises the gap (convex, piecewise linear: its minimum is at a kink)
    wi = 0
    for i in range(m):
        if not keep[i]:
            wi = i
    lmin = np.empty(m)  # lt without its null part: sigma = 0 is the minimum-norm multiplier
    c = 0.0
    for h in range(m):
        c += vm[h, wi] * lt[h]
    for h in range(m):
        lmin[h] = lt[h] - c * vm[h, wi]
    q = np.empty(n)
    b = np.empty(n)
    width = np.empty(n)
    hold = np.empty(n, dtype=np.int8)
    for j in range(n):
        bj = 0.0
        qj = ut[j]
        for i in range(m):
            bj += jac[i, j] * vm[i, wi]
            qj += jac[i, j] * lmin[i]
        b[j] = bj
        width[j] = hi[j] - lo[j]
        if lo[j] == hi[j]:
            hold[j] = 3
        elif free[j]:
            hold[j] = 0
            qj = 0.0  # stationary by construction at sigma = 0 (the SVD identity)
        elif ut[j] == hi[j]:
            hold[j] = 1
        elif ut[j] == lo[j]:
            hold[j] = -1
        else:
            hold[j] = 2
        q[j] = qj
    shift0 = _dot(lmin, r) if count_shift else 0.0
    shift1 = 0.0
    if count_shift:
        for i in range(m):
            shift1 += vm[i, wi] * r[i]
    best = _gap_along(q, b, hold, width, shift0, shift1, 0.0)
    sbest = 0.0
    for j in range(n + 1):  # the kinks: a joint's q_j crossing 0, and the shift crossing 0
        bj, qj = (shift1, shift0) if j == n else (b[j], q[j])
        if (j == n or hold[j] != 3) and bj != 0.0:
            sk = -qj / bj
            gk = _gap_along(q, b, hold, width, shift0, shift1, sk)
            if gk < best:
                best, sbest = gk, sk
    if not best <= gap_tol:
        return POLISH_GAP
    for j in range(n):
        u[j] = ut[j]
    for i in range(m):
        lam[i] = lmin[i] + sbest * vm[i, wi]
    return POLISHED
