"""Soft contact: the law's parameters (SoftContact) and the stability advisor.

The law itself runs compiled in robodyn.contact.stage (see its docstring for the equations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DataError

MODELS = {"spring-damper": 0, "hunt-crossley": 1}
FRICTION_MODELS = {"regularized": 0, "stiction": 1}


@dataclass(frozen=True)
class SoftContact:
    """A compliant contact law for `robodyn.simulate(..., contact=SoftContact(...))`.

    stiffness k (N/m; Hunt-Crossley N/m^exponent) and damping b (N s/m; Hunt-Crossley: the
    dimensionless-rate coefficient c in s/m of f = k d^e (1 + c dd)); model "spring-damper" or
    "hunt-crossley"; friction "stiction" (a tangential spring at each contact, limited to the
    Coulomb cone: things at rest stay at rest) or "regularized" (f_t = -mu f_n v_t / sqrt(|v_t|^2
    + slip_velocity^2)); tangential stiffness and damping default to k and b; contacts are found
    up to `margin` (m) of separation; `record` keeps every contact of every step in the result.
    """

    stiffness: float = 5e4
    damping: float = 100.0
    model: str = "spring-damper"
    exponent: float = 1.5
    friction: str = "stiction"
    slip_velocity: float = 1e-2
    tangential_stiffness: float | None = None
    tangential_damping: float | None = None
    margin: float = 0.0
    record: bool = True

    def __post_init__(self):
        if self.model not in MODELS:
            raise DataError(f"SoftContact model must be one of {sorted(MODELS)}, got {self.model!r}")
        if self.friction not in FRICTION_MODELS:
            raise DataError(f"SoftContact friction must be one of {sorted(FRICTION_MODELS)}, got {self.friction!r}")
        for key in ("stiffness", "damping", "exponent", "slip_velocity", "tangential_stiffness",
                    "tangential_damping", "margin"):
            value = getattr(self, key)
            if value is None:
                continue
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise DataError(f"SoftContact {key} must be a number, got {value!r}") from None
            if not (math.isfinite(value) and value >= 0):
                raise DataError(f"SoftContact {key} must be finite and non-negative, got {value!r}")
            object.__setattr__(self, key, value)
        if self.stiffness <= 0:
            raise DataError(f"SoftContact stiffness must be positive, got {self.stiffness!r}")
        if self.model == "hunt-crossley" and self.exponent < 1:
            raise DataError(f"SoftContact exponent must be >= 1 for Hunt-Crossley, got {self.exponent!r}")
        if self.friction == "regularized" and self.slip_velocity <= 0:
            raise DataError("SoftContact slip_velocity must be positive with regularized friction")

    def law_array(self) -> np.ndarray:
        """The compiled law's parameters (robodyn.contact.stage L_* order)."""
        nan = float("nan")
        return np.array([self.stiffness, self.damping, MODELS[self.model], self.exponent,
                         FRICTION_MODELS[self.friction], self.slip_velocity,
                         nan if self.tangential_stiffness is None else self.tangential_stiffness,
                         nan if self.tangential_damping is None else self.tangential_damping, self.margin])

    def linearised(self, k: float, b: float, weight: float) -> tuple[float, float, float]:
        """(stiffness N/m, damping N s/m, resting penetration m) of the law about the rest under
        a load `weight` (N) on one contact with stiffness k and damping b."""
        if self.model == "spring-damper":
            return k, b, weight / k
        e = self.exponent
        d0 = (weight / k) ** (1.0 / e)
        return e * k * d0 ** (e - 1.0), k * d0**e * b, d0


def stable_step(k: float, b: float, mass: float) -> float:
    """Largest dt (s) for which semi-implicit Euler is stable on m x'' + b x' + k x = 0:
    (-c + sqrt(c^2 + 4 w^2)) / w^2 with w^2 = k/m, c = b/m (2/w without damping)."""
    w2, c = k / mass, b / mass
    if w2 <= 0:
        return math.inf
    return (-c + math.sqrt(c * c + 4.0 * w2)) / w2
