"""The smooth degraded mode is never worse than the least-squares fallback (issue 29): on random
unreachable cases (benchmarks/degraded_vs_ls.py's generator, a fixed seed) and on the issue's
vertical circle, with default options otherwise, its max error is within 5 mm of least
squares' and wherever least squares is back on the path the smooth mode is too within 1 s.
The cases where it still loses are marked, each with its reason (strict: one that starts to
pass fails the suite until its mark goes)."""

from __future__ import annotations

from types import ModuleType

import numpy as np
import pytest

import ftik
from tests.conftest import benchmark_module

DT = 1e-2  # 100 Hz keeps the runs short; the benchmark's default too
SEED, COUNT = 0, 10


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


#: Of the first :data:`COUNT` random cases, those where the smooth mode still loses (issue 29
#: item 2, open; docs/design.md): 6 leaves the path for good on a line out and back (its elbow
#: bent the other way out of the stretch, then joint 2 runs into its limit); 8 jams joints 2, 4
#: and 6 at their limits while least squares, demanding the whole error, swings free.
KNOWN_WORSE = {6: "after the stretch the elbow bends the other way and joint 2 reaches its limit",
               8: "joints 2, 4, 6 jam at their position limits; least squares swings free"}  # fmt: skip


def _marked(index: int) -> object:
    if index in KNOWN_WORSE:
        return pytest.param(index, marks=pytest.mark.xfail(strict=True, raises=AssertionError,
                                                           reason=KNOWN_WORSE[index]))  # fmt: skip
    return index


@pytest.mark.parametrize("index", [_marked(i) for i in range(COUNT + 1)])
@pytest.mark.parametrize("backend", ["exact", "pdnn"])
def test_smooth_degraded_mode_never_worse_than_least_squares(
    iiwa: ftik.Robot, bench: ModuleType, backend: str, index: int
) -> None:
    """Case 0 is the issue's vertical circle (the arm stretched by the stretch must bend to come
    back: 3.3 s late before the mode learnt to leave a singular pose undamped), 1.. the random
    ones (benchmarks/degraded_vs_ls.py's numbering)."""
    case = bench.vertical_circle_case(iiwa) if index == 0 else bench.draw_cases(iiwa, index, SEED)[-1]
    r = bench.compare(iiwa, case, backend, DT)
    assert r["smooth_max_m"] <= r["ls_max_m"] + bench.ERROR_MARGIN, r
    assert r["lag_s"] <= bench.LAG_MARGIN, r


def test_the_cases_leave_reach(iiwa: ftik.Robot, bench: ModuleType) -> None:
    """Most of the cases above are unreachable for a while (least squares degraded > 50 ticks)."""
    cases = [bench.vertical_circle_case(iiwa), *bench.draw_cases(iiwa, COUNT, SEED)]
    degraded = [int(bench.run(iiwa, case, "exact", DT, "least-squares").fallback.sum()) for case in cases]
    assert sum(d > 50 for d in degraded) >= COUNT // 2, degraded
