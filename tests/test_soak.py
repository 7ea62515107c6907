"""Soak (issue 7), short form of ``benchmarks/soak.py``: 10 minutes of simulated time at 10 ms
(60 000 ticks, 20 turns of the paper circle) with a random fault schedule stay finite, inside the
joint limits, with no growth of the tracking error, and leak no memory run over run."""

from __future__ import annotations

import numpy as np
import pytest

import ftik
from tests.conftest import benchmark_module

soak = benchmark_module("soak")


def test_repeated_circle_is_the_paper_circle_turn_after_turn(iiwa: ftik.Robot) -> None:
    start = iiwa.position(ftik.scenarios.THETA0)
    rep = soak.repeated_circle(start, 90.0)
    one = ftik.Circle(start, 0.2, 30.0)
    for t in (0.0, 7.3, 29.9):
        for k in range(3):
            np.testing.assert_allclose(rep.position(t + 30.0 * k), one.position(t), atol=1e-12)
            np.testing.assert_allclose(rep.velocity(t + 30.0 * k), one.velocity(t), atol=1e-12)


def test_random_schedule_is_seeded_and_inside_the_run() -> None:
    a, b = soak.random_schedule(3, 600.0), soak.random_schedule(3, 600.0)
    assert a == b and a != soak.random_schedule(4, 600.0)
    assert all(0.0 <= f.time_s <= 600.0 for f in a)
    assert [f.kind for f in a] == ["lock", "lock", "loss_of_effectiveness"]


@pytest.mark.parametrize("seed", [0, 1])
def test_ten_minute_soak_bounded_error_no_memory_growth(iiwa: ftik.Robot, seed: int) -> None:
    res = soak.soak(minutes=10.0, dt=1e-2, seed=seed, robot=iiwa)
    assert res["ticks"] == 60_001 and res["finite"] and res["failed_ticks"] == 0
    assert res["min_joint_limit_margin_rad"] >= 0.0
    mx = np.array([m["max_error_m"] for m in res["per_minute"]])
    assert mx.size == 10
    if res["fallback_ticks"] == 0:  # the faults left the circle reachable: error stays at the dt level
        assert mx.max() < 1e-4
    # no growth: the last minutes are no worse than the first ones after the start-up minute
    assert mx[5:].max() <= 2.0 * mx[1:5].max() + 1e-9, mx
    # the trajectory is freed when dropped (large arrays go back to the OS)
    assert res["rss_after_mb"] - res["rss_before_mb"] < 0.5 * res["trajectory_mb"] + 10.0, res
    leak = soak.leak_check(runs=3, seconds=20.0, dt=1e-2, seed=seed, robot=iiwa)
    assert abs(leak["heap_growth_mb"]) < 0.25, leak
