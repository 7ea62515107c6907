"""One compiled tick for every controller configuration: declared arrays
(:mod:`~ftik.solvers.tick.layouts`), the stages before and after the solve
(:mod:`~ftik.solvers.tick.stages`), the settle policy (:mod:`~ftik.solvers.tick.settle`), the
smooth degraded mode (:mod:`~ftik.solvers.tick.degraded`) and the compiled entries every
backend with a compiled solve runs (:mod:`~ftik.solvers.tick.template`).

A backend with a compiled solve provides its step (e.g.
:func:`ftik.solvers.exact_backend.exact_step`), which the entries call on its states' backend
code; a backend without one gets the QP
built by the same stages (:mod:`~ftik.solvers.tick.built`) and its answer settled by the same
policy. Every stage and backend takes the problem as a record (:mod:`ftik.problem`).
"""
