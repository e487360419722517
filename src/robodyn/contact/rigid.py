"""Rigid contact by complementarity: velocity-level time stepping with exact Coulomb friction.

One step of length h from (q, v) (Stewart & Trinkle 1996; Anitescu & Potra 1997; Moreau-Jean):

1. contacts at q (point x, normal n from a to b, gap d) with their frame [n, t1, t2] and the
   Jacobian J_c (3, nv) of b's velocity relative to a's at x, built from the CRBA's world motion
   subspaces;
2. the free velocity u_f = v + h M^-1 (tau - C v - g) (ABA), and the CRBA mass matrix M, inverted
   once per tree of the model (M is block diagonal over root subtrees; by Cholesky), so that
   Y_c = M^-1 J_c^T and the 3x3 Delassus blocks W_c = J_c Y_c take one pass per contact;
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

Joint limits (robodyn.contact.limits) join the contacts as frictionless rows in joint space.

Solver "ncp" (robodyn.contact.ncp): an active-set Newton method on the contact modes (free, stick,
slide along d), started from the warm start's modes, with block Gauss-Seidel as its fallback and its
source of new modes. With the modes fixed, the step is a linear system (stick: U = 0; slide: U_n = 0
with lambda_t . d = -mu lambda_n, and the Newton linearisation of lambda_t = -mu lambda_n U_t /
||U_t|| across d as a compliant row), solved by Richardson iteration on the exact residual,
preconditioned through the primal matrix M + rho A^T C (nv x nv; redundant contacts do not make it
singular); the modes are then corrected (a stick impulse outside its cone slides, a negative normal
impulse frees, a slip that reverses sticks, a sliding direction follows the slip: quadratic
convergence once the modes are right). A mode system with no solution (redundant contacts asking
for velocities no rigid motion gives: a face landing with non-coplanar gaps) is met by an
active-set ratio step to the first cone boundary, and a contact that closes takes its local
problem's mode. A step still unsolved after robodyn.contact.ncp.GLOBALISE_AFTER
iterations (a pile: many redundant face contacts, where the mode search cycles) calls a globaliser
once: de Saxce's fixed point (Acary, Cadoux, Lemarechal & Malick 2011), the Coulomb law as a
sequence of convex cone QPs with the term mu ||U_t|| held fixed, each solved by a primal-dual
interior-point method (robodyn.contact.interior), whose impulses give the active-set method its
modes; the better of the two results is kept. The Gauss-Seidel sweep (Jean & Moreau's non-smooth contact
dynamics) solves each 3x3 local problem exactly: take-off (lambda = 0) when the local free velocity separates,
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
returns an impulse satisfying the law (a tangential impact), and the run warns. The energy along
the run (kinetic, potential, total per sample) is `traj.energy(model)`.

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
from ..kernels.crba import crba
from ..kernels.spatial import (
    add,
    body_int,
    cross,
    dofs_of,
    dot,
    jit,
    jit_inline,
    mat3,
    scale,
    store3,
    store_world_axes,
    vec3,
)
from ..model.joints import FREE
from ..model.layout import I_CODE, I_IV, I_NV, I_PARENT, MI_NB
from . import collision as col
from . import stage as st
from .coulomb import R_ITER, R_NCON, R_NCP, R_PAINLEVE, R_PENETRATION
from .lcp import LEMKE_MAX, LEMKE_PIVOTS, LEMKE_RAY, LEMKE_TOO_LARGE, R_STATUS, lcp_work, solve_polyhedral
from .limits import limit_rows, limits_out, near_limit
from .ncp import polish_work, solve_ncp
from .relaxed import relaxed_work, solve_relaxed
from .trees import contact_rows, invert_trees, rows_dot

SOLVER_NCP, SOLVER_LCP, SOLVER_PGS, SOLVER_RELAXED = 1, 2, 3, 4
SOLVERS = {"ncp": SOLVER_NCP, "lcp": SOLVER_LCP, "pgs": SOLVER_PGS, "relaxed": SOLVER_RELAXED}
#: what each solver's R_NCP column (SolverRecord.residual, m/s) measures, and what R_ITER counts
SOLVER_MEASURES = {"ncp": ("the exact Coulomb law's de Saxce residual", "iterations"),
                   "lcp": ("the polyhedral-cone LCP's natural residual", "pivots"),
                   "pgs": ("the polyhedral-cone LCP's natural residual", "sweeps"),
                   "relaxed": ("the relaxed (cone QP) law's natural residual", "iterations")}
# parameters (RigidWork.params)
P_SOLVER, P_TOL, P_MAXIT, P_E, P_EVEL, P_BETA, P_WARM, P_EDGES = range(8)
NP = 8
#: residual columns per step: robodyn.contact.coulomb's R_*, then R_STATUS (robodyn.contact.lcp)
NRES = R_STATUS + 1
STATUS_OK, STATUS_NONFINITE = -1, 1

RigidWork = namedtuple("RigidWork", "params M Minv wd trees body_tree J Y W lam bias mu ctree u ufree res polish lcp relaxed limits "
                                    "mass_state")
RigidWork.__doc__ = ("Rigid contact buffers: parameters, mass matrix and its inverse per tree (nv, nv), world motion subspaces "
                     "(nv, 6), tree DoF ranges (ntrees, 2) and each body's tree; per contact Jacobian and M^-1 J^T "
                     "(cap, 3, nv), Delassus block (cap, 6: nn n1 n2 11 12 22), impulse (cap, 3), bias and the "
                     "velocity at the start of the step [bias, u_n, u_t1, u_t2] (cap, 4), mu, trees (cap, 2); the velocity u and free velocity (nv,); this step's residuals (NRES,); "
                     "the direct solve's buffers (G, rhs, rows, columns, backup impulses, modes, slip directions); "
                     "the polyhedral solvers' (edge table (k, 4), Lemke's tableau and basis, backup impulses: "
                     "robodyn.contact.lcp.lcp_work); the relaxed solver's active-set buffers "
                     "(robodyn.contact.relaxed.relaxed_work); the joint-limit rows' buffers; mass_state "
                     "[constant, known] (int64, 2): every tree is one free body, whose M in body coordinates is "
                     "constant, and M, Minv already hold it.")


class ContactSolverWarning(UserWarning):
    """A rigid contact solver did not reach its tolerance at some step (named in the message)."""


class PainleveWarning(ContactSolverWarning):
    """A sliding contact met a Painleve configuration (the acceleration-level problem may have no
    or several solutions); the velocity-level step resolved it by an impulse (named steps)."""


class LemkeWarning(ContactSolverWarning):
    """Solver "lcp": Lemke's pivoting did not solve some steps (a secondary ray, its pivot limit, or
    more than robodyn.contact.lcp.LEMKE_MAX unknowns); those steps were solved by PGS (named steps)."""


@dataclass(frozen=True)
class RigidContact:
    """Rigid contact by complementarity for `robodyn.simulate(..., contact=RigidContact())`.

    solver, each with its own convergence measure recorded as SolverRecord.residual (m/s) and
    compared with `tolerance`:

    - "ncp" (default): the exact Coulomb cone (see the module doc), block Gauss-Seidel with an
      active-set polish; measure: the de Saxce residual; max_iterations: iterations per step;
    - "pgs": a polyhedral cone of `friction_edges` edges (Stewart-Trinkle LCP, robodyn.contact.lcp)
      by projected Gauss-Seidel with exact local solves; measure: the LCP's natural residual;
    - "lcp": the same LCP solved exactly by Lemke's pivoting (up to robodyn.contact.lcp.LEMKE_MAX
      = 240 unknowns, friction_edges + 2 per contact; beyond, or when Lemke ends on a ray, the step
      is solved by PGS and a LemkeWarning names it); measure as "pgs"; max_iterations bounds the PGS
      sweeps of such steps;
    - "relaxed": Anitescu's convex relaxation (exact cone, a cone QP; robodyn.contact.relaxed), block
      Gauss-Seidel with exact local cone QPs; measure: the relaxed law's natural residual. A sliding
      contact separates at mu times its slip speed (gliding): see that module.

    The other SolverRecord columns are the exact Coulomb law's for every solver, so for "pgs"/"lcp"
    they measure the polygon's approximation (sliding-direction error) and for "relaxed" the
    gliding (Signorini residual = mu ||U_t|| at loaded sliding contacts).

    restitution e in [0, 1] (Newton's law) for contacts approaching faster than
    restitution_velocity (m/s); baumgarte beta in (0, 1]: the fraction of a penetration removed per
    step; contacts are found up to `margin` (m) of separation (it must exceed the distance a body
    closes in a step, or it may pass into a surface by up to that distance); warm_start from last
    step's impulses (projected onto each solver's cone); `record` keeps every contact of every step.
    friction_edges k in [3, 64]: the polyhedral cone's edges d_j at angles 2 pi j / k from the
    contact frame's first tangent (used by "pgs" and "lcp" only; even k makes a slide along an
    edge exact).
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
            raise DataError(f"RigidContact solver must be one of {sorted(SOLVERS)}, got {self.solver!r}")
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
            lo, hi = (1, None) if key == "max_iterations" else (3, 64)
            if (not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < lo
                    or (hi is not None and value > hi)):
                bound = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
                raise DataError(f"RigidContact {key} must be an integer {bound}, got {value!r}")

    def law_array(self) -> np.ndarray:
        """The detection stage's parameters (robodyn.contact.stage L_*): only the margin is used."""
        law = np.zeros(st.LAW)
        law[st.L_MARGIN] = self.margin
        return law

    def params(self) -> np.ndarray:
        """The settings as the flat float array the compiled rigid stage reads (solver code, tolerance, ...)."""
        p = np.zeros(NP)
        p[P_SOLVER], p[P_TOL], p[P_MAXIT] = SOLVERS[self.solver], self.tolerance, self.max_iterations
        p[P_E], p[P_EVEL], p[P_BETA], p[P_WARM] = self.restitution, self.restitution_velocity, self.baumgarte, self.warm_start
        p[P_EDGES] = self.friction_edges
        return p


def model_trees(model) -> tuple[np.ndarray, np.ndarray]:
    """((ntrees, 2) DoF ranges [lo, hi) of the root subtrees, (nb,) each kernel body's tree). When a
    subtree's DoFs are not contiguous, one tree spans all DoFs (M is then factorised whole)."""
    ints = model.packed.body_ints()
    nb = len(ints)
    tree = np.full(max(nb, 1), -1, dtype=np.int64)
    ranges = []
    for i in range(nb):
        b = ints[i]
        parent = int(b[I_PARENT])
        if parent < 0:
            tree[i] = len(ranges)
            ranges.append([int(b[I_IV]), int(b[I_IV]) + int(b[I_NV])])
        else:
            tree[i] = tree[parent]
            lo, hi = int(b[I_IV]), int(b[I_IV]) + int(b[I_NV])
            r = ranges[tree[i]]
            if b[I_NV] and lo != r[1]:
                return np.array([[0, model.nv]], dtype=np.int64), np.zeros(max(nb, 1), dtype=np.int64)
            r[1] = max(r[1], hi)
    if not ranges:
        ranges = [[0, 0]]
    return np.array(ranges, dtype=np.int64), tree


def constant_mass(model) -> bool:
    """Whether every body is a free body on the world (each its own tree): its mass matrix in body
    coordinates (the free joint's velocity convention) is then its constant spatial inertia, and so is M."""
    ints = model.packed.body_ints()
    return len(ints) > 0 and all(int(b[I_PARENT]) < 0 and int(b[I_CODE]) == FREE for b in ints)


def limit_work(nv: int):
    """Joint-limit rows (robodyn.contact.limits): each row's DoF and side (2 nv,), last step's impulses
    (nv, 2: lower, upper), this step's row count (1,)."""
    return np.zeros(2 * max(nv, 1), dtype=np.int64), np.zeros((max(nv, 1), 2)), np.zeros(1, dtype=np.int64)


def rigid_work(model, contact: RigidContact | None, capacity: int) -> RigidWork:
    """Buffers for `model` and up to `capacity` contacts (a 1-contact stub when contact is None)."""
    nv, e = model.nv, np.zeros
    trees, body_tree = model_trees(model)
    cap = max(int(capacity), 1)
    params = contact.params() if contact is not None else np.zeros(NP)
    return RigidWork(params, e((nv, nv)), e((nv, nv)), e((max(nv, 1), 6)), trees, body_tree, e((cap, 3, nv)), e((cap, 3, nv)),
                     e((cap, 6)), e((cap, 3)), e((cap, 4)), e(cap), np.full((cap, 2), -1, dtype=np.int64), e(nv),
                     e(nv), e(NRES), polish_work(nv, cap), _lcp_buffers(params, cap),
                     relaxed_work(nv, cap if int(params[P_SOLVER]) == SOLVER_RELAXED else 1), limit_work(nv),
                     np.array([constant_mass(model), 0], dtype=np.int64))


def _lcp_buffers(params: np.ndarray, cap: int):
    """The polyhedral solvers' buffers (robodyn.contact.lcp.lcp_work): Lemke's tableau only for "lcp",
    the edge table only for "pgs" and "lcp" (a 3-edge stub otherwise)."""
    solver = int(params[P_SOLVER])
    polyhedral = solver in (SOLVER_LCP, SOLVER_PGS)
    return lcp_work(cap if polyhedral else 1, int(params[P_EDGES]) if polyhedral else 3, solver == SOLVER_LCP)


def rigid_stub(nv: int, nb: int) -> RigidWork:
    """The buffers of a run without rigid contact (same types, no room)."""
    e = np.zeros
    return RigidWork(e(NP), e((nv, nv)), e((nv, nv)), e((max(nv, 1), 6)), np.zeros((1, 2), dtype=np.int64),
                     np.zeros(max(nb, 1), dtype=np.int64), e((1, 3, nv)), e((1, 3, nv)), e((1, 6)), e((1, 3)),
                     e((1, 4)), e(1), np.full((1, 2), -1, dtype=np.int64), e(nv), e(nv), e(NRES),
                     polish_work(nv, 1), _lcp_buffers(e(NP), 1), relaxed_work(nv, 1),
                     limit_work(nv), np.zeros(2, dtype=np.int64))


def regrown(work: RigidWork, capacity: int) -> RigidWork:
    nv, cap, e = work.u.shape[0], capacity, np.zeros
    return work._replace(J=e((cap, 3, nv)), Y=e((cap, 3, nv)), W=e((cap, 6)), lam=e((cap, 3)), bias=e((cap, 4)),
                         mu=e(cap), ctree=np.full((cap, 2), -1, dtype=np.int64), polish=polish_work(nv, cap),
                         lcp=_lcp_buffers(work.params, cap),
                         relaxed=relaxed_work(nv, cap if int(work.params[P_SOLVER]) == SOLVER_RELAXED else 1))


# ---------------------------------------------------------------- linear algebra per tree
# ---------------------------------------------------------------- setting up the contacts
@jit_inline
def world_subspaces(mf, mi, pose, wd):
    """wd (nv, 6): every DoF's motion subspace column in world coordinates (at the world origin),
    from the bodies' kernel-frame world poses (robodyn.contact.stage.body_states), as crba writes it."""
    for i in range(mi[MI_NB]):
        store_world_axes(mf, mi, i, mat3(pose[i], 0), vec3(pose[i], 9), wd, 0)


@jit_inline
def jacobian_rows(mi, wd, J, c, body, sign, x, n, t1, t2):
    """Add sign * the rows [n, t1, t2] of the world velocity of point x moving with `body` to J[c]:
    e . (s_v + s_w x x) = e . s_v + (x x e) . s_w for each world motion subspace column (s_v, s_w)."""
    xn, x1, x2 = cross(x, n), cross(x, t1), cross(x, t2)
    j = body
    while j >= 0:
        d0, d1 = dofs_of(mi, j)
        for d in range(d0, d1):
            sv, sw = vec3(wd[d], 0), vec3(wd[d], 3)
            J[c, 0, d] += sign * (dot(n, sv) + dot(xn, sw))
            J[c, 1, d] += sign * (dot(t1, sv) + dot(x1, sw))
            J[c, 2, d] += sign * (dot(t2, sv) + dot(x2, sw))
        j = body_int(mi, j, I_PARENT)


@jit
def free_velocity(mi, v, qdd, h, u):
    """u = v + h qdd, plus h (w x v_lin) for a free joint's linear part (the velocity at the end of the
    step in the frame of its start, as semi_implicit_update moves it)."""
    for j in range(v.shape[0]):
        u[j] = v[j] + h * qdd[j]
    for i in range(mi[MI_NB]):
        if body_int(mi, i, I_CODE) == FREE:
            iv = body_int(mi, i, I_IV)
            w, vb = vec3(v, iv + 3), vec3(v, iv)
            c = cross(w, vb)
            for r in range(3):
                u[iv + r] += h * c[r]


@jit
def setup_contacts(mi, gi, gf, contacts, cgeom, n, v, h, params, wd, Minv, trees, body_tree, J, Y, W, lam, bias, mu,
                   ctree, table, prev_key, prev_slip, nprev):
    """Jacobians, Y = M^-1 J^T (Minv: the trees' inverse mass matrices), Delassus blocks, biases,
    friction and warm-start impulses of n contacts. Returns the deepest penetration (m)."""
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
        contact_rows(J, Y, W, c, Minv, trees, t0, t1_)
        gap = row[6]
        deepest = max(deepest, -gap)
        un, vt1, vt2 = rows_dot(J, c, v, trees, t0, t1_)  # the contact's velocity at the start of the step
        b = gap / h if gap >= 0.0 else beta * gap / h
        if e > 0.0 and un < -evel and gap + h * un <= 0.0:
            b = min(b, e * un)
        bias[c, 0], bias[c, 1] = b, un
        bias[c, 2], bias[c, 3] = vt1, vt2
        mu[c] = max(gf[ga, st.G_MU], gf[gb, st.G_MU])
        lam[c, 0] = lam[c, 1] = lam[c, 2] = 0.0
        if warm:
            r = st.previous_slip(table, prev_key, prev_slip, nprev, ga, gb, row[7], x)
            if r >= 0:
                p = vec3(prev_slip[r], 0)  # last step's impulse on b, world
                lam[c, 0], lam[c, 1], lam[c, 2] = max(dot(p, nrm), 0.0), dot(p, ta), dot(p, tb)
    return deepest


# ---------------------------------------------------------------- the solver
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
def rigid_step(mf, mi, use_armature, h, scene, kin, broad, found, memory, rig, q, v, qdd, dyn, lower, upper, limits):
    """Stages 1, 2 and 4 of a rigid-contact step: contacts at q (and, when `limits`, the joint-limit rows
    of robodyn.contact.limits after them), then qdd (the free acceleration on entry) gets the
    impulses' M^-1 J^T lambda / h. Returns STATUS_OK, STATUS_CAPACITY or STATUS_NONFINITE (a mass
    matrix that is not positive definite)."""
    st.body_states(mf, mi, q, v, dyn.cq, dyn.sq, kin.pose, kin.twist)
    st.geometry_poses(scene, kin)
    status = st.detect(scene, kin, broad, found)
    if status != STATUS_OK:
        return status
    n = found.ncon[0]
    res = rig.res
    res[:] = 0.0
    res[R_NCON] = n
    limit_dof, limit_lam, nlimit = rig.limits
    if n == 0 and not (limits and near_limit(mi, lower, upper, q, v, h, scene.law[st.L_MARGIN])):
        memory.nprev[0] = 0
        if nlimit[0]:
            limit_lam[:, :] = 0.0
            nlimit[0] = 0
        return STATUS_OK
    if rig.mass_state[1]:  # free bodies only, M known: the world motion subspaces are all that changes
        world_subspaces(mf, mi, kin.pose, rig.wd)
    else:
        crba(mf, mi, q, dyn.cq, dyn.sq, use_armature, rig.M, dyn.w, rig.wd)
        if not invert_trees(rig.M, rig.trees, rig.Minv):
            return STATUS_NONFINITE
        rig.mass_state[1] = rig.mass_state[0]
    res[R_PENETRATION] = setup_contacts(mi, scene.gi, scene.gf, found.contacts, found.cgeom, n, v, h, rig.params,
                                        rig.wd, rig.Minv, rig.trees, rig.body_tree, rig.J, rig.Y, rig.W, rig.lam,
                                        rig.bias, rig.mu, rig.ctree, memory.table, memory.prev_key, memory.prev_slip,
                                        memory.nprev[0])
    nl = 0
    if limits:
        nl = limit_rows(mi, lower, upper, q, v, h, rig.params[P_BETA], scene.law[st.L_MARGIN], rig.Minv, rig.trees,
                        rig.body_tree, n, rig.J, rig.Y, rig.W, rig.lam, rig.bias, rig.mu, rig.ctree, limit_dof, limit_lam)
        nlimit[0] = nl
    ufree = rig.ufree
    free_velocity(mi, v, qdd, h, ufree)
    solver = int(rig.params[P_SOLVER])
    n_all = n + nl
    if solver == SOLVER_RELAXED:
        solve_relaxed(n_all, rig.J, rig.Y, rig.W, rig.lam, rig.bias, rig.mu, rig.ctree, rig.trees, ufree, rig.u, h,
                      rig.params[P_TOL], int(rig.params[P_MAXIT]), res, rig.relaxed)
    elif solver != SOLVER_NCP:  # "lcp" (Lemke) or "pgs"
        solve_polyhedral(n_all, rig.J, rig.Y, rig.W, rig.lam, rig.bias, rig.mu, rig.ctree, rig.trees, ufree, rig.u, h,
                         rig.params[P_TOL], int(rig.params[P_MAXIT]), res, rig.lcp, solver == SOLVER_LCP)
    else:
        solve_ncp(n_all, rig.J, rig.Y, rig.W, rig.M, rig.lam, rig.bias, rig.mu, rig.ctree, rig.trees, ufree, rig.u, h,
              rig.params[P_TOL], int(rig.params[P_MAXIT]), res, rig.polish)
    # qdd += (u - u_free) / h = M^-1 J^T lambda / h
    for j in range(v.shape[0]):
        qdd[j] += (rig.u[j] - ufree[j]) / h
    impulses_out(n, found.contacts, rig.lam, h, found.cforce, memory.prev_key, memory.prev_slip, found.cgeom,
                 memory.nprev, memory.table)
    if limits:
        limits_out(n, nl, rig.lam, limit_dof, limit_lam)
    return STATUS_OK


# ---------------------------------------------------------------- reports after a run
def convergence_warnings(residuals: np.ndarray, tolerance: float, dt: float, solver: str) -> None:
    """Warn (ContactSolverWarning / PainleveWarning / LemkeWarning) naming the steps that did not
    converge, met a Painleve configuration, or that Lemke's method did not solve; residuals (N, NRES)."""
    measure, count = SOLVER_MEASURES.get(solver, SOLVER_MEASURES["ncp"])
    bad = np.flatnonzero(residuals[:, R_NCP] > tolerance)
    if bad.size:
        k = int(bad[0])
        worst = int(bad[np.argmax(residuals[bad, R_NCP])])
        lemke = solver == "lcp" and residuals[k, R_STATUS] > 0
        warnings.warn(f"rigid contact solver {solver!r} did not reach its tolerance {tolerance:g} m/s ({measure}) at "
                      f"{bad.size} step(s), first at step {k} (t = {k * dt:.6g} s: residual {residuals[k, R_NCP]:.3g} m/s "
                      f"after {int(residuals[k, R_ITER])} {'PGS sweeps' if lemke else count}), worst at step {worst} "
                      f"({residuals[worst, R_NCP]:.3g} m/s)", ContactSolverWarning, stacklevel=3)
    if solver == "lcp" and residuals.shape[1] > R_STATUS:
        reasons = {LEMKE_RAY: "ended on a secondary ray", LEMKE_PIVOTS: "reached its pivot limit",
                   LEMKE_TOO_LARGE: f"refused more than LEMKE_MAX = {LEMKE_MAX} unknowns (friction_edges + 2 per contact)"}
        for code, why in reasons.items():
            steps = np.flatnonzero(residuals[:, R_STATUS] == code)
            if steps.size:
                k = int(steps[0])
                warnings.warn(f"Lemke's method {why} at {steps.size} step(s), first at step {k} (t = {k * dt:.6g} s, "
                              f"{int(residuals[k, R_NCON])} contacts); those steps were solved by projected Gauss-Seidel "
                              f"instead (residual {residuals[steps, R_NCP].max():.3g} m/s at worst)",
                              LemkeWarning, stacklevel=3)
    pain = np.flatnonzero(residuals[:, R_PAINLEVE] > 0)
    if pain.size:
        k = int(pain[0])
        warnings.warn(f"Painleve configuration at {pain.size} step(s), first at step {k} (t = {k * dt:.6g} s): a sliding "
                      "contact's normal compliance under friction W_nn - mu W_nt . d is <= 0, so the acceleration-level "
                      "rigid problem has no solution or several there; the velocity-level step returned an impulse "
                      "that satisfies the Coulomb law (a tangential impact, residual in traj.solver)",
                      PainleveWarning, stacklevel=3)
