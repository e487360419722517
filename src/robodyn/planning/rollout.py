"""Replay a plan's torques open loop in robodyn.simulate and measure how far the result lands from
the plan: the check that the optimised motion is one robodyn's own simulator reproduces.

The simulator holds each step's torque over the step, so a free-motion replay samples the
plan's torque interpolant at the middle of each step (second-order accurate in dt) and runs
RK4 at `substeps` steps per knot interval. A contact plan is replayed with robodyn's rigid
contact (velocity-level time stepping, the exact Coulomb cone by default) and the plan's
torque held over each interval, as backward Euler assumed.

An open-loop replay through impacts is sensitive to the step (an impact resolved at 10 ms lands
elsewhere than one resolved at the plan's 100 ms), so `feedback` = (kp, kd) adds a PD law on the
`actuated` dofs toward the plan's states (linear between knots) on top of the planned torques:
the check that the plan can be executed, as a robot would, rather than replayed blind.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..model.model import Model
from .result import Plan

Array = np.ndarray


@dataclass
class Replay:
    """The simulated states at the plan's knots and the errors against the plan (rad or m, per second)."""

    dt: float
    q: Array  # (K, nq) simulated configurations at the knots
    v: Array  # (K, nv)
    final_q_error: float  # max |q_sim(T) - q_plan(T)|
    final_v_error: float
    max_q_error: float  # over all knots


def replay(model: Model, plan: Plan, *, substeps: int = 20, contact=None, integrator: str | None = None,
           feedback: tuple[float, float] | None = None, actuated: Sequence[int] | None = None) -> Replay:
    """Simulate the plan's torques from its first state; `contact` a robodyn RigidContact or
    SoftContact for contact plans (then the torque is held over each interval); `feedback` (kp in
    N m/rad or N/m, kd in N m s/rad or N s/m) on the `actuated` velocity indices (default all)."""
    from ..simulation import simulate

    K = len(plan.t)
    h = plan.duration / (K - 1)
    dt = h / substeps
    offset = dt / 2 if contact is None else 1e-9 * h  # mid-step sample, or the interval's held torque
    integrator = integrator or ("rk4" if contact is None else "semi-implicit-euler")
    gains = np.zeros((2, model.nv))
    if feedback is not None:
        dofs = np.arange(model.nv) if actuated is None else np.asarray(actuated, dtype=int)
        gains[0, dofs], gains[1, dofs] = feedback

    def law(t, q, v, *_):
        tau = plan.torque(t + offset)
        if feedback is not None:
            q_ref = np.array([np.interp(t, plan.t, plan.q[:, i]) for i in range(model.nv)])
            v_ref = np.array([np.interp(t, plan.t, plan.v[:, i]) for i in range(model.nv)])
            tau = tau + gains[0] * (q_ref - q) + gains[1] * (v_ref - v)
        return tau

    traj = simulate(model, law, plan.q[0], plan.v[0], duration=plan.duration, dt=dt, integrator=integrator,
                    position_limits="ignore", torque_limits=False, contact=contact, advise=False)
    idx = np.arange(K) * substeps
    q, v = traj.q[idx], traj.v[idx]
    return Replay(dt, q, v, float(np.abs(q[-1] - plan.q[-1]).max()), float(np.abs(v[-1] - plan.v[-1]).max()),
                  float(np.abs(q - plan.q).max()))
