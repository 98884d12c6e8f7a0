"""Thin-plate (plane strain) theory of the cantilever's first mode, SPEC 7.1.

    omega^2 = E H^2 k^4 / (12 rho (1 - nu^2))
    w(x, t) = (xi c / omega) f(x) / f(L) sin(omega t),     c = sqrt(E / rho)
    M(x, t) = E' I w''(x, t),   E' = E / (1 - nu^2),  I = H^3 / 12 (per unit width)

M is positive when w'' > 0 (upper fibres compressed), the sign of the solver's root_moment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BeamTheory:
    E: float
    nu: float
    rho: float
    L: float
    H: float
    k: float
    xi: float

    @classmethod
    def from_case(cls, case) -> "BeamTheory":
        d = case.data if hasattr(case, "data") else case
        m, g, i = d["material"], d["geometry"], d["initial"]
        return cls(m["youngs_modulus"], m["poisson_ratio"], m["density"], g["length"], g["thickness"], i["k"], i["xi"])

    @property
    def E_prime(self) -> float:
        return self.E / (1 - self.nu**2)

    @property
    def I(self) -> float:
        return self.H**3 / 12.0

    @property
    def omega(self) -> float:
        return math.sqrt(self.E * self.H**2 * self.k**4 / (12 * self.rho * (1 - self.nu**2)))

    @property
    def period(self) -> float:
        return 2 * math.pi / self.omega

    @property
    def c(self) -> float:
        return math.sqrt(self.E / self.rho)

    def f(self, x):
        k, kL = self.k, self.k * self.L
        x = np.asarray(x, float)
        return (math.cos(kL) + math.cosh(kL)) * (np.cosh(k * x) - np.cos(k * x)) + (math.sin(kL) - math.sinh(kL)) * (
            np.sinh(k * x) - np.sin(k * x))

    def f2(self, x):
        """f''(x)."""
        k, kL = self.k, self.k * self.L
        x = np.asarray(x, float)
        return k * k * ((math.cos(kL) + math.cosh(kL)) * (np.cosh(k * x) + np.cos(k * x))
                        + (math.sin(kL) - math.sinh(kL)) * (np.sinh(k * x) + np.sin(k * x)))

    @property
    def amplitude_scale(self) -> float:
        return self.xi * self.c / self.omega / float(self.f(self.L))

    def deflection(self, x, t):
        return self.amplitude_scale * self.f(x) * np.sin(self.omega * np.asarray(t, float))

    def moment(self, x, t):
        return self.E_prime * self.I * self.amplitude_scale * self.f2(x) * np.sin(self.omega * np.asarray(t, float))
