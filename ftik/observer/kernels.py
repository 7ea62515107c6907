"""Compiled per-tick steps of the two estimators (:mod:`ftik.observer.estimators`).

At n = 7 joints numpy spends its time in per-call overhead (one observer tick was ~60 small-array
calls), so the estimators' tick runs here as numba loops over the joints. Each kernel performs the
same floating-point operations in the same order as the numpy formula it replaces (no fastmath,
so no reassociation or fused multiply-add): results are bitwise those of the numpy code, which
tests/test_observer_kernels.py checks against the reference :func:`ftik.observer.paper_observer_step`
and the numpy least-squares tick. The one sum, ``sum_i u_i^2`` over the window, is accumulated
in window-row order as ``np.einsum("ij,ij->j")`` does for n >= 2 joints (for a single joint
numpy unrolls that sum, so n = 1 may differ at rounding level).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

NEWTON_TOL = 1e-14
"""Newton stopping tolerance of the paper's step (on the update of ``w`` relative to ``1 + |w|``
and of ``sigma``)."""
NEWTON_MAX_ITER = 50
"""Newton iteration cap of the paper's step."""


@nb.njit(cache=True, nogil=True)
def _clip(x: float, lo: float, hi: float) -> float:  # pragma: no cover - compiled
    """``np.minimum(np.maximum(x, lo), hi)`` for one element (NaN propagates as in numpy)."""
    m = x if (x >= lo or x != x) else lo
    return m if (m <= hi or m != m) else hi


@nb.njit(cache=True, nogil=True)
def paper_step_kernel(
    w: Array,
    sigma: Array,
    measured: Array,
    base: Array,
    lower: Array,
    upper: Array,
    h: float,
    k: float,
    k1: float,
    k2: float,
    sigma_sign: float,
    tol: float,
    max_iter: int,
) -> tuple[Array, Array, Array]:  # pragma: no cover - compiled
    """:func:`ftik.observer.paper_observer_step` compiled: same arguments (all arrays (n,)),
    same ``(w_new, sigma_new, g_new)``; Newton's iterations stop for all joints together, as in
    the vectorised reference."""
    n = w.shape[0]
    y = measured
    c = 1.0 - k
    hk1 = h * k1
    shk2 = sigma_sign * h * k2
    w1 = np.empty(n)
    s1 = np.empty(n)
    g1 = np.empty(n)
    for i in range(n):
        g0 = -w[i] + _clip(base[i] + c * w[i], lower[i], upper[i])
        w1[i] = (w[i] + h * sigma[i] * (g0 + w[i]) + hk1 * y[i]) / (1.0 + h * sigma[i] + hk1)
        g = -w1[i] + _clip(base[i] + c * w1[i], lower[i], upper[i])
        s1[i] = sigma[i] - shk2 * g * (w1[i] - y[i])
    for _ in range(max_iter):
        done = True
        for i in range(n):
            arg = base[i] + c * w1[i]
            g = -w1[i] + _clip(arg, lower[i], upper[i])
            d = -k if (arg > lower[i] and arg < upper[i]) else -1.0
            e = w1[i] - y[i]
            r1 = w1[i] - w[i] - h * (s1[i] * g - k1 * e)
            r2 = s1[i] - sigma[i] + shk2 * g * e
            a11 = 1.0 - h * (s1[i] * d - k1)
            a12 = -h * g
            a21 = shk2 * (d * e + g)
            det = a11 * 1.0 - a12 * a21
            dw = (r1 * 1.0 - a12 * r2) / det
            ds = (a11 * r2 - a21 * r1) / det
            w1[i] = w1[i] - dw
            s1[i] = s1[i] - ds
            if not (abs(dw) / (1.0 + abs(w1[i])) < tol and abs(ds) < tol):
                done = False
        if done:
            break
    for i in range(n):
        g1[i] = -w1[i] + _clip(base[i] + c * w1[i], lower[i], upper[i])
    return w1, s1, g1


@nb.njit(cache=True, nogil=True)
def paper_tick_kernel(
    w: Array,
    sigma: Array,
    measured: Array,
    base: Array,
    command: Array,
    lower: Array,
    upper: Array,
    h: float,
    k: float,
    k1: float,
    k2: float,
    substeps: int,
    evidence: Array,
    forget: float,
    gain: float,
    evidence_min: float,
) -> tuple[Array, Array, Array, Array, NDArray[np.bool_]]:  # pragma: no cover - compiled
    """One tick of :meth:`ftik.observer.PaperEstimator.update` after the bracket's base: ``substeps``
    steps of :func:`paper_step_kernel` of ``h`` each (``h`` already divided by ``substeps``),
    then the excitation evidence ``forget * evidence + gain * command^2`` (n,) [-] and whether it
    reaches ``evidence_min``. Returns ``(w, sigma, g, evidence, excited)``, each (n,)."""
    g = np.zeros(w.shape[0])
    for _ in range(substeps):
        w, sigma, g = paper_step_kernel(w, sigma, measured, base, lower, upper, h, k, k1, k2, 1.0, NEWTON_TOL,
                                        NEWTON_MAX_ITER)
    n = w.shape[0]
    new_evidence = np.empty(n)
    excited = np.empty(n, dtype=np.bool_)
    for i in range(n):
        new_evidence[i] = forget * evidence[i] + gain * command[i] * command[i]
        excited[i] = new_evidence[i] >= evidence_min
    return w, sigma, g, new_evidence, excited


@nb.njit(cache=True, nogil=True)
def confidently_below_kernel(
    refined: Array, suu: Array, gate_sq: float, noise: float, z: float, threshold: float
) -> NDArray[np.bool_]:  # pragma: no cover - compiled
    """``isfinite(refined) & (refined + z * std < threshold)`` (n,) with ``std`` the refined
    estimate's noise-model standard deviation ``noise / sqrt(S_uu)``
    (:attr:`ftik.observer.LsqEstimator.refined_std`; a joint below the gate ``S_uu >= gate_sq``
    has a NaN refined estimate, so it is never below)."""
    n = refined.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for i in range(n):
        std = noise / np.sqrt(suu[i] if suu[i] >= gate_sq else np.inf)
        out[i] = np.isfinite(refined[i]) and refined[i] + z * std < threshold
    return out


@nb.njit(cache=True, nogil=True)
def lsq_tick_kernel(
    u: Array,
    y: Array,
    u_buf: Array,
    y_buf: Array,
    slot: int,
    sigma: Array,
    suu: Array,
    suy: Array,
    syy: Array,
    count: NDArray[np.int64],
    refined: Array,
    g_up: Array,
    g_dn: Array,
    gate_sq: float,
    change: float,
    noise: float,
    noise_sq: float,
    threshold: float,
) -> tuple[Array, NDArray[np.bool_], Array, int]:  # pragma: no cover - compiled
    """One tick of :meth:`ftik.observer.LsqEstimator.update` after the actuator model.

    Writes ``u``, ``y`` (n,) [rad/s] into row ``slot`` of the window buffers (window, n) and
    updates the segment sums ``suu``, ``suy``, ``syy``, ``count`` and the CUSUM statistics
    ``g_up``, ``g_dn`` (n,) in place. Returns the new windowed estimate (n,) [-], its gate (n,)
    bool, the new refined estimate (n,) [-] (NaN until gated) and how many joints' CUSUM
    exceeds ``threshold`` (the caller restarts those).
    """
    window, n = u_buf.shape
    for i in range(n):
        u_buf[slot, i] = u[i]
        y_buf[slot, i] = y[i]
    new_sigma = np.empty(n)
    gated = np.empty(n, dtype=np.bool_)
    for i in range(n):
        a = 0.0
        b = 0.0
        for r in range(window):
            a += u_buf[r, i] * u_buf[r, i]
        for r in range(window):
            b += u_buf[r, i] * y_buf[r, i]
        gated[i] = a >= gate_sq
        new_sigma[i] = b / a if gated[i] else sigma[i]
    any_prev = False
    for i in range(n):
        suu[i] += u[i] * u[i]
        suy[i] += u[i] * y[i]
        syy[i] += y[i] * y[i]
        count[i] += 1
        if np.isfinite(refined[i]):
            any_prev = True
    if any_prev:  # CUSUM against the refined estimate before this tick
        for i in range(n):
            if np.isfinite(refined[i]):
                res = y[i] - refined[i] * u[i]
                inc = change * u[i] * res / noise_sq
                p = change * u[i] / noise
                pen = 0.5 * (p * p)
                up = g_up[i] + inc - pen
                dn = g_dn[i] - inc - pen
                g_up[i] = up if (up > 0.0 or up != up) else 0.0
                g_dn[i] = dn if (dn > 0.0 or dn != dn) else 0.0
            else:
                g_up[i] = 0.0
                g_dn[i] = 0.0
    new_refined = np.empty(n)
    over = 0
    for i in range(n):
        new_refined[i] = suy[i] / suu[i] if suu[i] >= gate_sq else np.nan
        if g_up[i] == g_up[i] and g_dn[i] == g_dn[i] and max(g_up[i], g_dn[i]) > threshold:
            over += 1  # np.maximum(g_up, g_dn) > threshold: False where either is NaN
    return new_sigma, gated, new_refined, over
