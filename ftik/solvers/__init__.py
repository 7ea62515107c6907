"""QP backends for the fault-set QP (6), behind one registry."""

from __future__ import annotations

from functools import partial
from typing import Any

from .base import Backend
from .exact_backend import ExactBackend
from .native import DaqpNative, ProxqpNative
from .qpsolvers_backend import QpsolversBackend
from .registry import (
    BackendSpec,
    Solver,
    available_solvers,
    backend_spec,
    register,
    registered_solvers,
    solve,
)

register(BackendSpec("exact", ExactBackend, ("numpy",), None, "semismooth Newton on the 3-D dual (reference)"))
for _name, _pkg, _mod in (
    ("quadprog", "quadprog", "quadprog"),
    ("osqp", "osqp", "osqp"),
    ("proxqp", "proxsuite", "proxsuite"),
    ("clarabel", "clarabel", "clarabel"),
    ("daqp", "daqp", "daqp"),
):
    register(
        BackendSpec(
            _name, partial(QpsolversBackend, _name), ("qpsolvers", _mod), f"qpsolvers {_pkg}", f"{_name} via qpsolvers"
        )
    )
register(BackendSpec("daqp-native", DaqpNative, ("daqp",), "daqp", "DAQP called directly, warm active set"))


def _pdnn(**options: Any) -> Backend:
    from .pdnn import PdnnBackend  # numba kernels load on first use, not on `import ftik`

    return PdnnBackend(**options)


register(BackendSpec("pdnn", _pdnn, ("numba",), "numba", "primal-dual neural network (7), numba fast-time Euler"))
register(
    BackendSpec(
        "proxqp-native", ProxqpNative, ("proxsuite",), "proxsuite", "ProxQP dense called directly, warm-started"
    )
)

__all__ = [
    "BackendSpec",
    "Solver",
    "available_solvers",
    "backend_spec",
    "register",
    "registered_solvers",
    "solve",
]
