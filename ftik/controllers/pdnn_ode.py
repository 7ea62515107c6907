r"""The closed-loop primal–dual network (10) as a stiff ODE, one control tick at a time.

State: the network's command ``u`` (the commanded joint velocity) [rad/s] and the actual joint
angles ``theta`` [rad], both shape (n,). With the plant's per-joint effectiveness ``s`` (1 healthy,
0 locked, in between a loss of effectiveness):

.. math::

    \epsilon \dot u = -u + P_\Omega\big(u - k u - c\, J(\theta)^T (r(\theta) - r_d(t))\big),
    \qquad \dot\theta = s \odot u.                                          \tag{10}

With ``s = 1`` this is the paper's (10) (``theta' = u``); it is (7) driven in real time with
``lambda = c (r - r_d)``. The paper writes ``c = 1``, which drops a factor ``1/eps``: with
``lambda = (r - r_d)/eps`` (``c = 1/eps``, the default here) the tracking error the paper reports
is reachable, with ``c = 1`` it is not (the arm lags the circle by 0.25 m). No term outside (10)
is added — in particular no feed-forward of ``dr_d/dt`` — so the error settles to the
quasi-static value ``e = -(J_F J_F^T)^{-1} v_d / c`` (``J_F``: columns of the joints free in the
box), which ``tests/test_pdnn_ode.py`` checks to 1 %. Its size is set by ``c`` and by how well
the free joints span the path direction: on paper-circle, joint 4 rides its position limit
(-120°) from 12.2 s to 18.8 s, leaving joints 1, 2, 6 with ``sigma_min`` down to 0.041, and the
error peaks at 9.2e-4 m (at 12.6 s) with ``c = 1/eps`` (4.8e-5 m without position limits in the box, as in the
paper). It scales as ``1/c``: ``c = 50/eps`` gives 1.75e-5 m (circle) and 9.9e-6 m (square);
``benchmarks/pdnn_ode_gain.py`` has the table.

Integrator (a deliberate choice)
--------------------------------
The linearisation is stiff: the command relaxes with rate ``k/eps`` (1e4 s^-1); the error modes
solve ``eps mu^2 + k mu + c sigma^2 = 0``, so with ``c = 1/eps`` they have ``|mu| ~ sigma/eps``
and for larger ``c`` they become faster and under-damped (damping ratio
``k / (2 sqrt(c eps sigma^2))``), while a control tick is 1 ms or 100 ms. Explicit schemes
would need steps of ~1e-5 s and a Pinocchio call (5–10 µs) per stage; scipy's BDF/LSODA/Radau
cost ~1 ms of Python overhead per call and tens of ms per stiff tick (Radau takes ~70 ms per
tick here). So:

* **Local linearisation per segment.** Each tick is cut into segments of at most
  ``relinearize_dt`` (default 1 ms: one segment per tick at 1 kHz, 100 at 10 Hz). At the
  segment start Pinocchio gives ``r_0 = r(theta_0)`` and ``J_0 = J(theta_0)`` (one call, reused
  from the previous segment's end), and inside the segment ``r(theta) ~ r_0 + J_0 (theta -
  theta_0)``, ``J(theta) ~ J_0``. The neglected term is ``O(|dtheta|^2)``; it is measured at the
  segment end and reported as ``info["linearization_residual"]`` [m]: below 1.1e-8 m per 1 ms
  segment on the paper's paths, against tracking errors of 1e-5–1e-3 m. Against scipy's Radau
  on the full nonlinear (10) (rtol 1e-10) the end-effector positions agree to ~2e-9 m.
* **L-stable SDIRK2 (Alexander 1977, gamma = 1 - 1/sqrt(2))** on the linearised,
  piecewise-linear system, compiled by numba. Each stage is a backward-Euler-type equation in
  ``u`` alone (``theta`` is eliminated: ``theta = theta_b + gamma h s ⊙ u``) solved by
  semismooth Newton on the projection's active set; on a piecewise-linear map it lands on the
  root once the active set is right (one step, usually), and the LU factors are reused while
  the active set does not change. A stage that does not converge makes the segment retry with
  twice the substeps (up to ``max_refinements`` times); ``info["success"]`` is ``False`` only if
  that fails too. ``r_d`` is sampled every ``sample_dt`` (default 0.25 ms) and interpolated
  linearly to the stage times.
* **Step size.** By default ``h = rho / omega`` with
  ``omega = max(k, sqrt(c eps lambda_max(J S J^T))) / eps`` the fastest modal rate and
  ``rho = 1``: with ``c = 1/eps`` that is ``h = eps`` (10 substeps per 1 ms tick); ``c = 50/eps``
  needs ~50. The max error over the paper's runs is the same to 4 digits for ``rho`` from 0.25
  to 2 (``rho = 2`` halves the cost; ``rho = 1`` keeps the agreement with Radau at 2e-9 m
  instead of 1.3e-8 m).

Locked joints: where ``s_j = 0`` the angle update is ``s_j u_j = 0`` exactly, so the joint's
angle is returned bit-for-bit unchanged. A joint that is locked only in the box
(``lower == upper == 0``) but healthy in the plant (``s_j = 1``) coasts on its decaying command
(time constant ``eps``: it travels ``eps u_j`` more), as in (10).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_vector, positive
from ..exceptions import InvalidInput
from ..faults import KnownFaults
from ..paths import Path
from ..qp import FaultSetQP, fault_box
from ..robot import Robot
from ..solvers import Solver
from .base import Step

#: Gain of the closed-loop PDNN runs of the CLI, scenarios and bench, times ``1/eps``. The
#: corrected paper gain ``1/eps`` (the class default) leaves 9.2e-4 m on paper-circle and
#: 5.1e-4 m on paper-square (joint 4 rides its -120 deg limit, the free Jacobian's smallest
#: singular value drops to 0.041, and the steady error of (10) is ``(J_F J_F^T)^{-1} v_d / c``);
#: ``50/eps`` meets the 2e-5 m target at ~5x the ODE substeps.
#: ``benchmarks/pdnn_ode_gain.py`` measures it.
PDNN_ODE_GAIN = 50.0

Array = NDArray[np.float64]

#: SDIRK2 (Alexander) diagonal coefficient.
GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


@nb.njit(cache=True)
def _lu_factor(a: Array, perm: NDArray[np.int64]) -> bool:  # pragma: no cover - compiled
    """In-place LU with partial pivoting (``P a = L U``, unit ``L``); False if singular."""
    n = a.shape[0]
    for i in range(n):
        perm[i] = i
    for col in range(n):
        piv = col
        best = abs(a[col, col])
        for r in range(col + 1, n):
            if abs(a[r, col]) > best:
                best = abs(a[r, col])
                piv = r
        if best == 0.0 or not math.isfinite(best):
            return False
        if piv != col:
            for c in range(n):
                tmp = a[col, c]
                a[col, c] = a[piv, c]
                a[piv, c] = tmp
            ip = perm[col]
            perm[col] = perm[piv]
            perm[piv] = ip
        inv = 1.0 / a[col, col]
        for r in range(col + 1, n):
            f = a[r, col] * inv
            a[r, col] = f
            if f != 0.0:
                for c in range(col + 1, n):
                    a[r, c] -= f * a[col, c]
    return True


@nb.njit(cache=True)
def _lu_solve(lu: Array, perm: NDArray[np.int64], b: Array, x: Array) -> None:  # pragma: no cover
    """``x <- A^{-1} b`` from :func:`_lu_factor`'s output."""
    n = b.shape[0]
    for i in range(n):
        acc = b[perm[i]]
        for c in range(i):
            acc -= lu[i, c] * x[c]
        x[i] = acc
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for c in range(i + 1, n):
            acc -= lu[i, c] * x[c]
        x[i] = acc / lu[i, i]


@nb.njit(cache=True)
def _interp(nodes: Array, x: float, r0: Array, out: Array) -> None:  # pragma: no cover - compiled
    """``out <- r0 - r_d`` with ``r_d`` interpolated linearly at fractional node index ``x``."""
    last = nodes.shape[0] - 1
    i = min(max(int(x), 0), last - 1) if last > 0 else 0
    f = x - i if last > 0 else 0.0
    for a in range(out.shape[0]):
        rd = nodes[i, a] if last == 0 else (1.0 - f) * nodes[i, a] + f * nodes[i + 1, a]
        out[a] = r0[a] - rd


@nb.njit(cache=True)
def sdirk2_segment(
    u0: Array,
    s: Array,
    lo: Array,
    hi: Array,
    jac: Array,
    r0: Array,
    rd_nodes: Array,
    seg: float,
    nsub: int,
    eps: float,
    k: float,
    c: float,
    tol: float,
    max_newton: int,
) -> tuple[Array, Array, int, bool]:  # pragma: no cover - compiled
    r"""Integrate the linearised (10) over one segment of length ``seg`` with ``nsub`` SDIRK2 steps.

    In the segment ``r(theta) = r_0 + J d`` with ``d = theta - theta_0``. Each implicit stage
    ``x = x_b + g f(x)`` (``g = gamma h``) is solved for ``U`` alone: with ``a = g/eps``,
    ``d(U) = d_b + g s⊙U``, ``e(U) = r_0 - r_d + J d(U)`` and
    ``z(U) = (1-k) U - c J^T e(U)``,

    .. math:: F(U) = (1 + a) U - u_b - a P_\Omega(z(U)) = 0,

    by semismooth Newton with the generalized Jacobian
    ``(1+a) I - a D ((1-k) I - c g J^T J S)``, ``D`` the 0/1 indicator of ``lo < z < hi``. The
    map is piecewise linear, so once ``D`` is right one step lands on the root; the LU factors
    are kept and reused for as long as ``D`` does not change (usually the whole segment).

    Args:
        u0: command at the segment start (n,) [rad/s]. s: effectiveness (n,).
        lo, hi: box (n,) [rad/s]. jac: ``J(theta_0)`` (m, n). r0: ``r(theta_0)`` (m,) [m].
        rd_nodes: ``r_d`` at ``M + 1`` equally spaced times over the segment (M + 1, m) [m];
            linearly interpolated to the stage times. seg: segment length [s]. nsub: steps.
        eps, k, c: the network's constants. tol: relative Newton tolerance. max_newton: cap.

    Returns:
        ``(u1, d, newton_iterations, ok)``: the command and ``theta - theta_0`` at the segment
        end; ``d_j`` is exactly 0 where ``s_j == 0``.
    """
    m, n = jac.shape
    h = seg / nsub
    nodes_m = rd_nodes.shape[0] - 1
    g = GAMMA * h
    a = g / eps
    w2 = (1.0 - GAMMA) / GAMMA
    # B = (1-k) I - c g J^T J S: d z / d U
    bmat = np.empty((n, n))
    for r in range(n):
        for col in range(n):
            acc = 0.0
            for i in range(m):
                acc += jac[i, r] * jac[i, col]
            bmat[r, col] = -c * g * acc * s[col]
        bmat[r, r] += 1.0 - k
    lu = np.empty((n, n))
    perm = np.empty(n, dtype=np.int64)
    lu_mask = np.full(n, -1, dtype=np.int8)  # active-set pattern the LU was built for
    mask = np.empty(n, dtype=np.int8)
    u = u0.copy()
    d = np.zeros(n)
    uu = np.empty(n)
    dd = np.empty(n)
    ub = np.empty(n)
    db = np.empty(n)
    u1 = np.empty(n)
    d1 = np.empty(n)
    z = np.empty(n)
    f = np.empty(n)
    dx = np.empty(n)
    e0 = np.empty(m)
    e = np.empty(m)
    total = 0
    have_lu = False
    for step in range(nsub):
        for stage in range(2):
            if stage == 0:
                # stage 1 at t + gamma h: base x, r_d interpolated linearly between the nodes
                for j in range(n):
                    ub[j] = u[j]
                    db[j] = d[j]
                    uu[j] = u[j]
                _interp(rd_nodes, nodes_m * (step + GAMMA) / nsub, r0, e0)
            else:
                # stage 2 at t + h: base x + (1 - gamma) h f(X1) = x + (1 - gamma)/gamma (X1 - x)
                for j in range(n):
                    ub[j] = u[j] + w2 * (u1[j] - u[j])
                    db[j] = d[j] + w2 * (d1[j] - d[j])
                    uu[j] = u1[j]
                _interp(rd_nodes, nodes_m * (step + 1.0) / nsub, r0, e0)
            ok = False
            for it in range(max_newton + 1):
                for j in range(n):
                    dd[j] = db[j] + g * s[j] * uu[j]
                for i in range(m):
                    acc = e0[i]
                    for j in range(n):
                        acc += jac[i, j] * dd[j]
                    e[i] = acc
                fmax = 0.0
                scale = 0.0
                changed = False
                for j in range(n):
                    acc = (1.0 - k) * uu[j]
                    for i in range(m):
                        acc -= c * jac[i, j] * e[i]
                    z[j] = acc
                    if acc <= lo[j]:
                        p = lo[j]
                        mask[j] = 0
                    elif acc >= hi[j]:
                        p = hi[j]
                        mask[j] = 0
                    else:
                        p = acc
                        mask[j] = 1
                    if mask[j] != lu_mask[j]:
                        changed = True
                    f[j] = (1.0 + a) * uu[j] - ub[j] - a * p
                    if abs(f[j]) > fmax:
                        fmax = abs(f[j])
                    if abs(uu[j]) > scale:
                        scale = abs(uu[j])
                if not math.isfinite(fmax):
                    break
                if fmax <= tol * (1.0 + scale) * (1.0 + a):
                    ok = True
                    break
                if it == max_newton:
                    break
                total += 1
                if changed or not have_lu:
                    for r in range(n):
                        for col in range(n):
                            val = -a * bmat[r, col] if mask[r] == 1 else 0.0
                            if r == col:
                                val += 1.0 + a
                            lu[r, col] = val
                        lu_mask[r] = mask[r]
                    have_lu = _lu_factor(lu, perm)
                    if not have_lu:
                        break
                _lu_solve(lu, perm, f, dx)
                for j in range(n):
                    uu[j] -= dx[j]
            if not ok:
                return u, d, total, False
            if stage == 0:
                for j in range(n):
                    u1[j] = uu[j]
                    d1[j] = dd[j]
            else:
                for j in range(n):
                    u[j] = uu[j]
                    d[j] = dd[j]
                    # a box-locked command decays geometrically onto its bound; land on it
                    # instead of lingering in subnormal numbers (a change below 1e-300)
                    if lo[j] == hi[j] and abs(u[j] - lo[j]) < 1e-300:
                        u[j] = lo[j]
    return u, d, total, True


@nb.njit(cache=True)
def _lambda_max_weighted(jac: Array, s: Array) -> float:  # pragma: no cover - compiled
    """Largest eigenvalue of ``J diag(s) J^T`` (LAPACK ``syevd`` on the m×m Gram matrix)."""
    m, n = jac.shape
    g = np.zeros((m, m))
    for a in range(m):
        for b in range(m):
            acc = 0.0
            for j in range(n):
                acc += jac[a, j] * s[j] * jac[b, j]
            g[a, b] = acc
    return np.linalg.eigvalsh(g)[-1]


def _vector(value: ArrayLike, n: int, name: str) -> Array:
    """``value`` as a fresh writable float64 (n,) array (finiteness is checked by the caller)."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name} must be a numeric array, got {type(value).__name__}") from exc
    if arr.shape != (n,):
        raise InvalidInput(f"{name} must have shape ({n},), got {arr.shape}")
    return arr


def warmup() -> None:
    """Compile (or load from numba's cache) the integrator's kernels."""
    n = 3
    ro = np.zeros(n)
    _lambda_max_weighted(np.eye(3), np.ones(3))
    sdirk2_segment(
        np.zeros(n), np.ones(n), -np.ones(n), np.ones(n), np.eye(3), ro, np.zeros((3, 3)),
        1e-3, 4, 1e-4, 1.0, 1e4, 1e-12, 5,
    )


@dataclass
class _Kin:
    q: Array
    r: Array
    jac: Array


class ClosedLoopPDNN:
    """The closed-loop network (10) with an explicit gain ``c`` on the tracking error; a
    controller (:class:`ftik.Controller`) as well as a per-tick integrator (:meth:`advance`).

    As a controller, each tick integrates (10) over ``[t, t + dt]`` from the measured ``q``
    with the effectiveness the controller *knows* (1 for a joint it does not know to be faulty,
    0 for a known lock) and commands the tick's mean network velocity
    ``(theta(t + dt) - q) / (dt s)``: a zero-order-hold plant with the same faults then moves
    the joints exactly where (10) took them, and one with faults the controller does not know
    moves them as the faults dictate. The box is :func:`ftik.qp.fault_box` without the
    effectiveness scaling (the network's own ``s`` accounts for a weakened joint).

    Infeasible stretches are reported like the QP controllers report them: each tick the QP
    (6) of the path velocity, ``J u = dr_d/dt`` in the box, is checked with ``exact``; where it
    cannot be met the tick's ``status`` is ``"infeasible"`` and ``fallback`` is set (the
    network then does its best, as (10) dictates), so :func:`ftik.simulate` counts and warns
    about those ticks for this controller too.

    Args:
        robot: A :class:`ftik.Robot` (Pinocchio kinematics, ``robot.kinematics(q)``).
        eps: Network time constant ``epsilon`` [s] (> 0).
        k: Network gain ``k`` (> 0).
        gain: ``c`` in (10) [rad²/(m²·s)], so that ``c J^T (r - r_d)`` is a joint velocity;
            ``None`` -> ``1/eps`` (:ref:`design-closed-loop`). The steady error scales as ``1/c``, the stiffness
            (and the substeps) as ``sqrt(c)``.
        max_substep: SDIRK2 step cap [s]; ``None`` -> ``rho / omega`` (see the module doc).
        rho: The step as a fraction of the inverse fastest modal rate when ``max_substep`` is
            ``None`` (> 0; default 1; the paper runs' max error is the same to 4 digits for
            ``rho`` in [0.25, 2]).
        relinearize_dt: Longest segment between two Pinocchio evaluations [s].
        sample_dt: Longest spacing of the samples of ``r_d`` in a segment [s]; ``r_d`` is
            interpolated linearly between them (default 2.5e-4 s: < 1e-10 m on the paper's circle;
            a path corner between two samples is rounded off within ``sample_dt``).
        newton_tol: Relative tolerance of a stage's Newton solve.
        max_newton: Newton iteration cap per stage.
        max_refinements: How many times a failing segment retries with twice the substeps.
        beta: Joint-position-limit gain [1/s] of the box when run as a controller.

    Raises:
        InvalidInput: non-positive ``eps``, ``k``, ``gain`` or step settings.
    """

    def __init__(
        self,
        robot: Robot,
        eps: float = 1e-4,
        k: float = 1.0,
        gain: float | None = None,
        max_substep: float | None = None,
        rho: float = 1.0,
        relinearize_dt: float = 1e-3,
        sample_dt: float = 2.5e-4,
        newton_tol: float = 1e-13,
        max_newton: int = 30,
        max_refinements: int = 4,
        beta: float = 2.0,
    ) -> None:
        self.robot = robot
        self.name = "pdnn-ode"
        self.beta = positive(beta, "beta")
        self.eps = positive(eps, "eps")
        self.k = positive(k, "k")
        self.gain = 1.0 / self.eps if gain is None else positive(gain, "gain")
        self.max_substep = None if max_substep is None else positive(max_substep, "max_substep")
        self.rho = positive(rho, "rho")
        self.relinearize_dt = positive(relinearize_dt, "relinearize_dt")
        self.sample_dt = positive(sample_dt, "sample_dt")
        self.newton_tol = positive(newton_tol, "newton_tol")
        if int(max_newton) < 1 or int(max_refinements) < 0:
            raise InvalidInput(
                f"need max_newton >= 1 and max_refinements >= 0, got {max_newton}, {max_refinements}"
            )
        self.max_newton = int(max_newton)
        self.max_refinements = int(max_refinements)
        self._kin: _Kin | None = None
        self._u = np.zeros(robot.nq)
        self._path: Path | None = None
        self._dt = 1e-3
        self._feasibility = Solver("exact")

    @property
    def tolerances(self) -> dict[str, float]:
        """The network's constants (``eps``, ``k``, ``gain``)."""
        return {"eps": self.eps, "k": self.k, "gain": self.gain}

    def meta(self) -> dict[str, Any]:
        """What a trajectory records about this controller."""
        return {"solver": self.name, "tolerances": self.tolerances, "beta": self.beta, "task": "position"}

    def reset(self, path: Path, dt: float, q0: Array) -> None:
        """Start a run: the network's command starts at rest."""
        self._dt = positive(dt, "dt")
        if self.beta * self._dt >= 1.0:
            raise InvalidInput(
                f"beta * dt = {self.beta * self._dt:.3g} must be < 1 to keep the joints inside their limits"
            )
        self._path = path
        self._u = np.zeros(self.robot.nq)
        self._kin = None
        self._feasibility.reset()

    def step(self, q: Array, t: float, known: KnownFaults) -> Step:
        """Integrate (10) over one tick and command its mean velocity (see the class doc)."""
        path = self._path
        assert path is not None, "call reset(path, dt, q0) first"
        dt = self._dt
        position, jac = self.kinematics(q)
        lower, upper = fault_box(self.robot, q, replace_effectiveness(known), self.beta)
        s = np.where(known.mask, 0.0, 1.0) if known.effectiveness is None else np.asarray(known.effectiveness)
        t0 = time.perf_counter()
        q_next, u_next, info = self.advance(q, self._u, t, t + dt, path.position, lower, upper, s)
        elapsed = time.perf_counter() - t0
        self._u = u_next
        moving = s > 0.0
        command = np.where(moving, (q_next - q) / (dt * np.where(moving, s, 1.0)), 0.0)
        qp = FaultSetQP.trusted(jac, np.asarray(path.velocity(t), dtype=float), lower, upper)
        reachable = self._feasibility.solve(qp).feasible
        status = "failed" if not info.get("success", True) else ("optimal" if reachable else "infeasible")
        return Step(command, position, qp, None, status, not reachable, elapsed, int(info.get("substeps", -1)))

    def kinematics(self, q: Array) -> tuple[Array, Array]:
        """``(r(q), J(q))`` [m], [m/rad] from Pinocchio, reusing the last call when ``q`` is unchanged."""
        kin = self._kin
        if kin is not None and (kin.q == q).all():
            return kin.r, kin.jac
        r, jac = self.robot.kinematics(q)
        self._kin = _Kin(q.copy(), r, jac)
        return r, jac

    @staticmethod
    def _sample(r_d: Callable[[float], ArrayLike], ts: float, seg: float, count: int, m: int) -> Array:
        """``r_d`` at ``count + 1`` equally spaced times over ``[ts, ts + seg]``, shape (count + 1, m)."""
        nodes = np.empty((count + 1, m))
        try:
            for i in range(count + 1):
                nodes[i] = r_d(ts + seg * i / count)
        except (ValueError, TypeError) as exc:
            raise InvalidInput(f"r_d must return ({m},) positions [m]: {exc}") from exc
        if not np.isfinite(nodes).all():
            raise InvalidInput("r_d returned a non-finite position")
        return nodes

    def substep(self, jac: Array, s: Array) -> float:
        """The SDIRK2 step [s] for a segment with Jacobian ``jac`` (3, n) and effectiveness ``s``."""
        if self.max_substep is not None:
            return self.max_substep
        lam = _lambda_max_weighted(jac, s)
        omega = max(self.k, math.sqrt(self.gain * self.eps * max(lam, 0.0))) / self.eps
        return self.rho / omega

    def advance(
        self,
        q: ArrayLike,
        u: ArrayLike,
        t0: float,
        t1: float,
        r_d: Callable[[float], ArrayLike],
        lower: ArrayLike,
        upper: ArrayLike,
        effectiveness: ArrayLike | None = None,
    ) -> tuple[Array, Array, dict[str, Any]]:
        """Integrate (10) over one control tick ``[t0, t1]``.

        Args:
            q: Joint angles ``theta(t0)`` [rad], shape (n,).
            u: Network command ``u(t0)`` [rad/s], shape (n,) (start from zeros).
            t0, t1: Tick bounds [s], ``t1 > t0``.
            r_d: Desired position ``t -> (3,)`` [m].
            lower, upper: The box ``Omega`` [rad/s], shape (n,), held over the tick.
            effectiveness: Plant effectiveness ``s`` in [0, 1], shape (n,); ``None`` -> all 1.

        Returns:
            ``(q1, u1, info)``: angles [rad] and command [rad/s] at ``t1``. ``info``:
            ``success`` (``False``: a segment failed even after refinement; ``q1, u1`` are then
            the state at the end of the last completed segment), ``substeps``, ``segments``,
            ``newton_iterations``, ``refinements``, ``linearization_residual`` (max
            ``|r(q_end) - r_0 - J_0 d|`` over the segments) [m], ``position`` ``r(q1)`` (3,) [m],
            ``jacobian`` ``J(q1)`` (3, n) and ``error`` ``r(q1) - r_d(t1)`` (3,) [m].

        Raises:
            InvalidInput: wrong shapes, NaN/inf, ``lower > upper``, ``t1 <= t0``, effectiveness
            outside [0, 1], or ``r_d`` not returning finite (3,) vectors.
        """
        n = self.robot.nq
        qv, uv = _vector(q, n, "q"), _vector(u, n, "u")
        lo, hi = _vector(lower, n, "lower"), _vector(upper, n, "upper")
        s = np.ones(n) if effectiveness is None else _vector(effectiveness, n, "effectiveness")
        if not np.isfinite(np.concatenate((qv, uv, lo, hi, s))).all():
            for x, name in ((qv, "q"), (uv, "u"), (lo, "lower"), (hi, "upper"), (s, "effectiveness")):
                as_vector(x, n, name)  # raises, naming the bad argument
        if (lo > hi).any():
            raise InvalidInput(f"lower > upper at joint indices {np.flatnonzero(lo > hi).tolist()}")
        if ((s < 0.0) | (s > 1.0)).any():
            raise InvalidInput(f"effectiveness must lie in [0, 1], got {s.tolist()}")
        t0f, t1f = float(t0), float(t1)
        if not (math.isfinite(t0f) and math.isfinite(t1f) and t1f > t0f):
            raise InvalidInput(f"need finite t1 > t0, got t0={t0!r}, t1={t1!r}")
        frozen = s == 0.0
        q_frozen = qv[frozen]

        span = t1f - t0f
        nseg = max(1, math.ceil(span / self.relinearize_dt - 1e-9))
        seg = span / nseg
        nsamp = max(1, math.ceil(seg / self.sample_dt - 1e-9))
        info: dict[str, Any] = {"success": True, "substeps": 0, "segments": nseg, "newton_iterations": 0,
                                "refinements": 0, "linearization_residual": 0.0}
        r, jac = self.kinematics(qv)
        rd_end = None
        for i in range(nseg):
            nodes = self._sample(r_d, t0f + i * seg, seg, nsamp, jac.shape[0])
            nsub = max(1, math.ceil(seg / self.substep(jac, s) - 1e-9))
            for attempt in range(self.max_refinements + 1):
                u_new, delta, nit, ok = sdirk2_segment(
                    uv, s, lo, hi, jac, r, nodes, seg, nsub, self.eps, self.k, self.gain,
                    self.newton_tol, self.max_newton,
                )
                info["newton_iterations"] += int(nit)
                ok = ok and bool(np.isfinite(u_new).all() and np.isfinite(delta).all())
                if ok or attempt == self.max_refinements:
                    break
                info["refinements"] += 1
                nsub *= 2
            info["substeps"] += nsub
            if not ok:
                info["success"] = False
                break
            predicted = r + jac @ delta
            qv = qv + delta
            qv[frozen] = q_frozen  # already bit-identical (s_j u_j = 0); kept as a guard
            uv = u_new
            r, jac = self.kinematics(qv)
            rd_end = nodes[-1]
            lin = float(np.abs(r - predicted).max())
            info["linearization_residual"] = max(info["linearization_residual"], lin)
        info["position"] = r.copy()
        info["jacobian"] = jac.copy()
        if rd_end is None or not info["success"]:
            rd_end = np.asarray(r_d(t1f), dtype=float)
        info["error"] = r - rd_end
        return qv, uv, info


def replace_effectiveness(known: KnownFaults) -> KnownFaults:
    """``known`` without effectiveness scaling of the box (locks kept)."""
    if known.effectiveness is None:
        return known
    return KnownFaults(known.locked, known.mask, None)
