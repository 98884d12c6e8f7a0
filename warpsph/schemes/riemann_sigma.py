"""Riemann-sigma of Parshikov & Medin (eq. 31-45): the stress Riemann problem along each pair,
MUSCL ``none``, ``test1`` or ``test2``."""

from __future__ import annotations

import functools

import warp as wp

from warpsph.physics.continuity import interface_density_rate
from warpsph.physics.momentum import consistent_stress_force, interface_traction_force
from warpsph.physics.riemann import muscl_pair, muscl_pair_vec2, muscl_pair_vec4, solve_stress, solve_stress_one
from warpsph.physics.stress import cauchy, eos_density, sigma4
from warpsph.schemes.base import pair_weights
from warpsph.sim.fields import PairFlux, PairParams, Particle


@functools.cache
def riemann_sigma_flux(muscl: str, consistent: bool, quadratic: bool, one_material: bool = False):
    """The Riemann-sigma flux; ``one_material`` (`engine.loops.LoopBuild`): the interface state of one
    material (`riemann.solve_stress_one`), whose wave speeds divide out (on sm_90, 10 registers fewer in
    riemann_sigma+test1's rates pass).

    A pair of a fluid and a solid (not in the paper, which says only that a fluid has sigma = -p I): both
    sides of its Riemann problem take the fluid's stress, so the pair is solved as the fluid against a
    wall that moves with the solid's (reconstructed) velocity and has the solid's impedances. The fluid
    is loaded by the solid's motion, the solid by the fluid's pressure and the impedance term; the
    solid's own stress does not cross the interface. Pairs are oblique to the interface, and e . sigma . e
    of the solid side would carry the plate's in-plane (bending) stress, which traction continuity
    (sigma n = -p n) does not transmit, into the fluid as pressure: on the wedge that pulled the keel
    pressure to a third of Wagner's at H/dx = 10."""
    weights = pair_weights(quadratic)

    test1 = muscl == "test1"
    test2 = muscl == "test2"
    # the stress components reconstructed: test2 sigma_xx, yy and zz (xy first order); test1 xx, yy and xy
    # (sigma_zz enters no interface state of test1: `Scheme.sigma_rows`)
    muscl_sigma = muscl_pair_vec4((True, True, False, True) if test2 else (True, True, True, False))

    @wp.func
    def flux(a: Particle, b: Particle, x_ji: wp.vec2, r: float, inv_r: float, gW: wp.vec2, Vj: float,
             prm: PairParams) -> PairFlux:
        mi = a.props
        mj = b.props
        e = x_ji * inv_r
        d = 0.5 * x_ji
        sL = sigma4(a.p, a.S)
        sR = sigma4(b.p, b.S)
        vL = a.v
        vR = b.v
        rhoL = a.rho
        rhoR = b.rho
        if wp.static(test1 or test2):
            vv = muscl_pair_vec2(a.v, a.grad_v_slope, b.v, b.grad_v_slope, d)
            vL = vv[0]
            vR = vv[1]
        if wp.static(test1):
            rr = muscl_pair(a.rho, wp.dot(a.grad_rho, d), b.rho, wp.dot(b.grad_rho, d))
            rhoL = rr[0]
            rhoR = rr[1]
            sL, sR = wp.static(muscl_sigma)(sL, a.grad_sigma, sR, b.grad_sigma, d)
        if wp.static(test2):
            sL, sR = wp.static(muscl_sigma)(sL, a.grad_sigma, sR, b.grad_sigma, d)
            rhoL = eos_density((sL[0] + sL[1] + sL[3]) * (-1.0 / 3.0), mi)  # a product: x / 3 is a division
            rhoR = eos_density((sR[0] + sR[1] + sR[3]) * (-1.0 / 3.0), mj)
        if wp.static(not one_material):
            # a fluid against a solid: both sides take the fluid's stress (see above)
            if mi.fluid != mj.fluid:
                if mi.fluid == 1:
                    sR = sL
                else:
                    sL = sR
        sigL = wp.mat22(sL[0], sL[2], sL[2], sL[1])
        sigR = wp.mat22(sR[0], sR[2], sR[2], sR[1])
        if wp.static(one_material):
            star = solve_stress_one(e, vL, sigL, rhoL, vR, sigR, rhoR, mi.cl, mi.inv_cl, mi.ct)
        else:
            star = solve_stress(e, vL, sigL, rhoL * mi.cl, rhoL * mi.ct, vR, sigR, rhoR * mj.cl, rhoR * mj.ct)
        vbar = 0.5 * (a.v + b.v)
        traction = wp.vec2(star[1], star[2])
        out = PairFlux()
        out.face_dv = (star[0] - wp.dot(vbar, e)) * e
        if wp.static(consistent) and b.material == a.material:
            if mi.fluid == 0:  # the consistent momentum: pairs of one solid (`schemes.base.pair_weights`)
                sig_i = cauchy(a.p, a.S)
                sig_j = cauchy(b.p, b.S)
                g = wp.static(weights)(a, b, x_ji, r, gW, prm)
                out.acc = consistent_stress_force(sig_i, g[0], sig_j, g[1], a.rho, Vj)
                out.acc += interface_traction_force(traction - 0.5 * ((sig_i + sig_j) * e), a.rho, wp.dot(gW, e), Vj)
            else:
                out.acc = interface_traction_force(traction, a.rho, wp.dot(gW, e), Vj)
            out.drho = interface_density_rate(a.rho, vbar, star[0] * e, gW, Vj)
        else:
            out.drho = interface_density_rate(a.rho, a.v, star[0] * e, gW, Vj)
            out.acc = interface_traction_force(traction, a.rho, wp.dot(gW, e), Vj)
        return out

    return flux
