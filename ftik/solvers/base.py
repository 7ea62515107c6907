"""What every backend implements, and the helpers they share."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..layout import Index
from ..qp import FaultSetQP
from ._residuals import DESC_HEAD, pack_free
from .tick.layouts import NO_BACKEND, Out, State, out_sizes

Array = NDArray[np.float64]


@dataclass(slots=True)
class RawResult:
    """A backend's answer before ftik adds timing, residuals and the infeasibility fallback.

    Attributes:
        x: Joint velocity (n,), or ``None`` when the backend produced nothing usable.
        status: ``"optimal"``, ``"infeasible"``, ``"max_iter"`` or ``"failed"``.
        iterations: Iterations used, if reported.
        dual: Equality multipliers (m,), if reported.
        info: Extras (raw status, ...).
        reduced: Instead of ``x``, for backends that eliminated the locked joints: the answer
            on the free joints (nf,) and the :func:`make_desc` descriptor naming them. The
            registry expands it (locked joints at their lock value, exactly) while it checks it,
            in one compiled call.
    """

    x: Array | None
    status: str
    iterations: int | None = None
    dual: Array | None = None
    info: dict[str, Any] = field(default_factory=dict)
    reduced: tuple[Array, NDArray[np.int64]] | None = None

    def full_x(self, qp: FaultSetQP) -> Array | None:
        """``x``, or the expanded ``reduced`` answer (n,)."""
        if self.x is None and self.reduced is not None:
            x_free, desc = self.reduced
            if x_free.shape[0] == desc.shape[0] - DESC_HEAD:
                x = qp.lower.copy()
                x[desc[DESC_HEAD:]] = x_free
                self.x = x
        return self.x


class Backend:
    """Base of a QP backend instance; it may keep warm-start state between calls.

    A backend answers :meth:`run` (the library's own call, never raising for a numerical
    failure); :class:`ftik.Solver` checks the answer and adds the fallback. The optional members
    have defaults here:

    * :attr:`kernel` — a backend with a compiled solve (:class:`Kernel`) offers it, and ftik's
      controller tick and :meth:`ftik.Solver.solve` then run it inside one compiled call
      (stages, solve, settle); ``None`` (the default) means the Solver calls :meth:`run` on the
      QP built by the same compiled stages;
    * :meth:`set_time_limit` — hand the per-solve budget to a library that has its own limit
      (the default does nothing: the budget is still checked after the call).

    A user's backend may also just provide ``run``, ``reset`` and ``tolerances`` without
    subclassing (:meth:`ftik.Solver.from_backend`).
    """

    #: Tolerances the backend runs with, published with every result.
    tolerances: dict[str, float] = {}
    #: The compiled solve, for backends that have one.
    kernel: Kernel | None = None

    def run(self, qp: FaultSetQP) -> RawResult:
        """Solve ``qp``; never raise for a numerical failure, report it in ``status``."""
        raise NotImplementedError

    def reset(self) -> None:
        """Forget warm-start state."""

    def set_time_limit(self, seconds: float) -> None:  # noqa: B027 - optional, no-op by default
        """Use this budget per solve [s] where the library has its own limit."""


#: ``kernel.tick(q, jac6t, placements, ctrl, state, i, out) -> status``: a controller tick.
TickFn = Callable[..., int]
#: ``kernel.solve(prob, state, out) -> status``: one checked solve of a problem record.
SolveFn = Callable[..., int]


class Kernel:
    """A backend's compiled entry points and its options.

    Every backend with a compiled solve runs the same entries (:mod:`ftik.solvers.tick.template`),
    told apart by the backend code its states carry (``State.BACKEND``).

    Attributes:
        backend: The backend's code (:mod:`ftik.solvers.tick.layouts`: ``PDNN_NEWTON``, ...).
        tick: The controller tick, ``tick(q, jac6t, placements, ctrl, state, i, out) ->
            status`` (:mod:`ftik.solvers.tick.stages` around the solve, then the settle stage),
            with the smooth degraded mode.
        tick_ls: The same with the least-squares fallback (each compiles only its own mode).
        solve: One checked solve, ``solve(prob, state, out) -> status`` (``prob`` a problem
            record, :mod:`ftik.problem`).
        run: The backend's own answer, unchecked, ``run(prob, state, out) -> raw code``
            (:meth:`Backend.run`).
        options: The backend's options as stored in a state (its :class:`~ftik.solvers.tick.
            layouts.Options` layout, packed).
        warm_start: Whether solves start from the last checked optimum's multiplier.
        extras: ``extras(out, idx)``: the backend's ``Out.EXTRAS`` as :attr:`ftik.Solution.info`
            (optional; ``idx`` the shape's :class:`ftik.layout.Index`).
    """

    __slots__ = ("backend", "tick", "tick_ls", "solve", "run", "options", "warm_start", "extras", "_alone")

    def __init__(
        self,
        backend: int,
        options: Array,
        warm_start: bool,
        extras: Callable[[Array, Index], dict[str, Any]] | None = None,
    ) -> None:
        # imported here: the entries import every backend's step, and the backends import this module
        from .tick import template

        self.backend = int(backend)
        self.tick: TickFn = template.smooth_tick
        self.tick_ls: TickFn = template.ls_tick
        self.solve: SolveFn = template.checked_solve
        self.run: SolveFn = template.raw_run
        self.options, self.warm_start, self.extras = options, warm_start, extras
        self._alone = States(self)

    def run_alone(self, qp: FaultSetQP) -> tuple[int, Array, Index]:
        """``run`` on ``qp`` with the kernel's own states (the backend used without a Solver):
        the raw code, the ``Out`` array and where its fields sit."""
        m, n = qp.jacobian.shape
        slot = self._alone.slot(m, n, qp.p)
        out = np.empty(slot.out.size)
        code = self.run(qp.record, slot.state, out)
        return int(code), out, slot.out

    def reset(self) -> None:
        """Forget the warm starts of :meth:`run_alone`."""
        self._alone.reset()


class Slot:
    """A solver's persistent array of one QP shape (:class:`~ftik.solvers.tick.layouts.State`)
    and where the fields of that shape's ``Out`` arrays sit (:class:`ftik.layout.Index`)."""

    __slots__ = ("state", "out")

    def __init__(self, state: Array, out: Index) -> None:
        self.state, self.out = state, out


class States:
    """A solver's persistent arrays, one :class:`Slot` per QP shape (m task rows, n joints, p
    inequality rows), so a warm start never crosses a change of shape. Reset in place: a
    controller that holds one keeps a valid reference."""

    __slots__ = ("kernel", "slots")

    def __init__(self, kernel: Kernel | None) -> None:
        self.kernel = kernel
        self.slots: dict[tuple[int, int, int], Slot] = {}

    def slot(self, m: int, n: int, p: int = 0) -> Slot:
        """The slot of shape (m, n, p) (made on first use: no warm start, the kernel's options)."""
        slot = self.slots.get((m, n, p))
        if slot is None:
            options = np.zeros(0) if self.kernel is None else self.kernel.options
            state = State.new(n=n, m=m, k=options.shape[0], p=p)
            State.OPTIONS.view(state)[:] = options
            State.BACKEND.set(state, NO_BACKEND if self.kernel is None else self.kernel.backend)
            State.WARM.set(state, 1.0 if self.kernel is None or self.kernel.warm_start else 0.0)
            slot = self.slots[m, n, p] = Slot(state, Index(Out, **out_sizes(n, m, p)))
        return slot

    def get(self, m: int, n: int, p: int = 0) -> Array:
        """The state of shape (m, n, p)."""
        return self.slot(m, n, p).state

    def out(self, m: int, n: int, p: int = 0) -> Array:
        """A fresh (uninitialised) ``Out`` array for a QP of shape (m, n, p)."""
        return np.empty(self.slot(m, n, p).out.size)

    def reset(self) -> None:
        """Forget every warm start, fallback state and infeasible stretch (in place)."""
        for slot in self.slots.values():
            for f in (State.HELD_M, State.HELD_U, State.STRETCH, State.FB_VALID):
                f.set(slot.state, 0.0)


@dataclass(frozen=True)
class Reduced:
    """The QP with its locked joints (``lower == upper``) eliminated.

    Off-the-shelf solvers get degenerate equal bounds otherwise and return locked joints that
    are only approximately zero; eliminating them makes them exact.
    """

    free: NDArray[np.bool_]
    jacobian: Array
    target: Array
    lower: Array
    upper: Array
    fixed_value: Array
    rows: Array = field(default_factory=lambda: np.zeros((0, 0)))
    bound: Array = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def of(cls, qp: FaultSetQP) -> Reduced:
        """Eliminate ``qp``'s locked joints (new, writable arrays throughout); the rows too, as
        ``G_f u_f <= h - G_l lo_l``."""
        lo = qp.lower
        free = lo < qp.upper
        idx = np.flatnonzero(free)
        locked = np.flatnonzero(~free)
        jac = qp.jacobian
        target = qp.target_velocity.copy()
        bound = qp.h.copy()
        if locked.size and np.any(lo[locked]):  # locks at 0 (the usual case) leave v_d as it is
            target -= jac[:, locked] @ lo[locked]
            bound -= qp.G[:, locked] @ lo[locked]
        return cls(free, jac.take(idx, axis=1), target, lo.take(idx), qp.upper.take(idx), lo.copy(),
                   qp.G.take(idx, axis=1), bound)  # fmt: skip

    def expand(self, x_free: Array) -> Array:
        """Full (n,) solution from the free components (fixed ones at their bound value)."""
        x = self.fixed_value.copy()
        x[self.free] = x_free
        return x

    def trivial(self) -> RawResult:
        """Result when no joint is free: optimal if the fixed joints already meet the target."""
        x = self.fixed_value.copy()
        ok = float(np.max(np.abs(self.target))) <= 1e-12 * (1.0 + float(np.max(np.abs(self.target))))
        return RawResult(x if ok else None, "optimal" if ok else "infeasible", 0)


def make_desc(
    m: int,
    idx: NDArray[np.int64],
    jac: tuple[int, int, int],
    target: int = -1,
    target2: int = -1,
    lower: int = -1,
    upper: int = -1,
    neg_lower: int = -1,
    neg_upper: int = -1,
) -> NDArray[np.int64]:
    """Layout descriptor for :func:`ftik.solvers._residuals.pack_free`, for ``m`` task rows and
    the free joints ``idx`` (nf,): where, in a backend's flat buffer, ``J_f`` goes (``(offset,
    row stride, column stride)``) and the offsets of the reduced target ``t`` (twice if wanted),
    ``lo_f``, ``hi_f``, ``-lo_f``, ``-hi_f`` (-1: not written)."""
    head = [*jac, target, target2, lower, upper, neg_lower, neg_upper, m]
    assert len(head) == DESC_HEAD
    return np.array([*head, *idx.tolist()], dtype=np.int64)


class Workspace:
    """One free set's buffers and persistent solver state (see :class:`Eliminator`).

    Attributes:
        key: The free set's cache key (the free-joint mask's bytes).
        idx: Free joint indices, (nf,) int64.
        nf: Number of free joints.
        buf: Flat float64 buffer the library's arrays are views of; :meth:`Eliminator.load`
            writes the reduced QP into it in place.
        desc: Where each piece of the reduced QP goes in ``buf``, and ``idx`` (:func:`make_desc`).
        solver: The library's persistent solver object (``None`` until first set up).
        views: Named views of ``buf`` handed to the library (their layout is the library's).
        cold: The next solve must not use warm-start state (set by the backend, e.g. after a
            failed solve).
    """

    __slots__ = ("key", "idx", "nf", "buf", "desc", "solver", "views", "cold")

    def __init__(self, key: bytes, idx: NDArray[np.int64], buf: Array, desc: NDArray[np.int64], **views: Any) -> None:
        self.key = key
        self.idx = idx
        self.nf = int(idx.shape[0])
        self.buf = buf
        self.desc = desc
        self.solver: Any = None
        self.views = views
        self.cold = False


class Eliminator:
    """Locked joints eliminated cheaply, one :class:`Workspace` per free set.

    The QP handed to the library is ``min |u_f|^2 s.t. J_f u_f = v - J_l lo_l, lo_f <= u_f <=
    hi_f`` over the free joints ``f`` (``lo < hi``); locked joints are returned at their lock value
    exactly. Each free set gets its own buffers and solver object, so a warm start never crosses
    a change of the locked set, and going back to an earlier set resumes its own warm state.
    One compiled call per tick checks the free set and fills the buffers in place.

    Args:
        build: ``build(m, key, idx) -> Workspace`` for a new free set (``key``: its cache key,
            ``idx``: its free joint indices, (nf,)). It allocates the buffers and views; the
            backend sets its solver up lazily, on the first filled data.
        capacity: Workspaces kept at most (all are dropped when exceeded: the set of locks
            a controller meets is small).
    """

    def __init__(self, build: Callable[[int, bytes, NDArray[np.int64]], Workspace], capacity: int = 64) -> None:
        self.build = build
        self.capacity = capacity
        self.cache: dict[tuple[int, bytes], Workspace] = {}  # (m, free mask bytes) -> workspace
        self.last: Workspace | None = None

    def load(self, qp: FaultSetQP) -> Workspace:
        """The workspace of ``qp``'s free set, with the reduced ``qp`` written into its buffer."""
        jac, v, lo, hi = qp.jacobian, qp.target_velocity, qp.lower, qp.upper
        ws = self.last
        if ws is not None and pack_free(jac, v, lo, hi, ws.buf, ws.desc):
            return ws  # the usual tick: same free set as the last one, data written
        free = lo < hi
        key = free.tobytes()
        ws = self.cache.get((jac.shape[0], key))
        if ws is None:
            if len(self.cache) >= self.capacity:
                self.cache.clear()
            ws = self.cache[jac.shape[0], key] = self.build(jac.shape[0], key, np.flatnonzero(free).astype(np.int64))
        pack_free(jac, v, lo, hi, ws.buf, ws.desc)
        self.last = ws
        return ws

    def reset(self) -> None:
        """Drop every workspace (and with them all warm-start state)."""
        self.cache.clear()
        self.last = None
