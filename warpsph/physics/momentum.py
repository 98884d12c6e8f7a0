"""Momentum-equation pair terms (D U_i / Dt contributions of neighbour j).

Divisions by the particle's own rho_i (and by r^2) are written as products with 1 / rho_i (1 / r^2):
rho_i is the same for every neighbour, so the compiler computes its reciprocal once, outside the
pair loop; 1 / r comes from the pair loop, whose one reciprocal per pair serves it and
V_j = m_j / rho_j (`engine.rates.rates_kernel`)."""

from __future__ import annotations

import warp as wp


@wp.func
def central_stress_force(sig_i: wp.mat22, sig_j: wp.mat22, rho_i: float, gW: wp.vec2, Vj: float) -> wp.vec2:
    """(sigma_i + sigma_j) grad W_ij V_j / rho_i: the pressure and deviatoric sums of eq. 17."""
    return ((sig_i + sig_j) * gW) * (Vj * (1.0 / rho_i))


@wp.func
def artificial_stress(sig: wp.mat22) -> wp.mat22:
    """-sigma's tensile principal part (in-plane, tension positive), R / epsilon of Gray, Monaghan & Swift
    (2001): each positive principal stress with the projector on its direction, negated; zero in compression."""
    m = 0.5 * (sig[0, 0] + sig[1, 1])
    h = 0.5 * (sig[0, 0] - sig[1, 1])
    d = wp.sqrt(h * h + sig[0, 1] * sig[0, 1])
    l1 = m + d
    l2 = m - d
    out = wp.mat22()
    if l2 >= 0.0:
        out = -sig
    elif l1 > 0.0:  # one tensile direction: l1 (sigma - l2 I) / (l1 - l2), with l1 - l2 = 2 d > 0
        out = (-l1 / (2.0 * d)) * (sig - wp.diag(wp.vec2(l2, l2)))
    return out


@wp.func
def artificial_stress_force(R_i: wp.mat22, R_j: wp.mat22, f: float, rho_i: float, gW: wp.vec2, Vj: float) -> wp.vec2:
    """(R_i + R_j) f^4 grad W_ij V_j / rho_i with f = W(r_ij) / W(dx): the artificial stress of Gray, Monaghan &
    Swift (2001, eq. 4.11 with n = 4), its R in stress units (epsilon times `artificial_stress`): a repulsion
    between particles in tension that grows as they close up."""
    f2 = f * f
    return ((R_i + R_j) * gW) * (f2 * f2 * Vj * (1.0 / rho_i))


@wp.func
def consistent_stress_force(sig_i: wp.mat22, g_ij: wp.vec2, sig_j: wp.mat22, g_ji: wp.vec2, rho_i: float,
                            Vj: float) -> wp.vec2:
    """(sigma_i g_ij - sigma_j g_ji) V_j / rho_i, with g_ij the pair weight of i's gradient.

    The force that conserves the strain energy sum_i V_i sigma_i : eps_i / 2 of strains
    taken from the renormalised gradient (-dE/du_i); with the linear fit, g_ij = L_i grad_i
    W_ij and g_ji = -L_j grad_i W_ij, the kernel-gradient-corrected sum
    (sigma_i L_i + sigma_j L_j) grad W_ij. Antisymmetric in i, j: momentum is conserved.
    """
    return (sig_i * g_ij - sig_j * g_ji) * (Vj * (1.0 / rho_i))


@wp.func
def artificial_viscosity(v_i: wp.vec2, v_j: wp.vec2, x_ji: wp.vec2, inv_r: float, gW: wp.vec2,
                         Vj: float, rho_i: float, coef: float) -> wp.vec2:
    """alpha h c0 rho0 / rho_i pi_ij grad W_ij V_j, eq. 17 and 21; coef = alpha h c0 rho0; inv_r = 1 / r."""
    pi_ij = wp.dot(v_j - v_i, x_ji) * (inv_r * inv_r)
    return (coef * pi_ij * Vj * (1.0 / rho_i)) * gW


@wp.func
def interface_pressure_force(p_star: float, rho_i: float, gW: wp.vec2, Vj: float) -> wp.vec2:
    """-2 p* grad W_ij V_j / rho_i, eq. 29."""
    return (-2.0 * p_star * Vj * (1.0 / rho_i)) * gW


@wp.func
def interface_traction_force(traction: wp.vec2, rho_i: float, gW_norm: float, Vj: float) -> wp.vec2:
    """2 sigma*_N |grad W_ij| V_j / rho_i, eq. 43 (traction on the interface facing j)."""
    return (2.0 * gW_norm * Vj * (1.0 / rho_i)) * traction
