"""Direct collocation of free motion (no contact): minimum effort and time, joint-space or
end-effector goals, under torque, position and velocity limits.

    minimise   w_effort * integral |tau|^2 dt  +  w_time * T  [+ w_target |p_frame(q_K) - target|^2]
    over       q, v, a, tau at K knots (and midpoints for Hermite-Simpson), T when the time is free
    subject to tau_k = RNEA(q_k, v_k, a_k)                  (inverse dynamics at every knot)
               collocation defects = 0                      (collocation.py)
               lower <= q <= upper, |v| <= v_max, |tau| <= tau_max
               q_0 = q0, v_0 = v0; q_K = qf and/or p_frame(q_K) = target; v_K = vf

The dynamics enter in inverse form: the accelerations are decision variables and RNEA (cheaper
and sparser than ABA, no M^-1) ties them to the torques, which is the forward dynamics at the
knots whenever M(q) is invertible; tests recompute the defects with robodyn.forward_dynamics.

Design choice, measured (benchmarks/trajopt.py: the Panda of `robodyn plan panda`, 21 knots,
medians of 3 on this shared 2-core machine; wall time with CasADi's set-up):
  dynamics="symbolic": RNEA as a CasADi SX graph from any Model (symbolic.py, about 1300
                       instructions for the Panda), IPOPT with the exact Hessian;
  dynamics="callback": robodyn's numba RNEA and its analytical Jacobian
                       (inverse_dynamics_derivatives) as a casadi.Callback; no second
                       derivatives, so IPOPT's L-BFGS Hessian.
  With the example's small acceleration term: trapezoidal 9 iterations 0.40 s (symbolic) against
  30 iterations 0.42 s (callback); Hermite-Simpson 12 iterations 1.56 s against 42 iterations
  0.83 s. Per iteration the compiled kernels are the cheaper evaluation (CasADi interprets the
  graph), so on an easy problem the callback is level or up to 2x faster.
  Effort alone (the light wrist joints whip to exploit the coupling, an ill-conditioned problem):
  trapezoidal 15 iterations 0.39 s against 966 iterations 22.8 s (59x); Hermite-Simpson 18
  iterations 2.8 s against no convergence in 1000 iterations (25 s).
The exact Hessian, which a callback with first derivatives cannot give, is what keeps IPOPT at
10-20 iterations whatever the conditioning, so the symbolic graph is the default; the callback
stays an option and a cross-check (both reach the same optimum to 1e-11 where both converge).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._inputs import positive
from ..errors import DataError, PlanningError
from ..model.model import Model
from . import collocation as col
from .callback import InverseDynamicsCallback
from .result import Plan
from .solve import ipopt_options, run
from .symbolic import frame_position, inverse_dynamics_function, require_joint_chain

Array = np.ndarray


@dataclass(frozen=True)
class Limits:
    """Bounds the plan must respect: positions (nv,) rad or m, speeds (nv,) and efforts (nv,) as magnitudes."""

    lower: Array
    upper: Array
    velocity: Array
    effort: Array

    @classmethod
    def of(cls, model: Model, *, velocity_scale: float = 1.0, effort_scale: float = 1.0, lower: ArrayLike | None = None,
           upper: ArrayLike | None = None, velocity: ArrayLike | None = None,
           effort: ArrayLike | None = None) -> Limits:
        """The model's limits (scaled), each replaceable by an array of nv values."""
        def pick(name, given, default):
            x = np.asarray(default if given is None else given, dtype=float)
            x = np.full(model.nv, float(x)) if x.ndim == 0 else x
            if x.shape != (model.nv,) or np.any(np.isnan(x)):
                raise DataError(f"limits: {name} must be {model.nv} numbers (one per joint of {model.name!r}), "
                                f"got shape {x.shape}")
            return x

        lo, hi = pick("lower", lower, model.lower), pick("upper", upper, model.upper)
        vel = pick("velocity", velocity, positive("velocity_scale", velocity_scale) * model.velocity_limit)
        eff = pick("effort", effort, positive("effort_scale", effort_scale) * model.effort_limit)
        for name, x in (("velocity", vel), ("effort", eff)):
            bad = np.flatnonzero(~(x > 0))
            if len(bad):
                raise DataError(f"limits: {name} limit of joint {model.joint_names[bad[0]]!r} is {x[bad[0]]}, "
                                "it must be positive")
        bad = np.flatnonzero(lo > hi)
        if len(bad):
            j = bad[0]
            raise DataError(f"limits: joint {model.joint_names[j]!r} has lower limit {lo[j]} above upper {hi[j]}")
        return cls(lo, hi, vel, eff)


def _vector(model: Model, name: str, x: ArrayLike | None, default: Array) -> Array:
    x = default if x is None else np.asarray(x, dtype=float)
    if x.shape != (model.nv,) or not np.all(np.isfinite(x)):
        raise DataError(f"{name} must be {model.nv} finite numbers (one per joint of {model.name!r}), got "
                        f"{np.shape(x)}")
    return x


def check_feasible(model: Model, limits: Limits, q0: Array, v0: Array, qf: Array | None, vf: Array,
                   duration: tuple[float, float]) -> None:
    """DataError naming the joint and constraint when the boundary values violate the limits, or a
    joint must move farther than its velocity limit allows in the longest duration."""
    names = model.joint_names
    for label, q in (("q0", q0), ("qf", qf)):
        if q is None:
            continue
        for j in range(model.nv):
            if not limits.lower[j] <= q[j] <= limits.upper[j]:
                raise DataError(f"infeasible: {label} puts joint {names[j]!r} at {q[j]:.4g}, outside its position "
                                f"limits [{limits.lower[j]:.4g}, {limits.upper[j]:.4g}]")
    for label, v in (("v0", v0), ("vf", vf)):
        j = int(np.argmax(np.abs(v) - limits.velocity))
        if abs(v[j]) > limits.velocity[j]:
            raise DataError(f"infeasible: {label} gives joint {names[j]!r} speed {v[j]:.4g}, beyond its velocity "
                            f"limit {limits.velocity[j]:.4g}")
    if qf is not None:
        need = np.abs(qf - q0) / duration[1]
        j = int(np.argmax(need - limits.velocity))
        if need[j] > limits.velocity[j]:
            raise DataError(f"infeasible: joint {names[j]!r} must move {abs(qf[j] - q0[j]):.4g} in at most "
                            f"{duration[1]:.4g} s, a mean speed of {need[j]:.4g} beyond its velocity limit "
                            f"{limits.velocity[j]:.4g}")


def _durations(duration: float | tuple[float, float]) -> tuple[float, float]:
    if np.ndim(duration) == 0:
        d = positive("duration", float(duration))
        return d, d
    lo, hi = (float(x) for x in duration)
    if not (0 < lo <= hi and np.isfinite(hi)):
        raise DataError(f"duration: a free time needs bounds 0 < lower <= upper < inf, got ({lo}, {hi})")
    return lo, hi


def check_grid(knots: int, t: ArrayLike | None, duration: tuple[float, float]) -> None:
    """DataError for fewer than 3 knots, or time stamps `t` that disagree with the knots and duration
    (this transcription uses one uniform step h = T / (K - 1))."""
    if int(knots) != knots or knots < 3:
        raise DataError(f"knots must be an integer >= 3, got {knots!r}")
    if t is None:
        return
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) != knots:
        got = len(t) if t.ndim == 1 else f"an array of shape {t.shape} for"
        raise DataError(f"time stamps: {got} values for {knots} knots; give one per knot")
    h = np.diff(t)
    if np.any(h <= 0):
        raise DataError(f"time stamps must increase; step {int(np.argmax(h <= 0))} is {h[h <= 0][0]:g} s")
    if np.ptp(h) > 1e-9 * max(h.max(), 1.0):
        k = int(np.argmax(np.abs(h - h[0])))
        raise DataError(f"time stamps: step {k} is {h[k]:.6g} s but step 0 is {h[0]:.6g} s; the knots must be "
                        "uniform (h = duration / (knots - 1))")
    if duration[0] == duration[1] and abs(t[-1] - t[0] - duration[0]) > 1e-9 * duration[0]:
        raise DataError(f"time stamps span {t[-1] - t[0]:.6g} s but duration is {duration[0]:.6g} s")


def _guess(model: Model, q0: Array, qf: Array, K: int, T: float) -> tuple[Array, Array, Array]:
    """A smooth rest-to-rest (cubic) path q0 -> qf with its v and a (K, nv)."""
    s = np.linspace(0.0, 1.0, K)[:, None]
    q = q0 + (qf - q0) * (3 * s**2 - 2 * s**3)
    v = (qf - q0) * (6 * s - 6 * s**2) / T
    a = (qf - q0) * (6 - 12 * s) / T**2
    return q, v, a


@dataclass
class _Variables:
    """The NLP's decision variables (nv, K) and the midpoint values (nv, K-1) of Hermite-Simpson."""

    Q: ca.MX
    V: ca.MX
    A: ca.MX
    U: ca.MX
    T: ca.MX | float
    mid: tuple | None = None  # (q_c expression, V_c, A_c, U_c variable or expression)
    dynamics: ca.Function | None = None  # kept alive: CasADi holds no Python reference to a Callback


def _transcribe(opti: ca.Opti, model: Model, method: str, K: int, T, dynamics: str, midpoint_torque: str,
                w_effort: Array, acceleration_weight: float) -> tuple[_Variables, ca.MX]:
    """Variables, RNEA at the knots (and midpoints), the collocation defects; returns (variables, effort integral)."""
    nv = model.nv
    x = _Variables(*(opti.variable(nv, K) for _ in range(4)), T)
    h = T / (K - 1)
    rnea = InverseDynamicsCallback(model) if dynamics == "callback" else inverse_dynamics_function(model)
    mapped = (lambda n: rnea.map(n, "serial")) if dynamics == "callback" else rnea.map
    x.dynamics = rnea

    def integrand(U, A):  # w |tau|^2 + w_a |a|^2 per knot, (1, n)
        return ca.mtimes(w_effort[None, :], U**2) + acceleration_weight * ca.sum1(A**2)

    opti.subject_to(ca.vec(mapped(K)(x.Q, x.V, x.A) - x.U) == 0)
    if method == "trapezoidal":
        dq, dv = col.trapezoidal_defects(h, x.Q, x.V, x.A)
        effort = col.trapezoid(h, integrand(x.U, x.A))
    else:
        Vc, Ac = opti.variable(nv, K - 1), opti.variable(nv, K - 1)
        Uc = opti.variable(nv, K - 1) if midpoint_torque == "free" else (x.U[:, :-1] + x.U[:, 1:]) / 2
        qc, vc = col.hermite_simpson_midpoints(h, x.Q, x.V, x.A)
        opti.subject_to(ca.vec(Vc - vc) == 0)
        opti.subject_to(ca.vec(mapped(K - 1)(qc, Vc, Ac) - Uc) == 0)
        dq, dv = col.hermite_simpson_defects(h, x.Q, x.V, x.A, Vc, Ac)
        effort = col.simpson(h, integrand(x.U, x.A), integrand(Uc, Ac))
        x.mid = (qc, Vc, Ac, Uc)
    opti.subject_to(ca.vec(dq) == 0)
    opti.subject_to(ca.vec(dv) == 0)
    return x, effort


def _limit(opti: ca.Opti, x: _Variables, limits: Limits, midpoint_torque: str) -> None:
    """Position, velocity and effort bounds at the knots (velocity and free torques at the midpoints too)."""
    def bound(X, lo, hi):
        for j in range(len(lo)):
            if np.isfinite(lo[j]) or np.isfinite(hi[j]):
                opti.subject_to(opti.bounded(lo[j], X[j, :], hi[j]))

    bound(x.Q, limits.lower, limits.upper)
    bound(x.V, -limits.velocity, limits.velocity)
    bound(x.U, -limits.effort, limits.effort)
    if x.mid is not None:
        bound(x.mid[1], -limits.velocity, limits.velocity)
        if midpoint_torque == "free":
            bound(x.mid[3], -limits.effort, limits.effort)


def _initialise(opti: ca.Opti, x: _Variables, model: Model, q0: Array, qf: Array, T: float, midpoint_torque: str) -> None:
    """A cubic rest-to-rest path q0 -> qf and its inverse-dynamics torques as the starting point."""
    from ..dynamics import inverse_dynamics

    K = x.Q.shape[1]
    qg, vg, ag = _guess(model, q0, qf, K, T)
    ug = inverse_dynamics(model, qg, vg, ag)
    for X, value in ((x.Q, qg), (x.V, vg), (x.A, ag), (x.U, ug)):
        opti.set_initial(X, value.T)
    if x.mid is not None:
        opti.set_initial(x.mid[1], (vg[:-1] + vg[1:]).T / 2)
        opti.set_initial(x.mid[2], (ag[:-1] + ag[1:]).T / 2)
        if midpoint_torque == "free":
            opti.set_initial(x.mid[3], (ug[:-1] + ug[1:]).T / 2)
    if not isinstance(x.T, float):
        opti.set_initial(x.T, T)


def plan_motion(model: Model, q0: ArrayLike, qf: ArrayLike | None = None, *, duration: float | tuple = 1.0,
                knots: int = 21, method: str = "trapezoidal", v0: ArrayLike | None = None,
                vf: ArrayLike | None = None, limits: Limits | None = None, target: tuple[str, ArrayLike] | None = None,
                target_weight: float | None = None, effort_weight: float | ArrayLike = 1.0,
                acceleration_weight: float = 0.0, time_weight: float = 0.0, t: ArrayLike | None = None,
                midpoint_torque: str = "free", dynamics: str = "symbolic", hessian: str | None = None,
                tol: float = 1e-6, max_iterations: int = 500, verbose: bool = False) -> Plan:
    """Plan a motion from (q0, v0) to qf and/or an end-effector `target` = (frame, position (3,) m).

    duration: T in s, or (T_min, T_max) to let the optimiser choose T (with time_weight > 0, 1/s,
    for minimum time). target_weight None makes the target a hard constraint, a number a cost
    (1/m^2). vf defaults to rest. t: optional time stamps (K,), which must be uniform and span T.
    effort_weight: the weight (1/(N m)^2 s, one or per joint) of the effort integral; 1 / effort
    limit^2 per joint makes it the integral of the squared fractions of the limits.
    acceleration_weight: a smoothing term, the integral of |a|^2 (weight in (N m)^2 s^4 / rad^2, to
    compare with the effort's), which keeps light joints from whipping to exploit the coupling.
    midpoint_torque (Hermite-Simpson): "free", a decision variable (quadratic torques); "linear",
    the mean of its knots (a first-order hold, as Drake's DirectCollocation).
    dynamics: "symbolic" (CasADi graph, exact Hessian) or "callback" (robodyn's kernels, L-BFGS).
    Raises DataError for inconsistent inputs or boundary values outside the limits (naming the
    joint), PlanningError with IPOPT's status, the active limits and the last iterate (``.plan``)
    when IPOPT does not converge.
    """
    require_joint_chain(model, "plan_motion")
    for name, value, choices in (("method", method, col.METHODS), ("midpoint_torque", midpoint_torque, ("free", "linear")),
                                 ("dynamics", dynamics, ("symbolic", "callback"))):
        if value not in choices:
            raise DataError(f"{name} must be one of {list(choices)}, got {value!r}")
    hessian = hessian or ("exact" if dynamics == "symbolic" else "limited-memory")
    if hessian not in ("exact", "limited-memory") or (dynamics == "callback" and hessian == "exact"):
        raise DataError(f"hessian must be 'exact' (symbolic dynamics only) or 'limited-memory', got {hessian!r}")
    nv, K = model.nv, knots
    w_effort = np.broadcast_to(np.asarray(effort_weight, dtype=float), (nv,))
    if not np.all(np.isfinite(w_effort) & (w_effort >= 0)):
        raise DataError(f"effort_weight must be non-negative, one number or {nv}, got {effort_weight!r}")
    Tlo, Thi = _durations(duration)
    check_grid(K, t, (Tlo, Thi))
    q0 = _vector(model, "q0", q0, None)
    v0 = _vector(model, "v0", v0, np.zeros(nv))
    vf = _vector(model, "vf", vf, np.zeros(nv))
    qf = None if qf is None else _vector(model, "qf", qf, None)
    if qf is None and target is None:
        raise DataError("plan_motion needs a goal: qf, target=(frame, position), or both")
    limits = limits or Limits.of(model)
    check_feasible(model, limits, q0, v0, qf, vf, (Tlo, Thi))
    if target is not None:
        frame, goal = target
        model.frame_id(frame)  # ModelError naming the frame
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise DataError(f"target position must be 3 finite numbers (m), got {np.shape(goal)}")

    opti = ca.Opti()
    x, cost = _transcribe(opti, model, method, K, opti.variable() if Thi > Tlo else Tlo, dynamics, midpoint_torque,
                          w_effort, acceleration_weight)
    _limit(opti, x, limits, midpoint_torque)
    opti.subject_to(x.Q[:, 0] == q0)
    opti.subject_to(x.V[:, 0] == v0)
    opti.subject_to(x.V[:, -1] == vf)
    if qf is not None:
        opti.subject_to(x.Q[:, -1] == qf)
    if target is not None:
        p_end = frame_position(model, x.Q[:, -1], frame)
        if target_weight is None:
            opti.subject_to(p_end == goal)
        else:
            cost = cost + target_weight * ca.sumsqr(p_end - goal)
    if Thi > Tlo:
        opti.subject_to(opti.bounded(Tlo, x.T, Thi))
        cost = cost + time_weight * x.T
    opti.minimize(cost)
    _initialise(opti, x, model, q0, qf if qf is not None else q0, float(np.sqrt(Tlo * Thi)), midpoint_torque)

    record, value = run(opti, ipopt_options(tol=tol, max_iterations=max_iterations, hessian=hessian, expand=False,
                                            verbose=verbose))
    T = float(value(x.T)) if Thi > Tlo else Tlo
    knot = lambda X: np.asarray(value(X)).T.reshape(-1, nv)  # noqa: E731 - (nv, n) -> (n, nv)
    plan = Plan(model.name, method, np.linspace(0.0, T, K), knot(x.Q), knot(x.V), knot(x.A), knot(x.U),
                tuple(model.joint_names), solves=[record], cost=record.objective)
    if x.mid is not None:
        plan.midpoints = {k: knot(m) for k, m in zip(("q", "v", "a", "tau"), x.mid, strict=True)}
    plan.metrics["max_defect"] = max_defect(model, plan)
    if target is not None:
        from ..kinematics import frame_pose

        plan.metrics["target_error_m"] = float(np.linalg.norm(frame_pose(model, plan.q[-1], frame)[:3, 3] - goal))
    if not record.success:
        raise PlanningError(f"plan_motion: IPOPT stopped with status {record.status} after {record.iterations} "
                            f"iterations; {diagnose(model, plan, limits, qf, vf)}", record.status, plan)
    return plan


def max_defect(model: Model, plan: Plan) -> float:
    """Largest collocation defect with the accelerations recomputed by robodyn.forward_dynamics from
    the planned (q, v, tau) at the knots (and midpoints): an independent check of the plan."""
    from ..dynamics import forward_dynamics

    h = plan.duration / (len(plan.t) - 1)
    acc = forward_dynamics(model, plan.q, plan.v, plan.tau)
    if plan.method == "trapezoidal":
        dq, dv = col.trapezoidal_defects(h, plan.q.T, plan.v.T, acc.T)
    else:
        mid = plan.midpoints
        qc, vc = col.hermite_simpson_midpoints(h, plan.q.T, plan.v.T, acc.T)
        acc_c = forward_dynamics(model, np.ascontiguousarray(qc.T), mid["v"], mid["tau"])
        dq, dv = col.hermite_simpson_defects(h, plan.q.T, plan.v.T, acc.T, mid["v"].T, acc_c.T)
        dq = np.concatenate([dq, vc - mid["v"].T], axis=1)
    return float(max(np.abs(dq).max(), np.abs(dv).max()))


def diagnose(model: Model, plan: Plan, limits: Limits, qf: Array | None, vf: Array) -> str:
    """Which constraints the last iterate violates most, and which limits it presses against."""
    parts = [f"largest dynamics defect {plan.metrics.get('max_defect', np.nan):.3g}"]
    if qf is not None:
        e = np.abs(plan.q[-1] - qf)
        parts.append(f"final configuration off by {e.max():.3g} (joint {model.joint_names[int(np.argmax(e))]!r})")
    if "target_error_m" in plan.metrics:
        parts.append(f"end-effector target missed by {plan.metrics['target_error_m']:.3g} m")
    active = []
    for label, X, hi in (("effort", np.abs(plan.tau), limits.effort), ("velocity", np.abs(plan.v), limits.velocity)):
        frac = np.mean(X >= hi * (1 - 1e-3), axis=0)
        active += [f"{label} limit of {model.joint_names[j]!r} on {100 * frac[j]:.0f}% of knots"
                   for j in np.flatnonzero(frac > 0)]
    for label, side in (("lower", limits.lower), ("upper", limits.upper)):
        at = np.isfinite(side) & np.any(np.abs(plan.q - side) < 1e-4, axis=0)
        active += [f"{label} position limit of {model.joint_names[j]!r}" for j in np.flatnonzero(at)]
    parts.append("active at the last iterate: " + (", ".join(active) if active else "no limit"))
    return "; ".join(parts) + " (the last iterate is attached as .plan)"
