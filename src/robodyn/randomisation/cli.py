"""`robodyn randomise` and `robodyn tune`: wire with ``register(subparsers)``.

    robodyn randomise spec.toml --scenario panda-tracking -n 10000 --backend local|ray [--resume] -o out/
    robodyn tune spec.toml --scenario panda-tracking --trials 40 --train 64 --holdout 200 -o out/
    robodyn tune push.toml --trials 40 --train 32 --test 200 --holdout 200 --holdout-spec held.toml \
        --rigid-spec held-rigid.toml --baseline -o out/   (soft-tuned gains tested with rigid contact too)
"""

from __future__ import annotations

import argparse
import sys

from ..errors import RobodynError


def _gains(text: str | None) -> dict | None:
    if not text:
        return None
    out = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"gains are name=value pairs separated by commas, got {text!r}") from None
        if not sep:
            raise argparse.ArgumentTypeError(f"gains are name=value pairs separated by commas, got {text!r}")
    return out


def _spec_and_scenario(args):
    from .scenarios import SCENARIOS
    from .spec import SpecError, load_spec

    spec = load_spec(args.spec)
    scenario = args.scenario or spec.scenario
    if scenario is None:
        raise SpecError(f"{args.spec}: no scenario: give --scenario ({', '.join(SCENARIOS)} or module:attribute) "
                        "or scenario = \"...\" in the spec")
    return spec, scenario


def cmd_randomise(args) -> int:
    from ..progress import ProgressBar
    from .examples import EXAMPLES
    from .report import write_report
    from .sweep import run_sweep

    if args.example:
        if args.example not in EXAMPLES:
            from ..errors import suggest

            raise RobodynError(suggest(args.example, EXAMPLES, "example"))
        sys.stdout.write(EXAMPLES[args.example])
        return 0
    if args.spec is None:
        raise RobodynError("give a spec file (robodyn randomise --example panda-tracking prints one)")
    spec, scenario = _spec_and_scenario(args)
    bar = ProgressBar(f"randomise {scenario}", delay=0.0)
    result = run_sweep(spec, scenario, args.n, args.out, backend=args.backend, workers=args.workers,
                       address=args.address, resume=args.resume, gains=args.gains, rigid=args.rigid,
                       progress=lambda done, total: bar(done / total))
    if result.interrupted:
        print(f"interrupted: {result.n} worlds stored in {args.out}; run again with --resume", file=sys.stderr)
        return 130
    report = write_report(result, args.out)
    print(result.summary())
    print(f"wrote {args.out}/results.parquet and {report}")
    return 0


def cmd_tune(args) -> int:
    from .spec import load_spec
    from .tuning import tune

    spec, scenario = _spec_and_scenario(args)
    holdout = load_spec(args.holdout_spec) if args.holdout_spec else None
    rigid = load_spec(args.rigid_spec) if args.rigid_spec else None
    result = tune(spec, scenario, trials=args.trials, train=args.train, holdout=args.holdout, widen=args.widen,
                  holdout_spec=holdout, holdout_rigid=args.rigid, rigid_spec=rigid, test=args.test,
                  baseline=args.baseline, seed=args.seed)
    files = result.write(args.out)
    print(result.summary())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def register(sub) -> None:
    """Add the randomise and tune subcommands to an argparse subparsers object."""
    p = sub.add_parser("randomise", help="run a scenario over a randomised family of worlds (domain randomisation)")
    p.add_argument("spec", nargs="?", help="randomisation spec (TOML)")
    p.add_argument("--scenario", default=None, help="panda-tracking, incline, panda-push or module:attribute "
                                                     "(default: the spec's)")
    p.add_argument("-n", type=int, default=100, help="worlds (rounded up to whole Saltelli blocks), default 100")
    p.add_argument("--backend", default="local", choices=["local", "serial", "ray"])
    p.add_argument("--workers", type=int, default=None, help="local processes (default: CPU count)")
    p.add_argument("--address", default=None, help="Ray cluster address host:port (default: a local instance)")
    p.add_argument("--resume", action="store_true", help="run only the worlds not yet stored in -o")
    p.add_argument("--gains", type=_gains, default=None, help="controller gains, e.g. omega=40,zeta=1")
    p.add_argument("--rigid", action="store_true", help="the worlds run rigid contact (robodyn.RigidContact); "
                                                        "contact.restitution becomes a parameter")
    p.add_argument("--example", default=None, help="print an example spec for a scenario and exit")
    p.add_argument("-o", "--out", default="out/randomise")
    p.set_defaults(func=cmd_randomise)
    p = sub.add_parser("tune", help="robust controller gains over a randomised family, against nominal tuning")
    p.add_argument("spec", help="randomisation spec (TOML)")
    p.add_argument("--scenario", default=None)
    p.add_argument("--trials", type=int, default=30, help="optuna trials per objective, default 30")
    p.add_argument("--train", type=int, default=32, help="training worlds, default 32")
    p.add_argument("--holdout", type=int, default=100, help="held-out worlds, default 100")
    p.add_argument("--widen", type=float, default=1.5, help="held-out family: spreads x this, default 1.5")
    p.add_argument("--holdout-spec", default=None, help="a spec of its own for the held-out worlds")
    p.add_argument("--rigid", action="store_true", help="run the held-out worlds with rigid contact (robodyn.RigidContact)")
    p.add_argument("--rigid-spec", default=None, help="a further held-out family (spec) run with rigid contact")
    p.add_argument("--test", type=int, default=0, help="new worlds of the training family to evaluate on, default 0")
    p.add_argument("--baseline", action="store_true", help="evaluate the scenario's default gains too")
    p.add_argument("--seed", type=int, default=0, help="optuna sampler seed")
    p.add_argument("-o", "--out", default="out/tune")
    p.set_defaults(func=cmd_tune)
