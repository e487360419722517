"""Model selection for kinematic calibration, from the calibration (training) data only.

A full error model fitted to few, noisy poses overfits: parameters the poses excite weakly soak
up noise and unmodelled errors (backlash, elasticity) and predict new poses worse than a smaller
model. The candidates here are nested error models:

    k = 0        base and tool only (the registered nominal robot)
    k = 1, 2 ... plus the first k joint parameters in excitation order

Excitation order: a column-pivoted QR factorisation of the identification Jacobian (columns in
comparable units, see ErrorModel.column_scale, base and tool columns projected out first), so
each next parameter is the one whose effect, independent of those before it, is largest; the
weakly identifiable ones come last. Every candidate is fitted to all training measurements
(nonlinear least squares) and scored by

- training error: RMS over measurements of the residual norm |r_k| (m; for pose data the
  orientation residual is scaled by the orientation weight);
- K-fold cross-validated error: the same RMS on each fold predicted by the candidate refitted
  to the other folds. The refit is one Gauss-Newton step from the candidate's fit to all data,
  exact for a linear model and within (parameter error)^2 of the nonlinear refit;
- BIC = n log(RSS / n) + p log(n) over the n scalar equations and p parameters.

Rules: "cv" (default) takes the candidate of smallest CV error; "cv-1se" the smallest candidate
whose CV error is within one standard error of that (the one-standard-error rule, Hastie,
Tibshirani and Friedman, ESL 7.10; sparser, but on well-excited data it drops parameters whose
effect is just below the noise); "bic" the smallest BIC; "none" the full model.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg

from ..errors import DataError

Array = np.ndarray

RULES = ("cv", "cv-1se", "bic", "none")
"""The `selection=` rules of calibrate: smallest CV error, one-standard-error rule, BIC, or the full model."""


@dataclass(frozen=True)
class Candidate:
    """One nested error model: its estimated parameters and its scores (errors in m)."""

    names: tuple[str, ...]  # estimated parameters (base and tool included)
    added: str | None  # the joint parameter added to the previous candidate
    training_rms: float
    cv_rms: float
    cv_se: float  # standard error of cv_rms
    bic: float

    @property
    def n_parameters(self) -> int:
        return len(self.names)

    def to_dict(self) -> dict:
        """This candidate's size, added parameter, training and cross-validated RMS (m) and BIC."""
        return {"parameters": self.n_parameters, "added": self.added, "training_rms_m": self.training_rms,
                "cv_rms_m": self.cv_rms, "cv_se_m": self.cv_se, "bic": self.bic}


@dataclass(frozen=True)
class ModelSelection:
    """The candidates, the rule and the one it chose; `dropped`: parameters left at nominal."""

    rule: str
    folds: int
    candidates: tuple[Candidate, ...]
    selected: int  # index into candidates
    dropped: tuple[str, ...]

    @property
    def chosen(self) -> Candidate:
        return self.candidates[self.selected]

    def explanation(self) -> str:
        """One sentence: the rule, how many parameters were kept and why, and the CV errors (mm)."""
        c, full = self.chosen, self.candidates[-1]
        why = {"cv-1se": "the smallest model whose cross-validated error is within one standard error of the best",
               "cv": "the smallest cross-validated error", "bic": "the smallest BIC",
               "none": "the full model (no selection)"}[self.rule]
        return (f"model selection ({self.rule}, {self.folds}-fold cross-validation on the calibration data): "
                f"{c.n_parameters} of {full.n_parameters} parameters kept, {why}; CV error "
                f"{1e3 * c.cv_rms:.4f} mm against {1e3 * full.cv_rms:.4f} mm for the full model")

    def rows(self) -> list[list[str]]:
        """[parameters, added, training mm, CV mm, CV se mm, BIC, selected] per candidate, formatted."""
        return [[str(c.n_parameters), c.added or "(base and tool)", f"{1e3 * c.training_rms:.4f}",
                 f"{1e3 * c.cv_rms:.4f}", f"{1e3 * c.cv_se:.4f}", f"{c.bic:.1f}", "<-" if k == self.selected else ""]
                for k, c in enumerate(self.candidates)]

    HEADERS = ("parameters", "added", "training RMS mm", "CV RMS mm", "CV se mm", "BIC", "selected")

    def to_dict(self) -> dict:
        """The rule, the selected and dropped parameters and every candidate, as JSON-ready values."""
        return {"rule": self.rule, "folds": self.folds, "selected_parameters": self.chosen.n_parameters,
                "selected": list(self.chosen.names), "dropped": list(self.dropped),
                "explanation": self.explanation(), "candidates": [c.to_dict() for c in self.candidates]}

    def plot(self, path: str | os.PathLike) -> Path:
        """Training and cross-validated error against the parameter count (PNG, atomic)."""
        from .._plots import pyplot, save_png

        k = np.array([c.n_parameters for c in self.candidates])
        tr = 1e3 * np.array([c.training_rms for c in self.candidates])
        cv = 1e3 * np.array([c.cv_rms for c in self.candidates])
        se = 1e3 * np.array([c.cv_se for c in self.candidates])
        fig, ax = pyplot().subplots(figsize=(6.0, 3.4))
        ax.plot(k, tr, "o-", ms=3, label="training")
        ax.errorbar(k, cv, yerr=se, fmt="s-", ms=3, capsize=2, label=f"{self.folds}-fold cross-validated")
        ax.axvline(self.chosen.n_parameters, color="k", ls="--", lw=1.0, label=f"selected ({self.rule})")
        ax.set_xlabel("estimated parameters", fontsize=8)
        ax.set_ylabel("RMS error (mm)", fontsize=8)
        ax.set_yscale("log")
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
        ax.set_title("calibration model selection", fontsize=9)
        fig.tight_layout()
        return save_png(fig, path)


def excitation_order(J: Array, scale: Array, always: Array) -> Array:
    """Column indices of J (n_eq, p) not in `always` (mask), most independently excited first.

    scale (p,): unit factors making columns comparable; the `always` columns are projected out.
    """
    Js = J * scale
    rest = np.flatnonzero(~always)
    A = Js[:, rest]
    if always.any():
        Q = np.linalg.qr(Js[:, always])[0]
        A = A - Q @ (Q.T @ A)
    _, _, piv = scipy.linalg.qr(A, mode="economic", pivoting=True)
    return rest[piv]


def _folds(n: int, k: int, seed: int) -> Array:
    """Fold number (0..k-1) of each of n measurements, shuffled with `seed`."""
    perm = np.random.default_rng(seed).permutation(n)
    out = np.empty(n, dtype=int)
    out[perm] = np.arange(n) % k
    return out


def cv_error(r: Array, J: Array, folds: Array, d: int) -> tuple[float, float]:
    """(RMS, its standard error) of the K-fold predicted residual norms (m).

    r (n d,) residuals and J (n d, p) Jacobian at a fit to all n measurements; folds (n,) fold
    numbers. Each fold is predicted after one Gauss-Newton step on the other folds.
    """
    n = len(folds)
    rb, Jb = r.reshape(n, d), J.reshape(n, d, -1)
    e2 = np.empty(n)
    for f in np.unique(folds):
        tr, te = folds != f, folds == f
        A = Jb[tr].reshape(-1, J.shape[1])
        step = np.linalg.lstsq(A, -rb[tr].reshape(-1), rcond=None)[0] if J.shape[1] else np.zeros(0)
        pred = rb[te] + Jb[te] @ step
        e2[te] = np.sum(pred**2, axis=1)
    mse = float(np.mean(e2))
    rmse = np.sqrt(mse)
    se = float(np.std(e2, ddof=1) / np.sqrt(n) / (2 * max(rmse, 1e-300)))
    return float(rmse), se


def choose(candidates: list[Candidate], rule: str) -> int:
    """Index of the candidate `rule` picks (see the module docstring)."""
    if rule == "none":
        return len(candidates) - 1
    if rule == "bic":
        return int(np.argmin([c.bic for c in candidates]))
    cv = np.array([c.cv_rms for c in candidates])
    best = int(np.argmin(cv))
    if rule == "cv":
        return best
    return int(np.flatnonzero(cv <= cv[best] + candidates[best].cv_se)[0])


def check_rule(rule: str, folds: int) -> None:
    if rule not in RULES:
        raise DataError(f"selection must be one of {', '.join(RULES)}, got {rule!r}")
    if int(folds) != folds or folds < 2:
        raise DataError(f"folds must be an integer >= 2, got {folds!r}")


def select_model(fit: Callable[[Array, Array | None], tuple[Array, Array, Array]], names: tuple[str, ...], order: Array,
                 always: Array, n: int, d: int, rule: str = "cv",
                 folds: int = 5, seed: int = 0) -> tuple[ModelSelection, Array]:
    """Fit and score the nested candidates; (the selection, parameter indices of the chosen one).

    fit(indices, x0 or None) -> (x, residuals (n d,), Jacobian (n d, len(indices))): a least-squares
    fit over the parameters `indices` (others at their reference). names: all parameter names;
    order: joint parameter indices in excitation order; always: indices always estimated
    (base and tool); n measurements of d residuals each.
    """
    check_rule(rule, folds)
    k_folds = int(min(folds, n))
    fold_of = _folds(n, k_folds, seed)
    candidates, index_sets = [], []
    x_prev = None
    for k in range(len(order) + 1):
        idx = np.concatenate([always, order[:k]]).astype(int)
        perm = np.argsort(idx)
        idx = idx[perm]
        x0 = None
        if x_prev is not None:
            x0 = np.zeros(len(idx))
            pos = {j: t for t, j in enumerate(idx)}
            for j, v in x_prev.items():
                x0[pos[j]] = v
        x, r, J = fit(idx, x0)
        x_prev = dict(zip(idx.tolist(), x))
        rss = float(r @ r)
        m_eq = r.size
        cv, se = cv_error(r, J, fold_of, d)
        bic = m_eq * np.log(max(rss, 1e-300) / m_eq) + len(idx) * np.log(m_eq)
        train = float(np.sqrt(rss / n))
        candidates.append(Candidate(tuple(names[j] for j in idx), names[order[k - 1]] if k else None, train, cv, se,
                                    float(bic)))
        index_sets.append(idx)
    chosen = choose(candidates, rule)
    keep = set(index_sets[chosen].tolist())
    dropped = tuple(names[j] for j in sorted(order.tolist()) if j not in keep)
    return ModelSelection(rule, k_folds, tuple(candidates), chosen, dropped), index_sets[chosen]
