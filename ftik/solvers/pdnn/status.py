"""Return codes of both PDNN kernels (:func:`ftik.solvers.pdnn.euler.pdnn_kernel` and
:func:`ftik.solvers.pdnn.newton.pdnn_solve_kernel`) and their status strings."""

from __future__ import annotations

#: The stopping rule was met.
OPTIMAL = 0
#: The step cap was hit (or, for ``"newton"``, no progress was left): status ``"max_iter"``.
CAPPED = 1
#: A non-finite state.
DIVERGED = 2
#: A Farkas certificate proved ``J u = v_d`` unreachable in the box.
INFEASIBLE = 3
#: Status strings of the codes.
STATUS = {OPTIMAL: "optimal", CAPPED: "max_iter", DIVERGED: "diverged", INFEASIBLE: "infeasible"}
