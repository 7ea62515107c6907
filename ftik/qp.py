r"""The fault-set QP (6) of Li et al. 2020 and its box :math:`\Omega`.

.. math::

    \min_u \|u\|^2 \quad \text{s.t.} \quad J u = v_d, \quad u_{lo} \le u \le u_{hi}

``u`` is the joint velocity [rad/s], ``J`` the (m, n) task Jacobian (m = 3 for position),
``v_d`` the desired task velocity [m/s]. The box combines locked joints
(``u_lo = u_hi = 0``), velocity limits and joint position limits turned into velocity bounds
with a gain ``beta``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numba as nb
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ._validate import as_limits, as_matrix, as_vector, positive
from .exceptions import InvalidInput
from .layout import HEADER, Index
from .problem import WEIGHTED_AT, Problem

if TYPE_CHECKING:
    from .collision.shapes import Obstacle
    from .faults import KnownFaults
    from .robot import Robot

Array = NDArray[np.float64]

#: Largest magnitude ftik accepts in a QP's data (Jacobian [m/rad], target [m/s], bounds
#: [rad/s]). Physical values are below ~1e3; beyond 1e12 squares and products lose the digits
#: the solvers' tolerances need, and at ~1e154 they overflow.
MAX_MAGNITUDE = 1e12
#: Smallest non-zero magnitude accepted: below it a value's square underflows towards the
#: subnormal range (1e-150 squared is 1e-300), where LAPACK and some solvers misbehave or spin.
#: Zero itself is fine.
MIN_MAGNITUDE = 1e-150


def check_range(arr: Array, name: str) -> None:
    """Raise :class:`InvalidInput` naming the first entry of ``arr`` outside the accepted range:
    ``0`` or ``MIN_MAGNITUDE <= |x| <= MAX_MAGNITUDE``."""
    mag = np.abs(arr)
    bad = (mag > MAX_MAGNITUDE) | ((mag < MIN_MAGNITUDE) & (mag > 0.0))
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = idx[0] if len(idx) == 1 else idx
        raise InvalidInput(
            f"{name}[{where}] = {arr[idx]!r} is outside the range ftik accepts "
            f"(0 or {MIN_MAGNITUDE:g} <= |x| <= {MAX_MAGNITUDE:g}; scale the problem to SI units)"
        )


@dataclass(frozen=True, init=False)
class FaultSetQP:
    r"""One control tick's QP, validated on construction: the fault-set QP (6) and, beyond the
    paper, inequality rows and joint weights (:mod:`ftik.problem`),

    .. math:: \min_u u^T W u \;\text{s.t.}\; J u = v_d,\; G u \le h,\; u_{lo} \le u \le u_{hi}.

    Attributes:
        jacobian: Task Jacobian ``J``, shape (m, n) [m/rad].
        target_velocity: Desired task velocity ``v_d``, shape (m,) [m/s].
        lower: Lower joint-velocity bounds ``u_lo``, shape (n,) [rad/s].
        upper: Upper joint-velocity bounds ``u_hi``, shape (n,) [rad/s].
        G: Inequality rows, shape (p, n) (p = 0: none, the default) [h's unit per rad/s].
        h: Their right-hand sides, shape (p,).
        weights: Diagonal joint weights ``w`` of the objective ``u^T diag(w) u``, shape (n,),
            > 0 (all 1 by default: the paper's ``|u|^2``).
        record: The same problem as one flat array of the :class:`ftik.problem.Problem`
            layout, what every backend takes (read-only; the fields above are views of it).

    Every entry of ``J``, ``v_d``, the box, ``G`` and ``h`` must be 0 or have a magnitude in
    ``[MIN_MAGNITUDE, MAX_MAGNITUDE]`` = [1e-150, 1e12] (documented range; inside it every
    backend answers, see :func:`check_range`); weights in [1e-6, 1e6].

    Raises:
        InvalidInput: wrong shapes, NaN/inf, an entry outside the accepted range (named with its
            index and value), ``lower > upper`` anywhere, a non-positive weight.
    """

    jacobian: Array
    target_velocity: Array
    lower: Array
    upper: Array
    G: Array
    h: Array
    weights: Array
    record: Array

    def __init__(
        self,
        jacobian: ArrayLike,
        target_velocity: ArrayLike,
        lower: ArrayLike,
        upper: ArrayLike,
        G: ArrayLike | None = None,  # noqa: N803 - the rows' usual name
        h: ArrayLike | None = None,
        weights: ArrayLike | None = None,
    ) -> None:
        jac, v, lo, hi = jacobian, target_velocity, lower, upper
        # the usual case, float64 arrays of the right shapes and nothing more: checked and copied
        # into one frozen record by one compiled call; anything else (or a failed check) takes the
        # path below, which names what is wrong
        if G is None and h is None and weights is None and type(jac) is np.ndarray and type(v) is np.ndarray \
                and type(lo) is np.ndarray and type(hi) is np.ndarray:  # fmt: skip
            if jac.dtype is _F64 and v.dtype is _F64 and lo.dtype is _F64 and hi.dtype is _F64 and jac.ndim == 2:
                m, n = jac.shape
                if m and n and v.shape == (m,) and lo.shape == (n,) and hi.shape == (n,):
                    rec, idx = _fresh(n, m, 0)
                    if _pack_checked(jac, v, lo, hi, rec[idx.jacobian.start :]):
                        self._adopt(rec, idx)
                        return
        self._checked(jacobian, target_velocity, lower, upper, G, h, weights)

    def _adopt(self, rec: Array, idx: Index) -> None:
        """Take over the record ``rec`` (checked; ``idx`` where its fields sit) as the QP's
        frozen record; the fields, views of it, are made on first read (:meth:`__getattr__`: a
        solver reads only the record)."""
        rec.setflags(write=False)
        shape = (idx.target.stop - idx.target.start, idx.lower.stop - idx.lower.start, idx.bound.stop - idx.bound.start)
        self.__dict__.update(record=rec, _idx=idx, _shape=shape)

    def __getattr__(self, name: str) -> Any:
        """The fields as views of the record, made on the first read of one (only called for an
        attribute not yet set)."""
        got = self.__dict__
        if name not in _VIEWS or "_idx" not in got:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        rec, idx, (m, n, _) = got["record"], got["_idx"], got["_shape"]
        got.update(
            jacobian=rec[idx.jacobian].reshape(m, n), target_velocity=rec[idx.target], lower=rec[idx.lower],
            upper=rec[idx.upper], G=rec[idx.rows].reshape(-1, n), h=rec[idx.bound], weights=rec[idx.weights],
        )  # fmt: skip
        return got[name]

    def _checked(
        self, jacobian: ArrayLike, target_velocity: ArrayLike, lower: ArrayLike, upper: ArrayLike,
        G: ArrayLike | None, h: ArrayLike | None, weights: ArrayLike | None,  # noqa: N803
    ) -> None:  # fmt: skip
        """Validate with a message naming what is wrong; keep a frozen record."""
        jac = as_matrix(jacobian, (None, None), "jacobian")
        m, n = jac.shape
        if m == 0 or n == 0:
            raise InvalidInput(f"jacobian must be non-empty, got shape {jac.shape}")
        v = as_vector(target_velocity, m, "target_velocity")
        lo = as_vector(lower, n, "lower")
        hi = as_vector(upper, n, "upper")
        bad = np.flatnonzero(lo > hi)
        if bad.size:
            raise InvalidInput(
                f"lower > upper at joint indices {bad.tolist()}: lower={lo[bad].tolist()}, upper={hi[bad].tolist()}"
            )
        if (G is None) != (h is None):
            raise InvalidInput("inequality rows need both G (p, n) and h (p,)")
        g = np.zeros((0, n)) if G is None else as_matrix(G, (None, n), "G")
        hv = np.zeros(0) if h is None else as_vector(h, g.shape[0], "h")
        w = np.ones(n) if weights is None else as_vector(weights, n, "weights")
        low = np.flatnonzero(~((w >= MIN_WEIGHT) & (w <= MAX_WEIGHT)))
        if low.size:
            raise InvalidInput(
                f"weights must lie in [{MIN_WEIGHT:g}, {MAX_WEIGHT:g}], got weights[{int(low[0])}] = {w[low[0]]!r}"
            )
        for name, arr in (("jacobian", jac), ("target_velocity", v), ("lower", lo), ("upper", hi), ("G", g),
                          ("h", hv)):  # fmt: skip
            check_range(arr, name)
        rec, idx = _fresh(n, m, g.shape[0])
        for where, arr in ((idx.jacobian, jac), (idx.target, v), (idx.lower, lo), (idx.upper, hi), (idx.rows, g),
                           (idx.bound, hv), (idx.weights, w)):  # fmt: skip
            rec[where] = arr.ravel()  # never freeze the caller's arrays: copied into the record
        rec[idx.weighted] = float(np.any(w != 1.0))
        self._adopt(rec, idx)

    @classmethod
    def from_record(cls, record: Array, index: Index | None = None) -> FaultSetQP:
        """The QP of a problem record (:mod:`ftik.problem`), taken over without validation or a
        copy and made read-only, for ftik's own loops whose records are valid by construction (a
        tick's ``Out.PROBLEM``; ``index``: its shape's :func:`record_index`, when the caller knows
        it, else read from the record's header). Public callers use the normal constructor."""
        qp = object.__new__(cls)
        if index is None:
            head = record[: HEADER * len(Problem)].reshape(len(Problem), HEADER)
            n, m, p = int(head[Problem.JACOBIAN, 2]), int(head[Problem.JACOBIAN, 1]), int(head[Problem.ROWS, 1])
            index = record_index(n, m, p)
        qp._adopt(record, index)
        return qp

    @classmethod
    def trusted(
        cls, jacobian: Array, target_velocity: Array, lower: Array, upper: Array, G: Array | None = None,  # noqa: N803
        h: Array | None = None,
    ) -> FaultSetQP:  # fmt: skip
        """Build without validation, for hot loops whose inputs are valid by construction
        (ftik's own controller): the arrays are copied into a fresh record (unit weights).
        Public callers use the normal constructor."""
        m, n = jacobian.shape
        p = 0 if G is None else G.shape[0]
        rec, idx = _fresh(n, m, p)
        rec[idx.jacobian] = jacobian.ravel()
        rec[idx.target] = target_velocity
        rec[idx.lower] = lower
        rec[idx.upper] = upper
        if p:
            rec[idx.rows] = G.ravel()  # type: ignore[union-attr]
            rec[idx.bound] = h
        qp = object.__new__(cls)
        qp._adopt(rec, idx)
        return qp

    @property
    def n(self) -> int:
        """Number of joints (decision variables)."""
        return int(self._shape[1])

    @property
    def m(self) -> int:
        """Number of task rows (equality constraints)."""
        return int(self._shape[0])

    @property
    def p(self) -> int:
        """Number of inequality rows."""
        return int(self._shape[2])

    @property
    def locked(self) -> NDArray[np.bool_]:
        """Mask of joints whose box is a single point (``lower == upper``), shape (n,)."""
        return np.asarray(self.lower == self.upper)

    def equality_residual(self, u: Array) -> float:
        """``max |J u - v_d|`` [m/s]."""
        return float(np.abs(self.jacobian @ u - self.target_velocity).max())

    def bound_violation(self, u: Array) -> float:
        """``max(u_lo - u, u - u_hi, 0)`` [rad/s]."""
        return max(0.0, float((self.lower - u).max()), float((u - self.upper).max()))

    def row_violation(self, u: Array) -> float:
        """``max(G u - h, 0)`` (0 without rows)."""
        return max(0.0, float((self.G @ u - self.h).max())) if self.p else 0.0

    def _with_rows(
        self, robot: Robot, q: ArrayLike, obstacles: Sequence[Obstacle], self_collision: bool, safety: float,
        influence: float, speed: float,
    ) -> FaultSetQP:  # fmt: skip
        """This QP with the collision rows of ``robot`` at ``q`` (:func:`build_qp`)."""
        from .collision import build_collision_model
        from .collision.placements import placements_copy

        model = build_collision_model(robot, obstacles, self_collision=self_collision)
        qv = as_vector(q, robot.nq, "q")
        pin.computeJointJacobians(robot.model, robot.data, qv)
        jac6 = np.asarray(robot.data.J).reshape(6, -1)  # (6,) from Pinocchio when nv = 1
        g, h, _, _ = model.rows(jac6, placements_copy(robot.data), safety, influence, speed)
        return FaultSetQP(self.jacobian, self.target_velocity, self.lower, self.upper, G=g, h=h,
                          weights=self.weights if self.record[WEIGHTED_AT] else None)  # fmt: skip

    def with_target(self, target_velocity: ArrayLike) -> FaultSetQP:
        """Same Jacobian, box, rows and weights with another target velocity."""
        rows = self.p > 0
        return FaultSetQP(self.jacobian, np.asarray(target_velocity), self.lower, self.upper,
                          G=self.G if rows else None, h=self.h if rows else None,
                          weights=self.weights if self.record[WEIGHTED_AT] else None)  # fmt: skip


#: The fields :meth:`FaultSetQP.__getattr__` makes, as views of the record.
_VIEWS = frozenset(("jacobian", "target_velocity", "lower", "upper", "G", "h", "weights"))

#: The accepted range of a joint weight (a weight's square root scales the Jacobian's columns).
MIN_WEIGHT = 1e-6
MAX_WEIGHT = 1e6

_HEADERS: dict[tuple[int, int, int], tuple[Array, Index]] = {}


def record_index(n: int, m: int, p: int) -> Index:
    """Where the fields of a problem record of ``n`` joints, ``m`` task rows and ``p`` inequality
    rows sit (computed once per shape)."""
    return _header(n, m, p)[1]



def _header(n: int, m: int, p: int) -> tuple[Array, Index]:
    key = (n, m, p)
    got = _HEADERS.get(key)
    if got is None:
        if len(_HEADERS) > 256:
            _HEADERS.clear()
        got = _HEADERS[key] = (Problem.new(n=n, m=m, p=p), Index(Problem, n=n, m=m, p=p))
        got[0][got[1].weights] = 1.0
    return got


def _fresh(n: int, m: int, p: int) -> tuple[Array, Index]:
    """A new record of these sizes, header written, unit weights; and its :class:`Index`."""
    template, idx = _header(n, m, p)
    return template.copy(), idx


_F64 = np.dtype(np.float64)
_joint_jacobians = pin.computeJointJacobians
_frame_jacobian = pin.getFrameJacobian
_WORLD_ALIGNED = pin.LOCAL_WORLD_ALIGNED


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _in_range(x: float) -> bool:  # pragma: no cover - compiled
    a = abs(x)
    return a == 0.0 or (MIN_MAGNITUDE <= a <= MAX_MAGNITUDE)  # False for NaN and inf


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _pack_checked(jac: Array, v: Array, lo: Array, hi: Array, buf: Array) -> bool:  # pragma: no cover - compiled
    """Whether every entry is finite and in the accepted range and ``lo <= hi``; if so the four
    arrays are copied into ``buf`` (``J`` row-major, ``v``, ``lo``, ``hi``). One call for what
    :meth:`FaultSetQP._checked` does with numpy (which then names the first bad entry)."""
    m, n = jac.shape
    k = 0
    for i in range(m):
        for j in range(n):
            x = jac[i, j]
            if not _in_range(x):
                return False
            buf[k] = x
            k += 1
    for i in range(m):
        if not _in_range(v[i]):
            return False
        buf[k] = v[i]
        k += 1
    for j in range(n):
        if not (_in_range(lo[j]) and _in_range(hi[j]) and lo[j] <= hi[j]):
            return False
        buf[k + j] = lo[j]
        buf[k + n + j] = hi[j]
    return True


@dataclass(slots=True)  # not frozen: a frozen init costs ~3 µs per tick
class Solution:
    """What a backend returns for a :class:`FaultSetQP`.

    Attributes:
        x: Joint velocity ``u`` [rad/s], shape (n,). Always inside the box up to the
            backend's tolerance; on an infeasible problem, the least-squares-feasible motion;
            where the backend failed on a feasible problem (``found`` ``False``), that motion
            too: it meets ``J u = v_d`` to the feasibility tolerance (1e-9 (1 + max|v_d|) m/s),
            though it is not certified the minimum norm.
        found: ``True`` when ``x`` solves the QP (feasible, optimal to the tolerance) or is the
            fallback of an infeasible problem; ``False`` when the backend failed.
        solver: Backend name.
        status: ``"optimal"``, ``"infeasible"`` (fallback used), ``"blocked"`` (the box could meet
            ``J u = v_d`` but not inside the rows: fallback used), ``"max_iter"``, ``"failed"``,
            ``"time_limit"`` (the solver's ``time_limit_s`` ran out: ``x`` is the fallback).
        solve_time_s: Wall time of the solve call [s] (the fallback, when used, included).
        equality_residual: ``max |J x - v_d|`` [m/s] against the requested ``v_d``.
        bound_violation: ``max(u_lo - x, x - u_hi, 0)`` [rad/s].
        feasible: Whether ``J u = v_d`` could be met inside the box.
        fallback: Whether ``x`` is the least-squares-feasible fallback (:ref:`design-qp`).
        iterations: Iterations used, where the backend reports them.
        dual: Equality multipliers ``lambda`` (m,), where the backend gives them.
        raw_status: What the backend itself reported, before ftik checked its answer
            (``"optimal"``, ``"infeasible"``, ``"max_iter"``, ``"failed"``), or ``"skipped"``:
            a controller tick inside an infeasible stretch, where the fallback's own shortfall
            certified the QP infeasible without calling the backend (:class:`ftik.QPController`).
        backend_time_s: Wall time of the backend call alone [s] (``solve_time_s`` minus ftik's
            checks and fallback).
        tolerances: Tolerances the backend ran with (part of every published result).
        info: Backend-specific extras only.
        row_violation: ``max(G x - h, 0)`` of the inequality rows (0 without rows).
        dual_rows: The rows' multipliers ``mu >= 0`` (p,), where the backend gives them.
    """

    x: Array
    found: bool
    solver: str
    status: str
    solve_time_s: float
    equality_residual: float
    bound_violation: float
    feasible: bool = True
    fallback: bool = False
    iterations: int | None = None
    dual: Array | None = None
    raw_status: str = ""
    backend_time_s: float = float("nan")
    tolerances: dict[str, float] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    row_violation: float = 0.0
    dual_rows: Array | None = None


@nb.njit(cache=True, error_model="numpy", nogil=True)
def box_kernel(
    q: Array,
    beta: float,
    q_min: Array,
    q_max: Array,
    vmax: Array,
    locked: NDArray[Any],
    lower: Array,
    upper: Array,
) -> None:  # pragma: no cover - compiled
    """The box into ``lower``, ``upper`` (n,): ``clip(beta (q_min - q), -vmax, vmax)``,
    ``clip(beta (q_max - q), -vmax, vmax)``, 0 where ``locked`` (a bool mask, or non-zero
    floats). The one implementation of the box (compiled: seven joints, so numpy's per-call
    overhead would dominate); no validation."""
    for j in range(q.shape[0]):
        if locked[j]:
            lower[j] = 0.0
            upper[j] = 0.0
            continue
        lo = beta * (q_min[j] - q[j])
        hi = beta * (q_max[j] - q[j])
        lower[j] = min(max(lo, -vmax[j]), vmax[j])
        upper[j] = min(max(hi, -vmax[j]), vmax[j])


@nb.njit(cache=True, error_model="numpy", nogil=True)
def box_checked(
    q: Array,
    beta: float,
    q_min: Array,
    q_max: Array,
    vmax: Array,
    locked: NDArray[Any],
    lower: Array,
    upper: Array,
) -> bool:  # pragma: no cover - compiled
    """:func:`box_kernel` if every entry of ``q`` is finite (returns True); False, with
    ``lower``/``upper`` unwritten, otherwise."""
    for j in range(q.shape[0]):
        if not np.isfinite(q[j]):
            return False
    box_kernel(q, beta, q_min, q_max, vmax, locked, lower, upper)
    return True


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _build_packed(
    q: Array, beta: float, q_min: Array, q_max: Array, vmax: Array, locked: NDArray[Any], jac: Array, v: Array,
    buf: Array,
) -> bool:  # pragma: no cover - compiled
    """:func:`build_qp`'s usual case in one call: whether ``q`` is finite and the QP's entries
    pass :func:`_pack_checked`'s checks; if so ``buf`` holds ``J``, ``v`` and the box of
    :func:`box_kernel` (the :class:`FaultSetQP` layout)."""
    m, n = jac.shape
    for j in range(n):
        if not np.isfinite(q[j]):
            return False
    k = m * n + m
    box_kernel(q, beta, q_min, q_max, vmax, locked, buf[k : k + n], buf[k + n : k + 2 * n])
    return _pack_checked(jac, v, buf[k : k + n], buf[k + n : k + 2 * n], buf)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def accel_window(lower: Array, upper: Array, u_prev: Array, dv: Array) -> int:  # pragma: no cover - compiled
    """Intersect the box ``[lower, upper]`` (n,, in place) with the acceleration window
    ``[u_prev - dv, u_prev + dv]`` [rad/s] (any window around a centre ``u_prev``); where they do
    not meet (a lock or a position limit just became active) the joint's own bound nearest the
    window wins. Returns how many joints that was. The one implementation (the controller's
    tick and :func:`acceleration_box`)."""
    empty = 0
    for j in range(lower.shape[0]):
        lo = max(lower[j], u_prev[j] - dv[j])
        hi = min(upper[j], u_prev[j] + dv[j])
        if lo > hi:
            empty += 1
            lo = hi = upper[j] if u_prev[j] - dv[j] > upper[j] else lower[j]
        lower[j], upper[j] = lo, hi
    return empty


def acceleration_box(lower: ArrayLike, upper: ArrayLike, u_prev: ArrayLike, dv: ArrayLike) -> tuple[Array, Array, int]:
    """``[lower, upper] ∩ [u_prev - dv, u_prev + dv]`` per joint [rad/s] (new arrays), and how
    many joints had an empty intersection (:func:`accel_window`).

    Raises:
        InvalidInput: shapes that differ, NaN/inf.
    """
    lo = as_vector(lower, None, "lower").copy()
    n = lo.shape[0]
    hi = as_vector(upper, n, "upper").copy()
    count = accel_window(lo, hi, as_vector(u_prev, n, "u_prev"), as_vector(dv, n, "dv"))
    return lo, hi, int(count)


def fault_box(robot: Robot, q: Array, known: KnownFaults, beta: float) -> tuple[Array, Array]:
    """The box of ``robot`` at ``q`` [rad] given what the controller ``known`` (s): locked joints
    pinned at 0, weakened joints' velocity limits scaled by their effectiveness (the QP then plans
    the *actual* velocity; see :func:`command_for`). Unchecked: for ftik's own tick loops."""
    vmax = robot.qd_max if known.effectiveness is None else robot.qd_max * known.effectiveness
    lower, upper = np.empty(robot.nq), np.empty(robot.nq)
    box_kernel(q, beta, robot.q_min, robot.q_max, vmax, known.mask, lower, upper)
    return lower, upper


def command_for(planned: Array, known: KnownFaults) -> Array:
    """The command [rad/s] that makes weakened joints deliver the ``planned`` actual velocity:
    ``planned / s`` where ``0 < s < 1``, 0 where locked (unchanged without weakened joints)."""
    eff = known.effectiveness
    if eff is None:
        return planned
    return np.where(eff > 0.0, planned / np.where(eff > 0.0, eff, 1.0), 0.0)


def velocity_bounds(
    q: ArrayLike,
    q_min: ArrayLike,
    q_max: ArrayLike,
    qd_max: ArrayLike,
    locked: Iterable[int] = (),
    beta: float = 2.0,
    scale: ArrayLike | None = None,
) -> tuple[Array, Array]:
    r"""The box :math:`\Omega` as ``(lower, upper)`` joint-velocity bounds [rad/s].

    .. math::

        u_{lo} = \max(-\dot q_{max}, \beta(q_{min} - q)), \quad
        u_{hi} = \min(\dot q_{max}, \beta(q_{max} - q)),

    both clipped into ``[-qd_max, qd_max]`` (so ``lower <= upper`` even when ``q`` is outside
    its limits: the box then pushes the joint back at most at full speed), and
    ``lower = upper = 0`` for each locked joint.

    Args:
        q: Joint positions [rad], shape (n,).
        q_min, q_max: Joint position limits [rad], shape (n,); infinite for a continuous joint.
        qd_max: Joint velocity limits [rad/s], shape (n,), > 0.
        locked: 0-based indices of locked joints.
        beta: Position-limit gain [1/s], > 0.
        scale: Optional per-joint factor in [0, 1] on the velocity limits (e.g. the known
            effectiveness of a weakened joint), shape (n,).

    Raises:
        InvalidInput: wrong shapes, NaN/inf, ``q_min > q_max``, bad ``beta`` or index.
    """
    qv = as_vector(q, None, "q")
    n = qv.shape[0]
    lo_q = as_limits(q_min, n, "q_min")  # -inf, +inf: a continuous joint
    hi_q = as_limits(q_max, n, "q_max")
    vmax = as_vector(qd_max, n, "qd_max")
    b = positive(beta, "beta")
    if np.any(lo_q > hi_q):
        raise InvalidInput(f"q_min > q_max at indices {np.flatnonzero(lo_q > hi_q).tolist()}")
    if np.any(vmax <= 0):
        raise InvalidInput(f"qd_max must be > 0, got {vmax.tolist()}")
    if scale is not None:
        s = as_vector(scale, n, "scale")
        if np.any((s < 0) | (s > 1)):
            raise InvalidInput(f"scale must lie in [0, 1], got {s.tolist()}")
        vmax = vmax * s
    mask = np.zeros(n, dtype=np.bool_)
    for j in locked:
        if isinstance(j, (bool, np.bool_)) or not isinstance(j, (int, np.integer)) or not 0 <= int(j) < n:
            raise InvalidInput(f"locked joint index {j!r} out of range 0..{n - 1}")
        mask[j] = True
    lower, upper = np.empty(n), np.empty(n)
    box_kernel(qv, b, lo_q, hi_q, vmax, mask, lower, upper)
    return lower, upper


def build_qp(
    robot: Robot,
    q: ArrayLike,
    target_velocity: ArrayLike,
    locked: Iterable[int | str] = (),
    beta: float = 2.0,
    jacobian: ArrayLike | None = None,
    *,
    obstacles: Sequence[Obstacle] = (),
    self_collision: bool = False,
    safety_distance: float = 0.01,
    influence_distance: float = 0.04,
    damper_speed: float = 0.05,
) -> FaultSetQP:
    """Build the tick's :class:`FaultSetQP` for ``robot`` at configuration ``q``.

    Args:
        robot: A :class:`ftik.Robot`.
        q: Joint positions [rad], shape (nq,).
        target_velocity: Desired EE velocity [m/s], shape (3,) (feedback already added).
        locked: Locked joints by name or 0-based index.
        beta: Position-limit gain [1/s].
        jacobian: Precomputed (3, nq) Jacobian at ``q``; computed if ``None``.
        obstacles, self_collision, safety_distance, influence_distance, damper_speed: The
            velocity damper's rows ``G u <= h`` (as :class:`ftik.QPController`'s): one per
            capsule of :attr:`ftik.Robot.capsules` and obstacle, and per self-collision pair.

    Raises:
        InvalidInput: bad input (named), bad obstacles or damper parameters.
    """
    damper = (safety_distance, influence_distance, damper_speed)
    if type(obstacles) is not tuple or obstacles or self_collision is not False or damper != (0.01, 0.04, 0.05) \
            or not all(type(x) is float for x in damper):  # a scene or a damper given: checked (fmt: skip)
        from .collision import check_damper
        from .collision.shapes import check_scene

        obstacles, self_collision = check_scene(obstacles, self_collision)
        check_damper(safety_distance, influence_distance, damper_speed)
    if obstacles or self_collision:
        base = build_qp(robot, q, target_velocity, locked, beta, jacobian)
        return base._with_rows(robot, q, obstacles, self_collision, safety_distance, influence_distance,
                               damper_speed)  # fmt: skip
    n = robot.nq
    # float64 arrays of the right shapes: one compiled call checks q, builds the box and packs the
    # QP (the checks of the constructor); anything else, or a failed check, takes the path below,
    # which names what is wrong
    fast = type(q) is np.ndarray and q.dtype is _F64 and q.shape == (n,)
    b = beta if type(beta) is float and 0.0 < beta < np.inf else positive(beta, "beta")
    mask = robot.joint_mask(locked)
    v = target_velocity
    if fast and jacobian is None and type(v) is np.ndarray and v.dtype is _F64 and v.shape == (3,):
        # robot.kinematics_unchecked's Jacobian (the same two Pinocchio calls, so the same bits:
        # getFrameJacobian composes the frame's placement itself), without its position
        model, data = robot.model, robot.data
        _joint_jacobians(model, data, q)
        jac = _frame_jacobian(model, data, robot.frame_id, _WORLD_ALIGNED).reshape(6, -1)[:3]
        rec, idx = _fresh(n, 3, 0)
        if _build_packed(q, b, robot.q_min, robot.q_max, robot.qd_max, mask, jac, v,  # type: ignore[arg-type]
                         rec[idx.jacobian.start :]):  # fmt: skip
            qp = object.__new__(FaultSetQP)
            qp._adopt(rec, idx)
            return qp
    qv: Array = q if fast else as_vector(q, n, "q")  # type: ignore[assignment]
    lower, upper = np.empty(n), np.empty(n)
    # (the robot's limits are valid by construction)
    if not box_checked(qv, b, robot.q_min, robot.q_max, robot.qd_max, mask, lower, upper):
        as_vector(q, n, "q")  # raises, naming the non-finite entries
    jac = robot.kinematics_unchecked(qv)[1] if jacobian is None else np.asarray(jacobian)
    if type(v) is not np.ndarray:
        try:
            v = np.asarray(v)  # a list of floats takes the constructor's compiled path
        except (TypeError, ValueError):
            pass  # the constructor names what is wrong
    return FaultSetQP(jac, v, lower, upper)
