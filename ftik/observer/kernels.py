"""The observer's tick, compiled: small stage functions over :class:`ftik.observer.layout.ObserverState`,
composed into one call per tick (:func:`observer_update`, and :func:`observer_probe` for the
probing motion before the plant moves).

At n = 7 joints numpy spends its time in per-call overhead (an observer tick was ~60 small-array
calls and a Python loop per joint), so the whole tick runs here, writing its state and the run's
columns in place. The stages, in tick order:

1. :func:`paper_stage` — the paper's observer (13): backward-Euler steps and the excitation evidence;
2. :func:`model_stage` — the actuator model (delay line, first-order lag) giving the regressor;
3. :func:`lsq_stage` — the windowed least-squares estimate, the refined estimate's segment sums,
   its CUSUM and restarts;
4. :func:`verdict_stage` — Algorithm 1 with statuses (confirmation, the refined estimate's sure
   path, the weakened reading from the refined estimate's bound, the stale lapse);
5. :func:`feedback_stage` — what the controller is told: locks and effectiveness factors;
6. :func:`watch_stage` — the prober's clock and the end of probes;
7. :func:`record_stage` — the tick's columns.

:func:`observer_probe` runs :func:`start_stage` (which joints to probe) and :func:`probe_stage`
(the motion, fitted into the box). Each component's standalone ``update`` (``PaperEstimator``,
``LsqEstimator``, ``VerdictMachine``, ``Prober``) calls the same stages through a small wrapper.

Floating point: each stage performs the same operations in the same order as the numpy and Python
code it replaced (no fastmath, so no reassociation or fused multiply-add; Python's ``min``/``max``
semantics kept where they decide NaN cases), so the estimates, verdicts and columns are bitwise
those of that code; tests/test_observer_kernels.py checks the stages against numpy references.
The one sum, ``sum_i u_i^2`` over the window, is accumulated in window-row order as
``np.einsum("ij,ij->j")`` does for n >= 2 joints (numpy unrolls it for a single joint, so n = 1
may differ at rounding level). One deliberate difference: the probe's null-space direction is a
Householder QR projection (:func:`null_component`) instead of numpy's SVD pseudo-inverse, so probed
runs agree with the earlier Python prober to rounding (~1e-16 in the direction), not bitwise.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..layout import constant
from .layout import NO_READING, Code, Column, Count, Event, EventField, Int, Real

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

NEWTON_TOL = 1e-14
"""Newton stopping tolerance of the paper's step (on the update of ``w`` relative to ``1 + |w|``
and of ``sigma``)."""
NEWTON_MAX_ITER = constant(50)
"""Newton iteration cap of the paper's step (an ``int64``, so the compiled callers and the
Python entry share one specialisation of :func:`paper_step_into`)."""
#: ``False`` typed as a plain ``bool`` in compiled calls (a literal ``False`` compiles its own
#: specialisation of the callee).
NO = constant(False)
TOLD_STEP = 1e-3
"""The effectiveness told to the controller follows its estimate in steps larger than this [-]:
what the controller plans with (and the loop's record of what it knows) changes only then, not
every tick the estimate refines (well inside the 0.01 a weakened joint is estimated to)."""
PROBE_RANK_TOL = 1e-15
"""Relative size below which a direction of the probe's restricted Jacobian counts as absent (as
numpy's ``pinv`` cutoff ``1e-15 * s_max``)."""


@nb.njit(cache=True, nogil=True)
def _clip(x: float, lo: float, hi: float) -> float:  # pragma: no cover - compiled
    """``np.minimum(np.maximum(x, lo), hi)`` for one element (NaN propagates as in numpy)."""
    m = x if (x >= lo or x != x) else lo
    return m if (m <= hi or m != m) else hi


@nb.njit(cache=True, nogil=True)
def _py_max(a: float, b: float) -> float:  # pragma: no cover - compiled
    """Python's ``max(a, b)``: ``b`` only if ``b > a`` (so NaN in ``b`` keeps ``a``)."""
    return b if b > a else a


@nb.njit(cache=True, nogil=True)
def _py_min(a: float, b: float) -> float:  # pragma: no cover - compiled
    """Python's ``min(a, b)``: ``b`` only if ``b < a``."""
    return b if b < a else a


@nb.njit(cache=True, nogil=True)
def _emit(events: Array, counts: IntArray, kind: Event, joint: int, time: float, value: float
          ) -> None:  # pragma: no cover - compiled
    """Append one event row (``kind`` an :class:`ftik.observer.layout.Event`)."""
    k = counts[Count.EVENTS]
    events[k, EventField.KIND] = kind.value
    events[k, EventField.JOINT] = joint
    events[k, EventField.TIME] = time
    events[k, EventField.VALUE] = value
    counts[Count.EVENTS] = k + 1


# --------------------------------------------------------------------------- 1. the paper's observer (13)


@nb.njit(cache=True, nogil=True)
def paper_step_into(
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
    w1: Array,
    s1: Array,
    g1: Array,
) -> None:  # pragma: no cover - compiled
    """One backward-Euler step of (13) (:func:`ftik.observer.paper_observer_step`, all arrays (n,))
    into ``w1``, ``s1``, ``g1``; Newton's iterations stop for all joints together, as in the
    vectorised reference."""
    n = w.shape[0]
    y = measured
    c = 1.0 - k
    hk1 = h * k1
    shk2 = sigma_sign * h * k2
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
    """:func:`ftik.observer.paper_observer_step` compiled: same arguments (all arrays (n,)), same
    ``(w_new, sigma_new, g_new)``."""
    n = w.shape[0]
    w1, s1, g1 = np.empty(n), np.empty(n), np.empty(n)
    paper_step_into(w, sigma, measured, base, lower, upper, h, k, k1, k2, sigma_sign, tol, max_iter, w1, s1, g1)
    return w1, s1, g1


@nb.njit(cache=True, nogil=True)
def paper_stage(
    params: NDArray[np.void], reals: Array, ints: IntArray, command: Array, measured: Array, base: Array,
    lower: Array, upper: Array,
) -> None:  # pragma: no cover - compiled
    """``substeps`` steps of (13) (``h`` already divided by ``substeps``) on the ``PAPER_*`` rows,
    then the excitation evidence ``forget * E + gain * command^2`` and whether it reaches its
    minimum (``Int.PAPER_EXCITED``). ``base`` is the bracket's (the command, or ``-J^T lambda``)."""
    p = params[0]
    w = reals[Real.PAPER_W]
    sigma = reals[Real.PAPER_SIGMA]
    g = reals[Real.PAPER_G]
    n = w.shape[0]
    w1, s1, g1 = np.empty(n), np.empty(n), np.empty(n)
    for _ in range(p.paper_substeps):
        paper_step_into(w, sigma, measured, base, lower, upper, p.paper_h, p.paper_k, p.paper_k1, p.paper_k2, 1.0,
                        NEWTON_TOL, NEWTON_MAX_ITER, w1, s1, g1)
        for i in range(n):
            w[i] = w1[i]
            sigma[i] = s1[i]
            g[i] = g1[i]
    evidence = reals[Real.PAPER_EVIDENCE]
    for i in range(n):
        e = p.paper_forget * evidence[i] + p.paper_evidence_gain * command[i] * command[i]
        evidence[i] = e
        ints[Int.PAPER_EXCITED, i] = e >= p.paper_evidence_min


# --------------------------------------------------------------------------- 2-3. least squares


@nb.njit(cache=True, nogil=True)
def model_stage(params: NDArray[np.void], reals: Array, counts: IntArray, queue: Array, command: Array
                ) -> None:  # pragma: no cover - compiled
    """The actuator model: ``command`` through the delay line (``queue``, a ring) and the
    first-order lag, into the ``LSQ_REGRESSOR`` row (the tick-mean velocity a healthy joint
    would have) [rad/s]."""
    p = params[0]
    u = reals[Real.LSQ_REGRESSOR]
    n = u.shape[0]
    delay = p.lsq_delay_ticks
    if delay > 0:
        head = counts[Count.QUEUE_HEAD]
        for i in range(n):
            oldest = queue[head, i]
            queue[head, i] = command[i]
            u[i] = oldest
        counts[Count.QUEUE_HEAD] = (head + 1) % delay
    else:
        for i in range(n):
            u[i] = command[i]
    if p.lsq_lag:
        v = reals[Real.LSQ_LAG_V]
        for i in range(n):
            a = u[i]
            v0 = v[i]
            u[i] = a + (v0 - a) * p.lsq_lag_mean
            v[i] = a + (v0 - a) * p.lsq_lag_keep


@nb.njit(cache=True, nogil=True)
def restart_joint(reals: Array, ints: IntArray, i: int, t: float) -> None:  # pragma: no cover - compiled
    """Start joint ``i``'s refined estimate afresh at ``t`` [s] (a change was detected)."""
    reals[Real.LSQ_SUU, i] = 0.0
    reals[Real.LSQ_SUY, i] = 0.0
    reals[Real.LSQ_SYY, i] = 0.0
    ints[Int.LSQ_SAMPLES, i] = 0
    reals[Real.LSQ_REFINED, i] = np.nan
    reals[Real.LSQ_CUSUM_UP, i] = 0.0
    reals[Real.LSQ_CUSUM_DOWN, i] = 0.0
    reals[Real.LSQ_SEGMENT_START, i] = t


@nb.njit(cache=True, nogil=True)
def lsq_stage(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, window: Array, measured: Array,
    events: Array,
) -> None:  # pragma: no cover - compiled
    """One tick of the least-squares estimator after the actuator model (``Count.TICK`` is this
    tick's number; the caller advances it).

    Writes the regressor and ``measured`` (n,) [rad/s] into the window ring, then per joint the
    windowed estimate and its gate (``LSQ_SIGMA``, ``LSQ_WINDOW_SUU``, ``Int.LSQ_EXCITED``), the
    segment sums, the two-sided CUSUM against the refined estimate before this tick, the new
    refined estimate (NaN until gated) and, where the CUSUM exceeds its threshold, a restart
    (:func:`restart_joint`, an ``Event.RESTART``)."""
    p = params[0]
    u = reals[Real.LSQ_REGRESSOR]
    y = measured
    ub = window[0]
    yb = window[1]
    size, n = ub.shape
    tick = counts[Count.TICK]
    slot = tick % size
    for i in range(n):
        ub[slot, i] = u[i]
        yb[slot, i] = y[i]
    sigma = reals[Real.LSQ_SIGMA]
    for i in range(n):
        a = 0.0
        b = 0.0
        for r in range(size):
            a += ub[r, i] * ub[r, i]
        for r in range(size):
            b += ub[r, i] * yb[r, i]
        gated = a >= p.lsq_gate_sq
        reals[Real.LSQ_WINDOW_SUU, i] = a
        ints[Int.LSQ_EXCITED, i] = gated
        if gated:
            sigma[i] = b / a
    suu, suy, syy = reals[Real.LSQ_SUU], reals[Real.LSQ_SUY], reals[Real.LSQ_SYY]
    refined = reals[Real.LSQ_REFINED]
    g_up, g_dn = reals[Real.LSQ_CUSUM_UP], reals[Real.LSQ_CUSUM_DOWN]
    any_prev = False
    for i in range(n):
        suu[i] += u[i] * u[i]
        suy[i] += u[i] * y[i]
        syy[i] += y[i] * y[i]
        ints[Int.LSQ_SAMPLES, i] += 1
        if np.isfinite(refined[i]):
            any_prev = True
    if any_prev:  # CUSUM against the refined estimate before this tick
        change = p.lsq_change
        for i in range(n):
            if np.isfinite(refined[i]):
                res = y[i] - refined[i] * u[i]
                inc = change * u[i] * res / p.lsq_noise_sq
                q = change * u[i] / p.lsq_noise
                pen = 0.5 * (q * q)
                up = g_up[i] + inc - pen
                dn = g_dn[i] - inc - pen
                g_up[i] = up if (up > 0.0 or up != up) else 0.0
                g_dn[i] = dn if (dn > 0.0 or dn != dn) else 0.0
            else:
                g_up[i] = 0.0
                g_dn[i] = 0.0
    t_segment = (tick + 1) * p.dt
    for i in range(n):
        refined[i] = suy[i] / suu[i] if suu[i] >= p.lsq_gate_sq else np.nan
    for i in range(n):
        # np.maximum(g_up, g_dn) > threshold: False where either is NaN
        if g_up[i] == g_up[i] and g_dn[i] == g_dn[i] and max(g_up[i], g_dn[i]) > p.lsq_threshold:
            restart_joint(reals, ints, i, t_segment)
            _emit(events, counts, Event.RESTART, i, t_segment, 0.0)


@nb.njit(cache=True, nogil=True)
def refined_std(params: NDArray[np.void], reals: Array, i: int) -> float:  # pragma: no cover - compiled
    """Joint ``i``'s refined-estimate standard deviation ``noise / sqrt(S_uu)`` [-]; inf until gated."""
    p = params[0]
    suu = reals[Real.LSQ_SUU, i]
    return p.lsq_noise / np.sqrt(suu) if suu >= p.lsq_gate_sq else np.inf


@nb.njit(cache=True, nogil=True)
def window_std(params: NDArray[np.void], reals: Array, ints: IntArray, i: int) -> float:  # pragma: no cover
    """Joint ``i``'s windowed-estimate standard deviation [-]; inf where the window is not gated."""
    if ints[Int.LSQ_EXCITED, i]:
        return params[0].lsq_noise / np.sqrt(reals[Real.LSQ_WINDOW_SUU, i])
    return np.inf


@nb.njit(cache=True, nogil=True)
def best_estimate(params: NDArray[np.void], reals: Array, ints: IntArray, i: int
                  ) -> tuple[float, float]:  # pragma: no cover - compiled
    """Joint ``i``'s best estimate and its standard deviation: the refined one where gated, else
    the windowed one (NaN, inf where neither) (``LsqEstimator.best``)."""
    refined = reals[Real.LSQ_REFINED, i]
    if np.isfinite(refined):
        return refined, refined_std(params, reals, i)
    est = reals[Real.LSQ_SIGMA, i] if ints[Int.LSQ_EXCITED, i] else np.nan
    return est, window_std(params, reals, ints, i)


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
def refined_std_robust(params: NDArray[np.void], reals: Array, ints: IntArray, i: int
                       ) -> float:  # pragma: no cover - compiled
    """Joint ``i``'s refined-estimate standard deviation as the weakened verdict uses it [-]: the
    larger of the noise model's ``noise / sqrt(S_uu)`` and the residuals' ``s / sqrt(S_uu)``,
    ``s^2 = (S_yy - 2 sigma S_uy + sigma^2 S_uu) / (N - 1)`` (with N >= 3 samples; below, the
    noise model's alone), so noise larger than the model assumes widens it; inf until gated."""
    p = params[0]
    suu = reals[Real.LSQ_SUU, i]
    if not suu >= p.lsq_gate_sq:
        return np.inf
    model = p.lsq_noise / np.sqrt(suu)
    count = ints[Int.LSQ_SAMPLES, i]
    if count < 3:
        return model
    s = reals[Real.LSQ_REFINED, i]
    res = reals[Real.LSQ_SYY, i] - 2.0 * s * reals[Real.LSQ_SUY, i] + s * s * suu
    var = (res if res > 0.0 else 0.0) / (count - 1)
    spread = np.sqrt(var / suu)
    return spread if spread > model else model


# --------------------------------------------------------------------------- 4-5. verdicts and feedback


@nb.njit(cache=True, nogil=True)
def verdict_stage(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, events: Array, t_known: float,
    sigma: Array, excited: IntArray, sure: NDArray[np.bool_], use_sure: bool, refined: Array, refined_sd: Array,
) -> None:  # pragma: no cover - compiled
    """Algorithm 1 with statuses (``VerdictMachine.update``): ``sigma`` (n,) the deciding estimate
    [-], ``excited`` (n,) 0/1 whether it is backed by excitation, ``sure`` (n,) conclusive
    evidence of a fault (used when ``use_sure``), ``refined`` and ``refined_sd`` (n,) the refined
    estimate and its standard deviation [-] (the weakened reading, when ``params.weak``), all as
    known at ``t_known`` [s].

    A tick's reading: ``faulty`` (excited, ``sigma`` below the fault threshold), else
    ``weakened`` (``refined`` at or above the fault threshold and ``refined + weak_z sd`` below
    ``weak_below``), else ``healthy`` (excited, ``sigma`` above the healthy threshold; for a
    ``weakened`` joint only once ``refined - weak_z sd`` is above ``weak_clear``). Status changes
    are ``Event.VERDICT`` rows; the first faulty verdict's time goes to ``Real.DETECTED``, a
    weakened verdict's to ``Real.WEAK_SINCE``."""
    p = params[0]
    status = ints[Int.STATUS]
    cand = ints[Int.CANDIDATE]
    cand_run = ints[Int.CANDIDATE_RUN]
    run = ints[Int.EXCITED_RUN]
    last = reals[Real.LAST_EXCITED]
    first = reals[Real.FIRST_EXCITED]
    since = reals[Real.WEAK_SINCE]
    for i in range(status.shape[0]):
        ex = excited[i] != 0
        run[i] = run[i] + 1 if ex else 0
        if ex:
            last[i] = t_known
            if first[i] != first[i]:
                first[i] = t_known
        elif status[i] == Code.HEALTHY and t_known - last[i] > p.stale_s:
            status[i] = Code.UNEXCITED  # old evidence no longer says anything about now
            _emit(events, counts, Event.VERDICT, i, t_known, Code.UNEXCITED.value)
        weak = clear = False
        r = refined[i]
        if p.weak and r == r and refined_sd[i] < np.inf:
            bound = p.weak_z * refined_sd[i]
            weak = r >= p.fault_threshold and r + bound < p.weak_below
            clear = r - bound > p.weak_clear
        s = sigma[i]
        reading = NO_READING
        if ex and s < p.fault_threshold:
            reading = Code.FAULTY
        elif weak:
            reading = Code.WEAKENED
        elif ex and s > p.healthy_threshold and (clear or status[i] != Code.WEAKENED):
            reading = Code.HEALTHY
        if reading != NO_READING and reading == cand[i]:
            cand_run[i] += 1
        else:
            cand[i] = reading
            cand_run[i] = 1 if reading != NO_READING else 0
        cur = status[i]
        if use_sure and sure[i] and run[i] >= 2 and cur != Code.FAULTY:
            status[i] = Code.FAULTY
            _emit(events, counts, Event.VERDICT, i, t_known, Code.FAULTY.value)
            reals[Real.DETECTED, i] = t_known
            since[i] = np.nan
            continue
        if reading == NO_READING or reading == cur or cur == Code.FAULTY or cand_run[i] < p.confirm:
            continue
        status[i] = reading
        _emit(events, counts, Event.VERDICT, i, t_known, reading)
        since[i] = t_known if reading == Code.WEAKENED else np.nan
        if reading == Code.FAULTY:
            reals[Real.DETECTED, i] = t_known


@nb.njit(cache=True, nogil=True)
def feedback_stage(params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, t_known: float
                   ) -> None:  # pragma: no cover - compiled
    """What the controller is told about the joints not yet locked (``FaultObserver`` module doc).

    A ``weakened`` joint is told its refined estimate, ``min(1, max(fault_threshold, estimate))``
    (kept while the estimate restarts), whichever the feedback; a joint that is neither weakened
    nor faulty is told nothing. A ``faulty`` joint: with ``feedback_lock`` it is locked; else it is
    locked once its best estimate (or its windowed one) is confidently below ``lock_below``, or has
    none, and is otherwise told ``min(1, max(lock_below / 2, estimate))``. A told factor moves
    only when the estimate has moved more than :data:`TOLD_STEP` from it. Bumps
    ``Count.REVISION`` when what the controller is told changes."""
    p = params[0]
    status = ints[Int.STATUS]
    locked = ints[Int.LOCKED]
    weak = reals[Real.TOLD]
    changed = False
    for i in range(status.shape[0]):
        if locked[i]:
            continue
        if status[i] == Code.WEAKENED:
            est = reals[Real.LSQ_REFINED, i]
            if est == est:
                factor = _py_min(1.0, _py_max(p.fault_threshold, est))
                if not abs(factor - weak[i]) <= TOLD_STEP:  # NaN (nothing told yet) included
                    weak[i] = factor
                    changed = True
            continue
        if status[i] != Code.FAULTY:
            if weak[i] == weak[i]:  # weakened before, healthy again
                weak[i] = np.nan
                changed = True
            continue
        lock = p.feedback_lock
        if not lock:
            est, std = best_estimate(params, reals, ints, i)
            win = reals[Real.LSQ_SIGMA, i]
            sure = (np.isfinite(est) and est + 3.0 * std < p.lock_below) or (
                ints[Int.LSQ_EXCITED, i] != 0 and win + 3.0 * window_std(params, reals, ints, i) < p.lock_below)
            lock = sure or not np.isfinite(est)
            if not lock:
                factor = _py_min(1.0, _py_max(0.5 * p.lock_below, est))
                if not abs(factor - weak[i]) <= TOLD_STEP:
                    weak[i] = factor
                    changed = True
        if lock:
            locked[i] = 1
            reals[Real.LOCKED_AT, i] = t_known
            weak[i] = np.nan
            changed = True
    if changed:
        counts[Count.REVISION] += 1


@nb.njit(cache=True, nogil=True)
def probe_status(params: NDArray[np.void], reals: Array, ints: IntArray, out: IntArray) -> None:  # pragma: no cover
    """The statuses the prober sees (n,) :class:`Code`: a joint told an effectiveness (weakened, or
    faulty and not locked) whose best estimate is not yet known to 0.01 is ``PENDING`` (probed on
    until it is)."""
    for i in range(out.shape[0]):
        out[i] = ints[Int.STATUS, i]
        if reals[Real.TOLD, i] == reals[Real.TOLD, i]:
            _, std = best_estimate(params, reals, ints, i)
            if not std < 0.01:
                out[i] = Code.PENDING


# --------------------------------------------------------------------------- 6. probing


@nb.njit(cache=True, nogil=True)
def null_component(a: Array, pos: int, out: Array) -> None:  # pragma: no cover - compiled
    r"""``out`` (u,) = the component of the unit vector :math:`e_{pos}` orthogonal to the column
    space of ``a`` (u, m) (overwritten): :math:`e - A A^+ e`, by a Householder QR of ``a`` with
    column pivoting; directions whose remaining norm is at most ``PROBE_RANK_TOL`` times the
    largest are dropped (numpy's ``pinv`` cutoff)."""
    u, m = a.shape
    for r in range(u):
        out[r] = 0.0
    out[pos] = 1.0
    vs = np.zeros((min(u, m), u))
    vn = np.zeros(min(u, m))
    rank = 0
    top = 0.0
    for k in range(min(u, m)):
        best, col = -1.0, k
        for c in range(k, m):
            s = 0.0
            for r in range(k, u):
                s += a[r, c] * a[r, c]
            if s > best:
                best, col = s, c
        if col != k:
            for r in range(u):
                a[r, k], a[r, col] = a[r, col], a[r, k]
        norm = np.sqrt(best)
        if k == 0:
            top = norm
        if not norm > PROBE_RANK_TOL * top:
            break
        alpha = -norm if a[k, k] >= 0.0 else norm
        v = vs[k]
        for r in range(k, u):
            v[r] = a[r, k]
        v[k] -= alpha
        vv = 0.0
        for r in range(k, u):
            vv += v[r] * v[r]
        vn[k] = vv
        for c in range(k + 1, m):
            dot = 0.0
            for r in range(k, u):
                dot += v[r] * a[r, c]
            tau = 2.0 * dot / vv
            for r in range(k, u):
                a[r, c] -= tau * v[r]
        dot = 0.0
        for r in range(k, u):
            dot += v[r] * out[r]
        tau = 2.0 * dot / vv
        for r in range(k, u):
            out[r] -= tau * v[r]
        rank += 1
    for k in range(rank):  # Q^T e without its range(A) part, then back through Q
        out[k] = 0.0
    for k in range(rank - 1, -1, -1):
        v = vs[k]
        dot = 0.0
        for r in range(k, u):
            dot += v[r] * out[r]
        tau = 2.0 * dot / vn[k]
        for r in range(k, u):
            out[r] -= tau * v[r]


@nb.njit(cache=True, nogil=True)
def direction(jac: Array, j: int, lower: Array, upper: Array, zero_column: bool, status: IntArray, told: Array,
              d: Array) -> bool:  # pragma: no cover - compiled
    """Probe direction ``d`` (n,) [-] with ``d[j] = 1`` and ``J d = 0`` (``Prober`` module doc):
    ``e_j`` for a zero Jacobian column, else ``e_j`` projected onto the null space of ``jac``
    (m, n) restricted to joint j and the free joints ``status`` calls healthy or weakened, scaled
    so no joint exceeds 4; that is the joints' actual motion, so a joint told an effectiveness
    ``told[i]`` in (0, 1) (NaN: none) is commanded ``d[i] / told[i]``. ``False`` when joint j
    cannot move without moving the end effector."""
    n = d.shape[0]
    for i in range(n):
        d[i] = 0.0
    if zero_column:
        d[j] = 1.0
        return True
    use = np.empty(n, dtype=np.int64)
    count = 0
    pos = 0
    for i in range(n):
        if i == j or ((status[i] == Code.HEALTHY or status[i] == Code.WEAKENED) and lower[i] < upper[i]):
            if i == j:
                pos = count
            use[count] = i
            count += 1
    m = jac.shape[0]
    a = np.empty((count, m))
    for r in range(count):
        for c in range(m):
            a[r, c] = jac[c, use[r]]
    sub = np.empty(count)
    null_component(a, pos, sub)
    if sub[pos] < 1e-3:
        return False
    piv = sub[pos]
    peak = 0.0
    for r in range(count):
        sub[r] = sub[r] / piv
        if abs(sub[r]) > peak or abs(sub[r]) != abs(sub[r]):
            peak = abs(sub[r])
    if peak > 4.0:
        scale = 4.0 / peak
        for r in range(count):
            sub[r] = sub[r] * scale
    for r in range(count):
        f = told[use[r]]
        d[use[r]] = sub[r] / f if (f > 0.0 and f < 1.0) else sub[r]
    return True


@nb.njit(cache=True, nogil=True)
def fit_in_box(command: Array, delta: Array, lower: Array, upper: Array, best: Array) -> None:  # pragma: no cover
    """``best`` (n,) = ``a * delta`` with the largest ``a`` in [0, 1] (trying both signs of
    ``delta``) that keeps ``command + a * delta`` inside ``[lower, upper]`` (zeros if none)."""
    n = delta.shape[0]
    for i in range(n):
        best[i] = 0.0
    best_a = 0.0
    d = np.empty(n)
    for sgn in (1.0, -1.0):
        for i in range(n):
            d[i] = sgn * delta[i]
        a = 1.0
        for i in range(n):
            if d[i] != 0.0:
                room = (upper[i] - command[i]) if d[i] > 0 else (lower[i] - command[i])
                a = _py_min(a, _py_max(0.0, room / d[i]))
        if a > best_a + 1e-12:
            best_a = a
            for i in range(n):
                best[i] = a * d[i]


@nb.njit(cache=True, nogil=True)
def _abs_max(x: Array) -> float:  # pragma: no cover - compiled
    """``np.abs(x).max()`` of a 2-D array (NaN propagates)."""
    m = 0.0
    for c in range(x.shape[1]):
        a = _abs_max_column(x, c)
        if a != a:
            return a
        if a > m:
            m = a
    return m


@nb.njit(cache=True, nogil=True)
def _abs_max_column(x: Array, j: int) -> float:  # pragma: no cover - compiled
    """``np.abs(x[:, j]).max()`` (NaN propagates)."""
    m = 0.0
    for r in range(x.shape[0]):
        a = abs(x[r, j])
        if a != a:
            return a
        if a > m:
            m = a
    return m


@nb.njit(cache=True, nogil=True)
def start_stage(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, events: Array, t: float,
    jac: Array, lower: Array, upper: Array, status: IntArray,
) -> None:  # pragma: no cover - compiled
    """Start probes (``Prober`` module doc): a free, allowed joint without a running probe that is
    still ``unexcited`` and untried (once policy), or not faulty and unexcited for ``watch_s``
    (watch policy); one null-space probe at a time, and only where the end effector can stay put.
    Successive probes of a joint alternate direction. Each start is an ``Event.PROBE_START``."""
    p = params[0]
    m, n = jac.shape
    scale = _py_max(1.0, _abs_max(jac))
    order = ints[Int.PROBE_ORDER]
    zero_col = ints[Int.PROBE_ZERO]
    busy = False
    for i in range(n):
        if order[i] != 0 and zero_col[i] == 0:
            busy = True
    watched = reals[Real.PROBE_WATCHED]
    d = np.empty(n)
    for j in range(n):
        if order[j] != 0 or ints[Int.PROBE_ALLOWED, j] == 0 or not lower[j] < upper[j]:
            continue
        if not p.probe_watch:
            if ints[Int.PROBE_TRIED, j] != 0 or status[j] != Code.UNEXCITED:
                continue
        elif status[j] == Code.FAULTY or (watched[j] == watched[j] and t - watched[j] < p.probe_watch_s - 1e-12):
            continue
        zero = _abs_max_column(jac, j) <= 1e-12 * scale
        if not zero and (busy or not direction(jac, j, lower, upper, NO, status, reals[Real.TOLD], d)):
            continue  # one null-space probe at a time, and only where the EE can stay put
        sign = reals[Real.PROBE_NEXT_SIGN, j]
        reals[Real.PROBE_NEXT_SIGN, j] = -sign  # alternate: successive probes do not make the joint drift
        reals[Real.PROBE_SIGN, j] = sign
        reals[Real.PROBE_START, j] = t
        zero_col[j] = zero
        counts[Count.PROBES] += 1
        order[j] = counts[Count.PROBES]
        ints[Int.PROBE_TRIED, j] = 1
        _emit(events, counts, Event.PROBE_START, j, t, sign)
        busy = busy or not zero


@nb.njit(cache=True, nogil=True)
def probe_stage(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, events: Array, t: float,
    jac: Array, lower: Array, upper: Array, command: Array, status: IntArray, out: Array,
) -> bool:  # pragma: no cover - compiled
    """This tick's probing: :func:`start_stage`, then ``out`` (n,) = ``command`` plus each running
    probe's motion (``speed`` along its :func:`direction`, fitted into the box), in start order.
    ``False`` (``out`` untouched) before ``delay`` or with no probe running."""
    p = params[0]
    if t < p.probe_delay - 1e-12:
        return False
    start_stage(params, reals, ints, counts, events, t, jac, lower, upper, status)
    order = ints[Int.PROBE_ORDER]
    n = order.shape[0]
    running = 0
    for i in range(n):
        if order[i] != 0:
            running += 1
    if running == 0:
        return False
    for i in range(n):
        out[i] = command[i]
    d = np.empty(n)
    delta = np.empty(n)
    fit = np.empty(n)
    last = 0
    for _ in range(running):  # in start order (the order the probes' motions are fitted)
        j, next_order = -1, 0
        for i in range(n):
            if order[i] > last and (j < 0 or order[i] < next_order):
                j, next_order = i, order[i]
        last = next_order
        if direction(jac, j, lower, upper, ints[Int.PROBE_ZERO, j] != 0, status, reals[Real.TOLD], d):
            step = reals[Real.PROBE_SIGN, j] * p.probe_speed
            for i in range(n):
                delta[i] = d[i] * step
            fit_in_box(out, delta, lower, upper, fit)
            for i in range(n):
                out[i] = out[i] + fit[i]
    return True


@nb.njit(cache=True, nogil=True)
def watch_stage(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, events: Array, t_known: float,
    status: IntArray, excited: IntArray, has_excited: bool,
) -> None:  # pragma: no cover - compiled
    """End the probes whose joint is now resolved, or that have run ``duration``
    (``Prober.finish``; ``Event.PROBE_END`` with the outcome); ``excited`` (n,) 0/1 whether each
    joint was excited this tick (the watch policy's clock, when ``has_excited``)."""
    p = params[0]
    order = ints[Int.PROBE_ORDER]
    run = ints[Int.PROBE_RUN]
    watched = reals[Real.PROBE_WATCHED]
    n = order.shape[0]
    if has_excited:
        for j in range(n):
            if excited[j] != 0:
                watched[j] = t_known
                run[j] += 1
            else:
                run[j] = 0
    for j in range(n):
        if order[j] == 0:
            continue
        timeout = t_known - reals[Real.PROBE_START, j] >= p.probe_duration - 1e-12
        st = status[j]
        if st == Code.PENDING:  # faulty, neither locked nor known yet (FaultObserver): go on
            if not timeout:
                continue
            outcome = Code.UNRESOLVED
        elif st == Code.FAULTY or (not p.probe_watch and st != Code.UNEXCITED):
            outcome = st
        elif p.probe_watch and run[j] >= p.probe_confirm and (st == Code.HEALTHY or st == Code.WEAKENED):
            outcome = st
        elif timeout:
            outcome = Code.UNRESOLVED
        else:
            continue
        order[j] = 0
        _emit(events, counts, Event.PROBE_END, j, t_known, outcome)


# --------------------------------------------------------------------------- 7. columns, and the composed ticks


@nb.njit(cache=True, nogil=True)
def record_stage(params: NDArray[np.void], reals: Array, ints: IntArray, columns: Array, row: int
                 ) -> None:  # pragma: no cover - compiled
    """The tick's columns (:class:`ftik.observer.layout.Column`) into ``columns[:, :, row]``."""
    deciding_lsq = params[0].deciding_lsq
    main = reals[Real.LSQ_SIGMA] if deciding_lsq else reals[Real.PAPER_SIGMA]
    other = reals[Real.PAPER_SIGMA] if deciding_lsq else reals[Real.LSQ_SIGMA]
    for i in range(main.shape[0]):
        columns[Column.DECIDING, i, row] = main[i]
        columns[Column.WEST_ERR, i, row] = reals[Real.MEASURED, i] - reals[Real.PAPER_W, i]
        columns[Column.OTHER, i, row] = other[i]
        columns[Column.STATUS, i, row] = ints[Int.STATUS, i]
        columns[Column.REFINED, i, row] = reals[Real.LSQ_REFINED, i]


@nb.njit(cache=True, nogil=True)
def observer_update(
    t: float,
    command: Array,
    measured: Array,
    base: Array,
    lower: Array,
    upper: Array,
    params: NDArray[np.void],
    reals: Array,
    ints: IntArray,
    counts: IntArray,
    window: Array,
    queue: Array,
    columns: Array,
    events: Array,
) -> int:  # pragma: no cover - compiled
    """One tick of :meth:`ftik.observer.FaultObserver.update`: the stages 1-7 of the module doc on
    ``command`` and ``measured`` (n,) [rad/s] (``base`` the paper bracket's, the box ``lower``,
    ``upper`` (n,) [rad/s]), verdicts stamped ``t + dt``. Returns the number of events written."""
    p = params[0]
    counts[Count.EVENTS] = 0
    n = command.shape[0]
    for i in range(n):
        reals[Real.MEASURED, i] = measured[i]
    paper_stage(params, reals, ints, command, measured, base, lower, upper)
    model_stage(params, reals, counts, queue, command)
    lsq_stage(params, reals, ints, counts, window, measured, events)
    t_known = t + p.dt
    sure = np.zeros(n, dtype=np.bool_)
    if p.sure:
        sure = confidently_below_kernel(reals[Real.LSQ_REFINED], reals[Real.LSQ_SUU], p.lsq_gate_sq, p.lsq_noise,
                                        p.sure_z, p.fault_threshold)
    spread = np.full(n, np.inf)
    if p.weak:
        for i in range(n):
            spread[i] = refined_std_robust(params, reals, ints, i)
    if p.deciding_lsq:
        verdict_stage(params, reals, ints, counts, events, t_known, reals[Real.LSQ_SIGMA], ints[Int.LSQ_EXCITED],
                      sure, p.sure, reals[Real.LSQ_REFINED], spread)
    else:
        verdict_stage(params, reals, ints, counts, events, t_known, reals[Real.PAPER_SIGMA],
                      ints[Int.PAPER_EXCITED], sure, p.sure, reals[Real.LSQ_REFINED], spread)
    feedback_stage(params, reals, ints, counts, t_known)
    if p.probing:
        # the watch clock: excited *now* (this tick's regressor at the rms level that gates the
        # window), not "the window is still gated", which lags by the window (0.2 s at 10 ms)
        now = np.empty(n, dtype=np.int64)
        u = reals[Real.LSQ_REGRESSOR]
        for i in range(n):
            now[i] = u[i] * u[i] * p.lsq_window >= p.lsq_gate_sq
        status = np.empty(n, dtype=np.int64)
        probe_status(params, reals, ints, status)
        watch_stage(params, reals, ints, counts, events, t_known, status, now, True)
    tick = counts[Count.TICK]
    record_stage(params, reals, ints, columns, tick % columns.shape[2])
    counts[Count.TICK] = tick + 1
    return counts[Count.EVENTS]


@nb.njit(cache=True, nogil=True)
def observer_probe(
    t: float,
    jac: Array,
    lower: Array,
    upper: Array,
    command: Array,
    params: NDArray[np.void],
    reals: Array,
    ints: IntArray,
    counts: IntArray,
    events: Array,
    out: Array,
) -> bool:  # pragma: no cover - compiled
    """:meth:`ftik.observer.FaultObserver.probe`: :func:`probe_stage` with the statuses the
    prober sees (:func:`probe_status`); ``out`` (n,) gets the probed command [rad/s] when it
    returns ``True``."""
    counts[Count.EVENTS] = 0
    status = np.empty(command.shape[0], dtype=np.int64)
    probe_status(params, reals, ints, status)
    return probe_stage(params, reals, ints, counts, events, t, jac, lower, upper, command, status, out)


# --------------------------------------------------------------------------- the components' standalone ticks


@nb.njit(cache=True, nogil=True)
def paper_update(
    params: NDArray[np.void], reals: Array, ints: IntArray, command: Array, measured: Array, base: Array,
    lower: Array, upper: Array,
) -> None:  # pragma: no cover - compiled
    """:meth:`ftik.observer.PaperEstimator.update` (stage 1 alone)."""
    paper_stage(params, reals, ints, command, measured, base, lower, upper)


@nb.njit(cache=True, nogil=True)
def model_update(params: NDArray[np.void], reals: Array, counts: IntArray, queue: Array, command: Array
                 ) -> None:  # pragma: no cover - compiled
    """:meth:`ftik.observer.LsqEstimator.model` (stage 2 alone)."""
    model_stage(params, reals, counts, queue, command)


@nb.njit(cache=True, nogil=True)
def lsq_update(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, window: Array, queue: Array,
    command: Array, measured: Array, events: Array,
) -> int:  # pragma: no cover - compiled
    """:meth:`ftik.observer.LsqEstimator.update` (stages 2-3, then the tick advances); returns
    the number of events (restarts) written."""
    counts[Count.EVENTS] = 0
    model_stage(params, reals, counts, queue, command)
    lsq_stage(params, reals, ints, counts, window, measured, events)
    counts[Count.TICK] += 1
    return counts[Count.EVENTS]


@nb.njit(cache=True, nogil=True)
def verdict_update(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, events: Array, t_known: float,
    sigma: Array, excited: IntArray, sure: NDArray[np.bool_], use_sure: bool, refined: Array, refined_sd: Array,
) -> int:  # pragma: no cover - compiled
    """:meth:`ftik.observer.VerdictMachine.update` (stage 4 alone); returns the number of events."""
    counts[Count.EVENTS] = 0
    verdict_stage(params, reals, ints, counts, events, t_known, sigma, excited, sure, use_sure, refined, refined_sd)
    return counts[Count.EVENTS]


@nb.njit(cache=True, nogil=True)
def prober_probe(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, events: Array, t: float,
    jac: Array, lower: Array, upper: Array, command: Array, status: IntArray, out: Array,
) -> bool:  # pragma: no cover - compiled
    """:meth:`ftik.observer.Prober.probe` (:func:`probe_stage` with given statuses)."""
    counts[Count.EVENTS] = 0
    return probe_stage(params, reals, ints, counts, events, t, jac, lower, upper, command, status, out)


@nb.njit(cache=True, nogil=True)
def prober_finish(
    params: NDArray[np.void], reals: Array, ints: IntArray, counts: IntArray, events: Array, t_known: float,
    status: IntArray, excited: IntArray, has_excited: bool,
) -> int:  # pragma: no cover - compiled
    """:meth:`ftik.observer.Prober.finish` (:func:`watch_stage` with given statuses); returns the
    number of events."""
    counts[Count.EVENTS] = 0
    watch_stage(params, reals, ints, counts, events, t_known, status, excited, has_excited)
    return counts[Count.EVENTS]
