"""A Family: a spec resolved against a scenario's nominal world; world i is a pure function of
(spec seed, i), so any world of a sweep can be rebuilt and replayed exactly.

    family = Family(load_spec("spec.toml"), get_scenario("panda-tracking"))
    world = family.world(17); outcome = family.scenario.run(world)
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from .sampling import design_size, uniforms, world_seed
from .scenarios import Scenario, get_scenario
from .spec import Spec, SpecError
from .world import World, apply, kind_of, resolve

Array = np.ndarray
_STIFF_HIGH = ("contact.stiffness", "geometry.stiffness", "contact.damping", "geometry.damping")


class Family:
    """The worlds of `spec` around `scenario`'s nominal world (checked before any run: names,
    physical bounds, and the soft contact's stable step at the stiffest, lightest corner).

    rigid: the worlds run rigid contact (robodyn.RigidContact) instead of the scenario's soft law,
    and `contact.restitution` becomes a parameter. A spec with [identified] draws each world's
    robot inertias (and joint friction) from the identification's posterior
    (robodyn.randomisation.identified); its worlds record the drawn base parameters' scores
    `identified.pc<k>` as parameters."""

    def __init__(self, spec: Spec, scenario: Scenario | str, check: bool = True, rigid: bool = False):
        self.spec, self.scenario, self.rigid = spec, get_scenario(scenario), bool(rigid)
        self.nominal = self.scenario._nominal
        if self.rigid:
            if self.nominal.contact is None:
                raise SpecError(f"scenario {self.scenario.name!r} has no contact: rigid contact changes nothing")
            self.nominal = replace(self.nominal, rigid=True)
        self.resolved = resolve(spec, self.nominal)
        self.posterior = None
        self._realised: dict[int, object] = {}
        if spec.identified is not None:
            self.posterior = spec.identified.posterior(self.nominal.model)
            self._check_identified()
            self.posterior.start  # noqa: B018  (the chains' start, found once, before any run)
        if check:
            self.check_contact()

    def _check_identified(self) -> None:
        post, ident = self.posterior, self.spec.identified
        for j, n in enumerate(self.resolved.names):
            kind, rest = kind_of(n), n.split(".", 1)[-1]
            body = rest.split(".", 1)[0] if kind == "mass" else rest.rsplit(".", 1)[0]
            if kind in ("mass", "com", "inertia") and body in post.body_names:
                raise SpecError(f"{self.spec.path}: {self.resolved.origins[j].where}: {n!r}: body {body!r} takes its "
                                "inertial parameters from [identified]; randomise the payload or other bodies instead")
            if ident.friction and kind in ("viscous", "coulomb") and rest in post.friction_joints:
                raise SpecError(f"{self.spec.path}: {self.resolved.origins[j].where}: {n!r}: joint {rest!r} takes its "
                                "friction from [identified] (set friction = false there to randomise it here)")

    @property
    def names(self) -> list[str]:
        extra = [] if self.posterior is None else [f"identified.pc{k}" for k in range(self.spec.identified.count)]
        return self.resolved.names + extra

    def realisation(self, index: int):
        """World `index`'s draw from the identification's posterior (None without [identified])."""
        if self.posterior is None:
            return None
        if index not in self._realised:
            if len(self._realised) > 64:
                self._realised.clear()
            self._realised[index] = self.posterior.realise([self.spec.seed, int(index), 0x1D])
        return self._realised[index]

    def size(self, n: int) -> int:
        """Worlds a sweep of at least n runs (whole Saltelli blocks)."""
        return design_size(n, self.resolved.dimension, self.spec.design)

    def values(self, index: int) -> Array:
        """Parameter values of world `index`: the spec's (d,), then with [identified] the scores of its
        drawn base parameters."""
        u = uniforms(self.spec.seed, index, self.resolved.dimension, self.spec.design)
        values = self.resolved.values(u[None])[0]
        real = self.realisation(index)
        return values if real is None else np.concatenate([values, real.scores])

    def values_batch(self, indices) -> Array:
        """values(i) of every index in `indices`, (n, d'): the same numbers, with one inverse CDF call
        per distribution for the whole batch instead of one per world."""
        idx = [int(i) for i in indices]
        d = self.resolved.dimension
        u = np.array([uniforms(self.spec.seed, i, d, self.spec.design) for i in idx], dtype=float).reshape(len(idx), d)
        values = self.resolved.values(u)
        if self.posterior is None:
            return values
        return np.concatenate([values, np.array([self.realisation(i).scores for i in idx]).reshape(len(idx), -1)], axis=1)

    def world(self, index: int) -> World:
        """World `index` of the family: its parameter values, seed and realisation (replayable)."""
        return self.world_at(self.values(index), world_seed(self.spec.seed, index), self.realisation(index))

    def world_at(self, values: Array, seed: int = 0, realisation=None) -> World:
        """The world with the spec's parameters at `values` (d,; further entries are ignored) and, with
        [identified], the drawn model `realisation` (None: the chains' start, a physical model near the
        posterior's mode)."""
        if self.posterior is not None and realisation is None:
            realisation = self._start_realisation
        values = np.asarray(values, dtype=float)[: self.resolved.dimension]
        return self.scenario.finalise(apply(self.nominal, self.resolved, values, seed, realisation))

    @property
    def _start_realisation(self):
        if "_start" not in self.__dict__:
            self.__dict__["_start"] = self.posterior.realise(np.random.default_rng(0), steps=0)
        return self.__dict__["_start"]

    def check_contact(self) -> None:
        """SpecError when the soft contact of the stiffest world (stiffness and damping at their
        highest, masses at their lowest) needs a smaller step than the scenario's dt."""
        if self.nominal.contact is None or self.rigid:  # rigid contact has no stiffness to limit the step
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
