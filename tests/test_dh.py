"""Denavit-Hartenberg loaders against transforms multiplied out here, and the two conventions
against each other on the PUMA 560."""

import numpy as np
import pytest

import robodyn
from robodyn.robots import puma560, puma560_data


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _tr(x, z):
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def reference_standard(rows, q):
    """Textbook product of A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha), written independently."""
    T, frames = np.eye(4), []
    for (a, alpha, d, theta, kind), qi in zip(rows, q, strict=True):
        theta, d = (theta + qi, d) if kind == "revolute" else (theta, d + qi)
        T = T @ _rz(theta) @ _tr(0, d) @ _tr(a, 0) @ _rx(alpha)
        frames.append(T)
    return frames


def reference_modified(rows, q):
    T, frames = np.eye(4), []
    for (a, alpha, d, theta, kind), qi in zip(rows, q, strict=True):
        theta, d = (theta + qi, d) if kind == "revolute" else (theta, d + qi)
        T = T @ _rx(alpha) @ _tr(a, 0) @ _rz(theta) @ _tr(0, d)
        frames.append(T)
    return frames


STANFORD = [  # Stanford arm (Spong, Hutchinson, Vidyasagar), joint 3 prismatic
    (0.0, -np.pi / 2, 0.412, 0.0, "revolute"),
    (0.0, np.pi / 2, 0.154, 0.0, "revolute"),
    (0.0, 0.0, 0.3, -np.pi / 2, "prismatic"),
    (0.0, -np.pi / 2, 0.0, 0.0, "revolute"),
    (0.0, np.pi / 2, 0.0, 0.1, "revolute"),
    (0.05, 0.0, 0.263, 0.0, "revolute"),
]


@pytest.mark.parametrize("convention,reference", [("standard", reference_standard), ("modified", reference_modified)])
def test_link_frames_match_the_textbook_product(convention, reference):
    model = robodyn.Model.from_dh([list(r) for r in STANFORD], convention=convention)
    assert model.joint_types[2] == "prismatic"
    rng = np.random.default_rng(0)
    for q in rng.uniform(-1.5, 1.5, (10, 6)):
        poses = robodyn.forward_kinematics(model, q)
        for k, expected in enumerate(reference(STANFORD, q), start=1):
            np.testing.assert_allclose(poses[f"link{k}"], expected, atol=1e-12)
            # body k's frame is link frame k
            np.testing.assert_allclose(poses.body(k - 1), expected, atol=1e-12)


def test_base_and_tool_transforms():
    base, tool = _rz(0.3) @ _tr(0.5, 0.2), _tr(0.0, 0.1) @ _rx(0.2)
    model = robodyn.Model.from_dh([list(r) for r in STANFORD], base=base, tool=tool)
    q = np.linspace(-0.5, 0.5, 6)
    expected = base @ reference_standard(STANFORD, q)[-1] @ tool
    np.testing.assert_allclose(robodyn.frame_pose(model, q, "tool"), expected, atol=1e-12)
    np.testing.assert_allclose(robodyn.frame_pose(model, q, "link0"), base, atol=1e-14)


def test_puma_standard_and_modified_give_the_same_end_effector_pose():
    std, mod = puma560("standard"), puma560("modified")
    rows = puma560_data()["standard_dh"]
    for q in std.random_configuration(50, seed=1):
        Ts, Tm = robodyn.forward_kinematics(std, q), robodyn.forward_kinematics(mod, q)
        np.testing.assert_allclose(Ts["tool"], Tm["tool"], atol=1e-12)
        for k, r in enumerate(rows, start=1):
            # standard frame k = modified frame k * Tx(a_k) Rx(alpha_k)
            np.testing.assert_allclose(Ts[f"link{k}"], Tm[f"link{k}"] @ _tr(r["a"], 0) @ _rx(r["alpha"]), atol=1e-12)


def test_puma_table_values_and_parameters_about_the_link_frame():
    model = puma560()
    data = puma560_data()
    phi = model.inertial_parameters().reshape(6, 10)
    np.testing.assert_allclose(phi[:, 0], data["mass"])
    # first moments are m * r with r in the standard link frame
    np.testing.assert_allclose(phi[:, 1:4], np.array(data["mass"])[:, None] * np.array(data["com"]))
    # link 1: no mass, inertia 0.35 about its y axis (the joint 1 axis), as published
    assert phi[0, 0] == 0.0 and phi[0, 6] == pytest.approx(0.35)
    assert any("link1" in p for p in model.validate())
    assert model.nq == 6 and model.total_mass == pytest.approx(sum(data["mass"]))


def test_dh_inertial_parameters_are_about_the_link_frame():
    # one standard-DH link with a = 0.5: frame 1 sits at the tip; a point mass at the frame 1
    # origin is at the tip, so its world position follows the tip frame
    phi = np.array([2.0, 0, 0, 0, 0, 0, 0, 0, 0, 0])
    model = robodyn.Model.from_dh([(0.5, 0.0, 0.0, 0.0)], inertial_parameters=phi, check_inertia=False)
    np.testing.assert_allclose(model.inertial_parameters(), phi)
    T = robodyn.frame_pose(model, [0.7], "link1")
    np.testing.assert_allclose(T[:3, 3], [0.5 * np.cos(0.7), 0.5 * np.sin(0.7), 0.0], atol=1e-15)


def test_planar2_forward_kinematics_and_jacobian_closed_form():
    l1, l2 = 0.7, 0.4
    model = robodyn.robots.planar2(l1=l1, l2=l2)
    for q1, q2 in np.random.default_rng(2).uniform(-3, 3, (20, 2)):
        T = robodyn.frame_pose(model, [q1, q2], "tool")
        np.testing.assert_allclose(T[:3, 3], [l1 * np.cos(q1) + l2 * np.cos(q1 + q2),
                                              l1 * np.sin(q1) + l2 * np.sin(q1 + q2), 0.0], atol=1e-14)
        J = robodyn.frame_jacobian(model, [q1, q2], "tool", "aligned")
        s1, s12, c1, c12 = np.sin(q1), np.sin(q1 + q2), np.cos(q1), np.cos(q1 + q2)
        expected = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12], [0, 0],
                             [0, 0], [0, 0], [1, 1]])
        np.testing.assert_allclose(J, expected, atol=1e-14)
