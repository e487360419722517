"""Joint friction models beyond viscous + Coulomb, as extra regressor columns per joint.

Every model keeps the viscous (Fv v), Coulomb (Fc sign v) and offset columns and adds columns
that are linear in their coefficients for a fixed shape parameter (chosen from a grid):

    viscous-coulomb       -
    stribeck(vs)          exp(-(v / vs)^2) sign(v)            (Fs - Fc) of the Stribeck peak, vs rad/s
    asymmetric            |v|                                 viscous friction differing by direction
                                                              (with the offset: Coulomb differing too)
    sigmoid(k)            1 / (1 + exp(-k v)) - 1/2           smooth saturation of slope k s/rad
                                                              (Gaz et al. 2019, RA-L, the Panda's model)

A feature is evaluated at the filtered velocity and filtered like the torques (as the Coulomb
column is, see robodyn.identification.preprocess). Feature keys read "stribeck:0.2".
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Array = np.ndarray

STRIBECK_SPEEDS = (0.1, 0.2, 0.4)  # rad/s
SIGMOID_SLOPES = (5.0, 10.0, 20.0, 40.0)  # s/rad


def _stribeck(vs: float) -> Callable[[Array], Array]:
    return lambda v: np.exp(-((v / vs) ** 2)) * np.sign(v)


def _sigmoid(k: float) -> Callable[[Array], Array]:
    return lambda v: 0.5 * np.tanh(0.5 * k * v)  # = 1 / (1 + exp(-k v)) - 1/2, without overflow


#: feature key -> function of the velocity (elementwise)
FEATURES: dict[str, Callable[[Array], Array]] = {
    **{f"stribeck:{vs:g}": _stribeck(vs) for vs in STRIBECK_SPEEDS},
    "asymmetric": np.abs,
    **{f"sigmoid:{k:g}": _sigmoid(k) for k in SIGMOID_SLOPES},
}

#: candidate model name -> the feature keys it adds to viscous + Coulomb
CANDIDATES: dict[str, tuple[str, ...]] = {
    "viscous-coulomb": (),
    **{f"stribeck(vs={vs:g} rad/s)": (f"stribeck:{vs:g}",) for vs in STRIBECK_SPEEDS},
    "asymmetric": ("asymmetric",),
    **{f"sigmoid(k={k:g} s/rad)": (f"sigmoid:{k:g}",) for k in SIGMOID_SLOPES},
}


def feature(key: str, v: Array) -> Array:
    """The friction feature `key` (see FEATURES) at velocities v (any shape)."""
    if key not in FEATURES:
        from ..errors import DataError

        raise DataError(f"unknown friction feature {key!r}; known: {', '.join(FEATURES)}")
    return FEATURES[key](np.asarray(v, dtype=float))


def column_name(joint: str, key: str) -> str:
    """The regressor column name of feature `key` on `joint`, e.g. 'panda_joint1.sigmoid:10'."""
    return f"{joint}.{key}"


def models_of(choice: dict[str, str]) -> list[tuple[str, str]]:
    """[(joint, feature key)] of the extra columns of a per-joint model choice {joint: candidate name}."""
    out = []
    for joint, name in choice.items():
        if name not in CANDIDATES:
            from ..errors import DataError

            raise DataError(f"friction model of {joint!r}: unknown {name!r}; candidates: {', '.join(CANDIDATES)}")
        out += [(joint, key) for key in CANDIDATES[name]]
    return out
