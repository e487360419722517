"""The controller study: joint PID against computed torque on a fast trajectory, with and without
model error. Run by `robodyn compare-controllers` and `robodyn demo`.

Both controllers get the same feedback bandwidth: computed torque the error dynamics
e'' + 2 zeta omega e' + omega^2 e = 0, PID the gains that give each joint, alone with its
diagonal inertia at the start pose, the same natural frequency and damping. Model error: the
controller's masses and inertias scaled by +20 % and -20 %, and a payload at the flange that
the controller does not know about.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._plots import pyplot, save_png
from ..errors import DataError
from ..info import table
from ..model.model import Model
from ..robots import load
from ..simulation import simulate
from ..simulation.result import Trajectory
from .controllers import PID, ComputedTorque
from .references import Reference, fourier_at_rest, minimum_jerk, quintic, via_points


@dataclass
class StudyRow:
    controller: str
    model_error: str
    trajectory: Trajectory = field(repr=False)

    @property
    def rms(self) -> np.ndarray:
        return self.trajectory.rms_error()

    @property
    def max(self) -> np.ndarray:
        return self.trajectory.max_error()

    @property
    def peak_torque(self) -> np.ndarray:
        return self.trajectory.peak_torque()

    @property
    def rms_all(self) -> float:
        """RMS tracking error over all joints (rad)."""
        return float(np.sqrt(np.mean(self.rms**2)))


@dataclass
class Study:
    rows: list[StudyRow]
    reference: Reference
    omega: float
    zeta: float

    def row(self, controller: str, model_error: str, default: StudyRow | None = None) -> StudyRow:
        """The run of `controller` under `model_error` (`default` when there is none; else KeyError)."""
        found = next((r for r in self.rows if r.controller == controller and r.model_error == model_error), default)
        if found is None:
            raise KeyError(f"no run of {controller!r} with model error {model_error!r}")
        return found

    def improvement(self) -> float:
        """RMS tracking error of PID over that of computed torque, both with a perfect model (all joints)."""
        return self.row("pid", "none").rms_all / self.row("computed-torque", "none").rms_all

    def summary(self) -> str:
        joints = self.rows[0].trajectory.joint_names
        headers = ["controller", "model error"] + [f"RMS {j} mrad" for j in _short(joints)] + [
            "RMS all mrad", "max mrad", "peak torque N m"]
        lines = []
        for r in self.rows:
            lines.append([r.controller, r.model_error] + [f"{1e3 * x:.3f}" for x in r.rms]
                         + [f"{1e3 * r.rms_all:.3f}", f"{1e3 * r.max.max():.3f}",
                            f"{r.peak_torque.max():.1f}"])
        speed = np.abs(self.reference.sample(1e-3)[2]).max()
        head = (f"tracking study: feedback bandwidth omega = {self.omega:g} rad/s, zeta = {self.zeta:g}; reference "
                f"peak joint speed {speed:.2f} rad/s over {self.reference.duration:g} s\n")
        base = self.row("computed-torque", "none").rms_all
        notes = [f"computed torque reduces the RMS tracking error {self.improvement():.0f}x against PID (perfect model)"]
        for r in self.rows:
            if r.controller == "computed-torque" and r.model_error != "none":
                ratio = r.rms_all / base
                # PID uses no model: scaling the controller's inertia leaves it as it is
                vs_pid = self.row("pid", r.model_error, default=self.row("pid", "none")).rms_all / r.rms_all
                notes.append(f"computed torque with {r.model_error}: RMS error {ratio:.0f}x that with the perfect "
                             f"model, {vs_pid:.1f}x below PID's under the same condition")
        return head + table(headers, lines, align="ll" + "r" * (len(headers) - 2)) + "\n" + "\n".join(notes)

    def write_plots(self, out_dir: str | os.PathLike) -> list[Path]:
        out_dir = Path(out_dir)
        files = []
        for r in self.rows:
            files += r.trajectory.plot(out_dir, prefix=f"{r.controller}_{r.model_error.replace(' ', '_')}_")
        files.append(_error_plot(self, out_dir / "study_errors.png"))
        return files


def _short(names):
    return [n.replace("panda_", "") for n in names]


def _error_plot(study: Study, path: Path) -> Path:
    fig, ax = pyplot().subplots(figsize=(7, 4))
    for r in study.rows:
        e = np.linalg.norm(r.trajectory.error, axis=1)
        ax.semilogy(r.trajectory.t, np.maximum(e, 1e-9), lw=1, label=f"{r.controller}, model error: {r.model_error}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|q_des - q| (rad)")
    ax.legend(fontsize=7)
    ax.set_title("tracking error")
    fig.tight_layout()
    return save_png(fig, path)


def _reach(model: Model, q0: np.ndarray, amplitude: float) -> np.ndarray:
    """How far each joint may move from q0: amplitude, or 90 % of the nearer limit (rad or m)."""
    return np.minimum(amplitude, 0.9 * np.minimum(model.upper - q0, q0 - model.lower))


def _out_and_back(q0: np.ndarray, step: np.ndarray) -> list[np.ndarray]:
    """q0, then out by step, back through q0 - step / 2, to q0: the via points of an out-and-back motion."""
    return [q0, q0 + step, q0 - 0.5 * step, q0]


def _alternating(model: Model) -> np.ndarray:
    return np.where(np.arange(model.nv) % 2 == 0, 1.0, -1.0)


def study_reference(model: Model, q0: np.ndarray, amplitude: float = 0.8, segment: float = 1.2) -> Reference:
    """Home, then out and back through two poses, segment seconds each: peak speeds near 1.5 rad/s."""
    points = _out_and_back(q0, _reach(model, q0, amplitude) * _alternating(model))
    return via_points(points, segment * np.arange(len(points)))


REFERENCE_KINDS = ("quintic", "minimum-jerk", "via-points", "fourier")


def make_reference(model: Model, kind: str, q0: np.ndarray, amplitude: float = 0.5, duration: float = 2.0,
                   harmonics: int = 3, seed: int = 0) -> Reference:
    """A reference of the given kind around q0 within the model's limits (for the CLI and examples).

    quintic / minimum-jerk: from q0 to q0 + amplitude (alternating signs per joint) in `duration`;
    via-points: out and back through two poses; fourier: a random finite Fourier series with
    joint amplitude about `amplitude` and period `duration`.
    """
    reach = _reach(model, q0, amplitude)
    step = reach * _alternating(model)
    if kind == "quintic":
        ref = quintic(q0, q0 + step, duration)
    elif kind == "minimum-jerk":
        ref = minimum_jerk(q0, q0 + step, duration)
    elif kind == "via-points":
        ref = via_points(_out_and_back(q0, step), np.linspace(0.0, duration, 4))
    elif kind == "fourier":  # from q0 at rest, within amplitude, 80 % of the velocity limits and 5 rad/s^2
        if harmonics < 2:
            raise DataError("a Fourier reference at rest needs at least 2 harmonics")
        shape = np.random.default_rng(seed).normal(size=2 * model.nv * (harmonics - 1))
        ref = fourier_at_rest(q0, shape, duration, q0 - reach, q0 + reach, 0.8 * model.velocity_limit, 5.0, harmonics)
    else:
        raise DataError(f"reference kind must be one of {REFERENCE_KINDS}, got {kind!r}")
    return ref


def compare_controllers(model: Model | str = "panda", omega: float = 20.0, zeta: float = 1.0, dt: float = 1e-3,
                        payload: float = 2.0, scale_error: float = 0.2, flange: str | None = None) -> Study:
    """Run PID and computed torque with a perfect model and with model error (see the module doc)."""
    model = load(model) if isinstance(model, str) else model
    q0 = model.home_configuration()
    reference = study_reference(model, q0)
    reference.check_model_limits(model)
    duration = reference.duration + 0.3
    flange = flange or model.frame_names[-1]
    loaded = model.with_payload(flange, payload)
    pid = PID.from_bandwidth(model, omega, zeta, q_ref=q0)
    cases = [
        ("pid", "none", model, pid),
        ("pid", f"{payload:g} kg payload", loaded, pid),
        ("computed-torque", "none", model, ComputedTorque.from_bandwidth(model, omega, zeta, friction=True)),
        ("computed-torque", f"inertia +{100 * scale_error:.0f}%",
         model, ComputedTorque.from_bandwidth(model.with_scaled_inertia(1 + scale_error), omega, zeta,
                                                friction=True)),
        ("computed-torque", f"inertia -{100 * scale_error:.0f}%",
         model, ComputedTorque.from_bandwidth(model.with_scaled_inertia(1 - scale_error), omega, zeta,
                                                friction=True)),
        ("computed-torque", f"{payload:g} kg payload", loaded, ComputedTorque.from_bandwidth(model, omega, zeta, friction=True)),
    ]
    rows = []
    for name, error, plant, controller in cases:
        traj = simulate(plant, controller, q0, None, duration, dt, reference=reference, torque_limits=False,
                        friction=True)
        rows.append(StudyRow(name, error, traj))
    return Study(rows, reference, omega, zeta)
