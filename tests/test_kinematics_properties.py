"""Property tests: Jacobians are derivatives of frame poses (central finite differences)."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from oracle import random_tree_urdf

import robodyn
from robodyn.model.spatial import inverse_transform, se3_log

MODELS = {
    "panda": robodyn.load("panda"),
    "ur5": robodyn.load("ur5"),
    "puma560": robodyn.robots.puma560(),
    "floating_tree": robodyn.Model.from_urdf(random_tree_urdf(8, seed=3), floating_base=True),
}


def finite_difference_jacobian(model, q, frame, eps=1e-6):
    """Local-frame Jacobian from pose differences log(T(q - e)^-1 T(q + e)) / (2 eps)."""
    J = np.empty((6, model.nv))
    for k in range(model.nv):
        dv = np.zeros(model.nv)
        dv[k] = eps
        Tp = robodyn.frame_pose(model, robodyn.integrate(model, q, dv), frame)
        Tm = robodyn.frame_pose(model, robodyn.integrate(model, q, -dv), frame)
        J[:, k] = se3_log(inverse_transform(Tm) @ Tp) / (2 * eps)
    return J


@given(name=st.sampled_from(list(MODELS)), seed=st.integers(0, 2**31))
def test_local_jacobian_is_the_derivative_of_the_frame_pose(name, seed):
    model = MODELS[name]
    q = model.random_configuration(seed=seed)
    frame = model.frame_names[-1]
    J = robodyn.frame_jacobian(model, q, frame, "local")
    np.testing.assert_allclose(J, finite_difference_jacobian(model, q, frame), atol=1e-7)


@given(name=st.sampled_from(list(MODELS)), seed=st.integers(0, 2**31))
def test_references_are_consistent(name, seed):
    model = MODELS[name]
    q = model.random_configuration(seed=seed)
    frame = model.frame_names[-2]
    T = robodyn.frame_pose(model, q, frame)
    R, p = T[:3, :3], T[:3, 3]
    Jw, Jl, Ja = (robodyn.frame_jacobian(model, q, frame, r) for r in ("world", "local", "aligned"))
    np.testing.assert_allclose(Ja[3:], R @ Jl[3:], atol=1e-12)
    np.testing.assert_allclose(Ja[:3], R @ Jl[:3], atol=1e-12)
    np.testing.assert_allclose(Jw[:3], Ja[:3] + np.cross(p, Ja[3:], axis=0), atol=1e-12)


@given(seed=st.integers(0, 2**31))
def test_batch_equals_single_samples(seed):
    model = MODELS["floating_tree"]
    Q = model.random_configuration(300, seed=seed)  # large enough to run on threads
    J = robodyn.frame_jacobian(model, Q, model.frame_names[-1], "world")
    for k in (0, 149, 299):
        np.testing.assert_array_equal(J[k], robodyn.frame_jacobian(model, Q[k], model.frame_names[-1], "world"))


@given(seed=st.integers(0, 2**31))
def test_integrate_difference_round_trip(seed):
    model = MODELS["floating_tree"]
    rng = np.random.default_rng(seed)
    q0, q1 = model.random_configuration(seed=rng), model.random_configuration(seed=rng)
    v = robodyn.difference(model, q0, q1)
    np.testing.assert_allclose(robodyn.frame_pose(model, robodyn.integrate(model, q0, v), "base"),
                               robodyn.frame_pose(model, q1, "base"), atol=1e-10)
