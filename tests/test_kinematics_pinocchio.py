"""Forward kinematics and frame Jacobians against Pinocchio (independent URDF parser and algorithms)."""

import numpy as np
import pinocchio as pin
import pytest
from oracle import pin_model, pin_velocity_permutation, random_tree_urdf

import robodyn

REFERENCES = {"world": pin.WORLD, "local": pin.LOCAL, "aligned": pin.LOCAL_WORLD_ALIGNED}


def _cases():
    tree = random_tree_urdf(12, seed=7)
    return {
        "panda": (robodyn.load("panda"), robodyn.load("panda").source, False),
        "ur5": (robodyn.load("ur5"), robodyn.load("ur5").source, False),
        "random_tree": (robodyn.Model.from_urdf(tree), tree, False),
        "floating_tree": (robodyn.Model.from_urdf(tree, floating_base=True), tree, True),
        # the UR5 URDF's root is a massless "world" link fixed to base_link
        "floating_ur5": (robodyn.Model.from_urdf(robodyn.load("ur5").source, floating_base=True),
                         robodyn.load("ur5").source, True),
    }


CASES = _cases()


@pytest.fixture(params=list(CASES))
def case(request):
    model, urdf, floating = CASES[request.param]
    pmodel = pin_model(urdf, floating)
    qmap, vmap = pin_velocity_permutation(model, pmodel)
    return model, pmodel, qmap, vmap


def _pin_frame(model, pmodel, name):
    """Pinocchio's frame id of a robodyn frame (the added floating-base root is its universe)."""
    if name == model.root_name and not pmodel.existFrame(name):
        return pmodel.getFrameId("universe")
    return pmodel.getFrameId(name)


def _to_pin(x, index, size):
    out = np.zeros(size)
    out[index] = x
    return out


def test_frames_and_inertias_match(case):
    model, pmodel, _, _ = case
    assert model.nq == pmodel.nq and model.nv == pmodel.nv
    for i, name in enumerate(model.joint_names):
        jid = pmodel.getJointId(name) if name != "root_joint" else 1
        np.testing.assert_allclose(model.inertial[i], pmodel.inertias[jid].toDynamicParameters(), atol=1e-12)


def test_forward_kinematics_matches_pinocchio(case):
    model, pmodel, qmap, _ = case
    data = pmodel.createData()
    Q = model.random_configuration(20, seed=3)
    poses = robodyn.forward_kinematics(model, Q)
    for k, q in enumerate(Q):
        pin.framesForwardKinematics(pmodel, data, _to_pin(q, qmap, model.nq))
        for name in model.frame_names:
            expected = data.oMf[_pin_frame(model, pmodel, name)].homogeneous
            np.testing.assert_allclose(poses.frames[k, model.frame_id(name)], expected, atol=1e-10, err_msg=name)
            np.testing.assert_allclose(poses[name][k], expected, atol=1e-10)


@pytest.mark.parametrize("reference", list(REFERENCES))
def test_frame_jacobians_match_pinocchio(case, reference):
    model, pmodel, qmap, vmap = case
    data = pmodel.createData()
    Q = model.random_configuration(8, seed=4)
    for name in model.frame_names[1:]:
        J = robodyn.frame_jacobian(model, Q, name, reference)
        assert J.shape == (8, 6, model.nv)
        for k, q in enumerate(Q):
            Jp = pin.computeFrameJacobian(pmodel, data, _to_pin(q, qmap, model.nq), _pin_frame(model, pmodel, name),
                                          REFERENCES[reference])
            np.testing.assert_allclose(J[k], Jp[:, vmap], atol=1e-10, err_msg=f"{name} {reference}")


@pytest.mark.parametrize("reference", list(REFERENCES))
def test_frame_velocity_and_acceleration_match_pinocchio(case, reference):
    model, pmodel, qmap, vmap = case
    data = pmodel.createData()
    rng = np.random.default_rng(5)
    name = model.frame_names[-1]
    fid = pmodel.getFrameId(name)
    for q in model.random_configuration(5, seed=6):
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        pin.forwardKinematics(pmodel, data, _to_pin(q, qmap, model.nq), _to_pin(v, vmap, model.nv),
                              _to_pin(a, vmap, model.nv))
        pin.updateFramePlacements(pmodel, data)
        ref = REFERENCES[reference]
        np.testing.assert_allclose(robodyn.frame_velocity(model, q, v, name, reference),
                                   pin.getFrameVelocity(pmodel, data, fid, ref).vector, atol=1e-10)
        np.testing.assert_allclose(robodyn.frame_acceleration(model, q, v, a, name, reference, classical=False),
                                   pin.getFrameAcceleration(pmodel, data, fid, ref).vector, atol=1e-10)
        if reference != "world":
            np.testing.assert_allclose(robodyn.frame_acceleration(model, q, v, a, name, reference),
                                       pin.getFrameClassicalAcceleration(pmodel, data, fid, ref).vector, atol=1e-10)


def test_integrate_and_difference_match_pinocchio():
    model, urdf, _ = CASES["floating_tree"]
    pmodel = pin_model(urdf, True)
    qmap, vmap = pin_velocity_permutation(model, pmodel)
    rng = np.random.default_rng(8)
    Q0 = model.random_configuration(10, seed=9)
    V = rng.normal(size=(10, model.nv))
    Q1 = robodyn.integrate(model, Q0, V, 0.3)
    D = robodyn.difference(model, Q0, Q1)
    for k in range(10):
        q0p = _to_pin(Q0[k], qmap, model.nq)
        expected = pin.integrate(pmodel, q0p, _to_pin(V[k] * 0.3, vmap, model.nv))
        got = _to_pin(Q1[k], qmap, model.nq)
        # quaternions q and -q are the same rotation
        if np.dot(got[3:7], expected[3:7]) < 0:
            expected[3:7] *= -1
        np.testing.assert_allclose(got, expected, atol=1e-12)
        np.testing.assert_allclose(D[k], V[k] * 0.3, atol=1e-10)
        np.testing.assert_allclose(_to_pin(D[k], vmap, model.nv), pin.difference(pmodel, q0p, got), atol=1e-10)
