"""Collocation schemes for the second-order system q' = v, v' = a, on K knots of step h (s).

Each function works column-wise on CasADi matrices (nv, K) (knots as columns) or numpy arrays
(K, nv) transposed to that layout; the same code gives the NLP's constraints and the tests'
recomputed defects.

Trapezoidal (the state is piecewise quadratic, the controls piecewise linear):

    q[k+1] - q[k] - h/2 (v[k] + v[k+1]) = 0
    v[k+1] - v[k] - h/2 (a[k] + a[k+1]) = 0

Hermite-Simpson, separated form (cubic state, quadratic controls; midpoint values c are
decision variables, with the dynamics enforced at the midpoint too):

    q_c = (q[k] + q[k+1]) / 2 + h/8 (v[k] - v[k+1])      v_c = (v[k] + v[k+1]) / 2 + h/8 (a[k] - a[k+1])
    q[k+1] - q[k] - h/6 (v[k] + 4 v_c + v[k+1]) = 0      v[k+1] - v[k] - h/6 (a[k] + 4 a_c + a[k+1]) = 0

Backward Euler (Posa, Cantu and Tedrake 2014's time stepping through contact; forces held over
the step, velocity jumps allowed):

    q[k+1] - q[k] - h v[k+1] = 0,   a[k+1] = (v[k+1] - v[k]) / h

Integrals of a running cost L use the matching quadrature: trapezoid, Simpson, or the rectangle
rule on the right end.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

METHODS = ("trapezoidal", "hermite-simpson")


def trapezoidal_defects(h, Q, V, A):
    """(q defects, v defects), each (nv, K-1): zero when (Q, V, A) (nv, K) obey the trapezoid rule."""
    dq = Q[:, 1:] - Q[:, :-1] - h / 2 * (V[:, :-1] + V[:, 1:])
    dv = V[:, 1:] - V[:, :-1] - h / 2 * (A[:, :-1] + A[:, 1:])
    return dq, dv


def hermite_simpson_midpoints(h, Q, V, A):
    """(q_c, v_c) (nv, K-1): the cubic Hermite interpolants' values at the interval midpoints."""
    qc = (Q[:, :-1] + Q[:, 1:]) / 2 + h / 8 * (V[:, :-1] - V[:, 1:])
    vc = (V[:, :-1] + V[:, 1:]) / 2 + h / 8 * (A[:, :-1] - A[:, 1:])
    return qc, vc


def hermite_simpson_defects(h, Q, V, A, Vc, Ac):
    """(q defects, v defects) (nv, K-1) of Simpson's rule with midpoint velocity Vc and acceleration Ac."""
    dq = Q[:, 1:] - Q[:, :-1] - h / 6 * (V[:, :-1] + 4 * Vc + V[:, 1:])
    dv = V[:, 1:] - V[:, :-1] - h / 6 * (A[:, :-1] + 4 * Ac + A[:, 1:])
    return dq, dv


def backward_euler_defects(h, Q, V):
    """(q defects (nv, K-1), accelerations (nv, K-1) at knots 1..K-1) of the backward Euler step."""
    return Q[:, 1:] - Q[:, :-1] - h * V[:, 1:], (V[:, 1:] - V[:, :-1]) / h


def _total(L):
    return ca.sum2(ca.reshape(L, 1, -1)) if isinstance(L, (ca.MX, ca.SX)) else np.sum(L)


def trapezoid(h, L):
    """Integral of a running cost sampled at the K knots, L (1, K) or (K,): h (L0/2 + L1 + ... + L_{K-1}/2)."""
    return h * (_total(L) - (L[0] + L[-1]) / 2)


def simpson(h, L, Lc):
    """Integral by Simpson's rule from knot values L (K,) and midpoint values Lc (K-1,)."""
    return h / 6 * (2 * _total(L) - L[0] - L[-1] + 4 * _total(Lc))


def right_rectangle(h, L):
    """Integral with each interval's value taken at its right knot: h (L1 + ... + L_{K-1})."""
    return h * (_total(L) - L[0])
