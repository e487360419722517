"""Test helpers: independent model sources (URDF text written here) and Pinocchio oracles."""

from __future__ import annotations

import numpy as np

try:
    import pinocchio as pin
except ImportError:  # pragma: no cover - pin is a declared test dependency
    pin = None


def random_tree_urdf(n: int, seed: int, branching: int = 3, fixed_every: int = 4, shuffle: bool = True) -> str:
    """URDF text of a random branched tree with n moving joints and some fixed links.

    Written directly as XML (not with robodyn) so that it is an independent input: random
    joint origins (xyz, rpy), random unit axes, random physically valid inertials with rotated
    inertial frames, revolute and prismatic joints, fixed joints with massive child links, and
    joints listed in random order.
    """
    rng = np.random.default_rng(seed)
    links = ["base"]
    joints = []

    def inertial():
        m = rng.uniform(0.3, 3.0)
        p = np.sort(rng.uniform(0.01, 0.2, 3))
        p[2] = min(p[2], 0.99 * (p[0] + p[1]))
        xyz, rpy = rng.uniform(-0.2, 0.2, 3), rng.uniform(-np.pi, np.pi, 3)
        # a full (non-diagonal) tensor: rotate the principal moments by a random rotation
        A = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        I = A @ np.diag(p) @ A.T
        return (f'<inertial><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
                f'<mass value="{m}"/><inertia ixx="{I[0, 0]}" ixy="{I[0, 1]}" ixz="{I[0, 2]}" '
                f'iyy="{I[1, 1]}" iyz="{I[1, 2]}" izz="{I[2, 2]}"/></inertial>')

    link_xml = [f'<link name="base">{inertial()}</link>']  # carried by the world unless floating
    moving = 0
    k = 0
    while moving < n:
        k += 1
        parent = links[rng.integers(max(0, len(links) - branching - 1), len(links))]
        name = f"l{k}"
        fixed = fixed_every and k % fixed_every == 0
        jtype = "fixed" if fixed else ("prismatic" if rng.random() < 0.2 else "revolute")
        xyz, rpy = rng.uniform(-0.4, 0.4, 3), rng.uniform(-np.pi, np.pi, 3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        body = f'<joint name="j{k}" type="{jtype}"><parent link="{parent}"/><child link="{name}"/>'
        body += f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
        if jtype != "fixed":
            body += f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/><limit lower="-2" upper="2" effort="10" velocity="3"/>'
            moving += 1
        joints.append(body + "</joint>")
        link_xml.append(f'<link name="{name}">{inertial()}</link>')
        links.append(name)
    if shuffle:
        joints = [joints[i] for i in rng.permutation(len(joints))]
    return '<?xml version="1.0"?>\n<robot name="random_tree">\n' + "\n".join(link_xml + joints) + "\n</robot>\n"


def pin_model(urdf: str, floating_base: bool = False):
    """A Pinocchio model from URDF text or a path (pin parses it independently)."""
    root = pin.JointModelFreeFlyer() if floating_base else None
    if "<" in urdf:
        return pin.buildModelFromXML(urdf, root) if root is not None else pin.buildModelFromXML(urdf)
    return pin.buildModelFromUrdf(urdf, root) if root is not None else pin.buildModelFromUrdf(urdf)


def pin_velocity_permutation(model, pmodel) -> tuple[np.ndarray, np.ndarray]:
    """Index maps (q, v) from robodyn's coordinates to Pinocchio's, matched by joint name."""
    qmap, vmap = [], []
    for i, name in enumerate(model.joint_names):
        jid = pmodel.getJointId(name) if name != "root_joint" else 1
        j = pmodel.joints[jid]
        qmap.append(np.arange(j.idx_q, j.idx_q + j.nq))
        vmap.append(np.arange(j.idx_v, j.idx_v + j.nv))
    return np.concatenate(qmap), np.concatenate(vmap)


def close(actual, expected, rtol=1e-9):
    """actual == expected to rtol relative to the largest |expected| (at least 1)."""
    expected = np.asarray(expected)
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def states(model, n, seed):
    """n random (q, v, a) of `model`: configurations within limits, normal velocities and accelerations."""
    rng = np.random.default_rng(seed)
    return model.random_configuration(n, seed=seed), rng.normal(size=(n, model.nv)), rng.normal(size=(n, model.nv))
