"""The identify pipeline: read a log, prepare it, choose the model (optionally by cross-validation),
fit, validate on held-out data, and write the files (see :mod:`.report`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import DataError
from ..model.model import Model
from .base import find_base_parameters
from .data import MotionLog, check_log, load_log
from .estimators import ESTIMATORS, Estimator
from .friction import CANDIDATES, FEATURES, models_of
from .output import check_output
from .preprocess import Samples, prepare
from .report import Validation, predictions, validate, write_outputs
from .result import IdentificationResult


@dataclass
class Identification:
    """Everything an identification run produced."""

    estimator: Estimator
    result: IdentificationResult
    fit_samples: Samples
    validation: Validation | None
    files: list = field(default_factory=list)
    choices: object = None  # robodyn.identification.tuning.Choices when made by cross-validation

    def summary(self) -> str:
        parts = [self.result.summary()]
        if self.validation is not None:
            parts.append(self.validation.summary())
        return "\n\n".join(parts)


def identify(model: Model, log, *, method: str = "physical", validation_log=None, validation_fraction: float = 0.3,
             columns=None, torque_constants=None, prepare_options: dict | None = None, out_dir=None,
             progress=None, friction: str | dict = "viscous-coulomb", folds: int = 5,
             **estimator_options) -> Identification:
    """The whole pipeline: read, prepare, fit, validate; with out_dir, write the files.

    log: a path or a MotionLog. Validation uses `validation_log` when given, else the last
    `validation_fraction` of the log (in time). Files: parameters.json, report.md,
    torques_fit.png, torques_validation.png, and model.urdf for physically consistent fits,
    written as one unit (out_dir is checked before the fit).
    prepare_options: see robodyn.identification.prepare; cutoff="auto" chooses the filter
    cut-off from the motion's spectrum. friction: "viscous-coulomb", "auto" (each joint's model
    by `folds`-fold cross-validation on the fitted part, see robodyn.identification.tuning), or
    {joint: candidate} (robodyn.identification.friction.CANDIDATES). With method="regularized",
    strength="cv" chooses the pull toward the CAD prior by cross-validation. Each choice is
    reported in report.md and parameters.json ("choices").
    """
    if method not in ESTIMATORS:
        raise DataError(f"method must be one of {sorted(ESTIMATORS)}, got {method!r}")
    if not (friction in ("viscous-coulomb", "auto") or isinstance(friction, dict)):
        raise DataError(f"friction must be 'viscous-coulomb', 'auto' or {{joint: model}} with models from "
                        f"{', '.join(CANDIDATES)}; got {friction!r}")
    strength = estimator_options.get("strength")
    if strength == "cv" and method != "regularized":
        raise DataError(f"strength='cv' chooses the pull toward the prior of method 'regularized', not {method!r}")
    tune = friction == "auto" or strength == "cv"
    opts = dict(cutoff=10.0, trim=0.2, decimate=5, min_speed=0.05) | (prepare_options or {})
    if tune or isinstance(friction, dict):
        opts["features"] = tuple(FEATURES)
    raw = check_log(model, log) if isinstance(log, MotionLog) else load_log(model, log, columns=columns,
                                                                             torque_constants=torque_constants)
    samples = prepare(raw, **opts)
    if validation_log is not None:
        vraw = (check_log(model, validation_log) if isinstance(validation_log, MotionLog)
                else load_log(model, validation_log, columns=columns, torque_constants=torque_constants))
        fit, held = samples, prepare(vraw, **opts)
    elif validation_fraction > 0:
        fit, held = samples.split(1.0 - validation_fraction)
    else:
        fit, held = samples, None
    if out_dir is not None:
        check_output(out_dir)  # before minutes of work
    choices = None
    if tune:
        from .tuning import choose

        base = find_base_parameters(model, friction=True, offset=estimator_options.get("offset", True),
                                    armature=estimator_options.get("armature", False))
        choices, base = choose(model, base, fit, folds=folds)
        if friction != "auto":
            base = _fixed_friction(model, base, friction)
        estimator_options["base"] = base
        if strength == "cv":
            estimator_options["strength"] = choices.strength
    elif isinstance(friction, dict):
        estimator_options["base"] = _fixed_friction(model, find_base_parameters(model, friction=True, offset=True),
                                                    friction)
    estimator = ESTIMATORS[method](model, progress=progress, **estimator_options).fit(fit)
    has_held = held is not None and len(held) > 0
    held_predicted = predictions(estimator, held) if has_held else None
    validation = validate(estimator, held, predicted=held_predicted) if has_held else None
    run = Identification(estimator, estimator.result_, fit, validation, choices=choices)
    if out_dir is not None:
        run.files = write_outputs(run, out_dir, held, held_predicted)
    return run


def _fixed_friction(model: Model, base, friction: dict):
    unknown = [j for j in friction if j not in model.joint_names]
    if unknown:
        raise DataError(f"friction models given for unknown joints {unknown}; joints: {', '.join(model.joint_names)}")
    choice = {j: friction.get(j, "viscous-coulomb") for j in model.joint_names}
    return base.with_extra([(model.joint_names.index(j), k) for j, k in models_of(choice)], model.joint_names)
