"""``midpoint_gradients = "step_start"``: the midpoint evaluation reuses the step start's
renormalisation (L, K and the neighbour-side gradients) and its rates pass sums the particle's own
grad U itself (`rates.rates_kernel`, ``own_gradient``)."""

import numpy as np
import pytest
import warp as wp

from helpers import STEEL, block_model, lattice
from warpsph.engine.rates import launch_rates
from warpsph.engine.renormalisation import launch_renormalise
from warpsph.sim.model import FREE, Material, Model, Wall
from warpsph.schemes import get_scheme
from warpsph.solver import Solver

pytestmark = pytest.mark.slow  # every test here runs a scene or a tool end to end

# every path of the own-gradient sum: eq. 30 alone (delta, riemann_p), with eq. 45's face term
# (riemann_sigma), the quadratic fit's weights, and the consistent continuity's div U
VARIANTS = [("delta", "none", "linear", "paper"), ("delta", "none", "quadratic", "consistent"),
            ("riemann_p", "pu", "linear", "consistent"), ("riemann_sigma", "test1", "linear", "paper"),
            ("riemann_sigma", "test2", "quadratic", "consistent")]


def _body(device, wall: bool = True, seed=3):
    rng = np.random.default_rng(seed)
    dx = 0.01
    x = lattice(12, 9, dx) + rng.uniform(-0.1, 0.1, (108, 2)) * dx
    walls = [Wall(point=(0.0, 0.0), normal=(0.0, 1.0), no_slip=True)] if wall else []
    model = block_model(x, dx, device, walls=walls, ghost_capacity=12 * 4 if wall else 0)
    state = model.state(v=rng.normal(size=x.shape), rho=STEEL.density * (1 + 1e-3 * rng.normal(size=len(x))))
    S = rng.normal(scale=1e7, size=(len(x), 2, 2))
    state.S.assign((0.5 * (S + S.transpose(0, 2, 1))).astype(np.float32))
    return model, state


def _own_gradient_rates(solver, state):
    """The rates pass with ``own_gradient`` on ``state``, with the gradients the fields hold."""
    m, r = solver.model, solver.rates
    solver.ghosts.fill(state, solver.scheme)
    launch_rates(solver.scheme, solver.neighbours, solver.fields(state), solver.scratch.record, solver.prm, m.kind,
                 m.body_force, r, m.n_real, m.device, solver.build, own_gradient=True)
    return [a.numpy()[: m.n_real] for a in (r.drho, r.dv, r.dS, r.dp)]


@pytest.mark.parametrize("variant", VARIANTS, ids=["+".join(v) for v in VARIANTS])
def test_own_gradient_equals_the_renormalisation_pass(device, variant):
    """With the gradients of the same state, the rates pass that sums grad U itself gives the rates
    of the one that reads the renormalisation pass's grad U (an independent sum), to round-off, a
    no-slip ghost wall included; with the gradients of another state the pair forces of a free
    body still sum to zero (the lag keeps momentum)."""
    for wall in (True, False):
        model, state = _body(device, wall)
        solver = Solver(model, get_scheme(*variant))
        solver.evaluate(state)  # renormalisation and rates of state
        r = solver.rates
        ref = [a.numpy()[: model.n_real].copy() for a in (r.drho, r.dv, r.dS, r.dp)]
        got = _own_gradient_rates(solver, state)
        for name, a, b in zip(("drho", "dv", "dS", "dp"), got, ref):
            assert np.allclose(a, b, rtol=1e-4, atol=1e-5 * np.abs(b).max()), (name, wall)
        assert np.abs(ref[2]).max() > 0 and np.abs(ref[0]).max() > 0
    # the free body's positions and velocities move on, its gradients stay those of the first state
    rng = np.random.default_rng(9)
    x = state.x.numpy()
    x[: model.n_real] += rng.uniform(-0.02, 0.02, (model.n_real, 2)) * 0.01
    state.x.assign(x)
    state.v.assign((state.v.numpy() * 1.1).astype(np.float32))
    got = _own_gradient_rates(solver, state)
    f = model.mass_host[:, None] * got[1]
    assert np.linalg.norm(f.sum(axis=0)) < 1e-5 * np.abs(f).sum()


def test_option_is_checked():
    model, _ = _body("cpu")
    with pytest.raises(ValueError, match="midpoint_gradients"):
        Solver(model, get_scheme("delta"), midpoint_gradients="stale")


@pytest.mark.parametrize("variant", [VARIANTS[0], VARIANTS[3]], ids=["delta", "riemann_sigma+test1"])
def test_step_start_gradients_converge_to_the_fresh_step(device, variant):
    """The lag is of the order of the time step: over the same simulated time, the difference
    between the two steppers halves with the time step (first order; the fresh midpoint stepper is
    second order). Measured (CPU, this rough random state): ratios 2.03 (delta) and 1.97
    (riemann_sigma+test1). A wrong lag (e.g. the midpoint's rates with the step start's
    velocities) would not converge."""
    model, _ = _body(device, wall=False)
    v0 = np.random.default_rng(4).normal(size=(model.n_real, 2))
    out = {}
    for mode in ("fresh", "step_start"):
        solver = Solver(model, get_scheme(*variant), midpoint_gradients=mode)
        dt = solver.stable_dt(model.state(v=v0))
        for k in (2, 4):
            a, b = model.state(v=v0), model.state()
            solver.set_dt(dt / k)
            solver.advance(a, b, 8 * k)
            out[mode, k] = np.concatenate([a.v.numpy()[: model.n_real].ravel(), a.S.numpy()[: model.n_real].ravel() / 1e7])
    diff = [np.abs(out["fresh", k] - out["step_start", k]).max() for k in (2, 4)]
    assert diff[1] > 0
    assert diff[0] / diff[1] > 1.8


@pytest.mark.parametrize("lanes", [4, 32])
def test_own_gradient_with_lanes_gives_the_serial_rates(device, lanes, monkeypatch):
    """Several threads per particle reduce the own grad U and div U with the other sums (one
    packed vector, `rates.partial_sums`): the same rates as one thread per particle."""
    monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    model, state = _body(device)
    variant = get_scheme("riemann_sigma", "test2", "quadratic", "consistent")
    rates = []
    for n in (1, lanes):
        solver = Solver(model, variant, lanes=n)
        assert solver.lanes == n
        solver.evaluate(state)
        rates.append(_own_gradient_rates(solver, state))
    for a, b in zip(rates[1], rates[0]):
        assert np.allclose(a, b, rtol=1e-4, atol=1e-5 * np.abs(b).max())


@pytest.mark.parametrize("integrator,mode", [("midpoint", "step_start"), ("extrapolated", "previous_step")])
def test_lagged_run_with_the_skin_list_equals_rebuilding_every_evaluation(device, integrator, mode):
    """Fast particles by a free-slip ghost wall: with skin 0 the midpoint rebuilds its list and
    finds its ghosts again (other slots), so the lagged gradients (the step start's, or the previous
    step's) must be mirrored into the new slots; the run equals the skin-list run, which keeps the
    slots longer, to round-off. Without that mirror it fails (tried, step_start): the lattice row at
    2h + 0.002 dx enters the band at the first midpoint and shifts the slots after it."""
    dx = 0.01
    x = lattice(12, 8, dx, origin=(0.0, 0.502 * dx))  # row 2 at 2h + 0.002 dx: it enters the band at once
    model = block_model(x, dx, device, walls=[Wall(point=(0.0, 0.0), normal=(0.0, 1.0), no_slip=False)],
                        ghost_capacity=12 * 5)
    rng = np.random.default_rng(3)
    v = rng.normal(0.0, 100.0, x.shape)
    v[:, 1] = -np.abs(v[:, 1])  # towards the wall: rows enter and leave the ghost band
    out = {}
    for skin in (0.3, 0.0):
        solver = Solver(model, get_scheme("riemann_sigma", "test1"), skin=skin, midpoint_gradients=mode,
                        integrator=integrator)
        a, b = model.state(v=v), model.state()
        solver.set_dt(0.3 * solver.stable_dt(a))
        solver.advance(a, b, 60)
        out[skin] = a.x.numpy()[: len(x)], solver.neighbours.rebuilds()
    assert out[0.3][1] < out[0.0][1]
    assert np.allclose(out[0.3][0], out[0.0][0], rtol=0, atol=1e-6 * dx)


# ``midpoint_gradients = "previous_step"`` (extrapolated integrator): the rates pass renormalises, the step's
# only pair loop (`rates.rates_kernel`, ``renormalises``); every record the flux reads, and none
PREVIOUS_STEP = [("delta", "none"), ("riemann_p", "none"), ("riemann_p", "pu"), ("riemann_sigma", "none"),
                 ("riemann_sigma", "test1"), ("riemann_sigma", "test2"), ("delta", "none", "linear", "consistent"),
                 ("riemann_p", "pu", "linear", "consistent"), ("riemann_sigma", "none", "linear", "consistent"),
                 ("riemann_sigma", "test1", "linear", "consistent")]


def _two_bodies(device, seed=5):
    """Two blocks of two materials side by side in contact (gradients are taken over a particle's own body)."""
    rng = np.random.default_rng(seed)
    dx = 0.01
    x = lattice(12, 9, dx) + rng.uniform(-0.1, 0.1, (108, 2)) * dx
    soft = Material("soft", 2700.0, 70e9, 0.33)
    material = (x[:, 0] > 6 * dx).astype(np.int32)
    rho0 = np.where(material == 1, soft.density, STEEL.density)
    n = len(x)
    model = Model(x0=x, mass=rho0 * dx * dx, material=material, kind=np.full(n, FREE, np.int32),
                  v_prescribed=np.zeros((n, 2)), materials=[STEEL, soft], dx=dx, h=1.5 * dx, device=device)
    state = model.state(v=rng.normal(size=x.shape), rho=rho0 * (1 + 1e-3 * rng.normal(size=n)))
    S = rng.normal(scale=1e7, size=(n, 2, 2))
    state.S.assign((0.5 * (S + S.transpose(0, 2, 1))).astype(np.float32))
    return model, state


def _two_pass_rates(solver, state):
    """The renormalisation pass, the ghosts' mirror and the rates pass that reads them, launched one by one."""
    m, r = solver.model, solver.rates
    solver.neighbours.check(state.x, state.v, m.kind, m.v_prescribed, solver.dt)
    if int(solver.neighbours.flag.numpy()[0]):
        solver._rebuild(state)
    solver.ghosts.fill(state, solver.scheme)
    f = solver.fields(state)
    launch_renormalise(solver.scheme, solver.neighbours, f, m.h, m.n_real, m.device, solver.build)
    solver.ghosts.mirror(f)
    launch_rates(solver.scheme, solver.neighbours, f, solver.scratch.record, solver.prm, m.kind, m.body_force, r,
                 m.n_real, m.device, solver.build)
    return [a.numpy()[: m.n_real].copy() for a in (r.drho, r.dv, r.dS, r.dp)]


def _previous_step_solver(model, scheme):
    return Solver(model, get_scheme(*scheme), integrator="extrapolated", midpoint_gradients="previous_step")


@pytest.mark.parametrize("scheme", PREVIOUS_STEP, ids=["+".join(s) for s in PREVIOUS_STEP])
def test_renormalising_pass_equals_the_two_passes(device, scheme):
    """Given the gradients of the same state to read, the one pass that renormalises gives the rates of
    the renormalisation pass plus the rates pass (L_i applied after the loop to grad U and eq. 45's face
    term), to round-off, a no-slip ghost wall included; and the record it writes for the next step is the
    renormalisation pass's (an independent sum). It fails with L_i left out of the written gradients or
    of the strain rate, or with a neighbour of another body in M (tried)."""
    for wall in (True, False, "two bodies"):
        model, state = _body(device, wall is True) if wall != "two bodies" else _two_bodies(device)
        solver = _previous_step_solver(model, scheme)
        ref = _two_pass_rates(solver, state)  # into solver.scratch
        r = solver.rates
        # the schemes that read no gradient evaluate in one pass always (Solver.single_pass)
        assert solver.single_pass == (not solver.scheme.record.names)
        assert (solver.scratch_next is None) == solver.single_pass  # a single pass writes no record
        solver.evaluate(state, records=None if solver.single_pass else (solver.scratch, solver.scratch_next))
        got = [a.numpy()[: model.n_real] for a in (r.drho, r.dv, r.dS, r.dp)]
        for name, a, b in zip(("drho", "dv", "dS", "dp"), got, ref):
            assert np.allclose(a, b, rtol=1e-4, atol=1e-5 * np.abs(b).max()), (name, wall)
        assert np.abs(ref[2]).max() > 0 and np.abs(ref[0]).max() > 0
        for name in solver.scheme.record.names:
            want = getattr(solver.scratch, name).numpy()[: model.n_real]
            written = getattr(solver.scratch_next, name).numpy()[: model.n_real]
            assert np.abs(want).max() > 0, name
            assert np.allclose(written, want, rtol=1e-4, atol=1e-5 * np.abs(want).max()), (name, wall)


def test_previous_step_lag_is_first_order_and_only_where_gradients_are_read(device):
    """Over the same simulated time the run with the previous step's gradients differs from the extrapolated
    run with fresh ones by an amount that halves with the time step (first order, as step_start's lag;
    measured on the CPU: ratios 1.98 for riemann_sigma+test1, 1.94 for delta); riemann_sigma without MUSCL
    reads no gradient of a neighbour and gives the fresh run to round-off (measured 1e-7)."""
    model, _ = _body(device, wall=False)
    v0 = np.random.default_rng(4).normal(size=(model.n_real, 2))

    def run(scheme, mode, k):
        solver = Solver(model, get_scheme(*scheme), integrator="extrapolated", midpoint_gradients=mode)
        a, b = model.state(v=v0), model.state()
        solver.set_dt(solver.stable_dt(a) / k)
        solver.advance(a, b, 8 * k)
        return np.concatenate([a.v.numpy()[: model.n_real].ravel(), a.S.numpy()[: model.n_real].ravel() / 1e7])

    for scheme in (("riemann_sigma", "test1"), ("delta", "none")):
        diff = [np.abs(run(scheme, "fresh", k) - run(scheme, "previous_step", k)).max() for k in (2, 4)]
        assert diff[1] > 0 and 1.7 < diff[0] / diff[1] < 2.4, (scheme, diff)
    fresh, one = run(("riemann_sigma", "none"), "fresh", 1), run(("riemann_sigma", "none"), "previous_step", 1)
    assert np.abs(one - fresh).max() < 1e-5 * np.abs(fresh).max()


def test_previous_step_is_refused_where_it_cannot_serve():
    model, _ = _body("cpu")
    with pytest.raises(ValueError, match="needs solver.integrator = 'extrapolated'"):
        Solver(model, get_scheme("delta"), midpoint_gradients="previous_step")
    for variant in (("delta", "none", "quadratic", "paper"), ("riemann_sigma", "test1", "quadratic", "consistent")):
        with pytest.raises(ValueError, match="takes solver.gradient = 'linear'"):
            Solver(model, get_scheme(*variant), integrator="extrapolated", midpoint_gradients="previous_step")


@pytest.mark.parametrize("lanes", [4, 32])
def test_renormalising_pass_with_lanes_gives_the_serial_pass(device, lanes, monkeypatch):
    """Several threads per particle (the CUDA default on small models) reduce the renormalisation's sums
    with the rates' (one packed vector, `rates.partial_sums`): the same rates and the same written
    record as one thread per particle, for a scheme that writes every gradient it reads
    (riemann_sigma+test1) and one that reads none (riemann_sigma). It fails with the written grad sigma
    taken from one lane's partial sum instead of the reduced one (tried)."""
    monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    model, state = _body(device)
    for scheme in (("riemann_sigma", "test1"), ("riemann_sigma", "none")):
        out = []
        for n in (1, lanes):
            solver = Solver(model, get_scheme(*scheme), lanes=n, integrator="extrapolated",
                            midpoint_gradients="previous_step")
            assert solver.lanes == n
            _two_pass_rates(solver, state)
            solver.evaluate(state, records=None if solver.single_pass else (solver.scratch, solver.scratch_next))
            r = solver.rates
            out.append([a.numpy()[: model.n_real].copy() for a in (r.drho, r.dv, r.dS, r.dp)]
                       + [getattr(solver.scratch_next, name).numpy()[: model.n_real].copy()
                          for name in solver.scheme.record.names])
        assert len(out[0]) == 4 + len(get_scheme(*scheme).record.names)
        for a, b in zip(out[1], out[0]):
            assert np.allclose(a, b, rtol=1e-4, atol=1e-5 * np.abs(b).max())


MOMENTUM = [("riemann_p", "pu"), ("riemann_sigma", "test1"), ("riemann_sigma", "test1", "linear", "consistent")]


@pytest.mark.parametrize("scheme", MOMENTUM, ids=["+".join(s) for s in MOMENTUM])
def test_previous_step_keeps_momentum(device, scheme):
    """Both sides of a pair reconstruct with the lagged slopes from the same record, so the pair forces
    stay antisymmetric: a free body's total momentum is kept over a run. It fails for both when the
    particle's own slopes differ from what its neighbours read of it (the own record scaled by 1.1,
    tried)."""
    model, _ = _body(device, wall=False)
    v0 = np.random.default_rng(6).normal(size=(model.n_real, 2))
    solver = _previous_step_solver(model, scheme)
    a, b = model.state(v=v0), model.state()
    solver.set_dt(solver.stable_dt(a))
    solver.advance(a, b, 40)
    m = model.mass_host[:, None]
    p0, p1 = (m * v0).sum(axis=0), (m * a.v.numpy()[: model.n_real].astype(np.float64)).sum(axis=0)
    assert np.abs(a.v.numpy()[: model.n_real] - v0).max() > 0.1 * np.abs(v0).max()  # the body has moved on
    assert np.linalg.norm(p1 - p0) < 1e-5 * (m * np.abs(v0)).sum()


def test_pair_loops_per_step():
    """The step's pair-loop count (recorded in the run file): the renormalisation and the rates pass per
    evaluation, one pass where the scheme reads no gradient or under previous_step."""
    model, _ = _body("cpu", wall=False)
    count = {(s, i, g): Solver(model, get_scheme(s, m), integrator=i, midpoint_gradients=g).pair_loops_per_step
             for s, m in (("delta", "none"), ("riemann_sigma", "none"))
             for i, g in (("midpoint", "fresh"), ("midpoint", "step_start"), ("extrapolated", "fresh"),
                          ("extrapolated", "previous_step"))}
    assert count == {("delta", "midpoint", "fresh"): 4, ("delta", "midpoint", "step_start"): 3,
                     ("delta", "extrapolated", "fresh"): 2, ("delta", "extrapolated", "previous_step"): 1,
                     ("riemann_sigma", "midpoint", "fresh"): 2, ("riemann_sigma", "midpoint", "step_start"): 2,
                     ("riemann_sigma", "extrapolated", "fresh"): 1, ("riemann_sigma", "extrapolated", "previous_step"): 1}
