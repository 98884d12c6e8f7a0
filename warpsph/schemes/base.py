"""What every scheme shares: the `Scheme` record, the option tables (`MUSCL_OPTIONS`,
`GRADIENT_OPTIONS`, `MOMENTUM_OPTIONS`, the quadratic fit's CFL limits), the variant labels
(`parse_variant`, `variant_label`), the option check (`scheme_problems`) and the pair weights of the
consistent sums (`pair_weights`).

Every flux has the signature ``(a: Particle, b: Particle, x_ji, r, inv_r, gW, Vj, prm: PairParams) ->
PairFlux`` for particle a = i and its neighbour b = j, with ``gW = grad_i W_ij``,
``x_ji = x_j - x_i`` and ``inv_r = 1 / r``; the scheme's ``reader`` (`fields.particle_reader`) loads exactly the fields
its flux uses, once for i before the pair loop and once per neighbour within 2h. The pair loop
(`engine/rates.py`) is written once and calls the selected flux through ``wp.static``, so
the choice is made when the kernel is built, never per pair at run time.

schemes:  plain          central SPH, no stabilisation (to show what the others cure)  `central`
          delta          delta-SPH for solids (eq. 16-21)                              `central`
          riemann_p      Riemann-p (eq. 22-30), MUSCL "none" | "pu"                    `riemann_p`
          riemann_sigma  Riemann-sigma (eq. 31-45), MUSCL "none" | "test1" | "test2"   `riemann_sigma`
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import warp as wp

from warpsph.physics.gradients import own_weight
from warpsph.sim.fields import GradientRecord, PairParams, Particle, particle_reader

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
#: riemann_sigma+test1 [quadratic, consistent] blow up within 150 steps
QUADRATIC_MAX_CFL_EXTRAPOLATED = 0.1
#: the quadratic fit's with the leapfrog (solver.integrator), on the beam with the ghost clamp (4 ms at H/dx = 6,
#: 3 ms at H/dx = 10, CPU): riemann_sigma+test1 [quadratic, consistent] runs at 0.35 and blows up at 0.4 (H/dx = 10;
#: at 0.5 at H/dx = 6); delta and riemann_p+pu run at 0.45 (H/dx = 6) and 0.4 (H/dx = 10), and blow up at 0.5
QUADRATIC_MAX_CFL_LEAPFROG = 0.35
#: the accurate formulation's Courant number with the leapfrog: below riemann_sigma's limit, which falls with dx
LEAPFROG_CFL = 0.3


#: the named sets of options (docs/PHYSICS.md): "accurate", the most accurate measured on the beam (quadratic
#: gradient fit, energy-consistent sums, the leapfrog at CFL 0.3, or another stepper at its quadratic-fit limit),
#: and "paper", the paper's equations (linear fit eq. 19-20, the paper's sums, the midpoint at CFL 0.3).
#: ``None``: the stepper's Courant number (`formulation_options`).
FORMULATIONS = {
    "accurate": {"solver.gradient": "quadratic", "solver.momentum": "consistent", "solver.integrator": "leapfrog",
                 "solver.cfl": None},
    "paper": {"solver.gradient": "linear", "solver.momentum": "paper", "solver.integrator": "midpoint",
              "solver.cfl": 0.3},
}


def formulation_options(formulation: str, integrator: str | None = None) -> dict:
    """{case key: value} of ``formulation`` (`FORMULATIONS`), its Courant number that of ``integrator`` (by default
    the formulation's own)."""
    preset = FORMULATIONS[formulation]
    cfl = quadratic_cfl(integrator or preset["solver.integrator"])
    return {k: (cfl if v is None else v) for k, v in preset.items()}


def quadratic_cfl(integrator: str) -> float:
    """The Courant number the accurate formulation (the quadratic fit) runs at with ``integrator``: the leapfrog's
    `LEAPFROG_CFL`, the midpoint steppers' limits."""
    return LEAPFROG_CFL if integrator == "leapfrog" else quadratic_max_cfl(integrator)


def quadratic_max_cfl(integrator: str) -> float:
    """The largest Courant number the quadratic fit may run at with ``integrator`` (solver.integrator): the measured
    stability limit."""
    if integrator == "leapfrog":
        return QUADRATIC_MAX_CFL_LEAPFROG
    return QUADRATIC_MAX_CFL_EXTRAPOLATED if integrator == "extrapolated" else QUADRATIC_MAX_CFL


def scheme_problems(name: str, muscl: str = "none", gradient: str = "linear", momentum: str = "paper") -> list:
    """Every reason the scheme options do not combine, one line each, worded with the case keys
    (`get_scheme` raises them, the case check lists them)."""
    if name not in MUSCL_OPTIONS:
        return [f"solver.scheme = {name!r} is unknown; choose one of {', '.join(MUSCL_OPTIONS)}"]
    problems = []
    if muscl not in MUSCL_OPTIONS[name]:
        problems.append(f"solver.muscl = {muscl!r} is not available for scheme {name!r}; "
                        f"choose one of {', '.join(MUSCL_OPTIONS[name])}")
    if gradient not in GRADIENT_OPTIONS:
        problems.append(f"solver.gradient = {gradient!r} is unknown; choose one of {', '.join(GRADIENT_OPTIONS)}")
    elif gradient == "quadratic" and name not in QUADRATIC_SCHEMES:
        problems.append(f"solver.gradient = 'quadratic' is available for scheme {' or '.join(QUADRATIC_SCHEMES)} "
                        "only (docs/PHYSICS.md)")
    if momentum not in MOMENTUM_OPTIONS:
        problems.append(f"solver.momentum = {momentum!r} is unknown; choose one of {', '.join(MOMENTUM_OPTIONS)}")
    return problems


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
    #: Gray, Monaghan & Swift's artificial stress between particles of one solid in tension (`engine/rates.py`;
    #: its epsilon is the solver's, `PairParams.stress_eps`)
    artificial_stress: bool = False

    def flux(self, one_material: bool = False):
        """wp.func (a, b, x_ji, r, inv_r, gW, Vj, prm) -> PairFlux (module docstring; ``one_material``: see
        `engine.loops.LoopBuild`)."""
        return self.make_flux(one_material)

    def reader(self, one_material: bool = False):
        """wp.func (k, rec, constants, materials, grads) -> Particle: what ``flux`` reads
        (`fields.particle_reader`; ``one_material``: see `engine.loops.LoopBuild`)."""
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
        extras += ["artificial stress"] if self.artificial_stress else []
        return base + (f"[{','.join(extras)}]" if extras else "")


@functools.cache
def pair_weights(quadratic: bool):
    """``weights(a, b, x_ji, r, gW, prm)`` -> rows g_ij and g_ji, the pair weights of the renormalised
    gradients of particles a = i and b = j (the quadratic fit's K terms only when it is selected).

    Gradients are taken over a particle's own material (`engine/renormalisation.py`), so the consistent
    sums apply to pairs of one material; the fluxes keep the paper's sums for mixed pairs."""

    weight = own_weight(quadratic)

    @wp.func
    def weights(a: Particle, b: Particle, x_ji: wp.vec2, r: float, gW: wp.vec2, prm: PairParams) -> wp.mat22:
        g_ij = wp.static(weight)(a.L, a.K, x_ji, r, gW, prm.h)
        g_ji = wp.static(weight)(b.L, b.K, x_ji, r, -gW, prm.h)  # q(d) is even in d
        return wp.mat22(g_ij[0], g_ij[1], g_ji[0], g_ji[1])

    return weights


