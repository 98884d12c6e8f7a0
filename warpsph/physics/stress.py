"""Constitutive laws: equation of state and Hooke's law in Jaumann rate form (plane strain).

Velocity-gradient convention: ``(grad U)_ab = dU_a/dx_b`` (eq. 30 builds it as
``sum (U_j - U_i) (x) L_i grad W``). With this convention a body spinning at rate
Omega about z has ``grad U = [[0, -Omega], [Omega, 0]]`` and a stress that turns with the
material obeys ``d sigma/dt = w sigma - sigma w`` with ``w = (grad U - grad U^T)/2``.
The paper's eq. 10 writes ``J = A w - w A``, which is the same rate for the transposed
gradient convention; we use ``J(A) = w A - A w`` with ours, and the rigid-rotation test
(`tests/unit/test_stress.py`) checks that the stress co-rotates with the body.

Plane strain: eps_zz = 0 and w has only the xy component, so the out-of-plane deviatoric
stress follows from tr S = 0, S_zz = -(S_xx + S_yy), and needs no storage.

The full-stress update of eq. 6 (used by Riemann-sigma) is split exactly into its
deviatoric part (eq. 12) and its trace, dp/dt = -K tr(eps_dot) with K = lambda + 2G/3,
because the Jaumann term of -p I vanishes and that of S is traceless; the state stores
(p, S) for every scheme and sigma = -p I + S.
"""

from __future__ import annotations

import warp as wp

from warpsph.sim.model import MaterialProps


@wp.func
def eos_pressure(rho: float, m: MaterialProps) -> float:
    """Eq. 13: p = c0^2 (rho - rho0)."""
    return m.c0 * m.c0 * (rho - m.rho0)


@wp.func
def eos_density(p: float, m: MaterialProps) -> float:
    """Inverse of eq. 13 (1 / c0^2 from the material: no division per pair)."""
    return m.rho0 + p * m.inv_c0_sq


@wp.func
def deviatoric_rate(grad_v: wp.mat22, S: wp.mat22, G: float) -> wp.mat22:
    """Eq. 12 with the Jaumann term, in-plane components (plane strain)."""
    eps = 0.5 * (grad_v + wp.transpose(grad_v))
    w = 0.5 * (grad_v - wp.transpose(grad_v))
    tr3 = (eps[0, 0] + eps[1, 1]) / 3.0
    dev = eps - wp.mat22(tr3, 0.0, 0.0, tr3)
    return 2.0 * G * dev + (w * S - S * w)


@wp.func
def volumetric_rate(grad_v: wp.mat22, K: float) -> float:
    """Trace of eq. 6: dp/dt = -K tr(eps_dot) (plane strain, eps_zz = 0)."""
    return -K * (grad_v[0, 0] + grad_v[1, 1])


@wp.func
def cauchy(p: float, S: wp.mat22) -> wp.mat22:
    """In-plane Cauchy stress sigma = -p I + S."""
    return S - wp.mat22(p, 0.0, 0.0, p)


@wp.func
def sigma4(p: float, S: wp.mat22) -> wp.vec4:
    """(sigma_xx, sigma_yy, sigma_xy, sigma_zz) of sigma = -p I + S in plane strain."""
    return wp.vec4(S[0, 0] - p, S[1, 1] - p, S[0, 1], -(S[0, 0] + S[1, 1]) - p)
