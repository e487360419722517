"""Direct collocation: the Panda from its home pose to a joint goal in minimum effort under limits.

    python examples/plan_panda.py [--knots 21] [--method hermite-simpson] [-o out/plan-panda]

Hermite-Simpson collocation on 21 knots over 1 s, robodyn's RNEA as a CasADi graph with exact
Hessians, IPOPT (bundled with CasADi). The torque limits are cut to 25% of the rated efforts so
that they bind. The defects are recomputed with robodyn.forward_dynamics, and the optimised
torques are replayed open loop in robodyn.simulate (RK4), which must land where the plan did.
"""

from __future__ import annotations

import argparse

from robodyn.planning.examples import Example, panda


def main(knots: int = 21, method: str = "hermite-simpson", out: str | None = None, verbose: bool = True) -> Example:
    ex = panda(knots=knots, method=method)
    if verbose:
        print(ex.summary())
    if out:
        ex.save(out)
    return ex


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--knots", type=int, default=21)
    parser.add_argument("--method", default="hermite-simpson", choices=["trapezoidal", "hermite-simpson"])
    parser.add_argument("-o", "--out", default=None)
    args = parser.parse_args()
    main(args.knots, args.method, args.out)
