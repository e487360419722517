"""Derivatives of one simulation step through torque saturation and soft contact.

Oracle: central finite differences of robodyn.step, which runs robodyn.simulate itself for steps
with contact, at states where nothing switches under the perturbation (no torque within 1 N m of
its limit, the same contacts loaded). Tolerance 1e-7 relative to the largest entry: central
differences with eps = 1e-6 reach 1e-12 to 1e-9 here (their error falls as eps^2: it is theirs),
and a missing geometric term of the contact (the lever arm moving, the normal turning) is of the
order of 1e-3.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_derivatives import central_difference, close

import robodyn
from robodyn import DataError, NotSupportedError, RigidContact, SoftContact
from robodyn.robots.scenes import free_sphere, ground, panda_with_capsules, reach

PANDA = robodyn.load("panda")


def fd_jacobian(model, q, v, tau, dt, eps=1e-6, **options):
    """[Fx Fu] by central differences of robodyn.step about (q, v, tau), q in its tangent space."""
    nv = model.nv
    q1, v1 = robodyn.step(model, q, v, tau, dt, **options)

    def next_state(x):
        qn, vn = robodyn.step(model, robodyn.integrate(model, q, x[:nv]), v + x[nv : 2 * nv], tau + x[2 * nv :], dt,
                              **options)
        return np.concatenate([robodyn.difference(model, q1, qn), vn - v1])

    return central_difference(next_state, np.zeros(3 * nv), eps)


# ------------------------------------------------------------------ torque saturation
def test_step_through_torque_saturation():
    """Saturated joints (|tau| > limit) have zero columns in Fu; the rest is the Jacobian of the
    clipped step; a torque exactly at its limit gets the inward one-sided derivative."""
    q, v, dt = PANDA.home_configuration(), np.linspace(-0.5, 0.5, 7), 0.01
    limit = np.full(7, 5.0)
    tau = np.array([8.0, -2.0, -9.0, 3.0, 0.5, 12.0, -4.0])  # joints 0, 2 and 5 saturate
    traj = robodyn.simulate(PANDA, lambda *_: tau, q, v, duration=dt, dt=dt, position_limits="ignore",
                            torque_limits=limit)
    q1, v1 = robodyn.step(PANDA, q, v, tau, dt, torque_limits=limit)
    np.testing.assert_array_equal(q1, traj.q[1])  # the simulator's saturation and step
    np.testing.assert_array_equal(v1, traj.v[1])
    Fx, Fu = robodyn.step_derivatives(PANDA, q, v, tau, dt, torque_limits=limit)
    # eps = 1e-5: the wrist's large accelerations make rounding, not truncation, the error at 1e-6
    close(np.hstack([Fx, Fu]), fd_jacobian(PANDA, q, v, tau, dt, 1e-5, torque_limits=limit), 1e-7)
    assert not Fu[:, [0, 2, 5]].any()
    clipped = np.clip(tau, -limit, limit)
    Fx0, Fu0 = robodyn.step_derivatives(PANDA, q, v, clipped, dt)
    close(Fx, Fx0, 1e-14)
    close(Fu[:, [1, 3, 4, 6]], Fu0[:, [1, 3, 4, 6]], 1e-14)
    # on the boundary: the inward derivative, which a one-sided difference inward confirms
    _, Fu_edge = robodyn.step_derivatives(PANDA, q, v, clipped, dt, torque_limits=limit)
    close(Fu_edge, Fu0, 1e-14)
    h = 1e-6 * np.eye(7)[0]
    inward = robodyn.step(PANDA, q, v, clipped - h, dt, torque_limits=limit)[1]
    outward = robodyn.step(PANDA, q, v, clipped + h, dt, torque_limits=limit)[1]
    base = robodyn.step(PANDA, q, v, clipped, dt, torque_limits=limit)[1]
    close((base - inward) / 1e-6, Fu_edge[7:, 0], 1e-7)
    np.testing.assert_array_equal(outward, base)
    for integrator in ("rk4", "implicit-damping"):  # the same saturation for the other integrators
        Fx_i, Fu_i = robodyn.step_derivatives(PANDA, q, v, tau, dt, integrator=integrator, torque_limits=limit)
        Fx0_i, Fu0_i = robodyn.step_derivatives(PANDA, q, v, clipped, dt, integrator=integrator)
        close(np.hstack([Fx_i, Fu_i]), np.hstack([Fx0_i, Fu0_i * (np.abs(tau) <= limit)]), 1e-14)
    # torque_limits=True is the model's effort limits
    big = 2 * PANDA.effort_limit * np.sign(tau)
    assert not robodyn.step_derivatives(PANDA, q, v, big, dt, torque_limits=True)[1].any()


# ------------------------------------------------------------------ soft contact
def tilted_box():
    """box_on_plane with the box tilted so that two corners are 3 mm and about 1 mm deep, sliding and spinning."""
    scene = robodyn.load("box_on_plane")
    R = Rotation.from_euler("xy", [0.3, 0.02])
    corners = R.apply(np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)]))
    q = np.concatenate([[0.01, 0.02, -corners[:, 2].min() - 0.003], R.as_quat()])
    return scene, q, np.array([0.3, -0.2, -0.1, 0.5, -0.4, 0.3]), np.zeros(6)


def tilted_capsule():
    """A free capsule (0.03 m radius, 0.2 m long) on a ground plane, its ends 2 mm and 1 mm deep, rolling and sliding."""
    body = free_sphere("rod", radius=0.05, mass=0.5)  # its inertia will do; the collision shape is a capsule
    body = body.replace(geometries=()).with_geometry("rod", "capsule", (0.03, 0.2), np.eye(4), name="rod", friction=0.7)
    scene = body.combined(ground(friction=0.7))
    R = Rotation.from_euler("yz", [np.pi / 2 + 0.005, 0.4])
    ends = R.apply([[0, 0, -0.1], [0, 0, 0.1]])
    q = np.concatenate([[0.1, -0.05, 0.03 - 0.002 - ends[:, 2].min()], R.as_quat()])
    return scene, q, np.array([0.2, 0.1, -0.05, 0.3, -0.6, 0.4]), np.zeros(6)


def reaching_panda(height):
    """(the capsule Panda, q) with its hand tilted a little and the tool point at (0.55, 0.1, height) m."""
    robot = panda_with_capsules()
    q = reach(robot, robot.named_configurations["home"], "panda_hand_tcp", (0.55, 0.1, height))
    q += np.array([0.02, -0.03, 0.01, 0.02, -0.02, 0.03, 0.01])
    return robot, q


def lifted(z):
    """A placement z m up."""
    T = np.eye(4)
    T[2, 3] = z
    return T


def panda_on_table():
    """The Panda pressing its hand box on a table top (a plane 5.45 cm up): two corners in contact."""
    robot, q = reaching_panda(0.03)
    scene = robot.with_geometry("world", "plane", (), lifted(0.0545), name="table", friction=0.6)
    rng = np.random.default_rng(0)
    return scene.with_joint_friction(viscous=2.0), q, 0.3 * rng.normal(size=7), \
        robodyn.gravity_torques(robot, q) + rng.normal(size=7)


def ball_under_paddle():
    """A free ball pressed by a plane carried by the Panda's last link (the plane's normal turns with q)."""
    robot, q = reaching_panda(0.3)
    robot = robot.with_geometry("panda_link7", "plane", (), lifted(0.25), name="paddle", friction=0.6)
    W = robodyn.frame_pose(robot, q, "panda_link7") @ lifted(0.25)
    n = W[:3, 2]
    centre = W[:3, 3] + n * (0.05 - 0.002) + 0.01 * np.cross(n, [1.0, 0.0, 0.0])
    scene = robot.combined(free_sphere("ball", radius=0.05, mass=0.5, position=centre))
    rng = np.random.default_rng(1)
    tau = np.concatenate([rng.normal(size=7), np.zeros(6)])
    return scene, np.concatenate([q, scene.initial_configuration()[7:]]), 0.3 * rng.normal(size=13), tau


SPRING = SoftContact(stiffness=2e4, damping=50.0, friction="regularized")
HUNT_CROSSLEY = SoftContact(stiffness=2e4, damping=0.5, model="hunt-crossley", friction="regularized",
                            slip_velocity=0.05)
CONTACT_CASES = [(tilted_box, SPRING, "semi-implicit-euler", 2), (tilted_capsule, SPRING, "semi-implicit-euler", 2),
                 (panda_on_table, HUNT_CROSSLEY, "implicit-damping", 2), (ball_under_paddle, SPRING, "semi-implicit-euler", 1)]


@pytest.mark.parametrize("make, law, integrator, ncontacts", CONTACT_CASES)
def test_step_derivatives_through_soft_contact(make, law, integrator, ncontacts):
    scene, q, v, tau = make()
    assert len(robodyn.detect_contacts(scene, q)) == ncontacts
    dt, options = 1e-3, {"integrator": integrator, "friction": True, "contact": law}
    Fx, Fu = robodyn.step_derivatives(scene, q, v, tau, dt, **options)
    fd = fd_jacobian(scene, q, v, tau, dt, **options)
    close(np.hstack([Fx, Fu]), fd, 1e-7)
    Fx0, Fu0 = robodyn.step_derivatives(scene, q, v, tau, dt, integrator=integrator, friction=True)
    assert np.abs(Fx - Fx0).max() > 1e-3 * np.abs(fd).max()  # the contact matters here
    # the contact torques are those the simulator applies: the free step under tau + Qc is the step
    from robodyn.contact.soft_derivatives import soft_contact_torques

    Qc = soft_contact_torques(scene, q, v, law)[0]
    for got, want in zip(robodyn.step(scene, q, v, tau + Qc, dt, integrator=integrator, friction=True),
                         robodyn.step(scene, q, v, tau, dt, **options), strict=True):
        close(got, want, 1e-12)
    # a batch is the same, sample by sample
    Fxb, _ = robodyn.step_derivatives(scene, np.stack([q, q]), np.stack([v, 0 * v]), np.stack([tau, tau]), dt,
                                      **options)
    close(Fxb[0], Fx, 1e-14)


def test_contact_derivatives_that_are_not_supported_say_so():
    scene, q, v, tau = tilted_box()
    with pytest.raises(NotSupportedError, match="rigid contact"):
        robodyn.step_derivatives(scene, q, v, tau, 1e-3, contact=RigidContact())
    with pytest.raises(NotSupportedError, match="friction='regularized'"):
        robodyn.step_derivatives(scene, q, v, tau, 1e-3, contact=SoftContact())  # stiction by default
    with pytest.raises(DataError, match="rk4 is for free space"):
        robodyn.step_derivatives(scene, q, v, tau, 1e-3, integrator="rk4", contact=SPRING)
    with pytest.raises(DataError, match="contact must be"):
        robodyn.step(scene, q, v, tau, 1e-3, contact="soft")
    stack = robodyn.load("box_stack")  # box on box: no analytic contact geometry
    q0 = stack.initial_configuration()
    q0[2] -= 0.002
    q0[9] -= 0.004
    with pytest.raises(NotSupportedError, match=r"\(box\) and .* \(box\)"):
        robodyn.step_derivatives(stack, q0, np.zeros(stack.nv), np.zeros(stack.nv), 1e-3, contact=SPRING)
