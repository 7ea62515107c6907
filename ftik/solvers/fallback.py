r"""Least-squares-feasible motion for an infeasible QP, compiled, optionally warm.

Stage 1 minimises :math:`\|J u - v_d\|^2` over the box: bounded-variable least squares by an
exact active-set method (Lawson–Hanson / Stark–Parker BVLS) in numba. Each inner step solves the
unconstrained problem on the free joints by the minimum-norm least-squares solution (one-sided
Jacobi SVD of :math:`J_F^T`, rank-revealing, so rank-deficient free sets are fine), steps
towards it as far as the box allows, and binds the joints that hit a bound; at an inner optimum
the bound joint whose gradient :math:`J_j^T (J u - v_d)` points most into the box is freed (it
then moves inwards: it is independent of the other free columns). All minimisers share
``w = J u`` and the gradient; joints with a non-zero gradient sit at the same bound in every
minimiser. Stage 2 fixes those ("pinned") and solves :math:`\min \|u\|^2` s.t.
:math:`J u = w` over the rest with the exact kernel
(:func:`ftik.solvers.exact.dual_newton_kernel`): the lexicographic optimum. A joint with a zero
Jacobian column (iiwa joint 7 in the position task) gets its min-norm value ``clip(0)``. When
stage 2 cannot certify (``w`` on the edge of what the rest can reach, multipliers unbounded),
the stage-1 point is kept: the same shortfall, its free joints at their min-norm LS values.

Warm start: a :class:`FallbackState` carries the active set, the solution and the stage-2
multiplier from one call to the next; on consecutive infeasible ticks of a closed loop the
active set rarely changes, so stage 1 costs one LS solve plus its optimality check and stage 2
one certified polish. The state only changes where the search starts, never the answer's
definition (cold and warm agree to rounding).

Scaling: ``J`` and ``v_d`` are rescaled by a power of two so that ``max|J|`` is about 1 (the
least-squares problem is unchanged); finite extreme data (entries of 1e300 or subnormal) never
raise, and a non-finite intermediate falls back to ``clip(0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..layout import constant
from ..qp import FaultSetQP
from .dual_newton_core import RCOND, jacobi_svd
from .exact import OPTIMAL, TOLERANCE, as_kernel_array, dual_newton_kernel

Array = NDArray[np.float64]

#: A problem is feasible when the best reachable task velocity is within this of ``v_d``
#: [m/s], relative to ``1 + max|v_d|``.
FEASIBILITY_TOLERANCE = 1e-9
#: A bound joint is "pinned" in stage 2 when its stage-1 gradient exceeds this, relative to
#: ``(1 + max|J|) (1 + max|J u - v_d|)`` (the scipy-based version's threshold).
PIN_TOLERANCE = 1e-9
#: Stage-1 optimality: a bound joint may be freed only when its gradient points into the box by
#: more than this relative to ``max|J| (max|J u - v_d| + eps max|v|)``.
GRADIENT_TOLERANCE = 1e-12
#: Newton iteration cap of stage 2 (a numpy integer: a Python int would be a numba literal,
#: compiling the exact kernel a second time).
STAGE2_MAX_ITER = constant(100)
#: Stage-2 answer accepted only if it meets ``J u = w`` to this, relative to ``1 + max|w|``.
STAGE2_TOLERANCE = 1e-12

#: A joint whose Jacobian column is below this relative to ``max|J|`` is treated as having no
#: effect on the task (its motion stays at ``clip(0)``).
IDLE_COLUMN = 1e-12
#: Machine epsilon.
EPS_V = float(np.finfo(np.float64).eps)

#: Kernel codes: stage 2 certified / stage-1 point kept / stage 1 hit its iteration cap /
#: non-finite data (``u = clip(0)``).
LEX_OPTIMAL = 0
STAGE1_ONLY = 1
BVLS_MAX_ITER = 2
NONFINITE = 3


@dataclass
class FallbackState:
    """Warm-start state of :func:`least_squares_motion` between consecutive calls.

    Attributes:
        status: Per joint (n,): -1 at the lower bound, +1 at the upper, 0 free (stage 1); float64,
            as in a solver's compiled state (one compiled specialisation serves both).
        x: Stage-1 solution (n,) [rad/s].
        lam: Stage-2 multiplier (m,).
        valid: Whether the fields hold a previous call's result (else the next call is cold).
        last_code: Kernel code of the last call (:data:`LEX_OPTIMAL`, ...).
    """

    status: Array = field(default_factory=lambda: np.zeros(0))
    x: Array = field(default_factory=lambda: np.zeros(0))
    lam: Array = field(default_factory=lambda: np.zeros(0))
    valid: bool = False
    last_code: int = -1

    def reset(self) -> None:
        """Forget the previous tick (the next call is cold)."""
        self.valid = False

    def prepare(self, n: int, m: int) -> bool:
        """Whether the next call of a problem with ``n`` joints and ``m`` rows starts warm; if
        not, fresh zeroed fields of those shapes."""
        warm = self.valid and self.status.shape == (n,) and self.lam.shape == (m,)
        if not warm:
            self.status, self.x, self.lam = np.zeros(n), np.zeros(n), np.zeros(m)
        return warm

    def record(self, code: int) -> None:
        """Keep a call's kernel code; a non-finite result is no warm start."""
        self.valid = code != NONFINITE
        self.last_code = code


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _lstsq_free(
    jac: Array, cols: NDArray[np.int64], nf: int, r: Array, z: Array
) -> None:  # pragma: no cover - compiled
    """``z[:nf]`` = minimum-norm least-squares solution of ``J[:, cols[:nf]] z = r`` (SVD)."""
    m = jac.shape[0]
    w = np.zeros((max(nf, 1), m))  # zeros: with no free joint the SVD still reads one row
    for a in range(nf):
        for i in range(m):
            w[a, i] = jac[i, cols[a]]
        z[a] = 0.0
    vm = np.empty((m, m))
    jacobi_svd(w, vm, 40)
    smax2 = 0.0
    s2 = np.empty(m)
    for i in range(m):
        acc = 0.0
        for a in range(nf):
            acc += w[a, i] * w[a, i]
        s2[i] = acc
        smax2 = max(smax2, acc)
    for i in range(m):
        if not (s2[i] > RCOND * RCOND * smax2 and s2[i] > 0.0):
            continue
        c = 0.0
        for h in range(m):
            c += vm[h, i] * r[h]
        c /= s2[i]
        for a in range(nf):
            z[a] += c * w[a, i]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def bvls_kernel(
    jac: Array, b: Array, lo: Array, hi: Array, status: Array, x: Array, warm: bool, max_iter: int
) -> tuple[int, int]:  # pragma: no cover - compiled
    """Stage 1: ``min |J x - b|^2`` over ``lo <= x <= hi`` by an active-set BVLS.

    Args:
        jac, b, lo, hi: The problem, shapes (m, n), (m,), (n,), (n,) (read-only is fine).
        status: (n,) in/out: -1 at lo, +1 at hi, 0 free; read on a warm start.
        x: (n,) in/out: the solution; on a warm start the previous one (clipped into the box).
        warm: Start from ``status``/``x`` (else from ``clip(0)``).
        max_iter: Cap on LS solves.

    Returns:
        ``(0 optimal | 1 iteration cap, LS solves)``; ``x`` is always inside the box.
    """
    m, n = jac.shape
    for j in range(n):
        if lo[j] == hi[j]:
            status[j] = -1
            x[j] = lo[j]
        elif warm:
            if status[j] < 0:
                x[j] = lo[j]
            elif status[j] > 0:
                x[j] = hi[j]
            else:
                x[j] = min(max(x[j], lo[j]), hi[j])
                if x[j] == lo[j]:
                    status[j] = -1
                elif x[j] == hi[j]:
                    status[j] = 1
        else:
            x[j] = min(max(0.0, lo[j]), hi[j])
            status[j] = -1 if x[j] == lo[j] else (1 if x[j] == hi[j] else 0)
    cols = np.empty(n, dtype=np.int64)
    z = np.empty(n)
    r = np.empty(m)
    res = np.empty(m)
    jmax = 0.0
    bmax = 0.0
    for i in range(m):
        bmax = max(bmax, abs(b[i]))
        for j in range(n):
            jmax = max(jmax, abs(jac[i, j]))
    solves = 0
    while solves < max_iter:
        nf = 0
        for j in range(n):
            if status[j] == 0:
                cols[nf] = j
                nf += 1
        for i in range(m):
            acc = b[i]
            for j in range(n):
                if status[j] != 0:
                    acc -= jac[i, j] * x[j]
            r[i] = acc
        _lstsq_free(jac, cols, nf, r, z)
        solves += 1
        # step from x_F towards z_F as far as the box allows
        alpha = 1.0
        for a in range(nf):
            j = cols[a]
            d = z[a] - x[j]
            if z[a] > hi[j] and d > 0.0:
                alpha = min(alpha, (hi[j] - x[j]) / d)
            elif z[a] < lo[j] and d < 0.0:
                alpha = min(alpha, (lo[j] - x[j]) / d)
        alpha = max(alpha, 0.0)
        inside = True
        for a in range(nf):
            j = cols[a]
            if alpha < 1.0:
                x[j] = x[j] + alpha * (z[a] - x[j])
            else:
                x[j] = z[a]
            # bind a joint that reached (or, by rounding, passed) a bound on the way
            if x[j] >= hi[j] or (alpha < 1.0 and z[a] > hi[j] and hi[j] - x[j] <= 1e-14 * (1.0 + abs(hi[j]))):
                x[j] = hi[j]
                status[j] = 1
                inside = False
            elif x[j] <= lo[j] or (alpha < 1.0 and z[a] < lo[j] and x[j] - lo[j] <= 1e-14 * (1.0 + abs(lo[j]))):
                x[j] = lo[j]
                status[j] = -1
                inside = False
        if not inside or alpha < 1.0:
            continue
        # inner optimum: free the bound joint whose gradient points most into the box
        rmax = 0.0
        for i in range(m):
            acc = -b[i]
            for j in range(n):
                acc += jac[i, j] * x[j]
            res[i] = acc
            rmax = max(rmax, abs(acc))
        gtol = GRADIENT_TOLERANCE * jmax * (rmax + EPS_V * bmax)
        best = -1
        worst = gtol
        for j in range(n):
            if status[j] == 0 or lo[j] == hi[j]:
                continue
            gj = 0.0
            for i in range(m):
                gj += jac[i, j] * res[i]
            into = -gj if status[j] < 0 else gj  # descent when moving off the bound
            if into > worst:
                worst = into
                best = j
        if best < 0:
            return 0, solves
        status[best] = 0
    return 1, solves


@nb.njit(cache=True, error_model="numpy", nogil=True)
def least_squares_kernel(
    jac: Array,
    v: Array,
    lo: Array,
    hi: Array,
    status: Array,
    x: Array,
    lam: Array,
    u: Array,
    warm: bool,
) -> tuple[int, float]:  # pragma: no cover - compiled
    """The lexicographic least-squares / min-norm motion (module doc) and its shortfall
    ``max|J u - v|`` [m/s]; njit, callable from other njit code.

    Args:
        jac, v, lo, hi: The QP's data, shapes (m, n), (m,), (n,), (n,) (read-only is fine).
        status, x: Stage-1 active set (n,) and solution (n,), in/out (warm start).
        lam: Stage-2 multiplier (m,), in/out (warm start; zeros for cold).
        u: Output (n,): the motion.
        warm: Use ``status``, ``x``, ``lam`` as the starting point.

    Returns:
        ``(code, shortfall)``, code :data:`LEX_OPTIMAL`, :data:`STAGE1_ONLY`,
        :data:`BVLS_MAX_ITER` or :data:`NONFINITE`.
    """
    code = _lex_motion(jac, v, lo, hi, status, x, lam, u, warm)
    m, n = jac.shape
    short = 0.0
    for i in range(m):
        acc = -v[i]
        for j in range(n):
            acc += jac[i, j] * u[j]
        short = max(short, abs(acc)) if not np.isnan(acc) else np.inf
    return code, short


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _lex_motion(
    jac: Array,
    v: Array,
    lo: Array,
    hi: Array,
    status: Array,
    x: Array,
    lam: Array,
    u: Array,
    warm: bool,
) -> int:  # pragma: no cover - compiled
    """:func:`least_squares_kernel` without the shortfall."""
    m, n = jac.shape
    jmax = 0.0
    vmax = 0.0
    for i in range(m):
        vmax = max(vmax, abs(v[i]))
        for j in range(n):
            jmax = max(jmax, abs(jac[i, j]))
    finite = np.isfinite(jmax) and np.isfinite(vmax)
    for j in range(n):
        finite = finite and np.isfinite(lo[j]) and np.isfinite(hi[j])
    if not finite or jmax == 0.0 or jmax < 1e-290:
        # no joint has a (representable) effect on the task: the min-norm motion is clip(0)
        for j in range(n):
            u[j] = min(max(0.0, lo[j]), hi[j])
            x[j] = u[j]
            status[j] = -1 if u[j] == lo[j] else (1 if u[j] == hi[j] else 0)
        return LEX_OPTIMAL if finite else NONFINITE
    # power-of-two rescaling (exact): max|J| in [0.5, 1)
    e = math.frexp(jmax)[1]
    js = np.empty((m, n))
    vs = np.empty(m)
    for i in range(m):
        vs[i] = math.ldexp(math.ldexp(v[i], -e // 2), -(e - e // 2))
        for j in range(n):
            js[i, j] = math.ldexp(math.ldexp(jac[i, j], -e // 2), -(e - e // 2))
    # a joint whose column is negligible (iiwa joint 7 in the position task: ~1e-17 from
    # rounding) cannot help the task; it keeps its min-norm value clip(0) instead of being used
    # to close a 1e-18 gap at the edge of the reachable set (with a huge multiplier)
    lo2 = np.empty(n)
    hi2 = np.empty(n)
    for j in range(n):
        cmax = 0.0
        for i in range(m):
            cmax = max(cmax, abs(js[i, j]))
        if cmax <= IDLE_COLUMN:
            lo2[j] = hi2[j] = min(max(0.0, lo[j]), hi[j])
        else:
            lo2[j] = lo[j]
            hi2[j] = hi[j]
    lo = lo2
    hi = hi2
    code1, _ = bvls_kernel(js, vs, lo, hi, status, x, warm, 10 * n + 20)
    ok = True
    for j in range(n):
        ok = ok and np.isfinite(x[j])
    if not ok:
        for j in range(n):
            u[j] = min(max(0.0, lo[j]), hi[j])
            x[j] = u[j]
            status[j] = -1 if u[j] == lo[j] else (1 if u[j] == hi[j] else 0)
        return NONFINITE
    for j in range(n):
        u[j] = x[j]
    # stage 2 on the joints whose stage-1 gradient is zero
    res = np.empty(m)
    wv = np.empty(m)
    rmax = 0.0
    for i in range(m):
        acc = 0.0
        for j in range(n):
            acc += js[i, j] * x[j]
        wv[i] = acc
        res[i] = acc - vs[i]
        rmax = max(rmax, abs(res[i]))
    pin_scale = PIN_TOLERANCE * (1.0 + 1.0) * (1.0 + rmax)  # max|js| < 1
    rest = np.empty(n, dtype=np.int64)
    nr = 0
    for j in range(n):
        if lo[j] == hi[j]:
            continue
        gj = 0.0
        for i in range(m):
            gj += js[i, j] * res[i]
        if status[j] != 0 and abs(gj) > pin_scale:
            continue  # pinned at its bound in every minimiser
        rest[nr] = j
        nr += 1
    if nr == 0:
        return STAGE1_ONLY if code1 else LEX_OPTIMAL
    jr = np.empty((m, nr))
    lr = np.empty(nr)
    hr = np.empty(nr)
    tr = np.empty(m)
    wmax = 0.0
    for i in range(m):
        wmax = max(wmax, abs(wv[i]))
    for a in range(nr):
        j = rest[a]
        lr[a] = lo[j]
        hr[a] = hi[j]
        for i in range(m):
            jr[i, a] = js[i, j]
    isrest = np.zeros(n, dtype=np.bool_)
    for a in range(nr):
        isrest[rest[a]] = True
    for i in range(m):
        acc = wv[i]
        for j in range(n):
            if not isrest[j]:
                acc -= js[i, j] * x[j]
        tr[i] = acc
    ur = np.empty(nr)
    if not warm:
        for i in range(m):
            lam[i] = 0.0
    code2, _ = dual_newton_kernel(jr, tr, lr, hr, lam, ur, TOLERANCE, STAGE2_MAX_ITER)
    if code2 != OPTIMAL and warm:
        for i in range(m):
            lam[i] = 0.0
        code2, _ = dual_newton_kernel(jr, tr, lr, hr, lam, ur, TOLERANCE, STAGE2_MAX_ITER)
    if code2 != OPTIMAL:
        for i in range(m):
            lam[i] = 0.0
        return STAGE1_ONLY
    # keep the min-norm candidate only if it reaches the same task velocity
    cand = x.copy()
    for a in range(nr):
        cand[rest[a]] = ur[a]
    dev = 0.0
    for i in range(m):
        acc = -wv[i]
        for j in range(n):
            acc += js[i, j] * cand[j]
        dev = max(dev, abs(acc))
    if not dev <= STAGE2_TOLERANCE * (1.0 + wmax):
        return STAGE1_ONLY
    for j in range(n):
        u[j] = cand[j]
    return BVLS_MAX_ITER if code1 else LEX_OPTIMAL


def least_squares_motion(qp: FaultSetQP, state: FallbackState | None = None) -> tuple[Array, float]:
    """Return ``(u, shortfall)``: the lexicographic least-squares / min-norm motion (n,)
    [rad/s] and ``max |J u - v_d|`` [m/s] it leaves.

    Args:
        qp: The (infeasible) problem.
        state: Optional warm-start state, updated in place (pass the same object every tick);
            ``None`` solves cold.
    """
    jac, v = as_kernel_array(qp.jacobian), as_kernel_array(qp.target_velocity)
    lo, hi = as_kernel_array(qp.lower), as_kernel_array(qp.upper)
    m, n = jac.shape
    st = FallbackState() if state is None else state  # a fresh one: a cold start
    warm = st.prepare(n, m)
    u = np.empty(n)
    code, shortfall = least_squares_kernel(jac, v, lo, hi, st.status, st.x, st.lam, u, warm)
    st.record(code)
    return u, shortfall


def is_feasible(shortfall: float, qp: FaultSetQP | None, vmax: float | None = None) -> bool:
    """Whether a least-squares shortfall [m/s] counts as meeting ``J u = v_d``; ``vmax`` is
    ``max|v_d|`` when the caller has it already (the registry's compiled residuals give it;
    then ``qp`` is not read)."""
    if vmax is None:
        assert qp is not None, "give the QP or its max|v_d|"
        vmax = float(np.max(np.abs(qp.target_velocity)))
    return shortfall <= FEASIBILITY_TOLERANCE * (1.0 + vmax)
