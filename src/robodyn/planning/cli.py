"""`robodyn plan EXAMPLE -o out/`: wire with ``register(subparsers)``.

Writes out/plan.npz, states.png, torques.png (contact_forces.png for contact examples) and
report.md as one unit (robodyn.identification.output.staged_output): an interrupted or failed
run leaves an earlier folder intact. A plan IPOPT did not converge on is still written, its
files named failed-plan.npz and report.md saying so, and the command exits with status 1.
"""

from __future__ import annotations

import argparse

OUTPUTS = ("plan.npz", "failed-plan.npz", "report.md", "*.png")


#: the examples' names (planning.examples.EXAMPLES), here so that the parser needs no CasADi
EXAMPLE_NAMES = ("panda", "push-box", "arm-push")


def cmd_plan(args: argparse.Namespace) -> int:
    from ..errors import PlanningError, RobodynError

    try:
        import casadi  # noqa: F401
    except ModuleNotFoundError:
        raise RobodynError("robodyn plan needs CasADi (its wheel bundles IPOPT): pip install 'robodyn[plan]'") from None
    from ..identification.output import check_output, staged_output
    from .examples import EXAMPLES, Example, run_example

    check_output(args.out, OUTPUTS)
    options = {"knots": args.knots} if args.knots else {}
    if args.method:
        if args.example != "panda":
            from ..errors import DataError

            raise DataError(f"--method is for the free-motion example 'panda', not {args.example!r} (backward Euler)")
        options["method"] = args.method
    try:
        ex = run_example(args.example, verbose=args.verbose, **options)
        failed = None
    except PlanningError as e:
        if e.plan is None or args.example not in EXAMPLES:
            raise
        ex, failed = Example(args.example, None, e.plan, notes=[f"FAILED: {e}"]), e
    with staged_output(args.out, OUTPUTS) as stage:
        files = ex.save(stage, "failed-plan.npz" if failed else "plan.npz")
        (stage / "report.md").write_text(ex.report(), encoding="utf-8")
        names = [f.name for f in files] + ["report.md"]
    print(ex.summary())
    print(f"wrote {', '.join(names)} to {args.out}")
    if failed is not None:
        print(f"robodyn plan: IPOPT did not converge ({failed.status}); the last iterate is in failed-plan.npz")
        return 1
    return 0


def register(sub) -> None:
    p = sub.add_parser("plan", help="trajectory optimisation examples (direct collocation, Posa through contact)")
    p.add_argument("example", choices=EXAMPLE_NAMES, help="panda: point to point in minimum effort under limits; "
                   "push-box: a finger pushes a box to a goal, contacts found by the optimiser; arm-push: a "
                   "two-link arm pushes it")
    p.add_argument("--knots", type=int, default=None, help="collocation knots (default: the example's, 21)")
    p.add_argument("--method", choices=["trapezoidal", "hermite-simpson"], default=None,
                   help="free-motion collocation (panda; default hermite-simpson)")
    p.add_argument("--verbose", action="store_true", help="print IPOPT's iterations")
    p.add_argument("-o", "--out", default="out/plan")
    p.set_defaults(func=cmd_plan)
