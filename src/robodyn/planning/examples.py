"""The shipped planning examples, used by `robodyn plan EXAMPLE`, examples/*.py and the tests.

panda:    the Panda from its home pose to a joint goal in 1 s, minimum effort (plus a small
          acceleration term) with its torque limits cut to 25% (so they bind), Hermite-Simpson
          on 21 knots; replayed open loop in robodyn.simulate (RK4).
push-box: a point finger pushes a 1 kg box 0.3 m along the ground and leaves it at rest
          (Posa et al. 2014: contact forces and the contact schedule found by the optimiser), 21
          knots over 2 s; replayed open loop with robodyn's rigid contact at the plan's step and
          at a tenth of it.
arm-push: a two-link arm (10 N m joints) pushes the same box 0.3 m with its tip in 1.5 s; the tip
          may also rest on the ground (a fourth candidate contact), which the optimiser uses.
          Replayed at a tenth of the plan's step, open loop and with a PD law on the joints
          toward the planned states on top of the planned torques.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataError, suggest
from ..model.model import Model
from .free import Limits, plan_motion
from .posa import plan_through_contact
from .result import Plan
from .rollout import Replay, replay
from .scenes import ArmPush, BoxPush

PANDA_OFFSET = np.array([0.4, 0.25, -0.3, 0.35, 0.3, -0.25, 0.4])  # rad, from the home pose


@dataclass
class Example:
    """A planned example: its model, plan, replays in the simulator (by label) and notes."""

    name: str
    model: Model | None  # None for a failed plan written by the command line
    plan: Plan
    replays: dict[str, Replay] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def summary(self) -> str:
        lines = [self.plan.summary(skip=("replay",))]
        for label, r in self.replays.items():
            lines.append(f"  replay ({label}): final configuration within {r.final_q_error:.3g}, velocity within "
                         f"{r.final_v_error:.3g} of the plan (max over knots {r.max_q_error:.3g})")
        lines += [f"  {n}" for n in self.notes]
        return "\n".join(lines)

    def save(self, out_dir: str | os.PathLike, plan_name: str = "plan.npz") -> list[Path]:
        """The plan as out_dir/plan_name and its plots (Plan.plot) in out_dir; the files written."""
        return [self.plan.save(Path(out_dir) / plan_name)] + self.plan.plot(out_dir)

    def report(self) -> str:
        """A short markdown report."""
        p = self.plan
        rows = [f"# Plan: {self.name}", "", f"Model `{p.model_name}`, {p.method} transcription, {len(p.t)} knots over "
                f"{p.duration:.3g} s.", "", "| solve | eps | IPOPT status | iterations | seconds |", "|---|---|---|---|---|"]
        rows += [f"| {i + 1} | {'-' if np.isnan(s.eps) else f'{s.eps:.0e}'} | {s.status} | {s.iterations} | {s.seconds:.2f} |" for i, s in enumerate(p.solves)]
        rows += ["", f"Total: {p.iterations} iterations, {p.seconds:.2f} s; cost {p.cost:.6g}.", "",
                 "| check | value |", "|---|---|"]
        rows += [f"| {k.replace('_', ' ')} | {v:.3g} |" for k, v in p.metrics.items() if not k.startswith("replay")]
        for label, r in self.replays.items():
            rows.append(f"| replay ({label}) final q error | {r.final_q_error:.3g} |")
            rows.append(f"| replay ({label}) final v error | {r.final_v_error:.3g} |")
        if self.notes:
            rows += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(rows) + "\n"


def contact_schedule(plan: Plan, threshold: float = 1e-3) -> dict[str, list[tuple[float, float]]]:
    """Per contact, the time intervals (s) of the knots where its normal force exceeds `threshold` N."""
    out = {}
    for j, name in enumerate(plan.contact_names):
        on, spans, start = plan.normal_force[:, j] > threshold, [], None
        for k, flag in enumerate(on):
            if flag and start is None:
                start = plan.t[k]
            if start is not None and (not flag or k == len(on) - 1):
                spans.append((float(start), float(plan.t[k if flag else k - 1])))
                start = None
        out[name] = spans
    return out


def panda(knots: int = 21, method: str = "hermite-simpson", verbose: bool = False) -> Example:
    from ..robots import load

    model = load("panda")
    q0 = model.named_configurations["home"]
    limits = Limits.of(model, effort_scale=0.25)
    plan = plan_motion(model, q0, q0 + PANDA_OFFSET, duration=1.0, knots=knots, method=method, limits=limits,
                       acceleration_weight=0.1, verbose=verbose)
    r = replay(model, plan, substeps=20)
    plan.metrics.update(replay_final_q_error=r.final_q_error, replay_final_v_error=r.final_v_error)
    at_limit = [model.joint_names[j] for j in np.flatnonzero(np.abs(plan.tau).max(0) >= limits.effort * (1 - 1e-4))]
    ex = Example("panda", model, plan, {f"RK4, dt = {r.dt:.3g} s": r})
    ex.notes.append(f"torque limits at 25% of the rated efforts; at their limit: {', '.join(at_limit) or 'none'}")
    return ex


def push_box(knots: int = 21, duration: float = 2.0, distance: float = 0.3, verbose: bool = False) -> Example:
    from ..contact import RigidContact

    scene = BoxPush()
    model = scene.model()
    plan = plan_through_contact(model, scene.contacts(), scene.start(model), actuated=["finger_x", "finger_z"],
                                goal={"box_x": distance}, knots=knots, duration=duration, verbose=verbose)
    ex = Example("push-box", model, plan)
    for substeps in (1, 10):
        r = replay(model, plan, substeps=substeps, contact=RigidContact(solver="ncp"))
        ex.replays[f"rigid contact, dt = {r.dt:.3g} s"] = r
        plan.metrics[f"replay_dt{substeps}_final_q_error"] = r.final_q_error
    for name, spans in contact_schedule(plan).items():
        ex.notes.append(f"{name} in contact: " + (", ".join(f"{a:.2f}-{b:.2f} s" for a, b in spans) or "never"))
    return ex


def arm_push(knots: int = 21, duration: float = 1.5, distance: float = 0.3, verbose: bool = False) -> Example:
    from ..contact import RigidContact

    scene = ArmPush()
    model = scene.model()
    plan = plan_through_contact(model, scene.contacts(), scene.start(model), actuated=list(scene.actuated),
                                goal={"box_x": distance}, knots=knots, duration=duration, verbose=verbose)
    ex = Example("arm-push", model, plan)
    joints = [model.joint_id(j) for j in scene.actuated]
    for label, feedback in (("open loop", None), ("PD 10 N m/rad, 0.5 N m s/rad", (10.0, 0.5))):
        r = replay(model, plan, substeps=10, contact=RigidContact(solver="ncp"), feedback=feedback, actuated=joints)
        ex.replays[f"rigid contact, dt = {r.dt:.3g} s, {label}"] = r
        key = "open_loop" if feedback is None else "tracked"
        plan.metrics[f"replay_{key}_final_q_error"] = r.final_q_error
        plan.metrics[f"replay_{key}_final_box_x"] = float(r.q[-1, model.joint_id("box_x")])
    ex.notes.append(f"replayed, the box ends at x = {plan.metrics['replay_open_loop_final_box_x']:.3f} m open loop, "
                    f"{plan.metrics['replay_tracked_final_box_x']:.3f} m with the PD law (planned: {distance:g} m)")
    for name, spans in contact_schedule(plan).items():
        ex.notes.append(f"{name} in contact: " + (", ".join(f"{a:.2f}-{b:.2f} s" for a, b in spans) or "never"))
    return ex


EXAMPLES: dict[str, Callable[..., Example]] = {"panda": panda, "push-box": push_box, "arm-push": arm_push}


def run_example(name: str, **options) -> Example:
    if name not in EXAMPLES:
        raise DataError(suggest(name, EXAMPLES, "planning example"))
    return EXAMPLES[name](**options)
