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
from collections import namedtuple

import numpy as np

from ..kernels.spatial import (
    add,
    body_int,
    cross,
    dot,
    jit,
    jit_inline,
    joint_axis,
    joint_transform,
    kernel,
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
from ..model.layout import I_CODE, I_IV, I_PARENT, MI_NB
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
#: a contact whose label changed is the same contact when its point moved less than this (m) in a step
MATCH_DISTANCE = 1e-3


@jit
def body_states(mf, mi, q, v, cq, sq, pose, twist):
    """World pose [R (9), p (3)] of every body's kernel frame, and its spatial velocity
    [v at the world origin (3), w (3)] in world coordinates (a point x moves at v + w x x)."""
    for i in range(mi[MI_NB]):
        R, p = joint_transform(mf, mi, i, q, cq, sq)
        parent = body_int(mi, i, I_PARENT)
        if parent >= 0:
            R, p = pose_in_world(pose, parent, R, p)
            vp, wp = vec3(twist[parent], 0), vec3(twist[parent], 3)
        else:
            vp = wp = (0.0, 0.0, 0.0)
        iv = body_int(mi, i, I_IV)
        if body_int(mi, i, I_CODE) == FREE:
            vj, wj = motion_to_parent(R, p, vec3(v, iv), vec3(v, iv + 3))
        else:
            sv, sw = joint_axis(mf, i)
            vj, wj = motion_to_parent(R, p, scale(sv, v[iv]), scale(sw, v[iv]))
        store_mat3(pose[i], 0, R)
        store3(pose[i], 9, p)
        store3(twist[i], 0, add(vp, vj))
        store3(twist[i], 3, add(wp, wj))


@jit_inline
def geometry_poses(scene, kin):
    """World pose [R (9), p (3)] and bounding box of every geometry."""
    gi, gf, margin = scene.gi, scene.gf, scene.law[L_MARGIN]
    pose, gpose, boxes = kin.pose, kin.gpose, kin.boxes
    for g in range(gi.shape[0]):
        Rl, pl = mat3(gf[g], G_R), vec3(gf[g], G_P)
        body = gi[g, 0]
        if body >= 0:
            Rb, pb = mat3(pose[body], 0), vec3(pose[body], 9)
            Rl, pl = mul_mm(Rb, Rl), add(pb, mul_mv(Rb, pl))
        store_mat3(gpose[g], 0, Rl)
        store3(gpose[g], 9, pl)
        col.aabb(gi[g, 1], vec3(gf[g], G_SIZE), Rl, pl, margin, boxes, g)


@jit_inline
def detect(scene, kin, broad, found):
    """Contacts of this step from the geometry poses: broad phase, exclusions, narrow phase.
    Fills found.contacts, found.cgeom and found.ncon[0]; returns STATUS_CAPACITY when a buffer is full."""
    gi, gf, gpose = scene.gi, scene.gf, kin.gpose
    ng = gi.shape[0]
    pairs, contacts, cgeom = broad.pairs, found.contacts, found.cgeom
    npairs = col.broad_phase(kin.boxes, ng, scene.is_static, broad.order, pairs, broad.work)
    if npairs < 0:
        return STATUS_CAPACITY
    n, cap = 0, contacts.shape[0]
    margin = scene.law[L_MARGIN]
    for c in range(npairs):
        ga, gb = pairs[c, 0], pairs[c, 1]
        if scene.excluded[gi[ga, 0] + 1, gi[gb, 0] + 1]:
            continue
        if n + col.MAX_PAIR_CONTACTS > cap:
            return STATUS_CAPACITY
        count = col.collide(gi[ga, 1], vec3(gf[ga], G_SIZE), mat3(gpose[ga], 0), vec3(gpose[ga], 9),
                            gi[gb, 1], vec3(gf[gb], G_SIZE), mat3(gpose[gb], 0), vec3(gpose[gb], 9),
                            margin, contacts, n)
        for r in range(n, n + max(count, 0)):
            cgeom[r, 0], cgeom[r, 1] = ga, gb
        n += max(count, 0)
    found.ncon[0] = n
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
def key_slot(table, ga, gb, feature):
    """First slot of (geometry pair, feature) in the open-addressing table (size a power of two)."""
    h = (ga * 1000003 + gb) * 8191 + int(feature)
    h = (h ^ (h >> 17)) * 0x45D9F3B
    return (h ^ (h >> 15)) & (table.shape[0] - 1)


@jit
def previous_slip(table, prev_key, prev_slip, nprev, ga, gb, feature, x):
    """Index in last step's contacts of the same contact, or -1: the same (geometry pair, feature),
    else the nearest contact of the same pair within MATCH_DISTANCE of point x (a manifold's
    labels can change while its points stay, e.g. two equal boxes stacked exactly aligned).
    prev_slip rows are [slip (3), point (3)]. (Arrays, not the workspace tuple, are passed: a tuple
    of arrays costs a reference count per array.)"""
    mask = table.shape[0] - 1
    h = key_slot(table, ga, gb, feature)
    any_of_pair = -1
    while table[h] >= 0:
        r = table[h]
        if prev_key[r, 0] == ga and prev_key[r, 1] == gb:
            if prev_key[r, 2] == feature:
                return r
            any_of_pair = r
        h = (h + 1) & mask
    if any_of_pair < 0:  # look the pair up by itself
        h = key_slot(table, ga, gb, -1.0)
        while table[h] >= 0:
            r = table[h]
            if prev_key[r, 0] == ga and prev_key[r, 1] == gb:
                any_of_pair = r
                break
            h = (h + 1) & mask
    if any_of_pair < 0:
        return -1
    r = any_of_pair
    while r > 0 and prev_key[r - 1, 0] == ga and prev_key[r - 1, 1] == gb:  # the pair's block starts here
        r -= 1
    best, best_d = -1, MATCH_DISTANCE * MATCH_DISTANCE
    while r < nprev and prev_key[r, 0] == ga and prev_key[r, 1] == gb:
        d = sub(vec3(prev_slip[r], 3), x)
        if dot(d, d) < best_d:
            best, best_d = r, dot(d, d)
        r += 1
    return best


@jit
def rebuild_table(table, prev_key, n):
    """Index last step's n contacts (keys prev_key[:n]) by (pair, feature), and each pair's first
    contact by (pair, -1)."""
    mask = table.shape[0] - 1
    table[:] = -1
    for r in range(n):
        ga, gb = int(prev_key[r, 0]), int(prev_key[r, 1])
        first = r == 0 or prev_key[r - 1, 0] != ga or prev_key[r - 1, 1] != gb
        for feature in (prev_key[r, 2], -1.0):
            if feature < 0.0 and not first:
                continue
            h = key_slot(table, ga, gb, feature)
            while table[h] >= 0:
                h = (h + 1) & mask
            table[h] = r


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


@jit_inline
def soft_forces(scene, kin, found, memory, forces, dt):
    """Soft contact forces of this step's contacts: found.cforce (force on geometry b, world),
    found.cslip, and the body wrenches forces.fext; last step's slip states are then replaced."""
    gi, gf, law = scene.gi, scene.gf, scene.law
    pose, twist = kin.pose, kin.twist
    contacts, cgeom, cforce, cslip, n = found.contacts, found.cgeom, found.cforce, found.cslip, found.ncon[0]
    table, prev_key, prev_slip = memory.table, memory.prev_key, memory.prev_slip
    fext = forces.fext
    fext[:] = 0.0
    loaded = 0
    stiction = law[L_FRICTION] == STICTION
    for c in range(n):
        row = contacts[c]
        ga, gb = cgeom[c, 0], cgeom[c, 1]
        ba, bb = gi[ga, 0], gi[gb, 0]
        x, nrm = vec3(row, 0), vec3(row, 3)
        vr = sub(point_velocity(twist, bb, x), point_velocity(twist, ba, x))
        vn = dot(vr, nrm)
        vt = sub(vr, scale(nrm, vn))
        k = pair_value(gf[ga, G_K], gf[gb, G_K], law[L_K])
        b = pair_value(gf[ga, G_B], gf[gb, G_B], law[L_B])
        fn = normal_force(law, k, b, -row[6], -vn)
        slip0 = (0.0, 0.0, 0.0)
        if stiction:
            r = previous_slip(table, prev_key, prev_slip, memory.nprev[0], ga, gb, row[7], x)
            if r >= 0:
                s = vec3(prev_slip[r], 0)
                s_t = sub(s, scale(nrm, dot(s, nrm)))  # into the current tangent plane, length kept
                ls, lt = math.sqrt(dot(s, s)), math.sqrt(dot(s_t, s_t))
                slip0 = scale(s_t, ls / lt) if lt > 0.0 else s_t
        kt = k if math.isnan(law[L_KT]) else law[L_KT]
        bt = b if math.isnan(law[L_BT]) else law[L_BT]
        mu = max(gf[ga, G_MU], gf[gb, G_MU])
        ft, slip = friction_force(law, mu, fn, vt, slip0, kt, bt, dt)
        f = add(scale(nrm, fn), ft)
        store3(cforce[c], 0, f)
        store3(cslip[c], 0, slip)
        if fn > 0.0:
            loaded += 1
            add_wrench(pose, fext, bb, x, f)
            add_wrench(pose, fext, ba, x, scale(f, -1.0))
    for c in range(n):
        prev_key[c, 0], prev_key[c, 1], prev_key[c, 2] = cgeom[c, 0], cgeom[c, 1], contacts[c, 7]
        for r in range(3):
            prev_slip[c, r] = cslip[c, r]
            prev_slip[c, 3 + r] = contacts[c, r]
    memory.nprev[0] = n
    if stiction:
        rebuild_table(table, prev_key, n)
    forces.nbody_force[0] = loaded


@jit_inline
def contact_forces(mf, mi, scene, q, v, dt, kin, broad, found, memory, forces, cq, sq):
    """Stages 1, 2 and 4 for state (q, v): contacts and their soft forces as body wrenches forces.fext.
    Returns STATUS_CAPACITY (nothing changed) when a buffer is too small, else STATUS_OK."""
    sincos_block(q, cq, sq)
    body_states(mf, mi, q, v, cq, sq, kin.pose, kin.twist)
    geometry_poses(scene, kin)
    status = detect(scene, kin, broad, found)
    if status != STATUS_OK:
        return status
    soft_forces(scene, kin, found, memory, forces, dt)
    return STATUS_OK


@kernel
def detect_once(mf, mi, scene, q, v, kin, broad, found, cq, sq):
    """Contacts at one state (q, v), without forces: STATUS_OK or STATUS_CAPACITY."""
    sincos_block(q, cq, sq)
    body_states(mf, mi, q, v, cq, sq, kin.pose, kin.twist)
    geometry_poses(scene, kin)
    return detect(scene, kin, broad, found)


@jit_inline
def log_room(found, log, nlog):
    """True when the log has room for as many contacts as this step can produce."""
    return nlog[0] + found.contacts.shape[0] <= log.shape[0]


@jit_inline
def log_contacts(found, k, log, nlog):
    """Append this step's contacts to the log (rows of LOGW)."""
    m = nlog[0]
    contacts, cgeom, cforce = found.contacts, found.cgeom, found.cforce
    for c in range(found.ncon[0]):
        row, out = contacts[c], log[m]
        out[LOG_STEP], out[LOG_GA], out[LOG_GB], out[LOG_FEATURE] = k, cgeom[c, 0], cgeom[c, 1], row[7]
        for r in range(3):
            out[LOG_POINT + r] = row[r]
            out[LOG_NORMAL + r] = row[3 + r]
            out[LOG_FORCE + r] = cforce[c, r]
        out[LOG_GAP] = row[6]
        m += 1
    nlog[0] = m


Kinematics = namedtuple("Kinematics", "pose twist gpose boxes")
Kinematics.__doc__ = "World poses (nb, 12) and velocities (nb, 6) of bodies; geometry poses (ng, 12) and boxes (ng, 6)."
Broad = namedtuple("Broad", "order pairs work")
Broad.__doc__ = "The broad phase's sorted order (ng,), candidate pairs (capacity, 2) and int64 scratch (grid of a large scene)."
Found = namedtuple("Found", "contacts cgeom cforce cslip ncon")
Found.__doc__ = "This step's contacts (capacity, 8), geometry pairs, forces on b (world), slip states, count."
Memory = namedtuple("Memory", "prev_key prev_slip nprev table")
Memory.__doc__ = "Last step's keys (geometry a, b, feature), [slip state, point] rows, count and their hash table."
Forces = namedtuple("Forces", "fext nbody_force")
Forces.__doc__ = "Body wrenches (nb, 6) in kernel frames and how many contacts carry load."
ContactWork = namedtuple("ContactWork", "kin broad found memory forces")
ContactWork.__doc__ = ("Per-step contact buffers, in small groups: a compiled call that takes a tuple of arrays "
                       "pays a reference count per array, so each stage takes only the groups it uses.")


def contact_work(nb: int, ng: int, contacts: int = 64, pairs: int = 256) -> ContactWork:
    """Fresh buffers for nb bodies, ng geometries and the given capacities."""
    nb, ngeo = max(nb, 1), max(ng, 1)
    table = np.full(1 << max(3, int(np.ceil(np.log2(4 * contacts)))), -1, dtype=np.int64)
    return ContactWork(
        Kinematics(np.zeros((nb, 12)), np.zeros((nb, 6)), np.zeros((ngeo, 12)), np.zeros((ngeo, 6))),
        Broad(np.arange(ngeo, dtype=np.int64), np.zeros((pairs, 2), dtype=np.int64),
              np.zeros(col.broad_work_size(ngeo), dtype=np.int64)),
        Found(np.zeros((contacts, col.CONTACT_WIDTH)), np.zeros((contacts, 2), dtype=np.int64), np.zeros((contacts, 3)),
              np.zeros((contacts, 3)), np.zeros(1, dtype=np.int64)),
        Memory(np.zeros((contacts, 3)), np.zeros((contacts, 6)), np.zeros(1, dtype=np.int64), table),
        Forces(np.zeros((nb, 6)), np.zeros(1, dtype=np.int64)),
    )


def grown(work: ContactWork) -> ContactWork:
    """A copy with twice the contact and pair capacity, keeping the stiction memory."""
    nb, ng = work.kin.pose.shape[0], work.kin.gpose.shape[0]
    new = contact_work(nb, ng, 2 * work.found.contacts.shape[0], 2 * work.broad.pairs.shape[0])
    m = int(work.memory.nprev[0])
    new.memory.prev_key[:m], new.memory.prev_slip[:m] = work.memory.prev_key[:m], work.memory.prev_slip[:m]
    new.memory.nprev[0] = m
    new.broad.order[:] = work.broad.order
    rebuild_table(new.memory.table, new.memory.prev_key, m)
    return new
