"""The identification part of `robodyn demo`: excite, record with sensor artefacts, identify,
and control with the identified model."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..control import ComputedTorque, FourierReference
from ..control.study import study_reference
from ..info import table
from ..model.inertia import mass_com_inertia, parameters_from_inertia
from ..model.model import Model
from ..simulation import SensorNoise, simulate
from .data import IdentificationWarning, MotionLog
from .excitation import design_excitation
from .workflow import identify


def perturbed_plant(model: Model, seed: int | np.random.Generator | None = 1) -> Model:
    """A 'real' robot: masses +-10 %, centres of mass +-1 cm, inertias +-15 %, some joint friction
    (simulate it with friction=True). Not robodyn.calibration.perturbed_robot, which hides
    kinematic errors."""
    rng = np.random.default_rng(seed)
    phi = []
    for p in model.inertial:
        m, c, I = mass_com_inertia(p)
        s = rng.uniform(0.85, 1.15, 3)
        phi.append(parameters_from_inertia(m * rng.uniform(0.9, 1.1), c + rng.uniform(-0.01, 0.01, 3),
                                           np.sqrt(s)[:, None] * I * np.sqrt(s)[None, :]))
    return (model.with_inertial_parameters(np.concatenate(phi))
            .with_joint_friction(viscous=rng.uniform(0.01, 0.08, model.nv), coulomb=rng.uniform(0.15, 0.4, model.nv)))


def perturbed_robot(model: Model, seed: int | np.random.Generator | None = 1) -> Model:
    """Deprecated name of :func:`perturbed_plant` (robodyn.calibration.perturbed_robot is another function)."""
    warnings.warn("robodyn.identification.demo.perturbed_robot is deprecated and will be removed in the next "
                  "release; use perturbed_plant (robodyn.calibration.perturbed_robot is the kinematic one)",
                  DeprecationWarning, stacklevel=2)
    return perturbed_plant(model, seed)


def recorded_log(plant: Model, traj, rng, torque_noise: float = 0.01, encoder_bits: int = 20) -> MotionLog:
    """What a controller's log holds: quantised positions, noisy velocities and torques."""
    q = np.round(traj.q / (2 * np.pi / 2**encoder_bits)) * (2 * np.pi / 2**encoder_bits)
    tau = traj.tau[:-1]
    noise = torque_noise * np.sqrt(np.mean(tau**2, axis=0))
    return MotionLog(traj.t[:-1], q[:-1], traj.v[:-1] + rng.normal(0, 0.01, traj.v[:-1].shape),
                     tau + rng.normal(0, 1, tau.shape) * noise, plant.joint_names, "simulated log")


def run_identification_demo(model: Model, out_dir, seed: int = 0) -> str:
    rng = np.random.default_rng(seed)
    plant = perturbed_plant(model)
    excitation = design_excitation(model, period=10.0, harmonics=5, restarts=1, max_iterations=2, seed=seed)
    lines = [excitation.summary()]
    ct_cad = ComputedTorque.from_bandwidth(model, 20.0, 1.0, friction=True)
    period = excitation.reference.period
    # two periods of the excitation: the first to fit, the second to validate
    traj = simulate(plant, ct_cad, excitation.reference.evaluate(0.0)[0], None, 2 * period, 1e-3,
                    reference=FourierReference(excitation.reference.q0, excitation.reference.a, excitation.reference.b,
                                               period, 2 * period), friction=True)
    log = recorded_log(plant, traj, rng)
    first = log.t < period
    fit_log, val_log = log.select(first), log.select(~first, "simulated log, second period")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        run = identify(model, fit_log, method="physical", validation_log=val_log, out_dir=Path(out_dir) / "identify")
    lines.append(f"identified {run.result.base.count} base parameters (inertial and friction) from {len(fit_log)} samples "
                 "(1 % torque noise, 20-bit encoders, 0.01 rad/s velocity noise); physically consistent: "
                 + ("yes" if run.result.standard is not None else "no"))
    lines.append(run.validation.summary())
    from ..viewer import ViewerWarning, animate

    with warnings.catch_warnings():  # into the folder identify wrote (a later run replaces it whole)
        warnings.simplefilter("ignore", ViewerWarning)  # the built-in Panda ships no meshes: capsules
        replay = animate(plant, traj, Path(out_dir) / "identify" / "excitation.html", title="identification: the excitation")
    lines.append(f"3-D replay of the excitation run: {replay}")
    identified = run.result.identified_model()
    q0 = model.home_configuration()
    ref = study_reference(model, q0)
    rows = []
    noise = SensorNoise(q=1e-5, v=0.01, seed=seed)  # what the controller sees on a real arm
    for label, ctrl_model in (("CAD model", model), ("identified model", identified), ("true model", plant)):
        t = simulate(plant, ComputedTorque.from_bandwidth(ctrl_model, 20.0, 1.0, friction=True), q0, None, ref.duration + 0.3, 1e-3,
                     reference=ref, noise=noise, friction=True)
        rms = t.rms_error()
        rows.append([label, f"{1e3 * np.sqrt(np.mean(rms ** 2)):.3f}", f"{1e3 * t.max_error().max():.3f}"])
    lines.append("computed-torque tracking of the study trajectory on the 'real' robot (sensor noise 1e-5 rad, "
                 "0.01 rad/s), by the controller's model:")
    lines.append(table(["controller model", "RMS error mrad", "max error mrad"], rows, align="lrr"))
    return "\n".join(lines)
