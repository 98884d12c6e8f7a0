"""Renormalisation matrix (eq. 20) and renormalised gradients (eq. 19): the first pair loop.

For every real particle i the pass accumulates

    M_i = sum_j (x_j - x_i) (x) grad W_ij V_j         (L_i = M_i^-1, eq. 20)

and the raw gradient sums of the fields the scheme needs (density for the delta term;
pressure, velocity and stress for MUSCL slopes; velocity for eq. 30), then multiplies them
by L_i. M is symmetric because grad W is radial, so L g equals L^T g.

Guarded inverse: near free surfaces and corners the support is truncated and M loses rank.
M is inverted through its eigen-decomposition with eigenvalues clamped from below at
``EIG_FLOOR`` (0.25; the interior value is 1, a flat free surface gives about 0.5 in the
normal direction), so the correction never amplifies a gradient by more than 4 and an
isolated particle gets a finite L.

Only neighbours of the same material enter the sums: a particle's gradients are those of its
own body. Across a fluid-structure interface the tangential velocity jumps (inviscid slip), and
a solid's strain rate built with the fluid's velocities would turn the slip into shear stress;
the bodies interact through the pair fluxes (the Riemann interface state) alone.
"""

from __future__ import annotations

import functools

import warp as wp

from .fields import Fields, mat42
from .smoothing import smoothing_funcs
from .stress import sigma4

EIG_FLOOR = 0.25


@wp.func
def guarded_inverse(M: wp.mat22) -> wp.mat22:
    a = M[0, 0]
    b = 0.5 * (M[0, 1] + M[1, 0])
    d = M[1, 1]
    mean = 0.5 * (a + d)
    rad = wp.sqrt(0.25 * (a - d) * (a - d) + b * b)
    l1 = mean + rad
    l2 = mean - rad
    if l2 >= EIG_FLOOR:
        det = a * d - b * b
        return wp.mat22(d / det, -b / det, -b / det, a / det)
    q = wp.vec2(1.0, 0.0)  # eigenvector of l1
    if rad > 1.0e-6 * wp.abs(mean):
        if a >= d:
            q = wp.normalize(wp.vec2(l1 - d, b))
        else:
            q = wp.normalize(wp.vec2(b, l1 - a))
    r = wp.vec2(-q[1], q[0])
    return (1.0 / wp.max(l1, EIG_FLOOR)) * wp.outer(q, q) + (1.0 / wp.max(l2, EIG_FLOOR)) * wp.outer(r, r)


@functools.cache
def gradient_kernel(need_rho: bool, need_p: bool, need_sigma: bool, dim: int = 2):
    """Kernel factory: L_i, grad U (always) and the gradients selected at build time."""
    _, F = smoothing_funcs(dim)

    @wp.kernel(module="unique")
    def renormalise(grid: wp.uint64, f: Fields, h: float, radius: float):
        i = wp.tid()
        xi = f.x[i]
        vi = f.v[i]
        M = wp.mat22()
        gv = wp.mat22()
        gr = wp.vec2()
        gp = wp.vec2()
        gs = mat42()
        si = sigma4(f.p[i], f.S[i])
        for j in wp.hash_grid_query(grid, wp.vec3(xi[0], xi[1], 0.0), radius):
            xij = xi - f.x[j]
            r = wp.length(xij)
            if j != i and r < radius and f.mass[j] > 0.0 and f.material[j] == f.material[i]:
                gW = F(r, h) * (f.mass[j] / f.rho[j]) * xij  # grad_i W_ij V_j
                M += wp.outer(-xij, gW)
                gv += wp.outer(f.v[j] - vi, gW)
                if wp.static(need_rho):
                    gr += (f.rho[j] - f.rho[i]) * gW
                if wp.static(need_p):
                    gp += (f.p[j] - f.p[i]) * gW
                if wp.static(need_sigma):
                    gs += wp.outer(sigma4(f.p[j], f.S[j]) - si, gW)
        Li = guarded_inverse(M)
        f.L[i] = Li
        f.grad_v[i] = gv * Li
        if wp.static(need_rho):
            f.grad_rho[i] = Li * gr
        if wp.static(need_p):
            f.grad_p[i] = Li * gp
        if wp.static(need_sigma):
            f.grad_sigma[i] = gs * Li

    return renormalise


def launch_renormalise(scheme, grid, fields: Fields, h: float, radius: float, n: int, device):
    k = gradient_kernel(scheme.need_grad_rho, scheme.need_grad_p, scheme.need_grad_sigma)
    wp.launch(k, dim=n, inputs=[grid.id, fields, h, radius], device=device)
