"""The identify pipeline: read a log, prepare it, choose the model (optionally by cross-validation),
fit, validate on held-out data, and write the files (see :mod:`.report`)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from numpy.typing import ArrayLike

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
from .streaming import CHUNK_ROWS, StreamedSamples

if TYPE_CHECKING:
    from .tuning import Choices

#: a log: a MotionLog or the path of a log file
LogSource = MotionLog | str | os.PathLike


@dataclass
class Identification:
    """Everything an identification run produced."""

    estimator: Estimator
    result: IdentificationResult
    fit_samples: Samples
    validation: Validation | None
    files: list = field(default_factory=list)
    choices: Choices | None = None  # when made by cross-validation

    def summary(self) -> str:
        """The result's summary followed by the validation table, when there is one."""
        parts = [self.result.summary()]
        if self.validation is not None:
            parts.append(self.validation.summary())
        return "\n\n".join(parts)


def identify(model: Model, log: LogSource, *, method: str = "physical", validation_log: LogSource | None = None,
             validation_fraction: float = 0.3, columns: dict[str, str] | None = None,
             torque_constants: ArrayLike | None = None, prepare_options: dict | None = None,
             out_dir: str | os.PathLike | None = None, progress=None, friction: str | dict = "viscous-coulomb",
             folds: int = 5, **estimator_options) -> Identification:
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
    tune = _check_options(method, friction, estimator_options.get("strength"))
    opts = _prepare_options(prepare_options, features=tune or isinstance(friction, dict))
    samples = prepare(_read(model, log, columns, torque_constants), **opts)
    validation_samples = (None if validation_log is None else
                          prepare(_read(model, validation_log, columns, torque_constants), **opts))
    fit, held = _split(samples, validation_samples, validation_fraction)
    if out_dir is not None:
        check_output(out_dir)  # before minutes of work
    choices = _choose_structure(model, fit, friction, folds, estimator_options)
    estimator = ESTIMATORS[method](model, progress=progress, **estimator_options).fit(fit)
    held_predicted = predictions(estimator, held) if held is not None else None
    validation = validate(estimator, held, predicted=held_predicted) if held is not None else None
    run = Identification(estimator, estimator.result_, fit, validation, choices=choices)
    if out_dir is not None:
        run.files = write_outputs(run, out_dir, held, held_predicted)
    return run


def identify_stream(model: Model, log: str | os.PathLike, *, method: str = "physical",
                    validation_log: LogSource | None = None, chunk_rows: int = CHUNK_ROWS,
                    columns: dict[str, str] | None = None, torque_constants: ArrayLike | None = None,
                    prepare_options: dict | None = None, out_dir: str | os.PathLike | None = None, progress=None,
                    friction: str | dict = "viscous-coulomb", **estimator_options) -> Identification:
    """`identify` for a log file too large for memory (CSV, CSV.gz or Parquet): read, prepared and
    fitted `chunk_rows` rows at a time (robodyn.identification.streaming), memory independent of
    the log's length.

    Differences from identify: the fit uses the whole log (no held-out fraction; give
    `validation_log`, which is read into memory, to validate); the outlier scale, the default
    resampling rate and cutoff="auto" come from the log's first 200,000 rows; friction is
    "viscous-coulomb" or {joint: model}, strength a number (no cross-validation); the
    Identification's fit_samples are the first 50,000 samples (the fit plot), their info
    describes the whole log. Weighted least squares reads the log twice.
    """
    if friction == "auto" or estimator_options.get("strength") == "cv":
        raise DataError("friction='auto' and strength='cv' choose by cross-validation over samples in memory; for a "
                        "streamed log give friction models per joint and a number for strength (or use identify)")
    _check_options(method, friction, estimator_options.get("strength"))
    opts = _prepare_options(prepare_options, features=isinstance(friction, dict))
    samples = StreamedSamples(model, log, chunk_rows=chunk_rows, columns=columns, torque_constants=torque_constants,
                              **opts)
    held = None if validation_log is None else prepare(_read(model, validation_log, columns, torque_constants), **opts)
    if out_dir is not None:
        check_output(out_dir)
    _choose_structure(model, None, friction, 0, estimator_options)
    estimator = ESTIMATORS[method](model, progress=progress, **estimator_options).fit(samples)
    held_predicted = predictions(estimator, held) if held is not None else None
    validation = validate(estimator, held, predicted=held_predicted) if held is not None else None
    run = Identification(estimator, estimator.result_, samples.head, validation)
    if out_dir is not None:
        run.files = write_outputs(run, out_dir, held, held_predicted)
    return run


def _check_options(method: str, friction: str | dict, strength: object) -> bool:
    """DataError for an unknown method or friction choice; whether some choice is made by cross-validation."""
    if method not in ESTIMATORS:
        raise DataError(f"method must be one of {sorted(ESTIMATORS)}, got {method!r}")
    if not (friction in ("viscous-coulomb", "auto") or isinstance(friction, dict)):
        raise DataError(f"friction must be 'viscous-coulomb', 'auto' or {{joint: model}} with models from "
                        f"{', '.join(CANDIDATES)}; got {friction!r}")
    if strength == "cv" and method != "regularized":
        raise DataError(f"strength='cv' chooses the pull toward the prior of method 'regularized', not {method!r}")
    return friction == "auto" or strength == "cv"


def _prepare_options(options: dict | None, features: bool) -> dict:
    """The options of `prepare`: robodyn's defaults, the caller's, and every friction feature when
    friction models are chosen (by cross-validation or per joint)."""
    opts = dict(cutoff=10.0, trim=0.2, decimate=5, min_speed=0.05) | (options or {})
    if features:
        opts["features"] = tuple(FEATURES)
    return opts


def _read(model: Model, log: LogSource, columns: dict[str, str] | None, torque_constants: ArrayLike | None) -> MotionLog:
    """A MotionLog checked against the model, from a MotionLog or a file."""
    if isinstance(log, MotionLog):
        return check_log(model, log)
    return load_log(model, log, columns=columns, torque_constants=torque_constants)


def _split(samples: Samples, validation: Samples | None, fraction: float) -> tuple[Samples, Samples | None]:
    """(fit, held-out) samples: the validation log's when given, else the last `fraction` of the log
    in time; held-out is None when there is none."""
    if validation is not None:
        fit, held = samples, validation
    elif fraction > 0:
        fit, held = samples.split(1.0 - fraction)
    else:
        fit, held = samples, None
    return fit, (held if held is not None and len(held) > 0 else None)


def _choose_structure(model: Model, fit: Samples, friction: str | dict, folds: int,
                      estimator_options: dict) -> Choices | None:
    """The base parameters (friction models per joint) and the prior's strength when they are chosen:
    by cross-validation on the fit samples (friction="auto", strength="cv") or given per joint.
    Sets estimator_options["base"] (and "strength"); returns the cross-validation's Choices or None."""
    strength = estimator_options.get("strength")
    if friction == "auto" or strength == "cv":
        from .tuning import choose

        base = find_base_parameters(model, friction=True, offset=estimator_options.get("offset", True),
                                    armature=estimator_options.get("armature", False))
        choices, base = choose(model, base, fit, folds=folds)
        if friction != "auto":
            base = _fixed_friction(model, base, friction)
        estimator_options["base"] = base
        if strength == "cv":
            estimator_options["strength"] = choices.strength
        return choices
    if isinstance(friction, dict):
        estimator_options["base"] = _fixed_friction(model, find_base_parameters(model, friction=True, offset=True),
                                                    friction)
    return None


def _fixed_friction(model: Model, base, friction: dict):
    unknown = [j for j in friction if j not in model.joint_names]
    if unknown:
        raise DataError(f"friction models given for unknown joints {unknown}; joints: {', '.join(model.joint_names)}")
    choice = {j: friction.get(j, "viscous-coulomb") for j in model.joint_names}
    return base.with_extra([(model.joint_names.index(j), k) for j, k in models_of(choice)], model.joint_names)
