"""The plant model: ideal by default (bit for bit the paper's), and each realistic option does what
its docstring says."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ftik
from ftik.faults import FaultSchedule
from tests.conftest import THETA0


def run(plant: ftik.Plant, commands: np.ndarray, faults: list | None = None, dt: float = 1e-3) -> tuple:
    sched = FaultSchedule(faults or [])
    n = commands.shape[1]
    plant.reset(sched, dt, n)
    q = np.zeros(n)
    qs, acts, meas = [q], [], []
    for k, c in enumerate(commands):
        q, a, m = plant.advance(q, sched.state(k * dt, n), c)
        qs.append(q)
        acts.append(a)
        meas.append(m)
    return np.array(qs), np.array(acts), np.array(meas)


def test_ideal_plant_is_the_zero_order_hold() -> None:
    cmd = np.random.default_rng(0).normal(size=(50, 3))
    qs, act, meas = run(ftik.Plant(), cmd, [ftik.JointLock(1, 0.02)])
    np.testing.assert_array_equal(act[:20], cmd[:20])
    assert np.all(act[20:, 1] == 0.0) and np.all(qs[21:, 1] == qs[20, 1])
    np.testing.assert_array_equal(meas, act)
    ref = np.zeros(3)
    for k, a in enumerate(act):  # q(t + dt) = q(t) + dt * qd, the same rounding
        ref = ref + 1e-3 * a
        np.testing.assert_array_equal(qs[k + 1], ref)


def test_delay_shifts_the_command_by_whole_ticks() -> None:
    cmd = np.random.default_rng(1).normal(size=(30, 2))
    _, act, _ = run(ftik.Plant(delay_ticks=3), cmd)
    np.testing.assert_array_equal(act[:3], 0.0)
    np.testing.assert_array_equal(act[3:], cmd[:-3])


def test_lag_is_the_exact_first_order_response() -> None:
    tau, dt = 5e-3, 1e-3
    cmd = np.ones((40, 1))
    qs, act, _ = run(ftik.Plant(lag_s=tau), cmd, dt=dt)
    t = np.arange(41) * dt
    exact = t - tau * (1.0 - np.exp(-t / tau))  # position of a first-order step response
    np.testing.assert_allclose(qs[:, 0], exact, atol=1e-15)
    assert 0.0 < act[0, 0] < act[-1, 0] < 1.0


def test_encoder_quantises_what_the_controller_and_observer_see() -> None:
    res = 1e-4
    plant = ftik.Plant(encoder_resolution=res)
    q = np.array([0.12345678, -0.5])
    np.testing.assert_allclose(plant.sensed(q), [0.1235, -0.5], atol=1e-15)
    qs, act, meas = run(plant, np.full((20, 1), 0.03))
    np.testing.assert_allclose(meas[:, 0] * 1e-3, np.diff(np.round(qs[:, 0] / res) * res), atol=1e-18)


def test_noise_is_seeded_and_scaled() -> None:
    cmd = np.zeros((2000, 7))
    _, _, a = run(ftik.Plant(measurement_noise=1e-3, seed=4), cmd)
    _, _, b = run(ftik.Plant(measurement_noise=1e-3, seed=4), cmd)
    np.testing.assert_array_equal(a, b)
    assert abs(a.std() - 1e-3) < 5e-5


@pytest.mark.parametrize("kwargs", [{"delay_ticks": -1}, {"delay_ticks": 1.5}, {"lag_s": -1.0},
                                    {"encoder_resolution": np.nan}, {"measurement_noise": -1e-3}, {"seed": "x"}])
def test_plant_input_errors(kwargs: dict) -> None:
    with pytest.raises(ftik.InvalidInput):
        ftik.Plant(**kwargs)


def test_realistic_plant_runs_the_paper_circle_with_a_lock(iiwa: ftik.Robot) -> None:
    """With delay, lag, quantisation and noise, kp feedback keeps the circle to ~2e-4 m and the
    locked joint exactly still; the trajectory records the true angles."""
    path = ftik.Circle(iiwa.position(THETA0), 0.2, 30.0)
    plant = ftik.Plant.realistic()
    assert not plant.ideal and math.isclose(plant.encoder_resolution, 2 * math.pi / 2**20 / 100)
    traj = ftik.simulate(iiwa, path, [ftik.JointLock(2, 1.0)], ftik.QPController(iiwa, "pdnn", kp=50.0),
                         q0=THETA0, duration=2.0, plant=plant)
    assert traj.meta["plant"]["delay_ticks"] == 1 and traj.fallback.sum() == 0
    assert traj.position_error.max() < 5e-4
    assert np.ptp(traj.q[traj.t >= 1.001, 2]) == 0.0
