"""Choices made by cross-validation on the training samples: the friction model of each joint
and the strength of the pull toward the CAD prior.

Folds are `folds` contiguous stretches of time (neighbouring samples are correlated, so random
folds would leak). The regression over every candidate column (the base parameters with
viscous, Coulomb and offset friction, plus every extra friction feature of every joint, see
:mod:`.friction`) is accumulated once per fold and joint as normal equations; each candidate
is then a small solve. The score is the cross-validated relative torque error, the sum over
joints of the held-out fold residuals divided by each joint's torque power.

Rules:
- friction, joint by joint (the others as chosen so far, one sweep in joint order): the
  candidate of smallest cross-validated error of that joint's torques; a model beyond viscous +
  Coulomb must lower it by more than `MARGIN` (1 %) to be chosen;
- strength, with the chosen friction: the value on STRENGTHS of smallest total error, the
  penalty being that of :class:`~.estimators.Regularized` (strength * mean diag(W^T W) *
  |phi_b - prior_b|^2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import DataError
from ..model.model import Model
from .base import BaseParameters
from .estimators import _prior_vector
from .friction import CANDIDATES, FEATURES, models_of
from .preprocess import Samples
from .regression import regressor

Array = np.ndarray

STRENGTHS = (0.0, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)
MARGIN = 0.01


@dataclass
class Choices:
    """What cross-validation chose, and the scores behind it (relative CV torque errors)."""

    folds: int
    friction: dict[str, str]  # joint -> candidate name
    friction_scores: dict[str, dict[str, float]]  # joint -> candidate -> CV relative RMS error of that joint
    strength: float
    strength_scores: dict[float, float]  # strength -> CV relative RMS error over all joints
    cutoff: dict = field(default_factory=dict)  # how the filter cut-off was chosen (prepare's info)

    def to_dict(self) -> dict:
        return {"folds": self.folds, "rule": RULE,
                "friction": {j: {"chosen": self.friction[j], "cv_relative_error": self.friction_scores[j]}
                             for j in self.friction},
                "strength": {"chosen": self.strength,
                             "cv_relative_error": {f"{s:g}": e for s, e in self.strength_scores.items()}},
                "cutoff": self.cutoff}

    def markdown(self) -> list[str]:
        from ..info import markdown_table

        names = list(CANDIDATES)
        rows = [[j, self.friction[j]] + [f"{100 * self.friction_scores[j][c]:.3f}" for c in names]
                for j in self.friction]
        lines = [f"Chosen by {self.folds}-fold cross-validation on the fitted samples (contiguous folds in time). "
                 + RULE, "", "### Friction per joint (CV relative torque error %)", "",
                 markdown_table(["joint", "chosen"] + names, rows), "",
                 f"### Regularisation toward the CAD prior: strength {self.strength:g}", "",
                 markdown_table(["strength", "CV relative error %"],
                                [[f"{s:g}", f"{100 * e:.4f}"] for s, e in self.strength_scores.items()])]
        if self.cutoff:
            lines += ["", "### Filter cut-off", "", "```", str(self.cutoff), "```"]
        return lines


RULE = (f"Friction: per joint, the candidate of smallest CV error of its torques; beyond viscous + Coulomb only "
        f"when it lowers that error by more than {MARGIN:.0%}. Strength: the smallest total CV error over "
        f"{', '.join(f'{s:g}' for s in STRENGTHS)}.")


class _FoldSums:
    """Per fold and joint normal equations over the candidate columns: G (K, n, P, P), b (K, n, P), yy (K, n)."""

    def __init__(self, model: Model, base: BaseParameters, samples: Samples, folds: int, chunk: int = 5000):
        n, P = model.nv, base.count
        self.G, self.b = np.zeros((folds, n, P, P)), np.zeros((folds, n, P))
        self.yy = np.zeros((folds, n))
        t = samples.t
        fold = np.minimum((folds * (t - t[0]) / max(t[-1] - t[0], 1e-300)).astype(int), folds - 1)
        w = np.ones_like(samples.tau) if samples.weights is None else samples.weights
        for s in range(0, len(samples), chunk):
            e = min(len(samples), s + chunk)
            W = base.base_regressor(regressor(model, base, samples.q[s:e], samples.v[s:e], samples.a[s:e],
                                              None if samples.coulomb is None else samples.coulomb[s:e],
                                              {k: f[s:e] for k, f in samples.features.items()}))
            W = W * w[s:e, :, None]
            y = samples.tau[s:e] * w[s:e]
            for k in range(folds):
                m = fold[s:e] == k
                self.G[k] += np.einsum("sjp,sjq->jpq", W[m], W[m])
                self.b[k] += np.einsum("sjp,sj->jp", W[m], y[m])
                self.yy[k] += np.sum(y[m] ** 2, axis=0)
        self.power = np.maximum(self.yy.sum(axis=0), 1e-300)  # per joint

    def errors(self, cols: Array, strength: float, prior: Array) -> Array:
        """Held-out residual sums per joint (n,) over all folds, fitting `cols` with the penalty."""
        ix = np.ix_(cols, cols)
        G_all, b_all = self.G.sum(axis=1)[(slice(None),) + ix], self.b.sum(axis=1)[:, cols]
        out = np.zeros(self.G.shape[1])
        for k in range(len(self.G)):
            G = G_all.sum(axis=0) - G_all[k]
            b = b_all.sum(axis=0) - b_all[k]
            mu = strength * np.mean(np.diag(G))
            x = np.linalg.lstsq(G + mu * np.eye(len(cols)), b + mu * prior[cols], rcond=None)[0]
            Gk, bk = self.G[k][(slice(None),) + ix], self.b[k][:, cols]
            out += np.maximum(self.yy[k] - 2 * bk @ x + np.einsum("p,jpq,q->j", x, Gk, x), 0.0)
        return out


def choose(model: Model, base: BaseParameters, samples: Samples, folds: int = 5,
           strengths: tuple[float, ...] = STRENGTHS) -> tuple[Choices, BaseParameters]:
    """Cross-validated friction per joint and prior strength (see the module docstring); returns
    the choices and the base parameters with the chosen friction columns.

    samples must carry every friction feature (prepare(..., features=tuple(FEATURES))).
    """
    missing = [k for k in FEATURES if k not in samples.features]
    if missing:
        raise DataError(f"samples lack the friction features {missing}: prepare them with features=tuple(FEATURES)")
    if not base.options.get("friction"):
        raise DataError("friction model selection needs base parameters with friction columns (friction=True)")
    if folds < 2 or len(samples) < 10 * folds:
        raise DataError(f"cross-validation needs folds >= 2 and at least 10 samples per fold, got folds={folds} "
                        f"with {len(samples)} samples")
    joints = model.joint_names
    every = [(j, k) for j in range(model.nv) for k in FEATURES]
    full = base.with_extra(every, joints)
    sums = _FoldSums(model, full, samples, folds)
    prior = full.from_standard(_prior_vector(model, full, None))
    r = full.count - len(every)  # standard base parameters come first, then the extra columns
    column = {pair: r + c for c, pair in enumerate(every)}  # base-parameter index of each extra column

    def columns(choice: dict[str, str]) -> Array:
        extra = [column[(joints.index(j), k)] for j, k in models_of(choice)]
        return np.concatenate([np.arange(r), np.array(extra, dtype=int)])

    choice = {j: "viscous-coulomb" for j in joints}
    scores: dict[str, dict[str, float]] = {}
    for jn, j in enumerate(joints):
        scores[j] = {}
        for name in CANDIDATES:
            err = sums.errors(columns({**choice, j: name}), 0.0, prior)
            scores[j][name] = float(np.sqrt(err[jn] / sums.power[jn]))
        best = min(scores[j], key=scores[j].get)
        if scores[j][best] < (1.0 - MARGIN) * scores[j]["viscous-coulomb"]:
            choice[j] = best
    cols = columns(choice)
    strength_scores = {float(s): float(np.sqrt(np.mean(sums.errors(cols, s, prior) / sums.power)))
                       for s in strengths}
    strength = min(strength_scores, key=strength_scores.get)
    chosen = base.with_extra([(joints.index(j), k) for j, k in models_of(choice)], joints)
    cutoff = {k: samples.info[k] for k in ("cutoff", "cutoff_rule") if k in samples.info}
    return Choices(folds, choice, scores, strength, strength_scores, cutoff), chosen
