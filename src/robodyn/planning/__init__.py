"""Trajectory optimisation: direct collocation of free motion and Posa's method through contact.

    from robodyn.planning import plan_motion, Limits
    plan = plan_motion(model, q0, qf, duration=1.0, knots=21, method="hermite-simpson",
                       limits=Limits.of(model, effort_scale=0.5))
    plan.summary(); plan.save("plan.npz"); plan.plot("plots/")

Modules: symbolic (RNEA and kinematics as a CasADi graph from any Model), callback (robodyn's
compiled RNEA and its analytical Jacobian as a CasADi Callback), collocation (the defect and
quadrature formulas), free (plan_motion), contact (point-on-plane candidate contacts),
complementarity (Posa's relaxed conditions), posa (plan_through_contact), solve (IPOPT via
CasADi), result (Plan), rollout (replay in robodyn.simulate), scenes and examples. Needs the `plan` extra
(``pip install robodyn[plan]``: CasADi, whose wheel bundles IPOPT).
"""

from __future__ import annotations

import importlib

_EXPORTS = {"PointOnPlane": "contact", "Limits": "free", "plan_motion": "free", "plan_through_contact": "posa",
            "Replay": "rollout", "replay": "rollout", "Plan": "result", "Solve": "result"}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """Lazy imports: `robodyn plan`'s parser is built without importing CasADi."""
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    try:
        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
    except ModuleNotFoundError as e:
        if e.name != "casadi":
            raise
        raise ModuleNotFoundError("robodyn.planning needs CasADi (its wheel bundles IPOPT): "
                                  "pip install 'robodyn[plan]'", name="casadi") from None
    return getattr(module, name)
