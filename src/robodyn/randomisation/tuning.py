"""Robust tuning: controller gains that maximise the success rate over a randomised family
(optuna's TPE sampler), against gains tuned on the nominal world alone, both tested on held-out
"real" worlds drawn outside the family (every spread widened, another seed) and/or run with the
other contact model (tuned with soft contact, tested with rigid contact: `holdout_rigid=True`).

    result = tune(load_spec("spec.toml"), "panda-tracking", trials=40, train=64, holdout=200)
    print(result.summary())      # the transfer gap table

Objectives (both maximised, the same training worlds for every trial):
- robust: success rate over the training worlds - 0.01 mean(min(metric / threshold, 10));
- nominal: -metric of the nominal world (the tightest tracking there).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._files import atomic_write_text
from ..info import markdown_table
from .family import Family
from .sampling import world_seed
from .scenarios import Scenario, get_scenario
from .spec import Spec, SpecError
from .sweep import wilson_interval


def _optuna():
    try:
        import optuna
    except ImportError:
        raise SpecError("robust tuning needs optuna: pip install 'robodyn[sweep]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def evaluate(family: Family, indices, gains: dict, rigid: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(metric (n,), success (n,)) of worlds `indices` under `gains` (a world that raises fails)."""
    metric, success = [], []
    for i in indices:
        world = family.world(int(i))
        if rigid:
            world = replace(world, rigid=True)
        try:
            out = family.scenario.run(world, gains)
            metric.append(out.metric)
            success.append(out.success)
        except Exception:  # a world that raises counts as a failure of these gains
            metric.append(math.nan)
            success.append(False)
    return np.array(metric, dtype=float), np.array(success, dtype=bool)


def _threshold(scenario: Scenario) -> float:
    return float(getattr(scenario, "threshold", 1.0))


@dataclass
class Row:
    tuned_on: str
    gains: dict
    success_tuned: float  # on what it was tuned on (the training worlds, or the nominal world)
    success_holdout: float
    holdout_low: float
    holdout_high: float
    success_train: float = math.nan  # on the training family (for the nominal gains too)

    @property
    def gap(self) -> float:
        """Transfer gap: success where tuned minus success on the held-out worlds."""
        return self.success_tuned - self.success_holdout


@dataclass
class TuningResult:
    scenario: str
    rows: list[Row]
    trials: int
    train: int
    holdout: int
    holdout_kind: str
    history: dict = field(default_factory=dict)  # tuned_on -> [(gains, objective)]

    def table(self) -> str:
        return markdown_table(
            ["tuned on", "gains", "success where tuned", "success on training family", "success held out (95 %)",
             "transfer gap"],
            [[r.tuned_on, ", ".join(f"{k} {v:.3g}" for k, v in r.gains.items()), f"{100 * r.success_tuned:.1f} %",
              f"{100 * r.success_train:.1f} %",
              f"{100 * r.success_holdout:.1f} % ({100 * r.holdout_low:.0f} - {100 * r.holdout_high:.0f})",
              f"{100 * r.gap:+.1f} pts"] for r in self.rows])

    def summary(self) -> str:
        return (f"robust tuning on {self.scenario}: {self.trials} optuna trials per objective, {self.train} training "
                f"worlds, {self.holdout} held-out worlds ({self.holdout_kind})\n\n{self.table()}")

    def write(self, out_dir) -> list[Path]:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        data = {"scenario": self.scenario, "trials": self.trials, "train": self.train, "holdout": self.holdout,
                "holdout_kind": self.holdout_kind,
                "rows": [{**r.__dict__, "gap": r.gap} for r in self.rows], "history": self.history}
        return [atomic_write_text(out / "tuning.json", json.dumps(data, indent=1)),
                atomic_write_text(out / "tuning.md", f"# Robust tuning\n\n{self.summary()}\n")]


def _study(objective, space: dict, trials: int, seed: int, start: dict):
    optuna = _optuna()
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=seed))
    study.enqueue_trial({k: v for k, v in start.items() if k in space})

    def run(trial):
        gains = {k: trial.suggest_float(k, lo, hi, log=log) for k, (lo, hi, log) in space.items()}
        return objective(gains)

    study.optimize(run, n_trials=trials)
    history = [({k: float(v) for k, v in t.params.items()}, float(t.value)) for t in study.trials]
    return {k: float(v) for k, v in study.best_params.items()}, history


def tune(spec: Spec, scenario: Scenario | str, *, trials: int = 30, train: int = 32, holdout: int = 100,
         widen: float = 1.5, holdout_spec: Spec | None = None, holdout_rigid: bool = False,
         seed: int = 0) -> TuningResult:
    """Tune the scenario's `tunable` gains robustly and on the nominal world; compare on held-out worlds.

    Held out: `holdout_spec` if given, else the spec widened `widen` x with another seed (widen=1:
    the same family, other worlds); with `holdout_rigid` those worlds run rigid contact
    (robodyn.RigidContact) where the training ran the scenario's soft contact, and the spec may
    randomise contact.restitution.
    """
    scenario = get_scenario(scenario)
    if not scenario.tunable:
        raise SpecError(f"scenario {scenario.name!r} has no tunable controller gains")
    family = Family(spec, scenario)
    held = Family(holdout_spec or spec.widened(widen), scenario, rigid=holdout_rigid)
    thr = _threshold(scenario)
    train_idx, hold_idx = np.arange(train), np.arange(holdout)

    def robust(gains):
        m, s = evaluate(family, train_idx, gains)
        return float(s.mean() - 0.01 * np.mean(np.minimum(np.nan_to_num(m / thr, nan=10.0), 10.0)))

    nominal_world = scenario.finalise(family.nominal)

    def nominal(gains):
        out = scenario.run(replace(nominal_world, seed=world_seed(spec.seed, 0)), gains)
        return -out.metric if math.isfinite(out.metric) else -1e9

    rows, history = [], {}
    for name, objective in (("randomised family", robust), ("nominal world", nominal)):
        gains, hist = _study(objective, scenario.tunable, trials, seed, scenario.default_gains)
        history[name] = hist
        m_train, s_train = evaluate(family, train_idx, gains)
        m_hold, s_hold = evaluate(held, hold_idx, gains)
        tuned = s_train.mean() if name == "randomised family" else float(scenario.run(nominal_world, gains).success)
        lo, hi = wilson_interval(int(s_hold.sum()), len(s_hold))
        rows.append(Row(name, gains, float(tuned), float(s_hold.mean()), lo, hi, float(s_train.mean())))
    kind = f"spec {holdout_spec.path}" if holdout_spec else (f"spreads x{widen:g}, another seed" if widen != 1 else
                                                           "the same family, other worlds")
    if holdout_rigid:
        kind += ", rigid contact"
    return TuningResult(scenario.name, rows, trials, train, holdout, kind, history)
