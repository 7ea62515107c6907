"""The tools built on the ftik library: the ``ftik`` command line (:mod:`ftik.tools.cli`), the
benchmark (:mod:`ftik.tools.bench`), the lock-scenario campaign (:mod:`ftik.tools.campaign`), the
replay viewer (:mod:`ftik.tools.viewer`) and the figures (:mod:`ftik.tools.plots`).

The library itself (robot, paths, faults, QP, solvers, controllers, simulation, observer) never
imports from here.
"""
