"""The exception hierarchy: every error robodyn raises on purpose derives from RobodynError."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class RobodynError(Exception):
    """Base class of robodyn's errors."""


class ModelError(RobodynError, ValueError):
    """A robot model is malformed or physically invalid (names the body, joint or frame)."""


class URDFError(ModelError):
    """A URDF file or string cannot be turned into a model (names the file, line and element)."""


class MJCFError(ModelError):
    """An MJCF (MuJoCo XML) file or string cannot be turned into a model (names the file, line and element)."""


class DataError(RobodynError, ValueError):
    """An input array, log or measurement file is malformed (names the argument, row or column)."""


class SimulationError(RobodynError, RuntimeError):
    """A simulation failed; the partial result is attached as ``.result``."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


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
