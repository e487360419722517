"""Choosing calibration poses: K configurations out of candidates that maximise an observability index.

With J the identification Jacobian of the K poses over the identifiable parameters, columns
scaled so metres and radians compare (rad columns divided by the length scale L), and
sigma_1 >= ... >= sigma_n its singular values (Sun and Hollerbach's review of the indices):

    "product"              O1 = (sigma_1 ... sigma_n)^(1/n) / sqrt(K)   (Borm and Menq; D-optimal)
    "min_singular"         O3 = sigma_n                                 (Nahvi et al.; E-optimal)
    "noise_amplification"  O4 = sigma_n^2 / sigma_1                     (Nahvi and Hollerbach)

Selection: a greedy D-optimal start (each step adds the candidate that most increases
log det J^T J, by the matrix determinant lemma), then exchange passes (Fedorov): every selected
pose is swapped for the candidate that most improves the chosen index, until no swap helps.
Candidates are uniform within the joint limits (less a margin) and, optionally, away from
singularities: the manipulator Jacobian's inverse condition number (angular rows times L) must
exceed `singularity_margin`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._files import atomic_write_text
from .._inputs import Seed, generator, model_first
from ..errors import DataError
from ..model.model import Model
from .error_models import ErrorModel
from .error_models import error_model as _make_error_model
from .identifiability import analyse, identification_jacobian

Array = np.ndarray

CRITERIA = ("product", "min_singular", "noise_amplification")
"""The observability indices `select_poses(criterion=...)` maximises (see the module docstring)."""


def _check_criterion(criterion: str) -> str:
    c = criterion.replace("-", "_")
    if c not in CRITERIA:
        raise DataError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    return c


def observability_index(J: Array, n_poses: int, criterion: str = "product") -> float:
    """Index of a stacked, column-scaled identification Jacobian J (rows, n) of `n_poses` poses."""
    criterion = _check_criterion(criterion)
    s = np.linalg.svd(J, compute_uv=False)
    return _index_from_eigenvalues(s**2, n_poses, criterion)


def _index_from_eigenvalues(ev: Array, k: int, criterion: str) -> Array | float:
    """Index from the eigenvalues (..., n) of J^T J (sigma^2), ascending or not."""
    ev = np.maximum(np.asarray(ev, dtype=float), 0.0)
    n = ev.shape[-1]
    if criterion == "product":
        with np.errstate(divide="ignore"):
            return np.exp(np.sum(np.log(ev), axis=-1) / (2 * n)) / np.sqrt(k)
    smin, smax = np.sqrt(ev.min(axis=-1)), np.sqrt(ev.max(axis=-1))
    return smin if criterion == "min_singular" else smin**2 / smax


def candidate_poses(model: Model, n: int, seed: Seed = 0, frame: str | None = None,
                    limit_margin: float = 0.05, singularity_margin: float | None = 0.02,
                    length_scale: float = 1.0, *, rng: Seed = None) -> Array:
    """n configurations (n, nq) uniform within the joint limits shrunk by limit_margin (rad or m,
    at most 10 % of a range; unlimited joints span +-pi), with the manipulator Jacobian of `frame`
    at inverse condition number >= singularity_margin (None or 0: no filter). seed: an int or a
    numpy Generator (rng= is its deprecated name)."""
    from ..kinematics import frame_jacobian
    from .error_models import default_frame

    rng = generator(seed, "candidate_poses", rng, default=0)
    frame = default_frame(model) if frame is None else frame
    lo, hi = model.lower.copy(), model.upper.copy()
    lo[~np.isfinite(lo)], hi[~np.isfinite(hi)] = -np.pi, np.pi
    margin = np.minimum(limit_margin, 0.1 * (hi - lo))
    lo, hi = lo + margin, hi - margin
    out, tries = [], 0
    need = int(n)
    while need > 0:
        tries += 1
        if tries > 50:
            raise DataError(f"only {int(n) - need} of {n} random poses of {model.name!r} are farther than "
                            f"{singularity_margin} (inverse condition number) from singularities; lower "
                            "singularity_margin")
        Q = rng.uniform(lo, hi, (max(2 * need, 16), model.nq))
        if singularity_margin:
            J = frame_jacobian(model, Q, frame, reference="aligned")
            J[:, 3:, :] *= length_scale
            s = np.linalg.svd(J, compute_uv=False)
            Q = Q[s[:, -1] / s[:, 0] >= singularity_margin]
        out.append(Q[:need])
        need -= len(out[-1])
    return np.concatenate(out)


@dataclass(frozen=True)
class PoseSelection:
    """K selected configurations `q` (K, nq), the index they achieve, and the index of random
    K-subsets of the same candidates for comparison."""

    q: Array
    criterion: str
    index: float
    random_index: Array  # (R,) index of R random K-pose sets
    indices: dict  # every criterion's value at the selected poses
    random_indices: dict  # every criterion's mean over the random sets
    n_candidates: int
    parameters: tuple[str, ...]  # identifiable parameters the index is computed over
    joint_names: tuple[str, ...]
    measure: str

    @property
    def ratio(self) -> float:
        """Selected index over the mean index of random pose sets."""
        return float(self.index / np.mean(self.random_index))

    def summary(self) -> str:
        """The chosen index against random pose sets, and every criterion's value for both."""
        from ..info import table

        rows = [[c, f"{self.indices[c]:.5g}", f"{self.random_indices[c]:.5g}",
                 f"{self.indices[c] / self.random_indices[c]:.2f}"] for c in CRITERIA]
        return (f"selected {len(self.q)} of {self.n_candidates} candidate poses maximising the {self.criterion} "
                f"index over {len(self.parameters)} identifiable parameters ({self.measure} data): "
                f"{self.index:.5g} against {np.mean(self.random_index):.5g} for random poses (mean of "
                f"{len(self.random_index)} sets of {len(self.q)}; best {np.max(self.random_index):.5g}), "
                f"{self.ratio:.2f}x\n" + table(["index", "selected", "random (mean)", "ratio"], rows, align="lrrr"))

    def csv_text(self) -> str:
        """The selected poses as CSV text: a header of q_<joint> columns, one pose (rad or m) per row."""
        lines = [",".join(f"q_{j}" for j in self.joint_names)]
        lines += [",".join(repr(float(v)) for v in row) for row in self.q]
        return "\n".join(lines) + "\n"

    def to_csv(self, path: str | os.PathLike) -> Path:
        """The poses as CSV with a q_<joint> column per joint (atomic)."""
        return atomic_write_text(path, self.csv_text())


def _logdet_gain(G: Array, Minv: Array) -> Array:
    """log det(I + G_c Minv G_c^T) for every candidate block G (C, d, n)."""
    S = np.eye(G.shape[1]) + G @ Minv @ np.swapaxes(G, 1, 2)
    return np.linalg.slogdet(S)[1]


def _greedy_d_optimal(G: Array, info: Array, K: int, passes: int) -> list[int]:
    C, d, n = G.shape
    eps = 1e-9 * np.trace(info.sum(axis=0)) / (n * C) + 1e-300
    M = eps * np.eye(n)
    chosen: list[int] = []
    avail = np.ones(C, dtype=bool)
    for _ in range(K):
        gain = _logdet_gain(G, np.linalg.inv(M))
        gain[~avail] = -np.inf
        c = int(np.argmax(gain))
        chosen.append(c)
        avail[c] = False
        M = M + info[c]
    for _ in range(passes):
        swapped = False
        for i in range(K):
            s = chosen[i]
            Mm = M - info[s] + eps * np.eye(n)
            gain = _logdet_gain(G, np.linalg.inv(Mm))
            current = gain[s]
            gain[~avail] = -np.inf
            c = int(np.argmax(gain))
            if gain[c] > current + 1e-9:
                chosen[i] = c
                avail[s], avail[c] = True, False
                M = Mm - eps * np.eye(n) + info[c]
                swapped = True
        if not swapped:
            break
    return chosen


def _exchange(info: Array, chosen: list[int], criterion: str, passes: int) -> list[int]:
    """Exchange passes improving an eigenvalue criterion (min_singular, noise_amplification);
    info (C, n, n): each candidate's information matrix."""
    C = info.shape[0]
    K = len(chosen)
    M = info[chosen].sum(axis=0)
    avail = np.ones(C, dtype=bool)
    avail[chosen] = False
    best = _index_from_eigenvalues(np.linalg.eigvalsh(M), K, criterion)
    for _ in range(passes):
        swapped = False
        for i in range(K):
            s = chosen[i]
            trial = (M - info[s])[None] + info
            vals = _index_from_eigenvalues(np.linalg.eigvalsh(trial), K, criterion)
            vals[~avail] = -np.inf
            c = int(np.argmax(vals))
            if vals[c] > best * (1 + 1e-9):
                chosen[i] = c
                avail[s], avail[c] = True, False
                M = trial[c]
                best = vals[c]
                swapped = True
        if not swapped:
            break
    return chosen


def select_poses(model: Model, k: int = 50, *, frame: str | None = None, measure: str = "position",
                 criterion: str = "product", candidates: Array | None = None, n_candidates: int = 1000,
                 seed: Seed = 0, error_model: str | ErrorModel = "auto",
                 tool_reference: Array | None = None, orientation_weight: float = 1.0,
                 limit_margin: float = 0.05, singularity_margin: float | None = 0.02, n_random: int = 20,
                 passes: int | None = None, rng: Seed = None) -> PoseSelection:
    """Choose k calibration poses maximising an observability index (see the module docstring).

    tool_reference: the nominal target on the link (4x4 or a point, m); a target on the last
    joint's axis cannot reveal that joint's offset, so give the real one when known.
    candidates: (C, nq) configurations to choose from (default: n_candidates from
    :func:`candidate_poses`). Returns a :class:`PoseSelection` with the index achieved and that of
    n_random random sets of k candidates. passes: exchange passes (default 5 for the product
    index, whose exchange is cheap, and 2 for the eigenvalue indices, which gain < 1 % after that).
    seed: an int or a numpy Generator (rng= is its deprecated name).
    """
    criterion = _check_criterion(criterion)
    rng = generator(seed, "select_poses", rng, default=0)
    if isinstance(error_model, ErrorModel):
        em = error_model
    else:
        em = _make_error_model(model, frame, measure, error_model, tool_reference=tool_reference)
    if candidates is None:
        candidates = candidate_poses(model, n_candidates, rng, em.frame, limit_margin, singularity_margin,
                                     em.length_scale)
    Qc = np.atleast_2d(np.asarray(candidates, dtype=float))
    if Qc.shape[1] != model.nq:
        raise DataError(f"candidate poses have {Qc.shape[1]} columns, model {model.name!r} has nq = {model.nq}")
    k = int(k)
    if not 0 < k <= len(Qc):
        raise DataError(f"cannot select {k} poses out of {len(Qc)} candidates")
    J = identification_jacobian(em, np.zeros(em.n), Qc, orientation_weight)
    ident = analyse(em, Qc, orientation_weight=orientation_weight, generic_poses=0, jacobian=J)
    sel = np.array([em.index(n) for n in ident.kept])
    d = 3 if em.measure == "position" else 6
    if k * d <= len(sel):
        raise DataError(f"{k} {em.measure} poses give {k * d} equations for {len(sel)} identifiable parameters; "
                        f"select at least {len(sel) // d + 1} poses")
    G = (J[:, sel] * em.column_scale()[sel]).reshape(len(Qc), d, len(sel))
    info = np.einsum("cdi,cdj->cij", G, G)  # each candidate's information matrix
    chosen = _greedy_d_optimal(G, info, k, 5 if passes is None else passes)
    if criterion != "product":
        chosen = _exchange(info, chosen, criterion, 2 if passes is None else passes)

    def indices(idx: ArrayLike) -> dict:
        ev = np.linalg.eigvalsh(np.einsum("cdi,cdj->ij", G[idx], G[idx]))
        return {c: float(_index_from_eigenvalues(ev, len(idx), c)) for c in CRITERIA}

    chosen_idx = np.array(chosen)
    at = indices(chosen_idx)
    rand = [indices(rng.choice(len(Qc), k, replace=False)) for _ in range(int(n_random))]
    rand_idx = np.array([r[criterion] for r in rand])
    rand_mean = {c: float(np.mean([r[c] for r in rand])) for c in CRITERIA}
    return PoseSelection(Qc[chosen_idx], criterion, at[criterion], rand_idx, at, rand_mean, len(Qc), ident.kept,
                         tuple(model.joint_names), em.measure)


def read_poses(model: Model, path: str | os.PathLike) -> Array:
    """Configurations (N, nq) of `model` from a CSV with q_<joint> columns (other columns are ignored).

    The old order (path, model) works for one release, with a DeprecationWarning."""
    import csv

    model, path = model_first(model, path, "read_poses")
    path = Path(path)
    if not path.is_file():
        raise DataError(f"pose file not found: {str(path)!r}")
    rows = [r for r in csv.reader(path.read_text(encoding="utf-8-sig").splitlines()) if r and not r[0].startswith("#")]
    if not rows:
        raise DataError(f"{path}: empty pose file")
    header = [h.strip() for h in rows[0]]
    cols = [f"q_{j}" for j in model.joint_names]
    missing = [c for c in cols if c not in header]
    if missing:
        raise DataError(f"{path}: missing joint columns {missing} for model {model.name!r}")
    idx = [header.index(c) for c in cols]
    try:
        return np.array([[float(r[i]) for i in idx] for r in rows[1:]])
    except (ValueError, IndexError):
        raise DataError(f"{path}: joint values must be numbers in every row") from None
