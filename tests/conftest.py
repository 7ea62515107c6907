"""Shared fixtures: the iiwa model and random fault-set QPs with active bounds and locks."""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import ftik
from ftik.solvers.registry import _REGISTRY

THETA0 = 1.5 * np.array([np.pi / 8, np.pi / 6, 0.0, -np.pi / 3, 0.0, -np.pi / 8, np.pi / 6])


def pytest_sessionstart(session: pytest.Session) -> None:
    """On the second of the suite's workers (``-n 2``), one checked pdnn solve before any test.

    On an empty kernel cache every worker's first tests need the controller tick, whose entry
    compiles the stages before the solve (Pinocchio's arrays, box, rows) first and the backends'
    solves after; with numba's compile lock (:mod:`ftik._numba_cache`) a second worker that needs
    the same entry would wait for all of it. A solve's entry compiles the backends' solves first:
    started here, it compiles them while the first worker compiles the stages, and each loads
    what the other saved. On a filled cache this loads a few kernels (well under a second)."""
    if os.environ.get("PYTEST_XDIST_WORKER") != "gw1":
        return
    robot = ftik.load_robot("iiwa7")
    ftik.solve(ftik.build_qp(robot, THETA0, target_velocity=[0.0, 0.04, 0.0], locked=["joint3"]), "pdnn")


@pytest.fixture(autouse=True)
def _registry_unchanged() -> Iterator[None]:
    """Each test leaves the backend registry as it found it: a test or a docs page that registers
    a backend (``ftik.solvers.register``) would otherwise add it to every later test of that
    worker (``ftik.available_solvers()``, the backends a figure's short run iterates over)."""
    before = dict(_REGISTRY)
    yield
    _REGISTRY.clear()
    _REGISTRY.update(before)


@pytest.fixture(scope="session")
def iiwa() -> ftik.Robot:
    return ftik.load_robot("iiwa7")


def random_feasible_qps(count: int, seed: int = 0, n: int = 7) -> list[ftik.FaultSetQP]:
    """Random feasible problems: random J (3, n), 0–3 locked joints, tight boxes so that bounds are
    often active, v = J u0 for some u0 inside the box (feasible by construction)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        jac = rng.normal(size=(3, n)) * rng.uniform(0.1, 1.0)
        lo = -rng.uniform(0.02, 1.0, n)
        hi = rng.uniform(0.02, 1.0, n)
        locked = rng.choice(n, size=rng.integers(0, 4), replace=False)
        lo[locked] = hi[locked] = 0.0
        u0 = lo + (hi - lo) * rng.uniform(0.0, 1.0, n)
        out.append(ftik.FaultSetQP(jac, jac @ u0, lo, hi))
    return out


def benchmark_module(name: str) -> ModuleType:
    """Import ``benchmarks/<name>.py`` (not a package) so a test can run its functions."""
    path = Path(__file__).resolve().parent.parent / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"ftik_bench_{name}", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod
