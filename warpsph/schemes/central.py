"""Central SPH fluxes: ``plain`` (no stabilisation) and ``delta`` (delta-SPH for solids, eq. 16-21)."""

from __future__ import annotations

import functools

import warp as wp

from warpsph.physics.continuity import central_density_rate, delta_diffusion
from warpsph.physics.momentum import artificial_viscosity, central_stress_force, consistent_stress_force
from warpsph.physics.stress import cauchy
from warpsph.schemes.base import pair_weights
from warpsph.sim.fields import PairFlux, PairParams, Particle


@functools.cache
def central_flux(diffusive: bool, consistent: bool, quadratic: bool, one_material: bool = False):
    """The central (plain, delta) flux; ``one_material``: no pair of two materials (no test for one)."""
    weights = pair_weights(quadratic)

    @wp.func
    def flux(a: Particle, b: Particle, x_ji: wp.vec2, r: float, inv_r: float, gW: wp.vec2, Vj: float,
             prm: PairParams) -> PairFlux:
        sig_i = cauchy(a.p, a.S)
        sig_j = cauchy(b.p, b.S)
        out = PairFlux()
        if wp.static(consistent) and b.material == a.material:
            if a.props.fluid == 0:  # the consistent momentum: pairs of one solid (`schemes.base.pair_weights`)
                g = wp.static(weights)(a, b, x_ji, r, gW, prm)
                out.acc = consistent_stress_force(sig_i, g[0], sig_j, g[1], a.rho, Vj)
            else:
                out.acc = central_stress_force(sig_i, sig_j, a.rho, gW, Vj)
        else:
            out.drho = central_density_rate(a.rho, a.v, b.v, gW, Vj)
            if wp.static(not one_material):
                if a.props.fluid + b.props.fluid == 1:  # a fluid against a solid: the pressures only (paper IV.B)
                    sig_i = wp.diag(wp.vec2(-a.p, -a.p))
                    sig_j = wp.diag(wp.vec2(-b.p, -b.p))
            out.acc = central_stress_force(sig_i, sig_j, a.rho, gW, Vj)
        if wp.static(diffusive):
            m = a.props
            z = m.c0 * m.rho0
            if wp.static(one_material):
                out.drho += delta_diffusion(a.rho, b.rho, a.grad_rho, b.grad_rho, x_ji, inv_r, gW, Vj,
                                            prm.delta * prm.h * m.c0)
            else:
                # the density diffusion within a material only: across an interface rho jumps (2700 against
                # 1000 kg/m^3 on the wedge) and the term would carry mass through it; the viscosity of a pair
                # of two materials with their impedances' harmonic mean (the acoustic interface's)
                if b.material == a.material:
                    out.drho += delta_diffusion(a.rho, b.rho, a.grad_rho, b.grad_rho, x_ji, inv_r, gW, Vj,
                                                prm.delta * prm.h * m.c0)
                else:
                    zb = b.props.c0 * b.props.rho0
                    z = 2.0 * z * zb / (z + zb)
            out.acc += artificial_viscosity(a.v, b.v, x_ji, inv_r, gW, Vj, a.rho, prm.alpha * prm.h * z)
        return out

    return flux
