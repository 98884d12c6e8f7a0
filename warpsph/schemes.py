"""The interchangeable pair interactions: one ``@wp.func`` flux per scheme x MUSCL option.

Every flux has the signature ``(a: Particle, b: Particle, x_ji, r, inv_r, gW, Vj, prm: PairParams) ->
PairFlux`` for particle a = i and its neighbour b = j, with ``gW = grad_i W_ij``,
``x_ji = x_j - x_i`` and ``inv_r = 1 / r``; the scheme's ``reader`` (`fields.particle_reader`) loads exactly the fields
its flux uses, once for i before the pair loop and once per neighbour within 2h. The pair loop
(`interactions.py`) is written once and calls the selected flux through ``wp.static``, so
the choice is made when the kernel is built, never per pair at run time.

schemes:  plain          central SPH, no stabilisation (to show what the others cure)
          delta          delta-SPH for solids (eq. 16-21)
          riemann_p      Riemann-p (eq. 22-30), MUSCL "none" | "pu"
          riemann_sigma  Riemann-sigma (eq. 31-45), MUSCL "none" | "test1" | "test2"
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import warp as wp

from .continuity import central_density_rate, delta_diffusion, interface_density_rate
from .fields import GradientRecord, PairFlux, PairParams, Particle, particle_reader
from .renormalisation import own_weight
from .momentum import (artificial_viscosity, central_stress_force, consistent_stress_force, interface_pressure_force,
                       interface_traction_force)
from .riemann import (muscl_pair, muscl_pair_vec2, muscl_pair_vec4, solve_pressure, solve_pressure_one, solve_stress,
                      solve_stress_one)
from .stress import cauchy, eos_density, sigma4

MUSCL_OPTIONS = {
    "plain": ("none",),
    "delta": ("none",),
    "riemann_p": ("none", "pu"),
    "riemann_sigma": ("none", "test1", "test2"),
}
GRADIENT_OPTIONS = ("linear", "quadratic")
MOMENTUM_OPTIONS = ("paper", "consistent")
QUADRATIC_SCHEMES = ("plain", "delta", "riemann_p", "riemann_sigma")
QUADRATIC_MAX_CFL = 0.2  #: measured stability limit of the quadratic fit with the midpoint stepper
#: the quadratic fit's with the extrapolated integrator (solver.integrator): delta [quadratic, consistent] on the
#: beam (H/dx = 6, ghost clamp, 3 ms) runs at 0.12 and blows up at 0.15; at H/dx = 10, CFL 0.2, both it and
#: riemann_sigma+test1 [quadratic, consistent] blow up within 150 steps (docs/PERFORMANCE.md item 24)
QUADRATIC_MAX_CFL_EXTRAPOLATED = 0.1


def quadratic_max_cfl(integrator: str) -> float:
    """The largest Courant number the quadratic fit is run at with ``integrator`` (solver.integrator)."""
    return QUADRATIC_MAX_CFL_EXTRAPOLATED if integrator == "extrapolated" else QUADRATIC_MAX_CFL


def parse_variant(label: str):
    """``scheme[+muscl][:gradient,momentum]`` -> (scheme, muscl, gradient, momentum)."""
    base, _, opts = label.partition(":")
    scheme, _, muscl = base.partition("+")
    parts = opts.split(",") if opts else ["linear", "paper"]
    if len(parts) != 2:
        raise ValueError(f"variant {label!r}: after ':' give gradient,momentum (e.g. delta:quadratic,consistent)")
    return scheme, muscl or "none", parts[0], parts[1]


def variant_label(scheme: str, muscl: str = "none", gradient: str = "linear", momentum: str = "paper") -> str:
    """The label ``parse_variant`` reads: ``scheme[+muscl][:gradient,momentum]``, defaults left out."""
    base = scheme if muscl == "none" else f"{scheme}+{muscl}"
    return base if (gradient, momentum) == ("linear", "paper") else f"{base}:{gradient},{momentum}"


@dataclass(frozen=True)
class Scheme:
    name: str
    muscl: str
    #: ``make_flux(one_material) -> wp.func``: the pair flux, built for a model of one material or of several
    make_flux: object
    need_grad_rho: bool
    need_grad_p: bool
    need_grad_sigma: bool
    grad_v_from_faces: bool  #: grad U from the interface velocities (eq. 45) instead of eq. 30
    stress_pressure: bool  #: solid pressure from the stress update (eq. 6) instead of the EOS
    gradient: str = "linear"  #: renormalised gradient fit: "linear" (eq. 19-20) or "quadratic"
    momentum: str = "paper"  #: "paper" sums or the "consistent" (energy-conserving) central part
    record: GradientRecord = GradientRecord()  #: the renormalisation outputs ``flux`` reads of a neighbour

    def flux(self, one_material: bool = False):
        """wp.func (a, b, x_ji, r, inv_r, gW, Vj, prm) -> PairFlux (module docstring; ``one_material``: see
        `neighbours.LoopBuild`)."""
        return self.make_flux(one_material)

    def reader(self, one_material: bool = False):
        """wp.func (k, rec, constants, materials, grads) -> Particle: what ``flux`` reads
        (`fields.particle_reader`; ``one_material``: see `neighbours.LoopBuild`)."""
        return particle_reader(self.record, one_material)

    @property
    def sigma_rows(self) -> tuple:
        """The rows of grad sigma (xx, yy, xy, zz) the passes sum and the record holds, () where the flux reads
        none: test1 reconstructs sigma_xx, yy and xy (its zz row stays zero); test2 reconstructs xx, yy and zz
        but keeps all four, since a ghost of an inclined symmetry wall mixes the xy row into xx and yy
        (`boundary.mirror_gradients`)."""
        if not self.need_grad_sigma:
            return ()
        return (0, 1, 2) if self.muscl == "test1" else (0, 1, 2, 3)

    @property
    def consistent(self) -> bool:
        return self.momentum == "consistent"

    @property
    def label(self) -> str:
        base = self.name if self.muscl == "none" else f"{self.name}+{self.muscl}"
        extras = [o for o, default in ((self.gradient, "linear"), (self.momentum, "paper")) if o != default]
        return base + (f"[{','.join(extras)}]" if extras else "")


@functools.cache
def _pair_weights(quadratic: bool):
    """``weights(a, b, x_ji, r, gW, prm)`` -> rows g_ij and g_ji, the pair weights of the renormalised
    gradients of particles a = i and b = j (the quadratic fit's K terms only when it is selected).

    Gradients are taken over a particle's own material (renormalisation.py), so the consistent
    sums apply to pairs of one material; the fluxes keep the paper's sums for mixed pairs."""

    weight = own_weight(quadratic)

    @wp.func
    def weights(a: Particle, b: Particle, x_ji: wp.vec2, r: float, gW: wp.vec2, prm: PairParams) -> wp.mat22:
        g_ij = wp.static(weight)(a.L, a.K, x_ji, r, gW, prm.h)
        g_ji = wp.static(weight)(b.L, b.K, x_ji, r, -gW, prm.h)  # q(d) is even in d
        return wp.mat22(g_ij[0], g_ij[1], g_ji[0], g_ji[1])

    return weights


@functools.cache
def _central_flux(diffusive: bool, consistent: bool, quadratic: bool, one_material: bool = False):
    """The central (plain, delta) flux; it reads the particle's own material only, so ``one_material``
    changes nothing in it (the reader folds the material comparison)."""
    pair_weights = _pair_weights(quadratic)

    @wp.func
    def flux(a: Particle, b: Particle, x_ji: wp.vec2, r: float, inv_r: float, gW: wp.vec2, Vj: float,
             prm: PairParams) -> PairFlux:
        sig_i = cauchy(a.p, a.S)
        sig_j = cauchy(b.p, b.S)
        out = PairFlux()
        if wp.static(consistent) and b.material == a.material:
            g = wp.static(pair_weights)(a, b, x_ji, r, gW, prm)
            out.acc = consistent_stress_force(sig_i, g[0], sig_j, g[1], a.rho, Vj)
        else:
            out.drho = central_density_rate(a.rho, a.v, b.v, gW, Vj)
            out.acc = central_stress_force(sig_i, sig_j, a.rho, gW, Vj)
        if wp.static(diffusive):
            m = a.props
            out.drho += delta_diffusion(a.rho, b.rho, a.grad_rho, b.grad_rho, x_ji, inv_r, gW, Vj,
                                        prm.delta * prm.h * m.c0)
            out.acc += artificial_viscosity(a.v, b.v, x_ji, inv_r, gW, Vj, a.rho, prm.alpha * prm.h * m.c0 * m.rho0)
        return out

    return flux


@functools.cache
def _riemann_p_flux(muscl: str, consistent: bool, quadratic: bool, one_material: bool = False):
    """The Riemann-p flux; ``one_material`` (`neighbours.LoopBuild`): the interface state of one material
    (`riemann.solve_pressure_one`)."""
    pair_weights = _pair_weights(quadratic)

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
            g = wp.static(pair_weights)(a, b, x_ji, r, gW, prm)
            out.acc = consistent_stress_force(cauchy(a.p, a.S), g[0], cauchy(b.p, b.S), g[1], a.rho, Vj)
            out.acc += interface_pressure_force(star[1] - 0.5 * (a.p + b.p), a.rho, gW, Vj)
            out.drho = interface_density_rate(a.rho, vbar, star[0] * e, gW, Vj)
        else:
            out.drho = interface_density_rate(a.rho, a.v, star[0] * e, gW, Vj)
            out.acc = interface_pressure_force(star[1], a.rho, gW, Vj)
            if mi.fluid == 0 and mj.fluid == 0:  # no deviatoric term in a pair with a fluid (paper IV.B)
                out.acc += ((a.S + b.S) * gW) * (Vj / a.rho)
        return out

    return flux


@functools.cache
def _riemann_sigma_flux(muscl: str, consistent: bool, quadratic: bool, one_material: bool = False):
    """The Riemann-sigma flux; ``one_material`` (`neighbours.LoopBuild`): the interface state of one
    material (`riemann.solve_stress_one`), whose wave speeds divide out (10 registers fewer in
    riemann_sigma+test1's rates pass: docs/PERFORMANCE.md item 23).

    A pair of a fluid and a solid (not in the paper, which says only that a fluid has sigma = -p I): both
    sides of its Riemann problem take the fluid's stress, so the pair is solved as the fluid against a
    wall that moves with the solid's (reconstructed) velocity and has the solid's impedances. The fluid
    is loaded by the solid's motion, the solid by the fluid's pressure and the impedance term; the
    solid's own stress does not cross the interface. Pairs are oblique to the interface, and e . sigma . e
    of the solid side would carry the plate's in-plane (bending) stress, which traction continuity
    (sigma n = -p n) does not transmit, into the fluid as pressure: on the wedge that pulled the keel
    pressure to a third of Wagner's at H/dx = 10 (docs/BENCHMARKS.md section 5)."""
    pair_weights = _pair_weights(quadratic)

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
            sig_i = cauchy(a.p, a.S)
            sig_j = cauchy(b.p, b.S)
            g = wp.static(pair_weights)(a, b, x_ji, r, gW, prm)
            out.acc = consistent_stress_force(sig_i, g[0], sig_j, g[1], a.rho, Vj)
            out.acc += interface_traction_force(traction - 0.5 * ((sig_i + sig_j) * e), a.rho, wp.dot(gW, e), Vj)
            out.drho = interface_density_rate(a.rho, vbar, star[0] * e, gW, Vj)
        else:
            out.drho = interface_density_rate(a.rho, a.v, star[0] * e, gW, Vj)
            out.acc = interface_traction_force(traction, a.rho, wp.dot(gW, e), Vj)
        return out

    return flux


@functools.cache
def get_scheme(name: str, muscl: str = "none", gradient: str = "linear", momentum: str = "paper") -> Scheme:
    """The scheme ``name`` with MUSCL option ``muscl``; ValueError for unknown combinations.

    ``gradient`` and ``momentum`` select the consistency corrections of docs/PHYSICS.md
    (not in the paper): a quadratic renormalised-gradient fit, and the energy-consistent
    central part of the momentum and continuity sums (the scheme's own stabilisation,
    delta terms or Riemann dissipation, is added unchanged).
    """
    if name not in MUSCL_OPTIONS:
        raise ValueError(f"unknown scheme {name!r}; choose one of {', '.join(MUSCL_OPTIONS)}")
    if muscl not in MUSCL_OPTIONS[name]:
        raise ValueError(f"scheme {name!r} has no MUSCL option {muscl!r}; choose one of {', '.join(MUSCL_OPTIONS[name])}")
    if gradient not in GRADIENT_OPTIONS:
        raise ValueError(f"unknown gradient {gradient!r}; choose one of {', '.join(GRADIENT_OPTIONS)}")
    if momentum not in MOMENTUM_OPTIONS:
        raise ValueError(f"unknown momentum {momentum!r}; choose one of {', '.join(MOMENTUM_OPTIONS)}")
    if gradient == "quadratic" and name not in QUADRATIC_SCHEMES:
        raise ValueError(f"gradient 'quadratic' is available for {', '.join(QUADRATIC_SCHEMES)} only")
    c, q = momentum == "consistent", gradient == "quadratic"
    slopes = (name == "riemann_p" and muscl == "pu") or (name == "riemann_sigma" and muscl != "none")
    reads = {"L": c, "K": c and q, "grad_rho": name == "delta" or muscl == "test1", "grad_p": muscl == "pu",
             "grad_v_slope": slopes, "grad_sigma": name == "riemann_sigma" and muscl != "none"}
    record = GradientRecord(tuple(field for field, on in reads.items() if on))
    if name in ("plain", "delta"):
        return Scheme(name, muscl, functools.partial(_central_flux, name == "delta", c, q), name == "delta", False,
                      False, False, False, gradient, momentum, record)
    if name == "riemann_p":
        return Scheme(name, muscl, functools.partial(_riemann_p_flux, muscl, c, q), False, muscl == "pu", False,
                      False, False, gradient, momentum, record)
    return Scheme(name, muscl, functools.partial(_riemann_sigma_flux, muscl, c, q), muscl == "test1", False,
                  muscl != "none", True, True, gradient, momentum, record)
