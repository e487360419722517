"""Analytical derivatives: of inverse and forward dynamics, of a frame Jacobian, of one simulation step.

Oracles: Pinocchio's computeRNEADerivatives, computeABADerivatives and getFrameJacobianTimeVariation
(to 1e-8 relative to the size of the result) on the Panda, a branched tree (revolute and prismatic
joints, fixed links) and the same tree on a free joint, with external forces; central finite
differences through robodyn.integrate (the tangent convention of free joints) and through
robodyn.simulate (the stepping kernel itself); hypothesis properties; the iLQR example.
"""

import os
import sys

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracle import close as oracle_close
from oracle import states
from test_dynamics_pinocchio import Oracle

import robodyn
from robodyn import DataError, ModelError

PANDA = robodyn.load("panda")
FLOATING = Oracle("floating_tree").model
EXAMPLES = os.path.join(os.path.dirname(__file__), os.pardir, "examples")


def close(actual, expected, rtol=1e-8):
    oracle_close(actual, expected, rtol)


def central_difference(f, x, eps):
    """Columns (f(x + eps e_k) - f(x - eps e_k)) / 2 eps, stacked on the last axis."""
    cols = []
    for k in range(len(x)):
        d = np.zeros(len(x))
        d[k] = eps
        cols.append((f(x + d) - f(x - d)) / (2 * eps))
    return np.stack(cols, axis=-1)


# ------------------------------------------------------------------ Pinocchio
@pytest.fixture(scope="module", params=["panda", "random_tree", "floating_tree"])
def oracle(request):
    o = Oracle(request.param)
    if request.param != "floating_tree":  # a free joint has no armature
        arm = np.linspace(0.05, 0.3, o.model.nv)
        o.model = o.model.with_armature(arm)
        o.pmodel.armature = o.v(arm)
        o.pdata = o.pmodel.createData()
    return o


def pin_forces(o, F):
    fext = [pin.Force.Zero() for _ in range(o.pmodel.njoints)]
    for i, jid in enumerate(o.joint_ids):
        fext[jid] = o.force(i, F[i])
    return fext


def test_rnea_and_aba_derivatives_match_pinocchio(oracle):
    o = oracle
    m, pm, pd = o.model, o.pmodel, o.pdata
    Q, V, A = states(m, 4, 1)
    F = np.random.default_rng(2).normal(size=(4, m.nbodies, 6))
    dq, dv, M = robodyn.inverse_dynamics_derivatives(m, Q, V, A, F)
    tau = robodyn.inverse_dynamics(m, Q, V, A, F)
    fq, fv, Minv = robodyn.forward_dynamics_derivatives(m, Q, V, tau, F)
    assert dq.shape == dv.shape == M.shape == fq.shape == Minv.shape == (4, m.nv, m.nv)
    for k in range(len(Q)):
        q, v, a, fext = o.q(Q[k]), o.v(V[k]), o.v(A[k]), pin_forces(o, F[k])
        pdq, pdv, pM = pin.computeRNEADerivatives(pm, pd, q, v, a, fext)
        close(dq[k], o.back2(pdq))
        close(dv[k], o.back2(pdv))
        close(M[k], o.back2(np.triu(pM) + np.triu(pM, 1).T))
        pfq, pfv, pMinv = pin.computeABADerivatives(pm, pd, q, v, o.v(tau[k]), fext)
        close(fq[k], o.back2(pfq))
        close(fv[k], o.back2(pfv))
        close(Minv[k], o.back2(np.triu(pMinv) + np.triu(pMinv, 1).T))
    # one sample (the fast path where the model has one), and one set of forces for every sample
    for got, want in zip(robodyn.inverse_dynamics_derivatives(m, Q[1], V[1], A[1]),
                         robodyn.inverse_dynamics_derivatives(m, Q[:2], V[:2], A[:2]), strict=True):
        close(got, want[1], 1e-12)
    for got, want in zip(robodyn.forward_dynamics_derivatives(m, Q[:2], V[:2], tau[:2], F[0]),
                         robodyn.forward_dynamics_derivatives(m, Q[1], V[1], tau[1], F[0]), strict=True):
        close(got[1], want, 1e-12)


def test_batches_split_over_threads_agree_with_single_samples():
    Q, V, A = states(PANDA, 300, 3)  # above the threading threshold
    batch = robodyn.forward_dynamics_derivatives(PANDA, Q, V, A)
    for k in (0, 151, 299):
        for got, want in zip(robodyn.forward_dynamics_derivatives(PANDA, Q[k], V[k], A[k]), batch, strict=True):
            close(got, want[k], 1e-12)


# ------------------------------------------------------------------ finite differences: the tangent convention
def test_finite_differences_on_a_floating_base_with_external_forces():
    m = FLOATING
    Q, V, A = states(m, 1, 4)
    q, v, a = Q[0], V[0], A[0]
    F = np.random.default_rng(5).normal(size=(m.nbodies, 6))
    dq, dv, M = robodyn.inverse_dynamics_derivatives(m, q, v, a, F)
    tau = lambda q_, v_, a_: robodyn.inverse_dynamics(m, q_, v_, a_, F)  # noqa: E731
    tangent = np.zeros(m.nv)  # q moves as integrate(q, d): the free joint in its body frame
    close(dq, central_difference(lambda d: tau(robodyn.integrate(m, q, d), v, a), tangent, 1e-6), 1e-6)
    close(dv, central_difference(lambda x: tau(q, x, a), v, 1e-6), 1e-6)
    close(M, central_difference(lambda x: tau(q, v, x), a, 1e-6), 1e-6)
    t = tau(q, v, a)
    fq, fv, Minv = robodyn.forward_dynamics_derivatives(m, q, v, t, F)
    qdd = lambda q_, v_, t_: robodyn.forward_dynamics(m, q_, v_, t_, F)  # noqa: E731
    close(fq, central_difference(lambda d: qdd(robodyn.integrate(m, q, d), v, t), tangent, 1e-6), 1e-6)
    close(fv, central_difference(lambda x: qdd(q, x, t), v, 1e-6), 1e-6)
    close(Minv, central_difference(lambda x: qdd(q, v, x), t, 1e-6), 1e-6)


def test_joint_friction_enters_as_in_inverse_and_forward_dynamics():
    m = PANDA.with_joint_friction(viscous=np.linspace(0.5, 2.0, 7), coulomb=1.5).with_armature(0.1)
    Q, V, A = states(m, 1, 6)
    q, v, a = Q[0], V[0] + np.sign(V[0]), A[0]  # |v| > 1: away from Coulomb friction's jump
    dq, dv, M = robodyn.inverse_dynamics_derivatives(m, q, v, a, friction=True)
    tau = lambda q_, v_, a_: robodyn.inverse_dynamics(m, q_, v_, a_, friction=True)  # noqa: E731
    close(dq, central_difference(lambda x: tau(x, v, a), q, 1e-6), 1e-6)
    close(dv, central_difference(lambda x: tau(q, x, a), v, 1e-6), 1e-6)
    close(M, robodyn.mass_matrix(m, q), 1e-12)
    _, dv0, M0 = robodyn.inverse_dynamics_derivatives(m, q, v, a, armature=False)
    close(dv - dv0, np.diag(m.viscous), 1e-12)
    close(M - M0, np.diag(m.armature), 1e-12)
    t = tau(q, v, a)
    fq, fv, _ = robodyn.forward_dynamics_derivatives(m, q, v, t, friction=True)
    qdd = lambda q_, v_: robodyn.forward_dynamics(m, q_, v_, t, friction=True)  # noqa: E731
    close(fq, central_difference(lambda x: qdd(x, v), q, 1e-6), 1e-6)
    close(fv, central_difference(lambda x: qdd(q, x), v, 1e-6), 1e-6)


# ------------------------------------------------------------------ properties
MODELS = {"panda": PANDA, "ur5": robodyn.load("ur5"), "floating": FLOATING}
names, seeds = st.sampled_from(list(MODELS)), st.integers(0, 2**31)


@settings(max_examples=15)
@given(names, seeds)
def test_inverse_dynamics_derivative_structure(name, seed):
    """dtau/da = M (symmetric); tau is quadratic in v, so dtau/dv v = 2 C(q, v) v; at rest the
    gravity torques are the gradient of the potential, so dtau/dq is symmetric for a fixed base."""
    m = MODELS[name]
    Q, V, A = states(m, 1, seed)
    q, v, a = Q[0], V[0], A[0]
    dq, dv, M = robodyn.inverse_dynamics_derivatives(m, q, v, a)
    close(M, M.T, 1e-12)
    close(M, robodyn.mass_matrix(m, q), 1e-10)
    close(dv @ v, 2 * robodyn.coriolis_torques(m, q, v), 1e-10)
    dq_a = robodyn.inverse_dynamics_derivatives(m, q, v, 2 * a)[0]
    dq_0 = robodyn.inverse_dynamics_derivatives(m, q, v, np.zeros(m.nv))[0]
    close(dq_a - dq, dq - dq_0, 1e-9)  # linear in a
    if not m.has_free_joint:
        g_q = robodyn.inverse_dynamics_derivatives(m, q, np.zeros(m.nv), np.zeros(m.nv))[0]
        close(g_q, g_q.T, 1e-10)


@settings(max_examples=15)
@given(names, seeds)
def test_forward_dynamics_derivatives_are_those_of_inverse_dynamics(name, seed):
    """dqdd/dtau = M^-1, dqdd/dq = -M^-1 dtau/dq and dqdd/dv = -M^-1 dtau/dv at a = qdd."""
    m = MODELS[name]
    Q, V, T = states(m, 1, seed)
    q, v, tau = Q[0], V[0], 10 * T[0]
    fq, fv, Minv = robodyn.forward_dynamics_derivatives(m, q, v, tau)
    qdd = robodyn.forward_dynamics(m, q, v, tau)
    dq, dv, M = robodyn.inverse_dynamics_derivatives(m, q, v, qdd)
    close(Minv @ M, np.eye(m.nv), 1e-9)
    close(Minv, Minv.T, 1e-12)
    close(M @ fq, -dq, 1e-9)
    close(M @ fv, -dv, 1e-9)


# ------------------------------------------------------------------ bad input
def test_bad_input_is_named():
    q, v = PANDA.home_configuration(), np.zeros(7)
    with pytest.raises(DataError, match=r"v has shape \(6,\); expected \(7,\)"):
        robodyn.inverse_dynamics_derivatives(PANDA, q, v[:6], v)
    with pytest.raises(DataError, match=r"tau has shape \(3, 8\)"):
        robodyn.forward_dynamics_derivatives(PANDA, np.tile(q, (3, 1)), np.zeros((3, 7)), np.zeros((3, 8)))
    with pytest.raises(DataError, match=r"a is not finite: coordinate 'panda_joint3' = nan"):
        robodyn.inverse_dynamics_derivatives(PANDA, q, v, np.array([0, 0, np.nan, 0, 0, 0, 0.0]))
    with pytest.raises(DataError, match=r"f_ext has shape \(7, 3\)"):
        robodyn.forward_dynamics_derivatives(PANDA, q, v, v, np.zeros((7, 3)))
    with pytest.raises(DataError, match=r"batch inputs have different lengths"):
        robodyn.inverse_dynamics_derivatives(PANDA, np.tile(q, (4, 1)), np.zeros((5, 7)), v)
    qf = FLOATING.neutral_configuration()
    qf[3:7] = 0.0
    with pytest.raises(DataError, match="quaternion of free joint 'root_joint' is zero"):
        robodyn.forward_dynamics_derivatives(FLOATING, qf, np.zeros(FLOATING.nv), np.zeros(FLOATING.nv))
    with pytest.raises(ModelError, match="has no inertial parameters"):
        robodyn.inverse_dynamics_derivatives(robodyn.Model.from_dh([(0.1, 0.0, 0.0, 0.0)]), [0.0], [0.0], [0.0])
    with pytest.raises(DataError, match="reference must be"):
        robodyn.frame_jacobian_time_derivative(PANDA, q, v, "panda_hand_tcp", "body")
    with pytest.raises(DataError, match="integrator must be one of"):
        robodyn.step_derivatives(PANDA, q, v, v, 0.01, integrator="euler")
    with pytest.raises(DataError, match="dt must be positive"):
        robodyn.step(PANDA, q, v, v, 0.0)


# ------------------------------------------------------------------ frame Jacobian time derivative
REFERENCES = {"world": pin.WORLD, "local": pin.LOCAL, "aligned": pin.LOCAL_WORLD_ALIGNED}


@pytest.mark.parametrize("name", ["panda", "floating_tree"])
def test_frame_jacobian_time_derivative(name):
    o = Oracle(name)
    m, pm, pd = o.model, o.pmodel, o.pdata
    Q, V, A = states(m, 2, 7)
    frame = "panda_hand_tcp" if name == "panda" else m.frame_names[-1]
    fid = pm.getFrameId(frame)
    for ref, pref in REFERENCES.items():
        dJ = robodyn.frame_jacobian_time_derivative(m, Q, V, frame, ref)
        assert dJ.shape == (2, 6, m.nv)
        for k in range(2):
            pin.computeJointJacobiansTimeVariation(pm, pd, o.q(Q[k]), o.v(V[k]))
            pin.updateFramePlacements(pm, pd)
            close(dJ[k], pin.getFrameJacobianTimeVariation(pm, pd, fid, pref)[:, o.vmap])
        q, v, a = Q[0], V[0], A[0]
        def J(s, ref=ref, q=q, v=v):  # the Jacobian along the motion q(t) = integrate(q, t v)
            return robodyn.frame_jacobian(m, robodyn.integrate(m, q, s[0] * v), frame, ref)

        close(dJ[0], central_difference(J, np.zeros(1), 1e-6)[..., 0], 1e-7)
        if ref != "aligned":  # the spatial acceleration is J a + dJ/dt v
            acc = robodyn.frame_acceleration(m, q, v, a, frame, ref, classical=False)
            close(robodyn.frame_jacobian(m, q, frame, ref) @ a + dJ[0] @ v, acc, 1e-12)


# ------------------------------------------------------------------ one simulation step
def simulated_step(model, q, v, tau, dt, integrator, friction):
    traj = robodyn.simulate(model, lambda *_: tau, q, v, duration=dt, dt=dt, integrator=integrator,
                            position_limits="ignore", torque_limits=False, friction=friction)
    return traj.q[1], traj.v[1]


STEP_CASES = [("panda", "semi-implicit-euler", False), ("panda", "rk4", False), ("panda", "implicit-damping", True),
              ("floating", "semi-implicit-euler", False), ("floating", "rk4", False)]


@pytest.mark.parametrize("name, integrator, friction", STEP_CASES)
def test_step_derivatives_match_finite_differences_of_the_simulator(name, integrator, friction):
    m = MODELS[name].with_joint_friction(viscous=3.0) if name == "panda" else MODELS[name]
    Q, V, T = states(m, 1, 8)
    q, v, tau, dt, nv = Q[0], 2 * V[0], 5 * T[0], 0.01, m.nv
    q1, v1 = simulated_step(m, q, v, tau, dt, integrator, friction)
    mine = robodyn.step(m, q, v, tau, dt, integrator=integrator, friction=friction)
    np.testing.assert_array_equal(mine[0], q1)  # the simulator's own kernel
    np.testing.assert_array_equal(mine[1], v1)
    Fx, Fu = robodyn.step_derivatives(m, q, v, tau, dt, integrator=integrator, friction=friction)
    assert Fx.shape == (2 * nv, 2 * nv) and Fu.shape == (2 * nv, nv)

    def next_state(x):  # x = (dq, dv, dtau) about (q, v, tau): the next state's tangent about (q1, v1)
        qn, vn = simulated_step(m, robodyn.integrate(m, q, x[:nv]), v + x[nv : 2 * nv], tau + x[2 * nv :], dt,
                                integrator, friction)
        return np.concatenate([robodyn.difference(m, q1, qn), vn - v1])

    fd = central_difference(next_state, np.zeros(3 * nv), 1e-6)
    close(np.hstack([Fx, Fu]), fd, 1e-7)
    # a batch of steps is the same, sample by sample
    Fxb, Fub = robodyn.step_derivatives(m, np.stack([q, q1]), np.stack([v, v1]), np.stack([tau, tau]), dt,
                                        integrator=integrator, friction=friction)
    close(Fxb[0], Fx, 1e-13)
    close(Fub[0], Fu, 1e-13)


# ------------------------------------------------------------------ the iLQR example
def test_ilqr_example_reaches_the_target():
    sys.path.insert(0, EXAMPLES)
    try:
        import ilqr_panda
    finally:
        sys.path.remove(EXAMPLES)
    res = ilqr_panda.main(iterations=25, verbose=False)
    assert all(b < a for a, b in zip(res.costs, res.costs[1:], strict=False))
    assert res.costs[-1] < 1e-3 * res.costs[0]
    assert res.final_error < 5e-3  # rad
    assert np.abs(res.v[-1]).max() < 5e-2  # rad/s
    assert res.replay_error < 1e-9  # robodyn.simulate replays the plan
