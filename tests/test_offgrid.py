"""A tick at a clock's time off the grid t = k dt: the path's target from its compiled row
(ftik.paths.path_kernel), equal to the Python path's, and the controller's tick on it."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import ftik
from ftik.faults import known_faults
from ftik.paths import CallablePath, Circle, Polyline, path_kernel, sample_positions, sample_velocities, square

THETA0 = np.array([0.0, 0.6, 0.0, -1.3, 0.0, 1.2, 0.0])


def _random_paths(rng: np.random.Generator) -> list[Circle | Polyline]:
    paths: list[Circle | Polyline] = []
    for plane in ("xy", "yz", "zx"):
        for ccw in (True, False):
            start = rng.uniform(-1.0, 1.0, 3)
            paths.append(Circle(start, radius=rng.uniform(0.01, 0.5), duration=rng.uniform(0.5, 40.0), plane=plane,
                                ccw=ccw, turns=int(rng.integers(1, 4))))  # fmt: skip
    for k in (2, 3, 7):
        paths.append(Polyline(rng.uniform(-1.0, 1.0, (k, 3)), rng.uniform(0.5, 40.0)))
    paths.append(square(rng.uniform(-1.0, 1.0, 3), side=0.2, duration=30.0))
    return paths


def _times(rng: np.random.Generator, path: Circle | Polyline) -> np.ndarray:
    """Random times over and beyond the path, its ends, and (a polyline) its corners."""
    ts = [rng.uniform(-0.5, path.duration + 0.5, 300), [0.0, path.duration, -1e-300, np.nextafter(path.duration, 0)]]
    if isinstance(path, Polyline):
        ts.append(path._cum / path.speed)  # the vertices' times
    return np.concatenate(ts)


def test_compiled_rows_equal_the_python_path() -> None:
    """The compiled target row of every built-in path type equals the path's own methods (the
    scalar ``position``/``velocity``, and the vectorised sampling the tick grid uses) at random
    times, in both of the controller's row kinds."""
    rng = np.random.default_rng(28)
    row = np.empty(6)
    for path in _random_paths(rng):
        kernel = path_kernel(path)
        assert kernel is not None
        for ahead, velocity in ((1e-3, False), (0.004, True), (0.0, True)):
            params = kernel.row_params(ahead, velocity)
            for t in _times(rng, path):
                kernel.row(params, float(t), row)
                first = path.velocity(t + ahead) if velocity else path.position(t + ahead)
                np.testing.assert_allclose(row, np.r_[first, path.position(t)], rtol=0, atol=1e-15)
                sample = sample_velocities if velocity else sample_positions
                vectorised = np.r_[sample(path, np.array([t + ahead]))[0], sample_positions(path, np.array([t]))[0]]
                np.testing.assert_allclose(row, vectorised, rtol=0, atol=1e-15)


def test_user_paths_and_subclasses_have_no_compiled_row() -> None:
    """A user's path (or a subclass, which may override ``position``) is evaluated in Python."""

    class Shifted(Circle):
        def position(self, t: float) -> np.ndarray:
            return super().position(t) + 1.0

    start = np.zeros(3)
    assert path_kernel(CallablePath(lambda t: start, 1.0)) is None
    assert path_kernel(Shifted(start)) is None


@pytest.mark.parametrize("opts", [{}, {"kp": 50.0, "lead_s": 2e-3}], ids=["secant", "kp-lead"])
def test_off_grid_ticks_use_the_compiled_row_and_match_the_python_path(
    iiwa: ftik.Robot, opts: dict[str, float]
) -> None:
    """Ticks at jittered clock times: the circle's tick never evaluates the path in Python, and
    commands the same as a controller on the same path given as a user path (Python per tick);
    a pickled copy ticks as the original."""
    dt = 1e-3
    circle = Circle(iiwa.position(THETA0), radius=0.2, duration=30.0)
    user = CallablePath(circle.position, circle.duration, circle.velocity)
    none = known_faults(None, 7, ())
    fast, slow = ftik.QPController(iiwa, "pdnn", **opts), ftik.QPController(iiwa, "pdnn", **opts)
    fast.reset(circle, dt, THETA0)
    slow.reset(user, dt, THETA0)

    def python_path(times: np.ndarray) -> np.ndarray:
        raise AssertionError("the circle's off-grid target was evaluated in Python")

    fast._targets = python_path  # type: ignore[method-assign]
    rng = np.random.default_rng(3)
    q = THETA0.copy()
    for k in range(1, 200):
        t = k * dt + rng.uniform(-0.3, 0.3) * dt
        a, b = fast.step(q, t, none), slow.step(q, t, none)
        np.testing.assert_allclose(fast._spare, slow._spare, rtol=0, atol=1e-15)
        np.testing.assert_allclose(a.command, b.command, rtol=0, atol=1e-9)
        q = q + dt * a.command
    del fast._targets
    clone = pickle.loads(pickle.dumps(fast))
    t = 0.2003
    np.testing.assert_array_equal(clone.step(q, t, none).command, fast.step(q, t, none).command)


@pytest.mark.parametrize("t", [float("nan"), float("inf"), -float("inf"), np.float64("nan"), "0.1", None])
def test_a_time_that_is_not_a_finite_number_is_refused(iiwa: ftik.Robot, t: object) -> None:
    ctrl = ftik.QPController(iiwa, "pdnn")
    ctrl.reset(Circle(iiwa.position(THETA0)), 1e-3, THETA0)
    with pytest.raises(ftik.InvalidInput, match="finite time" if isinstance(t, float) else "a number"):
        ctrl.step(THETA0, t, known_faults(None, 7, ()))  # type: ignore[arg-type]


def test_numpy_and_integer_times_tick_as_floats(iiwa: ftik.Robot) -> None:
    """A clock read as a numpy scalar, or an integer time, gives the float time's command."""
    none = known_faults(None, 7, ())
    path = Circle(iiwa.position(THETA0))
    commands = []
    for times in ([0, 0.0015, 0.002], [np.int64(0), np.float64(0.0015), np.float32(0.002)]):
        ctrl = ftik.QPController(iiwa, "pdnn")
        ctrl.reset(path, 1e-3, THETA0)
        commands.append([ctrl.step(THETA0, t, none).command.copy() for t in times])  # type: ignore[arg-type]
    np.testing.assert_array_equal(commands[0][:2], commands[1][:2])
