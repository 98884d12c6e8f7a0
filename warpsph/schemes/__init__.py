"""The interchangeable pair interactions, one module per family (`central`, `riemann_p`,
`riemann_sigma`), each a cached factory of ``@wp.func`` fluxes; `base` holds the `Scheme` record, the
option tables and the pair weights of the consistent sums. `get_scheme` builds the record by keyword.
"""

from __future__ import annotations

import functools

from warpsph.schemes.base import (GRADIENT_OPTIONS, MOMENTUM_OPTIONS, MUSCL_OPTIONS, QUADRATIC_MAX_CFL,
                                  QUADRATIC_SCHEMES, Scheme, parse_variant, quadratic_cfl, quadratic_max_cfl, scheme_problems,
                                  variant_label)
from warpsph.schemes.central import central_flux
from warpsph.schemes.riemann_p import riemann_p_flux
from warpsph.schemes.riemann_sigma import riemann_sigma_flux
from warpsph.sim.fields import GradientRecord

__all__ = ["GRADIENT_OPTIONS", "MOMENTUM_OPTIONS", "MUSCL_OPTIONS", "QUADRATIC_MAX_CFL", "QUADRATIC_SCHEMES", "Scheme",
           "get_scheme", "parse_variant", "quadratic_cfl", "quadratic_max_cfl", "scheme_problems", "variant_label"]


@functools.cache
def get_scheme(name: str, muscl: str = "none", gradient: str = "linear", momentum: str = "paper") -> Scheme:
    """The scheme ``name`` with MUSCL option ``muscl``; ValueError for unknown combinations.

    ``gradient`` and ``momentum`` select the consistency corrections of docs/PHYSICS.md
    (not in the paper): a quadratic renormalised-gradient fit, and the energy-consistent
    central part of the momentum and continuity sums (the scheme's own stabilisation,
    delta terms or Riemann dissipation, is added unchanged).
    """
    problems = scheme_problems(name, muscl, gradient, momentum)
    if problems:
        raise ValueError("; ".join(problems))
    c, q = momentum == "consistent", gradient == "quadratic"
    slopes = (name == "riemann_p" and muscl == "pu") or (name == "riemann_sigma" and muscl != "none")
    reads = {"L": c, "K": c and q, "grad_rho": name == "delta" or muscl == "test1", "grad_p": muscl == "pu",
             "grad_v_slope": slopes, "grad_sigma": name == "riemann_sigma" and muscl != "none"}
    record = GradientRecord(tuple(field for field, on in reads.items() if on))
    if name in ("plain", "delta"):
        return Scheme(name, muscl, functools.partial(central_flux, name == "delta", c, q), name == "delta", False,
                      False, False, False, gradient, momentum, record)
    if name == "riemann_p":
        return Scheme(name, muscl, functools.partial(riemann_p_flux, muscl, c, q), False, muscl == "pu", False,
                      False, False, gradient, momentum, record)
    return Scheme(name, muscl, functools.partial(riemann_sigma_flux, muscl, c, q), muscl == "test1", False,
                  muscl != "none", True, True, gradient, momentum, record)
