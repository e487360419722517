"""IPOPT through CasADi's Opti stack: options, one solve with its record, the last iterate on failure.

IPOPT (Wachter and Biegler 2006) is the interior-point solver bundled in CasADi's wheel; nothing
here is a solver of its own. `run` returns the Solve record and a function reading values of the
last iterate, whether IPOPT converged or not, so that a failure is reported with its status and
its best (final) iterate instead of being lost.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import casadi as ca

from .result import Solve

#: IPOPT statuses that count as converged
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def ipopt_options(*, tol: float = 1e-6, constraint_tol: float = 1e-9, max_iterations: int = 500, hessian: str = "exact", expand: bool = True,
                  verbose: bool = False, max_seconds: float = 300.0) -> dict:
    """Options for Opti.solver('ipopt', ...): MUMPS, the given tolerances, quiet unless verbose."""
    ipopt = {"tol": tol, "constr_viol_tol": constraint_tol, "max_iter": max_iterations, "print_level": 5 if verbose else 0,
             "max_wall_time": max_seconds, "mu_strategy": "adaptive", "linear_solver": "mumps", "sb": "yes"}  # sb: no banner
    if hessian == "limited-memory":
        ipopt["hessian_approximation"] = "limited-memory"
    return {"expand": expand, "print_time": False, "ipopt": ipopt, "detect_simple_bounds": True}


def run(opti: ca.Opti, options: dict, eps: float = float("nan")) -> tuple[Solve, Callable]:
    """Solve `opti` with IPOPT: (its Solve record, value(expr) at the last iterate)."""
    opti.solver("ipopt", {k: v for k, v in options.items() if k != "ipopt"}, options["ipopt"])
    t0 = time.perf_counter()
    try:
        sol = opti.solve()
        value = sol.value
    except RuntimeError as e:  # IPOPT did not converge: the iterate it stopped at
        value = opti.debug.value
        try:
            opti.stats()
        except RuntimeError:  # not an IPOPT failure: the problem could not be set up
            raise e from None
    seconds = time.perf_counter() - t0  # CasADi's set-up (expansion, derivative graphs) and IPOPT
    stats = opti.stats()
    status = str(stats.get("return_status", "unknown"))
    objective = float(value(opti.f))
    evaluations = sum(float(v) for k, v in stats.items() if k.startswith("t_wall_nlp_"))
    return Solve(status, status in CONVERGED, int(stats.get("iter_count", 0)), seconds, eps, objective,
                 evaluations), value
