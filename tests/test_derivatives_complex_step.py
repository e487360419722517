"""Complex-step oracle for the analytical derivatives (inverse and forward dynamics, one Euler step).

Why this is an oracle: robodyn's kernels are compiled for float64 and cannot take complex numbers,
so the complex step runs through tests/reference_dynamics.py, a separate numpy RNEA written from the
model's description (joint placements, axes, inertias) with no code in common with the kernels.
That reference is first checked against robodyn.inverse_dynamics to 1e-12 on real inputs, so its
derivatives are those of the function robodyn computes. Its complex-step derivatives,
Im f(x + i h e_k) / h with h = 1e-30, involve no subtraction and are exact to rounding, so the
analytical derivatives are held to 1e-12 relative (they agree to about 1e-15), where central
differences stop near 1e-7.
Free joints are stepped in their body frame (q (+) i h delta), robodyn's tangent convention.
"""

import numpy as np
import pytest
from oracle import close, random_tree_urdf, states
from reference_dynamics import complex_step, forward_dynamics, inverse_dynamics, mass_matrix

import robodyn

MODELS = {"panda": lambda: robodyn.load("panda"),  # small branched trees (revolute, prismatic, fixed links)
          "tree": lambda: robodyn.Model.from_urdf(random_tree_urdf(7, 21)),
          "floating_tree": lambda: robodyn.Model.from_urdf(random_tree_urdf(5, 22), floating_base=True)}


@pytest.fixture(scope="module", params=list(MODELS))
def case(request):
    """(model, q, v, a, f_ext): armature on fixed bases, external forces on every body."""
    m = MODELS[request.param]()
    if not m.has_free_joint:
        m = m.with_armature(np.linspace(0.05, 0.3, m.nv))
    Q, V, A = states(m, 1, 11)
    F = np.random.default_rng(12).normal(size=(m.nbodies, 6))
    return m, Q[0], V[0], A[0], F


def test_reference_is_robodyns_inverse_dynamics(case):
    m, q, v, a, F = case
    close(inverse_dynamics(m, q, v, a, F), robodyn.inverse_dynamics(m, q, v, a, F), 1e-12)
    close(inverse_dynamics(m, q, v, a), robodyn.inverse_dynamics(m, q, v, a), 1e-12)


def test_inverse_dynamics_derivatives_match_the_complex_step(case):
    m, q, v, a, F = case
    dq, dv, M = robodyn.inverse_dynamics_derivatives(m, q, v, a, F)
    close(dq, complex_step(lambda d: inverse_dynamics(m, q, v, a, F, dq=d), m.nv), 1e-12)
    close(dv, complex_step(lambda d: inverse_dynamics(m, q, v + d, a, F), m.nv), 1e-12)
    close(M, complex_step(lambda d: inverse_dynamics(m, q, v, a + d, F), m.nv), 1e-12)


def test_forward_dynamics_derivatives_match_the_complex_step(case):
    m, q, v, a, F = case
    tau = robodyn.inverse_dynamics(m, q, v, a, F)
    fq, fv, Minv = robodyn.forward_dynamics_derivatives(m, q, v, tau, F)
    close(forward_dynamics(m, q, v, tau, F), robodyn.forward_dynamics(m, q, v, tau, F), 1e-11)
    close(fq, complex_step(lambda d: forward_dynamics(m, q, v, tau, F, dq=d), m.nv), 1e-12)
    M = mass_matrix(m, q)
    close(fv, complex_step(lambda d: forward_dynamics(m, q, v + d, tau, F, M=M), m.nv), 1e-12)
    close(Minv, complex_step(lambda d: forward_dynamics(m, q, v, tau + d, F, M=M), m.nv), 1e-12)


def test_euler_step_derivatives_match_the_complex_step():
    """A fixed base's semi-implicit Euler step, v+ = v + dt qdd, q+ = q + dt v+, through the reference."""
    m = robodyn.load("panda").with_armature(0.1)
    Q, V, T = states(m, 1, 13)
    q, v, tau, dt, nv = Q[0], V[0], 5 * T[0], 0.01, m.nv
    M0 = mass_matrix(m, q)

    def next_state(x):  # x = (dq, dv, dtau)
        M = mass_matrix(m, q, x[:nv]) if np.any(x[:nv]) else M0
        vn = v + x[nv : 2 * nv] + dt * forward_dynamics(m, q, v + x[nv : 2 * nv], tau + x[2 * nv :], dq=x[:nv], M=M)
        return np.concatenate([x[:nv] + dt * vn, vn])

    Fx, Fu = robodyn.step_derivatives(m, q, v, tau, dt)
    close(np.hstack([Fx, Fu]), complex_step(next_state, 3 * nv), 1e-12)
