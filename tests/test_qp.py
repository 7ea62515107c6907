"""The box builder and the FaultSetQP value type."""

from __future__ import annotations

import numpy as np
import pytest

import ftik
from tests.conftest import THETA0


def test_velocity_bounds_combine_locks_limits_and_position_limits(iiwa: ftik.Robot) -> None:
    q = THETA0.copy()
    q[1] = iiwa.q_max[1] - 0.01  # 10 mrad from its upper limit
    lo, hi = ftik.velocity_bounds(q, iiwa.q_min, iiwa.q_max, iiwa.qd_max, locked=[2, 6], beta=2.0)
    assert lo[2] == hi[2] == 0.0 and lo[6] == hi[6] == 0.0
    assert hi[1] == pytest.approx(2.0 * 0.01)
    assert lo[1] == -iiwa.qd_max[1]
    for j in (0, 3, 4, 5):
        expect_lo = max(-iiwa.qd_max[j], 2.0 * (iiwa.q_min[j] - q[j]))
        expect_hi = min(iiwa.qd_max[j], 2.0 * (iiwa.q_max[j] - q[j]))
        assert (lo[j], hi[j]) == pytest.approx((expect_lo, expect_hi))


def test_bounds_stay_ordered_outside_the_limits(iiwa: ftik.Robot) -> None:
    q = THETA0.copy()
    q[0] = iiwa.q_max[0] + 2.0  # far outside: the box pushes back at full speed
    lo, hi = ftik.velocity_bounds(q, iiwa.q_min, iiwa.q_max, iiwa.qd_max)
    assert lo[0] == hi[0] == -iiwa.qd_max[0]
    assert np.all(lo <= hi)


def test_build_qp_by_name_and_index(iiwa: ftik.Robot) -> None:
    a = ftik.build_qp(iiwa, THETA0, [0.01, 0, 0], locked=["joint3", 6])
    b = ftik.build_qp(iiwa, THETA0, [0.01, 0, 0], locked=[2, "joint7"])
    np.testing.assert_array_equal(a.lower, b.lower)
    assert a.locked.tolist() == [False, False, True, False, False, False, True]
    np.testing.assert_array_equal(a.jacobian, iiwa.jacobian(THETA0))
    with pytest.raises(ftik.InvalidInput, match="unknown joint 'elbow'"):
        ftik.build_qp(iiwa, THETA0, [0, 0, 0], locked=["elbow"])


def test_build_qp_fast_path_checks_what_the_slow_path_does(iiwa: ftik.Robot) -> None:
    """The float64 fast path (a (7,) q array, a cached joint mask) gives the same QP as lists and
    still names bad input: non-finite q entries, unknown or out-of-range joints, a bool index."""
    ref = ftik.build_qp(iiwa, THETA0.tolist(), [0.01, 0, 0], locked=("joint3",))
    for _ in range(2):  # the second call reads the cached mask
        qp = ftik.build_qp(iiwa, THETA0, np.array([0.01, 0.0, 0.0]), locked="joint3")
        np.testing.assert_array_equal(qp.lower, ref.lower)
        np.testing.assert_array_equal(qp.upper, ref.upper)
        np.testing.assert_array_equal(qp.jacobian, ref.jacobian)
        assert qp.locked.tolist() == ref.locked.tolist() == [False, False, True, False, False, False, False]
    bad = THETA0.copy()
    bad[4] = np.nan
    with pytest.raises(ftik.InvalidInput, match=r"q has non-finite entries .* indices \[4\]"):
        ftik.build_qp(iiwa, bad, [0, 0, 0])
    with pytest.raises(ftik.InvalidInput, match="out of range"):
        ftik.build_qp(iiwa, THETA0, [0, 0, 0], locked=(7,))
    with pytest.raises(ftik.InvalidInput, match="a joint is a name or a 0-based index"):
        ftik.build_qp(iiwa, THETA0, [0, 0, 0], locked=(True,))
    with pytest.raises(ftik.InvalidInput, match="joint names or 0-based indices"):
        ftik.build_qp(iiwa, THETA0, [0, 0, 0], locked=3)  # type: ignore[arg-type]
    with pytest.raises(ftik.InvalidInput, match="target_velocity"):
        ftik.build_qp(iiwa, THETA0, [0, [1, 2], 0])
    assert ftik.build_qp(iiwa, THETA0, [0, 0, 0], locked=[1]).locked[1]  # not the (True,) mask


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.ones((3, 7)), np.zeros(2), -np.ones(7), np.ones(7)), r"target_velocity must have shape \(3,\)"),
        ((np.ones((3, 7)), np.zeros(3), -np.ones(6), np.ones(7)), r"lower must have shape \(7,\)"),
        ((np.ones(7), np.zeros(3), -np.ones(7), np.ones(7)), "jacobian must have shape"),
        ((np.ones((3, 7)), [np.nan, 0, 0], -np.ones(7), np.ones(7)), "non-finite"),
        ((np.full((3, 7), np.inf), np.zeros(3), -np.ones(7), np.ones(7)), "non-finite"),
        ((np.ones((3, 7)), np.zeros(3), np.ones(7), -np.ones(7)), "lower > upper at joint indices"),
        ((np.ones((3, 7)), np.zeros(3), -np.ones(7), np.r_[np.ones(6), np.inf]), "non-finite"),
    ],
)
def test_faultsetqp_rejects_bad_input(args: tuple, match: str) -> None:
    with pytest.raises(ftik.InvalidInput, match=match):
        ftik.FaultSetQP(*args)


def test_faultsetqp_is_read_only_and_leaves_the_callers_arrays_alone() -> None:
    lower = -np.ones(2)
    qp = ftik.FaultSetQP(np.ones((3, 2)), np.zeros(3), lower, np.ones(2))
    with pytest.raises(ValueError):
        qp.lower[0] = 5.0
    lower[0] = -2.0  # the caller's array stays writable and is not shared
    assert qp.lower[0] == -1.0


def test_velocity_bounds_bad_input(iiwa: ftik.Robot) -> None:
    with pytest.raises(ftik.InvalidInput, match="beta"):
        ftik.velocity_bounds(THETA0, iiwa.q_min, iiwa.q_max, iiwa.qd_max, beta=0.0)
    with pytest.raises(ftik.InvalidInput, match="out of range"):
        ftik.velocity_bounds(THETA0, iiwa.q_min, iiwa.q_max, iiwa.qd_max, locked=[9])
    with pytest.raises(ftik.InvalidInput, match="q_min > q_max"):
        ftik.velocity_bounds(THETA0, iiwa.q_max, iiwa.q_min, iiwa.qd_max)
    with pytest.raises(ftik.InvalidInput, match="non-finite"):
        ftik.velocity_bounds(np.full(7, np.nan), iiwa.q_min, iiwa.q_max, iiwa.qd_max)
