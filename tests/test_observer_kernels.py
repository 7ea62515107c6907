"""The compiled estimator ticks (ftik.observer.kernels) are bitwise the numpy formulas they replace:
the paper's step against :func:`ftik.observer.paper_observer_step`, the estimators' ticks against
the numpy code they replaced (kept here as the references)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from ftik.observer import LsqConfig, LsqEstimator, PaperConfig, PaperEstimator, paper_observer_step
from ftik.observer.kernels import NEWTON_MAX_ITER, NEWTON_TOL, paper_step_kernel

Array = NDArray[np.float64]
N = 7


def same(a: Array, b: Array) -> bool:
    """Bitwise equal (NaNs included)."""
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def random_case(rng: np.random.Generator) -> tuple[Array, ...]:
    """State, measurement, command and box of one tick; some joints locked (box [0, 0]), some
    commands outside the box, a range of magnitudes."""
    scale = 10.0 ** rng.uniform(-5, 0, N)
    w = rng.standard_normal(N) * scale
    sigma = rng.uniform(-0.2, 1.2, N)
    base = rng.standard_normal(N) * scale
    y = np.where(rng.random(N) < 0.3, 0.0, base + 1e-3 * rng.standard_normal(N) * scale)
    upper = np.abs(rng.standard_normal(N)) * scale
    lower = -np.abs(rng.standard_normal(N)) * scale
    locked = rng.random(N) < 0.25
    return w, sigma, y, base, np.where(locked, 0.0, lower), np.where(locked, 0.0, upper)


@pytest.mark.parametrize(("k", "sign", "h"), [(1.0, 1.0, 10.0), (1.0, 1.0, 100.0), (0.5, 1.0, 10.0),
                                             (1.0, -1.0, 10.0)])
def test_paper_kernel_is_the_numpy_step(k: float, sign: float, h: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(2000):
        w, sigma, y, base, lower, upper = random_case(rng)
        ref = paper_observer_step(w, sigma, y, base, lower, upper, h, k, 10.0, 10.0, sigma_sign=sign)
        got = paper_step_kernel(w, sigma, y, base, lower, upper, h, k, 10.0, 10.0, sign, NEWTON_TOL,
                                NEWTON_MAX_ITER)
        assert all(same(a, b) for a, b in zip(ref, got, strict=True))


class NumpyPaper(PaperEstimator):
    """The paper estimator's tick as numpy code (the formula the kernel replaced)."""

    def update(self, command: Array, measured: Array, lower: Array, upper: Array, *,
               jacobian: Array | None = None, error: Array | None = None) -> None:
        cfg = self.config
        if cfg.bracket == "command":
            base = command
        else:
            assert jacobian is not None and error is not None
            base = -np.asarray(jacobian)[:3].T @ (np.asarray(error) / cfg.eps)
        h = self.h / cfg.substeps
        for _ in range(cfg.substeps):
            self.w, self._sigma, self.g = paper_observer_step(
                self.w, self._sigma, measured, base, lower, upper, h, cfg.k, cfg.k1, cfg.k2
            )
        self.evidence = self._forget * self.evidence + self._evidence_gain * command * command
        self._excited = self.evidence >= self._evidence_min


@pytest.mark.parametrize("config", [PaperConfig(), PaperConfig(substeps=3, k=0.7), PaperConfig(bracket="error")])
def test_paper_estimator_is_the_numpy_tick(config: PaperConfig) -> None:
    rng = np.random.default_rng(5)
    got, ref = PaperEstimator(config), NumpyPaper(config)
    for est in (got, ref):
        est.reset(N, 1e-2)
    for _ in range(1000):
        _, _, y, u, lower, upper = random_case(rng)
        jac, err = rng.standard_normal((3, N)), 1e-8 * rng.standard_normal(3)
        got.update(u, y, lower, upper, jacobian=jac, error=err)
        ref.update(u, y, lower, upper, jacobian=jac, error=err)
        for name in ("w", "_sigma", "g", "evidence", "_excited"):
            assert same(getattr(got, name), getattr(ref, name)), name


class NumpyLsq(LsqEstimator):
    """The least-squares tick as numpy code (the formula the kernel replaced; its segment sums
    now taken once per tick, the numpy code took them twice)."""

    def update(self, command: Array, measured: Array, lower: Array, upper: Array, *,
               jacobian: Array | None = None, error: Array | None = None) -> None:
        cfg = self.config
        u = self.regressor = self.model(command)
        y = np.asarray(measured, dtype=float)
        slot = self._tick % cfg.window
        self._u_buf[slot] = u
        self._y_buf[slot] = y
        self._tick += 1
        self._t = self._tick * self.dt
        suu = np.einsum("ij,ij->j", self._u_buf, self._u_buf)
        suy = np.einsum("ij,ij->j", self._u_buf, self._y_buf)
        gated = suu >= self._gate_sq
        self._sigma = np.where(gated, suy / np.where(gated, suu, 1.0), self._sigma)
        self._excited = gated
        self._suu += u * u
        self._suy += u * y
        self._syy += y * y
        self._count += 1
        seg_prev = np.isfinite(self._refined)
        if seg_prev.any():
            d = cfg.change
            r = y - np.where(seg_prev, self._refined, 0.0) * u
            inc = d * u * r / cfg.noise**2
            pen = 0.5 * (d * u / cfg.noise) ** 2
            self._g_up = np.where(seg_prev, np.maximum(0.0, self._g_up + inc - pen), 0.0)
            self._g_dn = np.where(seg_prev, np.maximum(0.0, self._g_dn - inc - pen), 0.0)
        seg = self._suu >= self._gate_sq
        self._refined = np.where(seg, self._suy / np.where(seg, self._suu, 1.0), np.nan)
        for i in np.flatnonzero(np.maximum(self._g_up, self._g_dn) > cfg.threshold):
            self.restart(int(i))


@pytest.mark.parametrize("config", [LsqConfig(), LsqConfig(window=7, delay_ticks=2, lag_s=0.03, noise=1e-2)])
def test_lsq_kernel_is_the_numpy_tick(config: LsqConfig) -> None:
    """Over 3000 ticks of commands that start, pause and change, with joints that lock or lose
    effectiveness part way and noisy measurements (so the CUSUM restarts), every state array
    and the restart times are bitwise those of the numpy tick."""
    rng = np.random.default_rng(3)
    got, ref = LsqEstimator(config), NumpyLsq(config)
    for est in (got, ref):
        est.reset(N, 1e-2)
    amp = 10.0 ** rng.uniform(-4, -1, N)
    eff = np.ones(N)
    box = np.ones(N)
    for tick in range(3000):
        if tick in (500, 1700):
            eff = np.where(rng.random(N) < 0.4, rng.choice([0.0, 0.5], N), eff)
        u = amp * np.sin(0.01 * tick * (1.0 + np.arange(N))) * (tick % 900 > 100)
        y = eff * u + 1e-3 * rng.standard_normal(N)
        got.update(u, y, -box, box)
        ref.update(u.copy(), y, -box, box)
        for name in ("_sigma", "_excited", "_refined", "_suu", "_suy", "_syy", "_count", "_g_up", "_g_dn",
                     "segment_start", "regressor"):
            assert same(getattr(got, name), getattr(ref, name)), (tick, name)
        for z, thr in ((6.0, 0.7), (3.0, 0.1)):
            sure = np.isfinite(ref.refined) & (ref.refined + z * ref.refined_std < thr)
            assert same(got.confidently_below(thr, z), sure)
    assert got.restarts == ref.restarts
    assert any(got.restarts)
