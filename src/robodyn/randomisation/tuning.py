"""Robust tuning: controller gains that maximise the success rate over a randomised family
(optuna's TPE sampler), against gains tuned on the nominal world alone, both tested on held-out
"real" worlds drawn outside the family (every spread widened, another seed) and/or run with the
other contact model (tuned with soft contact, tested with rigid contact).

    result = tune(load_spec("spec.toml"), "panda-push", trials=40, train=32, holdout=200, test=200,
                  rigid_spec=load_spec("held-out-rigid.toml"), baseline=True)
    print(result.summary())      # the transfer gap table, success rates with Wilson intervals

Objectives (both maximised, the same training worlds for every trial):
- robust: success rate over the training worlds - 0.01 mean(min(metric / threshold, 10));
- nominal: -metric of the nominal world (the tightest result there).

Each tuned set of gains (and with `baseline` the scenario's defaults) is then evaluated on: the
nominal world; the training worlds; `test` new worlds of the training family; `holdout` worlds of
the held-out family (`holdout_spec`, else the spec widened; rigid contact with `holdout_rigid`);
and with `rigid_spec` the same number of worlds of that family under rigid contact
(robodyn.RigidContact). A world that raises counts as a failure; warnings (a rigid solver's
unconverged steps) are counted per evaluation, not printed.
"""

from __future__ import annotations

import json
import math
import warnings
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


def evaluate(family: Family, indices, gains: dict, rigid: bool = False,
             warned: list | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(metric (n,), success (n,)) of worlds `indices` under `gains` (a world that raises fails).
    Warnings are recorded, not shown; `warned` (a list) gets the indices of the worlds that warned."""
    metric, success = [], []
    for i in indices:
        world = family.world(int(i))
        if rigid:
            world = replace(world, rigid=True)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                out = family.scenario.run(world, gains)
                metric.append(out.metric)
                success.append(out.success)
            except Exception:  # a world that raises counts as a failure of these gains
                metric.append(math.nan)
                success.append(False)
        if caught and warned is not None:
            warned.append(int(i))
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
    success_train: float = math.nan  # on the training worlds (for the nominal gains too)
    nominal_metric: float = math.nan  # the metric on the nominal world
    results: dict = field(default_factory=dict)  # evaluation label -> successes, n, rate, low, high, warned, median

    @property
    def gap(self) -> float:
        """Transfer gap: success where tuned minus success on the held-out worlds."""
        return self.success_tuned - self.success_holdout


def _result(metric: np.ndarray, success: np.ndarray, warned: list) -> dict:
    k, n = int(success.sum()), len(success)
    lo, hi = wilson_interval(k, n)
    finite = metric[np.isfinite(metric)]
    return {"successes": k, "n": n, "rate": k / n if n else math.nan, "low": lo, "high": hi, "warned": len(warned),
            "median": float(np.median(finite)) if finite.size else math.nan}


@dataclass
class TuningResult:
    scenario: str
    rows: list[Row]
    trials: int
    train: int
    holdout: int
    holdout_kind: str
    history: dict = field(default_factory=dict)  # tuned_on -> [(gains, objective)]
    evaluations: dict = field(default_factory=dict)  # label -> what its worlds are

    def table(self) -> str:
        labels = list(self.rows[0].results) if self.rows and self.rows[0].results else []
        head = ["tuned on", "gains", "nominal world metric", "success where tuned"]
        head += [f"{label} (95 % Wilson)" for label in labels] or ["success on training family",
                                                                  "success held out (95 %)"]
        head.append("transfer gap")

        def cell(r: Row, label: str) -> str:
            e = r.results[label]
            warned = f", {e['warned']} warned" if e["warned"] else ""
            return f"{e['successes']} / {e['n']} = {100 * e['rate']:.1f} % ({100 * e['low']:.1f} - {100 * e['high']:.1f}){warned}"

        rows = []
        for r in self.rows:
            row = [r.tuned_on, ", ".join(f"{k} {v:.3g}" for k, v in r.gains.items()), f"{r.nominal_metric:.4g}",
                   f"{100 * r.success_tuned:.1f} %"]
            if labels:
                row += [cell(r, label) for label in labels]
            else:
                row += [f"{100 * r.success_train:.1f} %", f"{100 * r.success_holdout:.1f} % ({100 * r.holdout_low:.0f} - "
                        f"{100 * r.holdout_high:.0f})"]
            rows.append(row + [f"{100 * r.gap:+.1f} pts"])
        return markdown_table(head, rows)

    def summary(self) -> str:
        where = "".join(f"\n- {label}: {what}" for label, what in self.evaluations.items())
        return (f"robust tuning on {self.scenario}: {self.trials} optuna trials per objective, {self.train} training "
                f"worlds, {self.holdout} held-out worlds ({self.holdout_kind}){where}\n\n"
                "transfer gap: success where tuned minus success on the held-out family\n\n" + self.table())

    def write(self, out_dir) -> list[Path]:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        data = {"scenario": self.scenario, "trials": self.trials, "train": self.train, "holdout": self.holdout,
                "holdout_kind": self.holdout_kind, "evaluations": self.evaluations,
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
         rigid_spec: Spec | None = None, test: int = 0, baseline: bool = False, seed: int = 0) -> TuningResult:
    """Tune the scenario's `tunable` gains robustly and on the nominal world; compare on held-out worlds.

    Held out: `holdout_spec` if given, else the spec widened `widen` x with another seed (widen=1:
    the same family, other worlds); with `holdout_rigid` those worlds run rigid contact
    (robodyn.RigidContact) where the training ran the scenario's soft contact, and the spec may
    randomise contact.restitution. `rigid_spec`: a further held-out family run with rigid contact
    (its first parameters as the held-out spec's, so that its world i is the held-out world i
    with, say, a restitution drawn). `test`: new worlds of the training family to evaluate on.
    `baseline`: a row for the scenario's default gains.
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

    kind = f"spec {holdout_spec.path}" if holdout_spec else (f"spreads x{widen:g}, another seed" if widen != 1 else
                                                           "the same family, other worlds")
    if holdout_rigid:
        kind += ", rigid contact"
    evaluations = {"training worlds": (family, train_idx, f"the {train} worlds tuned on")}
    if test:
        evaluations["training family, new worlds"] = (family, np.arange(train, train + test),
                                                      f"{test} other worlds of the training family")
    evaluations["held-out family"] = (held, hold_idx, f"{holdout} worlds: {kind}")
    if rigid_spec is not None:
        evaluations["held out, rigid contact"] = (Family(rigid_spec, scenario, rigid=True), hold_idx,
                                                  f"{holdout} worlds of spec {rigid_spec.path} with rigid contact "
                                                  "(robodyn.RigidContact)")
    candidates = []
    history = {}
    for name, objective in (("randomised family", robust), ("nominal world", nominal)):
        gains, hist = _study(objective, scenario.tunable, trials, seed, scenario.default_gains)
        history[name] = hist
        candidates.append((name, gains))
    if baseline:
        candidates.append(("none (the defaults)", {k: float(v) for k, v in scenario.default_gains.items()
                                                   if k in scenario.tunable}))
    rows = []
    for name, gains in candidates:
        results = {}
        for label, (fam, idx, _) in evaluations.items():
            warned: list = []
            m, s = evaluate(fam, idx, gains, warned=warned)
            results[label] = _result(m, s, warned)
        out = scenario.run(nominal_world, gains)
        train_rate, hold = results["training worlds"]["rate"], results["held-out family"]
        tuned = train_rate if name == "randomised family" else float(out.success)
        rows.append(Row(name, gains, float(tuned), hold["rate"], hold["low"], hold["high"], train_rate,
                        float(out.metric), results))
    return TuningResult(scenario.name, rows, trials, train, holdout, kind, history,
                        {label: what for label, (_, _, what) in evaluations.items()})
