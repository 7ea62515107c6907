"""QP backends for the fault-set QP (6), behind one registry."""

from __future__ import annotations

from functools import partial
from typing import Any

from .base import Backend, Kernel, RawResult
from .exact_backend import ExactBackend
from .native import ClarabelNative, DaqpNative, OsqpNative, ProxqpNative, QuadprogNative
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
register(BackendSpec("daqp-native", DaqpNative, ("daqp",), "daqp", "persistent daqp.Model, warm active set"))


def _pdnn(**options: Any) -> Backend:
    from .pdnn_backend import PdnnBackend  # numba kernels load on first use, not on `import ftik`

    return PdnnBackend(**options)


register(
    BackendSpec(
        "pdnn",
        _pdnn,
        ("numba",),
        "numba",
        "primal-dual neural network (7), free-set preconditioned (method='euler': the plain network)",
    )
)
register(
    BackendSpec("proxqp-native", ProxqpNative, ("proxsuite",), "proxsuite", "persistent ProxQP dense QP, warm-started")
)
register(BackendSpec("osqp-native", OsqpNative, ("osqp", "scipy"), "osqp", "persistent osqp.OSQP, updated in place"))
register(
    BackendSpec(
        "clarabel-native", ClarabelNative, ("clarabel", "scipy"), "clarabel", "persistent Clarabel solver, data updates"
    )
)
register(BackendSpec("quadprog-native", QuadprogNative, ("quadprog",), "quadprog", "quadprog.solve_qp, buffers reused"))

__all__ = [
    "Backend",
    "BackendSpec",
    "Kernel",
    "RawResult",
    "Solver",
    "available_solvers",
    "backend_spec",
    "register",
    "registered_solvers",
    "solve",
]
