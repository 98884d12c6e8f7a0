"""The second pair loop: rates of density, velocity and stress for every real particle.

One skeleton for every scheme: the per-pair physics is the scheme's flux ``@wp.func``
(`warpsph/schemes/`), inlined at kernel-build time through ``wp.static``. After the loop the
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

from warpsph.engine.integrate import Advance, Kick, advance_func, kick_func
from warpsph.engine.loops import LoopBuild, flat, flat_size, lane_sum, launch_pairs, pair_thread
from warpsph.physics.gradients import EIG_FLOOR, guarded_inverse, own_weight
from warpsph.physics.momentum import artificial_stress, artificial_stress_force
from warpsph.physics.smoothing import smoothing_funcs
from warpsph.physics.stress import cauchy, deviatoric_rate, sigma4, volumetric_rate
from warpsph.sim.fields import Fields, PairParams, mat23, mat42
from warpsph.sim.model import FREE


@functools.cache
def partial_sums(tensor: bool, divergence: bool, gradients: tuple = (), face_symmetric: bool = False,
                 sigma_rows: tuple = (0, 1, 2, 3)):
    """``(pack, unpack, size)``: the rates pass's partial sums (D rho/Dt, DU/Dt and, where built, the
    gradient sum of U: eq. 45's face term and/or the pass's own grad U; the own div U; and, for a pass
    that renormalises, the ``gradients`` it sums for the next step, of "M", "gv", "gr", "gp", "gs":
    M, grad U, grad rho, grad p and grad sigma unrenormalised) as one float vector of ``size``
    entries, reduced over a particle's lanes in one `lane_sum`. Sums the build leaves out take no
    room; unpack returns them as zeros. Symmetric sums take their upper triangle: M, and the face
    term where ``face_symmetric`` (`rates_kernel`); grad sigma the rows ``sigma_rows`` (`Scheme.sigma_rows`)."""
    parts = [("drho", None, 1, True), ("acc", flat((2,)), 2, True),
             ("face", flat((2, 2), None, face_symmetric), 3 if face_symmetric else 4, tensor),
             ("div", None, 1, divergence), ("M", flat((2, 2), None, True), 3, "M" in gradients),
             ("gv", flat((2, 2)), 4, "gv" in gradients), ("gr", flat((2,)), 2, "gr" in gradients),
             ("gp", flat((2,)), 2, "gp" in gradients),
             ("gs", flat((4, 2), sigma_rows), flat_size((4, 2), sigma_rows), "gs" in gradients)]
    at, size = {}, 0
    for name, _, entries, on in parts:
        at[name] = size
        size += entries if on else 0
    used = {name: on for name, _, _, on in parts}
    io = {name: put_get for name, put_get, _, _ in parts}
    V = wp.types.vector(length=size, dtype=float)
    put2, get2 = io["acc"]
    putF, getF = io["face"]
    putM, getM = io["M"]
    put22, get22 = io["gv"]
    put42, get42 = io["gs"]

    @wp.func
    def pack(acc_rho: float, acc: wp.vec2, face: wp.mat22, div: float, M: wp.mat22, gv: wp.mat22, gr: wp.vec2,
             gp: wp.vec2, gs: mat42):
        s = V()
        s[0] = acc_rho
        s = wp.static(put2)(s, 1, acc)
        if wp.static(tensor):
            s = wp.static(putF)(s, 3, face)
        if wp.static(divergence):
            s[wp.static(at["div"])] = div
        if wp.static(used["M"]):
            s = wp.static(putM)(s, wp.static(at["M"]), M)
        if wp.static(used["gv"]):
            s = wp.static(put22)(s, wp.static(at["gv"]), gv)
        if wp.static(used["gr"]):
            s = wp.static(put2)(s, wp.static(at["gr"]), gr)
        if wp.static(used["gp"]):
            s = wp.static(put2)(s, wp.static(at["gp"]), gp)
        if wp.static(used["gs"]):
            s = wp.static(put42)(s, wp.static(at["gs"]), gs)
        return s

    @wp.func
    def unpack(s: Any):
        face = wp.mat22()
        div = float(0.0)
        M = wp.mat22()
        gv = wp.mat22()
        gr = wp.vec2()
        gp = wp.vec2()
        gs = mat42()
        if wp.static(tensor):
            face = wp.static(getF)(s, 3)
        if wp.static(divergence):
            div = s[wp.static(at["div"])]
        if wp.static(used["M"]):
            M = wp.static(getM)(s, wp.static(at["M"]))
        if wp.static(used["gv"]):
            gv = wp.static(get22)(s, wp.static(at["gv"]))
        if wp.static(used["gr"]):
            gr = wp.static(get2)(s, wp.static(at["gr"]))
        if wp.static(used["gp"]):
            gp = wp.static(get2)(s, wp.static(at["gp"]))
        if wp.static(used["gs"]):
            gs = wp.static(get42)(s, wp.static(at["gs"]))
        return s[0], wp.static(get2)(s, 1), face, div, M, gv, gr, gp, gs

    return pack, unpack, size


def can_renormalise(scheme) -> bool:
    """Whether the rates pass can renormalise for ``scheme`` (``rates_kernel(..., renormalises=True)``): under
    the linear fit only, since the quadratic fit's K_i and B, Q sums enter the pair weight."""
    return scheme.gradient == "linear"


def renormalised_sums(scheme) -> tuple:
    """The sums a rates pass that renormalises (``rates_kernel(..., renormalises=True)``) takes besides the
    rates: M; grad U apart from eq. 45's face term, for a scheme with that term whose record holds the
    velocity slopes or whose consistent continuity takes div U alone; and the gradients the record holds."""
    names = scheme.record.names
    apart = scheme.grad_v_from_faces and ("grad_v_slope" in names or scheme.consistent)
    return (("M",) + (("gv",) if apart else ())
            + (("gr",) if "grad_rho" in names else ()) + (("gp",) if "grad_p" in names else ())
            + (("gs",) if "grad_sigma" in names else ()))


@functools.cache
def rates_kernel(scheme, build: LoopBuild = LoopBuild(), fused: bool = False, own_gradient: bool = False,
                 renormalises: bool = False, dim: int = 2, leapfrog: bool = False):
    """The rates pass, built as ``build`` says; ``fused`` advances the particle with its rates
    (`integrate.advance_func`) instead of storing them. ``own_gradient``: the pass sums the
    particle's renormalised grad U itself (eq. 30, with the L and K in the fields) instead of
    reading the renormalisation pass's, so that the fields' gradients may be those of an earlier
    state (`Solver`, ``midpoint_gradients = "step_start"``).

    ``renormalises`` (`Solver.single_pass`, and ``midpoint_gradients = "previous_step"``): the pass is the
    evaluation's only pair loop. It sums M (eq. 20) beside the rates and applies L_i = M_i^-1 after the loop to the own
    grad U (eq. 30) and eq. 45's face term, which are linear in the pair weight L_i grad W_ij; these
    are the state's own. The gradients the flux reads (the MUSCL slopes, delta's grad rho, of both
    sides) are those of ``f``'s record, written by the previous step's pass; the pass writes the
    state's own into ``out``'s record for the next step (the renormalisation pass's outputs that the
    record holds). Under the consistent momentum the pair weights of its sums are those of the record's L
    (both sides: the pair forces stay antisymmetric), the strain rate and the continuity's div U the
    state's own. The linear fit only: the quadratic fit's K_i and B, Q sums enter the pair weight.

    ``leapfrog`` (fused, `integrate.kick_func`): the leapfrog's rates pass, which kicks the particle with its
    momentum and applies the rates apart from the renormalisation pass's grad U (eq. 45's face term, the
    flux's continuity), the consistent momentum's only: the drift adds the rest (`integrate.py`)."""
    if renormalises and not can_renormalise(scheme):
        raise ValueError("a rates pass that renormalises takes the linear fit only")
    if leapfrog and (renormalises or own_gradient or not fused or not scheme.consistent):
        raise ValueError("the leapfrog's rates pass is fused and takes the consistent momentum, nothing else")
    W, F = smoothing_funcs(dim)
    stressed = scheme.artificial_stress
    advance = kick_func(scheme.stress_pressure) if leapfrog else advance_func(scheme.stress_pressure)
    Update = Kick if leapfrog else Advance
    flux = scheme.flux(build.one_material)
    read = scheme.reader(build.one_material)
    faces = scheme.grad_v_from_faces
    consistent = scheme.consistent
    own_sum = own_gradient or renormalises  # the loop sums the particle's own grad U
    tensor = faces or own_sum  # a grad U sum in the loop
    divergence = consistent and faces and own_gradient  # the central div U apart from eq. 45's sum
    weight = own_weight(scheme.gradient == "quadratic")
    gradients = renormalised_sums(scheme) if renormalises else ()
    writes = scheme.record.names if renormalises else ()
    # a pass that renormalises and sums the own grad U apart takes eq. 45's face term alone in ``face``:
    # 2 face_dv (x) grad W_ij V_j, symmetric (both along e_ij: the interface velocity is the 1D Riemann
    # problem's), three sums; the own grad U is added after the loop
    face_apart = "gv" in gradients
    lanes = build.lanes
    thread = pair_thread(build)
    total = lane_sum(build)
    pack, unpack, size = partial_sums(tensor, divergence, gradients, face_apart, scheme.sigma_rows)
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
        adv: Update,
        out: Fields,  # under renormalises: the arrays of the record the pass writes for the next step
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
        Li = wp.mat22()  # under renormalises: M_i^-1, after the loop (the loop sums the raw weights grad W_ij)
        if wp.static(not renormalises):
            Li = L[i]
        Ki = mat23()  # the quadratic fit's K_i, read only under that fit
        if wp.static(scheme.gradient == "quadratic"):
            Ki = K[i]
        si = wp.vec4()
        if wp.static("gs" in gradients):
            si = sigma4(own.p, own.S)
        R_i = wp.mat22()
        if wp.static(stressed):
            R_i = prm.stress_eps * artificial_stress(cauchy(own.p, own.S))
        # the partial sums, packed (`partial_sums`) and added to in place component by component: a sum
        # assigned inside the loop's branch costs a select per component and neighbour
        sums = wp.static(pack)(0.0, wp.vec2(), wp.mat22(), 0.0, wp.mat22(), wp.mat22(), wp.vec2(), wp.vec2(), mat42())
        for k in range(t[1], t[2], wp.static(lanes)):
            j = wp.max(index[k, i], 0)  # a listed index, >= 0: max tells the compiler, which drops Warp's
            # negative-index wrap (a test, a mask and an add) from every array read at j
            x_ji = rec[j].x - xi
            r = wp.length(x_ji)
            # within 2h; every listed point has mass (unused ghost slots are never listed: `neighbours.py`,
            # `Model`). Testing r^2, as the renormalisation pass does, would spare the skin's points a square
            # root but costs delta's pass a register (57: 32 warps per multiprocessor instead of 36)
            if r < radius:
                other = wp.static(read)(j, rec, constants, materials, grads)
                q = 1.0 / (r * other.rho)  # one reciprocal serves 1 / r and V_j = m_j / rho_j
                Vj = constants[j].mass * r * q
                gW = -F(r, h) * x_ji
                fl = wp.static(flux)(own, other, x_ji, r, other.rho * q, gW, Vj, prm)
                if wp.static(stressed):  # within one solid
                    if own.props.fluid == 0 and other.material == own.material:
                        R_j = prm.stress_eps * artificial_stress(cauchy(other.p, other.S))
                        fl.acc += artificial_stress_force(R_i, R_j, W(r, h) * prm.inv_w_dx, own.rho, gW, Vj)
                face = wp.mat22()  # eq. 45's face term, plus the own grad U (eq. 30) under own_gradient
                div = float(0.0)  # the own div U, apart, where the consistent continuity needs it
                Mp = wp.mat22()  # the renormalising pass's sums (as in engine/renormalisation.py)
                gvp = wp.mat22()
                grp = wp.vec2()
                gpp = wp.vec2()
                gsp = mat42()
                if wp.static(tensor):
                    # own body only (engine/renormalisation.py's module docstring): a 0/1 factor rather than a
                    # branch, whose merge would cost a select per component
                    Vg = Vj * float(other.material == own.material)
                    g = gW
                    if wp.static(not renormalises):
                        g = wp.static(weight)(Li, Ki, x_ji, r, gW, h)
                    gV = g * Vg
                    du = wp.vec2()
                    if wp.static(faces):
                        du = 2.0 * fl.face_dv
                    if wp.static(own_sum and not face_apart):
                        du += other.v - own.v
                    face = wp.outer(du, gV)
                    if wp.static(divergence):
                        div = wp.dot(other.v - own.v, g) * Vg
                    if wp.static(renormalises):
                        Mp = wp.outer(x_ji, gV)
                    if wp.static("gv" in gradients):
                        gvp = wp.outer(other.v - own.v, gV)
                    if wp.static("gr" in gradients):
                        grp = (other.rho - own.rho) * gV
                    if wp.static("gp" in gradients):
                        gpp = (other.p - own.p) * gV
                    if wp.static("gs" in gradients):
                        gsp = wp.outer(sigma4(other.p, other.S) - si, gV)
                pair = wp.static(pack)(fl.drho, fl.acc, face, div, Mp, gvp, grp, gpp, gsp)
                for c in range(wp.static(size)):
                    sums[c] += pair[c]
        if wp.static(lanes > 1):  # the lanes' partial sums, reduced together
            sums = wp.static(total)(sums, b)
        acc_rho, acc, face, div, M, gv_own, gr, gp, gs = wp.static(unpack)(sums)
        if t[3] == 0:
            return
        gv = face
        if wp.static(face_apart):
            gv = face + gv_own
        if wp.static(renormalises):
            Li = guarded_inverse(M, EIG_FLOOR)
            gv = gv * Li  # sum_j a_ij (x) L_i grad W_ij V_j = (sum_j a_ij (x) grad W_ij V_j) L_i (L_i symmetric)
            if wp.static("L" in writes):
                out.L[i] = Li
            if wp.static("grad_v_slope" in writes):
                if wp.static("gv" in gradients):
                    out.grad_v_slope[i] = gv_own * Li
                else:
                    out.grad_v_slope[i] = gv
            if wp.static("grad_rho" in writes):
                out.grad_rho[i] = Li * gr
            if wp.static("grad_p" in writes):
                out.grad_p[i] = Li * gp
            if wp.static("grad_sigma" in writes):
                out.grad_sigma[i] = gs * Li
        if wp.static(not own_sum and not leapfrog):
            gv += f.grad_v[i]
        if wp.static(consistent and not leapfrog):
            if wp.static(renormalises and faces):
                div = wp.trace(gv_own * Li)
            elif wp.static(not own_sum):
                div = wp.trace(f.grad_v[i])
            elif wp.static(not faces):
                div = wp.trace(gv)
            acc_rho -= own.rho * div
        m = own.props
        if kind[i] == FREE:
            acc += body_force
        dS_i = deviatoric_rate(gv, own.S, m.shear)
        dp_i = volumetric_rate(gv, m.bulk)
        if wp.static(leapfrog and lanes > 1):
            if t[1] != 0:  # one lane updates: the kick reads and writes the half-step velocity in place
                return
        if wp.static(fused):
            advance(adv, i, acc_rho, acc, dS_i, dp_i)
        else:
            drho[i] = acc_rho
            dv[i] = acc
            dS[i] = dS_i
            dp[i] = dp_i

    return rates


def launch_rates(scheme, nb, fields: Fields, grads, prm: PairParams, kind, body_force, rates, n: int, device,
                 build: LoopBuild = LoopBuild(), adv=None, own_gradient: bool = False, out=None, leapfrog: bool = False):
    """The rates pass over ``n`` real particles: into ``rates``, or, given ``adv`` (an `Advance`),
    straight into the advanced state (fused; ``leapfrog``: ``adv`` is a `Kick`); ``grads``: `Scratch.record`; ``own_gradient``: see
    `rates_kernel`; ``out`` (the `Fields` of another `Scratch`): the pass renormalises and writes the
    next step's gradients there (`rates_kernel`, ``renormalises``)."""
    launch_pairs(rates_kernel(scheme, build, adv is not None, own_gradient, out is not None, leapfrog=leapfrog), n,
                 [nb.count, nb.index, fields, grads, prm, kind, wp.vec2(*body_force), rates.drho, rates.dv, rates.dS, rates.dp,
                  adv if adv is not None else Advance(), out if out is not None else Fields()],
                 build, device)
