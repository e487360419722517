"""A Family: a spec resolved against a scenario's nominal world; world i is a pure function of
(spec seed, i), so any world of a sweep can be rebuilt and replayed exactly.

    family = Family(load_spec("spec.toml"), get_scenario("panda-tracking"))
    world = family.world(17); outcome = family.scenario.run(world)
"""

from __future__ import annotations

import warnings

import numpy as np

from .sampling import design_size, uniforms, world_seed
from .scenarios import Scenario, get_scenario
from .spec import Spec, SpecError
from .world import World, apply, kind_of, resolve

Array = np.ndarray
_STIFF_HIGH = ("contact.stiffness", "geometry.stiffness", "contact.damping", "geometry.damping")


class Family:
    """The worlds of `spec` around `scenario`'s nominal world (checked before any run: names,
    physical bounds, and the soft contact's stable step at the stiffest, lightest corner)."""

    def __init__(self, spec: Spec, scenario: Scenario | str, check: bool = True):
        self.spec, self.scenario = spec, get_scenario(scenario)
        self.nominal = self.scenario._nominal
        self.resolved = resolve(spec, self.nominal)
        if check:
            self.check_contact()

    @property
    def names(self) -> list[str]:
        return self.resolved.names

    def size(self, n: int) -> int:
        """Worlds a sweep of at least n runs (whole Saltelli blocks)."""
        return design_size(n, self.resolved.dimension, self.spec.design)

    def values(self, index: int) -> Array:
        """Parameter values (d,) of world `index`."""
        u = uniforms(self.spec.seed, index, self.resolved.dimension, self.spec.design)
        return self.resolved.values(u[None])[0]

    def world(self, index: int) -> World:
        return self.world_at(self.values(index), world_seed(self.spec.seed, index))

    def world_at(self, values: Array, seed: int = 0) -> World:
        """The world with the parameters at `values` (d,) (not necessarily a drawn one)."""
        return self.scenario.finalise(apply(self.nominal, self.resolved, values, seed))

    def check_contact(self) -> None:
        """SpecError when the soft contact of the stiffest world (stiffness and damping at their
        highest, masses at their lowest) needs a smaller step than the scenario's dt."""
        if self.nominal.contact is None:
            return
        from ..contact.advisor import advise

        u = np.full(self.resolved.dimension, 0.5)
        for j, n in enumerate(self.names):
            kind = kind_of(n)
            if kind in _STIFF_HIGH:
                u[j] = 1.0 - 1e-9
            elif kind == "mass":
                u[j] = 0.0
        world = self.world_at(self.resolved.values(u[None])[0])
        law = world.contact
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            stable = advise(world.plant, law, world.q0).stable_dt
        if world.dt > stable:
            touched = [n for n in self.names if kind_of(n) in _STIFF_HIGH + ("mass",)]
            raise SpecError(f"{self.spec.path}: soft contact is unstable in the stiffest world of the family "
                            f"(parameters {', '.join(touched[:6]) or 'none'} at their extremes; stiffness "
                            f"{law.stiffness:g} N/m, damping {law.damping:g} N s/m): robodyn.contact.advise gives a "
                            f"stable step of {stable:.3g} s, the scenario steps at {world.dt:g} s; narrow the "
                            "stiffness, damping or mass ranges")
