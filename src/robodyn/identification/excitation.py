"""Excitation trajectories: finite Fourier series (Swevers et al. 1997) optimised so that the
base regressor along them is well conditioned.

Per joint i, with harmonics l = 1..L and w = 2 pi / period,
    qd_i(t) = sum_l a_il cos(l w t) + b_il sin(l w t),
    q_i(t) = c_i + sum_l a_il / (l w) sin(l w t) - b_il / (l w) cos(l w t).
Rest at t = 0 (and so at the end of each period) fixes a_i1 = -sum_{l>1} a_il (zero velocity)
and b_i1 = -sum_{l>1} l b_il (zero acceleration); c_i puts q_i(0) at the start pose. Any
remaining coefficients are a shape; the shape is scaled to the largest amplitude within the
position (about the start pose, with a margin), velocity and acceleration limits, so the search
over shapes is unconstrained. The objective is the log condition number of the base
regressor sampled along one period.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from .._files import atomic_write_text
from .._inputs import Seed, generator
from ..control.references import FourierReference, fourier_at_rest
from ..errors import DataError
from ..model.model import Model
from .base import BaseParameters, find_base_parameters
from .regression import base_regressor

Array = np.ndarray


@dataclass
class ExcitationLimits:
    """Bounds an excitation must respect, per joint: positions (rad or m), velocities and
    accelerations (per s, per s^2); `of(model)` derives them from the model's limits."""

    lower: Array
    upper: Array
    velocity: Array
    acceleration: Array

    @classmethod
    def of(cls, model: Model, velocity_scale: float = 0.8, acceleration=5.0, position_margin: float = 0.1):
        """Limits from a model: joint ranges shrunk by `position_margin` rad, velocity limits scaled,
        and an acceleration bound (rad/s^2, scalar or per joint)."""
        lower, upper = model.lower + position_margin, model.upper - position_margin
        lower = np.where(np.isfinite(lower), lower, -np.pi)
        upper = np.where(np.isfinite(upper), upper, np.pi)
        vel = np.where(np.isfinite(model.velocity_limit), model.velocity_limit, 3.0) * velocity_scale
        acc = np.broadcast_to(np.asarray(acceleration, dtype=float), (model.nv,)).copy()
        return cls(lower, upper, vel, acc)

    def fourier_at_rest(self, q_start: Array, shape: Array, period: float, harmonics: int) -> FourierReference:
        """The Fourier trajectory of coefficient shape `shape` from q_start, at rest at t = 0, scaled to these limits."""
        return fourier_at_rest(q_start, shape, period, self.lower, self.upper, self.velocity, self.acceleration,
                               harmonics)


def regressor_condition(model: Model, base: BaseParameters, ref: FourierReference, samples: int = 100) -> float:
    """Condition number of the base regressor stacked at `samples` times of one period."""
    t = np.linspace(0.0, ref.period, samples, endpoint=False)
    q, v, a = ref.evaluate(t)
    W = base_regressor(model, base, q, v, a).reshape(-1, base.count)
    s = np.linalg.svd(W, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else np.inf


@dataclass
class Excitation:
    """A designed excitation: the Fourier `reference`, its base regressor's condition number, the
    median condition number of random trajectories in the same limits, the base parameters it
    was designed for and the optimiser's iterations."""

    reference: FourierReference
    condition: float
    random_condition: float
    base: BaseParameters
    iterations: int

    def summary(self) -> str:
        """One line: harmonics, period, and the condition number against random trajectories'."""
        r = self.reference
        return (f"excitation: {r.harmonics} harmonics, period {r.period:g} s; base regressor condition number "
                f"{self.condition:.4g} (a random Fourier trajectory within the same limits: {self.random_condition:.4g}, "
                f"{self.random_condition / self.condition:.1f}x higher)")

    def to_dict(self, robot: str) -> dict:
        """The Fourier coefficients (q(t) = q0 + sum_k a_k sin + b_k cos, see FourierReference) and conditioning."""
        r = self.reference
        return {"robot": robot, "period": r.period, "harmonics": r.harmonics, "q0": r.q0.tolist(), "a": r.a.tolist(),
                "b": r.b.tolist(), "condition_number": self.condition, "random_condition_number": self.random_condition}

    def save_json(self, path, robot: str) -> Path:
        """`to_dict` as JSON, written atomically."""
        return atomic_write_text(path, json.dumps(self.to_dict(robot), indent=1))


def random_excitation(model: Model, q_start: Array, period: float, harmonics: int, limits: ExcitationLimits,
                      seed: Seed = 0, *, rng: Seed = None) -> FourierReference:
    """A random Fourier trajectory at rest at t = 0, scaled to the limits; seed: an int or a numpy
    Generator (rng: its deprecated name)."""
    g = generator(seed, "random_excitation", rng, default=0)
    return limits.fourier_at_rest(q_start, g.normal(size=2 * model.nv * (harmonics - 1)), period, harmonics)


def design_excitation(model: Model, period: float = 10.0, harmonics: int = 5, *, q_start=None,
                      limits: ExcitationLimits | None = None, base: BaseParameters | None = None,
                      samples: int = 60, restarts: int = 2, max_iterations: int = 4, seed: int = 0,
                      friction: bool = True) -> Excitation:
    """Optimise a Fourier excitation for the condition number of the base regressor (see module doc)."""
    if harmonics < 2:
        raise DataError("an excitation at rest at both ends needs at least 2 harmonics")
    if restarts < 1:
        raise DataError(f"design_excitation needs restarts >= 1 (optimisations from random starts), got {restarts}")
    if model.has_free_joint:
        raise DataError("excitation design works in joint space and needs a fixed-base model")
    n = model.nv
    q_start = model.home_configuration() if q_start is None else np.asarray(q_start, float)
    limits = limits or ExcitationLimits.of(model)
    if np.any(q_start < limits.lower) or np.any(q_start > limits.upper):
        j = int(np.argmax((q_start < limits.lower) | (q_start > limits.upper)))
        raise DataError(f"start pose of {model.joint_names[j]!r} ({q_start[j]:.4g}) is outside the excitation limits")
    base = base or find_base_parameters(model, friction=friction, offset=friction)
    rng = np.random.default_rng(seed)

    def scaled(x):
        return limits.fourier_at_rest(q_start, x, period, harmonics)

    def objective(x):
        return np.log(regressor_condition(model, base, scaled(x), samples))

    best, iterations = None, 0
    for _ in range(restarts):
        x0 = rng.normal(size=2 * n * (harmonics - 1))
        res = minimize(objective, x0, method="Powell", options={"maxiter": max_iterations, "xtol": 1e-3, "ftol": 1e-4})
        iterations += res.nit
        if best is None or res.fun < best.fun:
            best = res
    ref = scaled(best.x)
    cond = regressor_condition(model, base, ref, 4 * samples)
    rand = np.median([regressor_condition(model, base, random_excitation(model, q_start, period, harmonics, limits, rng),
                                          4 * samples) for _ in range(5)])
    return Excitation(ref, cond, float(rand), base, iterations)
