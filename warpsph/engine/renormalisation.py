"""Renormalisation matrix (eq. 20) and renormalised gradients (eq. 19): the first pair loop.

For every real particle i the pass accumulates

    M_i = sum_j (x_j - x_i) (x) grad W_ij V_j         (L_i = M_i^-1, eq. 20)

and the raw gradient sums of the fields the scheme needs (density for the delta term;
pressure, velocity and stress for MUSCL slopes; velocity for eq. 30), then multiplies them
by L_i. M is symmetric because grad W is radial, so L g equals L^T g.

The renormalised gradient is the weighted least-squares fit of a linear field with weights
w_ij = -F(r_ij) V_j >= 0 (grad_i W_ij V_j = w_ij d_ij, d_ij = x_j - x_i): exact for linear
fields, but at a truncated support (free surface) the second-order Taylor terms do not
cancel and the gradient of a quadratic field is evaluated at the centroid of the support
rather than at the particle (one particle row inside a flat surface with h/dx = 1.5 sees the
strain of a bending beam 0.37 dx too close to the neutral axis). That O(h) error softens a
bending beam by tens of per cent (docs/PHYSICS.md).

``gradient = "quadratic"`` fits a quadratic instead: with q(d) = (dx^2, dx dy, dy^2)/h the
normal equations [[M, B], [B^T, Q]] [g; c] = [b1; b2] are reduced to the gradient by the
Schur complement,

    K = B Q^-1,   S = M - K B^T,   g = S^-1 (b1 - K b2),

so the pair weight of the gradient becomes S^-1 (grad W_ij - w_ij K q(d_ij)) V_j. On a
full, symmetric support B = 0, K = 0 and S = M: the interior stencil is unchanged. The pass
stores S^-1 in ``L`` and K in ``K``, which the consistent momentum sum
(`schemes/base.pair_weights`, `physics.momentum.consistent_stress_force`) needs.
Fitted this way: grad U (the strain rate) and, for Riemann-sigma, the stress gradients (its
MUSCL slopes: the stress of a bent beam is quadratic across and along it, sigma_xy = tau (1 -
4 eta^2/H^2), sigma_xx ~ x eta, and a linear-fit slope at a free face leaves a reconstructed
jump that eq. 45 turns into a strain rate; docs/PHYSICS.md). Measured on the beam, a
quadratic-fit density gradient in the delta term damps the beam (amplitude ratio 0.78 per
period at H/dx = 6) and quadratic MUSCL velocity slopes destabilise Riemann-p, so those keep
the linear fit (``grad_v_slope``).
Q is regularised by 1e-4 tr(Q) (the quadratic part then fades out smoothly where the
support is too sparse to fit it).

Guarded inverse: near free surfaces and corners the support is truncated and M loses rank.
M is inverted through its eigen-decomposition with eigenvalues clamped from below (0.25
for the linear fit, whose interior value is 1 and flat-surface value about 0.5; 0.02 for
the quadratic fit's Schur complement, whose flat-surface normal eigenvalue is 0.053 and
corner value 0.035 at h/dx = 1.5, the one-sided second-order stencil), so an isolated
particle gets a finite L.

Only neighbours of the same material enter the sums: a particle's gradients are those of its
own body. Across a fluid-structure interface the tangential velocity jumps (inviscid slip), and
a solid's strain rate built with the fluid's velocities would turn the slip into shear stress;
the bodies interact through the pair fluxes (the Riemann interface state) alone. For the same
reason the consistent momentum sum (which uses the gradient's pair weights) applies to pairs of
one material; pairs of two materials keep the paper's sums.
"""

from __future__ import annotations

import functools
from typing import Any

import warp as wp

from warpsph.engine.integrate import Drift, drift_func
from warpsph.engine.loops import LoopBuild, flat, flat_size, lane_sum, launch_pairs, pair_thread
from warpsph.physics.gradients import EIG_FLOOR, EIG_FLOOR_QUADRATIC, Q_REGULARISATION, guarded_inverse, quadratic_terms
from warpsph.physics.smoothing import smoothing_funcs
from warpsph.physics.stress import sigma4
from warpsph.sim.fields import Fields, mat23, mat42

mat43 = wp.types.matrix(shape=(4, 3), dtype=float)


@functools.cache
def partial_sums(need_rho: bool, need_p: bool, sigma_rows: tuple, quadratic: bool):
    """``(pack, unpack, zeros, size)``: the renormalisation pass's partial sums (M, grad U and the selected
    raw gradient sums; the quadratic fit's B, Q and second-order sums) as one float vector of
    ``size`` entries, reduced over a particle's lanes in one `lane_sum`. Sums the build leaves out
    take no room; unpack returns them as zeros. M (symmetric: grad W is radial) takes its upper
    triangle, the stress gradients the rows ``sigma_rows`` (`Scheme.sigma_rows`; none: no stress gradient)."""
    need_sigma = bool(sigma_rows)
    rows = sigma_rows or None
    parts = [("M", flat((2, 2), None, True), 3, True), ("gv", flat((2, 2)), 4, True),
             ("gr", flat((2,)), 2, need_rho), ("gp", flat((2,)), 2, need_p),
             ("gs", flat((4, 2), rows), flat_size((4, 2), rows), need_sigma),
             ("B", flat((2, 3)), 6, quadratic), ("Q", flat((3, 3), None, True), 6, quadratic),
             ("gv2", flat((2, 3)), 6, quadratic), ("gs2", flat((4, 3), rows), flat_size((4, 3), rows), quadratic and need_sigma)]
    at, size = {}, 0
    for name, _, entries, used in parts:
        at[name] = size
        size += entries if used else 0
    V = wp.types.vector(length=size, dtype=float)
    (putM, getM), (put22, get22), (put2, get2), _, (put42, get42), (put23, get23), (put33, get33), _, (put43, get43) = [
        io for _, io, _, _ in parts]

    @wp.func
    def optional_zeros():
        # zeros of the sums a build may leave out (gr, gp, gs, B, Q, gv2, gs2): the loop's starting values
        return wp.vec2(), wp.vec2(), mat42(), mat23(), wp.mat33(), mat23(), mat43()

    @wp.func
    def pack(M: wp.mat22, gv: wp.mat22, gr: wp.vec2, gp: wp.vec2, gs: mat42, B: mat23, Q: wp.mat33, gv2: mat23,
             gs2: mat43):
        s = V()
        s = wp.static(putM)(s, 0, M)
        s = wp.static(put22)(s, wp.static(at["gv"]), gv)
        if wp.static(need_rho):
            s = wp.static(put2)(s, wp.static(at["gr"]), gr)
        if wp.static(need_p):
            s = wp.static(put2)(s, wp.static(at["gp"]), gp)
        if wp.static(need_sigma):
            s = wp.static(put42)(s, wp.static(at["gs"]), gs)
        if wp.static(quadratic):
            s = wp.static(put23)(s, wp.static(at["B"]), B)
            s = wp.static(put33)(s, wp.static(at["Q"]), Q)
            s = wp.static(put23)(s, wp.static(at["gv2"]), gv2)
            if wp.static(need_sigma):
                s = wp.static(put43)(s, wp.static(at["gs2"]), gs2)
        return s

    @wp.func
    def unpack(s: Any):
        # the sums of s; the sums the build leaves out are zero
        gr, gp, gs, B, Q, gv2, gs2 = optional_zeros()
        if wp.static(need_rho):
            gr = wp.static(get2)(s, wp.static(at["gr"]))
        if wp.static(need_p):
            gp = wp.static(get2)(s, wp.static(at["gp"]))
        if wp.static(need_sigma):
            gs = wp.static(get42)(s, wp.static(at["gs"]))
        if wp.static(quadratic):
            B = wp.static(get23)(s, wp.static(at["B"]))
            Q = wp.static(get33)(s, wp.static(at["Q"]))
            gv2 = wp.static(get23)(s, wp.static(at["gv2"]))
            if wp.static(need_sigma):
                gs2 = wp.static(get43)(s, wp.static(at["gs2"]))
        return wp.static(getM)(s, 0), wp.static(get22)(s, wp.static(at["gv"])), gr, gp, gs, B, Q, gv2, gs2

    return pack, unpack, optional_zeros, size


@functools.cache
def gradient_kernel(need_rho: bool, need_p: bool, sigma_rows: tuple, quadratic: bool, build: LoopBuild = LoopBuild(),
                    dim: int = 2, drift: bool = False, stress_pressure: bool = False):
    """Kernel factory: L_i (and K_i), grad U (always) and the gradients selected at build time.

    ``build.lanes`` > 1 builds the cooperative form (`loops.launch_pairs`): that many threads
    of a block share one particle's list and their partial sums are reduced as tiles.

    With ``quadratic`` grad U (the strain rate, eq. 30) and the stress gradient (Riemann-sigma's
    MUSCL slopes) come from the quadratic fit; the density and pressure gradients (delta term,
    MUSCL slopes) and the velocity slopes keep the linear fit of eq. 19-20, with which the delta
    term vanishes for linear fields.

    ``drift``: the leapfrog's pass, which also drifts the particle with its grad U (`integrate.drift_func`,
    ``stress_pressure`` as the scheme's) into the state of the kernel's `Drift` argument.
    """
    _, F = smoothing_funcs(dim)
    lanes = build.lanes
    thread = pair_thread(build)
    total = lane_sum(build)
    pack, unpack, zeros, size = partial_sums(need_rho, need_p, sigma_rows, quadratic)
    need_sigma = bool(sigma_rows)
    move = drift_func(stress_pressure)

    @wp.kernel(**build.kernel_options())
    def renormalise(count: wp.array(dtype=wp.int32), index: wp.array2d(dtype=wp.int32), f: Fields, h: float,
                    radius: float, lf: Drift):
        a, b = wp.tid()
        t = wp.static(thread)(a, b, count)  # (i, lane, listed, real): a padding thread walks nothing
        i = t[0]
        # the struct's arrays unpacked once, outside the loop (`fields.particle_reader`: registers)
        rec = f.rec  # a neighbour's x, v, rho, p and S through one address (`model.Record`)
        constants = f.constants  # a neighbour's mass and material through one address (`model.Constants`)
        xi = rec[i].x
        vi = rec[i].v
        rho_i = rec[i].rho
        p_i = rec[i].p
        material_i = int(0)  # all one material under build.one_material: no read at i or j
        if wp.static(not build.one_material):
            material_i = constants[i].material
        radius2 = radius * radius
        # the partial sums, packed (`partial_sums`) and added to in place component by component: a sum
        # assigned inside the loop's branch costs a select per component and neighbour
        gr0, gp0, gs0, B0, Q0, gv20, gs20 = wp.static(zeros)()
        sums = wp.static(pack)(wp.mat22(), wp.mat22(), gr0, gp0, gs0, B0, Q0, gv20, gs20)
        si = sigma4(p_i, rec[i].S)
        for k in range(t[1], t[2], wp.static(lanes)):
            j = wp.max(index[k, i], 0)  # a listed index, >= 0: max tells the compiler, which drops Warp's
            # negative-index wrap (a test, a mask and an add) from every array read at j
            d = rec[j].x - xi
            r2 = wp.dot(d, d)
            # within 2h (on r^2: no square root for the skin's points) and of the own body; every listed
            # point has mass (unused ghost slots are not listed)
            inside = r2 < radius2
            if wp.static(not build.one_material):
                inside = inside and constants[j].material == material_i
            if inside:
                r = wp.sqrt(r2)
                w = -F(r, h) * (constants[j].mass / rec[j].rho)
                gW = w * d  # grad_i W_ij V_j
                dv = rec[j].v - vi
                gr, gp, gs, B, Q, gv2, gs2 = wp.static(zeros)()
                if wp.static(need_rho):
                    gr = (rec[j].rho - rho_i) * gW
                if wp.static(need_p):
                    gp = (rec[j].p - p_i) * gW
                dsig = wp.vec4()
                if wp.static(need_sigma):
                    dsig = sigma4(rec[j].p, rec[j].S) - si
                    gs = wp.outer(dsig, gW)
                if wp.static(quadratic):
                    q = quadratic_terms(d, h)
                    B = wp.outer(d, w * q)
                    Q = wp.outer(q, w * q)
                    gv2 = wp.outer(dv, w * q)
                    if wp.static(need_sigma):
                        gs2 = wp.outer(dsig, w * q)
                pair = wp.static(pack)(wp.outer(d, gW), wp.outer(dv, gW), gr, gp, gs, B, Q, gv2, gs2)
                for c in range(wp.static(size)):
                    sums[c] += pair[c]
        if wp.static(lanes > 1):  # the lanes' partial sums, reduced together
            sums = wp.static(total)(sums, b)
        M, gv, gr, gp, gs, B, Q, gv2, gs2 = wp.static(unpack)(sums)
        if t[3] == 0:
            return
        L_lin = guarded_inverse(M, EIG_FLOOR)
        Li = L_lin
        Kt = wp.transpose(mat23())
        if wp.static(quadratic):
            f.grad_v_slope[i] = gv * L_lin
            K = mat23()
            if f.materials[material_i].fluid == 0:  # a solid's fit; a fluid keeps the linear one (module docstring)
                reg = Q_REGULARISATION * wp.trace(Q) + 1.0e-30
                K = B * wp.inverse(Q + reg * wp.identity(n=3, dtype=float))
                Li = guarded_inverse(M - K * wp.transpose(B), EIG_FLOOR_QUADRATIC)
                Kt = wp.transpose(K)
                gv -= gv2 * Kt
            f.K[i] = K
        f.L[i] = Li
        gv = gv * Li
        f.grad_v[i] = gv
        if wp.static(need_rho):
            f.grad_rho[i] = L_lin * gr
        if wp.static(need_p):
            f.grad_p[i] = L_lin * gp
        if wp.static(need_sigma):
            f.grad_sigma[i] = gs * L_lin
            if wp.static(quadratic):
                f.grad_sigma[i] = (gs - gs2 * Kt) * Li
        if wp.static(drift):
            wp.static(move)(lf, i, gv, rho_i)

    return renormalise


def renormalise_kernel(scheme, build: LoopBuild = LoopBuild(), drift: bool = False):
    """The renormalisation pass ``scheme`` needs (``drift``: the leapfrog's, `gradient_kernel`)."""
    return gradient_kernel(scheme.need_grad_rho, scheme.need_grad_p, scheme.sigma_rows,
                           scheme.gradient == "quadratic", build, drift=drift, stress_pressure=drift and scheme.stress_pressure)


def launch_renormalise(scheme, nb, fields: Fields, h: float, n: int, device, build: LoopBuild = LoopBuild(),
                       drift: Drift | None = None):
    """The renormalisation pass over ``n`` real particles; given ``drift``, the leapfrog's (`gradient_kernel`)."""
    launch_pairs(renormalise_kernel(scheme, build, drift is not None), n,
                 [nb.count, nb.index, fields, h, nb.radius, drift if drift is not None else Drift()], build, device)
