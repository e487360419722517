"""Can these samples identify what is asked? Checks made before any fit is reported.

- every joint must move: at least `MIN_MOVING` samples whose equation counts (not masked as
  too slow) and whose speed is at least the slow-joint threshold (`min_speed` of prepare, or
  `MOVING_SPEED`); a log of a robot at rest, too short or too slow fails here. Estimators with
  a prior (regularised, physically consistent) accept joints that do not move, with a note
  that the prior decides their parameters, but refuse when the robot is still (fewer than MIN_MOVING moving samples over all joints);
- the base regressor must have full numerical rank after column equilibration (each column
  scaled to unit norm, so units do not matter): singular values below `RANK_RTOL` times the
  largest count as unexcited. The parameters that dominate those directions are named.
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError
from .preprocess import Samples

Array = np.ndarray

MIN_MOVING = 50  # samples per joint that must be moving
MOVING_SPEED = 0.01  # rad/s (m/s): the default speed of a "moving" sample when prepare masked none
RANK_RTOL = 1e-6  # relative singular value of the equilibrated base regressor below which a direction is unexcited


class IdentificationError(DataError):
    """The data cannot identify what is asked (the robot hardly moves, or too few directions are excited)."""


def moving_counts(samples, speed: float | None = None) -> tuple[Array, float]:
    """(samples per joint (n,) that count and move at least `speed`, the speed used) of Samples
    or of a StreamedSamples after its pass."""
    if speed is None:
        speed = float(samples.info.get("min_speed") or 0.0) or MOVING_SPEED
    if not isinstance(samples, Samples):  # a StreamedSamples counted them in its pass
        return samples.moving_counts(speed), speed
    moving = np.abs(samples.v) >= speed
    if samples.weights is not None:
        moving &= samples.weights > 0
    return moving.sum(axis=0), speed


def motion_message(samples: Samples, minimum: int = MIN_MOVING) -> tuple[str | None, bool]:
    """(None when every joint has `minimum` moving samples, else a message naming the joints that
    do not; whether the robot is still: fewer than `minimum` moving samples over all joints)."""
    counts, speed = moving_counts(samples)
    slow = [(j, int(c)) for j, c in zip(samples.joint_names, counts) if c < minimum]
    if not slow:
        return None, False
    info = samples.info
    where = (f" after filtering (cut-off {info['cutoff']} Hz), trimming and masking" if "cutoff" in info else "")
    names = ", ".join(f"{j} ({c})" for j, c in slow)
    return (f"too few moving samples: {len(slow)} of {len(counts)} joints move at {speed:g} rad/s or faster in "
            f"fewer than {minimum} of {len(samples)} samples{where}: {names}"), int(counts.sum()) < minimum


ADVICE = ("the log is too short, too slow or the robot does not move; record an excitation trajectory "
          "(robodyn excite) that moves every joint")


def _equilibrated_singular(R: Array | None, G: Array | None) -> tuple[Array, Array, Array]:
    """(singular values, right singular vectors (rows), zero-column mask) of the base regressor
    with unit-norm columns, from its triangular factor R or its Gram matrix G = W^T W."""
    if G is not None:
        d = np.sqrt(np.maximum(np.diag(G), 0.0))
        zero = d <= 1e-150
        dd = np.where(zero, 1.0, d)
        lam, V = np.linalg.eigh(G / np.outer(dd, dd))
        order = np.argsort(lam)[::-1]
        return np.sqrt(np.maximum(lam[order], 0.0)), V[:, order].T, zero
    d = np.linalg.norm(R, axis=0)
    zero = d <= 1e-300
    _, s, Vt = np.linalg.svd(R / np.where(zero, 1.0, d))
    return s, Vt, zero


def unexcited(R: Array | None, names: list[str], G: Array | None = None,
              rtol: float = RANK_RTOL) -> tuple[int, list[str]]:
    """(numerical rank of the base regressor after column equilibration, names of the parameters
    dominating its unexcited directions), from R (p, p) or, when given, the Gram matrix G (p, p)."""
    s, Vt, zero = _equilibrated_singular(R, G)
    weak = (s <= rtol * max(s[0], 1e-300)) | (s <= 1e-150)
    rank = int(np.sum(~weak))
    hit = zero.copy()
    for v in Vt[weak]:
        hit |= np.abs(v) >= 0.3 * np.abs(v).max()
    return rank, [n for n, h in zip(names, hit) if h]


def rank_message(R: Array | None, names: list[str], cond: float, G: Array | None = None) -> str | None:
    """None when the base regressor has full equilibrated rank, else a message naming the rank and
    the unexcited parameters (R or G as for `unexcited`)."""
    rank, weak = unexcited(R, names, G)
    if rank == len(names):
        return None
    shown = ", ".join(weak[:8]) + (f" and {len(weak) - 8} more" if len(weak) > 8 else "")
    return (f"the data do not excite all {len(names)} base parameters (regressor rank {rank} of {len(names)} "
            f"after column equilibration, condition number {cond:.3g}); unexcited: {shown}")
