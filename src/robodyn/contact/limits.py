"""Joint position limits as unilateral constraints of the rigid-contact step.

A 1-DoF joint j with limits lower <= q_j <= upper gets, near a limit, one frictionless contact row in
joint space: at the lower limit the "normal" is +e_j with gap d = q_j - lower, at the upper limit
-e_j with d = upper - q_j. The row joins the contacts in the same complementarity problem:
U = +-v_j+ + b >= 0, lambda >= 0 (a generalised impulse, N m s or N s), U lambda = 0, with the
same bias as a contact (b = d / h when d >= 0: the joint may reach its limit within the step, never
pass it; b = beta d / h when d < 0: Baumgarte). No restitution: a limit is an inelastic stop, as
the clamp it replaces, but with the impulse propagated through the whole tree (a link hitting its
stop jerks the others as the dynamics says) and certified by the same residuals.

A row is added when the joint is within `margin` (rad or m, the rigid contact's margin) of a limit
or would pass it within the step at its current speed.
"""

from __future__ import annotations

import numpy as np

from ..kernels.spatial import body_int, jit
from ..model.joints import FREE
from ..model.layout import I_CODE, I_IQ, I_IV, I_NV, MI_NB
from .trees import contact_rows


def limited_dofs(model) -> int:
    """How many joint-limit rows a model can need at once (one per 1-DoF joint with a finite limit)."""
    lower, upper = np.asarray(model.lower), np.asarray(model.upper)
    count = 0
    for b in model.packed.body_ints():
        if int(b[I_CODE]) == FREE or int(b[I_NV]) != 1:
            continue
        iq = int(b[I_IQ])
        count += int(np.isfinite(lower[iq]) or np.isfinite(upper[iq]))
    return count


@jit
def needs_row(gap, closing_speed, h, margin):
    """Whether a joint `gap` (rad or m) from a limit, approaching it at `closing_speed` (the velocity
    along the row's normal, negative when closing), gets a row: within the margin, or passing the
    limit within the step at its current speed."""
    return gap <= margin or gap + h * closing_speed <= 0.0


@jit
def limit_rows(mi, lower, upper, q, v, h, beta, margin, Minv, trees, body_tree, n, J, Y, W, lam, bias, mu, ctree,
               limit_dof, limit_lam):
    """Append the joint-limit rows after the n contacts (rows n, n + 1, ...): Jacobian, M^-1 J^T,
    Delassus block, bias, mu = 0, and last step's impulse of the same joint and side (limit_lam
    (nv, 2): lower, upper) as the warm start. limit_dof[k] = +-(iv + 1) names row n + k's DoF and
    side (+ lower, - upper). Returns the number of rows; stops at the buffers' capacity."""
    count = 0
    cap = J.shape[0]
    for i in range(mi[MI_NB]):
        if body_int(mi, i, I_CODE) == FREE or body_int(mi, i, I_NV) != 1:
            continue
        iq, iv = body_int(mi, i, I_IQ), body_int(mi, i, I_IV)
        for side in range(2):
            if side == 0:
                gap, sign, bound = q[iq] - lower[iq], 1.0, lower[iq]
            else:
                gap, sign, bound = upper[iq] - q[iq], -1.0, upper[iq]
            if not np.isfinite(bound):
                continue
            if not needs_row(gap, sign * v[iv], h, margin):
                continue
            c = n + count
            if c >= cap:
                return count
            t = body_tree[i]
            ctree[c, 0], ctree[c, 1] = t, -1
            for r in range(3):
                for d in range(trees[t, 0], trees[t, 1]):
                    J[c, r, d] = 0.0
            J[c, 0, iv] = sign
            contact_rows(J, Y, W, c, Minv, trees, t, -1)
            bias[c, 0] = gap / h if gap >= 0.0 else beta * gap / h
            bias[c, 1], bias[c, 2], bias[c, 3] = sign * v[iv], 0.0, 0.0
            mu[c] = 0.0
            lam[c, 0], lam[c, 1], lam[c, 2] = limit_lam[iv, side], 0.0, 0.0
            limit_dof[count] = (iv + 1) if side == 0 else -(iv + 1)
            count += 1
    return count


@jit
def limits_out(n, count, lam, limit_dof, limit_lam):
    """This step's limit impulses as the next step's warm start (limit_lam, zero where no row)."""
    for j in range(limit_lam.shape[0]):
        limit_lam[j, 0] = limit_lam[j, 1] = 0.0
    for k in range(count):
        code = limit_dof[k]
        if code > 0:
            limit_lam[code - 1, 0] = lam[n + k, 0]
        else:
            limit_lam[-code - 1, 1] = lam[n + k, 0]


@jit
def near_limit(mi, lower, upper, q, v, h, margin):
    """Whether some 1-DoF joint needs a limit row (see limit_rows)."""
    for i in range(mi[MI_NB]):
        if body_int(mi, i, I_CODE) == FREE or body_int(mi, i, I_NV) != 1:
            continue
        iq, iv = body_int(mi, i, I_IQ), body_int(mi, i, I_IV)
        if needs_row(q[iq] - lower[iq], v[iv], h, margin) or needs_row(upper[iq] - q[iq], -v[iv], h, margin):
            return True
    return False
