"""Collision detection for contact: narrow phase between primitive pairs, AABBs and a broad
phase (sweep and prune for small scenes, a uniform grid for large ones). Allocation-free numba
kernels over tuples and caller arrays.

Geometry, as the kernels take it: (code, size, R, p)

- code: PLANE, SPHERE, CAPSULE, CYLINDER or BOX;
- size (3-tuple, m): plane unused; sphere (radius, 0, 0); capsule and cylinder (radius,
  half_length, 0) along local z; box (hx, hy, hz) half extents;
- R: world rotation, 9-tuple row-major; p: world position, 3-tuple. A plane passes through p
  with outward normal R's third column (local +z) and is the solid half-space below it.

Contact rows (CONTACT_WIDTH = 8 floats): [px, py, pz, nx, ny, nz, gap, feature]

- n: unit normal from geometry a to geometry b; gap: signed distance (m, < 0 in penetration);
- witness points: witness_b = witness_a + gap n, point = (witness_a + witness_b) / 2, so
  witness_a = point - gap/2 n; when separated witness_a is on a's surface, witness_b on b's;
- feature: a small non-negative integer (as float) naming the contact inside its pair, kept
  while the same physical contact persists (box corner, clipped vertex labels, segment end...).

Algorithms: closed forms for the plane, sphere and capsule pairs (segment-segment closest
points as in Ericson, Real-Time Collision Detection, 5.1.9); segment-box distance by exact
minimisation of the piecewise quadratic squared distance; box-box by the separating axis test
over 15 axes (Gottschalk et al., OBBTree), face contacts clipped as the intersection of the
incident face with the reference face (vertices of each inside the other and edge crossings,
labelled by the two edges that meet there, as Box2D's feature pairs), reduced to four points;
exact distance of separated boxes from all vertex-box and edge-edge pairs.

Exact (to rounding): all separated distances and witness points; penetration of the plane,
sphere and capsule pairs, sphere-box, and capsule-box while the segment stays outside the box.
Approximate: box-box penetration (face axes win over edge axes unless 5 % better, so the depth
may be up to ~5 % deeper than the least penetration), capsule-box once the segment enters the
box (deepest point depth along the segment, not the least translation).
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels.spatial import add, cross, dot, jit, jit_general, mul_mtv, mul_mv, scale, sub

PLANE, SPHERE, CAPSULE, CYLINDER, BOX = 0, 1, 2, 3, 4
#: floats per contact row: point (3), normal a -> b (3), gap, feature
CONTACT_WIDTH = 8
#: most contacts one pair writes
MAX_PAIR_CONTACTS = 4
#: floats per AABB row: min (3), max (3)
AABB_WIDTH = 6

# feature code bases of the box-box contacts (see _box_box)
_F_EDGE_EDGE = 4608  # + 16 (3 i + j) + 4 edge-of-A signs + edge-of-B signs
_F_VERTEX_A = 4752  # + corner of A (separated boxes, closest feature)
_F_VERTEX_B = 4760  # + corner of B
_F_EDGES = 4768  # + 12 edge of A + edge of B
INF = math.inf
# Helpers that some caller passes a constant integer or flag (a corner index, row 0, an axis) are
# `jit_general`: one compiled copy, not one per constant.

# ---------------------------------------------------------------- small helpers


@jit
def _xaxis(R):
    return (R[0], R[3], R[6])


@jit
def _yaxis(R):
    return (R[1], R[4], R[7])


@jit
def _zaxis(R):
    return (R[2], R[5], R[8])


@jit_general
def _axis(R, k):
    """Column k of R (k a run-time integer)."""
    return (R[k], R[3 + k], R[6 + k])


@jit
def _clamp(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


@jit
def _sgn(x):
    return -1.0 if x < 0.0 else 1.0


@jit_general
def _put(out, row, wa, n, gap, feature):
    """Write a contact row from the witness point on a, the normal a -> b, the gap, the feature."""
    h = 0.5 * gap
    out[row, 0] = wa[0] + h * n[0]
    out[row, 1] = wa[1] + h * n[1]
    out[row, 2] = wa[2] + h * n[2]
    out[row, 3] = n[0]
    out[row, 4] = n[1]
    out[row, 5] = n[2]
    out[row, 6] = gap
    out[row, 7] = feature


@jit
def tangent_basis(n):
    """Two unit 3-tuples (t1, t2) with (t1, t2, n) orthonormal and right-handed (t1 x t2 = n),
    for a unit 3-tuple n: Duff et al. 2017, "Building an orthonormal basis, revisited"
    (continuous except across n_z = 0 with n_z < 0 -> > 0 sign changes)."""
    s = 1.0 if n[2] >= 0.0 else -1.0
    a = -1.0 / (s + n[2])
    b = n[0] * n[1] * a
    t1 = (1.0 + s * n[0] * n[0] * a, s * b, -s * n[0])
    t2 = (b, s + n[1] * n[1] * a, -n[1])
    return t1, t2


# ---------------------------------------------------------------- points, segments, boxes


@jit
def _closest_segments(p1, d1, p2, d2):
    """Parameters (s, t) in [0, 1] of the closest points p1 + s d1, p2 + t d2 of two segments
    (Ericson 5.1.9; parallel segments: s = 0 unless clamped)."""
    r = sub(p1, p2)
    a = dot(d1, d1)
    e = dot(d2, d2)
    f = dot(d2, r)
    if a <= 0.0 and e <= 0.0:
        return 0.0, 0.0
    if a <= 0.0:
        return 0.0, _clamp(f / e, 0.0, 1.0)
    c = dot(d1, r)
    if e <= 0.0:
        return _clamp(-c / a, 0.0, 1.0), 0.0
    b = dot(d1, d2)
    den = a * e - b * b
    s = _clamp((b * f - c * e) / den, 0.0, 1.0) if den > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = _clamp(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t = 1.0
        s = _clamp((b - c) / a, 0.0, 1.0)
    return s, t


@jit
def _point_box(q, h):
    """A point q against the box |x_i| <= h_i (local coordinates): (closest surface point,
    signed distance, outward unit normal there). Inside: the nearest face."""
    c = (_clamp(q[0], -h[0], h[0]), _clamp(q[1], -h[1], h[1]), _clamp(q[2], -h[2], h[2]))
    d = sub(q, c)
    d2 = dot(d, d)
    if d2 > 0.0:
        r = math.sqrt(d2)
        return c, r, scale(d, 1.0 / r)
    e0, e1, e2 = h[0] - abs(q[0]), h[1] - abs(q[1]), h[2] - abs(q[2])
    if e0 <= e1 and e0 <= e2:
        s = _sgn(q[0])
        return (s * h[0], q[1], q[2]), -e0, (s, 0.0, 0.0)
    if e1 <= e2:
        s = _sgn(q[1])
        return (q[0], s * h[1], q[2]), -e1, (0.0, s, 0.0)
    s = _sgn(q[2])
    return (q[0], q[1], s * h[2]), -e2, (0.0, 0.0, s)


@jit
def _dist2_box(q, h):
    """Squared distance of local point q to the box |x_i| <= h_i (0 inside)."""
    x = max(abs(q[0]) - h[0], 0.0)
    y = max(abs(q[1]) - h[1], 0.0)
    z = max(abs(q[2]) - h[2], 0.0)
    return x * x + y * y + z * z


@jit
def _depth_box(q, h):
    """max_i (|q_i| - h_i): the signed distance of a local point inside the box (convex)."""
    return max(abs(q[0]) - h[0], max(abs(q[1]) - h[1], abs(q[2]) - h[2]))


@jit
def _breakpoint(c, d, h, H):
    """Parameters t in [-H, H] where c + t d crosses the slab planes -h and +h (or -H)."""
    if d == 0.0:
        return -H, -H
    return _clamp((-h - c) / d, -H, H), _clamp((h - c) / d, -H, H)


@jit
def _segment_box(c, d, H, h):
    """Closest parameter t in [-H, H] of the segment c + t d (local, d unit) to the box
    |x_i| <= h_i, and its squared distance; if the segment meets the box, the t of deepest
    point depth (min of max_i |x_i| - h_i) and that depth (<= 0) instead. Exact: the squared
    distance is a convex piecewise quadratic in t, minimised in closed form on each piece."""
    b0, b1 = _breakpoint(c[0], d[0], h[0], H)
    b2, b3 = _breakpoint(c[1], d[1], h[1], H)
    b4, b5 = _breakpoint(c[2], d[2], h[2], H)
    T = (-H, H, b0, b1, b2, b3, b4, b5)
    best_t, best = -H, _dist2_box(add(c, scale(d, -H)), h)
    f = _dist2_box(add(c, scale(d, H)), h)
    if f < best:
        best_t, best = H, f
    for k in range(8):
        ta = T[k]
        tb = INF
        for m in range(8):
            if T[m] > ta and T[m] < tb:
                tb = T[m]
        if tb == INF:
            continue
        tm = 0.5 * (ta + tb)
        qm = add(c, scale(d, tm))
        a2 = 0.0
        a1 = 0.0
        for i in range(3):
            if abs(qm[i]) > h[i]:
                off = c[i] - _sgn(qm[i]) * h[i]
                a2 += d[i] * d[i]
                a1 += d[i] * off
        t = ta if a2 <= 0.0 else _clamp(-a1 / a2, ta, tb)
        f = _dist2_box(add(c, scale(d, t)), h)
        if f < best or (f == best and t < best_t):
            best_t, best = t, f
    if best > 0.0:
        return best_t, best
    # the segment meets the box: minimise the point depth, convex piecewise linear in t;
    # candidates are the ends, the kinks of |x_i| and the crossings of two slab depths
    best_t, best = -H, _depth_box(add(c, scale(d, -H)), h)
    for k in range(17):
        if k == 0:
            t = H
        elif k < 4:
            i = k - 1
            if d[i] == 0.0:
                continue
            t = -c[i] / d[i]
        else:
            m = k - 4  # 12 cases: axis pair (3) x signs (4)
            pair, sg = m // 4, m % 4
            i = 0 if pair < 2 else 1
            j = 1 if pair == 0 else 2
            si = 1.0 if sg & 1 else -1.0
            sj = 1.0 if sg & 2 else -1.0
            den = si * d[i] - sj * d[j]
            if den == 0.0:
                continue
            t = ((sj * c[j] - h[j]) - (si * c[i] - h[i])) / den
        t = _clamp(t, -H, H)
        g = _depth_box(add(c, scale(d, t)), h)
        if g < best:
            best_t, best = t, g
    return best_t, best


# ---------------------------------------------------------------- plane pairs


@jit
def _plane_point(n, pp, c, r, margin, out, row, feature):
    """Plane (normal n through pp) against a sphere of radius r at c: 0 or 1 contact."""
    d = dot(sub(c, pp), n)
    gap = d - r
    if gap >= margin:
        return 0
    _put(out, row, sub(c, scale(n, d)), n, gap, feature)
    return 1


@jit
def _plane_sphere(Ra, pa, sb, Rb, pb, margin, out, row):
    return _plane_point(_zaxis(Ra), pa, pb, sb[0], margin, out, row, 0.0)


@jit
def _plane_capsule(Ra, pa, sb, Rb, pb, margin, out, row):
    n, z = _zaxis(Ra), scale(_zaxis(Rb), sb[1])
    k = _plane_point(n, pa, sub(pb, z), sb[0], margin, out, row, 0.0)
    return k + _plane_point(n, pa, add(pb, z), sb[0], margin, out, row + k, 1.0)


@jit_general
def _box_corner(R, p, h, k):
    """World position of box corner k: bit 0, 1, 2 of k set = +h_x, +h_y, +h_z."""
    x = h[0] if k & 1 else -h[0]
    y = h[1] if k & 2 else -h[1]
    z = h[2] if k & 4 else -h[2]
    return add(p, mul_mv(R, (x, y, z)))


@jit
def _deepest_four(n, pa, pts, margin, out, row):
    """Contacts of the (up to) 4 of 8 candidate points `pts` deepest below the plane (normal n through
    pa) and below the margin, deepest first; feature = the point's index."""
    used = 0
    count = 0
    for _ in range(4):
        best, kb = margin, -1
        for k in range(8):
            if used & (1 << k):
                continue
            g = dot(sub(pts[k], pa), n)
            if g < best:
                best, kb = g, k
        if kb < 0:
            break
        used |= 1 << kb
        _put(out, row + count, sub(pts[kb], scale(n, best)), n, best, float(kb))
        count += 1
    return count


@jit
def _plane_box(Ra, pa, sb, Rb, pb, margin, out, row):
    """The (up to) 4 deepest box corners below the margin, deepest first; feature = corner."""
    corners = (_box_corner(Rb, pb, sb, 0), _box_corner(Rb, pb, sb, 1), _box_corner(Rb, pb, sb, 2),
               _box_corner(Rb, pb, sb, 3), _box_corner(Rb, pb, sb, 4), _box_corner(Rb, pb, sb, 5),
               _box_corner(Rb, pb, sb, 6), _box_corner(Rb, pb, sb, 7))
    return _deepest_four(_zaxis(Ra), pa, corners, margin, out, row)


@jit_general
def _cylinder_rim(a, e1, e2, c, h, r, k):
    """Rim point k of a cylinder: cap k // 4 (0: -h, 1: +h), direction e1, e2, -e1, -e2."""
    j = k % 4
    u = e1 if j == 0 else (e2 if j == 1 else (scale(e1, -1.0) if j == 2 else scale(e2, -1.0)))
    return add(add(c, scale(a, h if k >= 4 else -h)), scale(u, r))


@jit
def _plane_cylinder(Ra, pa, sb, Rb, pb, margin, out, row):
    """Four rim points per cap at 90 degrees, e1 along the plane normal's downward direction in
    the cap plane (the cylinder's local x when tilted less than 1e-3 rad, so that a cylinder
    standing flat keeps its points; the depth is then at most 0.3 r sin(tilt) short). The 4
    deepest below the margin; feature = 4 cap + rim index (0..7)."""
    n, a = _zaxis(Ra), _zaxis(Rb)
    r, h = sb[0], sb[1]
    u = add(scale(n, -1.0), scale(a, dot(n, a)))
    lu = math.sqrt(dot(u, u))
    e1 = scale(u, 1.0 / lu) if lu > 1e-3 else _xaxis(Rb)
    e2 = cross(a, e1)
    rim = (_cylinder_rim(a, e1, e2, pb, h, r, 0), _cylinder_rim(a, e1, e2, pb, h, r, 1),
           _cylinder_rim(a, e1, e2, pb, h, r, 2), _cylinder_rim(a, e1, e2, pb, h, r, 3),
           _cylinder_rim(a, e1, e2, pb, h, r, 4), _cylinder_rim(a, e1, e2, pb, h, r, 5),
           _cylinder_rim(a, e1, e2, pb, h, r, 6), _cylinder_rim(a, e1, e2, pb, h, r, 7))
    return _deepest_four(n, pa, rim, margin, out, row)


# ---------------------------------------------------------------- sphere and capsule pairs


@jit
def _sphere_gap(ca, ra, cb, rb):
    d = sub(cb, ca)
    return math.sqrt(dot(d, d)) - ra - rb


@jit
def _spheres(ca, ra, cb, rb, margin, out, row, feature):
    """Spheres (ca, ra) and (cb, rb): 0 or 1 contact (coincident centres: normal +z)."""
    d = sub(cb, ca)
    dist = math.sqrt(dot(d, d))
    gap = dist - ra - rb
    if gap >= margin:
        return 0
    n = scale(d, 1.0 / dist) if dist > 0.0 else (0.0, 0.0, 1.0)
    _put(out, row, add(ca, scale(n, ra)), n, gap, feature)
    return 1


@jit
def _sphere_sphere(sa, Ra, pa, sb, Rb, pb, margin, out, row):
    return _spheres(pa, sa[0], pb, sb[0], margin, out, row, 0.0)


@jit
def _sphere_capsule(sa, Ra, pa, sb, Rb, pb, margin, out, row):
    z = _zaxis(Rb)
    t = _clamp(dot(sub(pa, pb), z), -sb[1], sb[1])
    return _spheres(pa, sa[0], add(pb, scale(z, t)), sb[0], margin, out, row, 0.0)


@jit
def _capsule_capsule(sa, Ra, pa, sb, Rb, pb, margin, out, row):
    """Closest points of the segments (feature 0). Nearly parallel (sin^2 < 1e-6) overlapping
    segments: the two ends of the overlap (features 1, 2), plus feature 0 if it is deeper."""
    za, zb = _zaxis(Ra), _zaxis(Rb)
    ra, ha, rb, hb = sa[0], sa[1], sb[0], sb[1]
    a0, b0 = sub(pa, scale(za, ha)), sub(pb, scale(zb, hb))
    da, db = scale(za, 2.0 * ha), scale(zb, 2.0 * hb)
    s, t = _closest_segments(a0, da, b0, db)
    qa, qb = add(a0, scale(da, s)), add(b0, scale(db, t))
    cz = cross(za, zb)
    if ha > 0.0 and hb > 0.0 and dot(cz, cz) < 1e-6:
        u0, u1 = dot(sub(b0, pa), za), dot(sub(add(b0, db), pa), za)
        lo, hi = max(min(u0, u1), -ha), min(max(u0, u1), ha)
        if hi - lo > 1e-9 * (ha + hb):
            ebb = dot(db, db)
            count = 0
            gmin = INF
            for k in range(2):
                x = add(pa, scale(za, lo if k == 0 else hi))
                y = add(b0, scale(db, _clamp(dot(sub(x, b0), db) / ebb, 0.0, 1.0)))
                gmin = min(gmin, _sphere_gap(x, ra, y, rb))
                count += _spheres(x, ra, y, rb, margin, out, row + count, float(k + 1))
            if _sphere_gap(qa, ra, qb, rb) < gmin - 1e-12 * (ra + rb + ha + hb):
                count += _spheres(qa, ra, qb, rb, margin, out, row + count, 0.0)
            return count
    return _spheres(qa, ra, qb, rb, margin, out, row, 0.0)


@jit
def _sphere_box_local(c, r, Rb, pb, hb, margin, out, row, feature):
    """Sphere (c, r) against box (Rb, pb, hb): 0 or 1 contact, normal sphere -> box."""
    cl, sd, nl = _point_box(mul_mtv(Rb, sub(c, pb)), hb)
    gap = sd - r
    if gap >= margin:
        return 0
    n = scale(mul_mv(Rb, nl), -1.0)
    wb = add(pb, mul_mv(Rb, cl))
    _put(out, row, sub(wb, scale(n, gap)), n, gap, feature)
    return 1


@jit
def _sphere_box(sa, Ra, pa, sb, Rb, pb, margin, out, row):
    return _sphere_box_local(pa, sa[0], Rb, pb, sb, margin, out, row, 0.0)


@jit
def _capsule_box(sa, Ra, pa, sb, Rb, pb, margin, out, row):
    """The closest point of the segment to the box (exact; in penetration the segment point of
    deepest point depth) with feature 0, or 1 / 2 when it is the -h / +h end; then each other
    segment end as a sphere (features 1, 2), so that a capsule lying on a face gets 2 points."""
    r, H = sa[0], sa[1]
    za = _zaxis(Ra)
    c, d = mul_mtv(Rb, sub(pa, pb)), mul_mtv(Rb, za)
    t, _ = _segment_box(c, d, H, sb)
    tol = 1e-12 * (H + 1.0)
    f0 = 1.0 if t <= -H + tol else (2.0 if t >= H - tol else 0.0)
    count = _sphere_box_local(add(pa, scale(za, t)), r, Rb, pb, sb, margin, out, row, f0)
    if H > 0.0:
        if f0 != 1.0:
            count += _sphere_box_local(sub(pa, scale(za, H)), r, Rb, pb, sb, margin, out, row + count, 1.0)
        if f0 != 2.0:
            count += _sphere_box_local(add(pa, scale(za, H)), r, Rb, pb, sb, margin, out, row + count, 2.0)
    return count


# ---------------------------------------------------------------- box-box


@jit
def _box_support_axis(R, h, n):
    """Half-width of box (R, h) along unit direction n."""
    return h[0] * abs(dot(_xaxis(R), n)) + h[1] * abs(dot(_yaxis(R), n)) + h[2] * abs(dot(_zaxis(R), n))


@jit
def _box_edge(R, p, h, e):
    """Edge e (0..11) of a box: (start, direction to the end); axis e // 4, the other two
    coordinates' signs from bits of e % 4."""
    ax = e // 4
    b = e % 4
    k, m = (ax + 1) % 3, (ax + 2) % 3
    sk = h[k] if b & 1 else -h[k]
    sm = h[m] if b & 2 else -h[m]
    center = add(p, add(scale(_axis(R, k), sk), scale(_axis(R, m), sm)))
    d = scale(_axis(R, ax), h[ax])
    return sub(center, d), scale(d, 2.0)


@jit
def _boxes_closest(Ra, pa, ha, Rb, pb, hb):
    """Exact distance of two disjoint boxes: (d, witness on a, witness on b, feature), the
    minimum over the corners of each against the other box and the 144 edge pairs."""
    best = INF
    wa, wb = pa, pb
    feat = 0.0
    for k in range(8):
        x = _box_corner(Ra, pa, ha, k)
        cl, sd, _ = _point_box(mul_mtv(Rb, sub(x, pb)), hb)
        if sd < best:
            best, wa, wb, feat = sd, x, add(pb, mul_mv(Rb, cl)), float(_F_VERTEX_A + k)
        x = _box_corner(Rb, pb, hb, k)
        cl, sd, _ = _point_box(mul_mtv(Ra, sub(x, pa)), ha)
        if sd < best:
            best, wa, wb, feat = sd, add(pa, mul_mv(Ra, cl)), x, float(_F_VERTEX_B + k)
    for ea in range(12):
        a0, da = _box_edge(Ra, pa, ha, ea)
        for eb in range(12):
            b0, db = _box_edge(Rb, pb, hb, eb)
            s, t = _closest_segments(a0, da, b0, db)
            x, y = add(a0, scale(da, s)), add(b0, scale(db, t))
            v = sub(y, x)
            dd = math.sqrt(dot(v, v))
            if dd < best:
                best, wa, wb, feat = dd, x, y, float(_F_EDGES + 12 * ea + eb)
    return best, wa, wb, feat


@jit_general
def _quad_side(U, V, k, x, y):
    """Signed area of (x, y) against the edge k -> k+1 of the quad (U, V)."""
    m = (k + 1) % 4
    return (U[m] - U[k]) * (y - V[k]) - (V[m] - V[k]) * (x - U[k])


@jit_general
def _clip_candidate(k, U, V, W, hu, hv, plane, orient):
    """Candidate k (0..23) of the intersection of the incident face (quad, vertex i at
    (U[i], V[i]) in the reference face's coordinates, height W[i] above it) with the
    reference rectangle |u| <= hu, |v| <= hv: (valid, u, v, w, label code). 0..3: incident
    vertices inside the rectangle; 4..7: rectangle corners inside the quad; 8..23: crossings of
    incident edge (k - 8) // 4 with side (k - 8) % 4. Labels: incident edges 0..3, sides 4..7
    (u = +hu, v = +hv, u = -hu, v = -hv); code = 8 min + max of the two labels that meet."""
    eu, ev = 1e-9 * hu, 1e-9 * hv
    if k < 4:
        ok = abs(U[k]) <= hu + eu and abs(V[k]) <= hv + ev
        a, b = (k + 3) % 4, k
        return ok, U[k], V[k], W[k], 8 * min(a, b) + max(a, b)
    if k < 8:
        c = k - 4
        x = hu if (c == 0 or c == 3) else -hu
        y = hv if c < 2 else -hv
        ok = True
        tol = 1e-9 * (hu + hv) * (hu + hv)
        for i in range(4):
            if orient * _quad_side(U, V, i, x, y) < -tol:
                ok = False
        w = plane[0] + plane[1] * x + plane[2] * y
        a, b = 4 + c, 4 + (c + 1) % 4
        return ok, x, y, w, 8 * min(a, b) + max(a, b)
    m = (k - 8) // 4
    s = (k - 8) % 4
    n = (m + 1) % 4
    if s % 2 == 0:  # u = +-hu
        lim = hu if s == 0 else -hu
        a0, a1, b0, b1, bl = U[m], U[n], V[m], V[n], hv
    else:  # v = +-hv
        lim = hv if s == 1 else -hv
        a0, a1, b0, b1, bl = V[m], V[n], U[m], U[n], hu
    if (a0 - lim) * (a1 - lim) >= 0.0:
        return False, 0.0, 0.0, 0.0, 0
    tau = (lim - a0) / (a1 - a0)
    other = b0 + tau * (b1 - b0)
    w = W[m] + tau * (W[n] - W[m])
    ok = abs(other) <= bl
    code = 8 * m + 4 + s
    if s % 2 == 0:
        return ok, lim, other, w, code
    return ok, other, lim, w, code


@jit_general
def _face_contacts(Rr, pr, hr, i, sr, Ri, pi, hi, ref_is_b, margin, out, row):
    """Face contact: reference face i (sign sr) of box (Rr, pr, hr), incident box (Ri, pi, hi).
    Clip the incident face to the reference face, keep points below the margin, reduce to 4
    (deepest, farthest from it, largest triangle on either side). Normal a -> b."""
    nr = scale(_axis(Rr, i), sr)
    ku, kv = (i + 1) % 3, (i + 2) % 3
    Uax, Vax = _axis(Rr, ku), _axis(Rr, kv)
    hu, hv = hr[ku], hr[kv]
    rc = add(pr, scale(nr, hr[i]))
    # incident face: most anti-parallel to nr
    d0, d1, d2 = dot(nr, _axis(Ri, 0)), dot(nr, _axis(Ri, 1)), dot(nr, _axis(Ri, 2))
    j = 0 if (abs(d0) >= abs(d1) and abs(d0) >= abs(d2)) else (1 if abs(d1) >= abs(d2) else 2)
    dj = d0 if j == 0 else (d1 if j == 1 else d2)
    sj = -_sgn(dj)
    nI = scale(_axis(Ri, j), sj)
    fc = add(pi, scale(nI, hi[j]))
    Ik, Il = _axis(Ri, (j + 1) % 3), _axis(Ri, (j + 2) % 3)
    hk, hl = hi[(j + 1) % 3], hi[(j + 2) % 3]
    v0 = sub(add(fc, add(scale(Ik, hk), scale(Il, hl))), rc)
    v1 = sub(add(fc, add(scale(Ik, -hk), scale(Il, hl))), rc)
    v2 = sub(add(fc, add(scale(Ik, -hk), scale(Il, -hl))), rc)
    v3 = sub(add(fc, add(scale(Ik, hk), scale(Il, -hl))), rc)
    U = (dot(v0, Uax), dot(v1, Uax), dot(v2, Uax), dot(v3, Uax))
    V = (dot(v0, Vax), dot(v1, Vax), dot(v2, Vax), dot(v3, Vax))
    W = (dot(v0, nr), dot(v1, nr), dot(v2, nr), dot(v3, nr))
    # the incident plane as w = c0 + cu u + cv v (|nI . nr| >= 1/sqrt(3))
    nu, nv, nw = dot(nI, Uax), dot(nI, Vax), dot(nI, nr)
    fu, fv, fw = dot(sub(fc, rc), Uax), dot(sub(fc, rc), Vax), dot(sub(fc, rc), nr)
    plane = (fw + (nu * fu + nv * fv) / nw, -nu / nw, -nv / nw)
    orient = _sgn(_quad_side(U, V, 0, U[2], V[2]))
    # reduction to 4: k0 deepest, k1 farthest from k0, k2 / k3 largest areas either side
    k0, w0 = -1, margin
    for k in range(24):
        ok, u, v, w, _ = _clip_candidate(k, U, V, W, hu, hv, plane, orient)
        if ok and w < w0:
            k0, w0 = k, w
    if k0 < 0:
        return 0
    _, u0, v0_, _, _ = _clip_candidate(k0, U, V, W, hu, hv, plane, orient)
    scale2 = (hu + hv) * (hu + hv)
    k1, best = -1, 1e-12 * scale2
    for k in range(24):
        ok, u, v, w, _ = _clip_candidate(k, U, V, W, hu, hv, plane, orient)
        e = (u - u0) * (u - u0) + (v - v0_) * (v - v0_)
        if ok and w < margin and e > best:
            k1, best = k, e
    k2, k3 = -1, -1
    if k1 >= 0:
        _, u1, v1_, _, _ = _clip_candidate(k1, U, V, W, hu, hv, plane, orient)
        amax, amin = 1e-12 * scale2, -1e-12 * scale2
        for k in range(24):
            ok, u, v, w, _ = _clip_candidate(k, U, V, W, hu, hv, plane, orient)
            if not ok or w >= margin:
                continue
            area = (u1 - u0) * (v - v0_) - (v1_ - v0_) * (u - u0)
            if area > amax:
                k2, amax = k, area
            if area < amin:
                k3, amin = k, area
    base = 64.0 * ((2 * j + (1 if sj > 0 else 0)) + 6.0 * ((2 * i + (1 if sr > 0 else 0)) + 6.0 * (1.0 if ref_is_b else 0.0)))
    n = scale(nr, -1.0) if ref_is_b else nr
    count = 0
    for q in range(4):
        k = k0 if q == 0 else (k1 if q == 1 else (k2 if q == 2 else k3))
        if k < 0:
            continue
        _, u, v, w, code = _clip_candidate(k, U, V, W, hu, hv, plane, orient)
        xr = add(rc, add(scale(Uax, u), scale(Vax, v)))  # on the reference face
        xi = add(xr, scale(nr, w))  # on the incident face
        _put(out, row + count, xi if ref_is_b else xr, n, w, base + code)
        count += 1
    return count


@jit
def _box_box(sa, Ra, pa, sb, Rb, pb, margin, out, row):
    """Box-box by the separating axis test. Face axis (preferred unless an edge axis separates
    clearly better): clipped face contact. Edge axis in penetration: one point at the closest
    points of the two edges. Separated boxes: the exact closest features are added when they
    are closer than the face contact's points (or there is none)."""
    T = sub(pb, pa)
    L = min(min(sa[0], min(sa[1], sa[2])), min(sb[0], min(sb[1], sb[2])))
    scl = sa[0] + sa[1] + sa[2] + sb[0] + sb[1] + sb[2]
    smax = -INF
    fa, fa_s, fa_sg = -1, -INF, 1.0
    fb, fb_s, fb_sg = -1, -INF, 1.0
    for k in range(3):
        A = _axis(Ra, k)
        t = dot(T, A)
        s = abs(t) - sa[k] - _box_support_axis(Rb, sb, A)
        smax = max(smax, s)
        if s > fa_s:
            fa, fa_s, fa_sg = k, s, _sgn(t)
        B = _axis(Rb, k)
        t = dot(T, B)
        s = abs(t) - sb[k] - _box_support_axis(Ra, sa, B)
        smax = max(smax, s)
        if s > fb_s:
            fb, fb_s, fb_sg = k, s, _sgn(t)
    ee, ee_s, ee_n = -1, -INF, (0.0, 0.0, 1.0)
    for m in range(9):
        A, B = _axis(Ra, m // 3), _axis(Rb, m % 3)
        Lx = cross(A, B)
        ln = math.sqrt(dot(Lx, Lx))
        if ln < 1e-6:
            continue
        Lx = scale(Lx, 1.0 / ln)
        t = dot(T, Lx)
        s = abs(t) - _box_support_axis(Ra, sa, Lx) - _box_support_axis(Rb, sb, Lx)
        smax = max(smax, s)
        if s > ee_s:
            ee, ee_s, ee_n = m, s, scale(Lx, _sgn(t))
    if smax >= margin:
        return 0
    # axis choice with hysteresis: of two nearly equal face axes the larger face is the
    # reference (the smaller one's corners are then the contacts), else A's; an edge pair only
    # when it separates clearly better
    tol = 0.02 * abs(fa_s) + 1e-4 * L
    area_a = sa[(fa + 1) % 3] * sa[(fa + 2) % 3]
    area_b = sb[(fb + 1) % 3] * sb[(fb + 2) % 3]
    use_b = fb_s > fa_s + tol or (fb_s >= fa_s - tol and area_b > area_a)
    face_s = fb_s if use_b else fa_s
    use_edge = ee >= 0 and ee_s > face_s + 0.05 * abs(face_s) + 1e-3 * L
    count = 0
    if smax > 0.0:
        d, wa, wb, feat = _boxes_closest(Ra, pa, sa, Rb, pb, sb)
        if d >= margin:
            return 0
        gmin = INF
        if not use_edge:
            if use_b:
                count = _face_contacts(Rb, pb, sb, fb, -fb_sg, Ra, pa, sa, True, margin, out, row)
            else:
                count = _face_contacts(Ra, pa, sa, fa, fa_sg, Rb, pb, sb, False, margin, out, row)
            for q in range(count):
                gmin = min(gmin, out[row + q, 6])
        if count == 0 or d < gmin - 1e-12 * scl:
            if count == MAX_PAIR_CONTACTS:
                qmax = 0
                for q in range(count):
                    if out[row + q, 6] > out[row + qmax, 6]:
                        qmax = q
                for c in range(CONTACT_WIDTH):
                    out[row + qmax, c] = out[row + count - 1, c]
                count -= 1
            v = sub(wb, wa)
            _put(out, row + count, wa, scale(v, 1.0 / d), d, feat)
            count += 1
        return count
    if not use_edge:
        if use_b:
            count = _face_contacts(Rb, pb, sb, fb, -fb_sg, Ra, pa, sa, True, margin, out, row)
        else:
            count = _face_contacts(Ra, pa, sa, fa, fa_sg, Rb, pb, sb, False, margin, out, row)
        if count > 0 or ee < 0:
            return count
    # edge-edge (also when a face axis gave an empty clip): the supporting edges of A along +n and of B along -n
    i, j = ee // 3, ee % 3
    n = ee_n
    ia, ib = (i + 1) % 3, (i + 2) % 3
    ja, jb = (j + 1) % 3, (j + 2) % 3
    s1, s2 = _sgn(dot(n, _axis(Ra, ia))), _sgn(dot(n, _axis(Ra, ib)))
    s3, s4 = -_sgn(dot(n, _axis(Rb, ja))), -_sgn(dot(n, _axis(Rb, jb)))
    ca = add(pa, add(scale(_axis(Ra, ia), s1 * sa[ia]), scale(_axis(Ra, ib), s2 * sa[ib])))
    cb = add(pb, add(scale(_axis(Rb, ja), s3 * sb[ja]), scale(_axis(Rb, jb), s4 * sb[jb])))
    da, db = scale(_axis(Ra, i), sa[i]), scale(_axis(Rb, j), sb[j])
    a0, b0 = sub(ca, da), sub(cb, db)
    s, t = _closest_segments(a0, scale(da, 2.0), b0, scale(db, 2.0))
    x = add(a0, scale(da, 2.0 * s))
    y = add(b0, scale(db, 2.0 * t))
    mid = scale(add(x, y), 0.5)
    bits = (1 if s1 > 0 else 0) + 2 * (1 if s2 > 0 else 0) + 4 * (1 if s3 > 0 else 0) + 8 * (1 if s4 > 0 else 0)
    _put(out, row, sub(mid, scale(n, 0.5 * ee_s)), n, ee_s, float(_F_EDGE_EDGE + 16 * ee + bits))
    return 1


# ---------------------------------------------------------------- dispatch


@jit
def supported(ca, cb):
    """Whether `collide` handles shape codes ca and cb (in either order)."""
    lo, hi = min(ca, cb), max(ca, cb)
    if lo == PLANE:
        return hi <= BOX
    if lo == SPHERE:
        return hi == SPHERE or hi == CAPSULE or hi == BOX
    if lo == CAPSULE:
        return hi == CAPSULE or hi == BOX
    return lo == BOX and hi == BOX


@jit_general
def _collide_ordered(ca, sa, Ra, pa, cb, sb, Rb, pb, margin, out, row):
    """collide for ca <= cb."""
    if ca == PLANE:
        if cb == PLANE:
            return 0
        if cb == SPHERE:
            return _plane_sphere(Ra, pa, sb, Rb, pb, margin, out, row)
        if cb == CAPSULE:
            return _plane_capsule(Ra, pa, sb, Rb, pb, margin, out, row)
        if cb == CYLINDER:
            return _plane_cylinder(Ra, pa, sb, Rb, pb, margin, out, row)
        if cb == BOX:
            return _plane_box(Ra, pa, sb, Rb, pb, margin, out, row)
    elif ca == SPHERE:
        if cb == SPHERE:
            return _sphere_sphere(sa, Ra, pa, sb, Rb, pb, margin, out, row)
        if cb == CAPSULE:
            return _sphere_capsule(sa, Ra, pa, sb, Rb, pb, margin, out, row)
        if cb == BOX:
            return _sphere_box(sa, Ra, pa, sb, Rb, pb, margin, out, row)
    elif ca == CAPSULE:
        if cb == CAPSULE:
            return _capsule_capsule(sa, Ra, pa, sb, Rb, pb, margin, out, row)
        if cb == BOX:
            return _capsule_box(sa, Ra, pa, sb, Rb, pb, margin, out, row)
    elif ca == BOX and cb == BOX:
        return _box_box(sa, Ra, pa, sb, Rb, pb, margin, out, row)
    return -1


@jit_general
def collide(ca, sa, Ra, pa, cb, sb, Rb, pb, margin, out, row):
    """Contacts between geometry a (ca, sa, Ra, pa) and geometry b (see the module docstring).

    Writes up to MAX_PAIR_CONTACTS rows out[row:row + 4, :CONTACT_WIDTH] (out a 2-D float64
    array), only contacts with gap < margin (m), normals from a to b. Returns the count, or -1
    for an unsupported pair (cylinder with anything but a plane)."""
    if ca <= cb:
        return _collide_ordered(ca, sa, Ra, pa, cb, sb, Rb, pb, margin, out, row)
    count = _collide_ordered(cb, sb, Rb, pb, ca, sa, Ra, pa, margin, out, row)
    for k in range(row, row + max(count, 0)):
        out[k, 3] = -out[k, 3]
        out[k, 4] = -out[k, 4]
        out[k, 5] = -out[k, 5]
    return count


# ---------------------------------------------------------------- bounding boxes, broad phase


@jit
def aabb(c, s, R, p, margin, out, row):
    """World AABB of a geometry inflated by margin (m): out[row, :6] = [min xyz, max xyz].

    Planes: -inf / +inf on every axis, except that a normal exactly along +-x, +-y or +-z
    bounds the solid side on that axis (normal +z: max z = p_z + margin)."""
    if c == PLANE:
        lo0, lo1, lo2, hi0, hi1, hi2 = -INF, -INF, -INF, INF, INF, INF
        n = _zaxis(R)
        if n[1] == 0.0 and n[2] == 0.0:
            if n[0] > 0.0:
                hi0 = p[0] + margin
            else:
                lo0 = p[0] - margin
        elif n[0] == 0.0 and n[2] == 0.0:
            if n[1] > 0.0:
                hi1 = p[1] + margin
            else:
                lo1 = p[1] - margin
        elif n[0] == 0.0 and n[1] == 0.0:
            if n[2] > 0.0:
                hi2 = p[2] + margin
            else:
                lo2 = p[2] - margin
        out[row, 0], out[row, 1], out[row, 2] = lo0, lo1, lo2
        out[row, 3], out[row, 4], out[row, 5] = hi0, hi1, hi2
        return
    for i in range(3):
        a = (R[3 * i], R[3 * i + 1], R[3 * i + 2])  # row i: the axes' i-th components
        if c == SPHERE:
            e = s[0]
        elif c == CAPSULE:
            e = s[1] * abs(a[2]) + s[0]
        elif c == CYLINDER:
            e = s[1] * abs(a[2]) + s[0] * math.sqrt(max(0.0, 1.0 - a[2] * a[2]))
        else:
            e = s[0] * abs(a[0]) + s[1] * abs(a[1]) + s[2] * abs(a[2])
        out[row, i] = p[i] - e - margin
        out[row, 3 + i] = p[i] + e + margin


@jit_general
def _heapsort(boxes, n, order, axis):
    """Sort order[:n] by boxes[order, axis] (in place)."""
    for start in range(n // 2 - 1, -1, -1):
        _sift(boxes, order, start, n, axis)
    for end in range(n - 1, 0, -1):
        order[0], order[end] = order[end], order[0]
        _sift(boxes, order, 0, end, axis)


@jit_general
def _sift(boxes, order, root, end, axis):
    while True:
        child = 2 * root + 1
        if child >= end:
            return
        if child + 1 < end and boxes[order[child + 1], axis] > boxes[order[child], axis]:
            child += 1
        if boxes[order[child], axis] > boxes[order[root], axis]:
            order[root], order[child] = order[child], order[root]
            root = child
        else:
            return


@jit_general
def _sort_order(boxes, n, order, axis):
    """Insertion sort of order[:n] by the min along axis (linear when nearly sorted: last step's
    order); falls back to heapsort after 8 n + 64 moves."""
    budget = 8 * n + 64
    moves = 0
    for a in range(1, n):
        i = order[a]
        key = boxes[i, axis]
        b = a - 1
        while b >= 0 and boxes[order[b], axis] > key:
            order[b + 1] = order[b]
            b -= 1
        moves += a - 1 - b
        order[b + 1] = i
        if moves > budget:
            _heapsort(boxes, n, order, axis)
            return


#: scenes of at most this many boxes use the sweep and prune, larger ones the uniform grid
SWEEP_MAX = 48
#: larger scenes sweep when the best axis promises at most this many neighbours per box, else use the grid
SWEEP_NEIGHBOURS = 48.0
#: grid cell edge / median of the boxes' largest extents
CELL_SCALE = 1.5
#: a box spanning more cells than this along an axis (or not finite) is tested against every box
SPAN_MAX = 4
#: grid entries (box, cell) budgeted per box; boxes past the budget are tested against every box
ENTRIES_PER_BOX = 16
_KEY_BITS = 21
_KEY_MASK = (1 << _KEY_BITS) - 1
_COORD_LIMIT = float(1 << 50)  # cell coordinates beyond this: the box is tested against every box
_GOLDEN = -7046029254386353131  # 0x9E3779B97F4A7C15 as a signed 64-bit integer


@jit
def _grid_sizes(n):
    """(entry budget, largest hash table: a power of two, at least twice the entries) for n boxes."""
    e = ENTRIES_PER_BOX * n + 64
    t = 64
    while t < 2 * e:
        t *= 2
    return e, t


@jit
def broad_work_size(nbox):
    """Length of the int64 work array `broad_phase` needs for nbox boxes (1 when it sweeps)."""
    if nbox <= SWEEP_MAX:
        return 1
    e, t = _grid_sizes(nbox)
    return 9 * nbox + 2 * e + t + 1


@jit
def broad_phase(boxes, nbox, is_static, order, pairs, work=None):
    """Candidate pairs of overlapping AABB rows boxes[:nbox] ([min, max], closed intervals on all
    3 axes): pairs (i, j), i < j, written into pairs (cap, 2) int64; returns their number, or
    -number when it exceeds the capacity (only the first cap were written: grow pairs and call
    again); rows past the count are scratch. is_static: bool (nbox,), static-static pairs are
    skipped. Boxes with infinite sides (planes) pair with every box they overlap.

    order: int64 (nbox,) permutation, last call's order (arange on the first call), updated in
    place. work: int64 array of broad_work_size(nbox), scratch (None or shorter: allocated per
    call, so pass one in a loop). Up to SWEEP_MAX boxes: sweep and prune along x (`_sweep`, order
    kept sorted by min x: insertion sort, linear from last step's order). More: the sweep along
    the axis of fewest expected neighbours when that is at most SWEEP_NEIGHBOURS per box (spread
    out scenes: rows, layers), else a uniform grid (`_grid`, time linear in the boxes for boxes of
    comparable sizes, order untouched)."""
    if nbox <= SWEEP_MAX:
        return _sweep(boxes, nbox, is_static, order, pairs, 0)
    axis, neighbours = _sweep_axis(boxes, nbox)
    if neighbours <= SWEEP_NEIGHBOURS:
        return _sweep(boxes, nbox, is_static, order, pairs, axis)
    if work is None:  # noqa: SIM108 - a branch numba prunes when work is omitted
        w = np.empty(broad_work_size(nbox), np.int64)
    else:
        w = work
    if w.shape[0] < broad_work_size(nbox):
        w = np.empty(broad_work_size(nbox), np.int64)
    count = _grid(boxes, nbox, is_static, pairs, w)
    if count == _NO_GRID:
        return _sweep(boxes, nbox, is_static, order, pairs, axis)
    return count


@jit
def _sweep_axis(boxes, n):
    """(axis, expected neighbours per box) of the best sweep: for each axis, the finite boxes'
    count times their mean extent over the spread of their centres plus that extent (the share of
    boxes whose interval meets a given one's, for centres spread evenly)."""
    best, best_axis = INF, 0
    for a in range(3):
        lo, hi, total, m = INF, -INF, 0.0, 0
        for i in range(n):
            e = boxes[i, 3 + a] - boxes[i, a]
            if e < INF:
                c = boxes[i, a] + boxes[i, 3 + a]
                lo, hi = min(lo, c), max(hi, c)
                total += e
                m += 1
        if m == 0:
            return 0, 0.0
        mean = total / m
        k = m * mean / (0.5 * (hi - lo) + mean) if mean > 0.0 else 0.0
        if k < best:
            best, best_axis = k, a
    return best_axis, best


@jit_general
def _sweep(boxes, nbox, is_static, order, pairs, axis):
    """broad_phase by sweep and prune along axis: order (a permutation of 0..nbox-1, last call's
    order) is sorted by the min along axis in place, then each box is tested against those that
    start before it ends. About n^(2/3) neighbours per box in a cubic pile: for small or spread
    out scenes. Infinite boxes (planes) sort first and sweep against everything."""
    _sort_order(boxes, nbox, order, axis)
    a1, a2 = (axis + 1) % 3, (axis + 2) % 3
    cap = pairs.shape[0]
    count = 0
    for a in range(nbox):
        i = order[a]
        amax, y0, y1, z0, z1 = boxes[i, 3 + axis], boxes[i, a1], boxes[i, 3 + a1], boxes[i, a2], boxes[i, 3 + a2]
        si = is_static[i]
        for b in range(a + 1, nbox):
            j = order[b]
            if boxes[j, axis] > amax:
                break
            # branch-free: write the pair at the next row always and advance only on overlap
            # (the test's outcome is unpredictable among sweep neighbours)
            ov = ((y0 <= boxes[j, 3 + a1]) & (boxes[j, a1] <= y1) & (z0 <= boxes[j, 3 + a2]) & (boxes[j, a2] <= z1)
                  & ~(si & is_static[j]))
            if count < cap:
                pairs[count, 0] = min(i, j)
                pairs[count, 1] = max(i, j)
            count += 1 if ov else 0
    return count if count <= cap else -count


_NO_GRID = -(1 << 62)  # _grid's answer when no cell size exists (every box infinite or a point)


@jit_general
def _select(a, m, k):
    """The k-th smallest of a[:m] (0-based; a reordered in place): Hoare's quickselect."""
    lo, hi = 0, m - 1
    while lo < hi:
        mid = (lo + hi) // 2  # median of three as pivot
        x, y, z = a[lo], a[mid], a[hi]
        pivot = max(min(x, y), min(max(x, y), z))
        i, j = lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return a[k]
    return a[k]


@jit
def _key(cx, cy, cz):
    """A cell's packed coordinates (each modulo 2^21: cells that far apart share a key, harmless
    as boxes in the grid span at most SPAN_MAX cells)."""
    return ((cx & _KEY_MASK) << (2 * _KEY_BITS)) | ((cy & _KEY_MASK) << _KEY_BITS) | (cz & _KEY_MASK)


@jit
def _bucket(key, bits):
    """Hash table slot of a packed cell key (Fibonacci hashing: the top bits of key * golden)."""
    return ((key * _GOLDEN) >> (64 - bits)) & ((1 << bits) - 1)


@jit
def _grid(boxes, n, is_static, pairs, work):
    """broad_phase on a uniform grid of cell edge h = CELL_SCALE x the median largest box extent.

    Each box goes into the cells it overlaps (at most SPAN_MAX per axis and ENTRIES_PER_BOX n
    entries in all; a box beyond, or infinite, is "big": tested against every other box), the
    entries bucketed by a counting sort on a hash of the cell. Two boxes sharing a cell are tested
    in that cell only if it is the lowest cell they share (the componentwise max of their lowest
    cells), so that each pair is found once. Returns as broad_phase, or _NO_GRID."""
    ecap, tmax = _grid_sizes(n)
    ext = work[0:n].view(np.float64)
    big = work[n:2 * n]
    bigs = work[2 * n:3 * n]
    cell = work[3 * n:9 * n]  # per box: lowest cell (3), highest cell (3)
    skey = work[9 * n:9 * n + ecap]
    sbox = work[9 * n + ecap:9 * n + 2 * ecap]
    cnt = work[9 * n + 2 * ecap:9 * n + 2 * ecap + tmax + 1]
    # the cell size: median of the finite boxes' largest extents
    m = 0
    for i in range(n):
        e = max(boxes[i, 3] - boxes[i, 0], max(boxes[i, 4] - boxes[i, 1], boxes[i, 5] - boxes[i, 2]))
        if e < INF:  # False for inf and nan
            ext[m] = e
            m += 1
    if m == 0:
        return _NO_GRID
    h = CELL_SCALE * _select(ext, m, m // 2)
    if not (h > 0.0 and h < INF):
        return _NO_GRID
    inv = 1.0 / h
    # the boxes' cell ranges, and which are big
    nbig, nent = 0, 0
    for i in range(n):
        f0, f1, f2 = boxes[i, 0] * inv, boxes[i, 1] * inv, boxes[i, 2] * inv
        g0, g1, g2 = boxes[i, 3] * inv, boxes[i, 4] * inv, boxes[i, 5] * inv
        cells = 0
        if ((f0 > -_COORD_LIMIT) & (f1 > -_COORD_LIMIT) & (f2 > -_COORD_LIMIT)
                & (g0 < _COORD_LIMIT) & (g1 < _COORD_LIMIT) & (g2 < _COORD_LIMIT)):
            x0, y0, z0 = int(math.floor(f0)), int(math.floor(f1)), int(math.floor(f2))
            x1, y1, z1 = int(math.floor(g0)), int(math.floor(g1)), int(math.floor(g2))
            if x1 - x0 < SPAN_MAX and y1 - y0 < SPAN_MAX and z1 - z0 < SPAN_MAX:
                cells = (x1 - x0 + 1) * (y1 - y0 + 1) * (z1 - z0 + 1)
                cell[6 * i], cell[6 * i + 1], cell[6 * i + 2] = x0, y0, z0
                cell[6 * i + 3], cell[6 * i + 4], cell[6 * i + 5] = x1, y1, z1
        if cells == 0 or nent + cells > ecap:
            big[i] = 1
            bigs[nbig] = i
            nbig += 1
        else:
            big[i] = 0
            nent += cells
    # the entries (box, cell) by hash slot (counting sort): afterwards slot t holds [cnt[t - 1], cnt[t])
    bits = 6
    while (1 << bits) < nent:
        bits += 1
    tsize = 1 << bits
    cnt[:tsize + 1] = 0
    for i in range(n):
        if big[i]:
            continue
        for cx in range(cell[6 * i], cell[6 * i + 3] + 1):  # (no slices: each costs a reference count)
            for cy in range(cell[6 * i + 1], cell[6 * i + 4] + 1):
                for cz in range(cell[6 * i + 2], cell[6 * i + 5] + 1):
                    cnt[_bucket(_key(cx, cy, cz), bits) + 1] += 1
    for t in range(tsize):
        cnt[t + 1] += cnt[t]
    for i in range(n):
        if big[i]:
            continue
        for cx in range(cell[6 * i], cell[6 * i + 3] + 1):  # (no slices: each costs a reference count)
            for cy in range(cell[6 * i + 1], cell[6 * i + 4] + 1):
                for cz in range(cell[6 * i + 2], cell[6 * i + 5] + 1):
                    k = _key(cx, cy, cz)
                    t = _bucket(k, bits)
                    r = cnt[t]
                    skey[r], sbox[r] = k, i
                    cnt[t] = r + 1
    cap = pairs.shape[0]
    count = 0
    for a in range(nent):
        k = skey[a]
        end = cnt[_bucket(k, bits)]  # the end of a's slot
        if end == a + 1:
            continue
        i = sbox[a]
        si = is_static[i]
        lx, ly, lz, hx, hy, hz = boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3], boxes[i, 4], boxes[i, 5]
        ix, iy, iz = cell[6 * i], cell[6 * i + 1], cell[6 * i + 2]
        for b in range(a + 1, end):
            j = sbox[b]
            # branch-free, as in _sweep: overlap, the same cell (not another one in the slot), their
            # lowest common cell, not both static
            ov = ((lx <= boxes[j, 3]) & (boxes[j, 0] <= hx) & (ly <= boxes[j, 4]) & (boxes[j, 1] <= hy)
                  & (lz <= boxes[j, 5]) & (boxes[j, 2] <= hz) & (skey[b] == k)
                  & (_key(max(ix, cell[6 * j]), max(iy, cell[6 * j + 1]), max(iz, cell[6 * j + 2])) == k)
                  & ~(si & is_static[j]))
            if count < cap:
                pairs[count, 0] = min(i, j)
                pairs[count, 1] = max(i, j)
            count += 1 if ov else 0
    # big boxes against every other box (a pair of big ones from the lower index)
    for a in range(nbig):
        i = bigs[a]
        si = is_static[i]
        lx, ly, lz, hx, hy, hz = boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3], boxes[i, 4], boxes[i, 5]
        for j in range(n):
            if j == i or (big[j] != 0 and j < i):
                continue
            ov = ((lx <= boxes[j, 3]) & (boxes[j, 0] <= hx) & (ly <= boxes[j, 4]) & (boxes[j, 1] <= hy)
                  & (lz <= boxes[j, 5]) & (boxes[j, 2] <= hz) & ~(si & is_static[j]))
            if count < cap:
                pairs[count, 0] = min(i, j)
                pairs[count, 1] = max(i, j)
            count += 1 if ov else 0
    return count if count <= cap else -count
