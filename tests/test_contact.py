"""Soft contact against analytic physics: resting penetration, free fall, a sliding box's stopping
distance, a sphere rolling down an incline, a box that sticks on an incline, energy that never
grows, the stability advisor against the simulation itself, the Panda pushing a box, bad input."""

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import robodyn
from robodyn.contact import advise, contact_jacobian, detect_contacts, stable_step
from robodyn.robots.scenes import (
    free_box,
    free_sphere,
    ground,
    incline_rotation,
    on_incline,
    panda_push,
    panda_with_capsules,
    reach,
)

G = 9.81




def quiet_simulate(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a test scene must be within the advisor's limits
        return robodyn.simulate(*args, **kw)


@pytest.mark.parametrize("law", ["spring-damper", "hunt-crossley"])
def test_sphere_settles_at_the_static_penetration(law):
    k, mass = 1e5, 1.0
    contact = robodyn.SoftContact(stiffness=k, damping=200.0 if law == "spring-damper" else 20.0, model=law,
                                  exponent=1.5)
    scene = free_sphere(mass=mass, position=(0, 0, 0.05)).combined(ground())
    traj = quiet_simulate(scene, None, None, None, 2.0, 5e-4, contact=contact)
    expected = mass * G / k if law == "spring-damper" else (mass * G / k) ** (1 / 1.5)
    last = traj.contacts.at_step(len(traj.t) - 2)
    assert len(last) == 1
    assert abs(-traj.contacts.gap[last[0]] - expected) < 0.01 * expected
    assert abs(traj.contacts.normal_force[last[0]] - mass * G) < 1e-3 * mass * G
    assert advise(scene, contact).resting_penetration["ball"] == pytest.approx(expected)


def test_free_fall_with_contact_on_but_not_touching_is_free_space_exactly():
    scene = free_box(position=(0.1, 0.2, 2.0)).combined(ground())
    v0 = np.array([0.3, 0.0, 0.5, 1.0, -2.0, 0.5])
    free = robodyn.simulate(scene, None, None, v0, 0.5, 1e-3)
    touching = robodyn.simulate(scene, None, None, v0, 0.5, 1e-3, contact=robodyn.SoftContact())
    assert free.q[-1, 2] > 0.5  # it never reaches the ground
    np.testing.assert_array_equal(touching.q, free.q)
    np.testing.assert_array_equal(touching.v, free.v)
    assert len(touching.contacts) == 0


@pytest.mark.parametrize("friction", ["regularized", "stiction"])
def test_sliding_box_stops_after_v0_squared_over_2_mu_g(friction):
    mu, v0, k = 0.4, 1.0, 5e4
    scene = free_box(friction=mu).combined(ground(friction=mu))
    q0 = scene.initial_configuration()
    q0[2] = 0.05 - G / (4 * k)  # resting on its four corners
    v = np.zeros(6)
    v[0] = v0
    contact = robodyn.SoftContact(stiffness=k, damping=100.0, friction=friction)
    traj = quiet_simulate(scene, None, q0, v, 0.6, 1e-3, contact=contact)
    expected = v0**2 / (2 * mu * G)  # 0.1274 m
    assert abs(np.linalg.norm(traj.v[-1, :3])) < 1e-3  # stopped
    assert abs(traj.q[-1, 0] - expected) < 0.02 * expected
    assert abs(traj.q[-1, 1]) < 1e-9 and abs(traj.q[-1, 2] - q0[2]) < 1e-4


def test_sphere_rolls_down_an_incline_at_five_sevenths_g_sin_theta():
    theta, k, r = np.radians(20.0), 1e5, 0.05
    scene = free_sphere(radius=r, friction=0.8).combined(ground(friction=0.8, incline=theta))
    q0 = on_incline(scene, theta, r - G * np.cos(theta) / k)
    q0[3:7] = (0, 0, 0, 1)
    traj = quiet_simulate(scene, None, q0, None, 0.8, 2e-4, contact=robodyn.SoftContact(stiffness=k, damping=200.0))
    downhill = incline_rotation(theta) @ np.array([1.0, 0.0, 0.0])
    d = traj.q[:, :3] @ downhill
    sel = traj.t > 0.1
    a = 2 * np.polyfit(traj.t[sel], d[sel], 2)[0]
    assert abs(a - 5 / 7 * G * np.sin(theta)) < 0.01 * (5 / 7 * G * np.sin(theta))
    # rolling, not sliding: the contact point's speed is zero, v = w r
    w = np.linalg.norm(traj.v[-2, 3:])
    assert abs(np.linalg.norm(traj.v[-2, :3]) - w * r) < 2e-3 * w * r


def test_box_sticks_on_a_fifteen_degree_incline():
    theta, mu, k = np.radians(15.0), 0.5, 5e4
    scene = free_box(friction=mu).combined(ground(friction=mu, incline=theta))
    q0 = on_incline(scene, theta, 0.05 - G * np.cos(theta) / (4 * k))
    traj = quiet_simulate(scene, None, q0, None, 10.5, 1e-3, contact=robodyn.SoftContact(stiffness=k, damping=100.0))
    settled = traj.t.searchsorted(0.5)
    drift = np.linalg.norm(traj.q[-1, :3] - traj.q[settled, :3])
    assert drift < 1e-6  # MuJoCo 4.0.1 by default: 970 um/s
    assert np.linalg.norm(traj.q[settled, :3] - q0[:3]) < 1e-3  # and it settled where it was put
    # the regularized law creeps: stiction is what holds it
    creep = quiet_simulate(scene, None, q0, None, 2.0, 1e-3, contact=robodyn.SoftContact(
        stiffness=k, damping=100.0, friction="regularized"))
    assert np.linalg.norm(creep.q[-1, :3] - creep.q[settled, :3]) > 1e-3


def energy(model, traj):
    return robodyn.kinetic_energy(model, traj.q, traj.v) + robodyn.potential_energy(model, traj.q)


@given(height=st.floats(0.06, 0.5), spin=st.floats(-5.0, 5.0), tilt=st.floats(0.0, 0.6),
       damping=st.one_of(st.just(0.0), st.floats(5.0, 100.0)))
def test_passive_scene_never_gains_energy(height, spin, tilt, damping):
    scene = free_box().combined(ground(friction=0.6))
    q0 = scene.initial_configuration()
    q0[2] = height + 0.09
    q0[3:7] = Rotation.from_rotvec([tilt, 0.3 * tilt, 0.0]).as_quat()
    v0 = np.array([0.2, 0.0, 0.0, 0.0, 0.0, spin])
    traj = robodyn.simulate(scene, None, q0, v0, 0.8, 2.5e-4, contact=robodyn.SoftContact(stiffness=5e4, damping=damping))
    E = energy(scene, traj)
    # kinetic + potential energy outside contact (the springs hold some in contact) never exceeds the start.
    # Without damping a bounce may gain what switching the spring on at a step makes: measured up to
    # 2.7e-3 of E here (w dt = 0.11 for the four corner springs); bounded by (w dt)^2 / 4. With any
    # damping, nothing.
    free = np.setdiff1d(np.arange(len(traj.t) - 1), traj.contacts.step)
    tolerance = (np.sqrt(4 * 5e4 / 1.0) * 2.5e-4) ** 2 / 4 if damping == 0.0 else 1e-6
    assert np.all(E[free] <= E[0] + tolerance * max(abs(E[0]), 1.0))


def test_advisor_limit_separates_stable_from_unstable_steps():
    k, b = 1e5, 20.0
    scene = free_box().combined(ground())
    contact = robodyn.SoftContact(stiffness=k, damping=b)
    limit = advise(scene, contact).stable_dt
    q0 = scene.initial_configuration()
    q0[2] = 0.05 - G / (4 * k)

    def final_speed(dt):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                traj = robodyn.simulate(scene, None, q0, np.array([0.0, 0, -0.05, 0.1, 0, 0]), 1.0, dt, contact=contact)
            except robodyn.SimulationError:
                return np.inf
        return np.abs(traj.v[-1]).max()

    assert final_speed(0.9 * limit) < 1e-3
    assert final_speed(1.6 * limit) > 1e-2  # beyond the limit the bounce grows
    with pytest.warns(UserWarning, match="beyond the soft contact's stable step"):
        robodyn.simulate(scene, None, q0, None, 0.01, 1.6 * limit, contact=contact)
    # one mass on one spring: the closed form
    assert stable_step(4e4, 0.0, 1.0) == pytest.approx(2 / np.sqrt(4e4))


def test_advisor_sees_a_resting_stack_as_one_system():
    """Five boxes stacked: the yaw and rocking modes of the chain are faster than any box alone."""
    stack = robodyn.load("box_stack")
    contact = robodyn.SoftContact(stiffness=2e4, damping=50.0)
    limit = advise(stack, contact).stable_dt
    alone = advise(free_box().combined(ground()), contact).stable_dt
    assert limit < 0.5 * alone
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calm = robodyn.simulate(stack, None, None, None, 3.0, 0.9 * limit, contact=contact)
        shaky = robodyn.simulate(stack, None, None, None, 3.0, 1.3 * limit, contact=contact)
    assert np.abs(calm.v[-1]).max() < 1e-6
    assert np.abs(shaky.v[-1]).max() > 1e-3  # it keeps rocking (calm: < 1e-6)


def test_contact_jacobian_gives_the_relative_velocity_at_the_contact():
    rng = np.random.default_rng(3)
    scene = panda_push()
    robot = panda_with_capsules()
    q = scene.initial_configuration()
    q[:7] = reach(robot, robot.named_configurations["home"], "panda_hand_tcp", (0.44, 0.0, 0.06))
    found = detect_contacts(scene, q, margin=0.02)
    hand = [i for i, (a, b) in enumerate(found.geometry) if "panda_hand_box" in
            (scene.geometries[a].name, scene.geometries[b].name)]
    assert hand, "the hand is next to the box"
    i = hand[0]
    ga, gb = found.geometry[i]
    J = contact_jacobian(scene, q, ga, gb, found.point[i], found.normal[i])
    v = rng.normal(size=scene.nv)
    # finite difference of the relative position of the two material points now at the contact
    poses = robodyn.forward_kinematics(scene, q).bodies
    h = 1e-7

    def material_point(model, qq, g):
        body = model.geometries[g].body
        if body < 0:
            return found.point[i]
        T0, T1 = poses[body], robodyn.forward_kinematics(model, qq).bodies[body]
        return T1[:3, :3] @ (T0[:3, :3].T @ (found.point[i] - T0[:3, 3])) + T1[:3, 3]

    q1 = robodyn.integrate(scene, q, h * v)
    rel = (material_point(scene, q1, gb) - material_point(scene, q1, ga)) / h
    frame = robodyn.contact.contact_frame(found.normal[i])
    np.testing.assert_allclose(J @ v, frame @ rel, atol=1e-5 * np.abs(rel).max())


def test_panda_under_computed_torque_pushes_the_box():
    from robodyn.control import ComputedTorque
    from robodyn.robots.scenes import panda_push_motion

    scene, robot, ref, q0 = panda_push_motion()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the advisor's hand estimate is conservative for a pushing hand
        traj = robodyn.simulate(scene, ComputedTorque.from_bandwidth(robot, omega=30.0), q0, None, 2.8, 1e-3,
                                reference=ref, contact=robodyn.SoftContact())
    box = traj.q[-1, 7:10]
    hand_box = scene.geometry_id("panda_hand_box")
    pairs = {tuple(sorted(p)) for p in traj.contacts.pair_names()}
    assert ("box", "panda_hand_box") in pairs and ("box", "ground") in pairs
    assert 0.6 < box[0] < 0.8  # pushed ~0.16 m along +x (hand front from 0.42 to 0.66 m)
    assert abs(box[2] - 0.05) < 2e-3  # still on the ground, not thrown or sunk
    touches = np.isin(traj.contacts.geometry, hand_box).any(axis=1)
    assert traj.contacts.normal_force[touches].max() > 1.0  # the hand really pushed
    assert np.all(np.isfinite(traj.rms_error()[:7])) and np.all(np.isnan(traj.rms_error()[7:]))


# ---------------------------------------------------------------- bad input
def test_bad_contact_parameters_and_geometry_are_named():
    with pytest.raises(robodyn.DataError, match="stiffness"):
        robodyn.SoftContact(stiffness=-1.0)
    with pytest.raises(robodyn.DataError, match="damping"):
        robodyn.SoftContact(damping=float("nan"))
    with pytest.raises(robodyn.DataError, match="friction"):
        robodyn.SoftContact(friction="viscous")
    with pytest.raises(robodyn.ModelError, match="geometry 'bad'.*positive"):
        free_box().with_geometry("box", "sphere", (0.0,), name="bad")
    with pytest.raises(robodyn.ModelError, match="geometry 'slippery'.*friction"):
        free_box().with_geometry("box", "sphere", (0.1,), name="slippery", friction=-0.2)
    with pytest.raises(robodyn.DataError, match="contact must be"):
        robodyn.simulate(free_box(), None, contact="soft")
    with pytest.raises(robodyn.DataError, match="rk4"):
        robodyn.simulate(free_box(), None, integrator="rk4", contact=robodyn.SoftContact())


def test_deep_start_and_divergence_are_named():
    scene = free_box(position=(0, 0, 0.02)).combined(ground())  # 30 mm into the ground
    with pytest.warns(UserWarning, match="'box' and 'ground' start 30 mm deep"):
        robodyn.simulate(scene, None, None, None, 0.001, 1e-4, contact=robodyn.SoftContact())
    # trapped between the ground and a ceiling, far too stiff for the step: it blows up in place
    ceiling = np.diag([1.0, -1.0, -1.0, 1.0])
    ceiling[2, 3] = 0.1
    trapped = free_box(position=(0, 0, 0.05)).combined(ground()).with_geometry("world", "plane", (), ceiling,
                                                                                 name="ceiling")
    stiff = robodyn.SoftContact(stiffness=1e9, damping=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(robodyn.SimulationError, match=r"step \d+.*contact 'box' - '(ground|ceiling)'") as err:
            robodyn.simulate(trapped, None, None, np.array([0.0, 0, 0.01, 0, 0, 0]), 1.0, 1e-2, contact=stiff)
    assert err.value.result is not None and len(err.value.result.t) > 1


def test_unsupported_pair_is_refused_by_name():
    a = free_box().replace(geometries=()).with_geometry("box", "cylinder", (0.05, 0.1), name="can")
    scene = a.combined(free_sphere(position=(0.0, 0.0, 0.3)))
    with pytest.raises(robodyn.DataError, match="'can' \\(cylinder\\) - 'ball' \\(sphere\\)"):
        robodyn.simulate(scene, None, contact=robodyn.SoftContact())
