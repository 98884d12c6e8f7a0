"""Renormalised gradients (eq. 19-20) and the quadratic fit's pair weights, as ``@wp.func``: the
monomials q(d) of the quadratic fit, the pair weight of a renormalised gradient (`gradient_weight`,
`own_weight`), the guarded inverse of M (eigenvalues clamped from below) and its floors. This is
the per-pair algebra that the pair loops (`engine/renormalisation.py`, `engine/rates.py`) sum and
the consistent momentum sums (`schemes/base.pair_weights`) reuse; the fit itself is described in
`engine/renormalisation.py`.
"""

from __future__ import annotations

import functools

import warp as wp

from warpsph.physics.smoothing import smoothing_funcs
from warpsph.sim.fields import mat23

EIG_FLOOR = 0.25  #: linear fit


EIG_FLOOR_QUADRATIC = 0.02  #: Schur complement of the quadratic fit


Q_REGULARISATION = 1.0e-4


@wp.func
def quadratic_terms(d: wp.vec2, h: float) -> wp.vec3:
    """q(d) = (dx^2, dx dy, dy^2) / h, the second-order monomials of the quadratic fit [m]."""
    return wp.vec3(d[0] * d[0], d[0] * d[1], d[1] * d[1]) / h


@wp.func
def gradient_weight(L: wp.mat22, K: mat23, gW: wp.vec2, q: wp.vec3) -> wp.vec2:
    """Pair weight of the renormalised gradient, grad phi_i = sum_j (phi_j - phi_i) weight V_j.

    ``gW`` = grad_i W_ij, ``q`` = w q(d_ij) with w = -F(r_ij) (so gW = w d_ij); K = 0 for the
    linear fit, where this is L_i grad_i W_ij (eq. 19).
    """
    return L * (gW - K * q)


@functools.cache
def own_weight(quadratic: bool):
    """``weight(L_i, K_i, x_ji, r, gW, h)`` -> g_ij, the pair weight of particle i's
    renormalised gradient (grad phi_i = sum_j (phi_j - phi_i) g_ij V_j): L_i gW for the linear
    fit, S_i^-1 (gW - w K_i q(d_ij)) for the quadratic one (the K term compiled in only then),
    with w = -F(r, h) = |gW| / r from the smoothing function (no square root or division: the
    pair loop computed F(r, h) for gW already)."""
    _, F = smoothing_funcs(2)

    @wp.func
    def weight(L: wp.mat22, K: mat23, x_ji: wp.vec2, r: float, gW: wp.vec2, h: float) -> wp.vec2:
        g = L * gW
        if wp.static(quadratic):
            g = gradient_weight(L, K, gW, -F(r, h) * quadratic_terms(x_ji, h))
        return g

    return weight


@wp.func
def guarded_inverse(M: wp.mat22, floor: float) -> wp.mat22:
    """M^-1 of a symmetric 2x2 M through its eigen-decomposition, the eigenvalues clamped from below
    at ``floor``: finite where a truncated support leaves M near rank-deficient (`engine/renormalisation.py`)."""
    a = M[0, 0]
    b = 0.5 * (M[0, 1] + M[1, 0])
    d = M[1, 1]
    mean = 0.5 * (a + d)
    rad = wp.sqrt(0.25 * (a - d) * (a - d) + b * b)
    l1 = mean + rad
    l2 = mean - rad
    if l2 >= floor:
        det = a * d - b * b
        return wp.mat22(d / det, -b / det, -b / det, a / det)
    q = wp.vec2(1.0, 0.0)  # eigenvector of l1
    if rad > 1.0e-6 * wp.abs(mean):
        if a >= d:
            q = wp.normalize(wp.vec2(l1 - d, b))
        else:
            q = wp.normalize(wp.vec2(b, l1 - a))
    r = wp.vec2(-q[1], q[0])
    return (1.0 / wp.max(l1, floor)) * wp.outer(q, q) + (1.0 / wp.max(l2, floor)) * wp.outer(r, r)
