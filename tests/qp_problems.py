"""Seeded generators of fault-set QPs a controller meets, and the answer check of docs/design.md, metrics.

``random_iiwa_qps``: real iiwa position Jacobians at random poses, 0–3 random locked joints,
tight velocity boxes; feasible by construction (``v = J u0``, ``u0`` in the box).

``hard_iiwa_qps``: the elbow (joint 4) or the wrist (joint 6) nearly straight, so that the free
Jacobian is close to rank 2; boxes from 1e-3 of full speed to full speed; 0–3 locks; targets
near the edge of the box (a third of ``u0``'s components on a bound). Feasible by construction.
With ``frame_jacobian=True`` the same draws with the Jacobian of ``computeFrameJacobian``
(:meth:`ftik.Robot.frame_jacobian`), which differs from ``computeJointJacobians`` +
``getFrameJacobian`` by rounding (2e-16); problem 267 of that set used to stall ``exact``.

``reference_optimum`` gives the best answer several independent solvers agree on (the smallest
``|u|^2`` among the candidates that meet ``J u = v`` to 1e-13 and the box), and ``check_answer`` applies
The check: ``|J x - v| <= 1e-9 (1 + |v|)``, ``x`` in the box, ``|x|^2 <= |u*|^2 + 1e-9``, and
``|x - u*| <= 1e-6`` where ``sigma_min`` of the free Jacobian at ``u*`` is at least 1e-3.
"""

from __future__ import annotations

import numpy as np

import ftik

#: iiwa joint velocity limits [rad/s] (KUKA data sheet; docs/design.md, robot).
QD_MAX = np.deg2rad([98.0, 98.0, 100.0, 130.0, 140.0, 180.0, 180.0])
#: iiwa joint position limits [rad].
Q_MAX = np.deg2rad([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0])

_ROBOT: ftik.Robot | None = None
#: The feasible point each generated problem was built from, by ``id(qp)`` (a candidate of
#: :func:`reference_optimum`: it meets ``J u = v`` and the box by construction).
_WITNESS: dict[int, np.ndarray] = {}


def _robot() -> ftik.Robot:
    global _ROBOT
    if _ROBOT is None:
        _ROBOT = ftik.load_robot("iiwa7")
    return _ROBOT


def _problem(rng: np.random.Generator, jac: np.ndarray, lo: np.ndarray, hi: np.ndarray, push: float) -> ftik.FaultSetQP:
    """``v = J u0`` with ``u0`` uniform in the box and a fraction ``push`` of it on a bound."""
    u0 = rng.uniform(lo, hi)
    at = np.asarray(rng.uniform(size=lo.shape[0]) < push)
    u0[at] = np.where(rng.uniform(size=int(at.sum())) < 0.5, lo[at], hi[at])
    qp = ftik.FaultSetQP(jac, jac @ u0, lo, hi)
    _WITNESS[id(qp)] = u0
    return qp


def random_iiwa_qps(count: int = 150, seed: int = 1) -> list[ftik.FaultSetQP]:
    """Feasible QPs from iiwa Jacobians at random poses, random locks, tight boxes."""
    robot = _robot()
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        q = rng.uniform(-0.9 * Q_MAX, 0.9 * Q_MAX)
        jac = robot.jacobian(q)
        scale = rng.uniform(0.02, 0.3, 7)
        lo, hi = -QD_MAX * scale * rng.uniform(0.2, 1.0, 7), QD_MAX * scale * rng.uniform(0.2, 1.0, 7)
        locked = rng.choice(7, size=int(rng.integers(0, 4)), replace=False)
        lo[locked] = hi[locked] = 0.0
        out.append(_problem(rng, jac, lo, hi, 0.0))
    return out


def hard_iiwa_qps(count: int = 300, seed: int = 2, frame_jacobian: bool = False) -> list[ftik.FaultSetQP]:
    """Feasible QPs near singularities with boxes from 1e-3 to 1 of full speed (see module doc;
    ``frame_jacobian``: the position rows of :meth:`ftik.Robot.frame_jacobian` instead of
    :meth:`ftik.Robot.jacobian`)."""
    robot = _robot()
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        q = rng.uniform(-0.9 * Q_MAX, 0.9 * Q_MAX)
        straight = 3 if i % 2 == 0 else 5  # elbow or wrist
        q[straight] = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-6, -2)
        jac = robot.frame_jacobian(q)[:3] if frame_jacobian else robot.jacobian(q)
        scale = 10.0 ** rng.uniform(-3, 0, 7)
        lo, hi = -QD_MAX * scale, QD_MAX * scale
        locked = rng.choice(7, size=int(rng.integers(0, 4)), replace=False)
        lo[locked] = hi[locked] = 0.0
        out.append(_problem(rng, jac, lo, hi, 1.0 / 3.0))
    return out


#: A reference candidate must meet ``J u = v`` to this (relative to ``1 + |v|``): near-singular
#: problems have multipliers up to ~1e12, so a candidate with a 1e-10 residual can buy a norm
#: below the true optimum's, and would make a correct answer look too long.
REFERENCE_RESIDUAL = 1e-13


def meets_constraints(qp: ftik.FaultSetQP, x: np.ndarray, tol: float = 1e-9) -> bool:
    """``|J x - v| <= tol (1 + |v|)`` and ``x`` inside the box (to 1e-12)."""
    v = qp.target_velocity
    eq = float(np.max(np.abs(qp.jacobian @ x - v)))
    return bool(
        np.all(np.isfinite(x)) and eq <= tol * (1.0 + float(np.max(np.abs(v)))) and qp.bound_violation(x) <= 1e-12
    )


def _polish(qp: ftik.FaultSetQP, x: np.ndarray) -> np.ndarray:
    """Re-solve on ``x``'s active set: joints at a bound stay there, the rest take the
    minimum-norm solution of ``J_F u_F = v - J_A x_A`` (exact for the right active set)."""
    fixed = (x <= qp.lower) | (x >= qp.upper)
    y = np.clip(x, qp.lower, qp.upper)
    if (~fixed).any():
        rhs = qp.target_velocity - qp.jacobian[:, fixed] @ y[fixed]
        y[~fixed] = np.linalg.lstsq(qp.jacobian[:, ~fixed], rhs, rcond=1e-14)[0]
    return y


def reference_optimum(qp: ftik.FaultSetQP) -> np.ndarray:
    """Smallest-norm answer meeting the constraints among several independent candidates:
    exact, daqp-native, quadprog and clarabel (each clipped into the box, and each re-solved on
    its active set) and the generator's own feasible point. No single solver under test
    defines the truth, and a feasible answer always exists."""
    cands = [_WITNESS[id(qp)]] if id(qp) in _WITNESS else []
    for name in ("exact", "daqp-native", "quadprog", "clarabel"):
        try:
            x = np.clip(ftik.solve(qp, name).x, qp.lower, qp.upper)
        except ftik.FtikError:
            continue
        cands += [x, _polish(qp, x)]
    ok = [x for x in cands if meets_constraints(qp, x, REFERENCE_RESIDUAL)]
    assert ok, "no candidate met the constraints on a feasible problem"
    return min(ok, key=lambda x: float(x @ x))


def free_sigma_min(qp: ftik.FaultSetQP, u: np.ndarray, margin: float = 1e-12) -> float:
    """Smallest singular value of the Jacobian of the joints strictly inside their box at ``u``
    (0 when fewer free joints than task rows)."""
    free = (u > qp.lower + margin) & (u < qp.upper - margin)
    if free.sum() < qp.m:
        return 0.0
    return float(np.linalg.svd(qp.jacobian[:, free], compute_uv=False)[-1])


def check_answer(qp: ftik.FaultSetQP, x: np.ndarray, u_star: np.ndarray) -> str | None:
    """``None`` when ``x`` is a correct answer by that check, else what is wrong."""
    v = qp.target_velocity
    eq = float(np.max(np.abs(qp.jacobian @ x - v)))
    if not np.all(np.isfinite(x)):
        return "non-finite x"
    if eq > 1e-9 * (1.0 + float(np.max(np.abs(v)))):
        return f"|J x - v| = {eq:.3g}"
    if qp.bound_violation(x) > 1e-12:
        return f"outside the box by {qp.bound_violation(x):.3g}"
    if x @ x > u_star @ u_star + 1e-9:
        return f"|x|^2 = {x @ x:.12g} > |u*|^2 + 1e-9 = {u_star @ u_star + 1e-9:.12g}"
    dev = float(np.max(np.abs(x - u_star)))
    if free_sigma_min(qp, u_star) >= 1e-3 and dev > 1e-6:
        return f"|x - u*| = {dev:.3g} on a well-conditioned optimum"
    return None
