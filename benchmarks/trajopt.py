"""Benchmark: how robodyn's dynamics enter the trajectory optimiser, measured in one run.

    python benchmarks/trajopt.py [--repeat 3] [--knots 21]

The Panda point to point of `robodyn plan panda` (home pose + a joint offset in 1 s, torque limits
at 25%, minimum effort plus a small acceleration term), transcribed the same way three times:

  symbolic, exact Hessian    RNEA as a CasADi SX graph (robodyn.planning.symbolic), IPOPT with
                             exact second derivatives (the default)
  symbolic, L-BFGS           the same graph, IPOPT's limited-memory Hessian
  callback, L-BFGS           robodyn's numba RNEA and its analytical Jacobian
                             (inverse_dynamics_derivatives) as a casadi.Callback; a callback has
                             no second derivatives, so L-BFGS

For each: IPOPT's status, iterations, wall time (CasADi set-up included; median of --repeat),
the time spent in function and derivative evaluations, the cost and its difference from the
exact-Hessian optimum; once with the example's small acceleration term and once with effort
alone (the light wrist joints then whip to exploit the coupling: a harder, worse-conditioned
problem). The machine is shared: read ratios.
Then the peer, like for like: Drake's DirectCollocation (pip `drake`, the `bench` extra) and
robodyn's Hermite-Simpson with midpoint_torque="linear" are the same transcription (cubic
states, first-order-hold torques, the dynamics at knots and midpoints), given the same problem:
the same Panda URDF (joint damping removed, as robodyn's default excludes it; Drake's dynamics
agree with robodyn.forward_dynamics to 2e-11), effort only (the exact integral of |u|^2 under
the hold), torque limits at 25%, position limits at the knots, the same initial guess. Drake
differentiates by autodiff and gives IPOPT no Hessian (L-BFGS), and SNOPT (an SQP method) is
run too; robodyn's default gives IPOPT the exact Hessian of its CasADi graph.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import machine  # noqa: E402

import robodyn  # noqa: E402
from robodyn.errors import PlanningError  # noqa: E402
from robodyn.info import markdown_table  # noqa: E402
from robodyn.planning import Limits, plan_motion  # noqa: E402
from robodyn.planning.examples import PANDA_OFFSET  # noqa: E402

VARIANTS = {"symbolic, exact Hessian": ("symbolic", "exact"), "symbolic, L-BFGS": ("symbolic", "limited-memory"),
            "callback, L-BFGS": ("callback", "limited-memory")}


def run(knots: int, method: str, dynamics: str, hessian: str, acceleration_weight: float):
    model = robodyn.load("panda")
    q0 = model.named_configurations["home"]
    try:
        return plan_motion(model, q0, q0 + PANDA_OFFSET, duration=1.0, knots=knots, method=method,
                           limits=Limits.of(model, effort_scale=0.25), acceleration_weight=acceleration_weight,
                           dynamics=dynamics, hessian=hessian, max_iterations=1000)
    except PlanningError as e:
        return e.plan


def drake_plan(model, q0, qf, duration: float, knots: int, effort, guess, solver: str) -> dict:
    """Drake's DirectCollocation of the same problem: {status, iterations, seconds, cost, q (K, 7)}."""
    import re
    import tempfile

    from pydrake.all import (
        DirectCollocation,
        IpoptSolver,
        MultibodyPlant,
        Parser,
        PiecewisePolynomial,
        SnoptSolver,
        SolverOptions,
    )

    urdf = re.sub(r"<collision.*?</collision>", "", model.with_joint_friction(viscous=np.zeros(model.nv)).to_urdf(),
                  flags=re.S)
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(model.root_name))
    for j in model.joint_names:
        plant.AddJointActuator(f"{j}_actuator", plant.GetJointByName(j))
    plant.Finalize()
    h = duration / (knots - 1)
    dircol = DirectCollocation(plant, plant.CreateDefaultContext(), knots, h, h,
                               plant.get_actuation_input_port().get_index())
    prog = dircol.prog()
    nv = model.nv
    I = np.eye(nv)
    Q = 2 * h / 3 * np.block([[I, I / 2], [I / 2, I]])  # 1/2 x'Qx = h/3 (u0.u0 + u0.u1 + u1.u1): the exact integral
    for k in range(knots):
        prog.AddBoundingBoxConstraint(-effort, effort, dircol.input(k))
        prog.AddBoundingBoxConstraint(model.lower, model.upper, dircol.state(k)[:nv])
        if k < knots - 1:
            prog.AddQuadraticCost(Q, np.zeros(2 * nv), np.concatenate([dircol.input(k), dircol.input(k + 1)]))
    x0, xf = np.r_[q0, np.zeros(nv)], np.r_[qf, np.zeros(nv)]
    prog.AddBoundingBoxConstraint(x0, x0, dircol.initial_state())
    prog.AddBoundingBoxConstraint(xf, xf, dircol.final_state())
    t, (qg, vg, ug) = np.linspace(0, duration, knots), guess
    dircol.SetInitialTrajectory(PiecewisePolynomial.FirstOrderHold(t, ug.T),
                                PiecewisePolynomial.FirstOrderHold(t, np.hstack([qg, vg]).T))
    options = SolverOptions()
    fd, log = tempfile.mkstemp(suffix=".txt")
    os.close(fd)
    if solver == "ipopt":
        impl = IpoptSolver()
        for key, value in (("tol", 1e-6), ("constr_viol_tol", 1e-9), ("mu_strategy", "adaptive"), ("max_iter", 3000),
                           ("print_level", 0), ("output_file", log), ("file_print_level", 3)):
            options.SetOption(impl.solver_id(), key, value)
    else:
        impl = SnoptSolver()
        options.SetOption(impl.solver_id(), "Print file", log)  # its iteration count is not in this file: n/a
    t0 = time.perf_counter()
    result = impl.Solve(prog, None, options)
    seconds = time.perf_counter() - t0
    with open(log, errors="replace") as f:
        text = f.read()
    os.unlink(log)
    found = re.findall(r"Number of Iterations\.*:\s*(\d+)" if solver == "ipopt" else r"No. of iterations\s+(\d+)", text)
    details = result.get_solver_details()
    status = details.ConvertStatusToString() if solver == "ipopt" else f"SNOPT info {details.info}"
    qs = np.array([result.GetSolution(dircol.state(k))[:nv] for k in range(knots)])
    return {"status": status, "iterations": found[-1] if found else "n/a", "seconds": seconds,
            "cost": result.get_optimal_cost(), "q": qs, "success": result.is_success()}


def compare_drake(repeat: int, knots: int) -> None:
    try:
        import pydrake  # noqa: F401
    except ModuleNotFoundError:
        print("\nDrake is not installed (pip install drake, or the bench extra): no peer comparison")
        return
    from robodyn.planning.free import _guess

    model = robodyn.load("panda")
    q0 = model.named_configurations["home"]
    qf = q0 + PANDA_OFFSET
    limits = Limits.of(model, effort_scale=0.25, velocity_scale=1e3)  # no velocity limits: Drake's bound knots only
    guess = _guess(model, q0, qf, knots, 1.0)
    guess = (*guess, robodyn.inverse_dynamics(model, *guess))
    rows, ours = [], []
    for _ in range(repeat):
        ours.append(plan_motion(model, q0, qf, duration=1.0, knots=knots, method="hermite-simpson",
                                midpoint_torque="linear", limits=limits))
    p = ours[0]
    ref = statistics.median(x.seconds for x in ours)
    rows.append(["robodyn (CasADi graph, IPOPT, exact Hessian)", p.status, str(p.iterations), f"{ref:.2f}", "1.0",
                 f"{p.cost:.6f}", "0"])
    for solver in ("ipopt", "snopt"):
        runs = [drake_plan(model, q0, qf, 1.0, knots, limits.effort, guess[:2] + guess[3:], solver)
                for _ in range(repeat)]
        r, seconds = runs[0], statistics.median(x["seconds"] for x in runs)
        rows.append([f"Drake DirectCollocation, {solver.upper()}", r["status"], str(r["iterations"]), f"{seconds:.2f}",
                     f"{seconds / ref:.1f}", f"{r['cost']:.6f}", f"{np.abs(r['q'] - p.q).max():.1e}"])
    print(f"\nLike for like with Drake: Hermite-Simpson with first-order-hold torques, {knots} knots, effort only, "
          "torque limits 25%")
    print(markdown_table(["planner", "status", "iterations", "seconds", "time ratio", "cost",
                          "max abs(q - q_robodyn) (rad)"], rows))


def main(repeat: int = 3, knots: int = 21) -> None:
    print(machine())
    rows = []
    for weight in (0.1, 0.0):
        for method in ("trapezoidal", "hermite-simpson"):
            best = None
            for label, (dynamics, hessian) in VARIANTS.items():
                plans = [run(knots, method, dynamics, hessian, weight) for _ in range(repeat)]
                seconds = statistics.median(p.seconds for p in plans)
                evaluations = statistics.median(p.solves[0].evaluation_seconds for p in plans)
                p = plans[0]
                best = best or (p.cost, seconds)
                rows.append([f"{weight:g}", method, label, p.status, str(p.iterations), f"{seconds:.2f}",
                             f"{evaluations:.2f}", f"{seconds / best[1]:.1f}", f"{p.cost:.6f}",
                             f"{abs(p.cost - best[0]) / best[0]:.1e}", f"{p.metrics['max_defect']:.1e}"])
    print(markdown_table(["acceleration weight", "transcription", "dynamics", "IPOPT status", "iterations", "seconds",
                          "of it in evaluations", "ratio", "cost", "cost rel. diff", "max defect"], rows))
    compare_drake(repeat, knots)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--knots", type=int, default=21)
    parser.add_argument("--drake-only", action="store_true", help="only the comparison with Drake")
    args = parser.parse_args()
    if args.drake_only:
        print(machine())
        compare_drake(args.repeat, args.knots)
    else:
        main(args.repeat, args.knots)
