"""Worlds drawn from an identification result: the family of models the data allow.

An identification (robodyn.identification) estimates the base parameters phi_b = B x (r,) of the
full parameter vector x (p,: 10 per body, then joint friction, offsets, armature) with covariance
Sigma; the data say nothing about the null space of B. A spec's ``[identified]`` table draws each
world's model from the posterior of x given that result and physics:

    p(x | data) ~ N(B x; phi_b, Sigma) * N(x; x_cad, P) * [every body's pseudo-inertia J_b(x) > 0]
                  * [every joint's viscous and Coulomb friction > 0],

the CAD prior N(x_cad, P) (the scenario's model; per body standard deviations `prior_width` x
(m, m l, m l^2) for mass, first moments and inertias, l the body's length scale; wide ones for
friction and offsets) deciding only what the data leave open. Without the last two factors this is a
Gaussian N(mu, S) (conjugate: S^-1 = B^T Sigma^-1 B + P^-1); with them, that Gaussian restricted
to the physical set C, a convex set. Each world runs its own Markov chain on it, seeded by (spec
seed, world index) and started from a point inside C near the restricted mode (Newton's method on
the Gaussian's log-density plus log-det and log barriers): `steps` trajectories of exact
Hamiltonian Monte Carlo (robodyn.randomisation.exact_hmc; Pakman and Paninski 2014). In the
Gaussian's whitened coordinates a trajectory is an ellipse, followed exactly and reflected where
it meets C's boundary; nothing is rejected, every state is physical, and a trajectory of time
pi / 2 is an independent draw wherever physics does not bind. A world is an independent draw of
the chain's law, which tends to the posterior as `steps` grows; Posterior.diagnostics compares
it with one long chain. On the Panda log in shared/data (64 base parameters of 91, 7 bodies, 14
friction coefficients) a trajectory meets ~75 boundaries; worlds of 5 trajectories have, along
Sigma's principal axes, the variance of a 4000-trajectory chain (ratio min / median / max 0.78 /
1.00 / 1.24 over 200 worlds, within sampling error) at the cost of 10 sweeps of the elliptical
slice sampler (block Gibbs over the base and null-space coordinates) that this replaces (3.9 and
3.8 ms a world in the same run). That one shrank its ellipses towards the current point in the
thin set: after 10, 40 and 160 sweeps its worlds had 0.28, 0.56 and 0.87 of its own target's
variance (median; benchmarks/sweep.py prints the new chains' figures, docs/benchmarks.md both).

Why not draw b ~ N(phi_b, Sigma) and find a physical x for each draw? That was tried first: the
null space left free, the physically consistent x nearest the CAD found by a convex projection,
and a semidefinite feasibility programme as the oracle. On the Panda log in shared/data the
feasible set F = B(C) holds almost none of the Gaussian's mass: 0 of 20 draws at 1 sigma and 1 of
20 at 0.1 sigma had any physical x (the OLS estimate itself has none; the physical fit's lies on
F's boundary), although the true parameters are well inside F. The data fix some combinations
tightly, physics others, and their intersection is a thin sliver: rejection keeps next to nothing,
and forcing draws onto F distorts them. A Laplace approximation in log-Cholesky coordinates (every
draw physical) fails the other way: the prior-dominated directions curve in those coordinates and
its draws leave the data's base parameters by hundreds of sigma (importance efficiency 0.3 %).
The restricted posterior is what both pieces of information say. Where physics does not bind, its
base covariance is Sigma shrunk only by the prior (tests/test_randomisation.py checks the family's
base covariance against Sigma within sampling error); where it binds, it is narrower, as it must be
(benchmarks/sweep.py prints the variance ratios for the Panda).

Joint viscous and Coulomb friction are applied to the plant (`friction`, default on; they are
positive in every draw, as the posterior requires); offsets are a sensor's and are not applied.
The draws are not those of a sample design: a spec with [identified] takes design "random".
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import scipy.linalg

from ..model.inertia import PARAMETER_NAMES, physical_violations, pseudo_inertia
from ..model.model import Model
from .spec import SpecError

Array = np.ndarray


@dataclass(frozen=True, eq=False)
class Identified:
    """An identification result's base parameters, their covariance and the base map, with the
    spec's settings: `scale` multiplies Sigma's standard deviations (held-out families: a wider
    one), `prior_width` the CAD prior's relative width, `steps` the exact HMC trajectories per world,
    `friction` applies the drawn joint viscous and Coulomb friction to the plant."""

    names: tuple[str, ...]
    independent: Array
    dependent: Array
    K: Array
    phi: Array  # (r,) estimated base parameters
    covariance: Array  # (r, r)
    standard: Array | None = None  # (p,) the fit's full physically consistent set
    source: str = "<memory>"
    robot: str = ""
    method: str = ""
    scale: float = 1.0
    prior_width: float = 0.5
    steps: int = 5
    friction: bool = True
    line: int | None = field(default=None, compare=False)

    def __post_init__(self):
        r, p = len(self.independent), len(self.names)
        where = f"identification {self.source!r}"
        shapes = {"phi": (self.phi, (r,)), "covariance": (self.covariance, (r, r)),
                  "K": (self.K, (r, p - r)), "dependent": (self.dependent, (p - r,))}
        for key, (value, shape) in shapes.items():
            if np.shape(value) != shape:
                raise SpecError(f"{where}: {key} has shape {np.shape(value)}, expected {shape} for {r} base "
                                f"parameters of {p} standard ones")
        if self.standard is not None and np.shape(self.standard) != (p,):
            raise SpecError(f"{where}: the prior has {np.size(self.standard)} values, expected {p}")
        C = np.asarray(self.covariance, dtype=float)
        if not np.all(np.isfinite(C)) or not np.allclose(C, C.T, rtol=1e-8, atol=1e-14 * np.abs(C).max()):
            raise SpecError(f"{where}: base_parameter_covariance must be a finite symmetric matrix")
        if np.linalg.eigvalsh(0.5 * (C + C.T))[0] < -1e-9 * max(np.abs(C).max(), 1e-300):
            raise SpecError(f"{where}: base_parameter_covariance is not positive semi-definite")
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise SpecError(f"{where}: scale must be a positive number, got {self.scale!r}")
        if isinstance(self.steps, bool) or not isinstance(self.steps, (int, np.integer)) or self.steps < 1:
            raise SpecError(f"{where}: steps must be a positive integer, got {self.steps!r}")
        if not (math.isfinite(self.prior_width) and self.prior_width > 0):
            raise SpecError(f"{where}: prior_width must be a positive number, got {self.prior_width!r}")

    def __getstate__(self) -> dict:  # the per-process posterior cache is not sent to workers
        return {k: v for k, v in self.__dict__.items() if k not in ("_posterior", "axes")}

    # ------------------------------------------------------------------ reading and writing
    @classmethod
    def from_mapping(cls, data: dict, source: str = "<memory>", **settings) -> "Identified":
        """From parameters.json's content (robodyn identify): base_parameters, base_parameter_covariance
        and base_parameter_map."""
        missing = [k for k in ("base_parameters", "base_parameter_covariance", "base_parameter_map") if
                   data.get(k) is None]
        if missing:
            raise SpecError(f"identification {source!r} has no {', '.join(missing)}: write it with a robodyn "
                            "version whose identify records the covariance and the base-parameter map")
        bmap = data["base_parameter_map"]
        try:
            phi = np.array([row["value"] for row in data["base_parameters"]], dtype=float)
            arrays = dict(names=tuple(bmap["names"]), independent=np.array(bmap["independent"], dtype=np.int64),
                          dependent=np.array(bmap["dependent"], dtype=np.int64),
                          K=np.array(bmap["K"], dtype=float).reshape(len(phi), -1),
                          covariance=np.array(data["base_parameter_covariance"], dtype=float))
            prior = bmap.get("prior")
            standard = None if prior is None else np.array(prior, dtype=float)
        except (KeyError, TypeError, ValueError) as e:
            raise SpecError(f"identification {source!r}: malformed base parameters or map: {e}") from None
        return cls(phi=phi, standard=standard, source=source, robot=str(data.get("robot", "")),
                   method=str(data.get("method", "")), **arrays, **settings)

    @classmethod
    def from_json(cls, path, **settings) -> "Identified":
        """From a parameters.json written by `robodyn identify`; SpecError when missing or not JSON."""
        p = Path(path)
        if not p.is_file():
            raise SpecError(f"identification parameters file not found: {str(p)!r} (robodyn identify writes "
                            "parameters.json)")
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise SpecError(f"identification {str(p)!r} is not readable JSON: {e}") from None
        return cls.from_mapping(data, str(p), **settings)

    @classmethod
    def from_result(cls, result, **settings) -> "Identified":
        """From a robodyn.identification IdentificationResult (its covariance must be set)."""
        if result.covariance is None:
            raise SpecError("the identification result has no covariance of its base parameters")
        b = result.base
        return cls(tuple(b.names), np.asarray(b.independent), np.asarray(b.dependent), np.asarray(b.K, dtype=float),
                   np.asarray(result.phi_b, dtype=float), np.asarray(result.covariance, dtype=float),
                   None if result.standard is None else np.asarray(result.standard, dtype=float),
                   "<IdentificationResult>", result.model.name, result.method, **settings)

    def to_dict(self) -> dict:
        """JSON-ready data and settings (recorded with a sweep, so that a replay needs no file)."""
        return {"names": list(self.names), "independent": self.independent.tolist(),
                "dependent": self.dependent.tolist(), "K": self.K.tolist(), "phi": self.phi.tolist(),
                "covariance": self.covariance.tolist(),
                "standard": None if self.standard is None else self.standard.tolist(), "source": self.source,
                "robot": self.robot, "method": self.method, "scale": self.scale, "prior_width": self.prior_width, "steps": self.steps,
                "friction": self.friction}

    @classmethod
    def from_dict(cls, d: dict) -> "Identified":
        """An Identified from its to_dict form (as a sweep's metadata stores it)."""
        return cls(tuple(d["names"]), np.array(d["independent"], dtype=np.int64), np.array(d["dependent"], dtype=np.int64),
                   np.array(d["K"], dtype=float).reshape(len(d["phi"]), -1), np.array(d["phi"], dtype=float),
                   np.array(d["covariance"], dtype=float),
                   None if d.get("standard") is None else np.array(d["standard"], dtype=float), d.get("source", ""),
                   d.get("robot", ""), d.get("method", ""), float(d.get("scale", 1.0)), float(d.get("prior_width", 0.5)), int(d.get("steps", 5)),
                   bool(d.get("friction", True)))

    @property
    def digest(self) -> str:
        """A fingerprint of the data and settings (workers key their cached family on it)."""
        import hashlib

        h = hashlib.sha1()
        for a in (self.phi, self.covariance, self.K, self.independent, self.dependent):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((self.names, self.scale, self.prior_width, self.steps, self.friction,
                       None if self.standard is None else self.standard.tobytes())).encode())
        return h.hexdigest()

    def widened(self, factor: float) -> "Identified":
        """A copy whose covariance's standard deviations are `factor` times wider (held-out families)."""
        return replace(self, scale=self.scale * factor)

    # ------------------------------------------------------------------ the Gaussian of the base parameters
    @property
    def count(self) -> int:
        return len(self.independent)

    @cached_property
    def axes(self) -> tuple[Array, Array]:
        """(sqrt(lambda) (r,), V (r, r)): principal standard deviations (largest first) and axes of Sigma."""
        C = 0.5 * (self.covariance + self.covariance.T)
        lam, V = np.linalg.eigh(C)
        order = np.argsort(lam)[::-1]
        return np.sqrt(np.maximum(lam[order], 0.0)), V[:, order]

    def base_of(self, x: Array) -> Array:
        """B x: the base parameters (r,) of full parameter vectors x (p,) or (n, p)."""
        x = np.asarray(x, dtype=float)
        return x[..., self.independent] + x[..., self.dependent] @ self.K.T

    def whitened(self, b: Array) -> Array:
        """Base parameters b (..., r) in the estimate's principal standard deviations: N(0, I) for b ~ N(phi, Sigma)."""
        sd, V = self.axes
        return ((np.asarray(b, dtype=float) - self.phi) @ V) / np.where(sd > 0, sd, 1.0)

    def posterior(self, model: Model) -> "Posterior":
        """The posterior of `model`'s parameters given this result (cached for the last model)."""
        cache = self.__dict__.setdefault("_posterior", [None, None])
        if cache[0] is not model:
            cache[:] = [model, Posterior(self, model)]
        return cache[1]


@dataclass
class Realisation:
    """A drawn model: inertial parameters (nb, 10) of the world's model, its joint viscous and
    Coulomb friction (nv,) (None: the model's), the full vector x (p,), its base parameters'
    scores z (r,) on Sigma's principal axes, and how often its chain met a body's boundary."""

    inertial: Array
    viscous: Array | None
    coulomb: Array | None
    x: Array
    scores: Array
    bounces: int


_E = pseudo_inertia(np.eye(10))  # (10, 4, 4): d J / d phi_k (the pseudo-inertia is linear in phi)
_E_FLAT = _E.reshape(10, 16)
TRAJECTORY_TIME = math.pi / 2  # of each exact HMC trajectory: an independent draw where no body binds


class Posterior:
    """The posterior of a model's parameters given an identification result, restricted to physical
    bodies, and its sampler (see the module doc)."""

    def __init__(self, ident: Identified, model: Model):
        self.ident, self.model = ident, model
        self.abandoned = 0  # exact HMC trajectories given up (numerical trouble) in this process
        names, p, where = ident.names, len(ident.names), f"identification {ident.source!r}"
        bodies: list[str] = []
        for k, n in enumerate(names):
            head, _, tail = n.rpartition(".")
            if tail not in PARAMETER_NAMES:
                continue
            if head not in model.body_names:
                from ..errors import nearest_names

                raise SpecError(f"{where}: its parameter {n!r} names body {head!r}, which the scenario's world model "
                                f"{model.name!r} does not have; {nearest_names(head, model.body_names)}")
            if head not in bodies:
                bodies.append(head)
            if k != 10 * bodies.index(head) + PARAMETER_NAMES.index(tail):
                raise SpecError(f"{where}: inertial parameters must come first, 10 per body in robodyn's order; "
                                f"{n!r} is column {k}")
        self.pin = pin = 10 * len(bodies)
        self.body_names = tuple(bodies)
        self.bodies = np.array([model.body_id(b) for b in bodies], dtype=np.int64)
        joints = {j: int(model.v_index[i]) for i, j in enumerate(model.joint_names)}
        self.friction_cols: dict[str, list[tuple[int, int]]] = {"viscous": [], "coulomb": []}
        self.friction_joints: set[str] = set()
        for c in range(pin, p):
            joint, _, key = names[c].rpartition(".")
            if key in self.friction_cols and joint in joints:
                self.friction_cols[key].append((c, joints[joint]))
                self.friction_joints.add(joint)
        B = np.zeros((ident.count, p))
        B[np.arange(ident.count), ident.independent] = 1.0
        B[:, ident.dependent] += ident.K
        self.B = B
        # the CAD prior: per body sd prior_width x (m, m l, m l^2), l = sqrt(tr(I_origin) / 2m)
        cad = model.inertial[self.bodies]
        for b, phi in zip(bodies, cad):
            bad = physical_violations(phi)
            if bad or phi[0] <= 0:
                raise SpecError(f"{where}: the CAD body {b!r} of the scenario's model is not physical "
                                f"({'; '.join(bad) or 'no mass'}); the prior must be")
        m = cad[:, 0]
        ell = np.sqrt((cad[:, 4] + cad[:, 6] + cad[:, 9]) / (2.0 * m))
        sd = np.empty((len(bodies), 10))
        sd[:, 0], sd[:, 1:4], sd[:, 4:] = m, (m * ell)[:, None], (m * ell**2)[:, None]
        x_cad = np.zeros(p)
        x_cad[:pin] = cad.reshape(-1)
        for key, values in (("viscous", model.viscous), ("coulomb", model.coulomb)):
            for c, d in self.friction_cols[key]:
                x_cad[c] = values[d]
        prior_sd = np.concatenate([ident.prior_width * sd.reshape(-1), np.ones(p - pin)])  # linear: 1 (SI), wide
        self.x_cad = x_cad
        # the Gaussian part: precision B^T Sigma^-1 B + P^-1 = L L^T, its mean, F = L^-T (F F^T = its inverse)
        sdev, V = ident.axes
        sdev = np.maximum(ident.scale * sdev, max(sdev[0], 1e-300) * 1e-9)
        WB = (V / sdev).T @ B
        precision = WB.T @ WB + np.diag(prior_sd**-2.0)
        L = np.linalg.cholesky(precision)
        self.L = L
        self.F = scipy.linalg.solve_triangular(L.T, np.eye(p), lower=False)  # F F^T = precision^-1
        self.mu = scipy.linalg.cho_solve((L, True), WB.T @ ((V / sdev).T @ ident.phi) + x_cad / prior_sd**2)
        self.precision = precision
        # whitened coordinates w (x = mu + F w, N(0, I) before physics): body b's pseudo-inertia is
        # J0_b + G_b w, its 16 entries at rows 16 b .. 16 b + 15 of G (robodyn.randomisation.exact_hmc)
        nb = len(bodies)
        self.G = np.ascontiguousarray(np.einsum("kij,bkp->bijp", _E, self.F[:pin].reshape(nb, 10, p)).reshape(16 * nb, p))
        self.gram = self.G @ self.G.T
        self.J0 = np.ascontiguousarray(np.einsum("kij,bk->bij", _E, self.mu[:pin].reshape(nb, 10)))
        # and the joint viscous and Coulomb friction coefficients, x_c = h0 + H w > 0
        self.positive = np.array(sorted(c for key in ("viscous", "coulomb") for c, _ in self.friction_cols[key]),
                                 dtype=np.int64)
        self.H = np.ascontiguousarray(self.F[self.positive])
        self.h0 = np.ascontiguousarray(self.mu[self.positive])
        self.HG, self.HH = self.H @ self.G.T, self.H @ self.H.T

    def physical(self, x: Array) -> bool:
        """Every body's pseudo-inertia positive definite (a Cholesky factorisation exists)."""
        try:
            np.linalg.cholesky((x[: self.pin].reshape(-1, 10) @ _E_FLAT).reshape(-1, 4, 4))
        except np.linalg.LinAlgError:
            return False
        return True

    @cached_property
    def start(self) -> Array:
        """A point inside the support near the mode of the restricted Gaussian, where every chain
        starts: the minimiser of (x - mu)^T S^-1 (x - mu) / 2 - sum_b log det J_b(x) - sum_c log x_c
        (c: the friction coefficients) by damped Newton from the CAD (its friction moved inside)."""
        pin, nb, cols = self.pin, len(self.bodies), self.positive
        x = self.x_cad.copy()
        sd = np.sqrt(np.einsum("ij,ij->i", self.F, self.F))
        x[cols] = np.maximum(np.maximum(x[cols], self.mu[cols]), 0.0) + sd[cols]

        def value(x):
            J = pseudo_inertia(x[:pin].reshape(nb, 10))
            sign, logdet = np.linalg.slogdet(J)
            if np.any(sign <= 0) or not self.physical(x) or np.any(x[cols] <= 0.0):
                return math.inf
            d = x - self.mu
            return 0.5 * d @ self.precision @ d - float(np.sum(logdet)) - float(np.sum(np.log(x[cols])))

        f = value(x)
        for _ in range(200):
            Jinv = np.linalg.inv(pseudo_inertia(x[:pin].reshape(nb, 10)))
            g = self.precision @ (x - self.mu)
            g[:pin] -= np.einsum("kij,bji->bk", _E, Jinv).reshape(-1)
            g[cols] -= 1.0 / x[cols]
            M = Jinv[:, None] @ _E[None]
            H = self.precision.copy()
            H[cols, cols] += x[cols] ** -2.0
            Hb = np.einsum("bkij,blji->bkl", M, M)
            for b in range(nb):
                H[10 * b:10 * b + 10, 10 * b:10 * b + 10] += Hb[b]
            step = -np.linalg.solve(H, g)
            decrement = float(-g @ step)
            if decrement < 1e-10:
                break
            t = 1.0
            while t > 1e-12:
                f_new = value(x + t * step)
                if f_new <= f - 0.25 * t * decrement:
                    break
                t *= 0.5
            else:
                break
            x, f = x + t * step, f_new
        return x

    @property
    def _constraints(self) -> tuple:
        return self.G, self.gram, self.J0, self.H, self.h0, self.HG, self.HH

    @cached_property
    def start_w(self) -> Array:
        """`start` in the whitened coordinates w = L^T (x - mu)."""
        return self.L.T @ (self.start - self.mu)

    def sample(self, seed, steps: int | None = None) -> tuple[Array, int]:
        """(x, reflections): the state after `steps` exact HMC trajectories (robodyn.randomisation.
        exact_hmc, each of time pi / 2) from `start` of a chain seeded by `seed` (an int, a sequence of
        ints or a numpy Generator), and the number of times they met a body's boundary."""
        from .exact_hmc import chain

        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(np.random.SeedSequence(seed))
        steps = self.ident.steps if steps is None else int(steps)
        velocities = rng.standard_normal((steps, len(self.mu)))
        stats = np.zeros(3, dtype=np.int64)
        w = chain(self.start_w.copy(), velocities, TRAJECTORY_TIME, *self._constraints, stats)
        self.abandoned += int(stats[1])
        return self.mu + self.F @ w, int(stats[0])

    def realise(self, seed, steps: int | None = None) -> Realisation:
        """The model of one world: a chain seeded by `seed` (an int, a sequence of ints or a Generator)."""
        x, bounces = self.sample(seed, steps)
        inertial = self.model.inertial.copy()
        inertial[self.bodies] = x[: self.pin].reshape(-1, 10)
        viscous = coulomb = None
        if self.ident.friction and self.friction_joints:
            viscous, coulomb = self.model.viscous.copy(), self.model.coulomb.copy()
            for c, d in self.friction_cols["viscous"]:
                viscous[d] = max(x[c], 0.0)
            for c, d in self.friction_cols["coulomb"]:
                coulomb[d] = max(x[c], 0.0)
        return Realisation(inertial, viscous, coulomb, x, self.ident.whitened(self.ident.base_of(x)), bounces)

    def long_chain(self, trajectories: int, seed: int = 0) -> Array:
        """The whitened base-parameter scores (trajectories, r) of one chain from `start` after each of
        its trajectories: a reference for the per-world chains (discard its first few)."""
        from .exact_hmc import chain

        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x10C]))
        w, stats = self.start_w.copy(), np.zeros(3, dtype=np.int64)
        X = np.empty((trajectories, len(self.mu)))
        for k in range(trajectories):
            chain(w, rng.standard_normal((1, len(self.mu))), TRAJECTORY_TIME, *self._constraints, stats)
            X[k] = self.mu + self.F @ w
        self.abandoned += int(stats[1])
        return self.ident.whitened(self.ident.base_of(X))

    def diagnostics(self, n: int = 300, seed: int = 0, reference: int = 0) -> dict:
        """How the family compares with the identification, from n worlds: `variance_ratio` (min,
        median, max over Sigma's principal axes of the family's base-parameter variance over Sigma's
        (times scale^2); `variance_ratios` all of them), `mean_shift` (largest |mean| of the
        family's whitened base parameters), `bounces` (mean reflections per world), `abandoned`
        (trajectories given up for numerical trouble, the chain staying where it was),
        `converged` (the largest change of a variance ratio with twice the steps, in units of its
        sampling error: about 1-3 when the chains have converged), `friction_clipped` (share of
        worlds with a friction coefficient below zero, applied as zero). With `reference` > 0, also
        one chain of that many trajectories (long_chain, its first tenth discarded):
        `reference_ratio` (min, median, max of its variance ratios) and `against_reference` (min,
        median, max over the axes of the family's variance over the long chain's; 1 within about
        sqrt(2 / n) when the worlds' chains have converged)."""
        steps = self.ident.steps
        out = {}
        for k, s in ((1, steps), (2, 2 * steps)):
            draws = [self.realise([seed, i, k], s) for i in range(n)]
            w = np.array([d.scores for d in draws]) / self.ident.scale
            out[k] = (np.var(w, axis=0, ddof=1), w.mean(axis=0), np.mean([d.bounces for d in draws]), draws)
        var, mean, bounces, draws = out[1]
        cols = [c for key in ("viscous", "coulomb") for c, _ in self.friction_cols[key]]
        clipped = float(np.mean(np.any(np.array([d.x[cols] for d in draws]) < 0, axis=1))) if cols else 0.0
        change = float(np.max(np.abs(out[2][0] - var) / (np.maximum(var, out[2][0]) * math.sqrt(4.0 / n))))
        return {"worlds": n, "steps": steps, "variance_ratio": (float(var.min()), float(np.median(var)), float(var.max())),
                "variance_ratios": var, "mean_shift": float(np.abs(mean).max()), "bounces": float(bounces),
                "abandoned": self.abandoned,
                "converged": change, "friction_clipped": clipped, **self._against(var, reference, seed)}

    def _against(self, var: Array, reference: int, seed: int) -> dict:
        if reference <= 0:
            return {}
        scores = self.long_chain(reference, seed)[reference // 10:] / self.ident.scale
        ref = np.var(scores, axis=0, ddof=1)
        r = var / ref
        return {"reference": reference, "reference_ratio": (float(ref.min()), float(np.median(ref)), float(ref.max())),
                "against_reference": (float(r.min()), float(np.median(r)), float(r.max()))}
