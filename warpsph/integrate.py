"""Explicit midpoint (RK2) time integration, second order:

    y* = y^n + dt/2 f(y^n),      y^{n+1} = y^n + dt f(y*).

``advance`` writes ``out = base + factor dt rates`` where the displacement rate is the
velocity of the evaluated state. PRESCRIBED particles move with their prescribed velocity.
The integrated variables are the displacement u and the density deviation e = rho/rho0 - 1
(see ``State``); x = x0 + u and rho = rho0 (1 + e) follow. The pressure follows the EOS
(eq. 13), p = c0^2 rho0 e, except for solids under a stress-pressure scheme
(Riemann-sigma), whose pressure is integrated from dp/dt.
The time step is read from a one-element device array so a captured CUDA graph can be
replayed with a new dt.
"""

from __future__ import annotations

import functools

import warp as wp

from .model import PRESCRIBED, MaterialProps


@functools.cache
def advance_kernel(stress_pressure: bool):
    @wp.kernel(module="unique")
    def advance(
        x0: wp.array(dtype=wp.vec2), u: wp.array(dtype=wp.vec2), v: wp.array(dtype=wp.vec2),
        e: wp.array(dtype=float), p: wp.array(dtype=float), S: wp.array(dtype=wp.mat22),
        v_eval: wp.array(dtype=wp.vec2),
        drho: wp.array(dtype=float), dv: wp.array(dtype=wp.vec2), dS: wp.array(dtype=wp.mat22),
        dp: wp.array(dtype=float),
        dt: wp.array(dtype=float), factor: float,
        kind: wp.array(dtype=wp.int32), v_prescribed: wp.array(dtype=wp.vec2),
        material: wp.array(dtype=wp.int32), materials: wp.array(dtype=MaterialProps),
        x_out: wp.array(dtype=wp.vec2), u_out: wp.array(dtype=wp.vec2), v_out: wp.array(dtype=wp.vec2),
        rho_out: wp.array(dtype=float), e_out: wp.array(dtype=float), p_out: wp.array(dtype=float), S_out: wp.array(dtype=wp.mat22),
    ):
        i = wp.tid()
        c = dt[0] * factor
        un = u[i]
        if kind[i] == PRESCRIBED:
            vp = v_prescribed[i]
            un = un + c * vp
            v_out[i] = vp
        else:
            un = un + c * v_eval[i]
            v_out[i] = v[i] + c * dv[i]
        u_out[i] = un
        x_out[i] = x0[i] + un
        m = materials[material[i]]
        en = e[i] + c * drho[i] / m.rho0
        e_out[i] = en
        rho_out[i] = m.rho0 * (1.0 + en)
        S_out[i] = S[i] + c * dS[i]
        if wp.static(stress_pressure) and m.fluid == 0:
            p_out[i] = p[i] + c * dp[i]
        else:
            p_out[i] = m.c0 * m.c0 * m.rho0 * en

    return advance


def launch_advance(scheme, model, base, v_eval, rates, dt, factor, out):
    wp.launch(advance_kernel(scheme.stress_pressure), dim=model.n_real,
              inputs=[model.x0, base.u, base.v, base.e, base.p, base.S, v_eval, rates.drho, rates.dv, rates.dS, rates.dp,
                      dt, float(factor), model.kind, model.v_prescribed, model.material, model.materials],
              outputs=[out.x, out.u, out.v, out.rho, out.e, out.p, out.S], device=model.device)
