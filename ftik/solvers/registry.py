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

from ..exceptions import InfeasibleProblem, SolverFailed, SolverNotFound
from ..qp import FaultSetQP, Solution
from ._residuals import ACCEPT_TOLERANCE, accept, expand_accept, residuals
from .base import Array, Backend, RawResult
from .fallback import FallbackState, is_feasible, least_squares_motion
from .fused import TickLayout, fallback_first_tick, fallback_tick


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
    """A backend instance plus what ftik adds: timing, residuals, the infeasibility fallback.

    Keeps the backend's warm-start state between calls, so a controller gets warm starts by
    calling :meth:`solve` every tick on the same object.

    Args:
        name: Backend name (see :func:`available_solvers`).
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
        self, name: str = "exact", strict: bool = False, time_limit_s: float | None = None, **options: Any
    ) -> None:
        self.spec = backend_spec(name)
        self.name = name
        self.strict = strict
        self.time_limit_s = _budget(time_limit_s)
        self.backend = self.spec.factory(**options)
        self._set_budget()
        self._tolerances = dict(self.backend.tolerances)
        self._checked = (0.0, 0.0)  # residuals of the last plausibility check
        self._fallback = FallbackState()  # warm start of consecutive infeasible ticks

    def _set_budget(self) -> None:
        """Hand the budget to a backend that has its own time limit (``set_time_limit``)."""
        setter = getattr(self.backend, "set_time_limit", None)
        if self.time_limit_s is not None and setter is not None:
            setter(self.time_limit_s)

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
            backend: Implements :class:`ftik.solvers.base.Backend` (``run``, ``reset``,
                ``tolerances``).
            name: Name reported in every :class:`ftik.Solution`.
            strict: As for the constructor.
            description: One line for listings.
            time_limit_s: As for the constructor (passed on through ``set_time_limit`` if the
                backend has one).
        """
        self = cls.__new__(cls)
        self.spec = BackendSpec(name, lambda **_: backend, (), None, description)
        self.name = name
        self.strict = strict
        self.time_limit_s = _budget(time_limit_s)
        self.backend = backend
        self._set_budget()
        self._tolerances = dict(backend.tolerances)
        self._checked = (0.0, 0.0)
        self._fallback = FallbackState()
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
        """Forget warm-start state (the backend's and the fallback's)."""
        self.backend.reset()
        self._fallback.reset()

    def _plausible(self, qp: FaultSetQP, x: np.ndarray) -> bool:
        """A backend's "optimal" is accepted only if x is finite, meets ``J x = v_d`` to
        :data:`ACCEPT_TOLERANCE` (relative to ``1 + max|v_d|``) and the box to the same."""
        if (x.dtype is not _F64 and x.dtype != _F64) or x.shape != qp.lower.shape:  # `is`: ~50 ns, `!=`: ~300
            return False
        eq, bound, ok = accept(qp.jacobian, qp.target_velocity, qp.lower, qp.upper, x, ACCEPT_TOLERANCE)
        self._checked = (eq, bound)
        return ok

    def solve(self, qp: FaultSetQP) -> Solution:
        """Solve one QP. See :func:`ftik.solve` for what the result holds."""
        if type(qp) is not FaultSetQP and not isinstance(qp, FaultSetQP):
            from ..exceptions import InvalidInput

            raise InvalidInput(f"solve expects a FaultSetQP, got {type(qp).__name__}")
        clock = time.perf_counter
        t0 = clock()
        try:  # free when nothing is raised (zero-cost try since Python 3.11)
            raw = self.backend.run(qp)
        except Exception as exc:  # noqa: BLE001 - no library error may reach the caller (issue 14)
            raw = self._raised(exc)
        t1 = clock()
        if raw.status == "optimal":
            x = raw.x
            if x is None and raw.reduced is not None:  # expanded (a new array) and checked at once
                x = qp.lower.copy()
                eq, bound, ok = expand_accept(
                    x, *raw.reduced, qp.jacobian, qp.target_velocity, qp.lower, qp.upper, ACCEPT_TOLERANCE
                )
                raw.x = x if ok or eq < np.inf else None
            else:
                ok = x is not None and self._plausible(qp, x)
                eq, bound = self._checked
        else:
            ok, x = False, None
        if ok and x is not None:
            if self.time_limit_s is not None and t1 - t0 > self.time_limit_s:
                raw.info["over_budget"] = t1 - t0
            # the usual tick: the backend's answer passed the check; positional fields in the
            # order of Solution's (keywords cost ~0.7 µs more per tick)
            return Solution(
                x, True, self.name, "optimal", clock() - t0, eq, bound, True, False,
                raw.iterations, raw.dual, "optimal", t1 - t0, self._tolerances, raw.info,
            )  # fmt: skip
        if self.time_limit_s is not None and t1 - t0 > self.time_limit_s and raw.status != "infeasible":
            raw.info["raw_status"] = raw.status
            raw.status = "time_limit"
        return self.resolve(qp, raw, t0, t1 - t0)

    def _raised(self, exc: Exception) -> RawResult:
        """A backend exception as a ``"failed"`` result; the backend starts cold next time (no
        state that saw the exception survives)."""
        try:
            self.backend.reset()
        except Exception:  # noqa: BLE001, S110 - a backend that cannot even reset still answers below
            pass
        return RawResult(None, "failed", info={"error": f"{type(exc).__name__}: {exc}"[:300]})

    def fallback_tick(self, out: Array, n: int, tick: tuple[Any, ...] | None = None) -> bool:
        """The least-squares fallback of a fused tick (:mod:`ftik.solvers.fused`) in one
        compiled call, on the QP in ``out`` (the backend certified it infeasible), or with
        ``tick`` = the kernel's leading arguments ``(q, jac6, rot, trans, mask, ctrl, i)`` on the
        QP it builds first (a tick of an infeasible stretch: the backend is not called, the
        fallback's shortfall certifies infeasibility). The motion is written into ``out``'s
        ``u``, with its residuals and shortfall (:meth:`fallback_solution` reads them). Whether
        the fallback answered: ``False`` where :meth:`resolve` or the backend must decide
        (``strict``, a shortfall within the feasibility tolerance, a failed fallback); the warm
        state is then already advanced, so a :meth:`resolve` repeats the same answer."""
        if self.strict:
            return False
        state = self._fallback
        warm = state.prepare(n, 3)
        if tick is None:
            code, infeasible = fallback_tick(out, n, state.status, state.x, state.lam, warm)
        else:
            code, infeasible = fallback_first_tick(*tick, out, state.status, state.x, state.lam, warm)  # type: ignore[call-arg]  # numba stubs
        state.record(code)
        return bool(infeasible)

    def fallback_solution(self, out: Array, n: int, solve_s: float, backend_s: float, raw_status: str) -> Solution:
        """The :class:`Solution` of a fused tick :meth:`fallback_tick` answered, from ``out``:
        what :meth:`resolve` returns for an infeasible QP (``raw_status`` ``"infeasible"``, or
        ``"skipped"`` inside an infeasible stretch)."""
        k = TickLayout(n).scalars  # equality residual, bound violation, shortfall
        return Solution(
            out[:n], True, self.name, "infeasible", solve_s, float(out[k]), float(out[k + 1]), False, True, None,
            None, raw_status, backend_s, self._tolerances, {"shortfall": float(out[k + 2])},
        )  # fmt: skip

    def resolve(self, qp: FaultSetQP, raw: RawResult, t0: float, backend_s: float) -> Solution:
        """Finish a tick whose backend answer is not a checked optimum: rejected answers,
        backend failures, an exceeded time budget and infeasible problems (least-squares
        fallback, SPEC §2).

        Args:
            qp: The problem. raw: The backend's answer. t0: ``time.perf_counter()`` at the start
                of the tick's solve [s]. backend_s: The backend's own time [s].
        """
        info = raw.info
        if raw.status == "optimal":
            info["rejected"] = "backend said optimal but its x misses J u = v_d or the box by more than 1e-6"
        try:
            u_ls, shortfall = least_squares_motion(qp, self._fallback)
        except Exception as exc:  # noqa: BLE001 - never expected; still no escape to the caller
            self._fallback.reset()
            info["fallback_error"] = f"{type(exc).__name__}: {exc}"[:300]
            u_ls, shortfall = np.clip(np.zeros(qp.n), qp.lower, qp.upper), float("nan")
        jac, v, lo, hi = qp.jacobian, qp.target_velocity, qp.lower, qp.upper
        eq, bound, vmax, _ = residuals(jac, v, lo, hi, u_ls)  # compiled: the usual case needs no more
        if shortfall != shortfall:  # NaN: the fallback itself failed
            x = np.clip(raw.x if raw.x is not None else np.zeros(qp.n), qp.lower, qp.upper)
            status, found, feasible, fallback = "failed", False, True, False
        elif not is_feasible(shortfall, qp, vmax):
            x, status, found, feasible, fallback = u_ls, "infeasible", True, False, True
            info["shortfall"] = shortfall
        elif raw.status == "time_limit":
            # over budget on a feasible problem: the least-squares motion meets J u = v_d to
            # FEASIBILITY_TOLERANCE, so it is the optimum, but computed by ftik, not the backend
            x, status, found, feasible, fallback = u_ls, "time_limit", True, True, True
        elif raw.status == "infeasible":
            # the backend's own tolerance is tighter than ftik's: J u = v_d holds to
            # FEASIBILITY_TOLERANCE, so the lexicographic least-squares motion is the optimum
            x, status, found, feasible, fallback = u_ls, "optimal", True, True, False
            info["via"] = "least_squares_motion"
        else:
            x = np.clip(raw.x if raw.x is not None else np.zeros(qp.n), qp.lower, qp.upper)
            status, found, feasible, fallback = "failed", False, True, False
        if x is not u_ls:
            eq, bound, _, _ = residuals(jac, v, lo, hi, x)
        sol = Solution(
            x, found, self.name, status, time.perf_counter() - t0, eq, bound, feasible, fallback,
            raw.iterations, raw.dual, raw.status, backend_s, self._tolerances, info,
        )  # fmt: skip  (positional, in Solution's field order: keywords cost ~1 µs)
        if self.strict and status == "time_limit":
            raise SolverFailed(
                f"solver {self.name!r} exceeded its budget of {self.time_limit_s:g} s "
                f"({backend_s:.3g} s); least-squares fallback computed instead",
                self.name,
                qp,
            )
        if self.strict and fallback:
            raise InfeasibleProblem(
                f"J u = v_d cannot be met inside the box: best reachable is {sol.equality_residual:.3g} m/s "
                "away (least-squares fallback attached as .fallback)",
                qp,
                sol,
            )
        if self.strict and not found:
            raise SolverFailed(f"solver {self.name!r} failed on a feasible problem: {status} {raw.info}", self.name, qp)
        return sol


def solve(
    qp: FaultSetQP,
    solver: str = "exact",
    *,
    strict: bool = False,
    time_limit_s: float | None = None,
    **options: Any,
) -> Solution:
    """Solve the fault-set QP (6) with one backend.

    Args:
        qp: The problem.
        solver: Backend name, one of :func:`available_solvers`.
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



