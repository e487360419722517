"""Rigid contact by complementarity: velocity-level time stepping with exact Coulomb friction.

One step of length h from (q, v) (Stewart & Trinkle 1996; Anitescu & Potra 1997; Moreau-Jean):

1. contacts at q (point x, normal n from a to b, gap d) with their frame [n, t1, t2] and the
   Jacobian J_c (3, nv) of b's velocity relative to a's at x, built from the CRBA's world motion
   subspaces;
2. the free velocity u_f = v + h M^-1 (tau - C v - g) (ABA), and the CRBA mass matrix M,
   factorised (Cholesky) once per tree of the model (M is block diagonal over root subtrees);
3. impulses lambda_c (N s, in [n, t1, t2]) with u = u_f + M^-1 sum_c J_c^T lambda_c such that at
   every contact, with the local velocity U_c = J_c u + (b_c, 0, 0):
   - Signorini on the linearised gap: U_n >= 0, lambda_n >= 0, U_n lambda_n = 0, with
     b_c = d / h for d >= 0 (a contact may close exactly, never pass) and b_c = beta d / h for
     d < 0 (Baumgarte: a fraction beta of a penetration is removed per step, time constant h / beta);
     with restitution e, a contact closing faster than `restitution_velocity` that reaches the
     surface within the step takes b_c = e J_n v (Newton's law: it leaves at e times its approach speed);
   - Coulomb's cone ||lambda_t|| <= mu lambda_n, stick (U_t = 0) inside it, and when sliding
     lambda_t = -mu lambda_n U_t / ||U_t|| (maximum dissipation: on the boundary, against the motion);
4. q+ = q (+) h u through `semi_implicit_update` with qdd = qdd_free + M^-1 J^T lambda / h (for a
   free joint, u is the velocity in the frame of the start of the step; see the kernel).

Solver "ncp": block Gauss-Seidel over contacts (Jean & Moreau's non-smooth contact dynamics), each
3x3 local problem solved exactly: take-off (lambda = 0) when the local free velocity separates,
stick (lambda = -W^-1 r) when inside the cone, else sliding: with lambda_n eliminated through U_n = 0,
lambda_t(g) = -(S + g I)^-1 c (S the tangential Schur complement of W), and the scalar g >= 0 found
by safeguarded Newton so that ||lambda_t|| = mu lambda_n (then U_t = -g lambda_t: against lambda_t).
The solution is certified by the de Saxce residual (the Coulomb law as one cone complementarity,
Acary & Brogliato 2008): per contact W_nn ||lambda - P_K(lambda - (U + mu ||U_t|| e_n) / W_nn)||
(m/s), zero exactly when the law holds; the step has converged when its maximum is <= tolerance.

Residuals recorded per step (robodyn.simulation.result.SolverRecord): that NCP residual (m/s),
Signorini max |min(W_nn lambda_n, U_n)| (m/s), cone violation max(||lambda_t|| - mu lambda_n, 0) / h
(N), sliding-direction error max ||lambda_t / (mu lambda_n) + U_t / ||U_t|||| over contacts sliding
faster than 1000 tolerance (dimensionless; 0: friction on the cone boundary against the slip),
penetration max(-d, 0) at the start of the step (m), sweeps, contacts, loaded contacts, and the
contacts in a Painleve configuration: loaded, sliding at the start of the step along d with
W_nn - mu W_nt . d <= 0 (the normal compliance under sliding friction), where the
acceleration-level problem may have no solution or several; the velocity-level step then still
returns an impulse satisfying the law (a tangential impact), and the run warns.

Warm start: each contact starts from last step's impulse of the same contact (the stiction
memory of robodyn.contact.stage: matched by geometry pair and feature, else by point).
"""

from __future__ import annotations

import math
import warnings
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from ..errors import DataError
from ..kernels.dynamics import crba
from ..kernels.spatial import add, cross, dot, jit, jit_inline, scale, store3, vec3
from ..model.joints import FREE
from ..model.layout import BI, HI, I_CODE, I_IV, I_NV, I_PARENT
from . import collision as col
from . import stage as st

SOLVERS = {"ncp": 1}
# parameters (RigidWork.params)
P_SOLVER, P_TOL, P_MAXIT, P_E, P_EVEL, P_BETA, P_WARM = range(7)
NP = 7
# residual columns of one step
(R_NCP, R_SIGNORINI, R_CONE, R_DISSIPATION, R_PENETRATION, R_ITER, R_NCON, R_ACTIVE, R_PAINLEVE) = range(9)
NRES = 9
LOCAL_TAKEOFF, LOCAL_STICK, LOCAL_SLIDE = 0, 1, 2
STATUS_OK, STATUS_NONFINITE = -1, 1

RigidWork = namedtuple("RigidWork", "params M wd trees body_tree J Y W lam bias mu ctree u ufree res polish")
RigidWork.__doc__ = ("Rigid contact buffers: parameters, mass matrix / Cholesky factor (nv, nv), world motion subspaces "
                     "(nv, 6), tree DoF ranges (ntrees, 2) and each body's tree; per contact Jacobian and M^-1 J^T "
                     "(cap, 3, nv), Delassus block (cap, 6: nn n1 n2 11 12 22), impulse (cap, 3), bias and the "
                     "velocity at the start of the step [bias, u_n, u_t1, u_t2] (cap, 4), mu, trees (cap, 2); the velocity u and free velocity (nv,); this step's residuals (NRES,); "
                     "the direct solve's buffers (G, rhs, rows, columns, backup impulses, modes, slip directions).")
#: most unknowns of the direct solve on the contact modes (beyond: Gauss-Seidel alone)
POLISH_ROWS = 192


def polish_work(nv: int, cap: int):
    m = min(3 * cap, POLISH_ROWS)
    e = np.zeros
    return (e((m, m)), e(m), np.zeros((m, 3), dtype=np.int64), e((m, nv)), e((cap, 3)), np.zeros(cap, dtype=np.int64),
            e((cap, 2)))


class ContactSolverWarning(UserWarning):
    """A rigid contact solver did not reach its tolerance at some step (named in the message)."""


class PainleveWarning(ContactSolverWarning):
    """A sliding contact met a Painleve configuration (the acceleration-level problem may have no
    or several solutions); the velocity-level step resolved it by an impulse (named steps)."""


@dataclass(frozen=True)
class RigidContact:
    """Rigid contact with exact Coulomb friction for `robodyn.simulate(..., contact=RigidContact())`.

    solver "ncp" (exact second-order cone, see the module doc); tolerance on the NCP residual (m/s)
    and max_iterations (Gauss-Seidel sweeps per step); restitution e in [0, 1] (Newton's law) for
    contacts approaching faster than restitution_velocity (m/s); baumgarte beta in (0, 1]: the
    fraction of a penetration removed per step; contacts are found up to `margin` (m) of separation
    (it must exceed the distance a body closes in a step, or it may pass into a surface by up to
    that distance); warm_start from last step's impulses; `record` keeps every contact of every step.
    friction_edges is the polyhedral cone's edge count for the LCP solvers (not used by "ncp").
    """

    solver: str = "ncp"
    tolerance: float = 1e-10
    max_iterations: int = 2000
    restitution: float = 0.0
    restitution_velocity: float = 1e-2
    baumgarte: float = 0.2
    friction_edges: int = 8
    margin: float = 0.01
    warm_start: bool = True
    record: bool = True

    def __post_init__(self):
        if self.solver not in SOLVERS:
            hint = " ('lcp', 'pgs' and 'relaxed' are not implemented yet)" if self.solver in (
                "lcp", "pgs", "relaxed") else ""
            raise DataError(f"RigidContact solver must be one of {sorted(SOLVERS)}, got {self.solver!r}{hint}")
        for key, lo, hi in (("tolerance", 0.0, math.inf), ("restitution", 0.0, 1.0), ("restitution_velocity", 0.0, math.inf),
                            ("baumgarte", 0.0, 1.0), ("margin", 0.0, math.inf)):
            value = getattr(self, key)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise DataError(f"RigidContact {key} must be a number, got {value!r}") from None
            if not (math.isfinite(value) and lo <= value <= hi):
                raise DataError(f"RigidContact {key} must be in [{lo}, {hi}], got {value!r}")
            object.__setattr__(self, key, value)
        if self.tolerance <= 0 or self.baumgarte <= 0:
            raise DataError("RigidContact tolerance and baumgarte must be positive")
        for key in ("max_iterations", "friction_edges"):
            value = getattr(self, key)
            if not isinstance(value, (int, np.integer)) or value < (1 if key == "max_iterations" else 3):
                raise DataError(f"RigidContact {key} must be an integer >= {1 if key == 'max_iterations' else 3}, "
                                f"got {value!r}")

    def law_array(self) -> np.ndarray:
        """The detection stage's parameters (robodyn.contact.stage L_*): only the margin is used."""
        law = np.zeros(st.LAW)
        law[st.L_MARGIN] = self.margin
        return law

    def params(self) -> np.ndarray:
        p = np.zeros(NP)
        p[P_SOLVER], p[P_TOL], p[P_MAXIT] = SOLVERS[self.solver], self.tolerance, self.max_iterations
        p[P_E], p[P_EVEL], p[P_BETA], p[P_WARM] = self.restitution, self.restitution_velocity, self.baumgarte, self.warm_start
        return p


def model_trees(model) -> tuple[np.ndarray, np.ndarray]:
    """((ntrees, 2) DoF ranges [lo, hi) of the root subtrees, (nb,) each kernel body's tree). When a
    subtree's DoFs are not contiguous, one tree spans all DoFs (M is then factorised whole)."""
    mf, mi = model._buffers
    nb = int(mi[0])
    tree = np.full(max(nb, 1), -1, dtype=np.int64)
    ranges = []
    for i in range(nb):
        b = HI + BI * i
        parent = int(mi[b + I_PARENT])
        if parent < 0:
            tree[i] = len(ranges)
            ranges.append([int(mi[b + I_IV]), int(mi[b + I_IV]) + int(mi[b + I_NV])])
        else:
            tree[i] = tree[parent]
            lo, hi = int(mi[b + I_IV]), int(mi[b + I_IV]) + int(mi[b + I_NV])
            r = ranges[tree[i]]
            if mi[b + I_NV] and lo != r[1]:
                return np.array([[0, model.nv]], dtype=np.int64), np.zeros(max(nb, 1), dtype=np.int64)
            r[1] = max(r[1], hi)
    if not ranges:
        ranges = [[0, 0]]
    return np.array(ranges, dtype=np.int64), tree


def rigid_work(model, contact: RigidContact | None, capacity: int) -> RigidWork:
    """Buffers for `model` and up to `capacity` contacts (a 1-contact stub when contact is None)."""
    nv, e = model.nv, np.zeros
    trees, body_tree = model_trees(model)
    cap = max(int(capacity), 1)
    params = contact.params() if contact is not None else np.zeros(NP)
    return RigidWork(params, e((nv, nv)), e((max(nv, 1), 6)), trees, body_tree, e((cap, 3, nv)), e((cap, 3, nv)),
                     e((cap, 6)), e((cap, 3)), e((cap, 4)), e(cap), np.full((cap, 2), -1, dtype=np.int64), e(nv),
                     e(nv), e(NRES), polish_work(nv, cap))


def rigid_stub(nv: int, nb: int) -> RigidWork:
    """The buffers of a run without rigid contact (same types, no room)."""
    e = np.zeros
    return RigidWork(e(NP), e((nv, nv)), e((max(nv, 1), 6)), np.zeros((1, 2), dtype=np.int64),
                     np.zeros(max(nb, 1), dtype=np.int64), e((1, 3, nv)), e((1, 3, nv)), e((1, 6)), e((1, 3)),
                     e((1, 4)), e(1), np.full((1, 2), -1, dtype=np.int64), e(nv), e(nv), e(NRES),
                     polish_work(nv, 1))


def regrown(work: RigidWork, capacity: int) -> RigidWork:
    nv, cap, e = work.u.shape[0], capacity, np.zeros
    return work._replace(J=e((cap, 3, nv)), Y=e((cap, 3, nv)), W=e((cap, 6)), lam=e((cap, 3)), bias=e((cap, 4)),
                         mu=e(cap), ctree=np.full((cap, 2), -1, dtype=np.int64), polish=polish_work(nv, cap))


# ---------------------------------------------------------------- linear algebra per tree
@jit
def cholesky_trees(M, trees):
    """In-place lower Cholesky factor of each tree's diagonal block of M; False if one is not positive definite."""
    for t in range(trees.shape[0]):
        lo, hi = trees[t, 0], trees[t, 1]
        for j in range(lo, hi):
            s = M[j, j]
            for k in range(lo, j):
                s -= M[j, k] * M[j, k]
            if not s > 0.0:
                return False
            d = math.sqrt(s)
            M[j, j] = d
            for i in range(j + 1, hi):
                s = M[i, j]
                for k in range(lo, j):
                    s -= M[i, k] * M[j, k]
                M[i, j] = s / d
    return True


@jit
def solve_tree(L, lo, hi, x):
    """x[lo:hi] = (L L^T)^-1 x[lo:hi] for one tree's factor."""
    for i in range(lo, hi):
        s = x[i]
        for k in range(lo, i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(hi - 1, lo - 1, -1):
        s = x[i]
        for k in range(i + 1, hi):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@jit
def tree_dot(a, b, trees, t0, t1):
    """a . b over the DoFs of trees t0 and t1 (-1: none)."""
    s = 0.0
    for t in (t0, t1):
        if t >= 0:
            for j in range(trees[t, 0], trees[t, 1]):
                s += a[j] * b[j]
    return s


@jit
def tree_axpy(a, x, y, trees, t0, t1):
    """y += a x over the DoFs of trees t0 and t1."""
    for t in (t0, t1):
        if t >= 0:
            for j in range(trees[t, 0], trees[t, 1]):
                y[j] += a * x[j]


# ---------------------------------------------------------------- the local Coulomb problem
@jit
def cone_projection(zn, z1, z2, mu):
    """Euclidean projection of z onto the cone ||z_t|| <= mu z_n."""
    nt = math.sqrt(z1 * z1 + z2 * z2)
    if nt <= mu * zn:
        return zn, z1, z2
    if mu * nt <= -zn:
        return 0.0, 0.0, 0.0
    a = (zn + mu * nt) / (1.0 + mu * mu)
    return a, mu * a * z1 / nt, mu * a * z2 / nt


@jit
def slide_eval(g, S11, S12, S22, c1, c2, Wnn, Wn1, Wn2, rn, mu):
    """Sliding branch at multiplier g: (lambda_t, lambda_n, residual ||lambda_t|| - mu lambda_n, its derivative)."""
    a11, a22 = S11 + g, S22 + g
    det = a11 * a22 - S12 * S12
    l1 = -(a22 * c1 - S12 * c2) / det
    l2 = -(a11 * c2 - S12 * c1) / det
    ln = (-rn - Wn1 * l1 - Wn2 * l2) / Wnn
    nt = math.sqrt(l1 * l1 + l2 * l2)
    d1 = -(a22 * l1 - S12 * l2) / det
    d2 = -(a11 * l2 - S12 * l1) / det
    dnt = (l1 * d1 + l2 * d2) / nt if nt > 0.0 else 0.0
    return l1, l2, ln, nt - mu * ln, dnt + mu * (Wn1 * d1 + Wn2 * d2) / Wnn


@jit
def local_coulomb(Wnn, Wn1, Wn2, W11, W12, W22, rn, r1, r2, mu):
    """Exact solution (lambda_n, lambda_1, lambda_2, mode) of the local Coulomb problem U = W lambda + r
    (W 3x3 symmetric positive definite in the contact frame [n, t1, t2]); see the module doc."""
    if rn >= 0.0:
        return 0.0, 0.0, 0.0, LOCAL_TAKEOFF
    if mu <= 0.0:
        return -rn / Wnn, 0.0, 0.0, LOCAL_STICK
    # stick: W lambda = -r by a 3x3 Cholesky factorisation
    L11 = math.sqrt(Wnn)
    L21, L31 = Wn1 / L11, Wn2 / L11
    L22 = math.sqrt(max(W11 - L21 * L21, 1e-300))
    L32 = (W12 - L31 * L21) / L22
    L33 = math.sqrt(max(W22 - L31 * L31 - L32 * L32, 1e-300))
    y1 = -rn / L11
    y2 = (-r1 - L21 * y1) / L22
    y3 = (-r2 - L31 * y1 - L32 * y2) / L33
    l2 = y3 / L33
    l1 = (y2 - L32 * l2) / L22
    ln = (y1 - L21 * l1 - L31 * l2) / L11
    if ln >= 0.0 and math.sqrt(l1 * l1 + l2 * l2) <= mu * ln:
        return ln, l1, l2, LOCAL_STICK
    # slide: g >= 0 with ||lambda_t(g)|| = mu lambda_n(g); g(0) > 0 > g(inf) = mu rn / Wnn
    S11, S12, S22 = W11 - Wn1 * Wn1 / Wnn, W12 - Wn1 * Wn2 / Wnn, W22 - Wn2 * Wn2 / Wnn
    c1, c2 = r1 - Wn1 * rn / Wnn, r2 - Wn2 * rn / Wnn
    lo, hi = 0.0, math.sqrt(c1 * c1 + c2 * c2) * Wnn / (mu * -rn) + abs(S11) + abs(S22)
    for _ in range(200):
        l1, l2, ln, f, df = slide_eval(hi, S11, S12, S22, c1, c2, Wnn, Wn1, Wn2, rn, mu)
        if f <= 0.0:
            break
        lo, hi = hi, 2.0 * hi
    g = hi
    for _ in range(100):
        l1, l2, ln, f, df = slide_eval(g, S11, S12, S22, c1, c2, Wnn, Wn1, Wn2, rn, mu)
        if f > 0.0:
            lo = g
        else:
            hi = g
        if abs(f) <= 1e-15 * (mu * abs(ln) + 1e-300) or hi - lo <= 4e-16 * hi:
            break
        step = g - f / df if df < 0.0 else -1.0
        g = step if lo < step < hi else 0.5 * (lo + hi)
    return ln, l1, l2, LOCAL_SLIDE


# ---------------------------------------------------------------- setting up the contacts
@jit
def jacobian_rows(mi, wd, J, c, body, sign, x, n, t1, t2):
    """Add sign * the rows [n, t1, t2] of the world velocity of point x moving with `body` to J[c]."""
    j = body
    while j >= 0:
        b = HI + BI * j
        for d in range(mi[b + I_IV], mi[b + I_IV] + mi[b + I_NV]):
            sv, sw = vec3(wd[d], 0), vec3(wd[d], 3)
            J[c, 0, d] += sign * (dot(n, sv) + dot(cross(x, n), sw))
            J[c, 1, d] += sign * (dot(t1, sv) + dot(cross(x, t1), sw))
            J[c, 2, d] += sign * (dot(t2, sv) + dot(cross(x, t2), sw))
        j = mi[b + I_PARENT]


@jit
def free_velocity(mi, v, qdd, h, u):
    """u = v + h qdd, plus h (w x v_lin) for a free joint's linear part (the velocity at the end of the
    step in the frame of its start, as semi_implicit_update moves it)."""
    for j in range(v.shape[0]):
        u[j] = v[j] + h * qdd[j]
    for i in range(mi[0]):
        b = HI + BI * i
        if mi[b + I_CODE] == FREE:
            iv = mi[b + I_IV]
            w, vb = vec3(v, iv + 3), vec3(v, iv)
            c = cross(w, vb)
            for r in range(3):
                u[iv + r] += h * c[r]


@jit
def setup_contacts(mi, gi, gf, contacts, cgeom, n, v, h, params, wd, M, trees, body_tree, J, Y, W, lam, bias, mu,
                   ctree, table, prev_key, prev_slip, nprev):
    """Jacobians, M^-1 J^T, Delassus blocks, biases, friction and warm-start impulses of n contacts.
    Returns the deepest penetration (m)."""
    e, evel, beta, warm = params[P_E], params[P_EVEL], params[P_BETA], params[P_WARM] > 0.0
    deepest = 0.0
    for c in range(n):
        row = contacts[c]
        ga, gb = cgeom[c, 0], cgeom[c, 1]
        ba, bb = gi[ga, 0], gi[gb, 0]
        t0 = body_tree[ba] if ba >= 0 else -1
        t1_ = body_tree[bb] if bb >= 0 else -1
        if t1_ == t0:
            t1_ = -1
        if t0 < 0:
            t0, t1_ = t1_, -1
        ctree[c, 0], ctree[c, 1] = t0, t1_
        x, nrm = vec3(row, 0), vec3(row, 3)
        ta, tb = col.tangent_basis(nrm)
        for t in (t0, t1_):
            if t >= 0:
                for r in range(3):
                    for d in range(trees[t, 0], trees[t, 1]):
                        J[c, r, d] = 0.0
        jacobian_rows(mi, wd, J, c, bb, 1.0, x, nrm, ta, tb)
        jacobian_rows(mi, wd, J, c, ba, -1.0, x, nrm, ta, tb)
        for r in range(3):
            for t in (t0, t1_):
                if t >= 0:
                    for d in range(trees[t, 0], trees[t, 1]):
                        Y[c, r, d] = J[c, r, d]
                    solve_tree(M, trees[t, 0], trees[t, 1], Y[c, r])
        W[c, 0] = tree_dot(J[c, 0], Y[c, 0], trees, t0, t1_)
        W[c, 1] = tree_dot(J[c, 0], Y[c, 1], trees, t0, t1_)
        W[c, 2] = tree_dot(J[c, 0], Y[c, 2], trees, t0, t1_)
        W[c, 3] = tree_dot(J[c, 1], Y[c, 1], trees, t0, t1_)
        W[c, 4] = tree_dot(J[c, 1], Y[c, 2], trees, t0, t1_)
        W[c, 5] = tree_dot(J[c, 2], Y[c, 2], trees, t0, t1_)
        gap = row[6]
        deepest = max(deepest, -gap)
        un = tree_dot(J[c, 0], v, trees, t0, t1_)  # approach speed at the start of the step
        b = gap / h if gap >= 0.0 else beta * gap / h
        if e > 0.0 and un < -evel and gap + h * un <= 0.0:
            b = min(b, e * un)
        bias[c, 0], bias[c, 1] = b, un
        bias[c, 2], bias[c, 3] = tree_dot(J[c, 1], v, trees, t0, t1_), tree_dot(J[c, 2], v, trees, t0, t1_)
        mu[c] = max(gf[ga, st.G_MU], gf[gb, st.G_MU])
        lam[c, 0] = lam[c, 1] = lam[c, 2] = 0.0
        if warm:
            r = st.previous_slip(table, prev_key, prev_slip, nprev, ga, gb, row[7], x)
            if r >= 0:
                p = vec3(prev_slip[r], 0)  # last step's impulse on b, world
                lam[c, 0], lam[c, 1], lam[c, 2] = max(dot(p, nrm), 0.0), dot(p, ta), dot(p, tb)
    return deepest


# ---------------------------------------------------------------- the solver
@jit
def velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u):
    """u = u_free + sum_c Y_c^T lambda_c."""
    for j in range(u.shape[0]):
        u[j] = ufree[j]
    for c in range(n):
        for r in range(3):
            tree_axpy(lam[c, r], Y[c, r], u, trees, ctree[c, 0], ctree[c, 1])


@jit
def local_velocity(c, J, u, bias, trees, t0, t1):
    return (tree_dot(J[c, 0], u, trees, t0, t1) + bias[c, 0], tree_dot(J[c, 1], u, trees, t0, t1),
            tree_dot(J[c, 2], u, trees, t0, t1))


@jit
def gauss_seidel_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u):
    """One block Gauss-Seidel sweep with exact local solves; returns the largest W_nn |d lambda| (m/s)."""
    change = 0.0
    for c in range(n):
        t0, t1 = ctree[c, 0], ctree[c, 1]
        U = local_velocity(c, J, u, bias, trees, t0, t1)
        w = W[c]
        l0, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
        rn = U[0] - (w[0] * l0 + w[1] * l1 + w[2] * l2)
        r1 = U[1] - (w[1] * l0 + w[3] * l1 + w[4] * l2)
        r2 = U[2] - (w[2] * l0 + w[4] * l1 + w[5] * l2)
        m0, m1, m2, _ = local_coulomb(w[0], w[1], w[2], w[3], w[4], w[5], rn, r1, r2, mu[c])
        d0, d1, d2 = m0 - l0, m1 - l1, m2 - l2
        if d0 != 0.0 or d1 != 0.0 or d2 != 0.0:
            tree_axpy(d0, Y[c, 0], u, trees, t0, t1)
            tree_axpy(d1, Y[c, 1], u, trees, t0, t1)
            tree_axpy(d2, Y[c, 2], u, trees, t0, t1)
            lam[c, 0], lam[c, 1], lam[c, 2] = m0, m1, m2
            change = max(change, w[0] * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    return change


@jit
def residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res):
    """The step's residuals into res (R_* columns; see the module doc)."""
    ncp = sig = cone = diss = 0.0
    active = painleve = 0
    for c in range(n):
        U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
        ln, l1, l2, m = lam[c, 0], lam[c, 1], lam[c, 2], mu[c]
        wnn = W[c, 0]
        ut = math.sqrt(U[1] * U[1] + U[2] * U[2])
        z = cone_projection(ln - (U[0] + m * ut) / wnn, l1 - U[1] / wnn, l2 - U[2] / wnn, m)
        ncp = max(ncp, wnn * math.sqrt((ln - z[0]) ** 2 + (l1 - z[1]) ** 2 + (l2 - z[2]) ** 2))
        sig = max(sig, abs(min(wnn * ln, U[0])))
        lt = math.sqrt(l1 * l1 + l2 * l2)
        cone = max(cone, (lt - m * ln) / h)
        if ln > 0.0:
            active += 1
            if m > 0.0 and ut > slip:
                e1, e2 = l1 / (m * ln) + U[1] / ut, l2 / (m * ln) + U[2] / ut
                diss = max(diss, math.sqrt(e1 * e1 + e2 * e2))
            s1, s2 = bias[c, 2], bias[c, 3]  # slip velocity at the start of the step
            s0 = math.sqrt(s1 * s1 + s2 * s2)
            if m > 0.0 and s0 > slip and wnn - m * (W[c, 1] * s1 + W[c, 2] * s2) / s0 <= 0.0:
                painleve += 1
    res[R_NCP], res[R_SIGNORINI], res[R_CONE], res[R_DISSIPATION] = ncp, sig, cone, diss
    res[R_ACTIVE], res[R_PAINLEVE] = active, painleve
    return ncp


@jit
def mode_solve(n, J, Y, lam, bias, mu, ctree, trees, ufree, mode, sdir, G, rhs, rows, col):
    """Impulses with every contact held in its mode: 0 free (lambda = 0), 1 stick (U = 0, 3 rows),
    2 slide (U_n = 0, lambda_t = -mu lambda_n d with d = sdir[c], 1 row); a linear system solved
    directly by Gaussian elimination with partial pivoting on G + eps I (eps = 1e-12 max |G_ii|:
    redundant contacts make G singular; eps picks the least-norm impulses and moves velocities by
    eps |lambda|). False when the rows exceed the buffers or a pivot vanishes."""
    m = 0
    for c in range(n):
        need = 3 if mode[c] == 1 else (1 if mode[c] == 2 else 0)
        if m + need > G.shape[0]:
            return False
        for r in range(need):
            rows[m + r, 0], rows[m + r, 1], rows[m + r, 2] = c, r, mode[c]
        m += need
    for c in range(n):
        lam[c, 0] = lam[c, 1] = lam[c, 2] = 0.0
    if m == 0:
        return True
    big_diag = 0.0
    for j in range(m):  # column j: the generalised direction M^-1 J^T e of unknown j
        c, r = rows[j, 0], rows[j, 1]
        col[j, :] = 0.0
        for t in (ctree[c, 0], ctree[c, 1]):
            if t >= 0:
                for d in range(trees[t, 0], trees[t, 1]):
                    col[j, d] = Y[c, r, d]
                    if rows[j, 2] == 2:
                        col[j, d] -= mu[c] * (sdir[c, 0] * Y[c, 1, d] + sdir[c, 1] * Y[c, 2, d])
    for i in range(m):
        c, r = rows[i, 0], rows[i, 1]
        t0, t1 = ctree[c, 0], ctree[c, 1]
        for j in range(m):
            cj = rows[j, 0]
            a0, a1 = ctree[cj, 0], ctree[cj, 1]
            shared = (a0 >= 0 and (a0 == t0 or a0 == t1)) or (a1 >= 0 and (a1 == t0 or a1 == t1))
            G[i, j] = tree_dot(J[c, r], col[j], trees, t0, t1) if shared else 0.0
        rhs[i] = -(tree_dot(J[c, r], ufree, trees, t0, t1) + (bias[c, 0] if r == 0 else 0.0))
        big_diag = max(big_diag, abs(G[i, i]))
    eps = 1e-12 * big_diag
    for i in range(m):
        G[i, i] += eps
    for k in range(m):
        p, big = k, abs(G[k, k])
        for i in range(k + 1, m):
            if abs(G[i, k]) > big:
                p, big = i, abs(G[i, k])
        if big == 0.0:
            return False
        if p != k:
            for j in range(m):
                G[k, j], G[p, j] = G[p, j], G[k, j]
            rhs[k], rhs[p] = rhs[p], rhs[k]
        for i in range(k + 1, m):
            f = G[i, k] / G[k, k]
            if f != 0.0:
                for j in range(k + 1, m):
                    G[i, j] -= f * G[k, j]
                rhs[i] -= f * rhs[k]
    for i in range(m - 1, -1, -1):
        s = rhs[i]
        for j in range(i + 1, m):
            s -= G[i, j] * rhs[j]
        rhs[i] = s / G[i, i]
    for j in range(m):
        c, r = rows[j, 0], rows[j, 1]
        if rows[j, 2] == 2:
            lam[c, 0] = rhs[j]
            lam[c, 1], lam[c, 2] = -mu[c] * rhs[j] * sdir[c, 0], -mu[c] * rhs[j] * sdir[c, 1]
        else:
            lam[c, r] = rhs[j]
    return True


@jit
def polish(n, J, Y, lam, bias, mu, ctree, trees, u, ufree, ncp, G, rhs, rows, col, mode, sdir):
    """An active-set Newton step on the contact modes (Gauss-Seidel is slow on stacks and lets
    redundant contacts' tangential impulses circulate): modes from the iterate (free when unloaded,
    sliding when slipping faster than 1000 times the current residual, else stick), solved by
    mode_solve, then up to 6 passes that move a stick impulse outside its cone to sliding (against
    its tangential impulse), a negative normal impulse to free, and a sliding direction onto the new
    slip. lam is overwritten (projected onto the cones); False when mode_solve fails."""
    for c in range(n):
        U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
        ut = math.sqrt(U[1] * U[1] + U[2] * U[2])
        if lam[c, 0] <= 0.0 and U[0] > 0.0:
            mode[c] = 0
        elif mu[c] > 0.0 and ut > 1e3 * ncp:
            mode[c] = 2
            sdir[c, 0], sdir[c, 1] = U[1] / ut, U[2] / ut
        else:
            mode[c] = 1
    for _ in range(6):
        if not mode_solve(n, J, Y, lam, bias, mu, ctree, trees, ufree, mode, sdir, G, rhs, rows, col):
            return False
        velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
        changed = False
        for c in range(n):
            ln, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
            if mode[c] != 0 and ln < 0.0:
                mode[c], changed = 0, True
            elif mode[c] == 1 and math.sqrt(l1 * l1 + l2 * l2) > mu[c] * ln * (1.0 + 1e-12):
                lt = math.sqrt(l1 * l1 + l2 * l2)
                mode[c], changed = 2, True
                sdir[c, 0], sdir[c, 1] = -l1 / lt, -l2 / lt
            elif mode[c] == 2:
                U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
                ut = math.sqrt(U[1] * U[1] + U[2] * U[2])
                if ut > 0.0 and (U[1] / ut - sdir[c, 0]) ** 2 + (U[2] / ut - sdir[c, 1]) ** 2 > 1e-24:
                    sdir[c, 0], sdir[c, 1] = U[1] / ut, U[2] / ut
                    changed = True
            elif mode[c] == 0:
                U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
                if U[0] < 0.0:
                    mode[c], changed = 1, True
        if not changed:
            break
    for c in range(n):  # into the cones (a mode still wrong is left to Gauss-Seidel)
        lam[c, 0], lam[c, 1], lam[c, 2] = cone_projection(lam[c, 0], lam[c, 1], lam[c, 2], mu[c])
    return True


@jit
def solve_ncp(n, J, Y, W, lam, bias, mu, ctree, trees, ufree, u, h, tol, maxit, res, polish_work):
    """Block Gauss-Seidel to the NCP residual tol (m/s) or maxit sweeps, with a direct solve on the
    contact modes (polish) every 8 sweeps that is kept when it lowers the residual; u the velocity
    after the step."""
    G, rhs, rows, col, backup, mode, sdir = polish_work
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    slip = max(1e3 * tol, 1e-12)
    it = 0
    ncp = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
    while ncp > tol and it < maxit:
        change = gauss_seidel_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u)
        it += 1
        if change <= tol or it == maxit or it % 8 == 0:
            velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)  # no drift of the running sum
            ncp = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
            if ncp > tol and it % 8 == 0 and it < maxit:
                for c in range(n):
                    for r in range(3):
                        backup[c, r] = lam[c, r]
                if polish(n, J, Y, lam, bias, mu, ctree, trees, u, ufree, ncp, G, rhs, rows, col, mode, sdir):
                    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
                    trial = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
                    if trial < ncp:
                        ncp = trial
                        continue
                for c in range(n):
                    for r in range(3):
                        lam[c, r] = backup[c, r]
                velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
                ncp = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
    res[R_ITER] = it
    return ncp


# ---------------------------------------------------------------- after the solve
@jit
def impulses_out(n, contacts, lam, h, cforce, prev_key, prev_slip, cgeom, nprev, table):
    """Contact forces on b (world, N: impulse / h) for the log, and this step's impulses as the next
    step's warm start (in the stiction memory rows [impulse (3), point (3)])."""
    for c in range(n):
        nrm = vec3(contacts[c], 3)
        ta, tb = col.tangent_basis(nrm)
        p = add(add(scale(nrm, lam[c, 0]), scale(ta, lam[c, 1])), scale(tb, lam[c, 2]))
        store3(cforce[c], 0, scale(p, 1.0 / h))
        prev_key[c, 0], prev_key[c, 1], prev_key[c, 2] = cgeom[c, 0], cgeom[c, 1], contacts[c, 7]
        store3(prev_slip[c], 0, p)
        for r in range(3):
            prev_slip[c, 3 + r] = contacts[c, r]
    nprev[0] = n
    st.rebuild_table(table, prev_key, n)


@jit_inline
def rigid_step(mf, mi, use_armature, h, scene, kin, broad, found, memory, rig, q, v, qdd, dyn):
    """Stages 1, 2 and 4 of a rigid-contact step: contacts at q, then qdd (the free acceleration on
    entry) gets the impulses' M^-1 J^T lambda / h. Returns STATUS_OK, STATUS_CAPACITY or
    STATUS_NONFINITE (a mass matrix that is not positive definite)."""
    st.body_states(mf, mi, q, v, dyn.cq, dyn.sq, kin.pose, kin.twist)
    st.geometry_poses(scene, kin)
    status = st.detect(scene, kin, broad, found)
    if status != STATUS_OK:
        return status
    n = found.ncon[0]
    res = rig.res
    res[:] = 0.0
    res[R_NCON] = n
    if n == 0:
        memory.nprev[0] = 0
        return STATUS_OK
    crba(mf, mi, q, dyn.cq, dyn.sq, use_armature, rig.M, dyn.w, rig.wd)
    if not cholesky_trees(rig.M, rig.trees):
        return STATUS_NONFINITE
    res[R_PENETRATION] = setup_contacts(mi, scene.gi, scene.gf, found.contacts, found.cgeom, n, v, h, rig.params,
                                        rig.wd, rig.M, rig.trees, rig.body_tree, rig.J, rig.Y, rig.W, rig.lam,
                                        rig.bias, rig.mu, rig.ctree, memory.table, memory.prev_key, memory.prev_slip,
                                        memory.nprev[0])
    ufree = rig.ufree
    free_velocity(mi, v, qdd, h, ufree)
    solve_ncp(n, rig.J, rig.Y, rig.W, rig.lam, rig.bias, rig.mu, rig.ctree, rig.trees, ufree, rig.u, h,
              rig.params[P_TOL], int(rig.params[P_MAXIT]), res, rig.polish)
    # qdd += (u - u_free) / h = M^-1 J^T lambda / h
    for j in range(v.shape[0]):
        qdd[j] += (rig.u[j] - ufree[j]) / h
    impulses_out(n, found.contacts, rig.lam, h, found.cforce, memory.prev_key, memory.prev_slip, found.cgeom,
                 memory.nprev, memory.table)
    return STATUS_OK


# ---------------------------------------------------------------- reports after a run
def convergence_warnings(residuals: np.ndarray, tolerance: float, dt: float, solver: str) -> None:
    """Warn (ContactSolverWarning / PainleveWarning) naming the steps that did not converge or met a
    Painleve configuration; residuals (N, NRES)."""
    bad = np.flatnonzero(residuals[:, R_NCP] > tolerance)
    if bad.size:
        k = int(bad[0])
        worst = int(bad[np.argmax(residuals[bad, R_NCP])])
        warnings.warn(f"rigid contact solver {solver!r} did not reach its tolerance {tolerance:g} m/s at {bad.size} "
                      f"step(s), first at step {k} (t = {k * dt:.6g} s: residual {residuals[k, R_NCP]:.3g} m/s after "
                      f"{int(residuals[k, R_ITER])} sweeps), worst at step {worst} ({residuals[worst, R_NCP]:.3g} m/s)",
                      ContactSolverWarning, stacklevel=3)
    pain = np.flatnonzero(residuals[:, R_PAINLEVE] > 0)
    if pain.size:
        k = int(pain[0])
        warnings.warn(f"Painleve configuration at {pain.size} step(s), first at step {k} (t = {k * dt:.6g} s): a sliding "
                      "contact's normal compliance under friction W_nn - mu W_nt . d is <= 0, so the acceleration-level "
                      "rigid problem has no solution or several there; the velocity-level step returned an impulse "
                      "that satisfies the Coulomb law (a tangential impact, residual in traj.solver)",
                      PainleveWarning, stacklevel=3)
