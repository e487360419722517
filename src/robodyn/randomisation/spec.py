"""The randomisation spec: which world parameters vary, by what distribution, from what seed.

A spec is a TOML file (read with tomllib)::

    seed = 7                      # the family's seed: world i is drawn from (seed, i) alone
    scenario = "panda-tracking"   # optional; the CLI's --scenario wins
    design = "random"             # or "saltelli": a design that allows Sobol indices

    [parameters."mass.*"]         # every body with mass; names: robodyn.randomisation.world.KINDS
    distribution = "uniform"      # uniform | log-uniform | normal | truncated-normal | choice
    low = 0.8
    high = 1.2
    mode = "scale"                # scale (x nominal) | add (+ nominal) | set (replaces it)

    [parameters."geometry.box.mu"]
    distribution = "truncated-normal"
    mean = 0.5
    std = 0.1
    low = 0.2
    high = 0.8
    mode = "set"

Distributions are drawn through their inverse CDF from uniforms in [0, 1), so any sample
design (random, Saltelli) maps onto them. Errors name the key and the line of the file.

Models can also be drawn from an identification result (robodyn.randomisation.identified)::

    [identified]
    parameters = "ident/parameters.json"   # written by `robodyn identify` (relative to the spec)
    scale = 1.0                            # x the standard deviations of the base parameters
    prior_width = 0.5                      # the CAD prior's relative width (null space)
    steps = 5                              # exact HMC trajectories per world
    friction = true                        # apply the drawn joint viscous and Coulomb friction
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy import special

from ..errors import RobodynError, nearest_names

if TYPE_CHECKING:
    from .identified import Identified

Array = np.ndarray

DISTRIBUTIONS = ("uniform", "log-uniform", "normal", "truncated-normal", "choice")
MODES = ("scale", "add", "set")
DESIGNS = ("random", "saltelli")
TOP_KEYS = ("seed", "scenario", "design", "parameters", "description", "identified")
IDENTIFIED_KEYS = ("parameters", "scale", "prior_width", "steps", "friction")
_KEYS = {"uniform": ("low", "high"), "log-uniform": ("low", "high"), "normal": ("mean", "std"),
         "truncated-normal": ("mean", "std", "low", "high"), "choice": ("values",)}
_OPTIONAL = {"choice": ("weights",)}
_COMMON = ("distribution", "mode")
_EPS = 1e-12  # uniforms are clipped to [eps, 1 - eps] before an inverse CDF with infinite tails


class SpecError(RobodynError, ValueError):
    """A randomisation spec is malformed, names an unknown parameter, or allows non-physical worlds."""


@dataclass(frozen=True)
class Distribution:
    """One scalar distribution. `args` by kind: uniform / log-uniform (low, high), normal (mean, std),
    truncated-normal (mean, std, low, high), choice (values, weights)."""

    kind: str
    args: dict

    def ppf(self, u: Array) -> Array:
        """Values (n,) at uniforms u (n,) in [0, 1): the inverse CDF."""
        u = np.asarray(u, dtype=float)
        a = self.args
        if self.kind == "uniform":
            return a["low"] + u * (a["high"] - a["low"])
        if self.kind == "log-uniform":
            lo, hi = math.log(a["low"]), math.log(a["high"])
            return np.exp(lo + u * (hi - lo))
        uc = np.clip(u, _EPS, 1.0 - _EPS)
        if self.kind == "normal":
            return a["mean"] + a["std"] * special.ndtri(uc)
        if self.kind == "truncated-normal":  # inverse CDF of the normal between the CDF values of the bounds
            if a["std"] == 0:
                return np.full_like(u, a["mean"])
            lo, hi = special.ndtr((a["low"] - a["mean"]) / a["std"]), special.ndtr((a["high"] - a["mean"]) / a["std"])
            x = a["mean"] + a["std"] * special.ndtri(np.clip(lo + uc * (hi - lo), _EPS, 1.0 - _EPS))
            return np.clip(x, a["low"], a["high"])
        values, cdf = np.asarray(a["values"], dtype=float), np.cumsum(a["weights"])
        return values[np.minimum(np.searchsorted(cdf / cdf[-1], u, side="right"), len(values) - 1)]

    def support(self) -> tuple[float, float]:
        """(lowest, highest) value the distribution can give (+-inf for a normal)."""
        a = self.args
        if self.kind in ("uniform", "log-uniform", "truncated-normal"):
            return a["low"], a["high"]
        if self.kind == "normal":
            return (a["mean"], a["mean"]) if a["std"] == 0 else (-math.inf, math.inf)
        return min(a["values"]), max(a["values"])

    def degenerate(self) -> bool:
        """True when the support is a single value (the parameter is fixed)."""
        lo, hi = self.support()
        return lo == hi

    def widened(self, factor: float) -> "Distribution":
        """The same kind with its spread about the centre multiplied by `factor` (held-out families).
        A distribution of non-negative values stays non-negative (its low end at most divided by factor)."""
        a = dict(self.args)
        lo0 = self.support()[0]
        floor = -math.inf if lo0 < 0 else lo0 / factor

        def low(x):
            return max(x, floor)

        if self.kind in ("uniform", "truncated-normal"):
            c, h = 0.5 * (a["low"] + a["high"]), 0.5 * (a["high"] - a["low"])
            a["low"], a["high"] = low(c - factor * h), c + factor * h
        if self.kind == "log-uniform":
            c, h = 0.5 * (math.log(a["low"]) + math.log(a["high"])), 0.5 * (math.log(a["high"]) - math.log(a["low"]))
            a["low"], a["high"] = math.exp(c - factor * h), math.exp(c + factor * h)
        if self.kind in ("normal", "truncated-normal"):
            a["std"] = factor * a["std"]
        if self.kind == "choice":
            c = float(np.mean(a["values"]))
            a["values"] = [low(c + factor * (v - c)) for v in a["values"]]
        return Distribution(self.kind, a)

    def entry(self, mode: str | None = None) -> dict:
        """The spec table of this distribution ({distribution, its arguments, mode})."""
        out = {"distribution": self.kind, **{k: self.args[k] for k in _KEYS[self.kind]}}
        if self.kind == "choice":
            out["weights"] = list(self.args["weights"])
        if mode is not None:
            out["mode"] = mode
        return out

    def describe(self) -> str:
        """The distribution in words, e.g. 'uniform low 0.9, high 1.1'."""
        a = self.args
        if self.kind == "choice":
            return f"choice {list(a['values'])}"
        return f"{self.kind} " + ", ".join(f"{k} {a[k]:g}" for k in _KEYS[self.kind])


@dataclass(frozen=True)
class Parameter:
    """One named entry of a spec (a name may hold a wildcard, expanded against a world)."""

    name: str
    distribution: Distribution
    mode: str | None  # None: the parameter kind's default mode
    line: int | None = None

    @property
    def where(self) -> str:
        return f"parameters.{self.name!r}" + (f" (line {self.line})" if self.line else "")


@dataclass(frozen=True)
class Spec:
    """A validated (syntax-level) randomisation spec; names are checked against a world by
    robodyn.randomisation.world.resolve."""

    parameters: tuple[Parameter, ...]
    seed: int = 0
    scenario: str | None = None
    design: str = "random"
    source: str = ""  # the TOML text (recorded with every sweep)
    path: str = "<spec>"
    identified: "Identified | None" = field(default=None, compare=False)  # robodyn.randomisation.identified

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def widened(self, factor: float, seed: int | None = None) -> "Spec":
        """A wider family (every spread x factor) with another seed: held-out worlds outside this one.
        Its TOML is written anew, so that workers and replays, which read the recorded text, see the
        widened family too."""
        params = {p.name: p.distribution.widened(factor).entry(p.mode) for p in self.parameters}
        wide = spec_from_dict(params, seed=self.seed + 1_000_003 if seed is None else seed, design=self.design,
                              scenario=self.scenario,
                              identified=None if self.identified is None else self.identified.widened(factor))
        return replace(wide, source=f"# widened x{factor:g} from {self.path}\n" + wide.source, path=self.path)


def _line(text: str, key: str) -> int | None:
    """Line (1-based) where `key` is first written in the TOML text, when it can be found."""
    pattern = re.compile(r"""(^|[\s."'\[])""" + re.escape(key) + r"""(["'\]\s=.]|$)""")
    for i, line in enumerate(text.splitlines(), 1):
        if pattern.search(line.split("#", 1)[0]):
            return i
    return None


def _number(value, key: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SpecError(f"{where}: {key} must be a finite number, got {value!r}")
    return float(value)


def _distribution(entry: dict, where: str) -> Distribution:
    known = sorted({k for keys in _KEYS.values() for k in keys} | {"weights"} | set(_COMMON))
    for key in entry:
        if key not in known:
            raise SpecError(f"{where}: unknown key {key!r}; {nearest_names(key, known)}")
    kind = entry.get("distribution")
    if kind not in DISTRIBUTIONS:
        raise SpecError(f"{where}: distribution must be one of {', '.join(DISTRIBUTIONS)}, got {kind!r}"
                        + (f"; {nearest_names(kind, DISTRIBUTIONS)}" if isinstance(kind, str) else ""))
    allowed = _KEYS[kind] + _OPTIONAL.get(kind, ()) + _COMMON
    for key in entry:
        if key not in allowed:
            raise SpecError(f"{where}: unknown key {key!r} for a {kind} distribution; {nearest_names(key, allowed)}")
    missing = [k for k in _KEYS[kind] if k not in entry]
    if missing:
        raise SpecError(f"{where}: a {kind} distribution needs {', '.join(missing)}")
    if kind == "choice":
        values = entry["values"]
        if not isinstance(values, list) or not values:
            raise SpecError(f"{where}: values must be a non-empty list of numbers")
        values = [_number(v, "values", where) for v in values]
        weights = entry.get("weights", [1.0] * len(values))
        if not isinstance(weights, list) or len(weights) != len(values):
            raise SpecError(f"{where}: weights must be a list of {len(values)} numbers, one per value")
        weights = [_number(w, "weights", where) for w in weights]
        if min(weights) < 0 or sum(weights) <= 0:
            raise SpecError(f"{where}: weights must be non-negative with a positive sum, got {weights}")
        return Distribution(kind, {"values": values, "weights": weights})
    args = {k: _number(entry[k], k, where) for k in _KEYS[kind]}
    if "low" in args and args["low"] > args["high"]:
        raise SpecError(f"{where}: low {args['low']:g} is above high {args['high']:g}")
    if kind == "log-uniform" and args["low"] <= 0:
        raise SpecError(f"{where}: a log-uniform distribution needs low > 0, got {args['low']:g}")
    if "std" in args and args["std"] < 0:
        raise SpecError(f"{where}: std must be non-negative, got {args['std']:g}")
    return Distribution(kind, args)


def parse_spec(text: str, path: str = "<spec>", identified=None) -> Spec:
    """A Spec from TOML text; SpecError names the key and line of what is wrong. `identified`
    (an Identified) supplies the data of an [identified] table instead of its parameters file
    (workers and replays pass the data recorded with the sweep)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    for key in data:
        if key not in TOP_KEYS:
            line = _line(text, key)
            raise SpecError(f"{path}{f':{line}' if line else ''}: unknown key {key!r}; {nearest_names(key, TOP_KEYS)}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(f"{path}:{_line(text, 'seed')}: seed must be a non-negative integer, got {seed!r}")
    design = data.get("design", "random")
    if design not in DESIGNS:
        raise SpecError(f"{path}:{_line(text, 'design')}: design must be one of {DESIGNS}, got {design!r}")
    scenario = data.get("scenario")
    if scenario is not None and not isinstance(scenario, str):
        raise SpecError(f"{path}:{_line(text, 'scenario')}: scenario must be a name, got {scenario!r}")
    table = data.get("parameters", {})
    if not isinstance(table, dict):
        raise SpecError(f"{path}: 'parameters' must be a table of named parameters")
    params = []
    for name, entry in table.items():
        line = _line(text, name)
        where = f"{path}:{line}: parameters.{name!r}" if line else f"{path}: parameters.{name!r}"
        if not isinstance(entry, dict):
            raise SpecError(f"{where} must be a table with distribution, its arguments and mode")
        mode = entry.get("mode")
        if mode is not None and mode not in MODES:
            raise SpecError(f"{where}: mode must be one of {', '.join(MODES)}, got {mode!r}")
        params.append(Parameter(name, _distribution(entry, where), mode, line))
    ident = _identified(data.get("identified"), text, path, identified)
    if not params and ident is None:
        raise SpecError(f"{path}: the spec has no [parameters] and no [identified]: it changes nothing")
    if ident is not None and design != "random":
        raise SpecError(f"{path}:{_line(text, 'design')}: [identified] draws each world's model by a Markov chain, not "
                        f"from the design's uniforms: use design = \"random\", not {design!r}")
    return Spec(tuple(params), seed, scenario, design, text, path, ident)


def _identified(table, text: str, path: str, given=None):
    """The Identified of an [identified] table (None without one)."""
    if table is None:
        return None
    from .identified import Identified

    line = _line(text, "identified")
    where = f"{path}:{line}: [identified]" if line else f"{path}: [identified]"
    if not isinstance(table, dict):
        raise SpecError(f"{where} must be a table (parameters, scale, prior_width, steps, friction)")
    for key in table:
        if key not in IDENTIFIED_KEYS:
            raise SpecError(f"{where}: unknown key {key!r}; {nearest_names(key, IDENTIFIED_KEYS)}")
    settings = {}
    for key in ("scale", "prior_width"):
        if key in table:
            settings[key] = _number(table[key], key, where)
    if "steps" in table:
        steps = table["steps"]
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise SpecError(f"{where}: steps must be a positive integer, got {steps!r}")
        settings["steps"] = steps
    if "friction" in table:
        if not isinstance(table["friction"], bool):
            raise SpecError(f"{where}: friction must be true or false, got {table['friction']!r}")
        settings["friction"] = table["friction"]
    try:
        if given is not None:
            return replace(given, **settings)
        source = table.get("parameters")
        if not isinstance(source, str) or source == "<memory>":
            raise SpecError(f"{where}: parameters must name the parameters.json of an identification "
                            f"(robodyn identify), got {source!r}")
        file = Path(source)
        if not file.is_absolute() and path != "<spec>":
            file = Path(path).parent / file
        return Identified.from_json(file, **settings)
    except SpecError as e:
        raise SpecError(f"{where}: {e}") from None


def load_spec(path) -> Spec:
    """Read and parse a spec file (TOML)."""
    p = Path(path)
    if not p.is_file():
        raise SpecError(f"spec file not found: {str(p)!r}")
    return parse_spec(p.read_text(encoding="utf-8"), str(p))


def spec_from_dict(parameters: dict, seed: int = 0, design: str = "random", scenario: str | None = None,
                   identified=None) -> Spec:
    """A Spec from Python: {name: {distribution, ..., mode}} (written out as TOML, so it is recorded).
    identified: a parameters.json path, an IdentificationResult or an Identified (its settings kept)."""
    lines = [f"seed = {int(seed)}", f'design = "{design}"'] + ([f'scenario = "{scenario}"'] if scenario else [])
    for name, entry in parameters.items():
        lines.append(f'\n[parameters."{name}"]')
        for k, v in entry.items():
            lines.append(f"{k} = {_toml_value(v)}")
    given = None
    if identified is not None:
        from .identified import Identified

        if isinstance(identified, (str, Path)):
            given = Identified.from_json(identified)
        elif isinstance(identified, Identified):
            given = identified
        else:
            given = Identified.from_result(identified)
        lines += ["\n[identified]", f"parameters = {_toml_value(given.source if isinstance(identified, (str, Path)) else '<memory>')}",
                  f"scale = {given.scale!r}", f"prior_width = {given.prior_width!r}", f"steps = {int(given.steps)}",
                  f"friction = {'true' if given.friction else 'false'}"]
    return parse_spec("\n".join(lines) + "\n", identified=given)


def _toml_value(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


@dataclass
class Resolved:
    """A spec expanded against one world: scalar parameters in a fixed order (the design's columns)."""

    names: list[str]
    distributions: list[Distribution]
    modes: list[str]
    origins: list[Parameter] = field(default_factory=list)
    nominal: dict = field(default_factory=dict, repr=False)  # every name of the world -> nominal value

    @property
    def dimension(self) -> int:
        return len(self.names)

    def values(self, u: Array) -> Array:
        """Parameter values (n, d) at uniforms u (n, d) (one inverse CDF call per distinct distribution:
        a wildcard's names share theirs)."""
        u = np.atleast_2d(u)
        out = np.empty(u.shape[:1] + (self.dimension,))
        for d, cols in self._groups:
            out[:, cols] = d.ppf(u[:, cols].reshape(-1)).reshape(len(u), len(cols))
        return out

    @property
    def _groups(self) -> list:
        groups = self.__dict__.get("_grouped")
        if groups is None:
            by: dict[int, tuple] = {}
            for j, d in enumerate(self.distributions):
                by.setdefault(id(d), (d, []))[1].append(j)
            groups = [(d, np.array(cols)) for d, cols in by.values()]
            self.__dict__["_grouped"] = groups
        return groups
