"""Rigid contact with exact Coulomb friction (robodyn.contact.rigid) against analytic physics: a block
that sticks or slides on an incline, a sliding cube's stop, a sphere rolling down an incline and
one launched sliding, a stack of five boxes, redundant contacts, a bouncing ball with restitution,
a Painleve rod; residuals, warnings and bad input."""

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import robodyn
from robodyn.contact import ContactSolverWarning, PainleveWarning, RigidContact
from robodyn.model.builder import ModelBuilder
from robodyn.robots.scenes import free_box, free_sphere, ground, incline_rotation, on_incline, panda_push

G = 9.81




def quiet(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no solver warning: every step converged
        return robodyn.simulate(*args, **kw)


def force_on(traj, geometry: str) -> np.ndarray:
    """(N - 1, 3) N: the contact force on `geometry` per step (the log has the force on each pair's b)."""
    c = traj.contacts
    names = np.array(c.geometry_names)
    sign = np.where(names[c.geometry[:, 1]] == geometry, 1.0, np.where(names[c.geometry[:, 0]] == geometry, -1.0, 0.0))
    out = np.zeros((len(traj.t) - 1, 3))
    np.add.at(out, c.step, sign[:, None] * c.force)
    return out


def stack(n: int = 5, mu: float = 0.5):
    scene = ground(friction=mu)
    for i in range(n):
        scene = scene.combined(free_box(f"box{i}", position=(0, 0, 0.05 + 0.1 * i), friction=mu))
    return scene


def test_block_sticks_on_an_incline_to_a_micrometre():
    theta, mu = np.radians(15.0), 0.5  # tan 15 deg = 0.268 < mu
    scene = free_box(friction=mu).combined(ground(friction=mu, incline=theta))
    q0 = on_incline(scene, theta, 0.05)
    traj = quiet(scene, None, q0, None, 10.0, 1e-3, contact=RigidContact())
    assert np.linalg.norm(traj.q[-1, :3] - q0[:3]) < 1e-6  # MuJoCo 4.0.1 by default: 9.2 mm
    assert traj.solver.residual.max() <= 1e-10 and traj.solver.converged.all()
    assert traj.solver.cone.max() < 1e-9 and traj.solver.penetration.max() < 1e-9
    # the four corners carry the weight's normal component, and friction holds the rest
    np.testing.assert_allclose(force_on(traj, "box")[-1], [0.0, 0.0, G], atol=1e-6)


def test_block_slides_down_an_incline_at_g_sin_minus_mu_cos():
    theta, mu = np.radians(30.0), 0.3
    scene = free_box(friction=mu).combined(ground(friction=mu, incline=theta))
    q0 = on_incline(scene, theta, 0.05)
    traj = quiet(scene, None, q0, None, 1.0, 1e-3, contact=RigidContact())
    downhill = incline_rotation(theta) @ np.array([1.0, 0.0, 0.0])
    speed = traj.v[:, :3] @ np.array([1.0, 0.0, 0.0])  # body frame x = downhill
    a = np.polyfit(traj.t[10:], speed[10:], 1)[0]
    expected = G * (np.sin(theta) - mu * np.cos(theta))  # 2.356 m/s^2
    assert abs(a - expected) < 1e-3 * expected
    assert np.isclose(traj.q[-1, :3] @ downhill, 0.5 * expected * 1.0**2, rtol=2e-3)
    assert traj.solver.active.min() == 4 and traj.solver.dissipation.max() < 1e-6


def test_sliding_cube_stops_at_v0_over_mu_g_after_v0_squared_over_2_mu_g():
    mu, v0, dt = 0.4, 1.0, 1e-4
    scene = free_box(friction=mu).combined(ground(friction=mu))
    v = np.zeros(6)
    v[0] = v0
    traj = quiet(scene, None, None, v, 0.4, dt, contact=RigidContact())
    moving = np.linalg.norm(traj.v[:, :3], axis=1) > 1e-9
    stop = traj.t[np.argmin(moving)]
    assert abs(stop - v0 / (mu * G)) < 1e-3 * v0 / (mu * G)  # 0.2548 s
    assert abs(traj.q[-1, 0] - v0**2 / (2 * mu * G)) < 1e-3 * v0**2 / (2 * mu * G)  # 0.1274 m
    sliding = np.flatnonzero(moving[:-1])
    assert np.all(traj.solver.active[sliding] == 4)  # in contact at every step while sliding
    fz = force_on(traj, "box")[sliding, 2]
    np.testing.assert_allclose(fz, G, rtol=1e-6)  # the weight (the gap terms d/h move it by < 1e-6)
    assert abs(traj.q[-1, 2] - 0.05) < 1e-9 and traj.solver.dissipation.max() < 1e-6


def test_sphere_rolls_down_an_incline_at_five_sevenths_g_sin_theta():
    theta, r = np.radians(20.0), 0.05
    scene = free_sphere(radius=r, friction=0.8).combined(ground(friction=0.8, incline=theta))
    q0 = on_incline(scene, theta, r)
    q0[3:7] = (0, 0, 0, 1)
    traj = quiet(scene, None, q0, None, 0.8, 1e-3, contact=RigidContact())
    d = traj.q[:, :3] @ (incline_rotation(theta) @ np.array([1.0, 0.0, 0.0]))
    a = 2 * np.polyfit(traj.t, d, 2)[0]
    assert abs(a - 5 / 7 * G * np.sin(theta)) < 1e-3 * (5 / 7 * G * np.sin(theta))
    w = np.linalg.norm(traj.v[-1, 3:])
    assert abs(np.linalg.norm(traj.v[-1, :3]) - w * r) < 1e-8  # rolling: v = w r


def test_sphere_launched_sliding_starts_rolling_at_two_v0_over_seven_mu_g():
    mu, v0, r, dt = 0.3, 1.0, 0.05, 1e-4
    scene = free_sphere(radius=r, friction=mu).combined(ground(friction=mu))
    v = np.zeros(6)
    v[0] = v0
    traj = quiet(scene, None, None, v, 0.2, dt, contact=RigidContact())
    R = Rotation.from_quat(traj.q[:, 3:7])
    vw, ww = R.apply(traj.v[:, :3]), R.apply(traj.v[:, 3:])  # world velocity of the centre, world spin
    slip = vw[:, 0] - r * ww[:, 1]  # the contact point's speed
    t_roll = traj.t[np.argmax(np.abs(slip) < 1e-9)]
    assert abs(t_roll - 2 * v0 / (7 * mu * G)) < 5e-3 * 2 * v0 / (7 * mu * G)
    assert abs(vw[-1, 0] - 5 / 7 * v0) < 5e-3 * 5 / 7 * v0
    assert np.all(np.diff(vw[:, 0]) <= 1e-12)  # friction only slows the centre


def test_stack_of_five_boxes_stays_stacked():
    scene = stack()
    traj = quiet(scene, None, None, None, 10.0, 2e-3, contact=RigidContact(record=False))
    assert np.abs(traj.q[-1] - traj.q[0]).max() < 1e-6  # MuJoCo by default sinks it 0.42 mm
    assert traj.solver.penetration.max() < 1e-6
    assert traj.solver.residual.max() <= 1e-10
    assert np.all(traj.solver.contacts == 20)


def test_redundant_contacts_give_unique_velocities():
    """A box flat on the ground has 4 contacts (12 impulses for 6 DoF): the impulses are not unique,
    the velocities are (sliding without spin: every corner slips the same way, so the friction is
    -mu m g d however the weight is shared). Cold and warm starts give the same motion, the exact one."""
    mu, dt = 0.6, 1e-3
    scene = free_box(friction=mu).combined(ground(friction=mu))
    v = np.array([0.5, 0.2, 0.0, 0.0, 0.0, 0.0])
    runs = [quiet(scene, None, None, v, 0.3, dt, contact=RigidContact(warm_start=w)) for w in (True, False)]
    # equal within what the tolerance (1e-10 m/s at the contacts) allows: a spin of 2e-9 rad/s moves
    # the corners (0.05 m from the centre) by 1e-10 m/s
    spin_bound = 2 * 1e-10 / 0.05
    np.testing.assert_allclose(runs[0].v[:, :3], runs[1].v[:, :3], atol=1e-9)
    np.testing.assert_allclose(runs[0].v[:, 3:], runs[1].v[:, 3:], atol=spin_bound)
    speed = np.linalg.norm(runs[0].v[:, :2], axis=1)
    expected = np.maximum(np.linalg.norm(v[:2]) - mu * G * runs[0].t, 0.0)
    np.testing.assert_allclose(speed, expected, atol=mu * G * dt + 1e-9)
    np.testing.assert_allclose(runs[0].v[:, 2:3], 0.0, atol=1e-9)  # no rocking, no spin
    np.testing.assert_allclose(runs[0].v[:, 3:], 0.0, atol=spin_bound)


def test_bouncing_ball_apex_heights_are_e_to_the_2k_h0():
    e, h0, r = 0.8, 1.0, 0.05
    scene = free_sphere(radius=r, position=(0, 0, h0 + r)).combined(ground())
    traj = quiet(scene, None, None, None, 3.2, 5e-5, contact=RigidContact(restitution=e, record=False))
    z = traj.q[:, 2] - r
    peaks = [k for k in range(1, len(z) - 1) if z[k] > z[k - 1] and z[k] >= z[k + 1] and z[k] > 1e-3]
    assert len(peaks) >= 5
    for k, p in enumerate(peaks[:5], start=1):
        assert abs(z[p] - e ** (2 * k) * h0) < 5e-3 * e ** (2 * k) * h0


def rod(theta: float, mu: float, half: float = 0.5, radius: float = 0.01):
    """A 1 kg capsule rod of length 2 half (m) in the x-z plane at theta above the ground, its lower
    end (at -x) touching it."""
    b = ModelBuilder("rod")
    b.add_link("world")
    inertia = np.diag([1.0 / 3.0 * half**2, 1.0 / 3.0 * half**2, 0.5 * radius**2])
    b.add_link("rod", mass=1.0, inertia=inertia)
    b.add_joint("rod_free", "free", "world", "rod")
    b.add_geometry("rod", "capsule", np.eye(4), (radius, 2 * half), name="rod", friction=mu)
    model = b.build().combined(ground(friction=mu))
    q = model.initial_configuration()
    R = Rotation.from_rotvec([0.0, np.pi / 2 - theta, 0.0])  # local z -> (cos theta, 0, sin theta)
    q[:3] = (0.0, 0.0, half * np.sin(theta) + radius)
    q[3:7] = R.as_quat()
    return model, q, R


def test_painleve_rod_is_reported_and_still_solved():
    theta = np.radians(30.0)  # Painleve for mu > (1/3 + cos^2) / (sin cos) = 2.5 sliding lower end first
    model, q0, R = rod(theta, mu=3.0)
    v = np.zeros(6)
    v[:3] = R.inv().apply([-1.0, 0.0, 0.0])  # sliding towards -x: the lower end leads
    with pytest.warns(PainleveWarning, match=r"Painleve configuration at \d+ step\(s\), first at step 0"):
        traj = robodyn.simulate(model, None, q0, v, 0.05, 1e-3, contact=RigidContact())
    assert traj.solver.painleve[0] == 1
    assert traj.solver.residual.max() <= 1e-10  # the step's impulse satisfies the Coulomb law
    # below the threshold the same slide is an ordinary one
    model, q0, R = rod(theta, mu=2.0)
    traj = quiet(model, None, q0, v, 0.05, 1e-3, contact=RigidContact())
    assert traj.solver.painleve.max() == 0


def test_solver_that_stops_short_warns_with_the_step():
    # boxes sliding and spinning on each other: one iteration does not find the contact modes
    scene = stack(3)
    v0 = np.zeros(scene.nv)
    v0[6:12], v0[12:18] = [-0.5, 0.2, 0.0, 0.0, 0.0, -3.0], [0.8, 0.3, 0.0, 0.0, 0.0, 6.0]
    with pytest.warns(ContactSolverWarning, match=r"did not reach its tolerance 1e-10 m/s") as caught:
        traj = robodyn.simulate(scene, None, None, v0, 0.01, 2e-3, contact=RigidContact(max_iterations=1))
    short = np.flatnonzero(~traj.solver.converged)
    assert short.size and f"at {short.size} step(s), first at step {short[0]} " in str(caught[0].message)


def test_free_space_with_rigid_contact_on_is_free_space_exactly():
    scene = free_box(position=(0.1, 0.2, 2.0)).combined(ground())
    v0 = np.array([0.3, 0.0, 0.5, 1.0, -2.0, 0.5])
    free = robodyn.simulate(scene, None, None, v0, 0.5, 1e-3)
    rigid = robodyn.simulate(scene, None, None, v0, 0.5, 1e-3, contact=RigidContact())
    np.testing.assert_array_equal(rigid.q, free.q)
    np.testing.assert_array_equal(rigid.v, free.v)
    assert len(rigid.contacts) == 0 and np.all(rigid.solver.contacts == 0)


def test_bad_rigid_contact_parameters_are_named():
    with pytest.raises(robodyn.DataError, match="solver must be one of \\['lcp', 'ncp', 'pgs', 'relaxed'\\], got 'magic'"):
        RigidContact(solver="magic")
    with pytest.raises(robodyn.DataError, match="restitution"):
        RigidContact(restitution=1.5)
    with pytest.raises(robodyn.DataError, match="max_iterations"):
        RigidContact(max_iterations=0)
    with pytest.raises(robodyn.DataError, match="rk4"):
        robodyn.simulate(free_box(), None, integrator="rk4", contact=RigidContact())


def two_link(lower: float = -0.5):
    """A planar double pendulum (gravity along -y in its plane) whose first joint stops at `lower`."""
    b = robodyn.ModelBuilder("two_link", gravity=(0.0, -9.81, 0.0))
    b.add_link("base")
    b.add_link("upper", mass=1.0, com=(0.25, 0, 0), inertia=np.diag([1e-3, 5e-3, 5e-3]))
    b.add_link("lower", mass=0.5, com=(0.2, 0, 0), inertia=np.diag([1e-3, 3e-3, 3e-3]))
    b.add_joint("shoulder", "revolute", "base", "upper", axis=(0, 0, 1), lower=lower, upper=2.0)
    b.add_joint("elbow", "revolute", "upper", "lower", origin=robodyn.robots.scenes._placement((0.5, 0, 0)),
                axis=(0, 0, 1))
    return b.build()


def test_joint_limit_is_a_unilateral_constraint_with_the_impulse_through_the_tree():
    """The shoulder swings down onto its stop: the impact is a generalised impulse lambda e_1 with
    v+ = v- + M^-1 e_1 lambda and v+_1 = 0 (so the elbow jerks by (M^-1)_21 lambda, which the
    clamp's v_1 = 0 misses); then the arm rests on the stop, never passing it."""
    model, dt = two_link(), 1e-3
    traj = quiet(model, None, np.array([0.3, 0.0]), None, 1.0, dt, contact=RigidContact())
    assert traj.q[:, 0].min() >= -0.5 - 1e-9
    # the step before lands the joint exactly on its stop (the linearised gap closes within the step);
    # the step from the stop removes the rest of its speed
    k = int(np.flatnonzero(traj.q[:, 0] <= -0.5 + 1e-9)[0])
    assert traj.v[k, 0] < -1.0
    v_free = traj.v[k] + dt * robodyn.forward_dynamics(model, traj.q[k], traj.v[k], np.zeros(2))
    Minv = np.linalg.inv(robodyn.mass_matrix(model, traj.q[k]))
    impulse = -v_free[0] / Minv[0, 0]
    assert impulse > 0
    np.testing.assert_allclose(traj.v[k + 1], v_free + Minv[:, 0] * impulse, atol=1e-8)
    assert traj.solver.residual.max() <= 1e-10
    # the clamp zeroes the shoulder's speed and leaves the elbow's
    clamp = quiet(model, None, np.array([0.3, 0.0]), None, 1.0, dt)
    kc = int(np.flatnonzero(clamp.q[:, 0] <= -0.5 + 1e-9)[0])
    jump = clamp.v[kc, 1] - (clamp.v[kc - 1, 1] + dt * robodyn.forward_dynamics(
        model, clamp.q[kc - 1], clamp.v[kc - 1], np.zeros(2))[1])
    assert abs(jump) < 1e-9 and abs(Minv[1, 0] * impulse) > 0.5


def test_panda_pushing_a_box_keeps_the_table_friction_on_its_cone():
    from robodyn.contact.rigid_suite import _panda_push_row

    row = _panda_push_row(("rigid ncp", RigidContact(record=False)))  # as the suite builds it
    assert row.ok, row.measured  # sum ||f_t|| = mu sum f_n to 1e-6 while the box slides
    assert float(row.residual) <= 1e-10
    travel = float(row.measured.split("box +")[1].split(" m")[0])
    assert 0.1 < travel < 0.25  # the hand moves 0.24 m, behind the box's near face


def test_energy_is_dissipated_by_sliding_and_conserved_at_rest():
    """A cube sliding to rest loses its kinetic energy to friction (the total never grows); a stack at
    rest keeps its energy (no drift)."""
    mu = 0.4
    scene = free_box(friction=mu).combined(ground(friction=mu))
    traj = quiet(scene, None, None, np.array([1.0, 0, 0, 0, 0, 0]), 0.4, 1e-3, contact=RigidContact(record=False))
    e = traj.energy(scene)
    assert e[0, 0] == pytest.approx(0.5, rel=1e-9)  # 1/2 m v0^2
    assert np.all(np.diff(e[:, 2]) <= 1e-9)
    assert e[-1, 0] < 1e-12
    s = stack(3)
    rest = quiet(s, None, None, None, 1.0, 2e-3, contact=RigidContact(record=False)).energy(s)
    assert np.ptp(rest[:, 2]) < 1e-6
    with pytest.raises(robodyn.DataError, match="nq"):
        traj.energy(s)


def test_joint_approaching_its_limit_fast_from_beyond_the_margin_never_passes_it():
    """0.05 rad from the stop (beyond the 0.01 margin) at -60 rad/s: the step would pass the stop by
    0.01 rad, so the row is needed before the joint is within the margin (a model with no geometry:
    the limit rows alone start the rigid stage)."""
    model, dt = two_link(), 1e-3
    v0 = np.array([-60.0, 0.0])
    traj = quiet(model, None, np.array([-0.45, 0.0]), v0, 0.05, dt, contact=RigidContact())
    assert traj.q[:, 0].min() >= -0.5 - 1e-9


def test_free_bodies_reuse_their_constant_mass_matrix(monkeypatch):
    """A scene of free bodies only keeps M (body coordinates: constant) from its first contact step;
    a spinning box that lands and tumbles moves as when CRBA and the inverse run at every step."""
    from robodyn.contact import rigid

    scene = ground(friction=0.6).combined(free_box("box", position=(0, 0, 0.3), friction=0.6))
    q0 = scene.initial_configuration()
    v0 = np.array([0.5, -0.2, 0.0, 4.0, -3.0, 6.0])  # body frame: linear, angular
    assert rigid.constant_mass(scene)
    assert not rigid.constant_mass(panda_push())
    kept = quiet(scene, None, q0, v0, 0.6, 2e-3, contact=RigidContact(record=False))
    monkeypatch.setattr(rigid, "constant_mass", lambda model: False)
    recomputed = quiet(scene, None, q0, v0, 0.6, 2e-3, contact=RigidContact(record=False))
    assert kept.solver.contacts.max() >= 1  # it landed
    assert np.abs(kept.q - recomputed.q).max() < 1e-9
