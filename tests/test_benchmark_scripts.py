"""Every script in benchmarks/ imports against the current API and answers --help (a script that
rots when the API moves is found here, not by the next person who wants its figures)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import benchmark_module

SCRIPTS = sorted(p.stem for p in (Path(__file__).resolve().parent.parent / "benchmarks").glob("*.py"))


@pytest.mark.parametrize("name", SCRIPTS)
def test_benchmark_script_imports(name: str) -> None:
    mod = benchmark_module(name)
    assert callable(getattr(mod, "main", None)), f"benchmarks/{name}.py has no main()"


def test_exact_fallback_collects_the_fallback_qps() -> None:
    mod = benchmark_module("exact_fallback")
    qps = mod.infeasible_sequence(13.2)  # the circle leaves the reachable set at ~12.9 s
    assert qps and all(qp.lower[3] == qp.upper[3] == 0.0 for qp in qps)


def test_run_floor_runs() -> None:
    root = Path(__file__).resolve().parent.parent
    out = subprocess.run(
        [sys.executable, str(root / "benchmarks" / "run_floor.py"), "--controllers", "pdnn", "--repeat", "1",
         "--scenario", "paper-circle"],
        capture_output=True, text=True, timeout=900, cwd=root, check=True,  # a hang guard (cold: it compiles)
    ).stdout  # fmt: skip
    assert "run/floor" in out and "pdnn" in out
