"""The second pair loop: rates of density, velocity and stress for every real particle.

One skeleton for every scheme: the per-pair physics is the scheme's flux ``@wp.func``
(`schemes.py`), inlined at kernel-build time through ``wp.static``. After the loop the
stress rates follow from grad U: eq. 30 (computed in the renormalisation pass) for plain,
delta and Riemann-p, or eq. 45 for Riemann-sigma. Eq. 45, sum_j 2 (U*_ij - U_i) (x) g_ij V_j
with g_ij = L_i grad W_ij, is evaluated as the renormalised grad U plus sum_j 2 (U*_ij - (U_i +
U_j)/2) (x) g_ij V_j: the same sum (the mean part is the renormalised gradient). Under the
quadratic fit g_ij is that fit's pair weight S_i^-1 (grad W_ij - w K_i q(d_ij)) (`own_weight`),
so the split still holds; with S_i^-1 grad W_ij instead (the weight without the K term) the
correction over-reads the free-face bending strain rate by 24 % at H/dx = 6 (docs/PHYSICS.md).
Under the consistent momentum option the continuity's central part is -rho_i tr(grad U_i), from
the same gradient as the strain.

This module evaluates its annotations where they stand (no ``from __future__ import annotations``):
the kernel's argument for the neighbours' gradient records has the scheme's own record type.

The loop walks the particle's neighbour list (`neighbours.py`), one thread per particle or, with
``lanes`` > 1, that many threads of a block sharing the list. The stepper calls the fused form, which
advances the particle with its rates (`integrate.advance_func`) instead of storing them.
"""

import functools
from typing import Any

import warp as wp

from .fields import Fields, PairParams, mat23
from .integrate import Advance, advance_func
from .model import FREE
from .neighbours import LoopBuild, flat, lane_sum, launch_pairs, pair_thread
from .renormalisation import own_weight
from .smoothing import smoothing_funcs
from .stress import deviatoric_rate, volumetric_rate


@functools.cache
def partial_sums(tensor: bool, divergence: bool):
    """``(pack, unpack, size)``: the rates pass's partial sums (D rho/Dt, DU/Dt and, where built, the
    gradient sum of U: eq. 45's face term and/or the pass's own grad U; and the own div U) as one
    float vector of ``size`` entries, reduced over a particle's lanes in one `lane_sum`."""
    size = 3 + 4 * int(tensor) + int(divergence)
    V = wp.types.vector(length=size, dtype=float)
    put2, get2 = flat((2,))
    put22, get22 = flat((2, 2))
    at = 3 + 4 * int(tensor)

    @wp.func
    def pack(acc_rho: float, acc: wp.vec2, face: wp.mat22, div: float):
        s = V()
        s[0] = acc_rho
        s = wp.static(put2)(s, 1, acc)
        if wp.static(tensor):
            s = wp.static(put22)(s, 3, face)
        if wp.static(divergence):
            s[wp.static(at)] = div
        return s

    @wp.func
    def unpack(s: Any):
        face = wp.mat22()
        div = float(0.0)
        if wp.static(tensor):
            face = wp.static(get22)(s, 3)
        if wp.static(divergence):
            div = s[wp.static(at)]
        return s[0], wp.static(get2)(s, 1), face, div

    return pack, unpack, size


@functools.cache
def rates_kernel(scheme, build: LoopBuild = LoopBuild(), fused: bool = False, own_gradient: bool = False,
                 dim: int = 2):
    """The rates pass, built as ``build`` says; ``fused`` advances the particle with its rates
    (`integrate.advance_func`) instead of storing them. ``own_gradient``: the pass sums the
    particle's renormalised grad U itself (eq. 30, with the L and K in the fields) instead of
    reading the renormalisation pass's, so that the fields' gradients may be those of an earlier
    state (`Solver`, ``midpoint_gradients = "step_start"``)."""
    _, F = smoothing_funcs(dim)
    advance = advance_func(scheme.stress_pressure)
    flux = scheme.flux(build.one_material)
    read = scheme.reader(build.one_material)
    faces = scheme.grad_v_from_faces
    consistent = scheme.consistent
    tensor = faces or own_gradient  # a grad U sum in the loop
    divergence = consistent and faces and own_gradient  # the central div U apart from eq. 45's sum
    weight = own_weight(scheme.gradient == "quadratic")
    lanes = build.lanes
    thread = pair_thread(build)
    total = lane_sum(build)
    pack, unpack, size = partial_sums(tensor, divergence)
    G = scheme.record.dtype

    @wp.kernel(**build.kernel_options())
    def rates(
        count: wp.array(dtype=wp.int32),
        index: wp.array2d(dtype=wp.int32),
        f: Fields,
        grads: wp.array(dtype=G),  # `Scratch.record`: what the flux reads of a neighbour's gradients
        prm: PairParams,
        kind: wp.array(dtype=wp.int32),
        body_force: wp.vec2,
        drho: wp.array(dtype=float),
        dv: wp.array(dtype=wp.vec2),
        dS: wp.array(dtype=wp.mat22),
        dp: wp.array(dtype=float),
        adv: Advance,
    ):
        a, b = wp.tid()
        t = wp.static(thread)(a, b, count)  # (i, lane, listed, real): a padding thread walks nothing
        i = t[0]
        # the struct's arrays unpacked once, outside the loop (`fields.particle_reader`: registers)
        rec = f.rec
        constants = f.constants
        materials = f.materials
        L = f.L
        K = f.K
        radius = prm.radius
        h = prm.h
        xi = rec[i].x
        own = wp.static(read)(i, rec, constants, materials, grads)
        Li = L[i]
        Ki = mat23()  # the quadratic fit's K_i, read only under that fit
        if wp.static(scheme.gradient == "quadratic"):
            Ki = K[i]
        # the partial sums, packed (`partial_sums`) and added to in place component by component: a sum
        # assigned inside the loop's branch costs a select per component and neighbour (item 18)
        sums = wp.static(pack)(0.0, wp.vec2(), wp.mat22(), 0.0)
        for k in range(t[1], t[2], wp.static(lanes)):
            j = wp.max(index[k, i], 0)  # a listed index, >= 0: max tells the compiler, which drops Warp's
            # negative-index wrap from every array read at j (docs/PERFORMANCE.md item 18)
            x_ji = rec[j].x - xi
            r = wp.length(x_ji)
            # within 2h; every listed point has mass (unused ghost slots are never listed: `neighbours.py`,
            # `Model`). Testing r^2, as the renormalisation pass does, would spare the skin's points a square
            # root but costs delta's pass a register (57: 32 warps per multiprocessor instead of 36)
            if r < radius:
                other = wp.static(read)(j, rec, constants, materials, grads)
                q = 1.0 / (r * other.rho)  # one reciprocal serves 1 / r and V_j = m_j / rho_j (item 20)
                Vj = constants[j].mass * r * q
                gW = -F(r, h) * x_ji
                fl = wp.static(flux)(own, other, x_ji, r, other.rho * q, gW, Vj, prm)
                face = wp.mat22()  # eq. 45's face term, plus the own grad U (eq. 30) under own_gradient
                div = float(0.0)  # the own div U, apart, where the consistent continuity needs it
                if wp.static(tensor):
                    # own body only (see renormalisation.py): a 0/1 factor rather than a branch, whose
                    # merge would cost a select per component (item 18)
                    Vg = Vj * float(other.material == own.material)
                    g = wp.static(weight)(Li, Ki, x_ji, r, gW, h)
                    du = wp.vec2()
                    if wp.static(faces):
                        du = 2.0 * fl.face_dv
                    if wp.static(own_gradient):
                        du += other.v - own.v
                    face = wp.outer(du, g * Vg)
                    if wp.static(divergence):
                        div = wp.dot(other.v - own.v, g) * Vg
                pair = wp.static(pack)(fl.drho, fl.acc, face, div)
                for c in range(wp.static(size)):
                    sums[c] += pair[c]
        if wp.static(lanes > 1):  # the lanes' partial sums, reduced together
            sums = wp.static(total)(sums, b)
        acc_rho, acc, face, div = wp.static(unpack)(sums)
        if t[3] == 0:
            return
        gv = face
        if wp.static(not own_gradient):
            gv += f.grad_v[i]
        if wp.static(consistent):
            if wp.static(not own_gradient):
                div = wp.trace(f.grad_v[i])
            elif wp.static(not faces):
                div = wp.trace(gv)
            acc_rho -= own.rho * div
        m = own.props
        if kind[i] == FREE:
            acc += body_force
        dS_i = deviatoric_rate(gv, own.S, m.shear)
        dp_i = volumetric_rate(gv, m.bulk)
        if wp.static(fused):
            advance(adv, i, acc_rho, acc, dS_i, dp_i)
        else:
            drho[i] = acc_rho
            dv[i] = acc
            dS[i] = dS_i
            dp[i] = dp_i

    return rates


def launch_rates(scheme, nb, fields: Fields, grads, prm: PairParams, kind, body_force, rates, n: int, device,
                 build: LoopBuild = LoopBuild(), adv=None, own_gradient: bool = False):
    """The rates pass over ``n`` real particles: into ``rates``, or, given ``adv`` (an `Advance`),
    straight into the advanced state (fused); ``grads``: `Scratch.record`; ``own_gradient``: see
    `rates_kernel`."""
    launch_pairs(rates_kernel(scheme, build, adv is not None, own_gradient), n,
                 [nb.count, nb.index, fields, grads, prm, kind, wp.vec2(*body_force), rates.drho, rates.dv, rates.dS, rates.dp,
                  adv if adv is not None else Advance()],
                 build, device)
