"""Trajectory optimisation through contact (Posa, Cantu and Tedrake 2014): a point finger pushes a
box 0.3 m along the ground and leaves it at rest.

    python examples/plan_push_box.py [--knots 21] [-o out/plan-push-box]

The finger (x and z actuated, 10 N each) starts 0.1 m from the box. Contact forces at the box's
corners and between finger and box face are decision variables; complementarity with Coulomb
friction (maximum dissipation) is relaxed by eps = 1e-1 ... 1e-8 over seven warm-started IPOPT
solves. The initial guess slides the box linearly and leaves the finger where it is, with no
contact force: when the finger touches, pushes and holds is the optimiser's finding. The plan
is replayed open loop with robodyn's rigid contact (exact Coulomb cone).
"""

from __future__ import annotations

import argparse

from robodyn.planning.examples import Example, push_box


def main(knots: int = 21, out: str | None = None, verbose: bool = True) -> Example:
    ex = push_box(knots=knots)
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
