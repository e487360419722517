"""Simulation: energy, a pendulum's period, computed torque as an exact double integrator, the
controller study, limits, rates, noise, files and bad input."""

import warnings

import numpy as np
import pytest

import robodyn
from robodyn.control import PID, ComputedTorque, FeedforwardPD, PDGravity, quintic
from robodyn.control.study import compare_controllers
from robodyn.errors import DataError

PANDA = robodyn.load("panda")


def pendulum(length=0.7, mass=1.3, I_c=0.02):
    """A rod swinging about the y axis under gravity along -z."""
    b = robodyn.ModelBuilder("pendulum")
    b.add_link("base")
    b.add_link("rod", mass=mass, com=(0.0, 0.0, -length), inertia=np.diag([I_c, I_c, 1e-4]))
    b.add_joint("hinge", "revolute", "base", "rod", axis=(0, 1, 0))
    return b.build()


def energy(model, traj):
    return robodyn.kinetic_energy(model, traj.q, traj.v) + robodyn.potential_energy(model, traj.q)


def test_rk4_conserves_energy_of_free_motion():
    model = PANDA.with_joint_friction(viscous=0.0)
    traj = robodyn.simulate(model, None, model.named_configurations["home"] + 0.3, None, 10.0, 1e-3,
                            integrator="rk4", position_limits="ignore", torque_limits=False)
    E, T = energy(model, traj), robodyn.kinetic_energy(model, traj.q, traj.v)
    assert T.max() > 10.0  # the arm really moves
    assert np.abs(E - E[0]).max() / T.max() < 1e-6


def test_symplectic_euler_energy_error_stays_bounded():
    model = pendulum()
    traj = robodyn.simulate(model, None, [1.0], None, 300.0, 2e-3, position_limits="ignore")
    err = np.abs(energy(model, traj) - energy(model, traj)[0])
    thirds = np.array_split(err, 3)
    assert err.max() < 1e-2 * robodyn.kinetic_energy(model, traj.q, traj.v).max()
    assert thirds[2].max() < 1.2 * thirds[0].max()  # no secular growth
    # an explicit (non-symplectic) step loses or gains energy steadily: RK4 here drifts far less, Euler-type
    # drift would grow linearly; the bounded oscillation is the symplectic signature
    assert abs(thirds[2].mean() - thirds[0].mean()) < 0.2 * thirds[0].max()


def test_pendulum_small_angle_period():
    length, mass, I_c, g = 0.7, 1.3, 0.02, 9.81
    model = pendulum(length, mass, I_c)
    expected = 2 * np.pi * np.sqrt((I_c + mass * length**2) / (mass * g * length))
    traj = robodyn.simulate(model, None, [1e-3], None, 10 * expected, 1e-4, integrator="rk4", position_limits="ignore")
    q = traj.q[:, 0]
    down = np.flatnonzero((q[:-1] > 0) & (q[1:] <= 0))  # downward zero crossings, interpolated
    t_cross = traj.t[down] + q[down] / (q[down] - q[down + 1]) * (traj.t[1] - traj.t[0])
    period = np.mean(np.diff(t_cross))
    assert len(t_cross) >= 9
    assert abs(period - expected) / expected < 1e-4


def test_computed_torque_makes_each_joint_a_double_integrator():
    omega, zeta, e0 = 12.0, 0.6, 0.05
    ct = ComputedTorque.from_bandwidth(PANDA, omega, zeta)
    q_d = PANDA.named_configurations["home"]
    hold = quintic(q_d, q_d, 1.0)  # a constant reference
    traj = robodyn.simulate(PANDA, ct, q_d - e0, None, 1.5, 1e-4, integrator="rk4", reference=hold,
                            torque_limits=False)
    e, de = traj.error, traj.v_des - traj.v
    # at every control instant the plant's acceleration is exactly a_d + Kd de + Kp e
    np.testing.assert_allclose(traj.a[:-1], (ct.kd * de + ct.kp * e)[:-1], atol=1e-8)
    # and the error follows the analytic response of e'' + 2 zeta omega e' + omega^2 e = 0
    wd = omega * np.sqrt(1 - zeta**2)
    t = traj.t
    analytic = e0 * np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
    np.testing.assert_allclose(e, analytic[:, None].repeat(7, 1), atol=2e-3 * e0)


def test_computed_torque_cancels_joint_friction_when_both_opt_in():
    model = PANDA.with_joint_friction(viscous=0.8)
    q_d = model.named_configurations["home"]
    hold = quintic(q_d, q_d, 1.0)
    for friction in (False, True):  # the controller's convention is the plant's
        ct = ComputedTorque.from_bandwidth(model, 12.0, 0.6, friction=friction)
        traj = robodyn.simulate(model, ct, q_d - 0.05, None, 0.3, 1e-4, integrator="rk4", reference=hold,
                                torque_limits=False, friction=friction)
        e, de = traj.error, traj.v_des - traj.v
        np.testing.assert_allclose(traj.a[:-1], (ct.kd * de + ct.kp * e)[:-1], atol=1e-8)
    ct = ComputedTorque.from_bandwidth(model, 12.0, 0.6)  # a rigid-body law on a plant with friction: not exact
    traj = robodyn.simulate(model, ct, q_d - 0.05, None, 0.3, 1e-4, integrator="rk4", reference=hold,
                            torque_limits=False, friction=True)
    assert np.abs(traj.a[:-1] - (ct.kd * (traj.v_des - traj.v) + ct.kp * traj.error)[:-1]).max() > 1e-3


def test_study_computed_torque_beats_pid_tenfold_and_degrades_gracefully():
    study = compare_controllers("panda")
    assert study.improvement() >= 10.0
    perfect = study.row("computed-torque", "none")
    for row in study.rows:
        assert np.all(np.isfinite(row.rms)) and np.all(np.isfinite(row.peak_torque))
        if row.controller == "computed-torque" and row.model_error != "none":
            # worse than with the perfect model, bounded, and still below PID's error
            assert row.rms.mean() > perfect.rms.mean()
            assert row.max.max() < 0.2
    text = study.summary()
    assert "computed-torque" in text and "inertia +20%" in text and "payload" in text
    speed = np.abs(study.reference.sample(1e-3)[2]).max()
    assert 1.0 <= speed <= 2.0


def test_python_controller_equals_the_compiled_one():
    ct = ComputedTorque.from_bandwidth(PANDA, 15.0)
    q0 = PANDA.named_configurations["home"]
    ref = quintic(q0, q0 + 0.3, 0.5)
    a = robodyn.simulate(PANDA, ct, q0, None, 0.6, 1e-3, reference=ref)
    b = robodyn.simulate(PANDA, lambda t, q, v, qd, vd, ad: ct(t, q, v, qd, vd, ad), q0, None, 0.6, 1e-3, reference=ref)
    np.testing.assert_allclose(a.q, b.q, atol=1e-12)
    pid = PID.from_bandwidth(PANDA, 20.0, 1.0, q_ref=q0)  # gains scaled by each joint's inertia
    for ctrl in (PDGravity(PANDA, pid.kp, pid.kd), FeedforwardPD(PANDA, pid.kp, pid.kd)):
        c = robodyn.simulate(PANDA, ctrl, q0, None, 0.3, 1e-3, reference=ref)
        d = robodyn.simulate(PANDA, lambda *s, k=ctrl: k(*s), q0, None, 0.3, 1e-3, reference=ref)
        # the same torques up to the order of the sums (rounding), hence the same motion
        np.testing.assert_allclose(c.tau[:5], d.tau[:5], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.q, d.q, atol=1e-10)


def test_pid_gains_broadcast_and_anti_windup_matches_a_reference_implementation():
    q0 = PANDA.named_configurations["home"]
    ref = quintic(q0, q0 + 0.2, 0.3)
    kp, ki, kd = np.linspace(40, 80, 7), np.linspace(300, 600, 7), np.linspace(2, 6, 7)
    limit, tau_max, dt = 2.0, 5.0, 1e-3
    traj = robodyn.simulate(PANDA, PID(kp, ki, kd, integral_limit=limit), q0, None, 0.5, dt, reference=ref,
                            torque_limits=tau_max)
    # the same law written out here: integral bounded by limit / Ki, frozen while saturated toward the error
    integral, q, v = np.zeros(7), traj.q, traj.v
    for k in range(len(traj) - 1):
        qd, vd, _ = ref.evaluate(k * dt)
        e = qd - q[k]
        u = kp * e + ki * integral + kd * (vd - v[k])
        saturated = ((u > tau_max) & (e > 0)) | ((u < -tau_max) & (e < 0))
        integral = np.where(saturated, integral, np.clip(integral + e * dt, -limit / ki, limit / ki))
        expected = np.clip(kp * e + ki * integral + kd * (vd - v[k]), -tau_max, tau_max)
        np.testing.assert_allclose(traj.tau[k], expected, atol=1e-9)
    assert np.abs(traj.tau[:-1]).max() == pytest.approx(tau_max)  # it does saturate
    # scalar gains broadcast to every joint
    a = robodyn.simulate(PANDA, PID(50.0, 0.0, 5.0), q0, None, 0.2, dt, reference=ref)
    b = robodyn.simulate(PANDA, PID(np.full(7, 50.0), np.zeros(7), np.full(7, 5.0)), q0, None, 0.2, dt, reference=ref)
    np.testing.assert_array_equal(a.q, b.q)
    with pytest.raises(robodyn.DataError, match=r"kp has 3 values for a model with 7 joints"):
        robodyn.simulate(PANDA, PID(np.ones(3), np.ones(3), np.ones(3)), q0, None, 0.1, dt)


def test_control_rate_is_held_between_updates_and_limits_clamp():
    q0 = PANDA.named_configurations["home"]
    ct = ComputedTorque.from_bandwidth(PANDA, 20.0)
    traj = robodyn.simulate(PANDA, ct, q0, None, 0.2, 1e-3, reference=quintic(q0, q0 + 0.3, 0.2), control_dt=5e-3)
    tau = traj.tau[:-1]
    for k in range(0, len(tau) - 5, 5):
        np.testing.assert_array_equal(tau[k : k + 5], np.repeat(tau[k][None], 5, 0))
    # gravity alone pushes joints into their limits: clamped, they stay within
    falling = robodyn.simulate(PANDA, None, q0, None, 2.0, 1e-3)
    assert np.all(falling.q >= PANDA.lower - 1e-12) and np.all(falling.q <= PANDA.upper + 1e-12)
    with pytest.raises(robodyn.SimulationError, match=r"joint 'panda_joint\d' left its position limits at step \d+") as err:
        robodyn.simulate(PANDA, None, q0, None, 2.0, 1e-3, position_limits="error")
    partial = err.value.result
    assert 1 < len(partial) < 2001 and np.all(np.isfinite(partial.q))


def test_sensor_noise_is_seeded_and_seen_by_the_controller():
    q0 = PANDA.named_configurations["home"]
    ct = ComputedTorque.from_bandwidth(PANDA, 20.0)
    ref = quintic(q0, q0 + 0.3, 0.3)
    clean = robodyn.simulate(PANDA, ct, q0, None, 0.3, 1e-3, reference=ref)
    a = robodyn.simulate(PANDA, ct, q0, None, 0.3, 1e-3, reference=ref, noise=robodyn.SensorNoise(1e-3, 1e-2, seed=4))
    b = robodyn.simulate(PANDA, ct, q0, None, 0.3, 1e-3, reference=ref, noise={"q": 1e-3, "v": 1e-2, "seed": 4})
    np.testing.assert_array_equal(a.q, b.q)
    assert np.abs(a.q - clean.q).max() > 1e-6


def test_implicit_damping_is_stable_where_the_explicit_step_is_not():
    model = pendulum().with_joint_friction(viscous=5e3)
    with pytest.raises(robodyn.SimulationError, match="diverged in 'hinge'"):
        robodyn.simulate(model, None, [0.5], [1.0], 1.0, 1e-3, friction=True)
    traj = robodyn.simulate(model, None, [0.5], [1.0], 1.0, 1e-3, integrator="implicit-damping", friction=True)
    assert np.all(np.isfinite(traj.q)) and abs(traj.v[-1, 0]) < 1e-3


def test_joint_friction_is_opt_in_like_the_dynamics_functions():
    """simulate's plant is inverse/forward_dynamics' default: the rigid body, friction=True adds the joint's."""
    model = pendulum().with_joint_friction(viscous=2.0, coulomb=0.1)
    free = robodyn.simulate(model, None, [0.5], [0.0], 2.0, 1e-3, integrator="rk4")
    err = np.abs(energy(model, free) - energy(model, free)[0]).max()
    assert err < 1e-6  # no damping by default
    damped = robodyn.simulate(model, None, [0.5], [0.0], 2.0, 1e-3, integrator="rk4", friction=True)
    assert energy(model, damped)[-1] < energy(model, damped)[0] - 0.1
    # one semi-implicit Euler step moves v by dt * forward_dynamics with the same options
    for friction in (False, True):
        step = robodyn.simulate(model, None, [0.5], [1.0], 1e-3, 1e-3, friction=friction)
        qdd = robodyn.forward_dynamics(model, [0.5], [1.0], [0.0], friction=friction)
        np.testing.assert_allclose(step.v[1], 1.0 + 1e-3 * qdd, rtol=1e-12)


def test_free_body_falls_and_spins():
    b = robodyn.ModelBuilder("box")
    b.add_link("world")
    b.add_link("box", mass=2.0, inertia=np.diag([0.1, 0.1, 0.1]))
    b.add_joint("float", "free", "world", "box")
    model = b.build()
    q0 = model.neutral_configuration()
    q0[2] = 10.0
    w = np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.5])  # body-frame twist: no linear velocity, spinning
    traj = robodyn.simulate(model, None, q0, w, 1.0, 1e-3, integrator="rk4")
    # a sphere-like body spins at constant body rate and its centre falls freely
    np.testing.assert_allclose(traj.q[-1, 2], 10.0 - 0.5 * 9.81, atol=1e-6)
    np.testing.assert_allclose(traj.v[-1, 3:], w[3:], atol=1e-12)
    np.testing.assert_allclose(traj.q[-1], robodyn.integrate(model, q0, w, 1.0) - [0, 0, 0.5 * 9.81, 0, 0, 0, 0],
                               atol=1e-6)


def test_floating_models_simulate_passively_and_refuse_joint_controllers(tmp_path):
    floating = robodyn.load("ur5", floating_base=True)
    traj = robodyn.simulate(floating, None, floating.neutral_configuration(), None, 0.05, 1e-3)
    assert np.all(np.isnan(traj.rms_error()))  # no joint-space reference
    back = robodyn.Trajectory.load(traj.save(tmp_path / "free.csv"))
    np.testing.assert_array_equal(back.q, traj.q)
    assert back.configuration_names[3] == "root_joint_qx" and back.joint_names[3] == "root_joint_wx"
    traj.plot(tmp_path / "plots")
    with pytest.raises(robodyn.DataError, match="free joint"):
        robodyn.simulate(floating, PID(1.0, 0.0, 0.1), floating.neutral_configuration(), None, 0.05, 1e-3)


def test_trajectory_files_round_trip_and_plots(tmp_path):
    q0 = PANDA.named_configurations["home"]
    traj = robodyn.simulate(PANDA, ComputedTorque.from_bandwidth(PANDA, 20.0), q0, None, 0.1, 1e-3,
                            reference=quintic(q0, q0 + 0.1, 0.1))
    for suffix in (".csv", ".npz"):
        back = robodyn.Trajectory.load(traj.save(tmp_path / f"run{suffix}"))
        for key in ("t", "q", "v", "a", "tau", "q_des", "v_des", "a_des"):
            np.testing.assert_array_equal(getattr(back, key), getattr(traj, key))
        assert back.controller == "computed-torque" and back.joint_names == PANDA.joint_names
    header = (tmp_path / "run.csv").read_text().splitlines()[1]
    assert header.startswith("t,q_panda_joint1,") and "tau_panda_joint7" in header and "q_des_panda_joint1" in header
    files = traj.plot(tmp_path / "plots")
    assert [f.name for f in files] == ["positions.png", "error.png", "torques.png"]
    assert all(f.read_bytes()[:4] == b"\x89PNG" for f in files)
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(DataError, match="empty.csv: the file is empty"):
        robodyn.Trajectory.load(tmp_path / "empty.csv")


def test_bad_inputs():
    q0 = PANDA.named_configurations["home"]
    for kw, msg in ((dict(dt=0.0), "dt must be positive"), (dict(duration=-1.0), "duration must be positive"),
                    (dict(control_dt=2.5e-3), "must be a whole multiple of dt"), (dict(integrator="euler"), "integrator")):
        args = dict(duration=0.1, dt=1e-3) | kw
        with pytest.raises(robodyn.DataError, match=msg):
            robodyn.simulate(PANDA, None, q0, None, **args)
    with pytest.raises(robodyn.DataError, match=r"reference violates the velocity limit of 'panda_joint1' at t = "):
        quintic(q0, q0 + 0.6, 0.3).check_model_limits(PANDA)
    with pytest.raises(robodyn.SimulationError, match=r"returned shape \(3,\) at step 0") as err:
        robodyn.simulate(PANDA, lambda *s: np.zeros(3), q0, None, 0.1, 1e-3)
    assert len(err.value.result) == 1
    nan_later = lambda t, *s: np.full(7, np.nan) if t > 0.05 else np.zeros(7)  # noqa: E731
    with pytest.raises(robodyn.SimulationError, match=r"non-finite torque for 'panda_joint1' at step 51") as err:
        robodyn.simulate(PANDA, nan_later, q0, None, 0.1, 1e-3, position_limits="ignore")
    assert len(err.value.result) == 52 and np.all(np.isfinite(err.value.result.q))
    with pytest.raises(robodyn.SimulationError, match=r"diverged in 'panda_joint\d' at step \d+") as err:
        robodyn.simulate(PANDA, lambda *s: np.full(7, 1e300), q0, None, 0.1, 1e-3, torque_limits=False,
                         position_limits="ignore")
    with pytest.raises(robodyn.DataError, match=r"torque_limits must be positive"):
        robodyn.simulate(PANDA, None, q0, None, 0.1, torque_limits=-1.0)
    with pytest.raises(robodyn.DataError, match=r"q0 is not finite at 'panda_joint2'"):
        robodyn.simulate(PANDA, None, np.where(np.arange(7) == 1, np.nan, q0), None, 0.1)


def test_a_run_that_blows_up_finitely_warns_with_the_step():
    """Computed torque at 400 rad/s with dt = 10 ms (omega dt = 4, past the explicit limit) grows to
    1e12 rad/s in 0.1 s without ever becoming non-finite: a warning names where it went past."""
    from robodyn.simulation import UnstableRunWarning

    model = robodyn.load("panda")
    ctrl = ComputedTorque.from_bandwidth(model, 400.0, 1.0)
    with pytest.warns(UnstableRunWarning, match=r"reached .* at step \d+ \(t = .*try a smaller dt \(now 0.01 s\)"):
        traj = robodyn.simulate(model, ctrl, model.home_configuration(), np.full(7, 0.1), 0.1, 0.01,
                                position_limits="ignore", torque_limits=None)
    assert np.isfinite(traj.v).all() and np.abs(traj.v).max() > 1e4
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnstableRunWarning)  # a stable run says nothing
        robodyn.simulate(model, ComputedTorque.from_bandwidth(model, 20.0, 1.0), model.home_configuration(),
                         np.full(7, 0.1), 0.1, 0.001)
