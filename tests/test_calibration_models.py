"""Calibration error models against robodyn's own kinematics: the factor chain, its analytic
Jacobian, the corrected Model (and its URDF), DH detection and Hayati's parameter."""

import numpy as np
import pytest

import robodyn
from robodyn.calibration import error_model
from robodyn.calibration.identifiability import dependent_columns, identification_jacobian
from robodyn.errors import ModelError
from robodyn.model.spatial import se3_exp, so3_log

# The UR5 as its published standard DH table (joints 2, 3, 4 parallel)
UR5_DH = [dict(a=0.0, alpha=np.pi / 2, d=0.089159, theta=0.0), dict(a=-0.425, alpha=0.0, d=0.0, theta=0.0),
          dict(a=-0.39225, alpha=0.0, d=0.0, theta=0.0), dict(a=0.0, alpha=np.pi / 2, d=0.10915, theta=0.0),
          dict(a=0.0, alpha=-np.pi / 2, d=0.09465, theta=0.0), dict(a=0.0, alpha=0.0, d=0.0823, theta=0.0)]


def ur5_dh():
    return robodyn.Model.from_dh([dict(r, lower=-2 * np.pi, upper=2 * np.pi) for r in UR5_DH], name="ur5_dh")


def models():
    return {"panda": robodyn.load("panda"), "ur5": robodyn.load("ur5"), "puma560": robodyn.load("puma560"),
            "puma560_modified": robodyn.robots.puma560("modified"), "ur5_dh": ur5_dh()}


CASES = [("panda", "joint"), ("ur5", "joint"), ("puma560", "dh"), ("puma560", "joint"),
         ("puma560_modified", "dh"), ("ur5_dh", "dh"), ("panda", "dh")]


@pytest.fixture(scope="module")
def all_models():
    return models()


@pytest.mark.parametrize("robot,kind", CASES)
@pytest.mark.parametrize("measure", ["position", "pose"])
def test_chain_matches_frame_pose_of_the_corrected_model(all_models, robot, kind, measure):
    model = all_models[robot]
    rng = np.random.default_rng(1)
    em = error_model(model, measure=measure, kind=kind, base_reference=se3_exp(rng.normal(size=6)),
                     tool_reference=se3_exp(0.1 * rng.normal(size=6)))
    p = 5e-3 * rng.normal(size=em.n)
    Q = model.random_configuration(20, rng)
    k = em.apply(p)
    # oracle: robodyn's compiled kinematics of the corrected Model, with the base and tool
    direct = k.base @ robodyn.frame_pose(k.model, Q, em.frame) @ k.tool
    assert np.abs(em.predict(p, Q) - direct).max() < 1e-12
    # the model is a new immutable Model with the same names
    assert k.model.joint_names == model.joint_names and k.model.frame_names == model.frame_names


@pytest.mark.parametrize("robot,kind", CASES)
def test_analytic_jacobian_matches_central_differences(all_models, robot, kind):
    model = all_models[robot]
    rng = np.random.default_rng(2)
    em = error_model(model, measure="pose", kind=kind, tool_reference=[0.05, 0.03, 0.1])
    p = 2e-3 * rng.normal(size=em.n)
    Q = model.random_configuration(10, rng)
    _, dx, dphi = em.jacobian(p, Q)
    h = 1e-6
    for j in range(em.n):
        e = np.zeros(em.n)
        e[j] = h
        Tp, Tm = em.apply(p + e).poses(Q), em.apply(p - e).poses(Q)  # through frame_pose
        fd_x = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
        fd_phi = so3_log(Tp[:, :3, :3] @ np.swapaxes(Tm[:, :3, :3], 1, 2)) / (2 * h)
        assert np.abs(fd_x - dx[:, :, j]).max() < 1e-8, em.names[j]
        assert np.abs(fd_phi - dphi[:, :, j]).max() < 1e-8, em.names[j]


def test_joint_offsets_are_folded_into_the_joint_origins():
    model = robodyn.load("ur5")
    em = error_model(model, measure="pose", kind="joint")
    p = em.vector({"elbow_joint.offset": 0.01})
    corrected = em.apply(p).model
    q = model.random_configuration(5, np.random.default_rng(3))
    q_shifted = q.copy()
    q_shifted[:, 2] += 0.01  # the nominal robot with the reading shifted by the offset
    assert np.allclose(robodyn.frame_pose(corrected, q, "tool0"), robodyn.frame_pose(model, q_shifted, "tool0"),
                       atol=1e-13)
    i = model.joint_id("elbow_joint")
    R = robodyn.model.spatial.axis_angle_to_matrix(model.joint_axes[i], 0.01)
    assert np.allclose(corrected.joint_placements[i][:3, :3], model.joint_placements[i][:3, :3] @ R)


@pytest.mark.parametrize("robot", ["panda", "puma560"])
def test_calibrated_urdf_reads_back_with_the_same_kinematics(all_models, robot, tmp_path):
    model = all_models[robot]
    em = error_model(model, measure="pose")
    p = 2e-3 * np.random.default_rng(4).normal(size=em.n)
    corrected = em.apply(p).model
    path = tmp_path / "model.urdf"
    corrected.to_urdf(path)
    back = robodyn.load(str(path), check_inertia=False)
    assert back.joint_names == model.joint_names
    Q = model.random_configuration(20, np.random.default_rng(5))
    assert np.abs(robodyn.frame_pose(back, Q, em.frame) - robodyn.frame_pose(corrected, Q, em.frame)).max() < 1e-12


def test_dh_detection_and_hayati_parameters(all_models):
    em = error_model(all_models["puma560"], measure="pose")
    assert em.kind == "dh" and em.dh[0] == "standard"
    assert [r.joint for r in em.dh[1] if r.parallel] == ["joint2"]  # alpha_2 = 0: axes 2 and 3 parallel
    assert "joint2.beta" in em.names and "joint3.beta" not in em.names
    d2 = em.parameters[em.index("joint2.d")]
    assert not d2.free and "Hayati" in d2.note and "joint2 and joint3" in d2.note
    em = error_model(all_models["ur5_dh"], measure="pose")
    assert [r.joint for r in em.dh[1] if r.parallel] == ["joint2", "joint3"]
    em = error_model(all_models["puma560_modified"], measure="pose", kind="dh")
    assert em.dh[0] == "modified" and [r.joint for r in em.dh[1] if r.parallel] == ["joint3"]
    # URDF robots get the joint model by default; the UR5's y axes have no DH structure
    assert error_model(all_models["ur5"]).kind == "joint"
    with pytest.raises(ModelError, match="shoulder_lift_joint"):
        error_model(all_models["ur5"], kind="dh")


@pytest.mark.parametrize("robot", ["ur5_dh", "puma560", "puma560_modified"])
@pytest.mark.parametrize("measure", ["position", "pose"])
def test_hayati_beta_makes_the_dh_model_complete(all_models, robot, measure):
    """With beta the DH model identifies as much as the general 6-parameter model (4n + 6 for pose,
    4n + 3 for position: Everett, Driels and Mooring); plain DH (d instead of beta) loses one
    parameter per parallel pair, the tilt it cannot represent."""
    model = all_models[robot]
    Q = model.random_configuration(60, np.random.default_rng(6))

    def rank(kind, fixed=(), free=()):
        em = error_model(model, measure=measure, kind=kind, tool_reference=[0.05, 0.03, 0.1])
        J = identification_jacobian(em, np.zeros(em.n), Q)[:, em.free_mask(fixed, free)]
        return len(dependent_columns(J)[0]), em

    minimal = 4 * model.nq + (6 if measure == "pose" else 3)
    r_joint, _ = rank("joint")
    r_hayati, em = rank("dh")
    n_parallel = sum(r.parallel for r in em.dh[1])
    r_plain, _ = rank("dh", fixed=("*.beta",), free=("*.d",))
    assert r_joint == r_hayati == minimal
    assert r_plain == minimal - n_parallel


def test_parameter_names_and_patterns(all_models):
    em = error_model(all_models["panda"], measure="position")
    assert em.names[:9] == ("base.tx", "base.ty", "base.tz", "base.rx", "base.ry", "base.rz", "tool.x", "tool.y", "tool.z")
    assert "panda_joint2.offset" in em.names and "tool.rx" not in em.names
    assert len(em.select("*.offset")) == 7
    mask = em.free_mask(fixed=("tool.*",))
    assert not mask[em.index("tool.x")] and mask[em.index("base.tx")]
    with pytest.raises(ModelError, match="panda_joint2.offset"):
        em.index("panda_joint2.ofset")
    with pytest.raises(ModelError, match="frame"):
        error_model(all_models["panda"], frame="panda_link0")  # fixed to the world
