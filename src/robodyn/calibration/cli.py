"""`robodyn calibration-poses` and `robodyn calibrate`: wire with ``register(subparsers)``.

    robodyn calibration-poses panda -n 50 -o poses.csv [--measure pose] [--tool 0.05 0.03 0.1]
    robodyn calibrate panda measurements.csv --measure position -o out/ [--holdout 0.2]

Handlers return an exit code and call library functions only (:mod:`.workflow`).
"""

from __future__ import annotations

import argparse

from .measurements import LIMIT_TOLERANCE, QUATERNION_ORDERS
from .plausibility import MAX_NOMINAL_ERROR


def cmd_calibration_poses(args: argparse.Namespace) -> int:
    from .workflow import plan_poses

    selection = plan_poses(args.robot, args.n, args.out, frame=args.frame, measure=args.measure,
                           criterion=args.criterion, n_candidates=args.candidates, seed=args.seed,
                           error_model=args.error_model, tool_reference=args.tool,
                           limit_margin=args.limit_margin,
                           singularity_margin=args.singularity_margin or None, mimic=args.mimic)
    print(selection.summary())
    print(f"wrote {len(selection.q)} poses to {args.out}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from .workflow import calibrate_files

    run = calibrate_files(args.robot, args.measurements, args.out, measure=args.measure, frame=args.frame,
                          holdout=args.holdout, validation_csv=args.validation, seed=args.seed,
                          error_model=args.error_model, loss=args.loss, fixed=tuple(args.fix or ()),
                          free=tuple(args.free or ()), orientation_weight=args.orientation_weight,
                          tool_guess=args.tool, mimic=args.mimic, limit_tolerance=args.limit_tolerance,
                          selection=args.selection, folds=args.folds, quaternion=args.quaternion,
                          max_nominal_error=args.max_nominal_error, accept_worse=args.accept_worse)
    print(run.summary())
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="built-in name (panda, ur5, puma560) or URDF path")
    p.add_argument("--frame", default=None, metavar="LINK",
                   help="link carrying the measured target (default: the chain's last link)")
    p.add_argument("--error-model", default="auto", choices=["auto", "joint", "dh"],
                   help="joint: 6 placement errors and an offset per joint; dh: DH/Hayati parameters "
                        "(default auto: dh for standard-DH robots such as puma560)")
    p.add_argument("--tool", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="nominal target position on the link, m (default: estimated from the data / the link origin)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mimic", default="independent", choices=["error", "independent", "fixed"],
                   help="URDF mimic joints: joints of their own (default; off the measured chain they are "
                        "ignored), locked at zero, or refused. Inertias are never checked: calibration needs "
                        "kinematics only")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `calibration-poses` and `calibrate` subcommands to an argparse subparsers object."""
    p = subparsers.add_parser("calibration-poses", help="choose calibration poses that make the errors observable")
    _common(p)
    p.add_argument("-n", type=int, default=50, help="number of poses (default 50)")
    p.add_argument("-o", "--out", default="poses.csv", help="CSV file with a q_<joint> column per joint")
    p.add_argument("--measure", default="position", choices=["position", "pose"],
                   help="what the device measures (default position)")
    p.add_argument("--criterion", default="product", choices=["product", "min-singular", "noise-amplification"],
                   help="observability index to maximise (default product of singular values, O1)")
    p.add_argument("--candidates", type=int, default=1000, help="random candidate poses to choose from")
    p.add_argument("--limit-margin", type=float, default=0.05, help="distance kept from joint limits (rad)")
    p.add_argument("--singularity-margin", type=float, default=0.02,
                   help="minimum inverse condition number of the manipulator Jacobian (0: no filter)")
    p.set_defaults(func=cmd_calibration_poses)

    p = subparsers.add_parser("calibrate", help="calibrate the kinematics from measured target positions or poses")
    _common(p)
    p.add_argument("measurements", help="CSV: q_<joint> columns, x, y, z (m)[, qx, qy, qz, qw | rx, ry, rz][, weight]")
    p.add_argument("--measure", default=None, choices=["position", "pose"],
                   help="position or pose data (default: pose when the file has orientation columns)")
    p.add_argument("-o", "--out", default="out/calibration", help="output folder (model.urdf, calibration.json, plots)")
    p.add_argument("--loss", default="cauchy", choices=["linear", "huber", "soft_l1", "cauchy", "arctan"],
                   help="robust loss; outliers it finds are left out of a final least-squares fit (default cauchy)")
    p.add_argument("--fix", nargs="+", metavar="PARAM", help="parameters (or patterns like 'tool.*') to fix")
    p.add_argument("--free", nargs="+", metavar="PARAM", help="parameters fixed by default to free (e.g. joint2.d)")
    p.add_argument("--holdout", type=float, default=0.0,
                   help="fraction of measurements held out to report errors before/after (default 0)")
    p.add_argument("--validation", default=None, metavar="CSV", help="separate held-out measurements")
    p.add_argument("--orientation-weight", type=float, default=1.0,
                   help="m/rad: position noise / orientation noise of the device (default 1)")
    p.add_argument("--limit-tolerance", type=float, default=LIMIT_TOLERANCE, metavar="RAD_OR_M",
                   help="joint readings up to this far beyond a URDF limit are accepted with a warning "
                        f"(rad or m, default {LIMIT_TOLERANCE:g}); further beyond they are refused")
    p.add_argument("--selection", default="cv", choices=["cv", "cv-1se", "bic", "none"],
                   help="how many joint parameters to keep, from the calibration data only: nested models "
                        "scored by k-fold cross-validation (cv: smallest CV error, default; cv-1se: the "
                        "smallest within one standard error), BIC, or none (the full model)")
    p.add_argument("--folds", type=int, default=5, help="cross-validation folds for --selection (default 5)")
    p.add_argument("--quaternion", default="xyzw", choices=list(QUATERNION_ORDERS),
                   help="order of the values in the qx, qy, qz, qw columns (default xyzw, scalar last; wxyz for "
                        "scalar-first exports)")
    p.add_argument("--max-nominal-error", type=float, default=MAX_NOMINAL_ERROR, metavar="M",
                   help="refuse data that the nominal robot, with base and tool registered, misses by more than "
                        f"this RMS (m, default {MAX_NOMINAL_ERROR:g}): swapped columns, wrong units or robot")
    p.add_argument("--accept-worse", action="store_true",
                   help="write the result even when it is worse than the nominal robot on the held-out data")
    p.set_defaults(func=cmd_calibrate)
