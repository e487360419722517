"""Write a Model as MJCF (MuJoCo XML): nested bodies, inertials, joints, geoms, sites, excludes, keyframes.

    text = model.to_mjcf("scene.xml")          # or robodyn.io.mjcf_writer.write_mjcf(model)
    m = mujoco.MjModel.from_xml_string(text)
    d.qpos[:] = mujoco_qpos(model, q)          # the written file's qpos of a robodyn configuration

Mapping (the inverse of robodyn.io.mjcf's loader)
    * Each robodyn body is an MJCF body whose frame is the robodyn body frame at q = 0, nested as
      in the tree, with pos and quat (w, x, y, z) in its parent's frame. The joint sits in that
      frame: hinge (revolute, continuous) or slide (prismatic) with the ``pos`` and ``axis`` that
      reproduce joint_placement @ motion(q) @ body_offset exactly, ``ref`` 0, so MuJoCo's qpos
      is robodyn's q. Free joints: the body at its initial configuration's pose (MuJoCo's
      qpos0); MuJoCo's free qpos is (x, y, z, qw, qx, qy, qz), robodyn's (x, y, z, qx, qy, qz, qw).
    * A massless body without geometry or frames and with exactly one child is merged into that
      child as one MJCF body with several joints (what the loader makes of multi-joint bodies:
      ``<body>__<joint>`` bodies). Any other moving body MuJoCo would refuse (mass or a principal
      inertia below mjMINVAL, 1e-15) is an MJCFError unless ``min_mass`` / ``min_inertia`` raise it.
    * ``<inertial>``: mass, centre of mass, and the inertia about it as ``diaginertia`` with the
      principal axes as ``quat`` (its eigen-decomposition; no quat when already diagonal).
      ``<compiler angle="radian" inertiafromgeom="false" autolimits="true"/>``: geoms carry no mass.
    * Joint limits: ``range`` with ``limited="true"`` when a bound is finite (an infinite other
      side written as +-1e300); damping = viscous, frictionloss = coulomb, armature = armature.
      Velocity and effort limits have no joint attribute in MJCF and are not written.
    * Geometries: plane (size 0 0 1: infinite), sphere, capsule, cylinder (radius, half length),
      box (half sizes); ``friction`` = "mu 0.005 0.0001" (MuJoCo's default torsional and rolling
      coefficients). Static geometry goes in ``<worldbody>``. Per-geometry stiffness and damping
      are not written (MuJoCo's contact is set by solref / solimp). Meshes: ``meshes="error"``
      (default) refuses them, "skip" drops them with a warning, "file" writes a mesh asset with the
      recorded file name and scale (MuJoCo opens the file when it loads the model).
    * Frames other than the bodies' own become ``<site>``s; contact exclusions become
      ``<contact><exclude>`` (the world is body "world"). MuJoCo filters contacts between a body
      and its moving parent by default; when the model does not exclude such a pair (both with
      geometry), the file sets ``<flag filterparent="disable"/>`` so that MuJoCo tests the same
      pairs as robodyn (load it back with ``load_mjcf(..., filter_parent=False)`` to keep the same
      exclusions: the loader does not read that flag).
    * ``<option gravity>`` (and ``timestep`` when given); every named configuration as a
      ``<key>``, "initial" (Model.initial_configuration) first.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike

from .._files import atomic_write_text
from ..errors import DataError, MJCFError
from ..model.inertia import mass_com_inertia
from ..model.joints import FREE
from ..model.model import Model
from ..model.spatial import inverse_transform, matrix_to_quaternion, quaternion_to_matrix

Array = np.ndarray

MINVAL = 1e-15  # MuJoCo's mjMINVAL: the smallest mass and principal inertia of a moving body
BIG = 1e300  # stands for an infinite side of a one-sided joint range
MESH_POLICIES = ("error", "skip", "file")


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _wxyz(R: Array) -> Array:
    x, y, z, w = matrix_to_quaternion(R)
    return np.array([w, x, y, z])


def _pose_attrs(T: Array) -> str:
    """pos and quat attributes of a 4x4 pose (omitted when zero / identity)."""
    out = ""
    if np.any(T[:3, 3] != 0):
        out += f' pos="{_vec(T[:3, 3])}"'
    if not np.array_equal(T[:3, :3], np.eye(3)):
        out += f' quat="{_vec(_wxyz(T[:3, :3]))}"'
    return out


def _free_pose(q7: Array) -> Array:
    """4x4 pose of a robodyn free-joint configuration (x, y, z, qx, qy, qz, qw)."""
    T = np.eye(4)
    quat = np.asarray(q7[3:7], dtype=float)
    T[:3, :3] = quaternion_to_matrix(quat / np.linalg.norm(quat))
    T[:3, 3] = q7[:3]
    return T


@dataclass
class _Layout:
    """How robodyn bodies map to MJCF bodies: chains of merged bodies, the tree order, the qpos order."""

    chains: dict[int, list[int]]  # MJCF body (its last robodyn body) -> robodyn bodies whose joints it has
    children: dict[int, list[int]]  # MJCF body (-1 = world) -> MJCF child bodies, in order
    order: list[int]  # MJCF bodies in MuJoCo's (depth-first) order
    merged: set[int]  # robodyn bodies merged into a child

    def joint_order(self) -> list[int]:
        """robodyn bodies (= joints) in MuJoCo's joint order."""
        return [j for b in self.order for j in self.chains[b]]


def _layout(model: Model) -> _Layout:
    nb = model.nbodies
    kids: dict[int, list[int]] = {i: [] for i in range(-1, nb)}
    for i, p in enumerate(model.parents):
        kids[int(p)].append(i)
    geometry_bodies = {g.body for g in model.geometries}
    extra_frames = {int(b) for f, b, T in zip(model.frame_names, model.frame_bodies, model.frame_placements)
                    if b >= 0 and not (f == model.body_names[b] and np.array_equal(T, np.eye(4)))}
    merged = {i for i in range(nb)
              if not np.any(model.inertial[i]) and len(kids[i]) == 1 and i not in geometry_bodies
              and i not in extra_frames and model.joint_codes[i] != FREE and model.joint_codes[kids[i][0]] != FREE}
    chains, children, order = {}, {}, []

    def visit(top: int, parent: int) -> None:
        chain = [top]
        while chain[-1] in merged:
            chain.append(kids[chain[-1]][0])
        body = chain[-1]
        chains[body] = chain
        children.setdefault(parent, []).append(body)
        order.append(body)
        for c in kids[body]:
            visit(c, body)

    for top in kids[-1]:
        visit(top, -1)
    return _Layout(chains, children, order, merged)


def _check_free_joints(model: Model) -> None:
    for i in np.flatnonzero(model.joint_codes == FREE):
        name = model.joint_names[i]
        if model.parents[i] != -1:
            raise MJCFError(f"model {model.name!r}: free joint {name!r} moves body {model.body_names[i]!r} relative "
                            f"to body {model.body_names[model.parents[i]]!r}; MuJoCo free joints are top-level")
        if not np.array_equal(model.body_offsets[i], np.eye(4)):
            raise MJCFError(f"model {model.name!r}: free joint {name!r} has a body offset; MJCF cannot represent it")


def mujoco_qpos(model: Model, q: ArrayLike) -> Array:
    """MuJoCo qpos of the file written by :func:`write_mjcf` for robodyn configuration(s) q
    (shape (nq,) or (N, nq)): joints in MuJoCo's tree order, free joints as world pose with the
    quaternion (w, x, y, z)."""
    q = np.asarray(q, dtype=float)
    one = q.ndim == 1
    Q = np.atleast_2d(q)
    if Q.shape[1] != model.nq:
        raise MJCFError(f"configuration of model {model.name!r} needs {model.nq} values, got {Q.shape[1]}")
    _check_free_joints(model)
    out = np.empty_like(Q)
    order = _layout(model).joint_order()
    for n, qn in enumerate(Q):
        k = 0
        for i in order:
            a = model.q_index[i]
            if model.joint_codes[i] == FREE:
                T = model.joint_placements[i] @ _free_pose(qn[a:a + 7])
                out[n, k:k + 3] = T[:3, 3]
                out[n, k + 3:k + 7] = _wxyz(T[:3, :3])
                k += 7
            else:
                out[n, k] = qn[a]
                k += 1
    return out[0] if one else out


def mujoco_dofs(model: Model) -> Array:
    """robodyn velocity index of each MuJoCo dof of the written file (MuJoCo's free-joint linear
    velocity is in the world frame, robodyn's in the body frame: rotate by the body's R)."""
    out = []
    for i in _layout(model).joint_order():
        out += list(range(model.v_index[i], model.v_index[i] + model.joint_nv[i]))
    return np.array(out, dtype=np.int64)


def _inertial(model: Model, i: int, min_mass: float | None, min_inertia: float | None) -> tuple[str, str | None]:
    """(<inertial> element, problem message or None) of MJCF body i."""
    m, c, I = mass_com_inertia(model.inertial[i])
    I = 0.5 * (I + I.T)
    if np.count_nonzero(I - np.diag(np.diag(I))) == 0:
        diag, R = np.diag(I).copy(), np.eye(3)
    else:
        diag, R = np.linalg.eigh(I)
        if np.linalg.det(R) < 0:
            R[:, 0] = -R[:, 0]
    problem = None
    if m < MINVAL:
        if min_mass is None:
            problem = f"mass {m:g} kg"
        else:
            m = max(m, float(min_mass))
    if problem is None and np.min(diag) < MINVAL:
        if min_inertia is None:
            problem = f"principal inertias {_vec(diag)} kg m^2"
        else:
            diag = np.maximum(diag, float(min_inertia))
    order = np.argsort(diag)
    small, middle, large = diag[order]
    if problem is None and small + middle < large:
        if large - (small + middle) <= 1e-12 * large:  # rounding of a flat body (A + B = C): MuJoCo checks strictly
            diag[order[2]] = small + middle
        else:
            problem = f"principal inertias {_vec(diag)} kg m^2 violate A + B >= C"
    quat = "" if np.array_equal(R, np.eye(3)) else f' quat="{_vec(_wxyz(R))}"'
    return f'<inertial pos="{_vec(c)}"{quat} mass="{_num(m)}" diaginertia="{_vec(diag)}"/>', problem


def _joint(model: Model, j: int, X: Array) -> str:
    """<joint> of robodyn joint j, written in the frame of the MJCF body that holds it; X is the
    transform from j's joint frame after its motion to that body's frame (at q = 0)."""
    name = quoteattr(model.joint_names[j])
    if model.joint_codes[j] == FREE:
        return f"<freejoint name={name}/>"
    Xi = inverse_transform(X)  # X^-1 motion X: about (along) Xi's rotated axis through Xi's translation
    axis = Xi[:3, :3] @ model.joint_axes[j]
    kind = "slide" if model.joint_types[j] == "prismatic" else "hinge"
    out = f'<joint name={name} type="{kind}"'
    if np.any(Xi[:3, 3] != 0):
        out += f' pos="{_vec(Xi[:3, 3])}"'
    out += f' axis="{_vec(axis)}"'
    iq, iv = model.q_index[j], model.v_index[j]
    lo, hi = model.lower[iq], model.upper[iq]
    if np.isfinite(lo) or np.isfinite(hi):
        out += f' limited="true" range="{_num(lo if np.isfinite(lo) else -BIG)} {_num(hi if np.isfinite(hi) else BIG)}"'
    for key, values in (("damping", model.viscous), ("frictionloss", model.coulomb), ("armature", model.armature)):
        if values[iv]:
            out += f' {key}="{_num(values[iv])}"'
    return out + "/>"


def _geom(g, name: str, meshes: dict) -> str:
    if g.kind == "plane":
        size = "0 0 1"
    elif g.kind == "sphere":
        size = _num(g.size[0])
    elif g.kind in ("capsule", "cylinder"):
        size = f"{_num(g.size[0])} {_num(g.size[1] / 2)}"
    elif g.kind == "box":
        size = _vec(np.asarray(g.size) / 2)
    else:
        return (f'<geom name={quoteattr(name)} type="mesh" mesh={quoteattr(meshes[g.name])}{_pose_attrs(g.placement)} '
                f'friction="{_num(g.friction)} 0.005 0.0001"/>')
    return (f'<geom name={quoteattr(name)} type="{g.kind}" size="{size}"{_pose_attrs(g.placement)} '
            f'friction="{_num(g.friction)} 0.005 0.0001"/>')


def mjcf_text(model: Model, *, meshes: str = "error", min_mass: float | None = None,
              min_inertia: float | None = None, timestep: float | None = None) -> str:
    """MJCF XML of `model` (numbers with full precision); options as :func:`write_mjcf`."""
    if meshes not in MESH_POLICIES:
        raise DataError(f"meshes must be one of {', '.join(MESH_POLICIES)}, got {meshes!r}")
    for key, value in (("min_mass", min_mass), ("min_inertia", min_inertia), ("timestep", timestep)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise DataError(f"{key} must be positive, got {value!r}")
    _check_free_joints(model)
    if model.root_name != "world" and "world" in model.body_names:
        raise MJCFError(f"model {model.name!r}: a body named 'world' clashes with MuJoCo's world body")
    layout = _layout(model)

    # geometries (unique MJCF names) and mesh assets
    geoms: dict[int, list[str]] = {}
    taken: set[str] = set()
    mesh_assets: dict[str, str] = {}
    assets: list[str] = []
    skipped = []
    for k, g in enumerate(model.geometries):
        if g.kind == "mesh":
            if meshes == "error":
                raise MJCFError(f"model {model.name!r}: geometry {g.name!r} is a mesh; pass meshes='skip' to drop "
                                "meshes or meshes='file' to write them as mesh assets (MuJoCo opens the files)")
            if meshes == "skip":
                skipped.append(g.name)
                continue
            asset = f"mesh{len(assets)}"
            mesh_assets[g.name] = asset
            assets.append(f'<mesh name="{asset}" file={quoteattr(g.filename or "")} scale="{_vec(g.size)}"/>')
        name = g.name if g.name not in taken else f"{g.name}_{k}"
        taken.add(name)
        geoms.setdefault(g.body, []).append(_geom(g, name, mesh_assets))
    if skipped:
        warnings.warn(f"model {model.name!r}: mesh geometries not written: {', '.join(skipped)}", stacklevel=3)

    sites: dict[int, list[str]] = {}
    for f, b, T in zip(model.frame_names, model.frame_bodies, model.frame_placements):
        b = int(b)
        own = (b >= 0 and f == model.body_names[b]) or (b < 0 and f == model.root_name)
        if (own and np.array_equal(T, np.eye(4))) or b in layout.merged:
            continue
        sites.setdefault(b, []).append(f'<site name={quoteattr(f)}{_pose_attrs(T)}/>')

    q0 = model.initial_configuration()
    problems: list[str] = []

    def body_xml(body: int, indent: str) -> list[str]:
        chain = layout.chains[body]
        if model.joint_codes[body] == FREE:
            a = model.q_index[body]
            pose = model.joint_placements[body] @ _free_pose(q0[a:a + 7])
            joints = [_joint(model, body, np.eye(4))]
        else:
            # B0 = prod_j (J_j O_j) is the body frame at q = 0; joint j sits in it through X_j = O_j prod_{l>j} (J_l O_l)
            pose = np.eye(4)
            for j in chain:
                pose = pose @ model.joint_placements[j] @ model.body_offsets[j]
            joints, X = [], np.eye(4)
            for j in reversed(chain):
                X = model.body_offsets[j] @ X
                joints.append(_joint(model, j, X))
                X = model.joint_placements[j] @ X
            joints.reverse()
        inertial, problem = _inertial(model, body, min_mass, min_inertia)
        if problem:
            problems.append(f"body {model.body_names[body]!r}: {problem}")
        inner = indent + "  "
        out = [f"{indent}<body name={quoteattr(model.body_names[body])}{_pose_attrs(pose)}>", inner + inertial]
        out += [inner + j for j in joints]
        out += [inner + g for g in geoms.get(body, [])] + [inner + s for s in sites.get(body, [])]
        for c in layout.children.get(body, []):
            out += body_xml(c, inner)
        out.append(f"{indent}</body>")
        return out

    world = ["  <worldbody>"] + ["    " + g for g in geoms.get(-1, [])] + ["    " + s for s in sites.get(-1, [])]
    for c in layout.children.get(-1, []):
        world += body_xml(c, "    ")
    world.append("  </worldbody>")
    if problems:
        raise MJCFError(f"model {model.name!r}: MuJoCo refuses moving bodies with a mass or a principal inertia below "
                        f"{MINVAL:g} (mjMINVAL) and inertias that violate the triangle inequality:\n  "
                        + "\n  ".join(problems) + "\n(pass min_mass= and/or min_inertia= to raise masses and "
                        "principal inertias to a stated minimum)")

    def mj_name(b: int) -> str | None:
        if b < 0:
            return "world"
        return None if b in layout.merged else model.body_names[b]

    excludes = []
    for a, b in model.contact_exclusions:
        na, nb_ = mj_name(a), mj_name(b)
        if na is not None and nb_ is not None:
            excludes.append(f"    <exclude body1={quoteattr(na)} body2={quoteattr(nb_)}/>")
    with_geometry = {g.body for g in model.geometries if g.kind != "mesh" or meshes == "file"}
    excluded = set(model.contact_exclusions)
    filter_parent = True
    for parent, kids in layout.children.items():
        for c in kids if parent >= 0 else ():
            if parent in with_geometry and c in with_geometry and (min(parent, c), max(parent, c)) not in excluded:
                filter_parent = False

    option = f'  <option gravity="{_vec(model.gravity)}"'
    if timestep is not None:
        option += f' timestep="{_num(timestep)}"'
    option += '/>' if filter_parent else '>\n    <flag filterparent="disable"/>\n  </option>'
    out = [f"<mujoco model={quoteattr(model.name)}>",
           '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>', option]
    if assets:
        out += ["  <asset>"] + ["    " + a for a in assets] + ["  </asset>"]
    out += world
    if excludes:
        out += ["  <contact>"] + excludes + ["  </contact>"]
    keys = {"initial": q0}
    keys.update({k: np.asarray(v) for k, v in model.named_configurations.items() if k != "initial"})
    if model.nq:
        out.append("  <keyframe>")
        out += [f"    <key name={quoteattr(k)} qpos=\"{_vec(mujoco_qpos(model, v))}\"/>" for k, v in keys.items()]
        out.append("  </keyframe>")
    out.append("</mujoco>")
    return "\n".join(out) + "\n"


def write_mjcf(model: Model, path: str | os.PathLike | None = None, *, meshes: str = "error",
               min_mass: float | None = None,
               min_inertia: float | None = None, timestep: float | None = None) -> str:
    """MJCF text of `model` (see the module docstring); written atomically to `path` when given.

    meshes: "error" (default), "skip" (drop mesh geometries with a warning) or "file" (mesh assets
        naming the recorded files). min_mass (kg), min_inertia (kg m^2): raise moving bodies'
        masses and principal inertias that MuJoCo would refuse to these values (default: an
        MJCFError naming the bodies). timestep (s): written in <option> (default: MuJoCo's 2 ms).
    """
    text = mjcf_text(model, meshes=meshes, min_mass=min_mass, min_inertia=min_inertia, timestep=timestep)
    if path is not None:
        atomic_write_text(path, text)
    return text
