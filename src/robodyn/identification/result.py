"""The result of an identification fit: base parameters, their statistics, friction, the
identified model, and its readable summary."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..info import table
from ..model.model import Model
from .base import BaseParameters
from .physical import is_physical
from .regression import predict_torques

Array = np.ndarray


@dataclass
class IdentificationResult:
    """Estimated base parameters with their statistics; for physically consistent fits also the
    full standard parameters. Friction per joint in `friction` ({joint: {viscous, coulomb, offset}})."""

    method: str
    model: Model
    base: BaseParameters
    phi_b: Array
    std: Array
    cond: float
    residual_rms: Array  # per joint, N m
    relative_residual_rms: Array  # per joint, residual RMS / torque RMS
    samples: int
    standard: Array | None = None  # full parameter vector (base.names order) when physically consistent
    warnings: list = field(default_factory=list)
    noise_correlation: float = 1.0  # variance inflation for correlated residuals, included in std
    # (r, r) covariance of phi_b: noise_correlation * sigma^2 * (W^T W)^-1 of the (weighted) data, so
    # std = sqrt(diag(covariance)). For the regularised and physically consistent fits it is the same
    # least-squares covariance of the data, evaluated with that fit's residual variance (the prior and
    # the constraints are not in it: it is the spread the data alone allow).
    covariance: Array | None = None

    @property
    def correlation(self) -> Array | None:
        """(r, r) correlation matrix of the base parameters (None without a covariance)."""
        if self.covariance is None:
            return None
        d = np.sqrt(np.maximum(np.diag(self.covariance), 1e-300))
        return self.covariance / np.outer(d, d)

    @property
    def relative_std(self) -> Array:
        """%sigma: 100 std / |estimate| (inf where the estimate is 0)."""
        with np.errstate(divide="ignore"):
            return 100.0 * self.std / np.abs(self.phi_b)

    def predict(self, q, v, a, coulomb=None, features: dict | None = None) -> Array:
        """Torques (N, n) of the identified model at the states (coulomb, features: see regressor)."""
        return predict_torques(self.model, self.base, self.phi_b, q, v, a, coulomb, features=features)

    @property
    def friction(self) -> dict:
        names = self.base.names
        full = self.standard if self.standard is not None else self.base.to_standard(self.phi_b)
        out = {}
        for j in self.model.joint_names:
            out[j] = {k: float(full[names.index(f"{j}.{k}")]) if f"{j}.{k}" in names else 0.0
                      for k in ("viscous", "coulomb", "offset")}
        for jn, key in self.base.extra:  # friction features beyond viscous + Coulomb (N m)
            j = self.model.joint_names[jn]
            out[j][key] = float(full[names.index(f"{j}.{key}")])
        return out

    def identified_model(self) -> Model:
        """The model with the identified parameters: the full set for physically consistent
        fits; otherwise the CAD values moved to match the base parameters (not necessarily physical)."""
        prior = np.concatenate([self.model.inertial_parameters(), np.zeros(len(self.base.names) - 10 * self.model.nbodies)])
        full = self.standard if self.standard is not None else self.base.to_standard(self.phi_b, prior)
        phi = full[: 10 * self.model.nbodies]
        fr = self.friction
        return self.model.with_inertial_parameters(phi).with_joint_friction(
            viscous=np.maximum([fr[j]["viscous"] for j in self.model.joint_names], 0.0),
            coulomb=np.maximum([fr[j]["coulomb"] for j in self.model.joint_names], 0.0))

    def parameter_rows(self, width: int | None = None) -> list[list]:
        """[index, estimate, std, %sigma, description (cut to `width`)] per base parameter, formatted."""
        return [[k, f"{self.phi_b[k]:.6g}", f"{self.std[k]:.3g}", f"{self.relative_std[k]:.2f}", d[:width]]
                for k, d in enumerate(self.base.descriptions())]

    def residual_rows(self) -> list[list]:
        """[joint, residual RMS N m, relative %] per joint, formatted."""
        return [[j, f"{r:.4g}", f"{100 * rr:.2f}"] for j, r, rr in
                zip(self.model.joint_names, self.residual_rms, self.relative_residual_rms)]

    def summary(self, rows: int | None = None) -> str:
        """The base parameters with std and %sigma (the first `rows`), residuals per joint, consistency, warnings."""
        head = (f"{self.method}: {self.base.count} base parameters from {self.samples} samples; condition number "
                f"{self.cond:.3g}; rank tolerance {self.base.tolerance:g}; std include a factor "
                f"{np.sqrt(self.noise_correlation):.2f} for correlated residuals")
        out = [head, table(["#", "estimate", "std", "%sigma", "base parameter"], self.parameter_rows(80)[:rows],
                           align="rrrrl"),
               table(["joint", "residual RMS N m", "relative %"], self.residual_rows(), align="lrr")]
        if self.standard is not None:
            out.append("physically consistent: every pseudo-inertia positive definite" if is_physical(
                self.standard[: 10 * self.model.nbodies]) else "WARNING: not physically consistent")
        out += [f"warning: {w}" for w in self.warnings]
        return "\n".join(out)
