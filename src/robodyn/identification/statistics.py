"""Residual statistics of identification fits: per-joint RMS, the torque scale of relative
errors, and the variance inflation of correlated residuals."""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def rms(x: Array) -> Array:
    """Per-joint RMS of x (N, n)."""
    return np.sqrt(np.mean(x**2, axis=0))


def torque_scale(tau: Array) -> Array:
    """Per-joint RMS of the torques tau (N, n), floored at 1e-12 N m: the scale of relative errors."""
    return np.maximum(rms(tau), 1e-12)


def correlation_inflation(residual: Array, t: Array, max_lag: int = 100) -> float:
    """Variance factor 1 + 2 sum_k (1 - k/(K+1)) rho_k of the residuals' autocorrelation (Bartlett
    window, K = max_lag), averaged over joints: filtered, densely sampled data have correlated
    errors, and the i.i.d. formula would understate the parameter variances by this factor."""
    dt = np.diff(t)
    breaks = np.flatnonzero(dt > 1.5 * np.median(dt)) if len(dt) else np.array([], int)
    segments = np.split(residual, breaks + 1)
    K = min(max_lag, min(len(seg) for seg in segments) // 4)
    if K < 1:
        return 1.0
    acf = np.zeros((K + 1, residual.shape[1]))
    for seg in segments:
        x = seg - seg.mean(axis=0)
        m = 1 << int(np.ceil(np.log2(2 * len(x))))
        f = np.fft.rfft(x, m, axis=0)
        acf += np.fft.irfft(f * np.conj(f), m, axis=0)[: K + 1]
    rho = acf[1:] / np.maximum(acf[0], 1e-300)
    window = (1.0 - np.arange(1, K + 1) / (K + 1))[:, None]
    return float(max(1.0, np.mean(1.0 + 2.0 * np.sum(window * rho, axis=0))))
