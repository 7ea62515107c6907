"""Solver registry, the stateful :class:`Solver` a controller calls every tick, and :func:`solve`.

Backends register with the pip package that provides them; a missing package is reported as
:class:`ftik.SolverNotFound` naming that package, as qpsolvers does.
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._lazy import lazy_slot, plain
from ..exceptions import InfeasibleProblem, InvalidInput, SolverFailed, SolverNotFound
from ..layout import Index
from ..problem import WEIGHTED_AT, unit_weights, unweigh
from ..qp import FaultSetQP, Solution
from .base import Array, Backend, Kernel, RawResult, States, TickFn
from .status import (
    BLOCKED,
    FAILED,
    FALLBACK_FAILED,
    FALLBACK_OPTIMAL,
    INFEASIBLE,
    OPTIMAL,
    RAW_FAILED,
    RAW_OPTIMAL,
    RAW_STATUS,
    STATUS,
    TIME_LIMIT,
)
from .tick.built import (
    budget_solve,
    build_tick,
    build_tick_ls,
    finish_tick,
    open_solve,
    put_answer,
    put_reduced,
    settle_solve,
    settle_tick,
    settle_tick_ls,
)
from .tick.layouts import Out


@dataclass(frozen=True)
class BackendSpec:
    """A registered backend.

    Attributes:
        name: Name passed as ``solver=``.
        factory: Builds a backend instance from keyword options.
        modules: Python modules it imports (probed for availability).
        package: pip package(s) to install when a module is missing.
        description: One line for listings.
    """

    name: str
    factory: Callable[..., Backend]
    modules: tuple[str, ...]
    package: str | None
    description: str

    @property
    def available(self) -> bool:
        return all(importlib.util.find_spec(m) is not None for m in self.modules)


_REGISTRY: dict[str, BackendSpec] = {}
#: Where a problem record holds its WEIGHTED flag: the last entry (:data:`ftik.problem.WEIGHTED_AT`).
_WEIGHTED = WEIGHTED_AT
_F64 = np.dtype(np.float64)


def register(spec: BackendSpec) -> None:
    """Add (or replace) a backend in the registry."""
    _REGISTRY[spec.name] = spec


def registered_solvers() -> list[str]:
    """Every registered backend name, installed or not."""
    return list(_REGISTRY)


def available_solvers() -> list[str]:
    """Backend names whose packages are installed, in registration order."""
    return [name for name, spec in _REGISTRY.items() if spec.available]


def backend_spec(name: str) -> BackendSpec:
    """Look up a backend; raise :class:`SolverNotFound` for an unknown or missing one."""
    spec = _REGISTRY.get(name)
    if spec is None:
        raise SolverNotFound(f"unknown solver {name!r}; registered solvers: {registered_solvers()}", name)
    if not spec.available:
        raise SolverNotFound(
            f"solver {name!r} needs the package {spec.package!r}: pip install {spec.package}",
            name,
            spec.package,
        )
    return spec


class Solver:
    """A backend instance plus what ftik adds: the acceptance check, the infeasibility fallback,
    warm starts, timing, residuals.

    Keeps the backend's warm-start state between calls (:class:`ftik.solvers.base.States`, one
    per QP shape), so a controller gets warm starts by solving through the same object every
    tick. A backend with a compiled solve (:attr:`ftik.solvers.base.Backend.kernel`) runs, check
    and fallback included, in one compiled call; any other backend's answer is settled by the
    same compiled policy (:mod:`ftik.solvers.tick.settle`).

    Args:
        name: Backend name (see :func:`available_solvers`; default ``"pdnn"``, ftik's default everywhere).
        strict: Raise :class:`InfeasibleProblem` / :class:`SolverFailed` instead of returning a
            fallback or a ``found=False`` solution.
        time_limit_s: Optional budget per solve [s], > 0. Handed to the library where it has
            its own limit (OSQP ``time_limit``, Clarabel ``time_limit``, DAQP ``time_limit``);
            for every backend the call's wall time is also checked afterwards. A backend
            answer that is not a checked optimum within the budget gives ``status ==
            "time_limit"`` and the least-squares fallback (:class:`SolverFailed` or
            :class:`InfeasibleProblem` with ``strict``). A checked optimum is kept even if late
            (``info["over_budget"]``): the time is spent either way. ftik's own checks and the
            fallback add a bounded few tens of µs on top of the budget.
        **options: Backend options (tolerances, iteration caps, ...).

    A backend never raises through :meth:`solve`: any exception inside it (numpy, LAPACK, the
    library's own) becomes ``status == "failed"`` with the error text in ``info["error"]``.
    """

    def __init__(
        self, name: str = "pdnn", strict: bool = False, time_limit_s: float | None = None, **options: Any
    ) -> None:
        self.spec = backend_spec(name)
        self._setup(self.spec.factory(**options), name, strict, time_limit_s)

    def _setup(self, backend: Any, name: str, strict: bool, time_limit_s: float | None) -> None:
        self.name = name
        self.strict = bool(strict)
        self.time_limit_s = _budget(time_limit_s)
        self.backend = backend
        #: The backend's compiled solve, if it has one (a user's backend need not subclass Backend).
        self.kernel: Kernel | None = backend.kernel if isinstance(backend, Backend) else None
        if self.time_limit_s is not None:  # a user's backend that does not subclass Backend may lack it
            setter = getattr(backend, "set_time_limit", None)
            if callable(setter):
                setter(self.time_limit_s)
        self._tolerances = dict(backend.tolerances)
        self.states = States(self.kernel)
        self._tick_info: tuple[Array | None, dict[str, Any]] = (None, {})
        if self.kernel is None:
            _preload("settle")
        if self.time_limit_s is not None:
            _preload("budget")

    @classmethod
    def from_backend(
        cls,
        backend: Backend,
        name: str,
        *,
        strict: bool = False,
        description: str = "",
        time_limit_s: float | None = None,
    ) -> Solver:
        """A :class:`Solver` around a backend instance that is not (or need not be) registered,
        e.g. a user's own backend or a baseline.

        Args:
            backend: A :class:`ftik.solvers.base.Backend`, or any object with ``run``,
                ``reset`` and ``tolerances``.
            name: Name reported in every :class:`ftik.Solution`.
            strict: As for the constructor.
            description: One line for listings.
            time_limit_s: As for the constructor (passed on through ``set_time_limit`` if the
                backend has one).
        """
        for member in ("run", "reset"):
            if not callable(getattr(backend, member, None)):
                raise InvalidInput(f"backend {backend!r} has no {member}() method (see ftik.solvers.base.Backend)")
        if not isinstance(getattr(backend, "tolerances", None), dict):
            raise InvalidInput(f"backend {backend!r} has no tolerances dict (see ftik.solvers.base.Backend)")
        self = cls.__new__(cls)
        self.spec = BackendSpec(name, lambda **_: backend, (), None, description)
        self._setup(backend, name, strict, time_limit_s)
        return self

    @property
    def tolerances(self) -> dict[str, float]:
        """Tolerances the backend runs with."""
        return dict(self._tolerances)

    @property
    def tolerances_view(self) -> dict[str, float]:
        """The same dict every :class:`Solution` of this solver shares (read it, don't write)."""
        return self._tolerances

    def reset(self) -> None:
        """Forget warm-start state (the backend's, the fallback's, an infeasible stretch)."""
        self.backend.reset()
        self.states.reset()

    # ------------------------------------------------------------------ one solve

    def solve(self, qp: FaultSetQP) -> Solution:
        """Solve one QP. See :func:`ftik.solve` for what the result holds."""
        if type(qp) is not FaultSetQP and not isinstance(qp, FaultSetQP):
            raise InvalidInput(f"solve expects a FaultSetQP, got {type(qp).__name__}")
        prob = qp.record
        m, n, p = qp._shape
        slot = self.states.slot(m, n, p)
        state, idx = slot.state, slot.out
        out = np.empty(idx.size)
        kernel = self.kernel
        clock = time.perf_counter
        info: dict[str, Any] | None
        if kernel is not None:
            t0 = clock()
            try:
                kernel.solve(prob, state, out)
                t1 = clock()
                info = None  # the kernel's extras, read when the Solution's info is
            except Exception as exc:  # noqa: BLE001 - no library error may reach the caller
                t1 = clock()
                info = self._raised(exc)
                self._settle_guarded(out, qp, state, RAW_FAILED, False, info)
        else:
            open_solve(prob, out)
            t0 = clock()
            raw, answer = self._run_into(out, qp)
            t1 = clock()
            info = raw.info
            self._settle_guarded(out, qp, state, RAW_CODES.get(raw.status, RAW_FAILED), answer, info)
        late = self.time_limit_s is not None and t1 - t0 > self.time_limit_s
        if late:
            budget_solve(out)
        return self._finish(out, idx, qp, clock() - t0, t1 - t0, info, late)

    def _settle_guarded(
        self, out: Array, qp: FaultSetQP, state: Array, raw: int, answer: bool, info: dict[str, Any]
    ) -> None:
        """The compiled settle stage on ``out``; should it raise (never expected: a numerical
        corner of the fallback), the answer is ``clip(0)`` with status ``"failed"`` and the
        error in ``info["fallback_error"]``, and every warm state is dropped."""
        try:
            settle_solve(state, out, raw, answer)
        except Exception as exc:  # noqa: BLE001 - no error may reach the caller
            info["fallback_error"] = f"{type(exc).__name__}: {exc}"[:300]
            self.states.reset()
            open_solve(qp.record, out)
            x = Out.U.view(out)
            x[:] = np.clip(0.0, qp.lower, qp.upper)
            Out.EQUALITY.set(out, qp.equality_residual(x))
            Out.BOUND.set(out, qp.bound_violation(x))
            Out.STATUS.set(out, float(FALLBACK_FAILED))
            Out.RAW.set(out, float(raw))

    def _raised(self, exc: Exception) -> dict[str, Any]:
        """A backend exception as a ``"failed"`` result's info; the backend starts cold next time
        (no state that saw the exception survives)."""
        try:
            self.backend.reset()
        except Exception:  # noqa: BLE001, S110 - a backend that cannot even reset still answers below
            pass
        self.states.reset()
        return {"error": f"{type(exc).__name__}: {exc}"[:300]}

    # ------------------------------------------------------------------ ticks

    def tick_function(self, m: int, n: int, smooth: bool = True, p: int = 0) -> tuple[TickFn, Array, Index]:
        """The controller tick of this solver for ``m`` task rows and ``n`` joints, and the state
        it runs on: ``(tick, state)`` with ``tick(q, jac6t, placements, ctrl, state, i, out) ->
        status code`` (:mod:`ftik.solvers.tick`). A backend with a kernel gives its compiled
        tick itself; any other gets :meth:`_built_tick` (the QP built by the same compiled
        stages, the library called, its answer settled by the same policy). Also where the fields
        of the tick's ``Out`` array sit (:class:`ftik.layout.Index`). ``smooth``: the smooth
        degraded mode, else the least-squares fallback (:class:`ftik.QPController`'s
        ``degraded``); ``p`` the tick's inequality rows."""
        slot = self.states.slot(m, n, p)
        if self.kernel is not None:
            return (self.kernel.tick if smooth else self.kernel.tick_ls), slot.state, slot.out
        return (self._built_tick if smooth else self._built_tick_ls), slot.state, slot.out

    def _built_tick(
        self, q: Array, jac6t: Array, placements: Array, ctrl: Array, state: Array, i: int, out: Array
    ) -> int:
        """The tick of a backend without a kernel (:meth:`tick_function`), smooth degraded mode."""
        return self._built(build_tick, settle_tick, q, jac6t, placements, ctrl, state, i, out)

    def _built_tick_ls(
        self, q: Array, jac6t: Array, placements: Array, ctrl: Array, state: Array, i: int, out: Array
    ) -> int:
        """:meth:`_built_tick` with the least-squares fallback."""
        return self._built(build_tick_ls, settle_tick_ls, q, jac6t, placements, ctrl, state, i, out)

    def _built(
        self, build: Callable[..., bool], settle: Callable[..., int], q: Array, jac6t: Array, placements: Array,
        ctrl: Array, state: Array, i: int, out: Array,
    ) -> int:  # fmt: skip
        """A built tick: the compiled stages ``build`` (False: settled without the backend), the
        library on the QP they built, its answer through the compiled ``settle``."""
        if not build(q, jac6t, placements, ctrl, state, i, out):
            return finish_tick(ctrl, out)
        qp = FaultSetQP.from_record(Out.PROBLEM.view(out))
        raw, answer = self._run_into(out, qp)
        self._tick_info = (out, raw.info)
        return settle(ctrl, state, out, RAW_CODES.get(raw.status, RAW_FAILED), answer)

    def _run_into(self, out: Array, qp: FaultSetQP) -> tuple[RawResult, bool]:
        """The library backend on ``qp`` (in unit weights, :mod:`ftik.problem`), its answer
        written into ``out``."""
        unit = qp if not qp.record[_WEIGHTED] else FaultSetQP.from_record(unit_weights(qp.record))
        try:  # free when nothing is raised (zero-cost try since Python 3.11)
            raw = self.backend.run(unit)
        except Exception as exc:  # noqa: BLE001 - no library error may reach the caller (issue 14)
            raw = RawResult(None, "failed", info=self._raised(exc))
        answer = _put(out, unit, raw)
        if unit is not qp:
            unweigh(qp.record, Out.U.view(out))
        return raw, answer

    def tick_solution(self, out: Array, idx: Index, solve_s: float) -> Solution:
        """The :class:`Solution` of a controller tick from its ``Out`` array (what :meth:`solve`
        returns for the problem the tick solved; ``idx`` the shape's :class:`ftik.layout.Index`);
        ``solve_s`` [s] the tick's solve."""
        info: dict[str, Any] | None = None  # the kernel's extras, read when the Solution's info is
        if self.kernel is None:  # the library's extras, kept for the last tick only
            last, extras = self._tick_info
            info = dict(extras) if last is out else {}
        late = self.time_limit_s is not None and solve_s > self.time_limit_s
        return self._finish(out, idx, None, solve_s, solve_s, info, late)

    def over_budget_tick(self, ctrl: Array, out: Array) -> None:
        """Apply the time budget to a tick that ran over it (module doc of
        :mod:`ftik.solvers.tick.settle`; the command is recomputed)."""
        if budget_solve(out):
            finish_tick(ctrl, out)

    # ------------------------------------------------------------------ results

    def _finish(
        self, out: Array, idx: Index, qp: FaultSetQP | None, solve_s: float, backend_s: float,
        info: dict[str, Any] | None, late: bool,
    ) -> Solution:  # fmt: skip
        """The :class:`Solution` in ``out`` (``info`` the backend's extras, ``None``: the kernel's,
        read from ``out``), with ``strict`` applied. Its fields a loop rarely reads (residuals,
        multipliers, iterations, info) are read from ``out`` when first read (:class:`_Answer`)."""
        code = int(out[idx.status])
        raw_status = RAW_STATUS[int(out[idx.raw])]
        sol = _new_object(_Answer)
        sol.x, sol.found, sol.solver, sol.status = out[idx.u], code != FAILED and code != FALLBACK_FAILED, self.name, \
            STATUS[code]  # fmt: skip
        sol.solve_time_s, sol.backend_time_s, sol.tolerances = solve_s, backend_s, self._tolerances
        sol.feasible, sol.fallback = code != INFEASIBLE and code != BLOCKED, code in _FALLBACK
        sol.raw_status = "time_limit" if code == TIME_LIMIT else raw_status
        sol._src, sol._made = (out, idx, code, info, late, self.kernel), 0
        if self.strict:
            self._raise(sol, code, qp)
        return sol

    def _raise(self, sol: Solution, code: int, qp: FaultSetQP | None) -> None:
        if code == TIME_LIMIT:
            raise SolverFailed(
                f"solver {self.name!r} exceeded its budget of {self.time_limit_s:g} s "
                f"({sol.backend_time_s:.3g} s); least-squares fallback computed instead",
                self.name,
                qp,
            )
        if code == INFEASIBLE or code == BLOCKED:
            where = "the box" if code == INFEASIBLE else "the box and the inequality rows (the box alone could)"
            raise InfeasibleProblem(
                f"J u = v_d cannot be met inside {where}: best reachable is {sol.equality_residual:.3g} m/s "
                "away (least-squares fallback attached as .fallback)",
                qp,
                sol,
            )
        if not sol.found:
            raise SolverFailed(
                f"solver {self.name!r} failed on a feasible problem: {sol.raw_status} {sol.info}", self.name, qp
            )


_PRELOADED: set[str] = set()


def _preload(what: str) -> None:
    """Load the compiled settle path of library backends (``"settle"``) or the time budget's
    (``"budget"``) once per process, when the first solver that needs it is made, so that no
    solve pays numba's cache load (~10-40 ms per function; a compile on a fresh machine)."""
    if what in _PRELOADED:
        return
    qp = FaultSetQP(np.ones((1, 2)), np.array([0.5]), -np.ones(2), np.ones(2))  # read-only, as every QP's
    states = States(None)
    state, out = states.get(1, 2), states.out(1, 2)
    open_solve(qp.record, out)
    put_answer(out, np.zeros(2), _NO_DUAL, 0)
    settle_solve(state, out, RAW_FAILED, True)
    if what == "budget":
        budget_solve(out)
    _PRELOADED.add(what)


_FALLBACK = frozenset((INFEASIBLE, TIME_LIMIT, BLOCKED))
_new_object = object.__new__


def _info(sol: _Answer) -> dict[str, Any]:
    """A solve's :attr:`ftik.Solution.info`: the backend's extras and what ftik adds."""
    out, idx, code, info, late, kernel = sol._src
    if info is None:
        info = {} if kernel is None or kernel.extras is None else kernel.extras(out, idx)
    raw = int(out[idx.raw])
    if code == INFEASIBLE or code == BLOCKED:
        info["shortfall"] = float(out[idx.shortfall])
        if out[idx.degraded]:
            info["degraded"] = True
    elif code == FALLBACK_OPTIMAL:
        info["via"] = "least_squares_motion"
    elif code == TIME_LIMIT:
        info["raw_status"] = RAW_STATUS[raw]
    if raw == RAW_OPTIMAL and code != OPTIMAL:
        info["rejected"] = "backend said optimal but its x misses J u = v_d, the box or the rows by more than 1e-6"
    if late and code == OPTIMAL:
        info["over_budget"] = sol.backend_time_s
    return info


def _iterations(sol: _Answer) -> int | None:
    out, idx = sol._src[0], sol._src[1]
    it = int(out[idx.iterations])
    return None if it < 0 else it


def _dual_rows(sol: _Answer) -> Array | None:
    out, idx, code = sol._src[0], sol._src[1], sol._src[2]
    return out[idx.dual_rows] if code == OPTIMAL and idx.dual_rows.stop > idx.dual_rows.start else None


class _Answer(Solution):
    """A :class:`Solution` of a solve's ``Out`` array: ``x``, the status and the timing set, the
    other fields read from the array on first read (:func:`ftik._lazy.lazy_slot`)."""

    __slots__ = ("_src", "_made")
    _src: tuple[Array, Index, int, dict[str, Any] | None, bool, Kernel | None]
    _made: int

    equality_residual = lazy_slot(Solution, "equality_residual", 1, lambda s: float(s._src[0][s._src[1].equality]),
                                  "``max |J x - v_d|`` [m/s].")  # fmt: skip
    bound_violation = lazy_slot(Solution, "bound_violation", 2, lambda s: float(s._src[0][s._src[1].bound]),
                                "``max(u_lo - x, x - u_hi, 0)`` [rad/s].")  # fmt: skip
    row_violation = lazy_slot(Solution, "row_violation", 4, lambda s: float(s._src[0][s._src[1].row_violation]),
                              "``max(G x - h, 0)``.")  # fmt: skip
    iterations = lazy_slot(Solution, "iterations", 8, _iterations, "Iterations used, where reported.")
    dual = lazy_slot(Solution, "dual", 16, lambda s: s._src[0][s._src[1].dual] if s._src[2] == OPTIMAL else None,
                     "Equality multipliers (m,), where given.")  # fmt: skip
    dual_rows = lazy_slot(Solution, "dual_rows", 32, _dual_rows, "The rows' multipliers (p,), where given.")
    info = lazy_slot(Solution, "info", 64, _info, "Backend-specific extras (:class:`Solution`).")

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        return plain(self, Solution)


#: Raw codes of the status strings a backend's ``run`` reports.
RAW_CODES = {name: code for code, name in enumerate(RAW_STATUS)}


def _put(out: Array, qp: FaultSetQP, raw: RawResult) -> bool:
    """Write a library backend's answer into ``out``; whether it gave one of the right kind
    (float64 (n,), or a reduced answer on the free joints)."""
    it = -1 if raw.iterations is None else int(raw.iterations)
    x = raw.x
    if x is None and raw.reduced is not None:
        x_free, desc = raw.reduced
        if type(x_free) is np.ndarray and x_free.dtype == _F64 and x_free.ndim == 1:
            return bool(put_reduced(out, qp.lower, x_free, desc, it))
        return False
    if type(x) is not np.ndarray or x.dtype != _F64 or x.ndim != 1:
        return False
    dual = raw.dual if type(raw.dual) is np.ndarray and raw.dual.dtype == _F64 and raw.dual.ndim == 1 else _NO_DUAL
    return bool(put_answer(out, x, dual, it))


_NO_DUAL = np.zeros(0)


def solve(
    qp: FaultSetQP,
    solver: str = "pdnn",
    *,
    strict: bool = False,
    time_limit_s: float | None = None,
    **options: Any,
) -> Solution:
    """Solve the fault-set QP (6) with one backend.

    Args:
        qp: The problem.
        solver: Backend name, one of :func:`available_solvers` (default ``"pdnn"``).
        strict: If ``True``, raise :class:`ftik.InfeasibleProblem` when ``J u = v_d`` cannot be
            met in the box, and :class:`ftik.SolverFailed` when the backend fails or runs over
            ``time_limit_s``.
        time_limit_s: Budget of the backend call [s] (see :class:`Solver`); ``None``: none.
        **options: Backend options (e.g. tolerances).

    Returns:
        A :class:`ftik.Solution`. On an infeasible problem (non-strict), ``x`` is the
        least-squares-feasible motion and ``fallback`` / ``status == "infeasible"`` say so.

    Raises:
        SolverNotFound: unknown solver, or its package is missing (names the pip package).
        InvalidInput: ``qp`` is not a :class:`ftik.FaultSetQP`.
    """
    return Solver(solver, strict=strict, time_limit_s=time_limit_s, **options).solve(qp)


def _budget(seconds: float | None) -> float | None:
    """Validate a per-solve time budget [s]: ``None`` or a finite float > 0."""
    if seconds is None:
        return None
    from .._validate import positive

    return positive(seconds, "time_limit_s")



