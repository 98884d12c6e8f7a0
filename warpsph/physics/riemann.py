"""Per-pair linearised Riemann solvers (Parshikov & Medin 2002) and MUSCL reconstruction.

Derivation of the interface state (this fixes the signs of eq. 22 and 32-35)
------------------------------------------------------------------------------
Take the 1D linear elastic problem along the unit vector e pointing from particle i (left,
L) to particle j (right, R): rho u_t = s_x and s_t = rho c^2 u_x, with u = U . e the normal
velocity and s = e . sigma . e the normal traction (tension positive). A wave moving
left, s(x + c t), carries the jump [s] = +Z [u] (Z = rho c); a wave moving right,
s(x - c t), carries [s] = -Z [u]. The star region between the two waves has one velocity
and one traction:

    s* - s_L = Z_L (u* - u_L),        s_R - s* = -Z_R (u_R - u*)

so that

    u* = (Z_L u_L + Z_R u_R + s_R - s_L) / (Z_L + Z_R)
    s* = (Z_R s_L + Z_L s_R + Z_L Z_R (u_R - u_L)) / (Z_L + Z_R).

For the pressure solver (Riemann-p) s = -p:

    p* = (Z_R p_L + Z_L p_R - Z_L Z_R (u_R - u_L)) / (Z_L + Z_R).

The paper's eq. 22 and 32-35 are these formulas only if n points from i to j, i.e. the
opposite of its n_ij = (x_i - x_j)/|x_i - x_j|; we use e = (x_j - x_i)/|x_j - x_i|.
Two equal bars meeting at +-V give u* = 0 and s* = -Z V (compression): approaching
particles raise p*, so the scheme is dissipative. The shear traction (Riemann-sigma) is
solved alike with the transverse impedances rho c_t; when both are zero (fluid-fluid) the
shear traction is the mean, i.e. zero for fluids.
"""

from __future__ import annotations

import functools

import warp as wp


@wp.func
def interface_state(uL: float, sL: float, ZL: float, uR: float, sR: float, ZR: float) -> wp.vec2:
    """(u*, s*) of the module docstring for ZL + ZR > 0, through one reciprocal of ZL + ZR (Riemann-p's
    solve)."""
    inv = 1.0 / (ZL + ZR)
    return wp.vec2((ZL * uL + ZR * uR + sR - sL) * inv, (ZR * sL + ZL * sR + ZL * ZR * (uR - uL)) * inv)


@wp.func
def solve_pressure(uL: float, pL: float, ZL: float, uR: float, pR: float, ZR: float) -> wp.vec2:
    """Riemann-p (eq. 22 with n from i to j): returns (U*N, p*). The impedances are positive."""
    star = interface_state(uL, -pL, ZL, uR, -pR, ZR)
    return wp.vec2(star[0], -star[1])


@wp.func
def solve_stress(e: wp.vec2, vL: wp.vec2, sigL: wp.mat22, ZlL: float, ZtL: float,
                 vR: wp.vec2, sigR: wp.mat22, ZlR: float, ZtR: float) -> wp.vec3:
    """Riemann-sigma (eq. 32-37) in the interface frame N = e, S = e rotated by +90 deg.

    Returns (U*N, traction_x, traction_y): the interface traction sigma* e rotated back to
    xy. The frame is built from e directly (no angles), eq. 31's M = [e, t]. The longitudinal
    impedances are positive; the transverse ones may both be zero (fluids).
    """
    t = wp.vec2(-e[1], e[0])
    tL = sigL * e
    tR = sigR * e
    # u*, s* and the shear traction: the module docstring's formulas, one reciprocal 1 / (Zl Zt) serving both
    # impedance sums (a division costs about 8 issued instructions, a product one; Zl Zt, about 5e15 for
    # steel, is far from float32's overflow); where Zt = 0 (fluid against fluid) the shear traction is
    # the mean and 1 takes Zt's place in the product
    Zl = ZlL + ZlR
    Zt = ZtL + ZtR
    solid = Zt > 0.0
    Zt_ = wp.where(solid, Zt, 1.0)
    inv = 1.0 / (Zl * Zt_)
    uL = wp.dot(vL, e)
    uR = wp.dot(vR, e)
    sL = wp.dot(tL, e)
    sR = wp.dot(tR, e)
    u_star = (ZlL * uL + ZlR * uR + sR - sL) * (Zt_ * inv)
    s_star = (ZlR * sL + ZlL * sR + ZlL * ZlR * (uR - uL)) * (Zt_ * inv)
    qL = wp.dot(tL, t)
    qR = wp.dot(tR, t)
    s_shear = (ZtR * qL + ZtL * qR + ZtL * ZtR * (wp.dot(vR, t) - wp.dot(vL, t))) * (Zl * inv)
    sS = wp.where(solid, s_shear, 0.5 * (qL + qR))
    tr = s_star * e + sS * t
    return wp.vec3(u_star, tr[0], tr[1])


@wp.func
def solve_pressure_one(uL: float, pL: float, rhoL: float, uR: float, pR: float, rhoR: float, c: float,
                       inv_c: float) -> wp.vec2:
    """`solve_pressure` for two sides of one material, Z = rho c (``inv_c`` = 1 / c): the same (U*N, p*)
    with c divided out of both formulas, through one reciprocal of rho_L + rho_R."""
    inv = 1.0 / (rhoL + rhoR)
    return wp.vec2((rhoL * uL + rhoR * uR + (pL - pR) * inv_c) * inv,
                   (rhoR * pL + rhoL * pR - c * (rhoL * rhoR) * (uR - uL)) * inv)


@wp.func
def solve_stress_one(e: wp.vec2, vL: wp.vec2, sigL: wp.mat22, rhoL: float, vR: wp.vec2, sigR: wp.mat22, rhoR: float,
                     cl: float, inv_cl: float, ct: float) -> wp.vec3:
    """`solve_stress` for two sides of one material, Zl = rho cl and Zt = rho ct (``inv_cl`` = 1 / cl):
    the same (U*N, traction_x, traction_y) with the wave speeds divided out, through one reciprocal of
    rho_L + rho_R; a fluid (ct = 0) takes the mean shear traction, as `solve_stress` does."""
    t = wp.vec2(-e[1], e[0])
    tL = sigL * e
    tR = sigR * e
    inv = 1.0 / (rhoL + rhoR)
    rr = rhoL * rhoR
    uL = wp.dot(vL, e)
    uR = wp.dot(vR, e)
    sL = wp.dot(tL, e)
    sR = wp.dot(tR, e)
    u_star = (rhoL * uL + rhoR * uR + (sR - sL) * inv_cl) * inv
    s_star = (rhoR * sL + rhoL * sR + cl * rr * (uR - uL)) * inv
    qL = wp.dot(tL, t)
    qR = wp.dot(tR, t)
    s_shear = (rhoR * qL + rhoL * qR + ct * rr * (wp.dot(vR, t) - wp.dot(vL, t))) * inv
    sS = wp.where(ct > 0.0, s_shear, 0.5 * (qL + qR))
    tr = s_star * e + sS * t
    return wp.vec3(u_star, tr[0], tr[1])


@wp.func
def muscl_pair(phi_i: float, s_i: float, phi_j: float, s_j: float) -> wp.vec2:
    """Eq. 46-48 on both sides of the pair (i, j): (phi_L, phi_R) = (phi_i + minmod(s_i, phi_j - phi_i),
    phi_j + minmod(-s_j, phi_i - phi_j)), with the slopes s_i = grad phi_i . d and s_j = grad phi_j . d
    for d = (x_j - x_i) / 2 (the face at the pair's midpoint).

    minmod(a, b) of eq. 48, max(0, min(a, b)) + min(0, max(a, b)), is a clamped to the interval between
    0 and b, and the two sides share that interval (b changes sign), so the pair takes 6 min/max for
    the paper's 8 (same values: min and max are exact; `tests/unit/test_riemann.py`)."""
    b = phi_j - phi_i
    lo = wp.min(0.0, b)
    hi = wp.max(0.0, b)
    return wp.vec2(phi_i + wp.min(wp.max(s_i, lo), hi), phi_j - wp.min(wp.max(s_j, lo), hi))


@wp.func
def muscl_pair_vec2(phi_i: wp.vec2, grad_i: wp.mat22, phi_j: wp.vec2, grad_j: wp.mat22, d: wp.vec2) -> wp.mat22:
    """`muscl_pair` per component of a vector field with gradients grad_i, grad_j: rows phi_L, phi_R."""
    s_i = grad_i * d
    s_j = grad_j * d
    c0 = muscl_pair(phi_i[0], s_i[0], phi_j[0], s_j[0])
    c1 = muscl_pair(phi_i[1], s_i[1], phi_j[1], s_j[1])
    return wp.mat22(c0[0], c1[0], c0[1], c1[1])


@functools.cache
def muscl_pair_vec4(mask: tuple):
    """wp.func ``(phi_i, grad_i, phi_j, grad_j, d) -> (phi_L, phi_R)``: `muscl_pair` per component of
    (sigma_xx, sigma_yy, sigma_xy, sigma_zz) where ``mask`` (four bools, fixed when the kernel is built)
    is on; a component off keeps first order (phi_i, phi_j) and its gradient rows are not read."""
    on = [k for k in range(4) if mask[k]]

    @wp.func
    def pair(phi_i: wp.vec4, grad_i: wp.types.matrix(shape=(4, 2), dtype=float), phi_j: wp.vec4,
             grad_j: wp.types.matrix(shape=(4, 2), dtype=float), d: wp.vec2):
        s_i = grad_i * d  # the rows off are dead code
        s_j = grad_j * d
        left = phi_i
        right = phi_j
        for k in range(wp.static(len(on))):
            c = muscl_pair(phi_i[wp.static(on[k])], s_i[wp.static(on[k])], phi_j[wp.static(on[k])],
                           s_j[wp.static(on[k])])
            left[wp.static(on[k])] = c[0]
            right[wp.static(on[k])] = c[1]
        return left, right

    return pair
