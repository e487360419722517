"""Collision kernels (robodyn.contact.collision): against coal (signed distance, witness points),
closed forms, feature-id stability, swap symmetry, AABBs and the broad phase vs brute force.

Tolerances: separated distances and witness points 1e-9 m against coal (its GJK run with
tolerance 1e-12; the closed-form pairs agree to ~1e-15); penetration depth 1e-9 m for the
pairs where coal is exact (sphere-sphere, sphere-capsule, capsule-capsule, sphere-box and the
half-space pairs).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robodyn.contact import collision as col

coal = pytest.importorskip("coal")

P, S, CA, CY, B = col.PLANE, col.SPHERE, col.CAPSULE, col.CYLINDER, col.BOX
I3 = np.eye(3)
SIZES = {P: (0.0, 0.0, 0.0), S: (0.3, 0.0, 0.0), CA: (0.2, 0.4, 0.0), CY: (0.25, 0.3, 0.0), B: (0.3, 0.2, 0.4)}
PAIRS = [(S, S), (S, CA), (CA, CA), (S, B), (B, B), (CA, B), (P, S), (P, CA), (P, B), (P, CY)]
EXACT_PENETRATION = [(S, S), (S, CA), (CA, CA), (S, B), (P, S), (P, CA), (P, B), (P, CY)]


def rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def axis_rotation(axis, angle) -> np.ndarray:
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return I3 + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def t3(x):
    return tuple(float(v) for v in np.ravel(x))


def collide(ca, sa, Ra, pa, cb, sb, Rb, pb, margin=1e6):
    """Our contacts as rows (count, 8), written at row 2 of a NaN-filled buffer."""
    out = np.full((2 + col.MAX_PAIR_CONTACTS + 2, col.CONTACT_WIDTH), np.nan)
    n = col.collide(ca, t3(sa), t3(Ra), t3(pa), cb, t3(sb), t3(Rb), t3(pb), float(margin), out, 2)
    assert n <= col.MAX_PAIR_CONTACTS
    assert np.isnan(out[:2]).all() and np.isnan(out[2 + max(n, 0):]).all(), "wrote outside its rows"
    return out[2:2 + max(n, 0)].copy(), n


def witnesses(r):
    return r[:3] - 0.5 * r[6] * r[3:6], r[:3] + 0.5 * r[6] * r[3:6]


def coal_geometry(code, s):
    if code == P:
        return coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    if code == S:
        return coal.Sphere(s[0])
    if code == CA:
        return coal.Capsule(s[0], 2 * s[1])  # full length
    if code == CY:
        return coal.Cylinder(s[0], 2 * s[1])
    return coal.Box(2 * s[0], 2 * s[1], 2 * s[2])  # full side lengths


def coal_distance(ca, sa, Ra, pa, cb, sb, Rb, pb):
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-12
    req.epa_tolerance = 1e-12
    res = coal.DistanceResult()
    d = coal.distance(coal_geometry(ca, sa), coal.Transform3s(Ra, pa), coal_geometry(cb, sb),
                      coal.Transform3s(Rb, pb), req, res)
    return d, res.getNearestPoint1().copy(), res.getNearestPoint2().copy()


def random_pose_pair(rng, ca):
    Ra, Rb = rotation(rng), rotation(rng)
    pa, pb = rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.8
    return Ra, pa, Rb, pb


def check_rows(rows):
    n = rows[:, 3:6]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert (rows[:, 7] >= 0).all() and (rows[:, 7] == np.round(rows[:, 7])).all()
    assert len(set(rows[:, 7])) == len(rows), "feature ids repeat inside a pair"


# ---------------------------------------------------------------- against coal


@pytest.mark.parametrize("ca,cb", PAIRS)
def test_separated_distance_and_witnesses_match_coal(ca, cb):
    rng = np.random.default_rng(100 + 7 * ca + cb)
    sa, sb = SIZES[ca], SIZES[cb]
    checked = 0
    while checked < 200:
        Ra, pa, Rb, pb = random_pose_pair(rng, ca)
        d, w1, w2 = coal_distance(ca, sa, Ra, pa, cb, sb, Rb, pb)
        if d < 1e-3:
            continue
        rows, n = collide(ca, sa, Ra, pa, cb, sb, Rb, pb)
        assert n >= 1
        check_rows(rows)
        r = rows[np.argmin(rows[:, 6])]
        assert abs(r[6] - d) < 1e-9
        wa, wb = witnesses(r)
        np.testing.assert_allclose(wa, w1, atol=1e-9)
        np.testing.assert_allclose(wb, w2, atol=1e-9)
        np.testing.assert_allclose(r[3:6], (wb - wa) / r[6], atol=1e-9)  # a -> b
        # the other contacts are no closer than the distance
        assert (rows[:, 6] >= d - 1e-9).all()
        checked += 1


@pytest.mark.parametrize("ca,cb", EXACT_PENETRATION)
def test_penetration_depth_matches_coal(ca, cb):
    rng = np.random.default_rng(200 + 7 * ca + cb)
    sa, sb = SIZES[ca], SIZES[cb]
    checked = 0
    while checked < 100:
        Ra, pa, Rb, pb = random_pose_pair(rng, ca)
        pb = pa + (pb - pa) * 0.4
        d, _, _ = coal_distance(ca, sa, Ra, pa, cb, sb, Rb, pb)
        if d > -1e-3:
            continue
        rows, n = collide(ca, sa, Ra, pa, cb, sb, Rb, pb)
        check_rows(rows)
        assert abs(rows[:, 6].min() - d) < 1e-9
        checked += 1


def test_capsule_box_shallow_penetration_matches_coal():
    """While the segment stays outside the box (depth < radius) the depth is exact."""
    rng = np.random.default_rng(4)
    sa, sb = SIZES[CA], SIZES[B]
    checked = 0
    while checked < 100:
        Ra, pa, Rb, pb = random_pose_pair(rng, CA)
        pb = pa + (pb - pa) * 0.6
        d, _, _ = coal_distance(CA, sa, Ra, pa, B, sb, Rb, pb)
        if not -sa[0] + 1e-6 < d < -1e-4:
            continue
        rows, _ = collide(CA, sa, Ra, pa, B, sb, Rb, pb)
        check_rows(rows)
        assert abs(rows[:, 6].min() - d) < 1e-9
        checked += 1


def test_box_box_penetration_close_to_coal():
    """Face axes are preferred to edge axes by 5 % (stable manifolds), so in penetration the
    reported depth may exceed the least penetration (coal's EPA) by that much, never less."""
    rng = np.random.default_rng(3)
    sa, sb = SIZES[B], SIZES[B]
    checked = 0
    while checked < 100:
        Ra, pa, Rb, pb = random_pose_pair(rng, B)
        pb = pa + (pb - pa) * 0.5
        d, _, _ = coal_distance(B, sa, Ra, pa, B, sb, Rb, pb)
        if d > -1e-3:
            continue
        rows, _ = collide(B, sa, Ra, pa, B, sb, Rb, pb)
        g = rows[:, 6].min()
        assert d * 1.06 - 1e-3 <= g <= d + 1e-7
        checked += 1


# ---------------------------------------------------------------- closed forms


def test_sphere_on_plane():
    rows, n = collide(P, (0, 0, 0), I3, (0, 0, 0), S, (0.5, 0, 0), I3, (0.3, -0.2, 0.45))
    assert n == 1
    np.testing.assert_allclose(rows[0], [0.3, -0.2, -0.025, 0, 0, 1, -0.05, 0], atol=1e-15)
    # a tilted plane through (0, 0, 1)
    R = axis_rotation((1, 1, 0), 0.7)
    nz = R[:, 2]
    c = np.array([0, 0, 1.0]) + 0.8 * nz + 0.3 * R[:, 0]
    rows, n = collide(P, (0, 0, 0), R, (0, 0, 1), S, (0.5, 0, 0), I3, c)
    np.testing.assert_allclose(rows[0, 3:6], nz, atol=1e-14)
    assert abs(rows[0, 6] - 0.3) < 1e-14
    assert collide(P, (0, 0, 0), R, (0, 0, 1), S, (0.5, 0, 0), I3, c, margin=0.3)[1] == 0


def test_box_flat_on_plane_gives_four_equal_corners():
    h = (0.3, 0.2, 0.1)
    rows, n = collide(P, (0, 0, 0), I3, (0, 0, 0), B, h, I3, (1.0, 2.0, 0.099), margin=0.01)
    assert n == 4
    np.testing.assert_allclose(rows[:, 6], -0.001, atol=1e-15)
    assert sorted(rows[:, 7]) == [0, 1, 2, 3]  # the corners with -hz
    corners = {(1.0 + sx * 0.3, 2.0 + sy * 0.2) for sx in (-1, 1) for sy in (-1, 1)}
    assert {(round(x, 12), round(y, 12)) for x, y in rows[:, :2]} == {(round(x, 12), round(y, 12)) for x, y in corners}
    np.testing.assert_allclose(rows[:, 2], -0.0005, atol=1e-15)


def test_tilted_box_corners():
    h = np.array([0.3, 0.2, 0.1])
    R = axis_rotation((0, 1, 0), 0.3)
    p = np.array([0.0, 0.0, 0.12])
    rows, n = collide(P, (0, 0, 0), I3, (0, 0, 0), B, h, R, p, margin=0.05)
    corners = [p + R @ (h * [1 if k & 1 else -1, 1 if k & 2 else -1, 1 if k & 4 else -1]) for k in range(8)]
    gaps = np.array([c[2] for c in corners])
    expect = [k for k in np.argsort(gaps, kind="stable") if gaps[k] < 0.05][:4]
    assert n == len(expect) == 2
    assert sorted(rows[:, 7]) == sorted(expect)
    for r in rows:
        c = corners[int(r[7])]
        assert abs(r[6] - c[2]) < 1e-15
        np.testing.assert_allclose(witnesses(r)[1], c, atol=1e-15)  # witness on the box: the corner


def test_box_stacked_on_box_gives_four_points():
    big, small = (0.5, 0.5, 0.2), (0.2, 0.15, 0.1)
    for order in (0, 1):
        pa, pb = np.zeros(3), np.array([0.1, -0.05, 0.2 + 0.1 - 0.002])
        if order == 0:
            rows, n = collide(B, big, I3, pa, B, small, I3, pb)
            normal = [0, 0, 1]
        else:
            rows, n = collide(B, small, I3, pb, B, big, I3, pa)
            normal = [0, 0, -1]
        assert n == 4
        check_rows(rows)
        np.testing.assert_allclose(rows[:, 6], -0.002, atol=1e-14)
        np.testing.assert_allclose(rows[:, 3:6], np.tile(normal, (4, 1)), atol=1e-14)
        xy = sorted((round(x, 12), round(y, 12)) for x, y in rows[:, :2])
        assert xy == sorted((round(0.1 + sx * 0.2, 12), round(-0.05 + sy * 0.15, 12)) for sx in (-1, 1) for sy in (-1, 1))
        np.testing.assert_allclose(rows[:, 2], 0.199, atol=1e-14)


def test_box_resting_just_above_box_still_gives_four_points():
    """Separated within the margin: the face manifold, its gap the exact distance."""
    rows, n = collide(B, (0.5, 0.5, 0.2), I3, (0, 0, 0), B, (0.2, 0.2, 0.1), axis_rotation((0, 0, 1), 0.3),
                      (0, 0, 0.3 + 1e-4), margin=0.01)
    assert n == 4
    np.testing.assert_allclose(rows[:, 6], 1e-4, atol=1e-14)


def test_edge_edge_crossing_boxes():
    """Cube A with a top edge along x (rotated 45 deg about x), cube B with a bottom edge
    along y (45 deg about y), overlapping by delta at the crossing."""
    h, delta = 0.5, 0.01
    top = h * np.sqrt(2)
    Ra, Rb = axis_rotation((1, 0, 0), np.pi / 4), axis_rotation((0, 1, 0), np.pi / 4)
    pb = np.array([0.02, -0.03, 2 * top - delta])
    rows, n = collide(B, (h, h, h), Ra, (0, 0, 0), B, (h, h, h), Rb, pb)
    assert n == 1
    r = rows[0]
    np.testing.assert_allclose(r[3:6], [0, 0, 1], atol=1e-12)
    assert abs(r[6] + delta) < 1e-12
    np.testing.assert_allclose(r[:3], [0.02, 0.0, top - delta / 2], atol=1e-12)  # x of B's edge, y of A's
    assert r[7] >= col._F_EDGE_EDGE
    # the same crossing, separated by 0.01: exact distance, one point
    rows, n = collide(B, (h, h, h), Ra, (0, 0, 0), B, (h, h, h), Rb, pb + [0, 0, 2 * delta])
    assert n == 1 and abs(rows[0, 6] - delta) < 1e-12


def test_cylinder_on_plane_standing_and_lying():
    s = (0.2, 0.3, 0.0)
    rows, n = collide(P, (0, 0, 0), I3, (0, 0, 0), CY, s, axis_rotation((0, 0, 1), 0.4), (0, 0, 0.299), margin=0.01)
    assert n == 4
    np.testing.assert_allclose(rows[:, 6], -0.001, atol=1e-14)
    np.testing.assert_allclose(np.hypot(rows[:, 0], rows[:, 1]), 0.2, atol=1e-14)
    assert sorted(rows[:, 7]) == [0, 1, 2, 3]
    # lying on its side: the two ends of the line contact
    rows, n = collide(P, (0, 0, 0), I3, (0, 0, 0), CY, s, axis_rotation((1, 0, 0), np.pi / 2), (0, 0, 0.199), margin=0.01)
    assert n == 2
    np.testing.assert_allclose(rows[:, 6], -0.001, atol=1e-14)
    np.testing.assert_allclose(sorted(rows[:, 1]), [-0.3, 0.3], atol=1e-14)
    # tilted on its rim: the deepest rim point
    R = axis_rotation((1, 0, 0), 0.5)
    rows, n = collide(P, (0, 0, 0), I3, (0, 0, 0), CY, s, R, (0, 0, 0.3), margin=0.0)
    low = 0.3 - 0.3 * np.cos(0.5) - 0.2 * np.sin(0.5)
    assert n == 1 and abs(rows[0, 6] - low) < 1e-14


def test_capsules_and_capsule_on_box_rest_on_two_points():
    # a capsule lying on a box face: its two end spheres
    Rx = axis_rotation((0, 1, 0), np.pi / 2)
    rows, n = collide(CA, (0.1, 0.3, 0), Rx, (0, 0, 0.299), B, (1, 1, 0.1), I3, (0, 0, 0.1), margin=0.01)
    assert n == 2 and sorted(rows[:, 7]) == [1, 2]
    np.testing.assert_allclose(rows[:, 6], -0.001, atol=1e-14)
    np.testing.assert_allclose(sorted(rows[:, 0]), [-0.3, 0.3], atol=1e-14)
    # parallel capsules, overlapping by half: the two ends of the overlap
    rows, n = collide(CA, (0.1, 0.3, 0), Rx, (0, 0, 0), CA, (0.1, 0.3, 0), Rx, (0.3, 0, 0.199), margin=0.01)
    assert n == 2
    np.testing.assert_allclose(rows[:, 6], -0.001, atol=1e-14)
    np.testing.assert_allclose(sorted(rows[:, 0]), [0.0, 0.3], atol=1e-14)
    np.testing.assert_allclose(rows[:, 3:6], [[0, 0, 1], [0, 0, 1]], atol=1e-14)


def test_capsule_on_plane_ends():
    R = axis_rotation((0, 1, 0), 0.2)
    p = np.array([0.0, 0.0, 0.2])
    rows, n = collide(P, (0, 0, 0), I3, (0, 0, 0), CA, (0.1, 0.4, 0), R, p)
    assert n == 2
    for r in rows:
        end = p + (1 if r[7] == 1 else -1) * 0.4 * R[:, 2]
        assert abs(r[6] - (end[2] - 0.1)) < 1e-15


# ---------------------------------------------------------------- feature ids


def perturbed(rng, R, p, rot=1e-3, move=1e-4):
    return axis_rotation(rng.normal(size=3), rot * rng.uniform()) @ R, p + rng.uniform(-move, move, 3)


def test_feature_ids_stable_under_small_motion():
    rng = np.random.default_rng(7)
    big, small = (0.5, 0.4, 0.2), (0.2, 0.15, 0.1)
    Rs, ps = axis_rotation((0, 0, 1), 0.3), np.array([0.1, -0.05, 0.2 + 0.1 - 0.002])
    cases = [
        (P, (0, 0, 0), I3, np.zeros(3), B, small, axis_rotation((0, 0, 1), 0.5), np.array([0, 0, 0.099])),
        (B, big, I3, np.zeros(3), B, small, Rs, ps),  # small box on a big one, either order
        (B, small, Rs, ps, B, big, I3, np.zeros(3)),
        (B, small, I3, np.array([0, 0, 0.2 + 0.1 - 0.002]), B, big, I3, np.zeros(3)),  # big under small, aligned
        (B, big, I3, np.array([0.05, 0, 0.3 - 0.002]), B, small, Rs, np.zeros(3)),  # big on small
        (P, (0, 0, 0), I3, np.zeros(3), CY, (0.2, 0.3, 0), I3, np.array([0, 0, 0.299])),
        (CA, (0.1, 0.3, 0), axis_rotation((0, 1, 0), np.pi / 2), np.array([0, 0, 0.299]), B, (1, 1, 0.1), I3, np.array([0, 0, 0.1])),
    ]
    for ca, sa, Ra, pa, cb, sb, Rb, pb in cases:
        rows, n = collide(ca, sa, Ra, pa, cb, sb, Rb, pb, margin=0.01)
        ids = set(rows[:, 7])
        assert n >= 2
        for _ in range(50):
            Rb2, pb2 = perturbed(rng, Rb, pb)
            rows2, _ = collide(ca, sa, Ra, pa, cb, sb, Rb2, pb2, margin=0.01)
            assert set(rows2[:, 7]) == ids, (ca, cb)


# ---------------------------------------------------------------- symmetry, normals, margins


@pytest.mark.parametrize("ca,cb", [pair for pair in PAIRS if pair[0] != pair[1]])
def test_swap_flips_normals_and_keeps_contacts(ca, cb):
    rng = np.random.default_rng(11 + ca + 5 * cb)
    for _ in range(100):
        Ra, pa, Rb, pb = random_pose_pair(rng, ca)
        pb = pa + (pb - pa) * rng.uniform(0.2, 1.0)
        rows, n = collide(ca, SIZES[ca], Ra, pa, cb, SIZES[cb], Rb, pb)
        rows2, n2 = collide(cb, SIZES[cb], Rb, pb, ca, SIZES[ca], Ra, pa)
        assert n == n2 >= 1
        check_rows(rows)
        np.testing.assert_array_equal(rows2[:, :3], rows[:, :3])
        np.testing.assert_array_equal(rows2[:, 3:6], -rows[:, 3:6])
        np.testing.assert_array_equal(rows2[:, 6:], rows[:, 6:])


@pytest.mark.parametrize("code", [S, CA, B])
def test_same_shape_swap_keeps_distance(code):
    rng = np.random.default_rng(21 + code)
    for _ in range(100):
        Ra, pa, Rb, pb = random_pose_pair(rng, code)
        s = SIZES[code]
        rows, _ = collide(code, s, Ra, pa, code, s, Rb, pb)
        rows2, _ = collide(code, s, Rb, pb, code, s, Ra, pa)
        check_rows(rows)
        if rows[:, 6].min() > 0 or code != B:
            assert abs(rows[:, 6].min() - rows2[:, 6].min()) < 1e-12
        r, r2 = rows[np.argmin(rows[:, 6])], rows2[np.argmin(rows2[:, 6])]
        if code != B:
            np.testing.assert_allclose(r2[3:6], -r[3:6], atol=1e-12)


def test_margin_filters_and_normals_point_a_to_b():
    rng = np.random.default_rng(5)
    for ca, cb in PAIRS:
        for _ in range(30):
            Ra, pa, Rb, pb = random_pose_pair(rng, ca)
            margin = rng.uniform(0.0, 0.5)
            rows, n = collide(ca, SIZES[ca], Ra, pa, cb, SIZES[cb], Rb, pb, margin=margin)
            assert (rows[:, 6] < margin).all()
            d = coal_distance(ca, SIZES[ca], Ra, pa, cb, SIZES[cb], Rb, pb)[0]
            assert (n > 0) == (d < margin - 1e-9) or abs(d - margin) < 1e-9
            for r in rows:
                if r[6] > 1e-6:
                    # separated: moving b along n increases the distance
                    moved = collide(ca, SIZES[ca], Ra, pa, cb, SIZES[cb], Rb, pb + 1e-4 * r[3:6])[0]
                    assert moved[:, 6].min() > rows[:, 6].min()


def test_supported_and_unsupported_pairs():
    ok = {(P, P), (P, S), (P, CA), (P, CY), (P, B), (S, S), (S, CA), (S, B), (CA, CA), (CA, B), (B, B)}
    for a in range(5):
        for b in range(5):
            expect = (min(a, b), max(a, b)) in ok
            assert col.supported(a, b) == expect
            _, n = collide(a, SIZES[a], I3, (0, 0, 0), b, SIZES[b], I3, (0, 0, 0.1))
            assert (n >= 0) == expect
            if not expect:
                assert n == -1
    assert collide(P, (0, 0, 0), I3, (0, 0, 0), P, (0, 0, 0), I3, (0, 0, -1))[1] == 0


@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_tangent_basis_orthonormal_right_handed(x, y, z):
    v = np.array([x, y, z])
    if np.linalg.norm(v) < 1e-6:
        v = np.array([0.0, 0.0, -1.0])
    n = v / np.linalg.norm(v)
    t1, t2 = (np.array(t) for t in col.tangent_basis(t3(n)))
    M = np.array([t1, t2, n])
    np.testing.assert_allclose(M @ M.T, I3, atol=1e-12)
    np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-12)


# ---------------------------------------------------------------- AABB and broad phase


def surface_points(rng, code, s, R, p, k=400):
    d = rng.normal(size=(k, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    if code == S:
        local = s[0] * d
    elif code == CA:
        local = s[0] * d + np.outer(np.sign(d[:, 2]) * s[1], [0, 0, 1])
    elif code == CY:
        ang = rng.uniform(0, 2 * np.pi, k)
        local = np.c_[s[0] * np.cos(ang), s[0] * np.sin(ang), rng.choice([-s[1], s[1]], k)]
    else:
        local = np.array(s) * np.sign(d)
    return p + local @ R.T


@pytest.mark.parametrize("code", [S, CA, CY, B])
def test_aabb_contains_shape_and_is_tight(code):
    rng = np.random.default_rng(code)
    out = np.zeros((3, 6))
    for _ in range(20):
        R, p = rotation(rng), rng.normal(size=3)
        col.aabb(code, t3(SIZES[code]), t3(R), t3(p), 0.01, out, 1)
        pts = surface_points(rng, code, SIZES[code], R, p, 4000)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        assert (out[1, :3] <= lo - 0.01 + 1e-12).all() and (out[1, 3:] >= hi + 0.01 - 1e-12).all()
        slack = 1e-12 if code == B else 0.02
        assert (lo - 0.01 - out[1, :3] < slack).all() and (out[1, 3:] - hi - 0.01 < slack).all()
    col.aabb(P, (0.0, 0.0, 0.0), t3(I3), (0.0, 0.0, 0.5), 0.01, out, 1)
    np.testing.assert_array_equal(out[1], [-np.inf, -np.inf, -np.inf, np.inf, np.inf, 0.51])
    col.aabb(P, (0.0, 0.0, 0.0), t3(rotation(rng)), (0.0, 0.0, 0.5), 0.01, out, 1)
    np.testing.assert_array_equal(out[1], [-np.inf] * 3 + [np.inf] * 3)


def brute_pairs(boxes, static):
    n = len(boxes)
    lo, hi = boxes[:, :3], boxes[:, 3:]
    ov = ((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :])).all(axis=2)
    ov &= ~(static[:, None] & static[None, :])
    i, j = np.nonzero(np.triu(ov, 1))
    return set(zip(i.tolist(), j.tolist(), strict=True)) if n else set()


def run_broad(boxes, static, order, cap=16, work=None):
    pairs = np.zeros((cap, 2), np.int64)
    while True:
        if work is None:
            n = col.broad_phase(boxes, len(boxes), static, order, pairs)
        else:
            n = col.broad_phase(boxes, len(boxes), static, order, pairs, work)
        if n >= 0:
            break
        assert -n > len(pairs)
        pairs = np.zeros((-n, 2), np.int64)
    return checked(pairs, n, order, len(boxes))


def checked(pairs, n, order, nbox):
    assert (pairs[:n, 0] < pairs[:n, 1]).all()
    found = set(map(tuple, pairs[:n].tolist()))
    assert len(found) == n, "a pair reported twice"
    assert sorted(order.tolist()) == list(range(nbox))
    return found


def scene(kind, n, rng):
    """Boxes (n, 6) and static flags: 'sparse' (a cloud with gaps), 'dense' (a packed cloud: the
    grid), 'row' (spread along y: the sweep along y), 'mixed' (a dense cloud with a few huge boxes
    and points); with a floor plane, a tilted plane and a wall (x bounded below), some static."""
    if kind == "row":
        centres = np.c_[rng.uniform(0, 2, n), np.arange(n) * 0.9, rng.uniform(0, 2, n)]
    else:
        side = (3.0 if kind == "sparse" else 0.9) * n ** (1 / 3)
        centres = rng.uniform(0, side, (n, 3))
    half = rng.uniform(0.05, 0.8, (n, 3))
    if kind == "mixed":
        half[rng.uniform(size=n) < 0.03] *= 8.0  # past SPAN_MAX cells: tested against all
        half[rng.uniform(size=n) < 0.05] = 0.0  # points
    static = rng.uniform(size=n) < 0.2
    boxes = np.c_[centres - half, centres + half]
    boxes[0] = [-np.inf] * 3 + [np.inf, np.inf, 1.0]  # a floor plane (static)
    boxes[1] = [-np.inf] * 3 + [np.inf] * 3  # a tilted plane (dynamic, as on a moving body)
    boxes[2] = [2.0, -np.inf, -np.inf] + [np.inf] * 3  # a wall, normal -x
    static[0], static[1], static[2] = True, False, True
    return boxes, static


def moved(rng, boxes, scale=0.05):
    boxes = boxes.copy()
    d = rng.normal(scale=scale, size=(len(boxes) - 3, 3))
    boxes[3:, :3] += d
    boxes[3:, 3:] += d
    return boxes


@pytest.mark.parametrize("kind", ["sparse", "dense", "row", "mixed"])
@pytest.mark.parametrize("n", [10, 37, 150, 500, 1000])
def test_broad_phase_equals_brute_force(kind, n):
    rng = np.random.default_rng(n + 7919 * len(kind))
    boxes, static = scene(kind, n, rng)
    order = np.arange(n, dtype=np.int64)
    work = np.zeros(col.broad_work_size(n), np.int64)
    assert run_broad(boxes, static, order, work=work) == brute_pairs(boxes, static)
    for _ in range(5):  # small motions: the previous order, nearly sorted, the work array reused
        boxes = moved(rng, boxes)
        assert run_broad(boxes, static, order, work=work) == brute_pairs(boxes, static)
    rng.shuffle(order)  # any permutation works, from scratch; capacity 1: grow and retry
    expect = brute_pairs(boxes, static)
    assert run_broad(boxes, static, order, cap=1) == expect  # work allocated per call
    assert run_broad(boxes, static, order, cap=1, work=np.zeros(3, np.int64)) == expect  # too short: allocated


@pytest.mark.parametrize("kind", ["sparse", "dense", "row", "mixed"])
def test_each_broad_phase_path_equals_brute_force(kind):
    """The sweep along each axis and the grid, whichever broad_phase would choose."""
    rng = np.random.default_rng(3 + len(kind))
    n = 400
    boxes, static = scene(kind, n, rng)
    expect = brute_pairs(boxes, static)
    work = np.zeros(col.broad_work_size(n), np.int64)
    for _ in range(3):
        for axis in range(3):
            order = rng.permutation(n).astype(np.int64)
            pairs = np.zeros((30 * n, 2), np.int64)
            count = col._sweep(boxes, n, static, order, pairs, axis)
            assert checked(pairs, count, order, n) == expect
            keys = boxes[order, axis]
            assert (keys[1:] >= keys[:-1]).all()
        pairs = np.zeros((30 * n, 2), np.int64)
        count = col._grid(boxes, n, static, pairs, work)
        assert checked(pairs, count, np.arange(n), n) == expect
        boxes = moved(rng, boxes)
        expect = brute_pairs(boxes, static)


def test_broad_phase_chooses_grid_for_piles_and_sweep_for_rows():
    rng = np.random.default_rng(1)
    dense, _ = scene("dense", 1000, rng)
    row, _ = scene("row", 1000, rng)
    assert col._sweep_axis(dense, 1000)[1] > col.SWEEP_NEIGHBOURS
    axis, k = col._sweep_axis(row, 1000)
    assert axis == 1 and k < col.SWEEP_NEIGHBOURS
    assert col.broad_work_size(col.SWEEP_MAX) == 1 < col.broad_work_size(col.SWEEP_MAX + 1)


def test_grid_degenerate_scenes():
    """Cells that share a packed key (2^21 cells apart), equal points (no cell size: the sweep),
    only planes, and capacity overflow on the grid path."""
    rng = np.random.default_rng(2)
    n = 200
    centres = rng.uniform(0, 4, (n, 3))
    centres[n // 2:, 0] += (1 << 21) * col.CELL_SCALE * 1.0  # 2^21 cells away (cell = 1.5 x extent 1)
    boxes = np.c_[centres - 0.5, centres + 0.5]
    static = np.zeros(n, bool)
    for b in (boxes, np.zeros((n, 6)), np.tile([-np.inf] * 3 + [np.inf] * 3, (n, 1))):
        expect = brute_pairs(b, static)
        pairs = np.zeros((len(expect) + 1, 2), np.int64)
        count = col._grid(b, n, static, pairs, np.zeros(col.broad_work_size(n), np.int64))
        assert count == col._NO_GRID or checked(pairs, count, np.arange(n), n) == expect
        assert run_broad(b, static, np.arange(n, dtype=np.int64), cap=1) == expect
    pairs = np.zeros((5, 2), np.int64)
    assert col._grid(boxes, n, static, pairs, np.zeros(col.broad_work_size(n), np.int64)) == -len(brute_pairs(boxes, static))
