"""Explicit midpoint (RK2) time integration, second order:

    y* = y^n + dt/2 f(y^n),      y^{n+1} = y^n + dt f(y*).

The extrapolated midpoint (``Solver(..., integrator="extrapolated")``) evaluates the rates once a
step: it predicts the midpoint from the last two states of one time step dt,

    y* = y^n + (y^n - y^{n-1}) / 2,      y^{n+1} = y^n + dt f(y*),

Since y^n - y^{n-1} = dt f(y*_{n-1}) = dt y'(t_n) + O(dt^2), y* is the midpoint to O(dt^2) and the
step second order; on a linear f it is Adams-Bashforth 2. The advance that writes y^{n+1} also writes
the next step's midpoint y^{n+1} + (y^{n+1} - y^n) / 2 (``Advance.next_midpoint``) from the step's
increments it holds, so the step needs no launch of its own for it.

``advance`` writes ``out = base + factor dt rates`` where the displacement rate is the
velocity of the evaluated state. PRESCRIBED particles move with their prescribed velocity.
The integrated variables are the displacement u and the density deviation e = rho/rho0 - 1
(see ``State``); x = x0 + u and rho = rho0 (1 + e) follow. The pressure follows the EOS
(eq. 13), p = c0^2 rho0 e, except for solids under a stress-pressure scheme
(Riemann-sigma), whose pressure is integrated from dp/dt.
The time step is read from a one-element device array so a captured CUDA graph can be
replayed with a new dt. The update of one particle is a ``@wp.func`` (`advance_func`): the
stepper calls it from the end of the rates pass (`rates.py`, fused: the rates never
reach memory); the kernel here applies it to stored rates.

The leapfrog (``Solver(..., integrator="leapfrog")``) is kick-drift-kick velocity Verlet with the
stress, the density and the integrated pressure drifted beside the positions: with A the rates of
those from the velocity gradient (the strain rate, the continuity's -rho div U) and B the momentum,

    v^{n+1/2} = v^n + dt/2 B(x^n, S^n),   (x, S, rho)^{n+1} = (x, S, rho)^n + dt A(x^{n+1}, v^{n+1/2}),
    v^{n+1} = v^{n+1/2} + dt/2 B(x^{n+1}, S^{n+1}).

Its two half kicks between two drifts are one kick of dt with the rates of one evaluation, and A is
the renormalisation pass's own grad U: a step is one rates pass (B; `Kick`, fused into it) and one
renormalisation pass (A; `Drift`, fused into it), the two pair loops of one evaluation. On the
linear elastic part (v' = div sigma, sigma' = C : grad v) it is the staggered leapfrog of
elastodynamics: second order, time reversible, stable for omega dt < 2 with no amplitude error,
where the midpoint and the extrapolated midpoint grow or damp every mode. What the rates pass takes
apart from A (the Riemann interface terms of the strain rate and of the continuity, delta's density
diffusion, the continuity of pairs of two materials) it applies with the kick, from the step's start,
and the gradients the flux reads (MUSCL slopes, delta's grad rho) are those of the renormalisation
pass, half a step behind: first order in dt in terms that vanish with dx. (Adams-Bashforth 2 for the
terms apart from A changed no error by more than 10 % and halved riemann_sigma's stable Courant number.) The geometry of A is that of x^{n+1} (the list and
L of the next rates pass) rather than x^{n+1/2}: first order in dt in the geometric nonlinearity only.
The state a step leaves holds x, S, rho and p at t^{n+1} and the half-step v^{n+1/2} in ``v``, which the
dissipative terms of the next rates pass (the Riemann interface states, delta's artificial viscosity)
read: half a step behind, first order in them, but stable to twice the damping of the second-order
estimate v^n + dt B^n (explicit damping gamma: gamma dt < 2 against < 1). On the beam with the
estimate, riemann_sigma+test1 [quadratic, consistent] blew up at CFL 0.35 (H/dx = 6); with v^{n+1/2}
it runs at 0.4 there, and its period at CFL 0.3 (+1.59 % on the FEM period) is the estimate's at 0.2
(+1.57 %). ``Solver.advance`` starts from the
synchronised v^n a state holds and ends with a rates pass that synchronises it (``Kick.sync``).

The advance also does the neighbour list's skin test on the state it writes (`neighbours.py`).
At the end of a step it sets the list's rebuild flag when a particle's displacement since the
build plus the half step dt/2 |U| it will move to the next midpoint reaches half the skin, so
the next step's evaluations need no check launch of their own. The advance to a midpoint tests
nothing: the step's start decided for both of its evaluations. An advance that writes the next
extrapolated midpoint tests the skin there, where the next step's one evaluation is.
"""

from __future__ import annotations

import functools

import warp as wp

from warpsph.engine.neighbours import flag_if_due
from warpsph.physics.stress import deviatoric_rate, volumetric_rate
from warpsph.sim.model import PRESCRIBED, MaterialProps


@wp.struct
class Written:
    """The fields an advance writes of one `State` (x and rho derived from u and e)."""

    x: wp.array(dtype=wp.vec2)
    u: wp.array(dtype=wp.vec2)
    v: wp.array(dtype=wp.vec2)
    rho: wp.array(dtype=float)
    e: wp.array(dtype=float)
    p: wp.array(dtype=float)
    S: wp.array(dtype=wp.mat22)


def written(state) -> Written:
    w = Written()
    w.x, w.u, w.v, w.rho, w.e, w.p, w.S = state.x, state.u, state.v, state.rho, state.e, state.p, state.S
    return w


@wp.struct
class Advance:
    """One integration launch: ``out = base + factor dt rates``, the displacement rate being
    ``v_eval`` (the velocity of the evaluated state)."""

    x0: wp.array(dtype=wp.vec2)
    u: wp.array(dtype=wp.vec2)
    v: wp.array(dtype=wp.vec2)
    e: wp.array(dtype=float)
    p: wp.array(dtype=float)
    S: wp.array(dtype=wp.mat22)
    v_eval: wp.array(dtype=wp.vec2)
    dt: wp.array(dtype=float)
    factor: float
    kind: wp.array(dtype=wp.int32)
    v_prescribed: wp.array(dtype=wp.vec2)
    material: wp.array(dtype=wp.int32)
    materials: wp.array(dtype=MaterialProps)
    out: Written
    x_ref: wp.array(dtype=wp.vec2)  #: positions at the neighbour list's last build [m]
    limit: float  #: the skin test's threshold, skin / 2 (`neighbours.flag_if_due`); infinite at a midpoint [m]
    flag: wp.array(dtype=wp.int32)  #: the list's rebuild flag
    #: 1: also write the next step's extrapolated midpoint out + (out - base) / 2 into ``next`` (x and rho
    #: derived, p as in ``out``) and test the skin there; 0: test it at ``out`` (module docstring)
    next_midpoint: int
    next: Written


def make_advance(model, base, v_eval, dt, factor, out, nb, end_of_step: bool, next_midpoint=None) -> Advance:
    """The launch ``out = base + factor dt rates``; ``nb``: the neighbour list it tests. ``end_of_step``:
    ``out`` starts the next step, whose rebuild the test decides; else ``out`` is a midpoint (no test).
    ``next_midpoint``: a `State` to take the next step's extrapolated midpoint (the skin is then tested
    there)."""
    a = Advance()
    a.x0, a.u, a.v, a.e, a.p, a.S = model.x0, base.u, base.v, base.e, base.p, base.S
    a.v_eval, a.dt, a.factor = v_eval, dt, float(factor)
    a.kind, a.v_prescribed, a.material, a.materials = model.kind, model.v_prescribed, model.material, model.materials
    a.out = written(out)
    a.x_ref, a.flag = nb.x_ref, nb.flag
    a.limit = nb.limit if end_of_step else float("inf")
    a.next_midpoint = int(next_midpoint is not None)
    a.next = written(out if next_midpoint is None else next_midpoint)  # not written when next_midpoint is 0
    return a


@functools.cache
def advance_func(stress_pressure: bool):
    """``advance(a, i, drho, dv, dS, dp)``: particle i of the launch ``a`` with its rates."""

    @wp.func
    def advance(a: Advance, i: int, drho: float, dv: wp.vec2, dS: wp.mat22, dp: float):
        c = a.dt[0] * a.factor
        vn = wp.vec2()
        du = wp.vec2()  # the step's displacement and velocity change
        dvn = wp.vec2()
        if a.kind[i] == PRESCRIBED:
            vn = a.v_prescribed[i]
            du = c * vn
        else:
            du = c * a.v_eval[i]
            dvn = c * dv
            vn = a.v[i] + dvn
        un = a.u[i] + du
        a.out.v[i] = vn
        a.out.u[i] = un
        xn = a.x0[i] + un
        a.out.x[i] = xn
        m = a.materials[a.material[i]]
        de = c * drho / m.rho0
        en = a.e[i] + de
        a.out.e[i] = en
        a.out.rho[i] = m.rho0 * (1.0 + en)
        Sn = a.S[i] + c * dS
        a.out.S[i] = Sn
        integrated = wp.static(stress_pressure) and m.fluid == 0  # p from dp/dt, else from the EOS
        pn = m.c0 * m.c0 * m.rho0 * en
        if integrated:
            pn = a.p[i] + c * dp
        a.out.p[i] = pn
        if a.next_midpoint == 1:  # the extrapolated integrator: out + (out - base) / 2, the skin test there
            u2 = un + 0.5 * du
            x2 = a.x0[i] + u2
            a.next.u[i] = u2
            a.next.x[i] = x2
            a.next.v[i] = vn + 0.5 * dvn
            e2 = en + 0.5 * de
            a.next.e[i] = e2
            a.next.rho[i] = m.rho0 * (1.0 + e2)
            a.next.S[i] = Sn + 0.5 * (c * dS)
            if integrated:
                a.next.p[i] = pn + 0.5 * (c * dp)
            else:
                a.next.p[i] = m.c0 * m.c0 * m.rho0 * e2
            flag_if_due(x2, a.x_ref[i], wp.vec2(), 0.0, a.limit, a.flag, 0)
        else:
            flag_if_due(xn, a.x_ref[i], vn, a.dt[0], a.limit, a.flag, 0)

    return advance


@functools.cache
def advance_kernel(stress_pressure: bool):
    step = advance_func(stress_pressure)

    @wp.kernel(module="unique", module_options={"enable_backward": False})
    def advance(a: Advance, drho: wp.array(dtype=float), dv: wp.array(dtype=wp.vec2), dS: wp.array(dtype=wp.mat22),
                dp: wp.array(dtype=float)):
        i = wp.tid()
        step(a, i, drho[i], dv[i], dS[i], dp[i])

    return advance


def launch_advance(scheme, model, adv: Advance, rates):
    """Advance every real particle with the stored ``rates`` (the unfused form, `Solver.evaluate`)."""
    wp.launch(advance_kernel(scheme.stress_pressure), dim=model.n_real,
              inputs=[adv, rates.drho, rates.dv, rates.dS, rates.dp], device=model.device)


@wp.struct
class Kick:
    """The leapfrog's update in the rates pass of ``state`` (module docstring): the kick of the velocity, the
    drift of the positions and the rates apart from A, into ``mid``; the half-step velocity also into ``half``."""

    x0: wp.array(dtype=wp.vec2)
    u: wp.array(dtype=wp.vec2)  #: the state's own fields (the step's start)
    e: wp.array(dtype=float)
    p: wp.array(dtype=float)
    S: wp.array(dtype=wp.mat22)
    #: the velocity the kick starts from: the half-step v^{n-1/2} (``mid.v``), or the synchronised v^n a state
    #: holds at an ``advance`` call's first step (``first`` = 1)
    v_half: wp.array(dtype=wp.vec2)
    first: int
    sync: int  #: 1: the half kick to v^n only, into ``mid.v`` (the end of an ``advance`` call)
    dt: wp.array(dtype=float)
    kind: wp.array(dtype=wp.int32)
    v_prescribed: wp.array(dtype=wp.vec2)
    material: wp.array(dtype=wp.int32)
    materials: wp.array(dtype=MaterialProps)
    mid: Written  #: x, u and the half-step v at the step's end; rho, e, p and S with the rates apart from A
    half: wp.array(dtype=wp.vec2)  #: the step's out state's v: the half-step velocity too (module docstring)
    x_ref: wp.array(dtype=wp.vec2)
    limit: float
    flag: wp.array(dtype=wp.int32)


def make_kick(model, state, v_half, first: bool, sync: bool, dt, mid, half, nb) -> Kick:
    k = Kick()
    k.x0, k.u, k.e, k.p, k.S = model.x0, state.u, state.e, state.p, state.S
    k.v_half, k.first, k.sync, k.dt = v_half, int(first), int(sync), dt
    k.kind, k.v_prescribed, k.material, k.materials = model.kind, model.v_prescribed, model.material, model.materials
    k.mid, k.half = written(mid), half
    k.x_ref, k.limit, k.flag = nb.x_ref, nb.limit, nb.flag
    return k


@functools.cache
def kick_func(stress_pressure: bool):
    """``kick(k, i, drho, dv, dS, dp)``: particle i of the leapfrog's rates pass ``k`` with the momentum ``dv``
    and the rates apart from A (``drho``, ``dS``, ``dp``)."""

    @wp.func
    def kick(k: Kick, i: int, drho: float, dv: wp.vec2, dS: wp.mat22, dp: float):
        dt = k.dt[0]
        vs = k.v_half[i]  # the synchronised v^n
        if k.first == 0:
            vs += (0.5 * dt) * dv
        vh = vs + (0.5 * dt) * dv
        if k.kind[i] == PRESCRIBED:
            vs = k.v_prescribed[i]
            vh = vs
        if k.sync == 1:
            k.mid.v[i] = vs
            return
        un = k.u[i] + dt * vh
        xn = k.x0[i] + un
        k.mid.u[i] = un
        k.mid.x[i] = xn
        k.mid.v[i] = vh
        k.half[i] = vh
        m = k.materials[k.material[i]]
        en = k.e[i] + dt * drho / m.rho0
        k.mid.e[i] = en
        k.mid.rho[i] = m.rho0 * (1.0 + en)
        k.mid.S[i] = k.S[i] + dt * dS
        pn = m.c0 * m.c0 * m.rho0 * en
        if wp.static(stress_pressure) and m.fluid == 0:
            pn = k.p[i] + dt * dp
        k.mid.p[i] = pn
        flag_if_due(xn, k.x_ref[i], wp.vec2(), 0.0, k.limit, k.flag, 0)  # both passes of the next step are at xn

    return kick


@wp.struct
class Drift:
    """The leapfrog's update in the renormalisation pass of ``mid`` (module docstring): rho, e, p and S drifted
    with A from the half-step velocity, x and u copied, into ``out`` (whose v the kick wrote)."""

    u: wp.array(dtype=wp.vec2)  #: ``mid``'s fields
    x: wp.array(dtype=wp.vec2)
    e: wp.array(dtype=float)
    p: wp.array(dtype=float)
    S: wp.array(dtype=wp.mat22)
    dt: wp.array(dtype=float)
    material: wp.array(dtype=wp.int32)
    materials: wp.array(dtype=MaterialProps)
    out: Written
    active: int  #: 0: no drift (a plain renormalisation pass)


def make_drift(model, mid, dt, out) -> Drift:
    d = Drift()
    d.u, d.x, d.e, d.p, d.S, d.dt = mid.u, mid.x, mid.e, mid.p, mid.S, dt
    d.material, d.materials = model.material, model.materials
    d.out, d.active = written(out), 1
    return d


@functools.cache
def drift_func(stress_pressure: bool):
    """``drift(d, i, grad_v, rho)``: particle i of the leapfrog's renormalisation pass ``d`` with its renormalised
    grad U of the half-step velocity and its density."""

    @wp.func
    def drift(d: Drift, i: int, grad_v: wp.mat22, rho: float):
        dt = d.dt[0]
        m = d.materials[d.material[i]]
        d.out.u[i] = d.u[i]
        d.out.x[i] = d.x[i]
        en = d.e[i] - dt * rho * (grad_v[0, 0] + grad_v[1, 1]) / m.rho0
        d.out.e[i] = en
        d.out.rho[i] = m.rho0 * (1.0 + en)
        S = d.S[i]
        d.out.S[i] = S + dt * deviatoric_rate(grad_v, S, m.shear)
        pn = m.c0 * m.c0 * m.rho0 * en
        if wp.static(stress_pressure) and m.fluid == 0:
            pn = d.p[i] + dt * volumetric_rate(grad_v, m.bulk)
        d.out.p[i] = pn

    return drift
