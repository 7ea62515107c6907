"""What every backend implements, and the helpers they share."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..qp import FaultSetQP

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
    """

    x: Array | None
    status: str
    iterations: int | None = None
    dual: Array | None = None
    info: dict[str, Any] = field(default_factory=dict)


class Backend(Protocol):
    """A QP backend instance. It may keep warm-start state between calls."""

    #: Tolerances the backend runs with, published with every result.
    tolerances: dict[str, float]

    def run(self, qp: FaultSetQP) -> RawResult:
        """Solve ``qp``; never raise for a numerical failure, report it in ``status``."""
        ...

    def reset(self) -> None:
        """Forget warm-start state."""
        ...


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

    @classmethod
    def of(cls, qp: FaultSetQP) -> Reduced:
        free = qp.lower < qp.upper
        jf = np.ascontiguousarray(qp.jacobian[:, free])
        target = qp.target_velocity - qp.jacobian[:, ~free] @ qp.lower[~free]
        return cls(free, jf, target, qp.lower[free], qp.upper[free], qp.lower.copy())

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
