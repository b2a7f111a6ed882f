"""Dormand-Prince 8(5,3) with its 7th-order dense output, for a batch of states sharing one step.

The post-capture motion is smooth, the tolerances tight and the state small: an 8th-order
explicit method takes a few large steps, and what costs is the Python around each step. scipy's
`solve_ivp` spends more there than the dynamics do, so this is the same method (Hairer's DOP853,
the coefficients scipy uses, held in `dop853_table`) in a short loop: a batch of N states (N, d)
advances with one step size, chosen for the least accurate of them. Stepping N cases together makes each
right-hand side one vectorised call, and the finite-difference sensitivities of a fit smooth:
all perturbed trajectories see the same step sequence.

Hairer, Norsett, Wanner, Solving Ordinary Differential Equations I, §II.5 and §II.6 (dense output).
"""

from __future__ import annotations

import numpy as np

from . import dop853_table as _tab

_STAGES = _tab.N_STAGES  # 12, plus the first-same-as-last evaluation at t + h
_A, _B, _C = _tab.A, _tab.B, _tab.C
_E3, _E5, _D = _tab.E3, _tab.E5, _tab.D
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
EXPONENT = -1.0 / 8.0  # the error estimator is of order 7
#: The smallest step, relative to max(1, |t|): below, t + h rounds to t.
_ROUND_OFF = 1e-14


class StepFailure(Exception):
    """The step size fell to round-off at time t (a non-finite or ever stiffer right-hand side)."""

    def __init__(self, t: float, x: np.ndarray):
        super().__init__(f"step size too small at t = {t:.6g}")
        self.t, self.x = t, x


def _grow(err: np.ndarray) -> np.ndarray:
    """The step's factor after an accepted step of each error (array arithmetic in both loops:
    Python's pow and numpy's may differ in the last bit)."""
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        return np.where(err == 0, MAX_FACTOR, np.minimum(MAX_FACTOR, SAFETY * err ** EXPONENT))


def _shrink(err: np.ndarray) -> np.ndarray:
    """The step's factor after a rejected step (the smallest for a non-finite error)."""
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        return np.where(np.isfinite(err), np.maximum(MIN_FACTOR, SAFETY * err ** EXPONENT), MIN_FACTOR)


def _weighted(c: np.ndarray, K: np.ndarray) -> np.ndarray:
    """sum_j c_j K_j over the first len(c) stages: products then a sum over the stages, element by
    element, so that each element's arithmetic is the same whatever the batch's width (a BLAS
    product's order depends on it, and DOP853's error estimate, a difference of nearly equal sums,
    feels the last bit)."""
    return np.add.reduce(c[:, None] * K[: len(c)], axis=0)


def _norms(err5, err3, scale) -> np.ndarray:
    """DOP853's error measure per state of the batch (rows), before the factor h."""
    e5 = np.sum((err5 / scale) ** 2, axis=1)
    e3 = np.sum((err3 / scale) ** 2, axis=1)
    denom = e5 + 0.01 * e3
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(denom > 0, e5 / np.sqrt(denom * err5.shape[1]), 0.0)
    return out


def _first_step(f, t0, x0, f0, t_end, rtol, atol) -> float:
    """Hairer's starting step: small where the motion changes fast relative to the tolerance."""
    scale = atol + np.abs(x0) * rtol
    d0 = np.sqrt(np.max(np.mean((x0 / scale) ** 2, axis=-1)))
    d1 = np.sqrt(np.max(np.mean((f0 / scale) ** 2, axis=-1)))
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, t_end - t0)
    f1 = f(t0 + h0, x0 + h0 * f0)
    d2 = np.sqrt(np.max(np.mean(((f1 - f0) / scale) ** 2, axis=-1))) / h0
    # numpy's array power, as `_first_steps` takes it (Python's pow may differ in the last bit)
    h1 = max(1e-6, h0 * 1e-3) if max(d1, d2) <= 1e-15 else float(((0.01 / np.array([max(d1, d2)])) ** (1 / 8))[0])
    return min(100 * h0, h1, t_end - t0)


def dop853(f, x0: np.ndarray, times: np.ndarray, rtol: float, atol: float, on_step=None) -> np.ndarray:
    """Integrate x' = f(t, x) from x0 at times[0]; the states at `times`, shape (T, *x0.shape).

    x0 is one state (d,) or a batch (N, d); f(t, x) takes and returns that shape. on_step(t, x),
    if given, hears every accepted step. Raises StepFailure when no step size keeps the error
    finite and within tolerance.
    """
    times = np.asarray(times, float)
    x = np.array(x0, float)
    if x.ndim not in (1, 2):
        raise ValueError("x0 must be one state (d,) or a batch of states (N, d)")
    out = np.empty((len(times), *x.shape))
    out[0] = x
    t, t_end = float(times[0]), float(times[-1])
    if len(times) == 1 or 0.0 <= t_end - t < _ROUND_OFF * max(1.0, abs(t)):
        # a span of round-off (a time reached by two sums, 2.2 and 2.2000000000000006): no step
        # fits in it, and the state moves by less than its own last digit
        out[:] = x
        return out
    n_flat = x.size
    K = np.empty((16, n_flat))
    fx = f(t, x)
    h = _first_step(f, t, x, fx, t_end, rtol, atol)
    next_out = 1
    while t < t_end:
        if t + h > t_end or t_end - (t + h) < 1e-12 * t_end:
            h = t_end - t
        if h < _ROUND_OFF * max(1.0, abs(t)):
            raise StepFailure(t, x)
        K[0] = fx.ravel()
        xf = x.ravel()
        # h times the stage sums, as `dop853_rows` writes them: a row of a batch with steps of its
        # own does the arithmetic of its run alone
        for s in range(1, _STAGES):
            K[s] = f(t + _C[s] * h, (xf + h * _weighted(_A[s, :s], K)).reshape(x.shape)).ravel()
        x_new = (xf + h * _weighted(_B, K)).reshape(x.shape)
        f_new = f(t + h, x_new)
        K[_STAGES] = f_new.ravel()
        rows = (-1, x.shape[-1])  # one row per state of the batch
        scale = (atol + np.maximum(np.abs(x), np.abs(x_new)) * rtol).reshape(rows)
        err = abs(h) * _norms(_weighted(_E5, K).reshape(rows), _weighted(_E3, K).reshape(rows), scale)
        err_max = np.max(err, keepdims=True) if np.all(np.isfinite(err)) else np.array([np.inf])
        if err_max[0] > 1.0:
            h *= float(_shrink(err_max)[0])
            continue
        # a step sized to end the interval ends it: t + (t_end - t) can fall an ulp short of t_end, and the
        # step of one ulp left after it fails as "too small" (seen re-simulating an optimal plan's node)
        t_new = t_end if h == t_end - t else t + h
        # every requested time inside (t, t_new]: the dense output of Hairer's DOP853
        last = int(np.searchsorted(times, t_new, side="right")) if t_new < t_end else len(times)
        if last > next_out:
            out[next_out:last] = _dense(f, t, h, xf, x_new, K, times[next_out:last])
            next_out = last
        t, x, fx = t_new, x_new, f_new
        h *= float(_grow(err_max)[0])
        if on_step is not None:
            on_step(t, x)
    return out


def _dense(f, t, h, xf, x_new, K, when) -> np.ndarray:
    """The 7th-order interpolant over the step (t, t + h], at the times `when` (k,): (k, N, d)."""
    shape = x_new.shape
    for s in range(13, 16):
        K[s] = f(t + _C[s] * h, (xf + h * _weighted(_A[s, :s], K)).reshape(shape)).ravel()
    dx = x_new.ravel() - xf
    F = np.empty((7, xf.size))
    F[0] = dx
    F[1] = h * K[0] - dx
    F[2] = 2 * dx - h * (K[12] + K[0])
    F[3:] = h * np.array([_weighted(row, K) for row in _D])
    # Hairer's nested form s (F0 + (1 - s)(F1 + s (F2 + (1 - s)(F3 + ...)))) as weights: the
    # products s, s(1 - s), s^2 (1 - s), ... of each output time, then one product with F
    s = (when - t) / h
    W = np.empty((len(when), 7))
    W[:, 0] = s
    for i in range(1, 7):
        W[:, i] = W[:, i - 1] * ((1 - s) if i % 2 else s)
    return (W @ F + xf).reshape(len(when), *shape)


def dop853_rows(f, x0: np.ndarray, times: np.ndarray, rtol: float, atol: float, on_step=None) -> np.ndarray:
    """`dop853` for a batch of states (N, d) whose rows keep steps of their own: each row's step
    sizes, rejections and dense output are those of its integration alone, so that a batch gives
    every case the numbers its own run gives (to round-off); the calls are still one per stage
    for all rows. f(t, x) takes the rows' times (N,) and states (N, d). Finished rows stand still
    (a zero step) until the last ends. Returns (T, N, d)."""
    times = np.asarray(times, float)
    x = np.array(x0, float)
    if x.ndim != 2:
        raise ValueError("x0 must be a batch of states (N, d)")
    N = len(x)
    out = np.empty((len(times), *x.shape))
    out[0] = x
    t0, t_end = float(times[0]), float(times[-1])
    if len(times) == 1 or 0.0 <= t_end - t0 < _ROUND_OFF * max(1.0, abs(t0)):  # as `dop853`'s
        out[:] = x
        return out
    t = np.full(N, t0)
    fx = f(t, x)
    h = _first_steps(f, t, x, fx, t_end, rtol, atol)
    next_out = np.ones(N, int)
    active = np.ones(N, bool)
    N, d = x.shape
    K = np.empty((16, N * d))
    Ks = K.reshape(16, N, d)  # the same memory, by row
    while np.any(active):
        h = np.where((t + h > t_end) | (t_end - (t + h) < 1e-12 * t_end), t_end - t, h)
        h[~active] = 0.0
        small = active & (h < _ROUND_OFF * np.maximum(1.0, np.abs(t)))
        if np.any(small):
            i = int(np.argmax(small))
            raise StepFailure(float(t[i]), x[i])
        hc = h[:, None]
        Ks[0] = fx
        for s in range(1, _STAGES):
            Ks[s] = f(t + _C[s] * h, x + hc * _weighted(_A[s, :s], K).reshape(N, d))
        x_new = x + hc * _weighted(_B, K).reshape(N, d)
        f_new = f(t + h, x_new)
        Ks[_STAGES] = f_new
        scale = atol + np.maximum(np.abs(x), np.abs(x_new)) * rtol
        with np.errstate(invalid="ignore", over="ignore"):
            err = np.abs(h) * _norms(_weighted(_E5, K).reshape(N, d), _weighted(_E3, K).reshape(N, d), scale)
        finite = np.isfinite(err)
        accept = active & finite & (err <= 1.0)
        grow, shrink = _grow(err), _shrink(err)
        t_new = np.where(h == t_end - t, t_end, t + h)  # the end exactly, as in `dop853`
        last = np.where(t_new < t_end, np.searchsorted(times, t_new, side="right"), len(times))
        need = accept & (last > next_out)
        if np.any(need):  # every requested time inside (t, t_new] of the rows that reach one
            rows = np.flatnonzero(need)
            counts = last[rows] - next_out[rows]
            row_of = np.repeat(rows, counts)
            when = np.concatenate([np.arange(next_out[i], last[i]) for i in rows])
            out[when, row_of] = _dense_rows(f, t, h, x, x_new, K, Ks, row_of, times[when])
            next_out[rows] = last[rows]
        t = np.where(accept, t_new, t)
        x = np.where(accept[:, None], x_new, x)
        fx = np.where(accept[:, None], f_new, fx)
        with np.errstate(invalid="ignore"):
            h = np.where(accept, h * grow, np.where(active, h * shrink, h))
        active &= ~(accept & (t_new >= t_end))
        if on_step is not None and np.any(accept):
            on_step(t, x)
    return out


def _first_steps(f, t0: np.ndarray, x0, f0, t_end: float, rtol: float, atol: float) -> np.ndarray:
    """`_first_step` of each row (Hairer's starting step, per state)."""
    scale = atol + np.abs(x0) * rtol
    d0 = np.sqrt(np.mean((x0 / scale) ** 2, axis=-1))
    d1 = np.sqrt(np.mean((f0 / scale) ** 2, axis=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / d1)
    h0 = np.minimum(h0, t_end - t0)
    f1 = f(t0 + h0, x0 + h0[:, None] * f0)
    d2 = np.sqrt(np.mean(((f1 - f0) / scale) ** 2, axis=-1)) / h0
    top = np.maximum(d1, d2)
    with np.errstate(divide="ignore"):
        h1 = np.where(top <= 1e-15, np.maximum(1e-6, h0 * 1e-3), (0.01 / top) ** (1 / 8))
    return np.minimum(np.minimum(100 * h0, h1), t_end - t0)


def _dense_rows(f, t, h, x, x_new, K, Ks, row_of, when) -> np.ndarray:
    """`_dense` for rows each at its own step: the interpolant of row row_of[m] at when[m], (M, d)."""
    hc = h[:, None]
    for s in range(13, 16):
        Ks[s] = f(t + _C[s] * h, x + hc * _weighted(_A[s, :s], K).reshape(x.shape))
    dx = x_new - x
    F = np.empty((7, *x.shape))
    F[0] = dx
    F[1] = hc * Ks[0] - dx
    F[2] = 2 * dx - hc * (Ks[12] + Ks[0])
    F[3:] = hc * np.array([_weighted(row, K) for row in _D]).reshape(4, *x.shape)
    s = (when - t[row_of]) / h[row_of]
    W = np.empty((len(when), 7))
    W[:, 0] = s
    for i in range(1, 7):
        W[:, i] = W[:, i - 1] * ((1 - s) if i % 2 else s)
    return np.einsum("mj,jmd->md", W, F[:, row_of]) + x[row_of]
