"""Base parameters: the identifiable combinations of the standard parameters (Gautier and Khalil).

The regressor Y (rows: joint torques, columns: parameters) has linearly dependent columns:
some parameters never move the torques, others only in fixed combinations. QR with column
pivoting of Y stacked over random states splits the columns into r independent ones (P1) and
the rest (P2) with Y P2 = Y P1 K, so that

    tau = Y phi = Y P1 (phi_1 + K phi_2) = W phi_b,   phi_b = phi_1 + K phi_2,  W = Y P1.

The rank r is the number of base parameters: 43 for the Panda, 36 for the UR5 and PUMA 560
(inertial parameters only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..dynamics import joint_torque_regressor, regressor_parameter_names
from ..model.model import Model

Array = np.ndarray


@dataclass(frozen=True)
class BaseParameters:
    """The base-parameter map of a model (and the optional friction, offset, armature columns).

    independent (r,) and dependent (p - r,) column indices of the full regressor; K (r, p - r)
    with phi_b = phi[independent] + K phi[dependent]; names of the full columns; tolerance used.
    """

    independent: Array
    dependent: Array
    K: Array
    names: tuple[str, ...]
    tolerance: float
    options: dict
    extra: tuple[tuple[int, str], ...] = ()  # appended friction columns: (joint index, feature key)

    @property
    def count(self) -> int:
        return len(self.independent)

    @property
    def standard_count(self) -> int:
        """Columns of the rigid-body regressor (with friction, offset, armature), before the extra ones."""
        return len(self.names) - len(self.extra)

    def with_extra(self, extra: list[tuple[int, str]], joint_names: tuple[str, ...]) -> "BaseParameters":
        """These base parameters plus extra friction columns (joint index, feature key), each one
        independent (see robodyn.identification.friction); replaces any extra columns there were."""
        from .friction import column_name

        p = self.standard_count
        keep = self.independent[self.independent < p]
        names = self.names[:p] + tuple(column_name(joint_names[j], k) for j, k in extra)
        independent = np.concatenate([keep, p + np.arange(len(extra))])
        K = np.vstack([self.K[: len(keep)], np.zeros((len(extra), self.K.shape[1]))])
        return BaseParameters(independent, self.dependent, K, names, self.tolerance, self.options, tuple(extra))

    def from_standard(self, phi: Array) -> Array:
        """Base parameters (r,) of a full parameter vector phi (p,) (or (..., p))."""
        phi = np.asarray(phi, dtype=float)
        return phi[..., self.independent] + phi[..., self.dependent] @ self.K.T

    def base_regressor(self, Y: Array) -> Array:
        """W = Y[..., independent], the columns of the full regressor that multiply phi_b."""
        return Y[..., self.independent]

    def to_standard(self, phi_b: Array, prior: Array | None = None) -> Array:
        """A full parameter vector with these base parameters: the prior's dependent part is kept
        (zero without a prior), the independent part adjusted to match phi_b exactly."""
        phi = np.zeros(len(self.names)) if prior is None else np.array(prior, dtype=float)
        phi[self.independent] = np.asarray(phi_b) - phi[self.dependent] @ self.K.T
        return phi

    def null_space(self) -> Array:
        """(p, p - r) basis of parameter changes that leave every torque unchanged."""
        N = np.zeros((len(self.names), len(self.dependent)))
        N[self.dependent, np.arange(len(self.dependent))] = 1.0
        N[self.independent] = -self.K
        return N

    def descriptions(self, threshold: float = 1e-10) -> list[str]:
        """One line per base parameter: the standard parameters it combines, with coefficients."""
        out = []
        for i, col in enumerate(self.independent):
            terms = [self.names[col]]
            for j, dep in enumerate(self.dependent):
                k = self.K[i, j]
                if abs(k) > threshold:
                    terms.append(f"{'+' if k > 0 else '-'} {abs(k):.6g} {self.names[dep]}")
            out.append(" ".join(terms))
        return out

    def unidentifiable(self, threshold: float = 1e-10) -> list[str]:
        """Standard parameters that move no torque at all (zero column of K, not a base column)."""
        return [self.names[d] for j, d in enumerate(self.dependent) if np.all(np.abs(self.K[:, j]) <= threshold)]


def find_base_parameters(model: Model, *, friction: bool = False, offset: bool = False, armature: bool = False,
                         samples: int = 60, seed: int = 0, rtol: float = 1e-9) -> BaseParameters:
    """Base parameters of `model` by pivoted QR of the regressor at random states.

    rtol: a column is dependent when its pivot |R_kk| <= rtol * |R_00| (the rank tolerance).
    """
    rng = np.random.default_rng(seed)
    Q = model.random_configuration(samples, seed=rng)
    V, A = rng.normal(size=(samples, model.nv)), rng.normal(size=(samples, model.nv))
    opts = dict(friction=friction, offset=offset, armature=armature)
    Y = joint_torque_regressor(model, Q, V, A, **opts)
    Y = Y.reshape(-1, Y.shape[-1])
    # Columns that are zero up to rounding move no torque. The others are scaled to unit norm
    # so that the pivoting ranks them by independence rather than by their units.
    norms = np.linalg.norm(Y, axis=0)
    alive = norms > 1e-10 * norms.max()
    scale = np.where(alive, norms, 1.0)
    _, R, perm = scipy.linalg.qr(np.where(alive, Y / scale, 0.0), mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > rtol * diag[0]))
    independent, dependent = np.sort(perm[:rank]), perm[rank:]
    # K from least squares on the unscaled columns: Y[:, dependent] = Y[:, independent] K^T
    K, *_ = np.linalg.lstsq(Y[:, independent], Y[:, dependent], rcond=None)  # (r, p - r)
    K[np.abs(K) < 1e-12] = 0.0
    names = tuple(regressor_parameter_names(model, **opts))
    return BaseParameters(independent, dependent, K, names, rtol, opts)
