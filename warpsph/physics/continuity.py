"""Continuity-equation pair terms (D rho_i / Dt contributions of neighbour j).

Notation: gW = grad_i W_ij = F (x_i - x_j), x_ji = x_j - x_i, V_j = m_j / rho_j.
"""

from __future__ import annotations

import warp as wp


@wp.func
def central_density_rate(rho_i: float, v_i: wp.vec2, v_j: wp.vec2, gW: wp.vec2, Vj: float) -> float:
    """-rho_i (U_j - U_i) . grad W_ij V_j, the first sum of eq. 16."""
    return -rho_i * wp.dot(v_j - v_i, gW) * Vj


@wp.func
def interface_density_rate(rho_i: float, v_i: wp.vec2, v_face: wp.vec2, gW: wp.vec2, Vj: float) -> float:
    """-rho_i 2 (U* - U_i) . grad W_ij V_j (eq. 28 and 42); U* = U*N n_ij."""
    return -2.0 * rho_i * wp.dot(v_face - v_i, gW) * Vj


@wp.func
def delta_diffusion(rho_i: float, rho_j: float, grad_rho_i: wp.vec2, grad_rho_j: wp.vec2,
                    x_ji: wp.vec2, inv_r: float, gW: wp.vec2, Vj: float, coef: float) -> float:
    """delta h c0 psi_ij . grad W_ij V_j with psi_ij of eq. 18; coef = delta h c0; inv_r = 1 / r."""
    psi = (2.0 * (rho_j - rho_i) * (inv_r * inv_r)) * x_ji - (grad_rho_i + grad_rho_j)
    return coef * wp.dot(psi, gW) * Vj
