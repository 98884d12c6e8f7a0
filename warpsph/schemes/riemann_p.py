"""Riemann-p (eq. 22-30): the pressure Riemann problem on each pair, MUSCL ``none`` or ``pu``."""

from __future__ import annotations

import functools

import warp as wp

from warpsph.physics.continuity import interface_density_rate
from warpsph.physics.momentum import consistent_stress_force, interface_pressure_force
from warpsph.physics.riemann import muscl_pair, muscl_pair_vec2, solve_pressure, solve_pressure_one
from warpsph.physics.stress import cauchy, eos_density
from warpsph.schemes.base import pair_weights
from warpsph.sim.fields import PairFlux, PairParams, Particle


@functools.cache
def riemann_p_flux(muscl: str, consistent: bool, quadratic: bool, one_material: bool = False):
    """The Riemann-p flux; ``one_material`` (`engine.loops.LoopBuild`): the interface state of one material
    (`riemann.solve_pressure_one`)."""
    weights = pair_weights(quadratic)

    pu = muscl == "pu"

    @wp.func
    def flux(a: Particle, b: Particle, x_ji: wp.vec2, r: float, inv_r: float, gW: wp.vec2, Vj: float,
             prm: PairParams) -> PairFlux:
        mi = a.props
        mj = b.props
        e = x_ji * inv_r
        d = 0.5 * x_ji
        pL = a.p
        pR = b.p
        vL = a.v
        vR = b.v
        rhoL = a.rho
        rhoR = b.rho
        if wp.static(pu):
            pp = muscl_pair(a.p, wp.dot(a.grad_p, d), b.p, wp.dot(b.grad_p, d))
            pL = pp[0]
            pR = pp[1]
            vv = muscl_pair_vec2(a.v, a.grad_v_slope, b.v, b.grad_v_slope, d)
            vL = vv[0]
            vR = vv[1]
            rhoL = eos_density(pL, mi)
            rhoR = eos_density(pR, mj)
        if wp.static(one_material):
            star = solve_pressure_one(wp.dot(vL, e), pL, rhoL, wp.dot(vR, e), pR, rhoR, mi.c0, mi.inv_c0)
        else:
            star = solve_pressure(wp.dot(vL, e), pL, rhoL * mi.c0, wp.dot(vR, e), pR, rhoR * mj.c0)
        vbar = 0.5 * (a.v + b.v)
        out = PairFlux()
        out.face_dv = (star[0] - wp.dot(vbar, e)) * e
        if wp.static(consistent) and b.material == a.material:
            if mi.fluid == 0:  # the consistent momentum: pairs of one solid (`schemes.base.pair_weights`)
                g = wp.static(weights)(a, b, x_ji, r, gW, prm)
                out.acc = consistent_stress_force(cauchy(a.p, a.S), g[0], cauchy(b.p, b.S), g[1], a.rho, Vj)
                out.acc += interface_pressure_force(star[1] - 0.5 * (a.p + b.p), a.rho, gW, Vj)
            else:
                out.acc = interface_pressure_force(star[1], a.rho, gW, Vj)
            out.drho = interface_density_rate(a.rho, vbar, star[0] * e, gW, Vj)
        else:
            out.drho = interface_density_rate(a.rho, a.v, star[0] * e, gW, Vj)
            out.acc = interface_pressure_force(star[1], a.rho, gW, Vj)
            if mi.fluid == 0 and mj.fluid == 0:  # no deviatoric term in a pair with a fluid (paper IV.B)
                out.acc += ((a.S + b.S) * gW) * (Vj / a.rho)
        return out

    return flux
