"""The manipulator equations against Pinocchio: tau, qdd, M, C, g, Y, energies, external forces.

Pinocchio parses the same URDF independently (for generated models and the PUMA 560, the URDF
that robodyn writes). Agreement is asserted to 1e-9 relative to the size of the result.
"""

import numpy as np
import pinocchio as pin
import pytest
from oracle import close, pin_model, pin_velocity_permutation, random_tree_urdf, states

import robodyn
from robodyn.model.inertia import transform_parameters

TREE = random_tree_urdf(12, seed=11)
CASES = {
    "panda": lambda: (robodyn.load("panda"), robodyn.load("panda").source, False),
    "ur5": lambda: (robodyn.load("ur5"), robodyn.load("ur5").source, False),
    "random_tree": lambda: (robodyn.Model.from_urdf(TREE), TREE, False),
    "chain30": lambda: (robodyn.robots.chain(30), robodyn.robots.chain(30).to_urdf(), False),
    "floating_tree": lambda: (robodyn.Model.from_urdf(TREE, floating_base=True), TREE, True),
    "puma560_dh": lambda: (robodyn.robots.puma560(), robodyn.robots.puma560().to_urdf(), False),
}


class Oracle:
    """A robodyn model, its Pinocchio twin and the coordinate maps between them."""

    def __init__(self, name):
        self.model, urdf, floating = CASES[name]()
        self.pmodel = pin_model(urdf, floating)
        self.pdata = self.pmodel.createData()
        self.qmap, self.vmap = pin_velocity_permutation(self.model, self.pmodel)
        #: Pinocchio's joint id of each robodyn body (the floating base is joint 1)
        self.joint_ids = [self.pmodel.getJointId(j) if j != "root_joint" else 1 for j in self.model.joint_names]
        cols = []
        for jid in self.joint_ids:
            cols += list(range(10 * (jid - 1), 10 * jid))
        self.param_cols = np.array(cols)
        # robodyn's body frame is Pinocchio's joint frame times the body offset (standard DH):
        # parameters and forces given in the body frame map to the joint frame with it
        S = self.model.body_offsets
        self.offsets = S
        eye = np.eye(10)
        self.param_maps = [np.column_stack([transform_parameters(e, T[:3, :3], T[:3, 3]) for e in eye]) for T in S]

    def force(self, i, f):
        """A body-frame [force; moment] of body i as a Pinocchio (joint-frame) Force."""
        R, p = self.offsets[i][:3, :3], self.offsets[i][:3, 3]
        lin = R @ f[:3]
        return pin.Force(lin, R @ f[3:] + np.cross(p, lin))

    def regressor(self, Yp):
        Y = Yp[self.vmap][:, self.param_cols].copy()
        for i in range(self.model.nbodies):
            Y[:, 10 * i : 10 * i + 10] = Y[:, 10 * i : 10 * i + 10] @ self.param_maps[i]
        return Y

    def q(self, q):
        out = np.zeros(self.model.nq)
        out[self.qmap] = q
        return out

    def v(self, v):
        out = np.zeros(self.model.nv)
        out[self.vmap] = v
        return out

    def back(self, x):
        """A Pinocchio velocity-sized vector in robodyn's order."""
        return np.asarray(x)[self.vmap]

    def back2(self, X):
        return np.asarray(X)[np.ix_(self.vmap, self.vmap)]


@pytest.fixture(scope="module", params=list(CASES))
def oracle(request):
    return Oracle(request.param)




def test_inverse_dynamics(oracle):
    m, pm, pd = oracle.model, oracle.pmodel, oracle.pdata
    Q, V, A = states(m, 20, 1)
    tau_batch = robodyn.inverse_dynamics(m, Q, V, A, friction=False, armature=False)
    for k in range(len(Q)):
        expected = oracle.back(pin.rnea(pm, pd, oracle.q(Q[k]), oracle.v(V[k]), oracle.v(A[k])))
        close(tau_batch[k], expected)
        close(robodyn.inverse_dynamics(m, Q[k], V[k], A[k], friction=False, armature=False), expected)


def test_forward_dynamics(oracle):
    m, pm, pd = oracle.model, oracle.pmodel, oracle.pdata
    Q, V, T = states(m, 20, 2)
    T *= 10.0
    qdd_batch = robodyn.forward_dynamics(m, Q, V, T, friction=False, armature=False)
    for k in range(len(Q)):
        expected = oracle.back(pin.aba(pm, pd, oracle.q(Q[k]), oracle.v(V[k]), oracle.v(T[k])))
        close(qdd_batch[k], expected)
        close(robodyn.forward_dynamics(m, Q[k], V[k], T[k], friction=False, armature=False), expected)


def test_mass_gravity_coriolis(oracle):
    m, pm, pd = oracle.model, oracle.pmodel, oracle.pdata
    Q, V, _ = states(m, 10, 3)
    M, C, G = (robodyn.mass_matrix(m, Q, armature=False), robodyn.coriolis_matrix(m, Q, V),
               robodyn.gravity_torques(m, Q))
    for k in range(len(Q)):
        q, v = oracle.q(Q[k]), oracle.v(V[k])
        Mp = pin.crba(pm, pd, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        close(M[k], oracle.back2(Mp))
        close(robodyn.mass_matrix(m, Q[k], armature=False), oracle.back2(Mp))
        close(C[k], oracle.back2(pin.computeCoriolisMatrix(pm, pd, q, v)))
        close(robodyn.coriolis_matrix(m, Q[k], V[k]), oracle.back2(pin.computeCoriolisMatrix(pm, pd, q, v)))
        close(G[k], oracle.back(pin.computeGeneralizedGravity(pm, pd, q)))
        close(robodyn.bias_torques(m, Q[k], V[k]), oracle.back(pin.nonLinearEffects(pm, pd, q, v)))


def test_regressor(oracle):
    m, pm, pd = oracle.model, oracle.pmodel, oracle.pdata
    Q, V, A = states(m, 6, 4)
    Y = robodyn.joint_torque_regressor(m, Q, V, A, armature=False)  # Pinocchio's: 10 columns per body
    assert Y.shape == (6, m.nv, 10 * m.nbodies)
    for k in range(len(Q)):
        Yp = pin.computeJointTorqueRegressor(pm, pd, oracle.q(Q[k]), oracle.v(V[k]), oracle.v(A[k]))
        close(Y[k], oracle.regressor(Yp))


def test_energies(oracle):
    m, pm, pd = oracle.model, oracle.pmodel, oracle.pdata
    Q, V, _ = states(m, 5, 5)
    T, U = robodyn.kinetic_energy(m, Q, V, armature=False), robodyn.potential_energy(m, Q)
    for k in range(len(Q)):
        q, v = oracle.q(Q[k]), oracle.v(V[k])
        close(T[k], pin.computeKineticEnergy(pm, pd, q, v))
        close(U[k], pin.computePotentialEnergy(pm, pd, q))


def test_external_forces(oracle):
    m, pm, pd = oracle.model, oracle.pmodel, oracle.pdata
    Q, V, A = states(m, 4, 6)
    F = np.random.default_rng(7).normal(size=(4, m.nbodies, 6))
    tau = robodyn.inverse_dynamics(m, Q, V, A, F, friction=False, armature=False)
    qdd = robodyn.forward_dynamics(m, Q, V, tau, F, friction=False, armature=False)
    for k in range(len(Q)):
        fext = [pin.Force.Zero() for _ in range(pm.njoints)]
        for i, jid in enumerate(oracle.joint_ids):
            fext[jid] = oracle.force(i, F[k, i])
        q, v, a = oracle.q(Q[k]), oracle.v(V[k]), oracle.v(A[k])
        close(tau[k], oracle.back(pin.rnea(pm, pd, q, v, a, fext)))
        close(qdd[k], A[k])
        close(oracle.back(pin.aba(pm, pd, q, v, oracle.v(tau[k]), fext)), A[k])
    # one set of forces for every sample
    close(robodyn.inverse_dynamics(m, Q, V, A, F[0], friction=False, armature=False)[1],
          robodyn.inverse_dynamics(m, Q[1], V[1], A[1], F[0], friction=False, armature=False))


def test_armature_matches_pinocchio():
    o = Oracle("ur5")
    arm = np.linspace(0.1, 0.6, 6)
    model = o.model.with_armature(arm)
    o.pmodel.armature = arm
    pd = o.pmodel.createData()
    Q, V, A = states(model, 5, 8)
    for k in range(5):
        q, v, a = o.q(Q[k]), o.v(V[k]), o.v(A[k])
        close(robodyn.inverse_dynamics(model, Q[k], V[k], A[k], friction=False), o.back(pin.rnea(o.pmodel, pd, q, v, a)))
        tau = robodyn.inverse_dynamics(model, Q[k], V[k], A[k], friction=False)
        close(robodyn.forward_dynamics(model, Q[k], V[k], tau, friction=False), A[k])
        Mp = pin.crba(o.pmodel, pd, q)
        close(robodyn.mass_matrix(model, Q[k]), o.back2(np.triu(Mp) + np.triu(Mp, 1).T))


def test_default_arguments_agree_with_pinocchio_and_each_other():
    """One convention: rigid body plus armature by default (Pinocchio's rnea and aba), the joint
    friction opt-in; the regressor's default columns reproduce inverse_dynamics' defaults."""
    o = Oracle("ur5")
    arm = np.linspace(0.1, 0.6, 6)
    model = o.model.with_armature(arm).with_joint_friction(viscous=0.7, coulomb=1.5)
    o.pmodel.armature = arm
    pd = o.pmodel.createData()
    Q, V, A = states(model, 4, 9)
    tau = robodyn.inverse_dynamics(model, Q, V, A)
    Y = robodyn.joint_torque_regressor(model, Q, V, A)
    close(np.einsum("nij,j->ni", Y, robodyn.regressor_parameters(model)), tau)
    assert len(robodyn.regressor_parameter_names(model)) == Y.shape[-1]
    close(robodyn.forward_dynamics(model, Q, V, tau), A)
    for k in range(len(Q)):
        q, v, a = o.q(Q[k]), o.v(V[k]), o.v(A[k])
        close(tau[k], o.back(pin.rnea(o.pmodel, pd, q, v, a)))
        close(robodyn.forward_dynamics(model, Q[k], V[k], tau[k]), o.back(pin.aba(o.pmodel, pd, q, v, o.v(tau[k]))))
    # friction is opt-in, and the same in every function
    with_friction = robodyn.inverse_dynamics(model, Q, V, A, friction=True)
    close(with_friction - tau, robodyn.friction_torques(model, V))
    close(robodyn.forward_dynamics(model, Q, V, with_friction, friction=True), A)
    Yf = robodyn.joint_torque_regressor(model, Q, V, A, friction=True)
    close(np.einsum("nij,j->ni", Yf, robodyn.regressor_parameters(model, friction=True)), with_friction)
