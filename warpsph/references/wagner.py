"""Analytic references for the wedge impact: Wagner's rigid-wedge solution and a static plate-strip estimate."""

from __future__ import annotations

import math


def wagner_keel_pressure(rho: float, V: float, beta_deg: float) -> float:
    """Wagner's rigid-wedge keel pressure rho V c_dot, c_dot = pi V / (2 tan beta) [Pa]."""
    return rho * V * wagner_expansion_speed(V, beta_deg)


def wagner_expansion_speed(V: float, beta_deg: float) -> float:
    """Wagner's wetted half-width speed c_dot = pi V / (2 tan beta) [m/s] (rigid wedge)."""
    return math.pi * V / (2.0 * math.tan(math.radians(beta_deg)))


def wagner_spray_root_pressure(rho: float, V: float, beta_deg: float) -> float:
    """Wagner's peak pressure at the spray root 1/2 rho c_dot^2 [Pa]; it passes the point x of
    the face at t = x / c_dot after first contact."""
    return 0.5 * rho * wagner_expansion_speed(V, beta_deg) ** 2


def static_midspan_deflection(q: float, span: float, E: float, nu: float, H: float) -> float:
    """Mid-span deflection q l^4 / (384 E' I) [m] of a clamped-clamped plate strip of span l under a
    uniform pressure q (plane strain: E' = E / (1 - nu^2), I = H^3 / 12): an order-of-magnitude
    reference for the wedge side, not its dynamic answer."""
    return q * span**4 / (384.0 * E / (1.0 - nu**2) * H**3 / 12.0)
