"""The ncp solver's active-set method on mode systems with no solution (redundant contacts asking for
velocities no rigid motion gives): it must change the contacts' modes, not drift along the
Delassus matrix's null space."""

import numpy as np
import pytest

from robodyn.contact.coulomb import R_ITER
from robodyn.contact.ncp import POLISH_EVERY, polish_work, solve_ncp
from robodyn.contact.rigid import NRES


def face_on_ground(bias, mu=0.5, fall=1.0, spin=0.0):
    """A 1 kg, 0.4 x 0.2 x 0.1 m box's four bottom corners (+-0.2, +-0.1, -0.05) m on the ground
    (normals +z), falling at `fall` m/s and spinning about z at `spin` rad/s, with normal biases
    `bias` (m/s)."""
    corners = np.array([[0.2, 0.1, -0.05], [-0.2, 0.1, -0.05], [-0.2, -0.1, -0.05], [0.2, -0.1, -0.05]])
    frame = np.eye(3)  # n = z, t1 = x, t2 = y
    frame = frame[[2, 0, 1]]
    J = np.array([[np.concatenate([e, np.cross(r, e)]) for e in frame] for r in corners])
    M = np.diag([1.0, 1.0, 1.0, (0.2**2 + 0.1**2) / 12, (0.4**2 + 0.1**2) / 12, (0.4**2 + 0.2**2) / 12])
    Y = np.array([[np.linalg.solve(M, J[c, r]) for r in range(3)] for c in range(4)])
    W = np.array([[(J[c] @ Y[c].T)[i, j] for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
                  for c in range(4)])
    b = np.zeros((4, 4))
    b[:, 0] = bias
    return dict(J=J, Y=Y, W=W, M=M, bias=b, mu=np.full(4, mu), ctree=np.tile([0, -1], (4, 1)).astype(np.int64),
                trees=np.array([[0, 6]], dtype=np.int64), ufree=np.array([0, 0, -fall, 0, 0, spin], float))


def solved(P, tol=1e-10, maxit=200):
    lam, u, res = np.zeros((4, 3)), np.zeros(6), np.zeros(NRES)
    r = solve_ncp(4, P["J"], P["Y"], P["W"], P["M"], lam, P["bias"], P["mu"], P["ctree"], P["trees"], P["ufree"],
                  u, 1e-3, tol, maxit, res, polish_work(6, 4))
    u = P["ufree"] + np.linalg.solve(P["M"], np.einsum("crv,cr->v", P["J"], lam))  # from the impulses, not the solver's u
    U = np.einsum("crv,v->cr", P["J"], u)
    U[:, 0] += P["bias"][:, 0]
    return r, lam, U, res[R_ITER]


@pytest.mark.parametrize("bias", [[0.0, 0.0, 0.0, 1e-3], [0.0, 0.0, 0.0, 1e-9], [2e-3, -1e-3, 0.0, 4e-3]])
@pytest.mark.parametrize("spin", [0.0, 2.0])
def test_landing_face_with_non_coplanar_gaps_opens_a_corner(bias, spin):
    """Four corners whose biases lie on no plane: no motion holds all four (the stick mode system
    is inconsistent). The law's solution lifts a corner; the active-set method finds one by its
    second polish (after POLISH_EVERY sweeps), where Richardson iteration alone drifts without bound
    (and, at an inconsistency of 1e-9 m/s, ended above the 1e-10 tolerance however long it ran)."""
    P = face_on_ground(bias, spin=spin)
    r, lam, U, iterations = solved(P)
    assert r <= 1e-10
    assert iterations <= POLISH_EVERY + 2
    assert np.all(lam[:, 0] >= 0) and np.all(U[:, 0] >= -1e-10)
    assert np.all(np.hypot(lam[:, 1], lam[:, 2]) <= 0.5 * lam[:, 0] * (1 + 1e-12) + 1e-15)
    assert np.abs(lam[:, 0] * U[:, 0]).max() < 1e-10 * lam[:, 0].max()  # complementarity: open corners carry nothing
    if np.count_nonzero(bias) == 1:  # the box stops on the corners with zero bias: the fall's 1 kg m/s is taken
        assert np.isclose(lam[:, 0].sum(), 1.0, rtol=1e-9)


def test_consistent_face_keeps_all_four_corners_and_stops_the_box():
    P = face_on_ground([1e-3, 2e-3, 2e-3, 1e-3])  # a planar tilt: one rigid motion closes every corner
    r, lam, U, iterations = solved(P)
    assert r <= 1e-10 and iterations <= 2
    assert np.abs(U[:, 0]).max() < 1e-10 and np.all(lam[:, 0] > 0)
