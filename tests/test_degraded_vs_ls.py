"""The smooth degraded mode is never worse than the least-squares fallback (issue 29): on random
unreachable cases (benchmarks/degraded_vs_ls.py's generator, a fixed seed) and on the issue's
vertical circle, with default options otherwise, its max error is within 5 mm of least
squares' and wherever least squares is back on the path the smooth mode is too within 1 s."""

from __future__ import annotations

from types import ModuleType

import numpy as np
import pytest

import ftik
from tests.conftest import benchmark_module

DT = 1e-2  # 100 Hz keeps the runs short; the benchmark's default too
SEED, COUNT = 0, 4


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    return benchmark_module("degraded_vs_ls")


def test_return_lag_measures_the_wait_after_least_squares_is_back(bench: ModuleType) -> None:
    t = np.arange(40) * 0.1
    ls = np.ones(40)
    ls[10:] = 0.0  # least squares back on the path (error < 1 mm) at t = 1.0 s
    ls[30] = 1.0  # ... briefly off at 3.0 s and back at 3.1 s
    smooth = np.ones(40)
    smooth[25:] = 0.0  # the smooth mode back at 2.5 s
    assert bench.return_lag(t, ls, smooth) == pytest.approx(1.5)
    smooth[:] = 0.0
    smooth[29:32] = 1.0  # off at 2.9 s, a tick before least squares: not a late return
    assert bench.return_lag(t, ls, smooth) == pytest.approx(0.1)
    crossing = np.ones(40)
    crossing[20] = 0.0  # least squares only crosses the path: no return
    assert bench.return_lag(t, crossing, np.ones(40)) == 0.0
    assert bench.return_lag(t, ls, np.ones(40)) == np.inf


@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="issue 29 item 2 is open: on the vertical circle the smooth mode returns to the path 3.3 s after "
    "least squares (the correction damped twice at the singular pose the stretch leaves the arm in), and on "
    "the random cases it is up to 46 mm worse (docs/design.md, the smooth degraded mode)",
)
@pytest.mark.parametrize("backend", ["exact", "pdnn"])
def test_smooth_degraded_mode_never_worse_than_least_squares(
    iiwa: ftik.Robot, bench: ModuleType, backend: str
) -> None:
    cases = [bench.vertical_circle_case(iiwa), *bench.draw_cases(iiwa, COUNT, SEED)]
    rows = [bench.compare(iiwa, case, backend, DT) for case in cases]
    assert sum(r["ls_degraded"] > 50 for r in rows) >= 3  # the cases leave the arm's reach for a while
    for r in rows:
        assert r["smooth_max_m"] <= r["ls_max_m"] + bench.ERROR_MARGIN, r
        assert r["lag_s"] <= bench.LAG_MARGIN, r
