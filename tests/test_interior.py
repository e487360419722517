"""The ncp solver's globaliser (robodyn.contact.interior): the second-order cone's algebra, the
interior-point cone QP against clarabel's on the same problem, and de Saxce's fixed point against
the Coulomb law's residual certificate on a problem the active-set method alone does not finish."""

from pathlib import Path

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp

from robodyn.contact import interior as ip
from robodyn.contact.coulomb import residuals
from robodyn.contact.ncp import GLOBALISE_AFTER, polish_work, solve_ncp
from robodyn.contact.rigid import NRES


def interior_pair(rng):
    y, z = rng.normal(size=3), rng.normal(size=3)
    y[0] = np.linalg.norm(y[1:]) + rng.uniform(0.05, 2.0)
    z[0] = np.linalg.norm(z[1:]) + rng.uniform(0.05, 2.0)
    return y, z


@pytest.mark.parametrize("seed", range(5))
def test_nesterov_todd_scaling_and_jordan_algebra(seed):
    """W z = W^-1 y (the NT point), W^-2 is the inverse of W W, W^-1 inverts W, and the Jordan
    division inverts the Jordan product; the cone step lands on the boundary."""
    rng = np.random.default_rng(seed)
    y, z = interior_pair(rng)
    sc = np.zeros((1, 4))
    sc[0] = ip.nt_scaling(*y, *z)
    W = np.column_stack([ip.scale_by(sc, 0, *e, 1) for e in np.eye(3)])
    Winv = np.column_stack([ip.scale_by(sc, 0, *e, -1) for e in np.eye(3)])
    Wi2 = np.column_stack([ip.inverse_square(sc, 0, *e) for e in np.eye(3)])
    assert np.allclose(W @ z, Winv @ y, atol=1e-13)
    assert np.allclose(Winv @ W, np.eye(3), atol=1e-13)
    assert np.allclose(Wi2 @ W @ W, np.eye(3), atol=1e-12)
    x = np.array(ip.jordan_divide(*y, *z))
    assert np.allclose(ip.jordan(*y, *x), z, atol=1e-12)
    d = rng.normal(size=3)
    alpha = ip.cone_step(*y, *d)
    if np.isfinite(alpha):
        edge = y + alpha * d
        assert abs(edge[0] - np.linalg.norm(edge[1:])) < 1e-9 * (1 + abs(edge[0]))
        inner = y + 0.99 * alpha * d
        assert inner[0] > np.linalg.norm(inner[1:])


def random_contacts(rng, bodies=3, contacts=8, mu=0.6):
    """Contacts between free bodies and the ground (and between bodies): random unit rows, a random
    positive definite block-diagonal M, biases and a free velocity that pushes them together."""
    nv = 6 * bodies
    trees = np.array([[6 * b, 6 * b + 6] for b in range(bodies)], dtype=np.int64)
    M = np.zeros((nv, nv))
    for b in range(bodies):
        A = rng.normal(size=(6, 6))
        M[6 * b:6 * b + 6, 6 * b:6 * b + 6] = A @ A.T + 2 * np.eye(6)
    ctree = np.full((contacts, 2), -1, dtype=np.int64)
    J = np.zeros((contacts, 3, nv))
    for c in range(contacts):
        pair = rng.choice(bodies, size=2, replace=False) if c % 2 else [rng.integers(bodies), -1]
        ctree[c] = pair
        for k, t in enumerate(pair):
            if t >= 0:
                J[c][:, trees[t, 0]:trees[t, 1]] = (1 - 2 * k) * rng.normal(size=(3, 6))
    Minv = np.linalg.inv(M)
    Y = np.einsum("vw,crw->crv", Minv, J)
    W = np.array([[(J[c] @ Y[c].T)[i, j] for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
                  for c in range(contacts)])
    bias = np.zeros((contacts, 4))
    bias[:, 0] = rng.uniform(-1e-3, 1e-2, contacts)
    ufree = rng.normal(size=nv)
    return dict(J=J, Y=Y, W=W, M=M, bias=bias, mu=np.full(contacts, mu), ctree=ctree, trees=trees, ufree=ufree)


def clarabel_cone_qp(P, s):
    """The same cone QP in the impulses: min 1/2 lam^T G lam + lam^T (J u_free + b + s e), lam in K."""
    n = len(P["mu"])
    Jf = P["J"].reshape(3 * n, -1)
    G = Jf @ P["Y"].reshape(3 * n, -1).T
    q = Jf @ P["ufree"]
    q[0::3] += P["bias"][:, 0] + s
    A = -sp.diags(np.ravel(np.column_stack([P["mu"], np.ones(n), np.ones(n)])), format="csc")
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
    sol = clarabel.DefaultSolver(sp.csc_matrix(np.triu(0.5 * (G + G.T))), q, A, np.zeros(3 * n),
                                 [clarabel.SecondOrderConeT(3)] * n, settings).solve()
    lam = np.array(sol.x).reshape(n, 3)
    return P["ufree"] + np.einsum("crv,cr->v", P["Y"], lam)


@pytest.mark.parametrize("seed", range(4))
def test_cone_qp_velocity_matches_clarabel(seed):
    """The QP's velocity is unique (its impulses need not be): the interior-point method's u agrees
    with clarabel's, for a zero and a nonzero de Saxce term s, to the accuracy it stops at (its
    Newton matrix's rounding ends it near 1e-6 m/s: it is the globaliser, the active-set polish
    supplies the last digits)."""
    rng = np.random.default_rng(seed)
    P = random_contacts(rng)
    n, nv = len(P["mu"]), P["M"].shape[0]
    for s in (np.zeros(n), rng.uniform(0, 0.3, n)):
        u, work = np.zeros(nv), ip.interior_work(nv, n)
        iterations, measure = ip.cone_qp(n, P["J"], P["W"], P["M"], P["mu"], P["ctree"], P["trees"], P["ufree"],
                                         P["bias"], s, u, 1e-11, work)
        assert iterations >= 0 and measure < 1e-4
        assert np.abs(u - clarabel_cone_qp(P, s)).max() < 1e-4


@pytest.mark.parametrize("seed", range(4))
def test_fixed_point_solves_the_coulomb_law(seed):
    """De Saxce's fixed point, then the active-set polish, certifies the exact law (the de Saxce
    residual of robodyn.contact.coulomb) to 1e-10 m/s, from zero impulses."""
    rng = np.random.default_rng(seed)
    P = random_contacts(rng, mu=0.3)
    n, nv = len(P["mu"]), P["M"].shape[0]
    lam, u = np.zeros((n, 3)), np.zeros(nv)
    work = polish_work(nv, n)
    assert ip.desaxce_fixed_point(n, P["J"], P["W"], P["M"], lam, P["bias"], P["mu"], P["ctree"], P["trees"],
                                  P["ufree"], u, 1e-10, False, work[10]) > 0
    res = np.zeros(NRES)
    u = P["ufree"] + np.einsum("crv,cr->v", P["Y"], lam)
    fixed_point = residuals(n, P["J"], P["W"], lam, P["bias"], P["mu"], P["ctree"], P["trees"], u, 1e-3, 1e-7, res)
    assert fixed_point < 1e-2  # six passes on QPs solved to ~1e-6: near, not there; the polish finishes it
    r = solve_ncp(n, P["J"], P["Y"], P["W"], P["M"], lam, P["bias"], P["mu"], P["ctree"], P["trees"], P["ufree"], u,
                  1e-3, 1e-10, GLOBALISE_AFTER + 50, res, work)
    assert r <= 1e-10
    assert np.all(lam[:, 0] >= 0) and np.all(np.hypot(lam[:, 1], lam[:, 2]) <= P["mu"] * lam[:, 0] * (1 + 1e-9) + 1e-15)


def test_pile_step_the_active_set_method_alone_does_not_finish():
    """A captured step of the box pile (tests/data/contact/pile_step.npz: 48 contacts, redundant
    face contacts between boxes): the active-set method and Gauss-Seidel alone stall far above the
    tolerance within GLOBALISE_AFTER iterations; with the globaliser the step is certified to
    1e-10 m/s, and the impulses satisfy the law checked here independently (cone, Signorini)."""
    P = dict(np.load(Path(__file__).parent / "data" / "contact" / "pile_step.npz"))
    n, nv = len(P["mu"]), P["M"].shape[0]
    Y = np.einsum("vw,crw->crv", np.linalg.inv(P["M"]), P["J"])
    out = {}
    for maxit in (GLOBALISE_AFTER, 2000):
        lam, u, res = P["lam"].copy(), np.zeros(nv), np.zeros(NRES)
        r = solve_ncp(n, P["J"], Y, P["W"], P["M"], lam, P["bias"], P["mu"], P["ctree"], P["trees"], P["ufree"], u,
                      float(P["h"]), 1e-10, maxit, res, polish_work(nv, n))
        out[maxit] = r, lam
    assert out[GLOBALISE_AFTER][0] > 1e-8
    r, lam = out[2000]
    assert r <= 1e-10
    u = P["ufree"] + np.einsum("crv,cr->v", Y, lam)
    U = np.einsum("crv,v->cr", P["J"], u)
    U[:, 0] += P["bias"][:, 0]
    assert np.all(lam[:, 0] >= 0) and np.all(U[:, 0] >= -1e-9)
    assert np.all(np.hypot(lam[:, 1], lam[:, 2]) <= P["mu"] * lam[:, 0] * (1 + 1e-9) + 1e-15)
    assert np.abs(lam[:, 0] * U[:, 0]).max() < 1e-9 * lam[:, 0].max()
