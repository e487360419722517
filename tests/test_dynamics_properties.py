"""The manipulator equations: closed forms, physical properties (hypothesis), joint terms, bad input."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from oracle import random_tree_urdf

import robodyn

MODELS = {
    "panda": robodyn.load("panda").with_joint_friction(viscous=0.0),
    "ur5": robodyn.load("ur5"),
    "puma560": robodyn.robots.puma560().with_joint_friction(viscous=0.0, coulomb=0.0).with_armature(0.0),
    "puma560_modified": robodyn.robots.puma560("modified").with_joint_friction(viscous=0.0, coulomb=0.0).with_armature(0.0),
    "tree": robodyn.Model.from_urdf(random_tree_urdf(9, seed=5)),
    "floating": robodyn.Model.from_urdf(random_tree_urdf(7, seed=6), floating_base=True),
}
names = st.sampled_from(list(MODELS))
seeds = st.integers(0, 2**31)


def state(model, seed):
    rng = np.random.default_rng(seed)
    return model.random_configuration(seed=rng), rng.normal(size=model.nv), rng.normal(size=model.nv)


# ------------------------------------------------------------------ closed form


def planar2_closed_form(q, qd, l1, m1, m2, lc1, lc2, I1, I2, g):
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array([[m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2, m2 * (lc2**2 + l1 * lc2 * c2) + I2],
                  [m2 * (lc2**2 + l1 * lc2 * c2) + I2, m2 * lc2**2 + I2]])
    h = -m2 * l1 * lc2 * s2  # Spong, Hutchinson, Vidyasagar: Christoffel-symbol C
    C = np.array([[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]])
    G = np.array([(m1 * lc1 + m2 * l1) * g * np.cos(q[0]) + m2 * lc2 * g * np.cos(q[0] + q[1]),
                  m2 * lc2 * g * np.cos(q[0] + q[1])])
    return M, C, G


def test_planar2_matches_its_closed_form():
    p = dict(l1=0.8, l2=0.6, m1=2.0, m2=1.3, lc1=0.35, lc2=0.25, I1=0.11, I2=0.07)
    model = robodyn.robots.planar2(**p, gravity=9.81)
    rng = np.random.default_rng(0)
    for _ in range(25):
        q, qd, qdd = rng.uniform(-3, 3, 2), rng.normal(size=2), rng.normal(size=2)
        M, C, G = planar2_closed_form(q, qd, p["l1"], p["m1"], p["m2"], p["lc1"], p["lc2"], p["I1"], p["I2"], 9.81)
        np.testing.assert_allclose(robodyn.mass_matrix(model, q), M, rtol=0, atol=1e-12)
        np.testing.assert_allclose(robodyn.coriolis_matrix(model, q, qd), C, rtol=0, atol=1e-12)
        np.testing.assert_allclose(robodyn.gravity_torques(model, q), G, rtol=0, atol=1e-12)
        np.testing.assert_allclose(robodyn.inverse_dynamics(model, q, qd, qdd), M @ qdd + C @ qd + G, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ properties


@given(names, seeds)
def test_mass_matrix_is_symmetric_positive_definite(name, seed):
    model = MODELS[name]
    M = robodyn.mass_matrix(model, state(model, seed)[0])
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


@given(names, seeds)
def test_forward_dynamics_inverts_inverse_dynamics(name, seed):
    model = MODELS[name]
    q, v, a = state(model, seed)
    tau = robodyn.inverse_dynamics(model, q, v, a)
    np.testing.assert_allclose(robodyn.forward_dynamics(model, q, v, tau), a, rtol=1e-8, atol=1e-8)


@given(names, seeds)
def test_inverse_dynamics_is_mass_times_acceleration_plus_bias(name, seed):
    model = MODELS[name]
    q, v, a = state(model, seed)
    lhs = robodyn.mass_matrix(model, q) @ a + robodyn.bias_torques(model, q, v)
    tau = robodyn.inverse_dynamics(model, q, v, a)
    np.testing.assert_allclose(lhs, tau, rtol=0, atol=1e-9 * max(1.0, np.abs(tau).max()))
    # C qd is the velocity part of the bias
    np.testing.assert_allclose(robodyn.coriolis_matrix(model, q, v) @ v, robodyn.coriolis_torques(model, q, v),
                               rtol=0, atol=1e-9 * max(1.0, np.abs(tau).max()))


@given(names, seeds)
def test_mdot_minus_two_c_is_skew_symmetric(name, seed):
    model = MODELS[name]
    q, v, _ = state(model, seed)
    h = 1e-6
    Mdot = (robodyn.mass_matrix(model, robodyn.integrate(model, q, v, h))
            - robodyn.mass_matrix(model, robodyn.integrate(model, q, v, -h))) / (2 * h)
    N = Mdot - 2 * robodyn.coriolis_matrix(model, q, v)
    np.testing.assert_allclose(N, -N.T, rtol=0, atol=1e-6 * max(1.0, np.abs(Mdot).max()))


@given(names, seeds)
def test_regressor_times_parameters_is_the_torque(name, seed):
    model = MODELS[name]
    q, v, a = state(model, seed)
    Y = robodyn.joint_torque_regressor(model, q, v, a)  # default arguments on both sides
    tau = robodyn.inverse_dynamics(model, q, v, a)
    np.testing.assert_allclose(Y @ robodyn.regressor_parameters(model), tau, rtol=0,
                               atol=1e-9 * max(1.0, np.abs(tau).max()))
    Y = robodyn.joint_torque_regressor(model, q, v, a, armature=False)
    tau = robodyn.inverse_dynamics(model, q, v, a, friction=False, armature=False)
    np.testing.assert_allclose(Y @ model.inertial_parameters(), tau, rtol=0, atol=1e-9 * max(1.0, np.abs(tau).max()))


@given(names, seeds)
def test_energy_balance(name, seed):
    """d(T + V)/dt = qd . tau along a motion with acceleration qdd (no friction)."""
    model = MODELS[name]
    q, v, a = state(model, seed)
    tau = robodyn.inverse_dynamics(model, q, v, a)
    h = 1e-5

    def energy(t):
        qt = robodyn.integrate(model, q, v * t + 0.5 * a * t * t)
        vt = v + a * t
        if model.has_free_joint:  # a free joint's velocity is a body twist: move along a geodesic instead
            qt = robodyn.integrate(model, q, v * t)
            vt = v
        return robodyn.kinetic_energy(model, qt, vt) + robodyn.potential_energy(model, qt)

    if model.has_free_joint:
        tau = robodyn.inverse_dynamics(model, q, v, np.zeros(model.nv))
        a = np.zeros(model.nv)
    power = (energy(h) - energy(-h)) / (2 * h)
    np.testing.assert_allclose(power, v @ tau, rtol=1e-6, atol=1e-6)


@given(names, seeds)
def test_batches_and_threads_equal_single_samples(name, seed):
    model = MODELS[name]
    rng = np.random.default_rng(seed)
    Q, V, A = model.random_configuration(300, seed=rng), rng.normal(size=(300, model.nv)), rng.normal(size=(300, model.nv))
    tau = robodyn.inverse_dynamics(model, Q, V, A)
    qdd = robodyn.forward_dynamics(model, Q, V, tau)
    M = robodyn.mass_matrix(model, Q)
    # the single-sample kernels are compiled apart from the batch ones: equal up to rounding
    close = lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))  # noqa: E731
    for k in (0, 151, 299):
        close(tau[k], robodyn.inverse_dynamics(model, Q[k], V[k], A[k]))
        close(qdd[k], robodyn.forward_dynamics(model, Q[k], V[k], tau[k]))
        close(M[k], robodyn.mass_matrix(model, Q[k]))


# ------------------------------------------------------------------ joint terms


def test_friction_and_armature_enter_both_directions_consistently():
    model = robodyn.load("panda").with_joint_friction(viscous=np.linspace(0.1, 0.7, 7), coulomb=0.3).with_armature(0.05)
    q, v, a = state(model, 3)
    rigid = robodyn.inverse_dynamics(model, q, v, a, friction=False, armature=False)
    full = robodyn.inverse_dynamics(model, q, v, a, friction=True)
    np.testing.assert_allclose(full - rigid, model.viscous * v + 0.3 * np.sign(v) + 0.05 * a, atol=1e-12)
    np.testing.assert_allclose(robodyn.friction_torques(model, v), model.viscous * v + 0.3 * np.sign(v))
    np.testing.assert_allclose(robodyn.forward_dynamics(model, q, v, full, friction=True), a, atol=1e-9)
    # the default is the rigid body with its armature (friction opt-in), both ways
    default = robodyn.inverse_dynamics(model, q, v, a)
    np.testing.assert_allclose(default - rigid, 0.05 * a, atol=1e-12)
    np.testing.assert_allclose(robodyn.forward_dynamics(model, q, v, default), a, atol=1e-9)
    np.testing.assert_allclose(robodyn.forward_dynamics(model, q, v, rigid, friction=False, armature=False), a, atol=1e-9)
    M0, M1 = robodyn.mass_matrix(model, q, armature=False), robodyn.mass_matrix(model, q)
    np.testing.assert_allclose(M1 - M0, 0.05 * np.eye(7), atol=1e-14)


def test_regressor_with_friction_offset_and_armature_columns():
    model = robodyn.load("ur5").with_joint_friction(viscous=0.4, coulomb=1.2).with_armature(0.02)
    Q, V, A = model.random_configuration(4, seed=1), np.random.default_rng(2).normal(size=(4, 6)), np.ones((4, 6))
    opts = dict(friction=True, offset=True, armature=True)
    Y = robodyn.joint_torque_regressor(model, Q, V, A, **opts)
    names = robodyn.regressor_parameter_names(model, **opts)
    phi = robodyn.regressor_parameters(model, **opts)
    assert Y.shape == (4, 6, 60 + 4 * 6) and len(names) == len(phi) == Y.shape[2]
    assert names[:2] == ["shoulder_link.m", "shoulder_link.mcx"]
    assert names[60] == "shoulder_pan_joint.viscous" and names[-1] == "wrist_3_joint.armature"
    np.testing.assert_allclose(Y @ phi, robodyn.inverse_dynamics(model, Q, V, A, friction=True), atol=1e-10)
    offset = np.zeros_like(phi)
    offset[names.index("elbow_joint.offset")] = 0.7
    np.testing.assert_allclose(Y @ offset, np.where(np.arange(6) == 2, 0.7, 0.0)[None].repeat(4, 0))


# ------------------------------------------------------------------ bad input


def test_bad_inputs_name_the_problem():
    model = robodyn.load("panda")
    q, v = np.zeros(7), np.zeros(7)
    with pytest.raises(robodyn.DataError, match=r"v has shape \(6,\); expected \(7,\)"):
        robodyn.inverse_dynamics(model, q, np.zeros(6), v)
    with pytest.raises(robodyn.DataError, match=r"tau has shape \(3, 8\)"):
        robodyn.forward_dynamics(model, q, v, np.zeros((3, 8)))
    bad = np.zeros((5, 7))
    bad[3, 1] = np.inf
    with pytest.raises(robodyn.DataError, match=r"a is not finite in sample 3: coordinate 'panda_joint2' = inf"):
        robodyn.inverse_dynamics(model, np.zeros((5, 7)), np.zeros((5, 7)), bad)
    qn = q.copy()
    qn[4] = np.nan
    for fn in (lambda: robodyn.inverse_dynamics(model, qn, v, v), lambda: robodyn.mass_matrix(model, qn),
               lambda: robodyn.forward_dynamics(model, qn, v, v), lambda: robodyn.coriolis_matrix(model, qn, v),
               lambda: robodyn.joint_torque_regressor(model, qn, v, v)):
        with pytest.raises(robodyn.DataError, match=r"q is not finite: coordinate 'panda_joint5' = nan"):
            fn()
    with pytest.raises(robodyn.DataError, match=r"batch inputs have different lengths \(q: 4, v: 5, a: 4\)"):
        robodyn.inverse_dynamics(model, np.zeros((4, 7)), np.zeros((5, 7)), np.zeros((4, 7)))
    with pytest.raises(robodyn.DataError, match=r"f_ext has shape \(7, 3\); expected \(7, 6\) or \(N, 7, 6\)"):
        robodyn.inverse_dynamics(model, q, v, v, f_ext=np.zeros((7, 3)))
    f = np.zeros((7, 6))
    f[2, 5] = np.nan
    with pytest.raises(robodyn.DataError, match=r"f_ext is not finite: body 'panda_link3', component 5"):
        robodyn.forward_dynamics(model, q, v, v, f_ext=f)
    with pytest.raises(robodyn.DataError, match=r"q must be an array of numbers"):
        robodyn.mass_matrix(model, {"q": 1})


def test_one_sample_broadcasts_against_a_batch():
    model = robodyn.load("ur5")
    Q = model.random_configuration(5, seed=0)
    tau = robodyn.inverse_dynamics(model, Q, np.zeros(6), np.ones(6))
    assert tau.shape == (5, 6)
    np.testing.assert_allclose(tau[2], robodyn.inverse_dynamics(model, Q[2], np.zeros(6), np.ones(6)))
