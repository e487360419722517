"""The `robodyn` command. Each subcommand calls library functions; no logic lives only here."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable

import numpy as np

from .errors import DataError, RobodynError


def _load(robot: str, floating_base: bool = False, mimic: str | None = None, check_inertia: bool | None = None):
    """A built-in robot or a URDF path; the URDF loader options only where they are not the defaults.

    `mimic` and `check_inertia` are None for a command without --mimic and --no-inertia-check: its
    error advice then names no flag the command does not have.
    """
    from .robots import BUILTIN, URDF_ROBOTS, load

    options = {"floating_base": True} if floating_base else {}
    if mimic not in (None, "error"):
        options["mimic"] = mimic
    if check_inertia is False:
        options["check_inertia"] = False
    if robot in BUILTIN and robot not in URDF_ROBOTS:
        options.pop("mimic", None)  # DH robots: no URDF, no mimic joints, inertias built in
        options.pop("check_inertia", None)
    try:
        return load(robot, **options)
    except RobodynError as e:
        if "mimic joint" in str(e):
            advice = ("on the command line: --mimic independent or --mimic fixed" if mimic is not None else
                      "this command has no --mimic option; `robodyn info <urdf> --mimic fixed` shows the locked model")
            raise type(e)(f"{e} ({advice})") from None
        if "non-physical inertial" in str(e):
            advice = ("on the command line: --no-inertia-check" if check_inertia is not None else
                      "this command has no --no-inertia-check option: fix the <inertial> elements listed above")
            raise type(e)(f"{e}\n({advice})") from None
        raise


def _positive(value: str) -> float:
    """argparse type: a positive finite number."""
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {value!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {value}")
    return x


def _at_least(lowest: int) -> Callable[[str], int]:
    """argparse type: an integer >= `lowest`."""
    def parse(value: str) -> int:
        try:
            k = int(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {value!r}") from None
        if k < lowest:
            raise argparse.ArgumentTypeError(f"must be at least {lowest}, got {k}")
        return k

    parse.__name__ = f"integer >= {lowest}"
    return parse


def _loader_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mimic", default="error", choices=["error", "independent", "fixed"],
                   help="URDF mimic joints: refuse them (default), treat them as joints of their own, or lock "
                        "them at zero")
    p.add_argument("--no-inertia-check", dest="check_inertia", action="store_false",
                   help="load a URDF whose inertial values are not physical (listed otherwise)")


def cmd_info(args: argparse.Namespace) -> int:
    model = _load(args.robot, args.floating_base, args.mimic, args.check_inertia)
    print(model.summary())
    return 0


def _controller(kind: str, model, omega: float, zeta: float, q_ref):
    from .control import PID, ComputedTorque, FeedforwardPD, PDGravity

    if kind == "none":
        return None
    if kind == "pid":
        return PID.from_bandwidth(model, omega, zeta, q_ref=q_ref)
    if kind == "computed-torque":
        return ComputedTorque.from_bandwidth(model, omega, zeta, friction=True)  # the plant has the URDF's
    pid = PID.from_bandwidth(model, omega, zeta, q_ref=q_ref)
    cls = PDGravity if kind == "pd-gravity" else FeedforwardPD
    return cls(model, pid.kp, pid.kd, friction=True)


def _contact_law(args):
    from .contact import RigidContact, SoftContact

    if args.contact == "none":
        return None
    if args.contact == "rigid":
        return RigidContact(solver=args.solver, tolerance=args.tolerance, max_iterations=args.max_iterations,
                            restitution=args.restitution, friction_edges=args.friction_edges)
    return SoftContact(stiffness=args.stiffness, damping=args.damping, friction=args.friction_model)


def cmd_contact_suite(args: argparse.Namespace) -> int:
    from .contact.rigid_suite import suite, table

    rows = suite(include_mujoco=not args.no_mujoco, quick=args.quick, solvers=tuple(args.solvers))
    print(table(rows))
    if args.detail:
        print()
        print(table(rows, detail=True))
    return 0 if all(r.ok is not False for r in rows if r.engine.startswith("rigid") and r.gate) else 1


def cmd_simulate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .control.study import make_reference
    from .info import table
    from .progress import ProgressBar
    from .simulation import SensorNoise, simulate

    model = _load(args.robot)
    contact = _contact_law(args)
    joint_space = not model.has_free_joint
    q0 = model.home_configuration() if "home" in model.named_configurations else model.initial_configuration()
    kind = args.controller if args.controller != "auto" else ("computed-torque" if joint_space else "none")
    reference = None
    if kind != "none":
        if not joint_space:
            raise DataError(f"--controller {kind}: {model.name!r} has free bodies; the command line drives "
                            "robots alone (use --controller none, or the library for a robot in a scene)")
        reference = make_reference(model, args.trajectory, q0, args.amplitude, args.duration, seed=args.seed)
        reference.check_model_limits(model)
    controller = _controller(kind, model, args.omega, args.zeta, q0)
    noise = SensorNoise(args.noise_q, args.noise_v, args.seed) if (args.noise_q or args.noise_v) else None
    traj = simulate(model, controller, q0, None, args.duration + args.settle, args.dt, reference=reference,
                    integrator=args.integrator, control_dt=args.control_dt, noise=noise, contact=contact,
                    friction=True, progress=ProgressBar("simulate"))
    out = Path(args.out)
    files = [traj.save(out / "trajectory.csv"), traj.save(out / "trajectory.npz")] + traj.plot(out)
    what = f"{kind} on a {args.trajectory} reference" if reference is not None else "passive"
    print(f"{model.name}: {what}, {len(traj) - 1} steps of {args.dt} s ({args.integrator})"
          + (" - interrupted, partial run written" if traj.meta.get("interrupted") else ""))
    if reference is not None:
        rows = [[j, f"{1e3 * r:.3f}", f"{1e3 * m:.3f}", f"{p:.2f}"]
                for j, r, m, p in zip(traj.joint_names, traj.rms_error(), traj.max_error(), traj.peak_torque())]
        print(table(["joint", "RMS error mrad", "max error mrad", "peak torque N m"], rows, align="lrrr"))
    if traj.contacts is not None:
        c = traj.contacts
        depth = c.penetration()
        print(f"contacts: {len(c)} over {len(set(c.step.tolist()))} steps, {len(set(map(tuple, c.geometry.tolist())))} "
              f"geometry pairs; deepest penetration {1e3 * depth.max() if len(depth) else 0.0:.3g} mm")
    if traj.solver is not None:
        print(traj.solver.summary())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def cmd_compare_controllers(args: argparse.Namespace) -> int:
    from .control.study import compare_controllers

    study = compare_controllers(args.robot, omega=args.omega, zeta=args.zeta, dt=args.dt)
    print(study.summary())
    files = study.write_plots(args.out)
    print(f"wrote {len(files)} plots to {args.out}")
    return 0


def cmd_excite(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .identification.excitation import ExcitationLimits, design_excitation

    if args.dt >= args.duration:
        raise DataError(f"--dt {args.dt:g} must be shorter than --duration {args.duration:g}")
    model = _load(args.robot)
    limits = ExcitationLimits.of(model, velocity_scale=args.velocity_scale, acceleration=args.max_acceleration)
    print(f"designing a {args.harmonics}-harmonic excitation of {args.duration} s for {model.name} ...")
    ex = design_excitation(model, args.duration, args.harmonics, limits=limits, seed=args.seed,
                           restarts=args.restarts, max_iterations=args.iterations)
    ex.reference.check_limits(limits.lower, limits.upper, limits.velocity, limits.acceleration, names=model.joint_names)
    out = Path(args.out)
    ex.reference.save_csv(out, args.dt, model.joint_names)
    coeff = ex.save_json(out.with_suffix(".json"), model.name)
    print(ex.summary())
    print(f"wrote {out} (t, q_, dq_, ddq_ columns at {1 / args.dt:g} Hz) and {coeff} (Fourier coefficients)")
    return 0


def _number_or(keyword: str, noun: str, positive: bool) -> Callable[[str], float | str]:
    """argparse type: `keyword` itself, or a finite number (a `noun`), positive (or >= 0 when not `positive`)."""
    def parse(value: str) -> float | str:
        if value == keyword:
            return value
        try:
            x = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {noun} or {keyword!r}, got {value!r}") from None
        if not (np.isfinite(x) and (x > 0 if positive else x >= 0)):
            sign = "positive" if positive else "non-negative"
            raise argparse.ArgumentTypeError(f"must be a {sign} {noun}, got {value}")
        return x

    parse.__name__ = f"{noun} or {keyword!r}"
    return parse


#: identify --cutoff: a frequency (Hz) or 'auto'; --strength: a number >= 0 or 'cv'
_cutoff = _number_or("auto", "frequency in Hz", positive=True)
_strength = _number_or("cv", "number", positive=False)


def cmd_identify(args: argparse.Namespace) -> int:
    from .identification import identify
    from .progress import ProgressBar

    model = _load(args.robot, mimic=args.mimic, check_inertia=args.check_inertia)
    prep = {"cutoff": args.cutoff, "trim": args.trim, "decimate": args.decimate}
    if args.rate:
        prep["rate"] = args.rate
    options = {}
    if args.strength is not None:
        if args.method != "regularized":
            raise DataError(f"--strength is for --method regularized, not {args.method}")
        options["strength"] = args.strength
    if args.stream:
        from .identification import identify_stream

        run = identify_stream(model, args.log, method=args.method, validation_log=args.validate,
                              chunk_rows=args.chunk_rows, prepare_options=prep, out_dir=args.out,
                              progress=ProgressBar("identify (streamed)"), friction=args.friction, **options)
    else:
        run = identify(model, args.log, method=args.method, validation_log=args.validate,
                       validation_fraction=args.holdout, prepare_options=prep,
                       out_dir=args.out, progress=ProgressBar("identify"), friction=args.friction, folds=args.folds,
                       **options)
    print(run.summary())
    print("wrote " + ", ".join(str(f) for f in run.files))
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    from .simulation import Trajectory
    from .viewer import animate

    model = _load(args.model)
    traj = Trajectory.load(args.trajectory)
    ee = None if args.end_effector == "none" else args.end_effector
    out = animate(model, traj, args.out, fps=args.fps, max_bytes=args.max_mb * 1e6, end_effector_frame=ee,
                  mesh_dirs=args.mesh_dir, title=args.title)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): open it in a browser, no server needed")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(out_dir=args.out)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="robodyn", description="Articulated robot dynamics.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print a robot's bodies, joints, masses and frames")
    p.add_argument("robot", help="built-in name (panda, ur5, puma560, planar2, chain<n>) or URDF path")
    p.add_argument("--floating-base", action="store_true", help="add a free joint at the root (URDF only)")
    _loader_arguments(p)
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("simulate", help="simulate a robot tracking a reference under a controller, or a scene")
    p.add_argument("robot", help="built-in robot or scene name, URDF or MJCF file")
    p.add_argument("--controller", default="auto",
                   choices=["auto", "pid", "pd-gravity", "computed-torque", "feedforward-pd", "none"],
                   help="auto: computed torque for a robot, none (passive) for a scene with free bodies")
    p.add_argument("--trajectory", default="quintic", choices=["quintic", "minimum-jerk", "via-points", "fourier"])
    p.add_argument("--amplitude", type=float, default=0.5, help="joint motion amplitude (rad), default 0.5")
    p.add_argument("--duration", type=float, default=2.0, help="reference duration (s), default 2")
    p.add_argument("--settle", type=float, default=0.5, help="time simulated after the reference ends (s)")
    p.add_argument("--dt", type=float, default=1e-3, help="physics step (s), default 1e-3")
    p.add_argument("--control-dt", type=float, default=None, help="control period (s), a multiple of dt")
    p.add_argument("--integrator", default="semi-implicit-euler", choices=["semi-implicit-euler", "rk4", "implicit-damping"])
    p.add_argument("--omega", type=float, default=20.0, help="feedback bandwidth (rad/s), default 20")
    p.add_argument("--zeta", type=float, default=1.0, help="damping ratio, default 1")
    p.add_argument("--noise-q", type=float, default=0.0, help="position sensor noise std (rad)")
    p.add_argument("--noise-v", type=float, default=0.0, help="velocity sensor noise std (rad/s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--contact", default="none", choices=["none", "soft", "rigid"], help="contact between geometries")
    p.add_argument("--solver", default="ncp", choices=["ncp", "lcp", "pgs", "relaxed"],
                   help="rigid contact solver: ncp (exact Coulomb cone, default), lcp (polyhedral cone, Lemke), "
                        "pgs (polyhedral cone, projected Gauss-Seidel), relaxed (Anitescu's convex relaxation)")
    p.add_argument("--friction-edges", type=int, default=8, help="edges of the polyhedral cone (lcp, pgs), default 8")
    p.add_argument("--tolerance", type=float, default=1e-10, help="rigid contact solver's residual tolerance (m/s)")
    p.add_argument("--max-iterations", type=int, default=2000, help="rigid contact solver sweeps per step")
    p.add_argument("--restitution", type=float, default=0.0, help="rigid contact restitution coefficient")
    p.add_argument("--stiffness", type=float, default=5e4, help="soft contact stiffness (N/m), default 5e4")
    p.add_argument("--damping", type=float, default=100.0, help="soft contact damping (N s/m), default 100")
    p.add_argument("--friction-model", default="stiction", choices=["stiction", "regularized"])
    p.add_argument("-o", "--out", default="out/simulate")
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("contact-suite", help="the analytic contact oracles on the rigid solvers, soft contact, MuJoCo")
    p.add_argument("--quick", action="store_true", help="2 s instead of 10 s for the long cases")
    p.add_argument("--no-mujoco", action="store_true", help="skip MuJoCo even when installed")
    p.add_argument("--solvers", nargs="+", default=["ncp", "pgs", "lcp", "relaxed"],
                   choices=["ncp", "pgs", "lcp", "relaxed"], help="rigid solvers to run (default: all four)")
    p.add_argument("--detail", action="store_true", help="also one row per case and engine with the measured values")
    p.set_defaults(func=cmd_contact_suite)
    p = sub.add_parser("compare-controllers", help="PID against computed torque, with and without model error")
    p.add_argument("robot", nargs="?", default="panda")
    p.add_argument("--omega", type=float, default=20.0)
    p.add_argument("--zeta", type=float, default=1.0)
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("-o", "--out", default="out/compare-controllers")
    p.set_defaults(func=cmd_compare_controllers)
    p = sub.add_parser("excite", help="design an optimised Fourier excitation trajectory for identification")
    p.add_argument("robot")
    p.add_argument("--duration", type=_positive, default=20.0, help="period of the trajectory (s), default 20")
    p.add_argument("--harmonics", type=_at_least(2), default=5, help="Fourier harmonics (at least 2), default 5")
    p.add_argument("--dt", type=_positive, default=1e-3, help="sample step of the written trajectory (s)")
    p.add_argument("--velocity-scale", type=_positive, default=0.8, help="fraction of the velocity limits to use")
    p.add_argument("--max-acceleration", type=_positive, default=5.0, help="acceleration bound (rad/s^2)")
    p.add_argument("--restarts", type=_at_least(1), default=2)
    p.add_argument("--iterations", type=_at_least(1), default=4, help="optimiser iterations per restart")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--out", default="out/excitation.csv")
    p.set_defaults(func=cmd_excite)
    p = sub.add_parser("identify", help="identify inertial and friction parameters from a log")
    p.add_argument("robot")
    p.add_argument("log", help="CSV (t, q_<joint>, [dq_<joint>], tau_<joint>), .csv.gz, Parquet or .npz")
    p.add_argument("--method", default="physical", choices=["ols", "wls", "regularized", "physical"])
    p.add_argument("--validate", default=None, help="a second log for validation (default: hold out the end)")
    p.add_argument("--holdout", type=float, default=0.3, help="fraction of the log held out for validation")
    p.add_argument("--cutoff", type=_cutoff, default=10.0,
                   help="low-pass cut-off (Hz), or auto: from the spectrum of the motion (default 10)")
    p.add_argument("--friction", default="viscous-coulomb", choices=["viscous-coulomb", "auto"],
                   help="friction model: viscous + Coulomb (default), or auto: per joint by cross-validation "
                        "among viscous + Coulomb, Stribeck, asymmetric and sigmoid (Gaz et al. 2019)")
    p.add_argument("--strength", type=_strength, default=None,
                   help="--method regularized: pull toward the CAD prior (default 1e-4), or cv: by cross-validation")
    p.add_argument("--folds", type=int, default=5, help="cross-validation folds for auto / cv choices (default 5)")
    p.add_argument("--rate", type=float, default=None, help="resampling rate (Hz), default: the log's")
    p.add_argument("--trim", type=float, default=0.2, help="seconds removed at each end after filtering")
    p.add_argument("--decimate", type=int, default=5)
    p.add_argument("--stream", action="store_true",
                   help="read the log a chunk at a time (logs larger than memory; CSV, .csv.gz or Parquet): the fit "
                        "uses the whole log, validation needs --validate")
    p.add_argument("--chunk-rows", type=int, default=100_000, help="rows per chunk with --stream (default 100000)")
    _loader_arguments(p)
    p.add_argument("-o", "--out", default="out/identify")
    p.set_defaults(func=cmd_identify)
    p = sub.add_parser("animate", help="write a self-contained HTML replay of a saved trajectory")
    p.add_argument("trajectory", help="trajectory file written by simulate (.npz keeps the contacts, or .csv)")
    p.add_argument("--model", required=True, help="the simulated robot or scene: built-in name, URDF or MJCF file")
    p.add_argument("-o", "--out", default="run.html", help="the .html file to write (default run.html)")
    p.add_argument("--fps", type=_positive, default=30.0, help="frames per second of simulated time (default 30)")
    p.add_argument("--max-mb", type=_positive, default=20.0, help="file-size budget in MB (default 20): a long "
                   "run is shown at a lower frame rate to stay within it")
    p.add_argument("--end-effector", default="auto", help="frame or body whose path is drawn, 'auto' or 'none'")
    p.add_argument("--mesh-dir", action="append", default=[], help="a directory to look for mesh files in "
                   "(package:// roots); may be repeated")
    p.add_argument("--title", default=None, help="page title")
    p.set_defaults(func=cmd_animate)
    from .calibration.cli import register as register_calibration

    register_calibration(sub)  # calibration-poses, calibrate
    p = sub.add_parser("demo", help="run the demonstration pipeline on the Panda")
    p.add_argument("-o", "--out", default="out/demo", help="directory for the demo's files")
    p.set_defaults(func=cmd_demo)
    from .randomisation.cli import register as register_randomisation

    register_randomisation(sub)  # randomise, tune
    from .planning.cli import register as register_planning

    register_planning(sub)  # plan
    return parser


#: environment variables by which a caller chooses the BLAS threads (then the command leaves them alone)
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _blas_threads():
    """One BLAS thread for the command, unless the caller set one of BLAS_THREAD_VARIABLES. The
    commands' LAPACK calls are small (SVDs and QRs of regressors and Jacobians, a few hundred rows):
    on a 2-core host shared with other work, two OpenBLAS threads made a 420 x 70 SVD 200x slower
    (223 ms against 1.1 ms, measured), and the identification part of `robodyn demo`
    10x slower (74 s against 7 s)."""
    if any(os.environ.get(v) for v in BLAS_THREAD_VARIABLES):
        return contextlib.nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (2 for a robodyn error, 130 for Ctrl-C)."""
    command = "robodyn"
    try:
        args = build_parser().parse_args(argv)
        command = f"robodyn {args.command}"
        np.set_printoptions(precision=4, suppress=True, linewidth=120)
        with _blas_threads():
            return args.func(args)
    except RobodynError as e:
        print(f"{command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{command}: interrupted (Ctrl-C)", file=sys.stderr)
        return 130  # 128 + SIGINT, as shells report it


if __name__ == "__main__":
    sys.exit(main())
