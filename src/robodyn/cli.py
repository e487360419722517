"""The `robodyn` command. Each subcommand calls library functions; no logic lives only here."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .errors import RobodynError


def _load(robot: str, floating_base: bool = False):
    from .robots import load

    return load(robot) if not floating_base else load(robot, floating_base=True)


def cmd_info(args) -> int:
    model = _load(args.robot, args.floating_base)
    print(model.summary())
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
    p.set_defaults(func=cmd_info)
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
