"""The contact stages of a simulation step, compiled: poses and velocities of bodies and
geometries, collision detection (broad phase, then pairs), soft contact forces as body wrenches.

Data (named tuples built by robodyn.contact.scene):

- scene: gi (ng, 2) int [kernel body (-1 world), shape code]; gf (ng, GF) float [R (9), p (3) in
  the body's kernel frame, size (3), mu, k, b] (k, b NaN: the law's); is_static (ng,) bool;
  excluded (nb + 1, nb + 1) uint8 body pairs (index body + 1) that never touch; law (LAW,) float.
- workspace: body poses and velocities, geometry poses and boxes, candidate pairs, this step's
  contacts (rows of collision.CONTACT_WIDTH: point, normal a -> b, gap, feature), their geometry
  pair, force on geometry b (world, N) and tangential spring state, and last step's keys and
  spring states (matched by geometry pair and feature: the stiction memory).

Soft contact at a contact of depth d = -gap >= 0 and depth rate dd (m/s):

- normal: spring-damper f_n = max(0, k d + b dd), or Hunt-Crossley f_n = max(0, k d^e (1 + b dd));
- friction "regularized": f_t = -mu f_n v_t / sqrt(|v_t|^2 + eps^2) (eps the slip velocity);
- friction "stiction": a tangential spring-damper on the slip s accumulated at the contact point
  (s += v_t dt, kept in the tangent plane), f_t = -k_t s - b_t v_t, limited to the cone
  |f_t| <= mu f_n; when it slides the spring is reset so that it carries mu f_n (elasto-plastic).
  A contact at rest stays at rest: no creep.

Pair values: mu = max(mu_a, mu_b) (as MuJoCo); a geometry's own k or b replaces the law's, and two
geometries that both set one combine in series (k_a k_b / (k_a + k_b)).
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels.spatial import (
    add,
    cross,
    dot,
    jit,
    kernel,
    joint_axis,
    joint_transform,
    mat3,
    motion_to_parent,
    mul_mm,
    mul_mtv,
    mul_mv,
    pose_in_world,
    scale,
    store3,
    store_mat3,
    sub,
    vec3,
)
from ..kernels.trig import sincos_block
from ..model.joints import FREE
from ..model.layout import BI, HI, I_CODE, I_IV, I_PARENT
from . import collision as col

# geometry float columns
G_R, G_P, G_SIZE, G_MU, G_K, G_B = 0, 9, 12, 15, 16, 17
GF = 18
# the law's parameters
(L_K, L_B, L_MODEL, L_EXPONENT, L_FRICTION, L_SLIP_VELOCITY, L_KT, L_BT, L_MARGIN) = range(9)
LAW = 9
SPRING_DAMPER, HUNT_CROSSLEY = 0, 1
REGULARIZED, STICTION = 0, 1
# one row of the contact log: step, geometry a, geometry b, feature, point (3), normal (3), gap, force on b (3)
LOG_STEP, LOG_GA, LOG_GB, LOG_FEATURE, LOG_POINT, LOG_NORMAL, LOG_GAP, LOG_FORCE = 0, 1, 2, 3, 4, 7, 10, 11
LOGW = 14
STATUS_OK, STATUS_CAPACITY = -1, 3


@jit
def body_states(mf, mi, q, v, cq, sq, pose, twist):
    """World pose [R (9), p (3)] of every body's kernel frame, and its spatial velocity
    [v at the world origin (3), w (3)] in world coordinates (a point x moves at v + w x x)."""
    for i in range(mi[0]):
        b = HI + BI * i
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = mi[b + I_PARENT]
        if parent >= 0:
            R, p = pose_in_world(pose, parent, R, p)
            vp, wp = vec3(twist[parent], 0), vec3(twist[parent], 3)
        else:
            vp = wp = (0.0, 0.0, 0.0)
        iv = mi[b + I_IV]
        if mi[b + I_CODE] == FREE:
            vj, wj = motion_to_parent(R, p, vec3(v, iv), vec3(v, iv + 3))
        else:
            sv, sw = joint_axis(mf, i)
            vj, wj = motion_to_parent(R, p, scale(sv, v[iv]), scale(sw, v[iv]))
        store_mat3(pose[i], 0, R)
        store3(pose[i], 9, p)
        store3(twist[i], 0, add(vp, vj))
        store3(twist[i], 3, add(wp, wj))


@jit
def geometry_poses(scene, pose, gpose, boxes):
    """World pose [R (9), p (3)] and bounding box of every geometry."""
    gi, gf, margin = scene.gi, scene.gf, scene.law[L_MARGIN]
    for g in range(gi.shape[0]):
        Rl, pl = mat3(gf[g], G_R), vec3(gf[g], G_P)
        body = gi[g, 0]
        if body >= 0:
            Rb, pb = mat3(pose[body], 0), vec3(pose[body], 9)
            Rl, pl = mul_mm(Rb, Rl), add(pb, mul_mv(Rb, pl))
        store_mat3(gpose[g], 0, Rl)
        store3(gpose[g], 9, pl)
        col.aabb(gi[g, 1], vec3(gf[g], G_SIZE), Rl, pl, margin, boxes, g)


@jit
def detect(scene, cws):
    """Contacts of this step from the geometry poses: broad phase, exclusions, narrow phase.
    Fills cws.contacts, cws.cgeom and cws.ncon[0]; returns STATUS_CAPACITY when a buffer is full."""
    gi, gf, gpose = scene.gi, scene.gf, cws.gpose
    ng = gi.shape[0]
    npairs = col.broad_phase(cws.boxes, ng, scene.is_static, cws.order, cws.pairs)
    if npairs < 0:
        return STATUS_CAPACITY
    n, cap = 0, cws.contacts.shape[0]
    margin = scene.law[L_MARGIN]
    for c in range(npairs):
        ga, gb = cws.pairs[c, 0], cws.pairs[c, 1]
        if scene.excluded[gi[ga, 0] + 1, gi[gb, 0] + 1]:
            continue
        if n + col.MAX_PAIR_CONTACTS > cap:
            return STATUS_CAPACITY
        found = col.collide(gi[ga, 1], vec3(gf[ga], G_SIZE), mat3(gpose[ga], 0), vec3(gpose[ga], 9),
                            gi[gb, 1], vec3(gf[gb], G_SIZE), mat3(gpose[gb], 0), vec3(gpose[gb], 9),
                            margin, cws.contacts, n)
        for r in range(n, n + max(found, 0)):
            cws.cgeom[r, 0], cws.cgeom[r, 1] = ga, gb
        n += max(found, 0)
    cws.ncon[0] = n
    return STATUS_OK


@jit
def pair_value(own_a, own_b, default):
    """A geometry's own stiffness or damping replaces the default; two combine in series."""
    a, b = math.isnan(own_a), math.isnan(own_b)
    if a and b:
        return default
    if a:
        return own_b
    if b:
        return own_a
    s = own_a + own_b
    return own_a * own_b / s if s > 0.0 else 0.0


@jit
def point_velocity(twist, body, x):
    if body < 0:
        return (0.0, 0.0, 0.0)
    return add(vec3(twist[body], 0), cross(vec3(twist[body], 3), x))


@jit
def add_wrench(pose, fext, body, x, f):
    """Add a world force f (N) acting at world point x to body's wrench in its kernel frame."""
    if body < 0:
        return
    R, p = mat3(pose[body], 0), vec3(pose[body], 9)
    fl = mul_mtv(R, f)
    nl = mul_mtv(R, cross(sub(x, p), f))
    for r in range(3):
        fext[body, r] += fl[r]
        fext[body, 3 + r] += nl[r]


@jit
def previous_slip(cws, c, ga, gb, feature):
    """Index in last step's contacts of the same (geometry pair, feature), or -1; searched from c."""
    m = cws.nprev[0]
    for t in range(m):
        r = (c + t) % m
        key = cws.prev_key[r]
        if key[0] == ga and key[1] == gb and key[2] == feature:
            return r
    return -1


@jit
def normal_force(law, k, b, depth, rate):
    if depth <= 0.0:
        return 0.0
    if law[L_MODEL] == HUNT_CROSSLEY:
        return max(0.0, k * depth ** law[L_EXPONENT] * (1.0 + b * rate))
    return max(0.0, k * depth + b * rate)


@jit
def friction_force(law, mu, fn, vt, slip0, kt, bt, dt):
    """(f_t, new slip state) for tangential velocity vt (world, tangent plane) and last step's slip."""
    if fn <= 0.0:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if law[L_FRICTION] == REGULARIZED:
        eps = law[L_SLIP_VELOCITY]
        s = -mu * fn / math.sqrt(dot(vt, vt) + eps * eps)
        return scale(vt, s), (0.0, 0.0, 0.0)
    slip = add(slip0, scale(vt, dt))
    f = sub(scale(slip, -kt), scale(vt, bt))
    mag = math.sqrt(dot(f, f))
    limit = mu * fn
    if mag > limit:  # sliding: on the cone's boundary, the spring reset to carry it
        f = scale(f, limit / mag)
        slip = scale(f, -1.0 / kt) if kt > 0.0 else (0.0, 0.0, 0.0)
    return f, slip


@jit
def soft_forces(scene, cws, dt):
    """Soft contact forces of this step's contacts: cws.cforce (force on geometry b, world),
    cws.cslip, and the body wrenches cws.fext; last step's slip states are then replaced."""
    gi, gf, law = scene.gi, scene.gf, scene.law
    fext = cws.fext
    fext[:] = 0.0
    loaded = 0
    for c in range(cws.ncon[0]):
        row = cws.contacts[c]
        ga, gb = cws.cgeom[c, 0], cws.cgeom[c, 1]
        ba, bb = gi[ga, 0], gi[gb, 0]
        x, n = vec3(row, 0), vec3(row, 3)
        vr = sub(point_velocity(cws.twist, bb, x), point_velocity(cws.twist, ba, x))
        vn = dot(vr, n)
        vt = sub(vr, scale(n, vn))
        k = pair_value(gf[ga, G_K], gf[gb, G_K], law[L_K])
        b = pair_value(gf[ga, G_B], gf[gb, G_B], law[L_B])
        fn = normal_force(law, k, b, -row[6], -vn)
        slip0 = (0.0, 0.0, 0.0)
        if law[L_FRICTION] == STICTION:
            r = previous_slip(cws, c, ga, gb, row[7])
            if r >= 0:
                s = vec3(cws.prev_slip[r], 0)
                s_t = sub(s, scale(n, dot(s, n)))  # into the current tangent plane, length kept
                ls, lt = math.sqrt(dot(s, s)), math.sqrt(dot(s_t, s_t))
                slip0 = scale(s_t, ls / lt) if lt > 0.0 else s_t
        kt = k if math.isnan(law[L_KT]) else law[L_KT]
        bt = b if math.isnan(law[L_BT]) else law[L_BT]
        mu = max(gf[ga, G_MU], gf[gb, G_MU])
        ft, slip = friction_force(law, mu, fn, vt, slip0, kt, bt, dt)
        f = add(scale(n, fn), ft)
        store3(cws.cforce[c], 0, f)
        store3(cws.cslip[c], 0, slip)
        if fn > 0.0:
            loaded += 1
            add_wrench(cws.pose, fext, bb, x, f)
            add_wrench(cws.pose, fext, ba, x, scale(f, -1.0))
    for c in range(cws.ncon[0]):
        cws.prev_key[c, 0], cws.prev_key[c, 1], cws.prev_key[c, 2] = cws.cgeom[c, 0], cws.cgeom[c, 1], cws.contacts[c, 7]
        for r in range(3):
            cws.prev_slip[c, r] = cws.cslip[c, r]
    cws.nprev[0] = cws.ncon[0]
    cws.nbody_force[0] = loaded


@jit
def contact_forces(mf, mi, scene, q, v, dt, cws, cq, sq):
    """Stages 1, 2 and 4 for state (q, v): contacts and their soft forces as body wrenches cws.fext.
    Returns STATUS_CAPACITY (nothing changed) when a buffer is too small, else STATUS_OK."""
    sincos_block(q, cq, sq)
    body_states(mf, mi, q, v, cq, sq, cws.pose, cws.twist)
    geometry_poses(scene, cws.pose, cws.gpose, cws.boxes)
    status = detect(scene, cws)
    if status != STATUS_OK:
        return status
    soft_forces(scene, cws, dt)
    return STATUS_OK


@kernel
def detect_once(mf, mi, scene, q, v, cws, cq, sq):
    """Contacts at one state (q, v), without forces: STATUS_OK or STATUS_CAPACITY."""
    sincos_block(q, cq, sq)
    body_states(mf, mi, q, v, cq, sq, cws.pose, cws.twist)
    geometry_poses(scene, cws.pose, cws.gpose, cws.boxes)
    return detect(scene, cws)


@jit
def log_room(cws, log, nlog):
    """True when the log has room for as many contacts as this step can produce."""
    return nlog[0] + cws.contacts.shape[0] <= log.shape[0]


@jit
def log_contacts(scene, cws, k, log, nlog):
    """Append this step's contacts to the log (rows of LOGW)."""
    m = nlog[0]
    for c in range(cws.ncon[0]):
        row, out = cws.contacts[c], log[m]
        out[LOG_STEP], out[LOG_GA], out[LOG_GB], out[LOG_FEATURE] = k, cws.cgeom[c, 0], cws.cgeom[c, 1], row[7]
        for r in range(3):
            out[LOG_POINT + r] = row[r]
            out[LOG_NORMAL + r] = row[3 + r]
            out[LOG_FORCE + r] = cws.cforce[c, r]
        out[LOG_GAP] = row[6]
        m += 1
    nlog[0] = m


def empty_arrays(nb: int, ng: int, contacts: int, pairs: int):
    """Fresh workspace arrays (dict) for nb bodies, ng geometries and the given capacities."""
    nb = max(nb, 1)
    return dict(
        pose=np.zeros((nb, 12)), twist=np.zeros((nb, 6)), fext=np.zeros((nb, 6)),
        gpose=np.zeros((max(ng, 1), 12)), boxes=np.zeros((max(ng, 1), 6)), order=np.arange(max(ng, 1), dtype=np.int64),
        pairs=np.zeros((pairs, 2), dtype=np.int64), contacts=np.zeros((contacts, col.CONTACT_WIDTH)),
        cgeom=np.zeros((contacts, 2), dtype=np.int64), cforce=np.zeros((contacts, 3)), cslip=np.zeros((contacts, 3)),
        ncon=np.zeros(1, dtype=np.int64), prev_key=np.zeros((contacts, 3)), prev_slip=np.zeros((contacts, 3)),
        nprev=np.zeros(1, dtype=np.int64), nbody_force=np.zeros(1, dtype=np.int64),
    )
