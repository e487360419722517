"""The `robodyn` command. Each subcommand calls library functions; no logic lives only here."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .errors import RobodynError


def _load(robot: str, floating_base: bool = False, mimic: str = "error", check_inertia: bool = True):
    """A built-in robot or a URDF path; the URDF loader options only where they are not the defaults."""
    from .robots import BUILTIN, URDF_ROBOTS, load

    options = {"floating_base": True} if floating_base else {}
    if mimic != "error":
        options["mimic"] = mimic
    if not check_inertia:
        options["check_inertia"] = False
    if robot in BUILTIN and robot not in URDF_ROBOTS:
        options.pop("mimic", None)  # DH robots: no URDF, no mimic joints, inertias built in
        options.pop("check_inertia", None)
    try:
        return load(robot, **options)
    except RobodynError as e:
        if "mimic joint" in str(e):
            raise type(e)(f"{e} (on the command line: --mimic independent or --mimic fixed)") from None
        if "non-physical inertial" in str(e):
            raise type(e)(f"{e}\n(on the command line: --no-inertia-check)") from None
        raise


def _loader_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mimic", default="error", choices=["error", "independent", "fixed"],
                   help="URDF mimic joints: refuse them (default), treat them as joints of their own, or lock "
                        "them at zero")
    p.add_argument("--no-inertia-check", dest="check_inertia", action="store_false",
                   help="load a URDF whose inertial values are not physical (listed otherwise)")


def cmd_info(args) -> int:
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
        return ComputedTorque.from_bandwidth(model, omega, zeta)
    pid = PID.from_bandwidth(model, omega, zeta, q_ref=q_ref)
    cls = PDGravity if kind == "pd-gravity" else FeedforwardPD
    return cls(model, pid.kp, pid.kd)


def _contact_law(args):
    from .contact import SoftContact

    if args.contact == "none":
        return None
    return SoftContact(stiffness=args.stiffness, damping=args.damping, friction=args.friction_model)


def cmd_simulate(args) -> int:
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
            raise RobodynError(f"--controller {kind}: {model.name!r} has free bodies; the command line drives "
                               "robots alone (use --controller none, or the library for a robot in a scene)")
        reference = make_reference(model, args.trajectory, q0, args.amplitude, args.duration, seed=args.seed)
        reference.check_model_limits(model)
    controller = _controller(kind, model, args.omega, args.zeta, q0)
    noise = SensorNoise(args.noise_q, args.noise_v, args.seed) if (args.noise_q or args.noise_v) else None
    traj = simulate(model, controller, q0, None, args.duration + args.settle, args.dt, reference=reference,
                    integrator=args.integrator, control_dt=args.control_dt, noise=noise, contact=contact,
                    progress=ProgressBar("simulate"))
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
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def cmd_compare_controllers(args) -> int:
    from .control.study import compare_controllers

    study = compare_controllers(args.robot, omega=args.omega, zeta=args.zeta, dt=args.dt)
    print(study.summary())
    files = study.write_plots(args.out)
    print(f"wrote {len(files)} plots to {args.out}")
    return 0


def cmd_excite(args) -> int:
    from pathlib import Path

    from .identification.excitation import ExcitationLimits, design_excitation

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


def cmd_identify(args) -> int:
    from .identification import identify
    from .progress import ProgressBar

    model = _load(args.robot, mimic=args.mimic, check_inertia=args.check_inertia)
    prep = {"cutoff": args.cutoff, "trim": args.trim, "decimate": args.decimate}
    if args.rate:
        prep["rate"] = args.rate
    run = identify(model, args.log, method=args.method, validation_log=args.validate,
                   validation_fraction=args.holdout, prepare_options=prep,
                   out_dir=args.out, progress=ProgressBar("identify"))
    print(run.summary())
    print("wrote " + ", ".join(str(f) for f in run.files))
    return 0


def cmd_demo(args) -> int:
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
    p.add_argument("--contact", default="none", choices=["none", "soft"], help="contact between geometries")
    p.add_argument("--stiffness", type=float, default=5e4, help="soft contact stiffness (N/m), default 5e4")
    p.add_argument("--damping", type=float, default=100.0, help="soft contact damping (N s/m), default 100")
    p.add_argument("--friction-model", default="stiction", choices=["stiction", "regularized"])
    p.add_argument("-o", "--out", default="out/simulate")
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("compare-controllers", help="PID against computed torque, with and without model error")
    p.add_argument("robot", nargs="?", default="panda")
    p.add_argument("--omega", type=float, default=20.0)
    p.add_argument("--zeta", type=float, default=1.0)
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("-o", "--out", default="out/compare-controllers")
    p.set_defaults(func=cmd_compare_controllers)
    p = sub.add_parser("excite", help="design an optimised Fourier excitation trajectory for identification")
    p.add_argument("robot")
    p.add_argument("--duration", type=float, default=20.0, help="period of the trajectory (s), default 20")
    p.add_argument("--harmonics", type=int, default=5)
    p.add_argument("--dt", type=float, default=1e-3, help="sample step of the written trajectory (s)")
    p.add_argument("--velocity-scale", type=float, default=0.8, help="fraction of the velocity limits to use")
    p.add_argument("--max-acceleration", type=float, default=5.0, help="acceleration bound (rad/s^2)")
    p.add_argument("--restarts", type=int, default=2)
    p.add_argument("--iterations", type=int, default=4, help="optimiser iterations per restart")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--out", default="out/excitation.csv")
    p.set_defaults(func=cmd_excite)
    p = sub.add_parser("identify", help="identify inertial and friction parameters from a log")
    p.add_argument("robot")
    p.add_argument("log", help="CSV (t, q_<joint>, [dq_<joint>], tau_<joint>) or .npz")
    p.add_argument("--method", default="physical", choices=["ols", "wls", "regularized", "physical"])
    p.add_argument("--validate", default=None, help="a second log for validation (default: hold out the end)")
    p.add_argument("--holdout", type=float, default=0.3, help="fraction of the log held out for validation")
    p.add_argument("--cutoff", type=float, default=10.0, help="low-pass cut-off (Hz)")
    p.add_argument("--rate", type=float, default=None, help="resampling rate (Hz), default: the log's")
    p.add_argument("--trim", type=float, default=0.2, help="seconds removed at each end after filtering")
    p.add_argument("--decimate", type=int, default=5)
    _loader_arguments(p)
    p.add_argument("-o", "--out", default="out/identify")
    p.set_defaults(func=cmd_identify)
    from .calibration.cli import register as register_calibration

    register_calibration(sub)  # calibration-poses, calibrate
    p = sub.add_parser("demo", help="run the demonstration pipeline on the Panda")
    p.add_argument("-o", "--out", default="out/demo", help="directory for the demo's files")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    try:
        return args.func(args)
    except RobodynError as e:
        print(f"robodyn {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
