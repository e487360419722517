"""The soft contact force of one state as joint torques, and its analytic derivatives.

    Qc, dQc_dq, dQc_dv = soft_contact_torques(model, q, v, contact)      # (nv,), (nv, nv), (nv, nv)

A simulation step with soft contact computes, at the state (q, v), each contact's force f on
geometry b (world, N; -f on geometry a) from the gap and the relative velocity at the contact
(robodyn.contact.stage), and applies it as body wrenches. As joint torques that is

    Qc = sum over contacts of Jr^T f,    Jr = J_b(x) - J_a(x)  (3, nv)

with J_X(x) the world velocity Jacobian of the point of body X at the contact point x. The step is
then the free-space step under tau + Qc, so its derivatives are those of free space plus
d x+/d tau times dQc/d(q, v) (robodyn.simulation.derivatives).

The derivatives are analytic: the force law's derivatives in the gap, the gap rate and the
tangential velocity (spring-damper or Hunt-Crossley normal force, regularized Coulomb friction)
times the contact Jacobians, plus the geometric terms of a contact that moves with q: the
normal turns with the plane's body, the contact point moves with the other body, the joint
axes turn with their parents, and the point velocities change with the configuration. In world
coordinates at the origin (the frame of robodyn.kernels.derivatives), with Psi_k the motion
subspace column of dof k, a change of q_k moves body X's velocity V_X by Psi_k x (V_X - V_p(k)) and
turns Psi_d by Psi_k x Psi_d for d at or below k, so for F = (f, x x f):

    dQc_d/dq_k = sum_X s_X [ (Psi_k x Psi_d) . F  +  Psi_d . (df_k, dx_k x f + x x df_k) ]

(s_b = 1, s_a = -1) and dQc/dv = Jr^T (df/dvr) Jr.

Scope: contacts between a plane and a sphere, a capsule or a box (the shapes whose contact
point is a fixed point of the body, a sphere centre, a capsule end or a box corner, offset by its
radius along the normal: x = c - (r + gap / 2) n_plane). Loaded contacts of other pairs raise
NotSupportedError, as does stiction friction (its tangential spring carries a slip state from
step to step that is not part of x = (q, v)). The derivatives hold where the contact set and
each contact's feature do not change, and away from the kinks of the law (a contact just
touching, a normal force just reaching zero).
"""

from __future__ import annotations

import numpy as np

from ..errors import NotSupportedError
from ..kernels import kinematics as _kin
from ..model.model import Geometry, Model
from . import stage as st
from .detection import detect_contacts
from .scene import kernel_size
from .soft import SoftContact

Array = np.ndarray
#: shapes whose contact with a plane is at a fixed body point offset by the radius along the normal
POINT_SHAPES = ("sphere", "capsule", "box")


def _cross(a: Array, b: Array) -> Array:
    """a x b for 3-vectors (3,) or columns of 3-vectors (3, n), broadcast against each other."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class _Kinematics:
    """World motion subspace columns (6, nv) and velocities (6,) of every body at (q, v), at the world origin."""

    def __init__(self, model: Model, q: Array, v: Array):
        mf, mi = model.packed.mf, model.packed.mi
        nb, nv = model.nbodies, model.nv
        self.J = np.empty((nb, 6, nv))
        fT = np.concatenate([np.eye(3).ravel(), np.zeros(3)])
        for b in range(nb):
            _kin.frame_jacobian(mf, mi, q[None], b, fT, _kin.REFERENCE_WORLD, self.J[b : b + 1])
        self.V = self.J @ v
        dof_body = np.repeat(np.arange(nb), model.joint_nv)
        parents = model.parents[dof_body]
        self.V_parent = np.where(parents[:, None] >= 0, self.V[np.maximum(parents, 0)], 0.0)  # (nv, 6)
        ancestor = np.eye(nb, dtype=bool)  # ancestor[a, b]: a is b or one of its ancestors
        for b in range(nb):
            if model.parents[b] >= 0:
                ancestor[:, b] |= ancestor[:, model.parents[b]]
        self.at_or_above = ancestor[np.ix_(dof_body, dof_body)]  # [k, d]: dof k's body at or above d's

    def point_jacobian(self, body: int, x: Array) -> Array:
        """(3, nv) world velocity Jacobian of body's point at world x (zero for the world)."""
        if body < 0:
            return np.zeros((3, self.J.shape[2]))
        J = self.J[body]
        return J[:3] - _cross(x, J[3:])  # v_k + w_k x x

    def velocity_derivative(self, body: int) -> Array:
        """(6, nv): d V_body / d q at fixed v, column k = Psi_k x (V_body - V_parent(k))."""
        if body < 0:
            return np.zeros((6, self.J.shape[2]))
        J = self.J[body]
        rel = self.V[body][:, None] - self.V_parent.T  # (6, nv)
        out = np.empty_like(J)
        out[:3] = _cross(J[3:], rel[:3]) + _cross(J[:3], rel[3:])
        out[3:] = _cross(J[3:], rel[3:])
        return out


def _law(contact: SoftContact, k: float, b: float, depth: float, rate: float) -> tuple[float, float, float]:
    """(f_n, df_n/d depth, df_n/d rate) of the normal force law at a contact (zero when not loaded)."""
    if depth <= 0.0:
        return 0.0, 0.0, 0.0
    if contact.model == "hunt-crossley":
        e = contact.exponent
        fn = k * depth**e * (1.0 + b * rate)
        return (fn, k * e * depth ** (e - 1.0) * (1.0 + b * rate), k * depth**e * b) if fn > 0.0 else (0.0, 0.0, 0.0)
    fn = k * depth + b * rate
    return (fn, k, b) if fn > 0.0 else (0.0, 0.0, 0.0)


def _force_derivatives(contact: SoftContact, fn: float, dfn_depth: float, dfn_rate: float, mu: float,
                       n: Array, vr: Array) -> tuple[Array, Array, Array, Array]:
    """(f, df/dgap (3,), df/dvr (3, 3), df/dn (3, 3)) of f = f_n n + f_t with regularized friction
    f_t = -mu f_n vt / sqrt(|vt|^2 + eps^2), vt = vr - n (n . vr), f_n(depth = -gap, rate = -n . vr)."""
    eps = contact.slip_velocity
    vn = float(n @ vr)
    vt = vr - vn * n
    s = float(np.sqrt(vt @ vt + eps * eps))
    g = vt / s
    G = (np.eye(3) - np.outer(g, g)) / s  # d g / d vt
    u = n - mu * g  # f = f_n u
    f = fn * u
    dvt_dvr = np.eye(3) - np.outer(n, n)
    dvt_dn = -vn * np.eye(3) - np.outer(n, vr)
    df_gap = -dfn_depth * u
    df_vr = np.outer(u, -dfn_rate * n) - mu * fn * G @ dvt_dvr
    df_n = np.outer(u, -dfn_rate * vr) + fn * np.eye(3) - mu * fn * G @ dvt_dn
    return f, df_gap, df_vr, df_n


def _pair_value(own_a: float | None, own_b: float | None, default: float) -> float:
    """The simulator's pair rule for stiffness and damping (robodyn.contact.stage.pair_value)."""
    nan = float("nan")
    return float(st.pair_value(nan if own_a is None else own_a, nan if own_b is None else own_b, default))


def _plane_roles(ga: Geometry, gb: Geometry) -> tuple[Geometry, Geometry, float]:
    """(plane, other, sigma) of a supported pair, sigma = +1 when the normal a -> b is the plane's."""
    if ga.kind == "plane" and gb.kind in POINT_SHAPES:
        return ga, gb, 1.0
    if gb.kind == "plane" and ga.kind in POINT_SHAPES:
        return gb, ga, -1.0
    raise NotSupportedError(f"derivatives through soft contact between {ga.name!r} ({ga.kind}) and {gb.name!r} "
                            f"({gb.kind}): only a plane against a sphere, capsule or box is supported")


def _plane_contact_geometry(kin: _Kinematics, plane: Geometry, other: Geometry, sigma: float, x: Array, n: Array,
                            gap: float) -> tuple[Array, Array, Array]:
    """(dgap/dq (nv,), dx/dq (3, nv), dn/dq (3, nv)) of a plane contact. The plane's normal n_P turns
    with its body; the other shape's point c = x + (r + gap/2) n_P is fixed on its body (a sphere
    centre, a capsule end, a box corner with r = 0); gap = (c - plane point) . n_P - r."""
    n_plane = sigma * n
    r = 0.0 if other.kind == "box" else kernel_size(other)[0]
    c = x + (r + 0.5 * gap) * n_plane
    J_other, J_plane = kin.point_jacobian(other.body, c), kin.point_jacobian(plane.body, c)
    d_n_plane = -_cross(n_plane, kin.J[plane.body][3:]) if plane.body >= 0 else np.zeros_like(J_other)
    d_gap = n_plane @ (J_other - J_plane)
    d_x = J_other - (r + 0.5 * gap) * d_n_plane - 0.5 * np.outer(n_plane, d_gap)
    return d_gap, d_x, sigma * d_n_plane


def _torque_derivative(kin: _Kinematics, body: int, f: Array, x: Array, d_f: Array, d_x: Array) -> Array:
    """d/dq (nv, nv) of the joint torques J_body(x)^T f of a world force f at world point x on body,
    given df/dq and dx/dq (3, nv): with F = (f, x x f) and Psi the body's world columns,
    d tau_d/d q_k = (Psi_k x Psi_d) . F [k at or above d] + Psi_d . dF_k."""
    Psi = kin.J[body]
    F = np.concatenate([f, _cross(x, f)])
    dF = np.vstack([d_f, _cross(x, d_f) - _cross(f, d_x)])
    # (Psi_k x Psi_d) . F = -Psi_d . (Psi_k x* F), with C[:, k] = Psi_k x* F
    C = np.vstack([_cross(Psi[3:], f), _cross(Psi[3:], F[3:]) + _cross(Psi[:3], f)])
    return np.where(kin.at_or_above.T, -(Psi.T @ C), 0.0) + Psi.T @ dF


def soft_contact_torques(model: Model, q: Array, v: Array, contact: SoftContact) -> tuple[Array, Array, Array]:
    """(Qc (nv,) N m, dQc/dq (nv, nv), dQc/dv (nv, nv)) of the soft contact forces at one state
    (q (nq,), v (nv,) float64): the joint torques a simulation step with `contact` applies, and
    their derivatives with q in its tangent space (free joints perturbed in the body frame)."""
    if contact.friction != "regularized":
        raise NotSupportedError("derivatives through soft contact need friction='regularized': 'stiction' keeps a "
                                "tangential spring whose slip carries over from step to step, a state outside x = (q, v)")
    nv = model.nv
    Qc, dQ, dV = np.zeros(nv), np.zeros((nv, nv)), np.zeros((nv, nv))
    found = detect_contacts(model, q, contact.margin)
    kin = _Kinematics(model, q, v) if len(found) else None
    for c in range(len(found)):
        ga, gb = (model.geometries[int(i)] for i in found.geometry[c])
        x, n, gap = found.point[c], found.normal[c], float(found.gap[c])
        bodies = [(sign, g.body) for sign, g in ((1.0, gb), (-1.0, ga)) if g.body >= 0]  # force f on b, -f on a
        Jr = sum((sign * kin.point_jacobian(body, x) for sign, body in bodies), np.zeros((3, nv)))  # of v_b - v_a
        vr = Jr @ v
        k = _pair_value(ga.stiffness, gb.stiffness, contact.stiffness)
        b = _pair_value(ga.damping, gb.damping, contact.damping)
        fn, dfn_depth, dfn_rate = _law(contact, k, b, -gap, -float(n @ vr))
        if fn <= 0.0:  # not loaded: no force here, nor nearby while the contact set holds
            continue
        d_gap, d_x, d_n = _plane_contact_geometry(kin, *_plane_roles(ga, gb), x, n, gap)
        f, df_gap, df_vr, df_n = _force_derivatives(contact, fn, dfn_depth, dfn_rate, max(ga.friction, gb.friction),
                                                    n, vr)
        d_vr = np.zeros((3, nv))  # at fixed v, the body velocities and the point x move with q
        for sign, body in bodies:
            dVb, w = kin.velocity_derivative(body), kin.V[body][3:]
            d_vr += sign * (dVb[:3] - _cross(x, dVb[3:]) + _cross(w, d_x))
        d_f = np.outer(df_gap, d_gap) + df_vr @ d_vr + df_n @ d_n
        Qc += Jr.T @ f
        dV += Jr.T @ df_vr @ Jr
        for sign, body in bodies:
            dQ += sign * _torque_derivative(kin, body, f, x, d_f, d_x)
    return Qc, dQ, dV
