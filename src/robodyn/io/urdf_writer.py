"""Write a Model as URDF: bodies as links with their inertials, joints, frames as fixed links.

A body offset (standard DH) becomes an intermediate link ``<body>_joint`` between the joint and
the body. Armature is not part of URDF and is not written.
"""

from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr

import numpy as np

from .._files import atomic_write_text
from ..model.inertia import mass_com_inertia
from ..model.joints import FREE
from ..model.model import Model
from ..model.spatial import matrix_to_rpy

BIG = np.finfo(float).max  # stands for an infinite joint limit


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _origin(T: np.ndarray) -> str:
    return f'<origin xyz="{_vec(T[:3, 3])}" rpy="{_vec(matrix_to_rpy(T[:3, :3]))}"/>'


def _inertial(phi: np.ndarray) -> str:
    m, c, I = mass_com_inertia(phi)
    return (f'<inertial><origin xyz="{_vec(c)}" rpy="0 0 0"/><mass value="{_num(m)}"/>'
            f'<inertia ixx="{_num(I[0, 0])}" ixy="{_num(I[0, 1])}" ixz="{_num(I[0, 2])}" '
            f'iyy="{_num(I[1, 1])}" iyz="{_num(I[1, 2])}" izz="{_num(I[2, 2])}"/></inertial>')


def _geometry(g) -> str:
    if g.kind == "box":
        shape = f'<box size="{_vec(g.size)}"/>'
    elif g.kind == "sphere":
        shape = f'<sphere radius="{_num(g.size[0])}"/>'
    elif g.kind in ("cylinder", "capsule"):
        shape = f'<{g.kind} radius="{_num(g.size[0])}" length="{_num(g.size[1])}"/>'
    else:
        shape = f'<mesh filename={quoteattr(g.filename or "")} scale="{_vec(g.size)}"/>'
    return f'<collision name={quoteattr(g.name)}>{_origin(g.placement)}<geometry>{shape}</geometry></collision>'


def urdf_text(model: Model) -> str:
    """URDF XML of `model` (numbers written with full precision)."""
    links: dict[str, list[str]] = {model.root_name: []}
    joints: list[str] = []
    geoms: dict[int, list[str]] = {}
    for g in model.geometries:
        geoms.setdefault(g.body, []).append(_geometry(g))
    links[model.root_name] += geoms.get(-1, [])

    def link_of(body: int) -> str:
        return model.body_names[body] if body >= 0 else model.root_name

    for i, name in enumerate(model.body_names):
        links[name] = [_inertial(model.inertial[i])] + geoms.get(i, [])
        jtype = model.joint_types[i]
        iq, iv = model.q_index[i], model.v_index[i]
        child = name
        offset = model.body_offsets[i]
        has_offset = not np.array_equal(offset, np.eye(4))
        if has_offset:
            child = f"{name}_joint"
            links[child] = []
        if model.joint_codes[i] == FREE:
            body = f'<joint name={quoteattr(model.joint_names[i])} type="floating">'
        else:
            lo, hi = model.lower[iq], model.upper[iq]
            kind = jtype
            if jtype in ("revolute", "continuous"):
                kind = "revolute" if np.isfinite(lo) or np.isfinite(hi) else "continuous"
            body = f'<joint name={quoteattr(model.joint_names[i])} type="{kind}">'
            body += f'<axis xyz="{_vec(model.joint_axes[i])}"/>'
            # URDF requires effort and velocity in <limit>; 0 stands for "not given" (read back as unlimited).
            # Bounds are always written (a missing one means 0); an infinite side as the largest float.
            limit = [f'{key}="{_num(val) if np.isfinite(val) else "0"}"'
                     for key, val in (("effort", model.effort_limit[iv]), ("velocity", model.velocity_limit[iv]))]
            if kind != "continuous":
                limit += [f'lower="{_num(max(lo, -BIG))}"', f'upper="{_num(min(hi, BIG))}"']
            body += "<limit " + " ".join(limit) + "/>"
            if model.viscous[iv] or model.coulomb[iv]:
                body += f'<dynamics damping="{_num(model.viscous[iv])}" friction="{_num(model.coulomb[iv])}"/>'
        body += f'<parent link={quoteattr(link_of(model.parents[i]))}/><child link={quoteattr(child)}/>'
        body += _origin(model.joint_placements[i]) + "</joint>"
        joints.append(body)
        if has_offset:
            joints.append(f'<joint name={quoteattr(name + "_offset")} type="fixed"><parent link={quoteattr(child)}/>'
                          f'<child link={quoteattr(name)}/>{_origin(offset)}</joint>')
    for k, fname in enumerate(model.frame_names):
        if fname in links:
            continue
        parent = link_of(model.frame_bodies[k])
        links[fname] = []
        joints.append(f'<joint name={quoteattr(fname + "_fixed")} type="fixed"><parent link={quoteattr(parent)}/>'
                      f'<child link={quoteattr(fname)}/>{_origin(model.frame_placements[k])}</joint>')
    out = ['<?xml version="1.0"?>', f"<robot name={quoteattr(model.name)}>"]
    out += [f"  <link name={quoteattr(n)}>{''.join(parts)}</link>" for n, parts in links.items()]
    out += [f"  {j}" for j in joints]
    out.append("</robot>")
    return "\n".join(out) + "\n"


def write_urdf(model: Model, path: str | os.PathLike | None = None) -> str:
    """URDF text of `model`; written atomically to `path` when given."""
    text = urdf_text(model)
    if path is not None:
        atomic_write_text(path, text)
    return text
