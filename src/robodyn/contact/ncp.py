"""Solver "ncp": an active-set Newton method on the contact modes (polished, mode_solve,
update_modes), with block Gauss-Seidel over contacts and exact local Coulomb solves as its fallback
and its source of modes, and, for a step still unsolved after GLOBALISE_AFTER iterations, de Saxce's
fixed point on interior-point cone QPs as a globaliser (globalised; robodyn.contact.interior)
whose impulses give the active-set method its modes (solve_ncp); see robodyn.contact.rigid's
module doc."""

from __future__ import annotations

import math

import numba
import numpy as np

from ..kernels.spatial import jit, jit_inline
from .coulomb import LOCAL_STICK, LOCAL_TAKEOFF, R_ITER, cone_projection, local_coulomb, residuals
from .interior import desaxce_fixed_point, interior_work
from .trees import local_velocity, lu_factor, lu_solve, rows_axpy, rows_dot, tree_blocks, velocity_from_impulses

#: the proximal weight rho = PROXIMAL / max W_nn of the mode solve (its preconditioner's condition
#: number grows with it, its contraction per iteration is ~ 1 / (1 + PROXIMAL sigma / max W_nn))
PROXIMAL = 1e6
#: most preconditioned iterations of one mode solve
MODE_ITERATIONS = 40
#: most active-set passes (mode solves) of one polish
MODE_PASSES = 16
#: Gauss-Seidel sweeps between two polishes
POLISH_EVERY = 8
#: a mode solve whose largest row residual falls by less than this factor in an iteration has met
#: an inconsistent mode system (no impulses hold every row in its mode): see boundary_step
STALL = 0.9
#: iterations after which an unconverged step calls the globaliser (robodyn.contact.interior) from
#: s = 0, and after which it calls it again from the iterate's slip (the second start finishes most
#: steps the first leaves near the stick-slip boundary of redundant face contacts)
GLOBALISE_AFTER = 64
REGLOBALISE_AFTER = 256
#: the slip speed (m/s) below which a sliding contact's tangent stiffness mu lambda_n / ||U_t|| is capped
SLIP_FLOOR = 1e-9


def polish_work(nv: int, cap: int):
    """Buffers of the mode solve: H (nv, nv) and its pivots (nv,), z (nv,), each contact's row
    velocities (cap, 3), backup impulses (cap, 3), modes (cap,), the sliding contacts' slip
    directions and tangent stiffnesses k (cap, 3: d1, d2, k; k < 0 until known), the impulses
    at the start of a mode solve and its last iteration's step (cap, 3 each), flags (cap,), and the
    globaliser's buffers (robodyn.contact.interior.interior_work)."""
    e, nvb = np.zeros, max(nv, 1)
    return (e((nvb, nvb)), np.zeros(nvb, dtype=np.int64), e(nvb), e((cap, 3)), e((cap, 3)),
            np.zeros(cap, dtype=np.int64), e((cap, 3)), e((cap, 3)), e((cap, 3)), np.zeros(cap, dtype=np.int64),
            interior_work(nv, cap))


@jit_inline
def slide_against(c, l1, l2, mode, sdir):
    """Contact c slides against its tangential impulse (l1, l2) (nonzero), tangent stiffness unknown."""
    lt = math.sqrt(l1 * l1 + l2 * l2)
    mode[c] = 2
    sdir[c, 0], sdir[c, 1], sdir[c, 2] = -l1 / lt, -l2 / lt, -1.0


@jit_inline
def local_step(c, J, W, lam, bias, mu, ctree, trees, u, mode, sdir):
    """Contact c's exact local Coulomb solution with the others held: (lambda_n, lambda_1, lambda_2);
    its mode goes to mode[c] (0 free, 1 stick, 2 slide with the slip direction d = -lambda_t /
    ||lambda_t|| in sdir[c])."""
    U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
    w = W[c]
    l0, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
    rn = U[0] - (w[0] * l0 + w[1] * l1 + w[2] * l2)
    r1 = U[1] - (w[1] * l0 + w[3] * l1 + w[4] * l2)
    r2 = U[2] - (w[2] * l0 + w[4] * l1 + w[5] * l2)
    m0, m1, m2, local = local_coulomb(w[0], w[1], w[2], w[3], w[4], w[5], rn, r1, r2, mu[c])
    mode[c] = 0 if local == LOCAL_TAKEOFF else (1 if local == LOCAL_STICK else 2)
    if mode[c] == 2:
        if m1 * m1 + m2 * m2 > 0.0:
            slide_against(c, m1, m2, mode, sdir)
        else:
            mode[c] = 1
    return m0, m1, m2


@jit
def gauss_seidel_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u, mode, sdir):
    """One block Gauss-Seidel sweep with exact local solves (local_step, whose modes it leaves in mode
    and sdir); returns the largest W_nn |d lambda| (m/s)."""
    change = 0.0
    for c in range(n):
        m0, m1, m2 = local_step(c, J, W, lam, bias, mu, ctree, trees, u, mode, sdir)
        d0, d1, d2 = m0 - lam[c, 0], m1 - lam[c, 1], m2 - lam[c, 2]
        if d0 != 0.0 or d1 != 0.0 or d2 != 0.0:
            rows_axpy(Y, c, d0, d1, d2, u, trees, ctree[c, 0], ctree[c, 1])
            lam[c, 0], lam[c, 1], lam[c, 2] = m0, m1, m2
            change = max(change, W[c, 0] * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    return change


@jit
def probe_modes(n, J, W, lam, bias, mu, ctree, trees, u, mode, sdir):
    """Each contact's local mode at the iterate (local_step with lambda left in place: a Jacobi probe
    that keeps the warm start's impulses, and with them the split of redundant contacts' loads)."""
    for c in range(n):
        local_step(c, J, W, lam, bias, mu, ctree, trees, u, mode, sdir)


@jit_inline
def perpendicular_weight(k, rho):
    """The proximal weight of a sliding contact's perpendicular row, whose compliance is 1 / k."""
    return k * rho / (k + rho) if k > 0.0 else 0.0


@jit
def mode_matrix(n, J, W, M, mu, ctree, trees, mode, sdir, H):
    """H = M + sum_r rho_r A_r^T C_r over the rows of the contacts in their modes, M's tree blocks
    copied (see mode_solve for the rows). Returns rho (0 when no rows)."""
    wmax = 0.0
    for c in range(n):
        if mode[c] != 0:
            wmax = max(wmax, W[c, 0])
    rho = PROXIMAL / wmax if wmax > 0.0 else 0.0
    tree_blocks(H, M, trees)
    for c in range(n):
        if mode[c] == 0:
            continue
        t0, t1 = ctree[c, 0], ctree[c, 1]
        d1, d2 = sdir[c, 0], sdir[c, 1]
        rp = perpendicular_weight(sdir[c, 2], rho) if mode[c] == 2 else 0.0
        for ki in range(2):
            ti = t0 if ki == 0 else t1
            if ti < 0:
                continue
            for i in range(trees[ti, 0], trees[ti, 1]):
                if mode[c] == 1:
                    a0, a1, a2 = rho * J[c, 0, i], rho * J[c, 1, i], rho * J[c, 2, i]
                else:  # normal row (impulse along n - mu d . t) and perpendicular row (along d_perp . t)
                    a0 = rho * (J[c, 0, i] - mu[c] * (d1 * J[c, 1, i] + d2 * J[c, 2, i]))
                    p = rp * (-d2 * J[c, 1, i] + d1 * J[c, 2, i])
                    a1, a2 = -d2 * p, d1 * p
                rows_axpy(J, c, a0, a1, a2, H[i], trees, t0, t1)
    return rho


@jit_inline
def inside(ln, l1, l2, m):
    """Whether an impulse is in its cone ||lambda_t|| <= m lambda_n (m = 0: lambda_n >= 0 only, a
    frictionless row)."""
    if ln < 0.0:
        return False
    return m == 0.0 or l1 * l1 + l2 * l2 <= (m * ln) ** 2


@jit_inline
def first_exit(s0, s1, s2, d0, d1, d2, m, amax):
    """The largest alpha in [0, amax] with s + alpha d in the cone of m (s inside it): amax when the
    segment stays inside; else bracketed by halving from amax (any scale down to ~1e-300 amax), then
    bisected to rounding. Along a line the convex cone is left once."""
    if inside(s0 + amax * d0, s1 + amax * d1, s2 + amax * d2, m):
        return amax
    hi = amax
    lo = 0.5 * hi
    while lo > 1e-300 * amax and not inside(s0 + lo * d0, s1 + lo * d1, s2 + lo * d2, m):
        hi, lo = lo, 0.5 * lo
    if not inside(s0 + lo * d0, s1 + lo * d1, s2 + lo * d2, m):
        return 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if inside(s0 + mid * d0, s1 + mid * d1, s2 + mid * d2, m):
            lo = mid
        else:
            hi = mid
    return lo


@jit
def boundary_step(n, base, step, amax, mode, mu, stuck):
    """The active-set step: the largest alpha in [0, amax] for which every loaded contact's
    base + alpha step stays in its cone (a sliding contact's: its normal impulse non-negative), and
    the first contact to reach its boundary (-1 when none does); stuck[c] = 1 for the contacts that
    cannot move at all (alpha = 0: on their boundary, or outside it, and stepping out)."""
    alpha, block = amax, -1
    for c in range(n):
        stuck[c] = 0
    for c in range(n):
        if mode[c] == 0:
            continue
        s0, s1, s2 = base[c, 0], base[c, 1], base[c, 2]
        d0, d1, d2 = step[c, 0], step[c, 1], step[c, 2]
        m = mu[c] if mode[c] == 1 else 0.0
        a_c = first_exit(s0, s1, s2, d0, d1, d2, m, amax) if inside(s0, s1, s2, m) else 0.0
        if a_c < amax:
            stuck[c] = 1 if a_c == 0.0 else 0
            if a_c < alpha or block < 0:
                alpha, block = a_c, c
    return alpha, block


@jit_inline
def leaves_cone(c, lam, mode, sdir):
    """Contact c reached its cone's boundary in an active-set step: free when its normal impulse
    vanished (or it was sliding; a contact stuck at the apex goes free whatever its step's
    direction), else it slides against its tangential impulse."""
    l1, l2 = lam[c, 1], lam[c, 2]
    if mode[c] == 2 or lam[c, 0] <= 0.0 or not l1 * l1 + l2 * l2 > 0.0:
        mode[c] = 0
    else:
        slide_against(c, l1, l2, mode, sdir)


@jit
def mode_solve(n, J, Y, W, M, lam, bias, mu, ctree, trees, u, mode, sdir, tol, work):
    """Impulses with every contact held in its mode, a linear system on the rows:
    - stick (mode 1): U = 0, rows [n, t1, t2];
    - slide (mode 2) along d with tangent stiffness k: U_n = 0 with the impulse along n - mu d . t
      (lambda_t . d = -mu lambda_n), and the perpendicular row d_perp . U_t + lambda_perp / k = 0: the
      Newton linearisation of lambda_t = -mu lambda_n U_t / ||U_t|| about the slip (||U_t|| = s,
      k = mu lambda_n / s), exact when the slip is along d;
    - free (mode 0): lambda = 0.
    Solved by Richardson iteration preconditioned with (G + C + I / rho)^-1 (G the Delassus matrix
    of the rows, C the compliances), applied through the primal matrix H = M + sum_r rho_r A_r^T C_r
    (Woodbury; nv x nv however many rows: redundant contacts make G singular, not H). Each
    iteration's residual uses the exact velocity u = u_free + M^-1 J^T lambda (kept in u), so the
    accuracy is not limited by H's conditioning; it contracts by ~1 / (1 + rho sigma) per iteration
    on each eigenvalue sigma, and leaves the impulses' part in G's null space where the warm start put
    it. Ends when every row's residual is <= tol / 10 (m/s), after MODE_ITERATIONS, or when the
    residual stalls (falls by less than 1 - STALL in an iteration): within tol, that is rounding and
    the system is solved. Otherwise (an inconsistent system: redundant rows asking for velocities
    no motion gives, the impulses drifting along G's null space; or one not solved in
    MODE_ITERATIONS) the active-set step: the impulses move from the start towards the iterate only
    as far as every cone allows (boundary_step), and the contact that reaches its boundary, or every
    contact that cannot move at all, changes mode (leaves_cone). When no cone stops that segment,
    the impulses move on along the last iteration's step (the null-space drift of an inconsistent
    system: the velocities do not change along it) to the first boundary however far. Returns
    (iterations, whether a contact was so blocked); iterations -1 when H is singular."""
    H, piv, z, gc, start, drift, stuck = work[0], work[1], work[2], work[3], work[7], work[8], work[9]
    for c in range(n):  # the iterate in the modes: free 0, sliding with lambda_t . d = -mu lambda_n
        if mode[c] == 0 or lam[c, 0] < 0.0:
            d0, d1, d2 = -lam[c, 0], -lam[c, 1], -lam[c, 2]
            lam[c, 0] = lam[c, 1] = lam[c, 2] = 0.0
        elif mode[c] == 2:
            e1, e2 = sdir[c, 0], sdir[c, 1]
            if sdir[c, 2] < 0.0:  # tangent stiffness from the slip at the iterate
                U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
                sdir[c, 2] = mu[c] * lam[c, 0] / max(math.sqrt(U[1] * U[1] + U[2] * U[2]), SLIP_FLOOR)
            along = -mu[c] * lam[c, 0] - (e1 * lam[c, 1] + e2 * lam[c, 2])
            d0, d1, d2 = 0.0, along * e1, along * e2
            lam[c, 1], lam[c, 2] = lam[c, 1] + d1, lam[c, 2] + d2
        else:
            continue
        rows_axpy(Y, c, d0, d1, d2, u, trees, ctree[c, 0], ctree[c, 1])
    for c in range(n):
        for r in range(3):
            start[c, r] = lam[c, r]
    rho = mode_matrix(n, J, W, M, mu, ctree, trees, mode, sdir, H)
    if rho == 0.0:
        return 0, False
    if not lu_factor(H, piv):
        return -1, False
    iterations, previous, solved = 0, math.inf, False
    for _ in range(MODE_ITERATIONS):
        iterations += 1
        worst = 0.0
        for j in range(z.shape[0]):
            z[j] = 0.0
        for c in range(n):  # row residuals g, and z = sum_r rho_r A_r^T g_r
            if mode[c] == 0:
                continue
            t0, t1 = ctree[c, 0], ctree[c, 1]
            g0, g1, g2 = local_velocity(c, J, u, bias, trees, t0, t1)
            if mode[c] == 1:
                a0, a1, a2 = rho * g0, rho * g1, rho * g2
            else:
                e1, e2, k = sdir[c, 0], sdir[c, 1], sdir[c, 2]
                g1 = -e2 * g1 + e1 * g2
                if k > 0.0:
                    g1 += (-e2 * lam[c, 1] + e1 * lam[c, 2]) / k
                else:
                    g1 = 0.0
                g2 = 0.0
                rp = perpendicular_weight(k, rho)
                a0 = rho * g0
                a1, a2 = -mu[c] * e1 * a0 - e2 * rp * g1, -mu[c] * e2 * a0 + e1 * rp * g1
            gc[c, 0], gc[c, 1], gc[c, 2] = g0, g1, g2
            worst = max(worst, abs(g0), abs(g1), abs(g2))
            rows_axpy(J, c, a0, a1, a2, z, trees, t0, t1)
        if worst <= 0.1 * tol:
            solved = True
            break
        if iterations > 2 and worst > STALL * previous:  # stalled: rounding (within tol) or inconsistent
            solved = worst <= tol
            break
        previous = worst
        lu_solve(H, piv, z)
        for c in range(n):  # d lambda_r = -rho_r g_r + rho_r C_r H^-1 z
            if mode[c] == 0:
                continue
            t0, t1 = ctree[c, 0], ctree[c, 1]
            z0, z1, z2 = rows_dot(J, c, z, trees, t0, t1)
            if mode[c] == 1:
                s0, s1, s2 = rho * (z0 - gc[c, 0]), rho * (z1 - gc[c, 1]), rho * (z2 - gc[c, 2])
            else:
                e1, e2 = sdir[c, 0], sdir[c, 1]
                rp = perpendicular_weight(sdir[c, 2], rho)
                s0 = rho * (z0 - gc[c, 0])
                sp = rp * ((-e2 * z1 + e1 * z2) - gc[c, 1])
                s1, s2 = -mu[c] * e1 * s0 - e2 * sp, -mu[c] * e2 * s0 + e1 * sp
            lam[c, 0] += s0
            lam[c, 1] += s1
            lam[c, 2] += s2
            drift[c, 0], drift[c, 1], drift[c, 2] = s0, s1, s2
            rows_axpy(Y, c, s0, s1, s2, u, trees, t0, t1)
    if solved:
        return iterations, False
    for c in range(n):  # gc the start, start the step from it to the iterate
        for r in range(3):
            gc[c, r] = start[c, r]
            start[c, r] = lam[c, r] - gc[c, r]
    alpha, block = boundary_step(n, gc, start, 1.0, mode, mu, stuck)
    alpha -= 1.0  # relative to the iterate
    if block < 0:
        alpha, block = boundary_step(n, lam, drift, 1e12, mode, mu, stuck)
        if block < 0:
            return iterations, False
        step = drift
    else:
        step = start
    for c in range(n):  # to the boundary, u with it
        if mode[c] == 0:
            continue
        d0, d1, d2 = alpha * step[c, 0], alpha * step[c, 1], alpha * step[c, 2]
        lam[c, 0], lam[c, 1], lam[c, 2] = lam[c, 0] + d0, lam[c, 1] + d1, lam[c, 2] + d2
        rows_axpy(Y, c, d0, d1, d2, u, trees, ctree[c, 0], ctree[c, 1])
    if not stuck[block]:
        leaves_cone(block, lam, mode, sdir)
    else:  # every contact that cannot move changes mode in this one pass (cold starts have many)
        for c in range(n):
            if stuck[c]:
                leaves_cone(c, lam, mode, sdir)
    return iterations, True


@jit
def update_modes(n, J, W, lam, bias, mu, ctree, trees, u, mode, sdir, one_closing):
    """One active-set pass after a mode solve: a negative normal impulse goes free, a stick impulse
    outside its cone slides (against its tangential impulse), a sliding direction follows the new slip
    (and sticks when the slip stopped or reversed), a free contact that closes takes its local
    problem's mode (stick, or slide: local_step; with `one_closing`, only the one closing fastest:
    after an inconsistent mode system, contacts that close together may not all be held, and adding
    them together cycles). Returns whether any mode changed."""
    changed = False
    closing, fastest = -1, 0.0
    for c in range(n):
        ln, l1, l2 = lam[c, 0], lam[c, 1], lam[c, 2]
        if mode[c] != 0 and ln < 0.0:
            mode[c], changed = 0, True
        elif mode[c] == 1 and math.sqrt(l1 * l1 + l2 * l2) > mu[c] * ln * (1.0 + 1e-12):
            slide_against(c, l1, l2, mode, sdir)
            changed = True
        elif mode[c] == 2:
            U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
            ut = math.sqrt(U[1] * U[1] + U[2] * U[2])
            if U[1] * sdir[c, 0] + U[2] * sdir[c, 1] <= 0.0 or not ut > 0.0:  # the slip stopped or reversed
                mode[c], changed = 1, True
            else:  # the Newton update: linearise about the new slip
                if (U[1] / ut - sdir[c, 0]) ** 2 + (U[2] / ut - sdir[c, 1]) ** 2 > 1e-24:
                    changed = True
                sdir[c, 0], sdir[c, 1], sdir[c, 2] = U[1] / ut, U[2] / ut, mu[c] * ln / max(ut, SLIP_FLOOR)
        elif mode[c] == 0:
            U = local_velocity(c, J, u, bias, trees, ctree[c, 0], ctree[c, 1])
            if U[0] < 0.0 and not one_closing:
                closes(c, J, W, lam, bias, mu, ctree, trees, u, mode, sdir)
                changed = True
            elif U[0] < fastest:
                closing, fastest = c, U[0]
    if closing >= 0:
        closes(closing, J, W, lam, bias, mu, ctree, trees, u, mode, sdir)
        changed = True
    return changed


@jit_inline
def closes(c, J, W, lam, bias, mu, ctree, trees, u, mode, sdir):
    """A free contact that closes takes the mode of its local problem (its impulse left at zero):
    a contact that lands slipping slides along its slip, where holding it would ask the others for
    a motion they cannot give."""
    local_step(c, J, W, lam, bias, mu, ctree, trees, u, mode, sdir)  # U_n < 0 at zero impulse: not take-off


@jit
def polished(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, slip, res, ncp, work):
    """The active-set method on the contact modes (Gauss-Seidel is slow on stacks and on contacts
    coupled through a heavy arm, and lets redundant contacts' tangential impulses circulate): from
    the modes in `mode` and `sdir` (probed at the warm start, or left by the last Gauss-Seidel
    sweep), up to MODE_PASSES passes of mode_solve and, unless its active-set step changed a mode,
    update_modes (one closing contact per pass once a step was blocked), each projected onto the
    cones and scored by the NCP residual. Keeps the best iterate (the
    current one when no pass improves on it), u consistent with it; returns its residual."""
    best, mode, sdir = work[4], work[5], work[6]
    for c in range(n):
        for r in range(3):
            best[c, r] = lam[c, r]
    best_ncp, inconsistent = ncp, False
    for _ in range(MODE_PASSES):
        iterations, blocked = mode_solve(n, J, Y, W, M, lam, bias, mu, ctree, trees, u, mode, sdir, tol, work)
        if iterations < 0:
            break
        inconsistent = inconsistent or blocked
        more = blocked or update_modes(n, J, W, lam, bias, mu, ctree, trees, u, mode, sdir, inconsistent)
        for c in range(n):
            lam[c, 0], lam[c, 1], lam[c, 2] = cone_projection(lam[c, 0], lam[c, 1], lam[c, 2], mu[c])
        velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
        trial = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
        if trial < best_ncp:
            best_ncp = trial
            for c in range(n):
                for r in range(3):
                    best[c, r] = lam[c, r]
        if best_ncp <= tol or not more:
            break
    for c in range(n):
        for r in range(3):
            lam[c, r] = best[c, r]
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    return residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)


@jit
def globalised(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, slip, res, ncp, warm, work):
    """The globaliser: de Saxce's fixed point on interior-point cone QPs (robodyn.contact.interior;
    from s = 0, or when `warm` from the slip of the iterate on entry), whose impulses carry the
    modes of the solution even where the active-set method cycles (a pile), then the active-set
    method (`polished`) on the modes probed there. Keeps the better of that and the iterate on
    entry (residual ncp, u consistent with it); returns its residual."""
    iwork = work[10]
    backup = iwork[15]
    for c in range(n):
        for r in range(3):
            backup[c, r] = lam[c, r]
    if desaxce_fixed_point(n, J, W, M, lam, bias, mu, ctree, trees, ufree, u, tol, warm, iwork) >= 0:
        velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
        trial = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
        if trial > tol:
            probe_modes(n, J, W, lam, bias, mu, ctree, trees, u, work[5], work[6])
            trial = polished(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, slip, res, trial, work)
        if trial < ncp:
            return trial
    for c in range(n):
        for r in range(3):
            lam[c, r] = backup[c, r]
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    return residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)


@numba.njit(cache=True)  # not nogil: an objmode block holds the GIL (numba warns otherwise)
def globalise_lazily(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, slip, res, ncp, warm, work):
    """`globalised`, called through the interpreter (objmode; cached) so that it and the interior-point
    method compile on first use, not with every rigid-contact run: together they cost ~25 s of CPU
    to compile and most scenes never need them; the call's overhead is nothing beside the QPs."""
    with numba.objmode(out="float64"):
        out = globalised(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, slip, res, ncp, warm, work)
    return out


@jit
def solve_ncp(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, maxit, res, work):
    """The NCP to the residual tol (m/s) within maxit iterations: the active-set method (`polished`)
    from the warm start on its probed modes, then block Gauss-Seidel sweeps with the active-set method
    again on the modes of every POLISH_EVERY-th sweep, and at iterations GLOBALISE_AFTER and
    REGLOBALISE_AFTER the globaliser (`globalised`); each sweep, polish and globalisation counts one iteration. u the
    velocity after the step; M the mass matrix (its trees' blocks are used)."""
    mode, sdir = work[5], work[6]
    velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)
    slip = max(1e3 * tol, 1e-12)
    ncp = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
    it = sweeps = 0
    if ncp > tol:
        probe_modes(n, J, W, lam, bias, mu, ctree, trees, u, mode, sdir)
        ncp = polished(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, slip, res, ncp, work)
        it += 1
    every, next_polish = POLISH_EVERY, POLISH_EVERY
    while ncp > tol and it < maxit:
        if it == GLOBALISE_AFTER or it == REGLOBALISE_AFTER:
            ncp = globalise_lazily(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, slip, res, ncp,
                                   it == REGLOBALISE_AFTER, work)
            it += 1
            continue
        change = gauss_seidel_sweep(n, J, Y, W, lam, bias, mu, ctree, trees, u, mode, sdir)
        it += 1
        sweeps += 1
        polish = sweeps == next_polish and it < maxit
        if change <= tol or it == maxit or polish:
            velocity_from_impulses(n, ufree, Y, lam, ctree, trees, u)  # no drift of the running sum
            ncp = residuals(n, J, W, lam, bias, mu, ctree, trees, u, h, slip, res)
            if ncp > tol and polish:
                before = ncp
                ncp = polished(n, J, Y, W, M, lam, bias, mu, ctree, trees, ufree, u, h, tol, slip, res, ncp, work)
                it += 1
                if ncp > 0.5 * before:  # no real progress: polish half as often (bounded cost when it fails)
                    every *= 2
                next_polish = sweeps + every
    res[R_ITER] = it
    return ncp
