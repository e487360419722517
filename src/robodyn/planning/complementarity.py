"""Posa, Cantu and Tedrake (2014)'s complementarity constraints, relaxed by eps >= 0.

Per contact and knot, with gap phi, tangential velocity psi, normal force lambda_n, friction
lambda_t = beta_p - beta_m split along the two cone edges +t and -t, and gamma a slack equal to
the sliding speed |psi| while sliding (Stewart and Trinkle's polyhedral cone, exact in the plane):

    phi >= 0,                       lambda_n >= 0,             phi * lambda_n <= eps        (Signorini)
    gamma + psi >= 0,               beta_p >= 0,               (gamma + psi) * beta_p <= eps
    gamma - psi >= 0,               beta_m >= 0,               (gamma - psi) * beta_m <= eps
    mu lambda_n - beta_p - beta_m >= 0,  gamma >= 0,           (mu lambda_n - beta_p - beta_m) * gamma <= eps

At eps = 0 these are the contact conditions with maximum dissipation: no force at a distance,
friction inside the cone, and on the cone's edge opposite the sliding velocity when sliding.
The NLP is solved for a decreasing sequence of eps, each solve warm-started from the last.
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray

NAMES = ("signorini", "friction_positive", "friction_negative", "cone")


def pairs(phi, ln, psi, bp, bm, gamma, mu):
    """The four (a, b) complementarity pairs, each a, b >= 0 with a * b <= eps; any array type."""
    return ((phi, ln), (gamma + psi, bp), (gamma - psi, bm), (mu * ln - bp - bm, gamma))


def residuals(phi: Array, ln: Array, psi: Array, bp: Array, bm: Array, gamma: Array, mu: Array) -> dict[str, float]:
    """Largest product a * b and largest violation of a >= 0, b >= 0 for each pair (N m/s or N m),
    recomputed from a solution's numbers (mu per contact)."""
    out = {}
    for name, (a, b) in zip(NAMES, pairs(phi, ln, psi, bp, bm, gamma, mu), strict=True):
        out[f"{name}_product"] = float(np.max(np.abs(a * b))) if np.size(a) else 0.0
        out[f"{name}_violation"] = float(max(0.0, -np.min(a), -np.min(b))) if np.size(a) else 0.0
    return out
