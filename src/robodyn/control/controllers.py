"""Joint-space controllers: state and desired state in, torque out.

    tau = controller(t, q, v, q_d, v_d, a_d)

Built-in controllers also run inside the compiled simulator (no Python per step):

- PID: tau = Kp e + Ki int(e) + Kd de, with anti-windup (the integral term is bounded by
  `integral_limit` and frozen while the output saturates in the error's direction);
- PDGravity: tau = Kp e + Kd de + g(q);
- ComputedTorque: tau = M(q) a_cmd + C(q, qd) qd + g(q), a_cmd = a_d + Kd de + Kp e
  (inverse-dynamics control: with a perfect model each joint becomes e'' + Kd e' + Kp e = 0);
- FeedforwardPD: tau = ID(q_d, v_d, a_d) + Kp e + Kd de.

e = q_d - q and de = v_d - v. Model-based controllers use their own `model`, which may differ
from the simulated plant (to study model error). Gains are per joint (scalars broadcast).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._inputs import per_joint
from ..dynamics import gravity_torques, inverse_dynamics, mass_matrix
from ..errors import DataError, ModelError
from ..kernels import simulation as _k
from ..model.model import Model

Array = np.ndarray


def _gains(value, n: int, name: str, allow_inf: bool = False) -> Array:
    g = per_joint(value, n)
    if g is None:
        raise DataError(f"{name} needs {n} values (one per joint) or one, got {np.shape(value)}")
    if np.any(np.isnan(g)) or (not allow_inf and not np.all(np.isfinite(g))) or np.any(g < 0):
        raise DataError(f"{name} must be {'' if allow_inf else 'finite and '}non-negative, got {value!r}")
    return g


def _fixed_base(model: Model, who: str) -> None:
    if model.has_free_joint:
        raise ModelError(f"{who} works in joint space and needs a fixed-base model; {model.name!r} has a free joint")


class Controller:
    """Base of the built-in controllers. `code` selects the compiled implementation."""

    name = "controller"
    code = _k.CTRL_EXTERNAL

    def gain_matrix(self, nv: int) -> Array:
        """(3, nv): Kp, Ki, Kd for a model with nv joints (gains of length 1 broadcast)."""
        return np.stack([self.per_joint(g, nv, k) for k, g in (("kp", self.kp), ("ki", getattr(self, "ki", 0.0)),
                                                              ("kd", self.kd))])

    def per_joint(self, gains, nv: int, name: str) -> Array:
        g = per_joint(gains, nv)
        if g is None:
            raise DataError(f"controller {self.name!r}: {name} has {np.size(gains)} values for a model with {nv} joints")
        return g

    def reset(self) -> None:
        """Clear internal state (the PID integral)."""

    def __call__(self, t, q, v, q_d, v_d, a_d) -> Array:  # pragma: no cover - implemented by subclasses
        raise NotImplementedError


@dataclass
class PID(Controller):
    """Joint PID with anti-windup. integral_limit: bound on |Ki * integral| per joint (N m)."""

    kp: Array
    ki: Array
    kd: Array
    integral_limit: Array = np.inf
    name: str = "pid"
    dt: float = 1e-3  # the control period, used when called from Python
    _integral: Array = field(default=None, repr=False)

    code = _k.CTRL_PID

    def __post_init__(self):
        n = max(np.size(self.kp), np.size(self.ki), np.size(self.kd))
        self.kp, self.ki, self.kd = (_gains(g, n, k) for g, k in ((self.kp, "kp"), (self.ki, "ki"), (self.kd, "kd")))
        self.integral_limit = _gains(self.integral_limit, len(self.kp), "integral_limit", allow_inf=True)
        self.reset()

    @classmethod
    def from_bandwidth(cls, model: Model, omega: float, zeta: float = 1.0, q_ref=None, integral_ratio: float = 0.1,
                       **kw) -> "PID":
        """Gains that give each joint, alone with its diagonal inertia M_ii(q_ref), natural frequency
        omega (rad/s) and damping ratio zeta; Ki = integral_ratio * omega * Kp."""
        q_ref = model.neutral_configuration() if q_ref is None else q_ref
        m = np.diag(mass_matrix(model, q_ref))
        kp = m * omega**2
        return cls(kp, integral_ratio * omega * kp, 2 * zeta * omega * m, **kw)

    def reset(self) -> None:
        self._integral = np.zeros(len(self.kp))

    def __call__(self, t, q, v, q_d, v_d, a_d) -> Array:
        e = np.asarray(q_d) - q
        self._integral = self._integral + e * self.dt
        bound = np.where(self.ki > 0, self.integral_limit / np.where(self.ki > 0, self.ki, 1.0), np.inf)
        self._integral = np.clip(self._integral, -bound, bound)
        return self.kp * e + self.ki * self._integral + self.kd * (np.asarray(v_d) - v)


@dataclass
class ModelBasedPD(Controller):
    """Common part of the model-based controllers: the controller's model and per-joint PD gains."""

    model: Model
    kp: Array
    kd: Array
    name: str = "model-based-pd"

    def __post_init__(self):
        _fixed_base(self.model, self.name)
        self.kp, self.kd = _gains(self.kp, self.model.nv, "kp"), _gains(self.kd, self.model.nv, "kd")


@dataclass
class PDGravity(ModelBasedPD):
    """tau = Kp e + Kd de + g(q), g from `model`."""

    name: str = "pd-gravity"

    code = _k.CTRL_PD_GRAVITY

    def __call__(self, t, q, v, q_d, v_d, a_d) -> Array:
        return self.kp * (np.asarray(q_d) - q) + self.kd * (np.asarray(v_d) - v) + gravity_torques(self.model, q)


@dataclass
class ComputedTorque(ModelBasedPD):
    """Inverse-dynamics control: tau = ID_model(q, qd, a_d + Kd de + Kp e) (M a + C qd + g + joint terms)."""

    name: str = "computed-torque"

    code = _k.CTRL_COMPUTED_TORQUE

    @classmethod
    def from_bandwidth(cls, model: Model, omega, zeta=1.0, **kw) -> "ComputedTorque":
        """Gains Kp = omega^2, Kd = 2 zeta omega: error dynamics e'' + 2 zeta omega e' + omega^2 e = 0."""
        omega = np.asarray(omega, dtype=float)
        return cls(model, omega**2, 2 * np.asarray(zeta, dtype=float) * omega, **kw)

    def __call__(self, t, q, v, q_d, v_d, a_d) -> Array:
        a_cmd = np.asarray(a_d) + self.kd * (np.asarray(v_d) - v) + self.kp * (np.asarray(q_d) - q)
        return inverse_dynamics(self.model, np.asarray(q, float), np.asarray(v, float), a_cmd)


@dataclass
class FeedforwardPD(ModelBasedPD):
    """tau = ID_model(q_d, v_d, a_d) + Kp e + Kd de."""

    name: str = "feedforward-pd"

    code = _k.CTRL_FEEDFORWARD_PD

    def __call__(self, t, q, v, q_d, v_d, a_d) -> Array:
        ff = inverse_dynamics(self.model, np.asarray(q_d, float), np.asarray(v_d, float), np.asarray(a_d, float))
        return ff + self.kp * (np.asarray(q_d) - q) + self.kd * (np.asarray(v_d) - v)
