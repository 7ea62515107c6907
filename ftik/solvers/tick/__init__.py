"""One compiled tick for every controller configuration: declared arrays
(:mod:`~ftik.solvers.tick.layouts`), the stages before and after the solve
(:mod:`~ftik.solvers.tick.stages`) and the one settle policy (:mod:`~ftik.solvers.tick.settle`).

A backend with a compiled solve composes them into its own tick (e.g.
:func:`ftik.solvers.exact_backend.exact_tick`, a few lines); a backend without one gets the QP
built by the same stages (:mod:`~ftik.solvers.tick.built`) and its answer settled by the same
policy.
"""
