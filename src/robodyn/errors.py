"""The exception hierarchy: every error robodyn raises on purpose derives from RobodynError.

One rule decides between the two value errors (both are also ValueErrors):

- ModelError (URDFError, MJCFError for files): the *model* is wrong. A model file, a builder call
  or a ``with_*`` value that would become part of the model is malformed or physically
  impossible; a name that is not a part of the model (body, joint, frame, geometry, calibration
  parameter); or the model cannot do what is asked of it (dynamics without mass, a free joint
  where a fixed base is needed, a chain that is not DH).
- DataError: any other bad *argument*. An option string not among its choices (``loss``,
  ``criterion``, ``measure``, ``integrator``, ``mimic``, ``meshes``, an unknown robot name...),
  a number out of range, an array of the wrong shape or not finite, a data file (log,
  measurements, poses, spec) that cannot be read. Command-line options are arguments too.

SimulationError is a run that failed (not a bad input), with the partial result attached;
PlanningError is a trajectory optimisation that did not converge, with the solver's status and
its best iterate attached. NotSupportedError (also a NotImplementedError) is a valid request outside
what robodyn handles, such as step derivatives through rigid contact.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from robodyn.simulation.result import Trajectory


class RobodynError(Exception):
    """Base class of robodyn's errors."""


class ModelError(RobodynError, ValueError):
    """A robot model is malformed or physically invalid, unsuited to the call, or lacks a named
    part (names the body, joint or frame); see the module docstring for the rule."""


class URDFError(ModelError):
    """A URDF file or string cannot be turned into a model (names the file, line and element)."""


class MJCFError(ModelError):
    """An MJCF (MuJoCo XML) file or string cannot be turned into a model (names the file, line and element)."""


class DataError(RobodynError, ValueError):
    """A bad argument: an option not among its choices, a number out of range, a malformed array,
    log or measurement file (names the argument, row or column); see the module docstring."""


class NotSupportedError(RobodynError, NotImplementedError):
    """A valid request that robodyn does not handle (yet): the message names what is not supported
    and, where there is one, the alternative (e.g. step derivatives through rigid contact)."""


class SimulationError(RobodynError, RuntimeError):
    """A simulation failed; the partial result is attached as ``.result``."""

    def __init__(self, message: str, result: Trajectory | None = None):
        super().__init__(message)
        self.result = result


class PlanningError(RobodynError, RuntimeError):
    """A trajectory optimisation failed (infeasible, unreachable target, no convergence): the
    solver's status is ``.status`` and its best iterate, a robodyn.planning.Plan, ``.plan``."""

    def __init__(self, message: str, status: str = "", plan=None):
        super().__init__(message)
        self.status = status
        self.plan = plan


def nearest_names(name: str, valid: Iterable[str]) -> str:
    """A hint for an unknown `name`: the nearest valid names, or the valid names themselves."""
    valid = list(valid)
    close = difflib.get_close_matches(name, valid, n=3, cutoff=0.4)
    if close:
        return "did you mean " + " or ".join(repr(c) for c in close) + "?"
    if len(valid) <= 12:
        return "valid names: " + ", ".join(repr(v) for v in valid)
    return f"{len(valid)} valid names, e.g. " + ", ".join(repr(v) for v in valid[:6])


def suggest(name: str, valid: Iterable[str], what: str) -> str:
    """A message for an unknown `name`, listing the nearest valid names."""
    return f"unknown {what} {name!r}; {nearest_names(name, valid)}"
