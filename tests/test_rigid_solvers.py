"""The rigid contact solvers besides "ncp" (robodyn.contact.lcp: "pgs", "lcp"; robodyn.contact.relaxed:
"relaxed") on the analytic cases, Lemke's method against brute force on small LCPs, PGS against
Lemke, and the relaxation against clarabel (a test-only oracle) on random cone QPs.

Tolerances: the polyhedral cone of k = 8 edges is exact for a slide along an edge (the incline's
downhill and the cube's +x are the contact frame's first tangent, edge 0), and biased between
edges: along a face normal (22.5 deg for k = 8) friction is mu N cos(pi / k), stated and tested.
The relaxation glides: a sliding contact separates at mu ||U_t|| (tested with its closed form)."""

import itertools
import warnings

import numpy as np
import pytest

import robodyn
from robodyn.contact import RigidContact
from robodyn.contact import lcp as L
from robodyn.contact import relaxed as R
from robodyn.contact.coulomb import R_NCP
from robodyn.contact.rigid import NRES, ContactSolverWarning, LemkeWarning
from robodyn.robots.scenes import free_box, ground, incline_rotation, on_incline

G = 9.81
SOLVERS = ("pgs", "lcp", "relaxed")
R_STATUS = L.R_STATUS


def quiet(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no solver warning: every step converged
        return robodyn.simulate(*args, **kw)


def stack(n: int = 5, mu: float = 0.5):
    scene = ground(friction=mu)
    for i in range(n):
        scene = scene.combined(free_box(f"box{i}", position=(0, 0, 0.05 + 0.1 * i), friction=mu))
    return scene


def sliding_cube(solver, v0=1.0, mu=0.4, dt=1e-4, duration=0.4, heading=0.0, **kw):
    scene = free_box(friction=mu).combined(ground(friction=mu))
    v = np.zeros(6)
    v[:2] = v0 * np.cos(heading), v0 * np.sin(heading)
    return quiet(scene, None, None, v, duration, dt, contact=RigidContact(solver=solver, **kw))


# ---------------------------------------------------------------- analytic cases
@pytest.mark.parametrize("solver", SOLVERS)
def test_block_sticks_on_an_incline(solver):
    theta, mu = np.radians(15.0), 0.5  # tan 15 deg = 0.268 < mu cos(pi / 8) = 0.46: inside the polygon too
    scene = free_box(friction=mu).combined(ground(friction=mu, incline=theta))
    q0 = on_incline(scene, theta, 0.05)
    traj = quiet(scene, None, q0, None, 10.0, 1e-3, contact=RigidContact(solver=solver, record=False))
    assert np.linalg.norm(traj.q[-1, :3] - q0[:3]) < 1e-6
    assert traj.solver.converged.all() and traj.solver.penetration.max() < 1e-9


@pytest.mark.parametrize("solver", ["pgs", "lcp"])
def test_polyhedral_block_slides_down_an_edge_at_g_sin_minus_mu_cos(solver):
    theta, mu = np.radians(30.0), 0.3
    scene = free_box(friction=mu).combined(ground(friction=mu, incline=theta))
    q0 = on_incline(scene, theta, 0.05)
    traj = quiet(scene, None, q0, None, 1.0, 1e-3, contact=RigidContact(solver=solver))
    a = np.polyfit(traj.t[10:], traj.v[10:, 0], 1)[0]  # body x = downhill = the first tangent: edge 0
    expected = G * (np.sin(theta) - mu * np.cos(theta))
    assert abs(a - expected) < 1e-3 * expected
    assert traj.solver.dissipation.max() < 1e-6  # friction exactly uphill
    # in contact throughout (Lemke's basic solutions may leave one of the 4 redundant corners unloaded)
    normal = incline_rotation(theta) @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(traj.q[:, :3] @ normal, 0.05, atol=1e-9)


@pytest.mark.parametrize("solver", ["pgs", "lcp"])
def test_polyhedral_sliding_cube_stops_at_v0_over_mu_g(solver):
    mu, v0 = 0.4, 1.0
    traj = sliding_cube(solver, v0, mu)
    moving = np.linalg.norm(traj.v[:, :3], axis=1) > 1e-9
    stop = traj.t[np.argmin(moving)]
    assert abs(stop - v0 / (mu * G)) < 1e-3 * v0 / (mu * G)  # 0.2548 s
    assert abs(traj.q[-1, 0] - v0**2 / (2 * mu * G)) < 1e-3 * v0**2 / (2 * mu * G)  # 0.1274 m
    sliding = np.flatnonzero(moving[:-1])
    assert np.all(traj.solver.active[sliding] >= 3)  # in contact at every step (Lemke: 3 of 4 corners may do)
    np.testing.assert_allclose(traj.q[:, 2], 0.05, atol=1e-9)


def test_pgs_oblique_slide_is_biased_by_at_most_cos_pi_over_k():
    """Between edges the polygon's friction is weaker: along a face normal (pi / k off an edge) it
    is mu N cos(pi / k) against the slip, the bound; the stop time is v0 / (mu g cos(pi / k))."""
    mu, v0, k = 0.4, 1.0, 8
    traj = sliding_cube("pgs", v0, mu, dt=1e-4, duration=0.4, heading=np.pi / k, friction_edges=k)
    moving = np.linalg.norm(traj.v[:, :3], axis=1) > 1e-9
    stop = traj.t[np.argmin(moving)]
    expected = v0 / (mu * G * np.cos(np.pi / k))  # 0.2758 s, against the round cone's 0.2548 s
    assert abs(stop - expected) < 1e-3 * expected
    heading = np.arctan2(traj.v[1:2000, 1], traj.v[1:2000, 0])
    np.testing.assert_allclose(heading, np.pi / k, atol=1e-9)  # a face normal is a stable slip direction
    # 16 edges halve the bias
    traj = sliding_cube("pgs", v0, mu, dt=1e-4, duration=0.4, heading=np.pi / 16, friction_edges=16)
    stop = traj.t[np.argmin(np.linalg.norm(traj.v[:, :3], axis=1) > 1e-9)]
    assert abs(stop - v0 / (mu * G * np.cos(np.pi / 16))) < 1e-3 * stop


@pytest.mark.parametrize("solver", SOLVERS)
def test_stack_of_five_boxes_rests(solver):
    # Gauss-Seidel needs more sweeps on the first steps from zero impulses; later steps are warm
    traj = quiet(stack(), None, None, None, 2.0, 2e-3, contact=RigidContact(solver=solver, record=False,
                                                                            max_iterations=20000))
    assert np.abs(traj.q[-1] - traj.q[0]).max() < 1e-6
    assert traj.solver.penetration.max() < 1e-6 and traj.solver.converged.all()
    assert np.all(traj.solver.contacts == 20)
    assert np.median(traj.solver.iterations) <= (40 if solver == "lcp" else 150)


def test_relaxed_sliding_cube_glides_off_the_ground_at_mu_times_its_slip():
    """Anitescu's relaxation: a sliding contact's normal velocity is mu ||U_t||, not 0. From v0 on
    flat ground the first step gives (vertical and horizontal momentum, U_n = mu U_t, lambda_t =
    mu lambda_n) slip v1 = (v0 - mu g h) / (1 + mu^2) and lift-off speed mu v1; the box then hops.
    The total friction impulse is still mu times the total normal impulse, so it stops at about
    v0 / (mu g)."""
    mu, v0, h = 0.4, 1.0, 1e-4
    traj = sliding_cube("relaxed", v0, mu, dt=h)
    v1 = (v0 - mu * G * h) / (1 + mu**2)
    np.testing.assert_allclose(traj.v[1, :3], [v1, 0.0, mu * v1], atol=1e-9)  # 0.862, 0, 0.345 m/s
    np.testing.assert_allclose(traj.v[1, 3:], 0.0, atol=1e-9)
    moving = np.linalg.norm(traj.v[:, :3], axis=1) > 1e-6
    sliding = np.flatnonzero(moving[:-1])
    apex = (mu * v1) ** 2 / (2 * G)  # a ballistic hop: 6.0 mm high, 2 mu v1 / g = 70 ms long
    assert abs(traj.q[:, 2].max() - 0.05 - apex) < 1e-2 * apex
    airborne = np.sum(traj.solver.active[sliding] == 0)  # the exact law: never
    assert abs(airborne * h - 2 * mu * v1 / G) < 2e-2 * 2 * mu * v1 / G
    stop = traj.t[np.argmin(moving)]
    assert abs(stop - v0 / (mu * G)) < 5e-3 * v0 / (mu * G)
    assert traj.solver.converged.all()


def test_relaxed_block_on_an_incline_hovers_h_mu_v_above_it():
    """Starting from rest the slip grows smoothly, so the box does not hop: each step's linearised
    gap ends at h U_n = h mu ||U_t||, so it hovers h mu v above the incline while accelerating at
    the exact g (sin - mu cos)."""
    theta, mu, h = np.radians(30.0), 0.3, 1e-3
    scene = free_box(friction=mu).combined(ground(friction=mu, incline=theta))
    q0 = on_incline(scene, theta, 0.05)
    traj = quiet(scene, None, q0, None, 1.0, h, contact=RigidContact(solver="relaxed"))
    normal = incline_rotation(theta) @ np.array([0.0, 0.0, 1.0])
    height = traj.q[:, :3] @ normal - 0.05
    speed = traj.v[:, 0]
    np.testing.assert_allclose(height[100:], h * mu * speed[100:], rtol=1e-2)  # 0.7 mm at 1 s
    a = np.polyfit(traj.t[10:], speed[10:], 1)[0]
    assert abs(a - G * (np.sin(theta) - mu * np.cos(theta))) < 1e-3 * a
    # the exact law's Signorini residual min(W_nn lambda_n, U_n) reports the gliding contacts
    assert traj.solver.signorini[500:].min() > 1e-3 and traj.solver.converged.all()


# ---------------------------------------------------------------- warm start and reports
@pytest.mark.parametrize("solver", SOLVERS)
def test_warm_start_makes_a_resting_box_free(solver):
    scene = free_box(friction=0.5).combined(ground(friction=0.5))
    warm = quiet(scene, None, None, None, 0.2, 1e-3, contact=RigidContact(solver=solver, record=False))
    cold = quiet(scene, None, None, None, 0.2, 1e-3, contact=RigidContact(solver=solver, record=False,
                                                                          warm_start=False))
    # Lemke: last step's impulses already solve the step; Gauss-Seidel: a few sweeps instead of 8-10
    assert warm.solver.iterations[10:].mean() <= (0 if solver == "lcp" else 0.3 * cold.solver.iterations[10:].mean())
    assert cold.solver.iterations[10:].min() > 0
    np.testing.assert_allclose(warm.q, cold.q, atol=1e-9)


def test_lemke_beyond_its_size_falls_back_to_pgs_with_a_named_warning():
    scene = free_box(friction=0.5).combined(ground(friction=0.5))  # 4 contacts x (64 + 2) > LEMKE_MAX
    law = RigidContact(solver="lcp", friction_edges=64, warm_start=False)
    with pytest.warns(LemkeWarning, match=r"refused more than LEMKE_MAX = 240 unknowns .* at 10 step\(s\), first at "
                                          r"step 0 .*solved by projected Gauss-Seidel"):
        traj = robodyn.simulate(scene, None, None, None, 0.01, 1e-3, contact=law)
    assert traj.solver.converged.all()


def test_polyhedral_solver_that_stops_short_warns_with_its_measure():
    with pytest.warns(ContactSolverWarning, match=r"'pgs' did not reach its tolerance 1e-10 m/s \(the "
                                                  r"polyhedral-cone LCP's natural residual\).*first at step 0"):
        robodyn.simulate(stack(3), None, None, None, 0.01, 2e-3, contact=RigidContact(solver="pgs", max_iterations=1))


def test_bad_solver_and_edge_counts_are_named():
    with pytest.raises(robodyn.DataError, match=r"one of \['lcp', 'ncp', 'pgs', 'relaxed'\], got 'qp'"):
        RigidContact(solver="qp")
    for k in (2, 65, 4.0):
        with pytest.raises(robodyn.DataError, match="friction_edges must be an integer in \\[3, 64\\]"):
            RigidContact(solver="pgs", friction_edges=k)


# ---------------------------------------------------------------- the kernels on small problems
def problem(J, M, ufree, b, mu):
    """Solver inputs for contacts on one tree: J (n, 3, nv), M (nv, nv), free velocity, biases, mu."""
    n, _, nv = J.shape
    Y = np.array([[np.linalg.solve(M, J[c, r]) for r in range(3)] for c in range(n)])
    W = np.array([[(J[c] @ Y[c].T)[i, j] for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
                  for c in range(n)])
    bias = np.zeros((n, 4))
    bias[:, 0] = b
    return dict(J=J, Y=Y, W=W, bias=bias, mu=np.asarray(mu, float), ctree=np.tile([0, -1], (n, 1)).astype(np.int64),
                trees=np.array([[0, nv]], dtype=np.int64), ufree=np.asarray(ufree, float), M=M)


def random_problem(rng, n, extra=2, spread=1.0):
    nv = 3 * n + extra  # J full rank: the Delassus matrix G is positive definite
    A = rng.normal(size=(nv, nv))
    return problem(rng.normal(size=(n, 3, nv)), A @ A.T + nv * np.eye(nv), rng.normal(size=nv) * spread,
                   rng.normal(size=n) * 0.1, rng.uniform(0.05, 1.0, n))


def solve(P, solver, k=8, tol=1e-12, maxit=100000):
    n = P["J"].shape[0]
    lam, u, res = np.zeros((n, 3)), np.zeros_like(P["ufree"]), np.zeros(NRES)
    args = (n, P["J"], P["Y"], P["W"], lam, P["bias"], P["mu"], P["ctree"], P["trees"], P["ufree"], u, 1e-3, tol, maxit,
            res)
    if solver == "relaxed":
        R.solve_relaxed(*args, R.relaxed_work(P["J"].shape[2], n))
    else:
        L.solve_polyhedral(*args, L.lcp_work(n, k, solver == "lcp"), solver == "lcp")
    return lam, u, res


def brute_force_lcp(A, q):
    """Every z >= 0 with w = A z + q >= 0 and z . w = 0, by trying each complementary basis."""
    m, out = len(q), []
    for support in itertools.product((0, 1), repeat=m):
        s = np.flatnonzero(support)
        z = np.zeros(m)
        if s.size:
            try:
                z[s] = np.linalg.solve(A[np.ix_(s, s)], -q[s])
            except np.linalg.LinAlgError:
                continue
        w = A @ z + q
        if z.min() >= -1e-12 and w.min() >= -1e-12:
            out.append(z)
    return out


def lemke_solve(A, q):
    m = len(q)
    T = np.zeros((m, 2 * m + 2))
    T[:, :m], T[:, m:2 * m], T[:, 2 * m], T[:, -1] = np.eye(m), -A, -1.0, q
    basis = np.zeros(m, dtype=np.int64)
    code, pivots = L.lemke(T, m, basis, 1000)
    z = np.zeros(m)
    for i, b in enumerate(basis):
        if m <= b < 2 * m:
            z[b - m] = max(T[i, -1], 0.0)
    return code, z


def test_lemke_matches_brute_force_on_small_lcps():
    rng = np.random.default_rng(0)
    # a textbook case (Murty 1988, ex. 2.8 style): A positive definite, unique solution z = (1, 0, 3)
    A = np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 1.0], [0.0, 1.0, 2.0]])
    z = np.array([1.0, 0.0, 3.0])
    q = -A @ z + np.array([0.0, 4.0, 0.0])
    code, zl = lemke_solve(A, q)
    assert code == 0 and np.allclose(zl, z, atol=1e-12)
    for _ in range(40):
        m = int(rng.integers(2, 8))
        B = rng.normal(size=(m, m))
        S = rng.normal(size=(m, m))
        A = B @ B.T + 0.1 * np.eye(m) + (S - S.T)  # positive definite, not symmetric: a unique solution
        q = rng.normal(size=m)
        (ref,) = brute_force_lcp(A, q)
        code, zl = lemke_solve(A, q)
        assert code == 0
        np.testing.assert_allclose(zl, ref, atol=1e-10)
    # no solution: w = -z - 1 >= 0 has no z >= 0: a secondary ray, named
    assert lemke_solve(np.array([[-1.0]]), np.array([-1.0]))[0] == L.LEMKE_RAY


def test_lemke_solves_the_stewart_trinkle_lcp_exactly():
    """On random contact problems the tableau's solution satisfies the LCP w = A z + q found by brute
    force over its complementary bases (k = 3 edges, one contact: 5 unknowns), and the impulses
    satisfy the polyhedral law to rounding."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        P = random_problem(rng, 1)
        P["bias"][:, 0] = -abs(P["bias"][:, 0])  # pressing: a loaded contact
        k = 3
        work = L.lcp_work(1, k, True)
        m = L.lcp_tableau(1, P["J"], P["Y"], P["W"], P["bias"], P["mu"], P["ctree"], P["trees"], P["ufree"], work[0],
                          work[1])
        A, q = -work[1][:m, m:2 * m], work[1][:m, -1].copy()
        code, z = lemke_solve(A, q)
        assert code == 0
        w = A @ z + q
        assert z.min() >= 0 and w.min() >= -1e-12 and abs(z @ w) < 1e-12
        sols = brute_force_lcp(A, q)
        assert sols and any(np.allclose(A @ s + q, w, atol=1e-9) for s in sols)
        lam, u, res = solve(P, "lcp", k=k)
        assert res[R_NCP] < 1e-12 and res[R_STATUS] == L.SOLVED


def test_pgs_and_lemke_agree_on_small_problems():
    rng = np.random.default_rng(2)
    for _ in range(30):
        P = random_problem(rng, int(rng.integers(1, 4)))
        P["mu"] *= 0.5  # small friction: unique solutions
        k = int(rng.choice([4, 6, 8]))
        _, u_lemke, res_lemke = solve(P, "lcp", k=k)
        _, u_pgs, res_pgs = solve(P, "pgs", k=k)
        assert res_lemke[R_STATUS] == L.SOLVED and res_lemke[R_NCP] < 1e-12 and res_pgs[R_NCP] < 1e-12
        np.testing.assert_allclose(u_pgs, u_lemke, atol=1e-9 * max(1.0, np.abs(u_lemke).max()))
    # and along a whole slide of the box (its velocities are unique)
    a, b = (sliding_cube(s, dt=1e-3, duration=0.3) for s in ("pgs", "lcp"))
    np.testing.assert_allclose(a.v, b.v, atol=1e-8)  # PGS to its tolerance 1e-10 m/s


def test_relaxed_matches_clarabel_on_random_cone_qps():
    clarabel = pytest.importorskip("clarabel")
    import scipy.sparse as sp

    rng = np.random.default_rng(3)
    for _ in range(30):
        n = int(rng.integers(1, 6))
        P = random_problem(rng, n)
        lam, u, res = solve(P, "relaxed")
        assert res[R_NCP] < 1e-11
        Jf = P["J"].reshape(3 * n, -1)
        Gm = Jf @ np.linalg.solve(P["M"], Jf.T)
        r = Jf @ P["ufree"] + np.column_stack([P["bias"][:, 0], np.zeros((n, 2))]).ravel()
        A = -np.diag(np.column_stack([P["mu"], np.ones((n, 2))]).ravel())  # s = (mu lambda_n, lambda_t) in SOC
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
        sol = clarabel.DefaultSolver(sp.csc_matrix(np.triu(Gm)), r, sp.csc_matrix(A), np.zeros(3 * n),
                                     [clarabel.SecondOrderConeT(3)] * n, settings).solve()
        assert str(sol.status) in ("Solved", "AlmostSolved")
        x = np.array(sol.x)
        u_ref = P["ufree"] + np.linalg.solve(P["M"], Jf.T @ x)
        np.testing.assert_allclose(u, u_ref, atol=1e-5 * np.abs(u_ref).max())  # clarabel's own accuracy
        ours, theirs = (0.5 * z @ Gm @ z + r @ z for z in (lam.ravel(), x))
        assert ours <= theirs + 1e-9 * abs(theirs)  # ours is at least as good
        lt = np.hypot(lam[:, 1], lam[:, 2])
        assert np.all(lt <= P["mu"] * lam[:, 0] * (1 + 1e-12) + 1e-15)


def test_local_solvers_on_one_contact_meet_their_laws():
    """Each local solve is exact: the polyhedral one against the k-gon conditions (its LCP residual),
    the relaxed one against the cone QP's natural residual, on random W and r."""
    rng = np.random.default_rng(4)
    table = L.lcp_work(1, 8, False)[0]
    for _ in range(2000):
        B = rng.normal(size=(3, 3))
        Wm = B @ B.T + 0.05 * np.eye(3)
        w = Wm[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
        r = rng.normal(size=3)
        mu = rng.uniform(0.05, 2.0)
        lam = np.array(L.local_polyhedral(w, *r, mu, table))
        U = Wm @ lam + r
        assert L.contact_lcp_residual(w[0], *lam, *U, mu, table) < 1e-11 * (1 + np.abs(r).max())
        lam = np.array(R.local_relaxed(w, *r, mu))
        U = Wm @ lam + r
        z = lam - U / w[0]
        nt = np.hypot(z[1], z[2])
        if nt <= mu * z[0]:
            p = z
        elif mu * nt <= -z[0]:
            p = 0 * z
        else:
            a = (z[0] + mu * nt) / (1 + mu * mu)
            p = np.array([a, mu * a * z[1] / nt, mu * a * z[2] / nt])
        assert w[0] * np.linalg.norm(lam - p) < 1e-11 * (1 + np.abs(r).max())
