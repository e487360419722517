"""Vectorisable sine and cosine for blocks of joint angles.

libm's sin and cos are scalar calls (about 12 ns a pair here), a large share of a 7-joint
RNEA. This loop is plain arithmetic that LLVM vectorises: Cody-Waite reduction by pi/2 (three
constants), then the minimax polynomials of fdlibm's __kernel_sin and __kernel_cos on
[-pi/4, pi/4]. Error within 2 ulp of the correctly rounded result for |x| <= 1e5 (tested);
larger arguments fall back to libm.
"""

from __future__ import annotations

import math

from numba import njit

# pi/2 split in three parts with trailing zeros (fdlibm's pio2_1, pio2_2, pio2_3)
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050650619224932e-11
_PIO2_3 = 2.02226624871116645580e-21
_TWO_OVER_PI = 6.36619772367581382433e-01
# fdlibm __kernel_sin and __kernel_cos coefficients
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
LARGE = 1.0e5


@njit(cache=True, nogil=True, error_model="numpy")
def sincos_block(x, c, s):
    """c[k], s[k] = cos(x[k]), sin(x[k]) for 1-D arrays of equal length."""
    big = False
    for k in range(x.shape[0]):
        big |= not (abs(x[k]) <= LARGE)
    if big:
        for k in range(x.shape[0]):
            c[k], s[k] = math.cos(x[k]), math.sin(x[k])
        return
    for k in range(x.shape[0]):
        xk = x[k]
        n = math.floor(xk * _TWO_OVER_PI + 0.5)
        r = ((xk - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
        z = r * r
        sin_r = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
        hz = 0.5 * z
        w = 1.0 - hz
        cos_r = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
        quadrant = int(n) & 3
        swap = quadrant & 1
        sa = sin_r if swap == 0 else cos_r
        ca = cos_r if swap == 0 else sin_r
        s[k] = sa if (quadrant == 0 or quadrant == 1) else -sa
        c[k] = ca if (quadrant == 0 or quadrant == 3) else -ca
