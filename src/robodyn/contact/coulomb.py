"""The Coulomb law at one contact: the exact local problem, the cone projection and the step's
residual certificate (columns R_*, see robodyn.contact.rigid)."""

from __future__ import annotations

import math

from ..kernels.spatial import jit, jit_inline
from .trees import local_velocity

# residual columns of one step
(R_NCP, R_SIGNORINI, R_CONE, R_DISSIPATION, R_PENETRATION, R_ITER, R_NCON, R_ACTIVE, R_PAINLEVE) = range(9)
NRES = 9
LOCAL_TAKEOFF, LOCAL_STICK, LOCAL_SLIDE = 0, 1, 2


@jit
def cone_projection(zn, z1, z2, mu):
    """Euclidean projection of z onto the cone ||z_t|| <= mu z_n."""
    nt = math.sqrt(z1 * z1 + z2 * z2)
    if nt <= mu * zn and zn >= 0.0:  # (zn >= 0: with mu = 0 the cone is the half-line z_t = 0, z_n >= 0)
        return zn, z1, z2
    if mu * nt <= -zn:
        return 0.0, 0.0, 0.0
    a = (zn + mu * nt) / (1.0 + mu * mu)
    return a, mu * a * z1 / nt, mu * a * z2 / nt


@jit_inline
def stick_impulse(Wnn, Wn1, Wn2, W11, W12, W22, rn, r1, r2):
    """lambda = -W^-1 r for the 3x3 symmetric positive definite W in the contact frame [n, t1, t2]
    (a 3x3 Cholesky factorisation): the impulse that stops the contact."""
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
    return (y1 - L21 * l1 - L31 * l2) / L11, l1, l2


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
    ln, l1, l2 = stick_impulse(Wnn, Wn1, Wn2, W11, W12, W22, rn, r1, r2)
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
