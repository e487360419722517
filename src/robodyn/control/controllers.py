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
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._inputs import per_joint
from ..dynamics import mass_matrix
from ..errors import DataError, ModelError
from ..kernels import simulation as _k
from ..kernels.common import JOINT_ARMATURE, JOINT_FRICTION
from ..model.layout import HF, HI
from ..model.model import Model

if TYPE_CHECKING:
    from robodyn.simulation.stepper import ControlLaw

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

    def per_joint(self, gains: ArrayLike, nv: int, name: str) -> Array:
        """`gains` (one value or nv) as an (nv,) array; DataError naming the gain `name` for another size."""
        g = per_joint(gains, nv)
        if g is None:
            raise DataError(f"controller {self.name!r}: {name} has {np.size(gains)} values for a model with {nv} joints")
        return g

    def reset(self) -> None:
        """Clear internal state (the PID integral)."""

    def _law_buffers(self, nv: int, plant: Model | None) -> tuple[Array, Array]:
        """The flat buffers of the model whose inverse dynamics the law uses: the controller's own,
        else the plant's; a law without a model (PID) gets empty ones."""
        cmodel = getattr(self, "model", None) or plant
        if cmodel is None:
            return np.zeros(HF), np.zeros(HI, dtype=np.int64)
        if cmodel.nv != nv:
            raise DataError(f"the controller's model has nv = {cmodel.nv}, the plant nv = {nv}")
        return cmodel.packed.mf, cmodel.packed.mi

    def controlled_dofs(self, plant: Model) -> int:
        """How many of the plant's first coordinates this controller drives: the 1-DoF joints before
        the plant's first free joint (a robot beside free bodies in a scene: all of them without
        one). A model-based law's model must have exactly those joints, by name."""
        lead = next((i for i, t in enumerate(plant.joint_types) if t == "free"), plant.njoints)
        if lead == 0:
            raise DataError(f"controller {self.name!r} works in joint space; the plant {plant.name!r} starts with a "
                            "free joint (pass a Python controller)")
        own = getattr(self, "model", None)
        if own is not None and own.joint_names != plant.joint_names[:lead]:
            raise DataError(f"controller {self.name!r}: its model's joints {list(own.joint_names)[:3]}... are not the "
                            f"plant's joints before its first free joint {list(plant.joint_names[:lead])[:3]}...")
        self.gain_matrix(lead)  # gains of the wrong size name themselves
        return lead

    def control_law(self, nv: int, period: float, control_every: int = 1, plant: Model | None = None) -> ControlLaw:
        """The compiled law's data (robodyn.simulation.stepper.ControlLaw) for nv joints, control period (s)."""
        from ..simulation.stepper import ControlLaw

        cmf, cmi = self._law_buffers(nv, plant)
        gains = self.gain_matrix(nv)
        ilimit = self.per_joint(getattr(self, "integral_limit", np.inf), nv, "integral_limit")
        terms = (JOINT_FRICTION if getattr(self, "friction", False) else 0) | JOINT_ARMATURE
        return ControlLaw(self.code, gains, ilimit, cmf, cmi, terms,
                          int(control_every), float(period), nv, nv)

    def torque(self, q: ArrayLike, v: ArrayLike, q_d: ArrayLike, v_d: ArrayLike, a_d: ArrayLike, period: float = 1e-3,
               torque_limit: ArrayLike = np.inf, plant: Model | None = None) -> Array:
        """The torque (nv,) of this controller's compiled law, the one the simulator runs."""
        from ..simulation.stepper import workspace

        q, v = np.array(q, dtype=float).reshape(-1), np.array(v, dtype=float).reshape(-1)
        nv = len(v)
        law = self.control_law(nv, period, 1, plant)
        ws = workspace(len(q), nv, 1, int(law.cmi[0]))
        ref = np.stack([np.asarray(x, dtype=float).reshape(nv) for x in (q_d, v_d, a_d)])
        limit = np.broadcast_to(np.asarray(torque_limit, dtype=float), (nv,)).copy()
        tau = np.zeros(nv)
        _k.controller_output(law, q, v, ref, self._integral_state(nv), limit, tau, ws)
        return tau

    def _integral_state(self, nv: int) -> Array:
        """The PID integral the law updates (a scratch array for laws without one)."""
        return np.zeros(nv)

    def __call__(self, t: float, q: ArrayLike, v: ArrayLike, q_d: ArrayLike, v_d: ArrayLike, a_d: ArrayLike) -> Array:
        """tau for the state and reference: the same compiled law as in the simulator."""
        return self.torque(q, v, q_d, v_d, a_d, getattr(self, "dt", 1e-3), getattr(self, "torque_limit", np.inf))


@dataclass
class PID(Controller):
    """Joint PID with anti-windup. integral_limit: bound on |Ki * integral| per joint (N m)."""

    kp: Array
    ki: Array
    kd: Array
    integral_limit: Array = np.inf
    name: str = "pid"
    dt: float = 1e-3  # the control period, used when called from Python
    torque_limit: Array = np.inf  # saturation for the anti-windup when called from Python (N m)
    _integral: Array = field(default=None, repr=False)

    code = _k.CTRL_PID

    def __post_init__(self):
        n = max(np.size(self.kp), np.size(self.ki), np.size(self.kd))
        self.kp, self.ki, self.kd = (_gains(g, n, k) for g, k in ((self.kp, "kp"), (self.ki, "ki"), (self.kd, "kd")))
        self.integral_limit = _gains(self.integral_limit, len(self.kp), "integral_limit", allow_inf=True)
        self.reset()

    @classmethod
    def from_bandwidth(cls, model: Model, omega: float, zeta: float = 1.0, q_ref: ArrayLike | None = None,
                       integral_ratio: float = 0.1,
                       **kw) -> "PID":
        """Gains that give each joint, alone with its diagonal inertia M_ii(q_ref), natural frequency
        omega (rad/s) and damping ratio zeta; Ki = integral_ratio * omega * Kp."""
        q_ref = model.neutral_configuration() if q_ref is None else q_ref
        m = np.diag(mass_matrix(model, q_ref))
        kp = m * omega**2
        return cls(kp, integral_ratio * omega * kp, 2 * zeta * omega * m, **kw)

    def reset(self) -> None:
        self._integral = np.zeros(len(self.kp))

    def _integral_state(self, nv: int) -> Array:
        if self._integral is None or len(self._integral) != nv:
            self._integral = np.zeros(nv)
        return self._integral


@dataclass
class ModelBasedPD(Controller):
    """Common part of the model-based controllers: the controller's model and per-joint PD gains.

    friction: the law's inverse dynamics also cancels the model's joint friction. Off by default,
    the convention of inverse_dynamics and simulate (rigid body plus armature, friction opt-in):
    pass friction=True with a plant simulated with friction=True.
    """

    model: Model
    kp: Array
    kd: Array
    name: str = "model-based-pd"
    friction: bool = False

    def __post_init__(self):
        _fixed_base(self.model, self.name)
        self.kp, self.kd = _gains(self.kp, self.model.nv, "kp"), _gains(self.kd, self.model.nv, "kd")


@dataclass
class PDGravity(ModelBasedPD):
    """tau = Kp e + Kd de + g(q), g from `model`."""

    name: str = "pd-gravity"

    code = _k.CTRL_PD_GRAVITY



@dataclass
class ComputedTorque(ModelBasedPD):
    """Inverse-dynamics control: tau = ID_model(q, qd, a_d + Kd de + Kp e) (M a + C qd + g + joint terms)."""

    name: str = "computed-torque"

    code = _k.CTRL_COMPUTED_TORQUE

    @classmethod
    def from_bandwidth(cls, model: Model, omega: ArrayLike, zeta: ArrayLike = 1.0, **kw) -> "ComputedTorque":
        """Gains Kp = omega^2, Kd = 2 zeta omega: error dynamics e'' + 2 zeta omega e' + omega^2 e = 0."""
        omega = np.asarray(omega, dtype=float)
        return cls(model, omega**2, 2 * np.asarray(zeta, dtype=float) * omega, **kw)



@dataclass
class FeedforwardPD(ModelBasedPD):
    """tau = ID_model(q_d, v_d, a_d) + Kp e + Kd de."""

    name: str = "feedforward-pd"

    code = _k.CTRL_FEEDFORWARD_PD

