"""Simulated calibration experiments: a "true" robot with hidden geometric errors, and its measurements.

The true robot is the nominal one with every joint placement on the measured chain perturbed by a
general 6-DoF error (lengths uniform in +-length_error, angles in +-angle_error), every joint
offset in +-offset_error, a base transform (device -> robot base) and a tool (link -> target)
off their nominal values by several millimetres and a fraction of a degree. Measurements add
Gaussian noise: position_noise (m, per axis) and orientation_noise (rad, per axis of a rotation
vector, default position_noise / 1 m, which matches the default orientation weight of 1 m/rad).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .._inputs import Seed, generator
from ..errors import DataError
from ..model.model import Model
from ..model.spatial import so3_exp
from .error_models import Kinematics, error_model
from .measurements import Measurements

Array = np.ndarray


@dataclass(frozen=True)
class SimulatedRobot:
    """A true robot (`truth`: model, base, tool, frame) behind a nominal model; `errors` are the
    hidden joint-model errors {name: value} (m, rad) that made it."""

    nominal: Model
    truth: Kinematics
    errors: dict = field(default_factory=dict)

    @property
    def frame(self) -> str:
        return self.truth.frame

    def measure(self, Q: Array, measure: str = "position", position_noise: float = 5e-5,
                orientation_noise: float | None = None, seed: Seed = None, *, rng: Seed = None) -> Measurements:
        """Noisy measurements of the target at configurations Q (N, nq); seed: an int or a numpy Generator."""
        rng = generator(seed, "SimulatedRobot.measure", rng)
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        T = self.truth.poses(Q)
        P = T[:, :3, 3] + rng.normal(0.0, position_noise, (len(Q), 3))
        R = None
        if measure == "pose":
            s = position_noise / 1.0 if orientation_noise is None else orientation_noise
            R = so3_exp(rng.normal(0.0, s, (len(Q), 3))) @ T[:, :3, :3]
        elif measure != "position":
            raise DataError(f"measure must be 'position' or 'pose', got {measure!r}")
        return Measurements(Q, P, R, None, tuple(self.nominal.joint_names), self.frame, "simulated")


def add_outliers(m: Measurements, fraction: float = 0.05, size: float = 5e-3,
                 seed: Seed = None, *, rng: Seed = None) -> tuple[Measurements, Array]:
    """A copy with round(fraction N) (at least one) positions moved by `size` m in random directions,
    and the indices moved; seed: an int or a numpy Generator."""
    rng = generator(seed, "add_outliers", rng)
    n = max(1, int(round(fraction * len(m))))
    idx = np.sort(rng.choice(len(m), n, replace=False))
    d = rng.normal(size=(n, 3))
    P = m.position.copy()
    P[idx] += size * d / np.linalg.norm(d, axis=1, keepdims=True)
    return replace(m, position=P), idx


def perturbed_robot(model: Model, seed: Seed = 0, frame: str | None = None, *, rng: Seed = None,
                    length_error: float = 1e-3, angle_error: float = np.radians(0.1),
                    offset_error: float = np.radians(0.2), base: Array | None = None, base_error: float = 5e-3,
                    base_angle_error: float = np.radians(0.2), tool: Array | None = None, tool_error: float = 5e-3,
                    tool_angle_error: float = np.radians(0.5)) -> SimulatedRobot:
    """A true robot for `model` with hidden errors (uniform in the stated ranges, m and rad).

    base: nominal device -> robot base (default identity); tool: nominal link -> target (4x4 or a
    point, default (0.05, 0.03, 0.1) m, off the last joint axis so that its offset is observable).
    seed: an int or a numpy Generator (rng= is its deprecated name).
    """
    rng = generator(seed, "perturbed_robot", rng, default=0)
    tool = (0.05, 0.03, 0.1) if tool is None else tool  # a point or a 4x4, as error_model takes it
    em = error_model(model, frame, "pose", "joint", base_reference=base, tool_reference=tool)
    errors = {}
    for prm in em.parameters:
        kind = prm.name.split(".")[-1]
        if prm.owner == "base":
            mag = base_error if prm.unit == "m" else base_angle_error
        elif prm.owner == "tool":
            mag = tool_error if prm.unit == "m" else tool_angle_error
        elif kind == "offset":
            mag = offset_error if prm.unit == "rad" else length_error
        else:
            mag = length_error if prm.unit == "m" else angle_error
        errors[prm.name] = float(rng.uniform(-mag, mag))
    truth = em.apply(em.vector(errors))
    return SimulatedRobot(model, truth, errors)
