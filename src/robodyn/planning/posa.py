"""Trajectory optimisation through contact: Posa, Cantu and Tedrake, "A direct method for trajectory
optimization of rigid bodies through contact" (IJRR 2014).

The contact forces are decision variables at every knot, next to the states and torques; the
complementarity conditions of complementarity.py (relaxed by eps) let the optimiser decide when
each candidate contact closes, slides or sticks, so no contact schedule is given. Time stepping
is backward Euler (collocation.backward_euler_defects) with forces held over each step, which
allows velocity jumps at impacts; the dynamics at knot k = 1..K-1:

    q_k = q_{k-1} + h v_k
    RNEA(q_k, v_k, (v_k - v_{k-1}) / h) = B u_k + sum_c J_c(q_k)^T (lambda_n n + lambda_t t)

minimise  effort_weight * h sum_k |u_k|^2 over q, v, u, lambda_n, beta_p, beta_m, gamma
subject to the dynamics, q_0, v_0 given, goal positions (and rest) at the last knot, position and
effort limits, and the complementarity pairs with eps taken through `eps_schedule` (each solve
warm-started from the previous one); the last eps is the one the results are reported at.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._inputs import positive
from ..errors import DataError, PlanningError
from ..model.model import Model
from . import collocation as col
from . import complementarity as cc
from .contact import PointOnPlane, contact_function, numeric_kinematics
from .free import check_grid
from .result import Plan
from .solve import ipopt_options, run
from .symbolic import inverse_dynamics_function, require_joint_chain

Array = np.ndarray

EPS_SCHEDULE = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8)


def _schedule(eps: Sequence[float]) -> tuple[float, ...]:
    eps = tuple(float(e) for e in eps)
    if not eps or any(not (np.isfinite(e) and e >= 0) for e in eps) or any(b > a for a, b in zip(eps, eps[1:], strict=False)):
        raise DataError(f"eps_schedule must be non-negative and non-increasing, got {eps}")
    return eps


@dataclass
class _Variables:
    """Decision variables: q, v (nv, K); u (na, K-1); lambda_n, beta_p, beta_m, gamma (nc, K-1); eps a parameter."""

    Q: ca.MX
    V: ca.MX
    U: ca.MX
    LN: ca.MX
    BP: ca.MX
    BM: ca.MX
    G: ca.MX
    eps: ca.MX


def _transcribe(opti: ca.Opti, model: Model, contacts: list[PointOnPlane], B: Array, K: int, h: float,
                max_slip_speed: float) -> _Variables:
    """Backward Euler dynamics with the contact forces, the relaxed complementarity pairs, face extents, limits."""
    nv, na, nc = model.nv, B.shape[1], len(contacts)
    x = _Variables(opti.variable(nv, K), opti.variable(nv, K), opti.variable(na, K - 1),
                   *(opti.variable(nc, K - 1) for _ in range(4)), opti.parameter())
    dq, acc = col.backward_euler_defects(h, x.Q, x.V)
    phi, _, psi_t, Qc, face = contact_function(model, contacts).map(K - 1)(x.Q[:, 1:], x.V[:, 1:], x.LN, x.BP - x.BM)
    rnea = inverse_dynamics_function(model).map(K - 1)
    opti.subject_to(ca.vec(dq) == 0)
    opti.subject_to(ca.vec(rnea(x.Q[:, 1:], x.V[:, 1:], acc) - B @ x.U - Qc) == 0)
    mu = np.array([c.mu for c in contacts])
    for a, b in cc.pairs(phi, x.LN, psi_t, x.BP, x.BM, x.G, mu):
        opti.subject_to(ca.vec(a) >= 0)
        opti.subject_to(ca.vec(b) >= 0)
        opti.subject_to(ca.vec(a * b) <= x.eps)
    opti.subject_to(ca.vec(x.G) <= max_slip_speed)  # gamma is free where lambda_n = 0: keep it finite
    for j, c in enumerate(contacts):
        if c.extent is not None:  # force only on the face: lambda_n (|s| - extent) <= 0
            opti.subject_to(ca.vec(x.LN[j, :] * (face[j, :] - c.extent)) <= 0)
            opti.subject_to(ca.vec(x.LN[j, :] * (-face[j, :] - c.extent)) <= 0)
    for k in range(nv):
        lo, hi = model.lower[k], model.upper[k]
        if np.isfinite(lo) or np.isfinite(hi):
            opti.subject_to(opti.bounded(lo, x.Q[k, :], hi))
    effort = model.effort_limit[np.argmax(B, axis=0)]  # of each actuated dof
    for i in np.flatnonzero(np.isfinite(effort)):
        opti.subject_to(opti.bounded(-effort[i], x.U[i, :], effort[i]))
    return x


def _relax(opti: ca.Opti, x: _Variables, schedule: tuple[float, ...], options: dict) -> tuple[list, object]:
    """One IPOPT solve per eps, each warm-started (primal and dual) from the last; stops at a failure."""
    solves, value, lam = [], None, None
    for e in schedule:
        opti.set_value(x.eps, e)
        if value is not None:
            opti.set_initial(opti.x, value(opti.x))
            opti.set_initial(opti.lam_g, lam)
        record, value = run(opti, options, eps=e)
        lam = value(opti.lam_g)
        solves.append(record)
        if not record.success:
            break
    return solves, value


def plan_through_contact(model: Model, contacts: Sequence[PointOnPlane], q0: ArrayLike, *, actuated: Sequence[str],
                         goal: Mapping[str, float], knots: int = 21, duration: float = 2.0,
                         v0: ArrayLike | None = None, final_rest: bool = True, effort_weight: float = 1.0,
                         eps_schedule: Sequence[float] = EPS_SCHEDULE, max_slip_speed: float = 10.0,
                         t: ArrayLike | None = None, tol: float = 1e-8, max_iterations: int = 1000,
                         verbose: bool = False) -> Plan:
    """Plan a motion through contact (module doc): from (q0, v0) to the joint positions `goal`
    (joint name -> rad or m), driving only the `actuated` joints (the others are passive).
    max_slip_speed (m/s) bounds the slack gamma, which the conditions leave free where a contact
    carries no force (it equals the sliding speed where one slides). effort_weight in 1/(N^2 s).

    Returns a Plan with method "backward-euler", its normal and friction forces (K, nc) (row 0,
    before the first step, is zero), gaps (K, nc) and metrics: max_defect (recomputed with
    robodyn.forward_dynamics and robodyn's frame Jacobians), complementarity (the largest product
    of the four pairs, recomputed from the solution) and each pair's residuals. DataError for
    inconsistent inputs; PlanningError with IPOPT's status and the last iterate otherwise.
    """
    require_joint_chain(model, "plan_through_contact")
    nv, K = model.nv, knots
    duration = positive("duration", duration)
    check_grid(K, t, (duration, duration))
    eps_schedule = _schedule(eps_schedule)
    max_slip_speed = positive("max_slip_speed", max_slip_speed)
    contacts = list(contacts)
    if not contacts:
        raise DataError("plan_through_contact needs at least one candidate contact")
    names = [c.name for c in contacts]
    if len(set(names)) != len(names):
        raise DataError(f"contact names must be unique, got {names}")
    for c in contacts:
        c.check(model)
    act = [model.joint_id(j) for j in actuated]  # ModelError naming an unknown joint
    if len(set(act)) != len(act):
        raise DataError(f"actuated joints repeat: {list(actuated)}")
    q0 = np.asarray(q0, dtype=float)
    v0 = np.zeros(nv) if v0 is None else np.asarray(v0, dtype=float)
    for name, x in (("q0", q0), ("v0", v0)):
        if x.shape != (nv,) or not np.all(np.isfinite(x)):
            raise DataError(f"{name} must be {nv} finite numbers, got shape {x.shape}")
    goals = {int(model.q_index[model.joint_id(j)]): float(x) for j, x in goal.items()}
    nc, h = len(contacts), duration / (K - 1)
    B = np.zeros((nv, len(act)))  # actuation: tau = B u
    for i, j in enumerate(act):
        B[int(model.v_index[j]), i] = 1.0
    phi0 = np.asarray(contact_function(model, contacts)(q0, v0, np.zeros(nc), np.zeros(nc))[0]).ravel()
    if np.any(phi0 < -1e-9):
        j = int(np.argmin(phi0))
        raise DataError(f"infeasible: q0 starts contact {names[j]!r} in penetration (gap {phi0[j]:.3g} m)")

    opti = ca.Opti()
    x = _transcribe(opti, model, contacts, B, K, h, max_slip_speed)
    opti.subject_to(x.Q[:, 0] == q0)
    opti.subject_to(x.V[:, 0] == v0)
    for i, value in goals.items():
        opti.subject_to(x.Q[i, -1] == value)
    if final_rest:
        opti.subject_to(x.V[:, -1] == 0)
    opti.minimize(effort_weight * col.right_rectangle(h, ca.horzcat(0, ca.sum1(x.U**2))))
    # the guess: the goal joints move linearly, the others stay, no contact force; the schedule is the optimiser's
    qK = q0.copy()
    for i, value in goals.items():
        qK[i] = value
    s = np.linspace(0.0, 1.0, K)
    opti.set_initial(x.Q, q0[:, None] * (1 - s) + qK[:, None] * s)
    opti.set_initial(x.V, np.tile(((qK - q0) / duration)[:, None], (1, K)))

    options = ipopt_options(tol=tol, constraint_tol=1e-10, max_iterations=max_iterations, expand=True,
                            verbose=verbose)
    solves, value = _relax(opti, x, eps_schedule, options)
    plan = _plan(model, contacts, value, x, B, h, solves)
    last = solves[-1]
    if not last.success:
        raise PlanningError(f"plan_through_contact: IPOPT stopped with status {last.status} at eps = {last.eps:g} "
                            f"(solve {len(solves)} of {len(eps_schedule)}); largest dynamics defect "
                            f"{plan.metrics['max_defect']:.3g}, complementarity {plan.metrics['complementarity']:.3g}"
                            " (the last iterate is attached as .plan)", last.status, plan)
    return plan


def _plan(model: Model, contacts: list[PointOnPlane], value, x: _Variables, B: Array, h: float, solves) -> Plan:
    """The Plan at the last iterate, with its metrics recomputed (`_check`)."""
    nv, K, nc, na = model.nv, x.Q.shape[1], len(contacts), B.shape[1]
    rows = lambda X, n: np.asarray(value(X)).reshape(n, -1).T  # noqa: E731 - (n, m) -> (m, n)
    q, v, u = rows(x.Q, nv), rows(x.V, nv), rows(x.U, na)
    bp, bm, gamma = rows(x.BP, nc), rows(x.BM, nc), rows(x.G, nc)
    zero = np.zeros((1, nc))
    plan = Plan(model.name, "backward-euler", np.linspace(0.0, h * (K - 1), K), q, v,
                np.vstack([np.zeros(nv), np.diff(v, axis=0) / h]), np.vstack([B @ u[0], u @ B.T]),
                tuple(model.joint_names), contact_names=tuple(c.name for c in contacts),
                normal_force=np.vstack([zero, rows(x.LN, nc)]), friction_force=np.vstack([zero, bp - bm]),
                gap=np.array([[numeric_kinematics(model, c, q[k], v[k])[0] for c in contacts] for k in range(K)]),
                solves=solves, cost=solves[-1].objective)
    _check(model, contacts, plan, B, np.array([c.mu for c in contacts]), u, bp, bm, gamma)
    return plan


def _check(model: Model, contacts, plan: Plan, B, mu, u, bp, bm, gamma) -> None:
    """Metrics recomputed from the solution's numbers with robodyn's own dynamics and kinematics."""
    from ..dynamics import forward_dynamics
    from ..kinematics import frame_pose

    K, nc = len(plan.t), len(contacts)
    h = plan.duration / (K - 1)
    defect, psi = 0.0, np.zeros((K - 1, nc))
    for k in range(1, K):
        tau = B @ u[k - 1]
        for j, c in enumerate(contacts):
            _, _, psi[k - 1, j], J = numeric_kinematics(model, c, plan.q[k], plan.v[k])
            Tb = np.eye(4) if c.plane_frame is None else frame_pose(model, plan.q[k], c.plane_frame)
            n, t = Tb[:3, :3] @ np.asarray(c.normal), Tb[:3, :3] @ np.asarray(c.tangent)
            tau = tau + J.T @ (plan.normal_force[k, j] * n + plan.friction_force[k, j] * t)
        acc = forward_dynamics(model, plan.q[k], plan.v[k], tau)
        defect = max(defect, np.abs(plan.v[k] - plan.v[k - 1] - h * acc).max(),
                     np.abs(plan.q[k] - plan.q[k - 1] - h * plan.v[k]).max())
    res = cc.residuals(plan.gap[1:], plan.normal_force[1:], psi, bp, bm, gamma, mu)
    plan.metrics["max_defect"] = float(defect)
    plan.metrics["complementarity"] = max(res[f"{n}_product"] for n in cc.NAMES)
    plan.metrics["complementarity_violation"] = max(res[f"{n}_violation"] for n in cc.NAMES)
    plan.metrics.update(res)
