"""The result of a simulation: a Trajectory of states, torques and the reference, with files and plots."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._files import read_csv, read_npz, write_csv, write_npz
from ..errors import DataError

Array = np.ndarray


@dataclass
class ContactRecord:
    """Every contact of every step of a run, one row per contact (M rows).

    step (M,) int and t (M,) s; geometry (M, 2) int: the pair (a, b), indices into
    `geometry_names`; feature (M,) int (which corner or face pair, stable while the contact lasts);
    point (M, 3) m and normal (M, 3) (unit, from a to b) in world coordinates; gap (M,) m (negative:
    penetration); force (M, 3) N on geometry b (world; a gets the opposite).
    """

    step: Array
    t: Array
    geometry: Array
    feature: Array
    point: Array
    normal: Array
    gap: Array
    force: Array
    geometry_names: tuple[str, ...] = ()
    geometry_bodies: tuple[int, ...] = ()  # body index of each geometry (-1 = world)
    body_names: tuple[str, ...] = ()  # "world" then the model's bodies

    @classmethod
    def from_log(cls, log: Array, dt: float, geometry_names: Sequence[str] = (), geometry_bodies: ArrayLike = (),
                 body_names: Sequence[str] = ()) -> "ContactRecord":
        """From the compiled log's rows (robodyn.contact.stage LOG_* columns)."""
        step = log[:, 0].astype(np.int64)
        return cls(step, step * dt, log[:, 1:3].astype(np.int64), log[:, 3].astype(np.int64), log[:, 4:7],
                   log[:, 7:10], log[:, 10], log[:, 11:14], tuple(geometry_names), tuple(geometry_bodies),
                   tuple(body_names))  # float columns are views of the run's log

    def __len__(self) -> int:
        return len(self.step)

    @property
    def normal_force(self) -> Array:
        """(M,) N: the force's component along the normal."""
        return np.einsum("ij,ij->i", self.force, self.normal)

    def pair_names(self) -> list[tuple[str, str]]:
        """(geometry a, geometry b) names of each row."""
        return [(self.geometry_names[a], self.geometry_names[b]) for a, b in self.geometry]

    def body_pair(self, row: int) -> tuple[str, str]:
        """Names of the two bodies of a row's contact."""
        a, b = self.geometry[row]
        return self.body_names[self.geometry_bodies[a] + 1], self.body_names[self.geometry_bodies[b] + 1]

    def at_step(self, k: int) -> Array:
        """Row indices of step k's contacts."""
        lo, hi = np.searchsorted(self.step, [k, k + 1])
        return np.arange(lo, hi)

    def total_force(self, nsteps: int) -> Array:
        """(nsteps, 3) N: the sum of every contact's force on its geometry b, per step."""
        out = np.zeros((nsteps, 3))
        np.add.at(out, self.step[self.step < nsteps], self.force[self.step < nsteps])
        return out

    def penetration(self) -> Array:
        """(M,) m: penetration depth of the loaded contacts (force > 0)."""
        loaded = self.normal_force > 0
        return -self.gap[loaded]

    def arrays(self) -> dict:
        return {f"contact_{k}": getattr(self, k) for k in ("step", "geometry", "feature", "point", "normal", "gap",
                                                          "force")} | {
            "contact_geometry_names": np.array(self.geometry_names, dtype=str),
            "contact_geometry_bodies": np.array(self.geometry_bodies, dtype=np.int64),
            "contact_body_names": np.array(self.body_names, dtype=str)}


@dataclass
class SolverRecord:
    """The rigid contact solver's residuals at every step (N - 1 rows: step k's row describes the
    solve from sample k to k + 1; see robodyn.contact.rigid for the definitions).

    residual (m/s): the solver's own convergence measure (ncp: the exact Coulomb law's de Saxce
    residual; pgs and lcp: the polyhedral LCP's; relaxed: the cone QP's; see RigidContact); the
    other columns are the exact Coulomb law's whatever the solver: signorini (m/s);
    cone (N): cone violation; dissipation (dimensionless): sliding-direction error of the sliding
    contacts; penetration (m) at the start of the step; iterations (sweeps); contacts and active
    (loaded) contacts; painleve: sliding contacts in a Painleve configuration. Joint-limit rows
    (robodyn.contact.limits) count in the residuals (their speeds in rad/s or m/s), not in contacts.
    """

    solver: str
    tolerance: float
    residual: Array
    signorini: Array
    cone: Array
    dissipation: Array
    penetration: Array
    iterations: Array
    contacts: Array
    active: Array
    painleve: Array

    @classmethod
    def from_rows(cls, solver: str, tolerance: float, rows: Array) -> "SolverRecord":
        """From the compiled record's rows (robodyn.contact.rigid R_* columns)."""
        c = [rows[:, j] for j in range(rows.shape[1])]
        return cls(solver, float(tolerance), c[0], c[1], c[2], c[3], c[4], c[5].astype(np.int64),
                   c[6].astype(np.int64), c[7].astype(np.int64), c[8].astype(np.int64))

    def __len__(self) -> int:
        return len(self.residual)

    @property
    def converged(self) -> Array:
        """(N - 1,) bool: the step's residual is within the tolerance."""
        return self.residual <= self.tolerance

    def summary(self) -> str:
        """One line per figure: the worst over the run."""
        if not len(self):
            return f"rigid contact ({self.solver}): no steps"
        return "\n".join([
            f"rigid contact solver {self.solver!r}, tolerance {self.tolerance:g} m/s: "
            f"{int(self.converged.sum())} of {len(self)} steps converged",
            f"  NCP residual max {self.residual.max():.3g} m/s; Signorini {self.signorini.max():.3g} m/s; "
            f"cone violation {self.cone.max():.3g} N; sliding-direction error {self.dissipation.max():.3g}",
            f"  penetration max {self.penetration.max():.3g} m; sweeps mean {self.iterations.mean():.1f}, "
            f"max {self.iterations.max()}; contacts per step mean {self.contacts.mean():.2f} "
            f"(loaded {self.active.mean():.2f}); Painleve steps {int((self.painleve > 0).sum())}"])

    def arrays(self) -> dict:
        return {f"solver_{k}": getattr(self, k) for k in ("residual", "signorini", "cone", "dissipation", "penetration",
                                                         "iterations", "contacts", "active", "painleve")}


@dataclass
class Trajectory:
    """Time series of one run. t (N,) s; q (N, nq); v, a, tau (N, nv); q_des, v_des, a_des the
    controller's reference (NaN where there is none). a and tau at sample k act over [t_k, t_k+1);
    the last sample has the final state and NaN torque and acceleration."""

    t: Array
    q: Array
    v: Array
    a: Array
    tau: Array
    q_des: Array
    v_des: Array
    a_des: Array
    joint_names: tuple[str, ...]  # one per velocity coordinate
    controller: str = ""
    meta: dict = field(default_factory=dict)
    configuration_names: tuple[str, ...] = ()  # one per q coordinate (default: joint_names)
    contacts: ContactRecord | None = None  # with contact: every contact of every step
    solver: SolverRecord | None = None  # with rigid contact: the solver's residuals per step

    def __post_init__(self):
        if not self.configuration_names:
            self.configuration_names = tuple(self.joint_names)

    def __len__(self) -> int:
        return len(self.t)

    # ------------------------------------------------------------------ metrics
    @property
    def error(self) -> Array:
        """Tracking error q_des - q (N, nv); NaN for the coordinates no controller tracks (free joints,
        bodies of a scene after the robot's joints)."""
        if self.q.shape[1] == self.q_des.shape[1]:
            return self.q_des - self.q
        e = np.full(self.q_des.shape, np.nan)
        tracked = np.any(np.isfinite(self.q_des), axis=0)
        n = int(np.argmin(tracked)) if not tracked.all() else len(tracked)  # leading joint-sized coordinates
        e[:, :n] = self.q_des[:, :n] - self.q[:, :n]
        return e

    def _tracked(self) -> Array:
        """Rows of the error where every tracked coordinate is finite, tracked columns only (NaN elsewhere)."""
        e = self.error
        cols = np.any(np.isfinite(e), axis=0)
        out = np.full((0, e.shape[1]), np.nan)
        if cols.any():
            rows = np.all(np.isfinite(e[:, cols]), axis=1)
            out = np.full((int(rows.sum()), e.shape[1]), np.nan)
            out[:, cols] = e[rows][:, cols]
        return out

    def energy(self, model, *, armature: bool = True) -> Array:
        """(N, 3) J per sample: kinetic (with the rotor inertia unless armature=False, as the plant),
        gravitational potential and their sum, of `model` (the simulated one) along the run: with
        rigid contact and no restitution the total must not grow, except by what the controller's
        torques put in."""
        from ..dynamics import kinetic_energy, potential_energy

        if self.q.shape[1] != model.nq:
            raise DataError(f"Trajectory.energy: the run has {self.q.shape[1]} configuration coordinates, model "
                            f"{model.name!r} has nq = {model.nq}")
        ok = np.all(np.isfinite(self.q), axis=1) & np.all(np.isfinite(self.v), axis=1)
        out = np.full((len(self.t), 3), np.nan)
        if ok.any():
            out[ok, 0] = kinetic_energy(model, self.q[ok], self.v[ok], armature=armature)
            out[ok, 1] = potential_energy(model, self.q[ok])
            out[ok, 2] = out[ok, 0] + out[ok, 1]
        return out

    def animate(self, path: str | os.PathLike, model=None, **options) -> Path:
        """Write a self-contained HTML replay of the run (see robodyn.viewer.animate for `options`:
        fps, max_bytes, end_effector_frame, mesh_dirs, ...). `model` is the simulated one; by default
        the built-in robot or scene named in meta["model"]."""
        from ..viewer import animate

        if model is None:
            from ..robots import load

            name = self.meta.get("model")
            try:
                model = load(name) if name else None
            except DataError:
                model = None
            if model is None:
                raise DataError(f"Trajectory.animate: the run's model {name!r} is not a built-in robot or scene; "
                                "pass it: traj.animate(path, model)")
        return animate(model, self, path, **options)

    def rms_error(self) -> Array:
        """RMS tracking error per joint over the samples with a reference (NaN without one)."""
        e = self._tracked()
        return np.sqrt(np.mean(e**2, axis=0)) if len(e) else np.full(self.q_des.shape[1], np.nan)

    def max_error(self) -> Array:
        """Largest absolute tracking error per joint (rad or m) over the samples with a reference."""
        e = self._tracked()
        return np.abs(e).max(axis=0) if len(e) else np.full(self.q_des.shape[1], np.nan)

    def peak_torque(self) -> Array:
        """Largest absolute torque per joint (N m or N) over the samples with finite torques."""
        tau = self.tau[np.all(np.isfinite(self.tau), axis=1)]
        return np.abs(tau).max(axis=0) if len(tau) else np.full(self.tau.shape[1], np.nan)

    # ------------------------------------------------------------------ files
    def _columns(self) -> tuple[list[str], Array]:
        names, data = ["t"], [self.t[:, None]]
        for prefix, arr in (("q", self.q), ("dq", self.v), ("ddq", self.a), ("tau", self.tau),
                            ("q_des", self.q_des), ("dq_des", self.v_des), ("ddq_des", self.a_des)):
            cols = self.configuration_names if prefix == "q" else self.joint_names
            names += [f"{prefix}_{c}" for c in cols]
            data.append(arr)
        return names, np.hstack(data)

    def save(self, path: str | os.PathLike) -> Path:
        """Write .npz or .csv (named columns t, q_<joint>, dq_, ddq_, tau_, q_des_, ...), atomically."""
        path = Path(path)
        if path.suffix == ".npz":
            extra = self.contacts.arrays() if self.contacts is not None else {}
            return write_npz(path, t=self.t, q=self.q, v=self.v, a=self.a, tau=self.tau, q_des=self.q_des, v_des=self.v_des,
                             a_des=self.a_des, joint_names=np.array(self.joint_names), controller=np.array(self.controller),
                             configuration_names=np.array(self.configuration_names), **extra)
        if path.suffix == ".csv":
            names, data = self._columns()
            return write_csv(path, names, data, comments=[f"controller: {self.controller}"] if self.controller else ())
        raise DataError(f"trajectory files are .npz or .csv, got {str(path)!r}")

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Trajectory":
        """A trajectory read back from the .npz or .csv written by save; DataError for a missing file."""
        path = Path(path)
        if not path.is_file():
            raise DataError(f"trajectory file not found: {str(path)!r}")
        if path.suffix == ".npz":
            return cls._from_arrays(read_npz(path, required=("t", "q", "v", "a", "tau", "q_des", "v_des", "a_des",
                                                             "joint_names", "controller")))
        comments, header, data = read_csv(path)
        controller = next((c.split(":", 1)[1].strip() for c in comments if c.startswith("controller:")), "")
        conf = tuple(h[2:] for h in header if h.startswith("q_") and not h.startswith("q_des_"))
        joints = tuple(h[3:] for h in header if h.startswith("dq_") and not h.startswith("dq_des_"))
        get = lambda prefix, names: data[:, [header.index(f"{prefix}_{j}") for j in names]]  # noqa: E731
        return cls(data[:, 0], get("q", conf), get("dq", joints), get("ddq", joints), get("tau", joints),
                   get("q_des", joints), get("dq_des", joints), get("ddq_des", joints), joints, controller, {}, conf)

    @classmethod
    def _from_arrays(cls, z: dict) -> "Trajectory":
        """A trajectory from the arrays of its .npz file (see save)."""
        conf = tuple(str(n) for n in z["configuration_names"]) if "configuration_names" in z else ()
        contacts = None
        if "contact_step" in z:
            dt = float(z["t"][1] - z["t"][0]) if len(z["t"]) > 1 else 0.0
            step = z["contact_step"]
            contacts = ContactRecord(step, step * dt, z["contact_geometry"], z["contact_feature"], z["contact_point"],
                                     z["contact_normal"], z["contact_gap"], z["contact_force"],
                                     tuple(str(n) for n in z["contact_geometry_names"]),
                                     tuple(int(b) for b in z["contact_geometry_bodies"]),
                                     tuple(str(n) for n in z["contact_body_names"]))
        return cls(z["t"], z["q"], z["v"], z["a"], z["tau"], z["q_des"], z["v_des"], z["a_des"],
                   tuple(str(n) for n in z["joint_names"]), str(z["controller"]), {}, conf, contacts)

    # ------------------------------------------------------------------ plots
    def plot(self, out_dir: str | os.PathLike, prefix: str = "") -> list[Path]:
        """PNG plots per joint: position vs desired, tracking error, torque. Returns the files."""
        from .plots import plot_contacts, plot_trajectory

        files = plot_trajectory(self, Path(out_dir), prefix)
        if self.contacts is not None:
            files += plot_contacts(self, Path(out_dir), prefix)
        return files
