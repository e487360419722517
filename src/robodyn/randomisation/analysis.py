"""What matters: sensitivity of a sweep's metric to each parameter, and success against each.

- Spearman rank correlation per parameter (scipy.stats.spearmanr), with its p-value; worlds
  whose metric is inf (diverged) rank above all others, errors are left out; in a Saltelli
  design only the independent rows (A and B) count.
- First-order and total Sobol indices from a Saltelli design (spec design = "saltelli"): with
  blocks (A, B, AB_1..AB_d) per base sample, S_i = mean((f_B - mean f) (f_ABi - f_A)) / V
  (Saltelli 2010, centred) and ST_i = mean((f_A - f_ABi)^2) / (2 V) (Jansen 1999), V the
  variance of f over A and B;
  95 % intervals by bootstrap over blocks. Only whole blocks with finite metrics are used.
- Success rate in quantile bins of each parameter, with Wilson intervals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from .sweep import SweepResult, wilson_interval

Array = np.ndarray


@dataclass
class Sensitivity:
    parameter: str
    spearman: float
    p_value: float
    sobol: float = np.nan  # first order
    sobol_low: float = np.nan
    sobol_high: float = np.nan
    total: float = np.nan
    total_low: float = np.nan
    total_high: float = np.nan


def _ranked_metric(result: SweepResult) -> tuple[Array, Array]:
    """(metric with inf replaced above every finite value, mask of usable worlds)."""
    m = result.metric.copy()
    ok = ~result.failed & ~np.isnan(m)
    finite = m[ok & np.isfinite(m)]
    top = (finite.max() if finite.size else 0.0) + 1.0
    m[np.isposinf(m)] = top * 10
    return m, ok


def spearman(result: SweepResult) -> list[Sensitivity]:
    """Rank correlation of the metric with each parameter, strongest first (in a Saltelli design
    over the independent A and B rows only)."""
    m, ok = _ranked_metric(result)
    if result.meta.get("design") == "saltelli":
        ok &= result.columns["index"].astype(int) % (len(result.parameters) + 2) < 2
    out = []
    for name in result.parameters:
        x = result.columns[name].astype(float)
        if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(m[ok]) == 0:
            out.append(Sensitivity(name, np.nan, np.nan))
            continue
        rho, p = stats.spearmanr(x[ok], m[ok])
        out.append(Sensitivity(name, float(rho), float(p)))
    return sorted(out, key=lambda s: -abs(s.spearman) if np.isfinite(s.spearman) else 0.0)


def sobol_blocks(result: SweepResult) -> tuple[Array, Array, Array]:
    """(f_A (K,), f_B (K,), f_AB (K, d)) of the whole Saltelli blocks with finite metrics."""
    d = len(result.parameters)
    block = d + 2
    idx = result.columns["index"].astype(int)
    m = np.full(result.meta["n"], np.nan)
    ok = ~result.failed
    m[idx[ok]] = result.metric[ok]
    K = len(m) // block
    f = m[: K * block].reshape(K, block)
    keep = np.all(np.isfinite(f), axis=1)
    f = f[keep]
    return f[:, 0], f[:, 1], f[:, 2:]


def sobol_indices(fA: Array, fB: Array, fAB: Array, seed: int | np.random.Generator | None = 0,
                  bootstrap: int = 500, *, rng: np.random.Generator | int | None = None
                  ) -> tuple[Array, Array, Array, Array]:
    """(S (d,), S interval (2, d), ST (d,), ST interval (2, d)) from Saltelli blocks; the bootstrap
    resamples blocks with `seed` (an int or a numpy Generator; rng= is its deprecated name)."""
    from .._inputs import generator

    rng = generator(seed, "sobol_indices", rng, default=0)
    def estimate(a, b, ab):
        both = np.concatenate([a, b])
        V, mean = np.var(both), np.mean(both)
        if V == 0:
            return np.full(ab.shape[1], np.nan), np.full(ab.shape[1], np.nan)
        S = np.mean((b[:, None] - mean) * (ab - a[:, None]), axis=0) / V
        ST = 0.5 * np.mean((a[:, None] - ab) ** 2, axis=0) / V
        return S, ST

    S, ST = estimate(fA, fB, fAB)
    K = len(fA)
    draws = [estimate(fA[k], fB[k], fAB[k]) for k in (rng.integers(0, K, K) for _ in range(bootstrap))]
    Sb, STb = np.array([x[0] for x in draws]), np.array([x[1] for x in draws])
    return S, np.nanpercentile(Sb, [2.5, 97.5], axis=0), ST, np.nanpercentile(STb, [2.5, 97.5], axis=0)


def sensitivity(result: SweepResult, seed: int | np.random.Generator | None = 0) -> list[Sensitivity]:
    """Spearman for every design, and Sobol indices with intervals (bootstrap `seed`) for a Saltelli
    design of at least 8 whole blocks; strongest (by Sobol total, else |Spearman|) first."""
    rows = {s.parameter: s for s in spearman(result)}
    if result.meta.get("design") == "saltelli":
        fA, fB, fAB = sobol_blocks(result)
        if len(fA) >= 8:
            S, Sci, ST, STci = sobol_indices(fA, fB, fAB, seed)
            for j, name in enumerate(result.parameters):
                r = rows[name]
                r.sobol, r.sobol_low, r.sobol_high = S[j], Sci[0, j], Sci[1, j]
                r.total, r.total_low, r.total_high = ST[j], STci[0, j], STci[1, j]
            return sorted(rows.values(), key=lambda s: -s.total if np.isfinite(s.total) else 0.0)
    return list(rows.values())


@dataclass
class Bin:
    low: float
    high: float
    n: int
    rate: float
    ci_low: float
    ci_high: float


def success_by_parameter(result: SweepResult, name: str, bins: int = 5) -> list[Bin]:
    """Success rate (Wilson interval) in `bins` quantile bins of parameter `name` (fewer for a
    parameter with fewer distinct values: one bin per value)."""
    x = result.columns[name].astype(float)
    s = result.success
    values = np.unique(x)
    if len(values) <= bins:
        groups = [(v, v, x == v) for v in values]
    else:
        edges = np.unique(np.quantile(x, np.linspace(0, 1, bins + 1)))
        which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
        groups = [(edges[k], edges[k + 1], which == k) for k in range(len(edges) - 1)]
    out = []
    for lo, hi, mask in groups:
        n, k = int(mask.sum()), int(s[mask].sum())
        cl, ch = wilson_interval(k, n)
        out.append(Bin(float(lo), float(hi), n, k / n if n else np.nan, cl, ch))
    return out
