"""Trajectory optimisation through contact: a two-link arm pushes a box 0.3 m with its tip.

    python examples/plan_arm_push.py [--knots 21] [-o out/plan-arm-push]

The arm (shoulder above the ground, 10 N m joints, 0.5 kg links) starts with its tip 0.1 m from
the box. Four candidate contacts: the box's two bottom corners on the ground, the tip on the
box's left face and the tip on the ground. Posa et al. (2014)'s complementarity with Coulomb
friction, relaxed by eps = 1e-1 ... 1e-8; no contact schedule is given (the guess slides the box
and leaves the arm where it starts). The optimiser lets the arm fall and rest its tip on the
ground, lifts it, strikes the box and lets it slide to the goal: a plan of impacts, which an
open-loop replay at a finer step does not reproduce closely, and a replay with a PD law on the
joints toward the planned states does better (both reported).
"""

from __future__ import annotations

import argparse

from robodyn.planning.examples import Example, arm_push


def main(knots: int = 21, out: str | None = None, verbose: bool = True) -> Example:
    ex = arm_push(knots=knots)
    if verbose:
        print(ex.summary())
    if out:
        ex.save(out)
    return ex


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--knots", type=int, default=21)
    parser.add_argument("-o", "--out", default=None)
    args = parser.parse_args()
    main(args.knots, args.out)
