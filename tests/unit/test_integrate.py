"""The time stepper against exact motion: a stress-free block in uniform motion under a uniform body
force. Every pair term vanishes between equal states, so each particle accelerates at g, and both
integrators (second order) are exact for constant acceleration: v = v0 + g t, u = v0 t + g t^2 / 2
after any number of steps. A first-order position update (u advanced with the step-start velocity)
is off by g t dt / 2, here 1/N of the g t^2 / 2 part. Then prescribed motion, the order of
convergence in dt of both integrators on a vibrating block (Richardson), and the CFL time step."""

import numpy as np
import pytest

from helpers import STEEL, block_model, lattice
from warpsph.sim.model import State
from warpsph.schemes import get_scheme
from warpsph.schemes.base import MUSCL_OPTIONS
from warpsph.solver import INTEGRATORS, Solver

VARIANTS = [(s, m) for s, ms in MUSCL_OPTIONS.items() for m in ms]


def scheme_for(integrator, name, muscl="none"):
    """The scheme ``name`` + ``muscl`` as ``integrator`` takes it: the leapfrog with the consistent momentum."""
    return get_scheme(name, muscl, "linear", "consistent" if integrator == "leapfrog" else "paper")


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("scheme,muscl", VARIANTS)
def test_uniform_acceleration_is_integrated_exactly(device, scheme, muscl, integrator):
    dx, n_steps = 1e-3, 20
    g, v0 = np.array([3.0e5, -4.0e5]), np.array([1.0, 0.5])  # m/s^2 (large: g t^2 / 2 ~ v0 t), m/s
    x = lattice(8, 6, dx)
    model = block_model(x, dx, device, body_force=g)
    a = model.state(v=np.tile(v0, (len(x), 1)))
    b = State(model.n_total, model.device)
    b.assign(a)
    solver = Solver(model, scheme_for(integrator, scheme, muscl), integrator=integrator)
    dt = solver.stable_dt(a)
    solver.set_dt(dt)
    solver.advance(a, b, n_steps)
    t = n_steps * dt
    u, v = a.u.numpy()[: len(x)].astype(np.float64), a.v.numpy()[: len(x)].astype(np.float64)
    np.testing.assert_allclose(v, np.tile(v0 + g * t, (len(x), 1)), rtol=1e-5)
    np.testing.assert_allclose(u, np.tile(v0 * t + 0.5 * g * t * t, (len(x), 1)), rtol=1e-5)
    np.testing.assert_allclose(a.x.numpy()[: len(x)], x + u, rtol=0, atol=1e-7)
    # at rest relative to each other, unstrained: the density and the stress stay as they were, but for
    # round-off (the Riemann schemes' interface velocities differ from the mean in the last bits)
    np.testing.assert_allclose(a.rho.numpy()[: len(x)], STEEL.density, rtol=1e-6)
    s_tol = 1e-6 * STEEL.density * STEEL.cl * np.linalg.norm(v0)  # of the stress of a 1 m/s jump
    assert np.abs(a.S.numpy()[: len(x)]).max() < s_tol and np.abs(a.p.numpy()[: len(x)]).max() < s_tol


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_prescribed_particles_move_rigidly(device, integrator):
    """PRESCRIBED particles (a clamp, the wedge's supports) move with their prescribed velocity: u = v_p t."""
    from warpsph.sim.model import FREE, PRESCRIBED, Model

    dx, n_steps = 1e-3, 20
    x = lattice(8, 6, dx)
    kind = np.where(x[:, 0] < 2 * dx, PRESCRIBED, FREE).astype(np.int32)
    moving = kind == PRESCRIBED
    vp = np.where(moving[:, None], [2.0, -3.0], 0.0)
    model = Model(x0=x, mass=np.full(len(x), STEEL.density * dx * dx), material=np.zeros(len(x), np.int32), kind=kind,
                  v_prescribed=vp, materials=[STEEL], dx=dx, h=1.5 * dx, device=device)
    a = model.state(v=vp)
    b = State(model.n_total, model.device)
    b.assign(a)
    solver = Solver(model, scheme_for(integrator, "riemann_p", "pu"), integrator=integrator)
    dt = solver.stable_dt(a)
    solver.set_dt(dt)
    solver.advance(a, b, n_steps)
    np.testing.assert_allclose(a.u.numpy()[: len(x)][moving], vp[moving] * n_steps * dt, rtol=1e-5)
    np.testing.assert_array_equal(a.v.numpy()[: len(x)][moving], vp[moving].astype(np.float32))


@pytest.mark.parametrize("scheme,muscl", [("delta", "none"), ("riemann_sigma", "test1")])
def test_both_integrators_converge_at_second_order(device, scheme, muscl):
    """A free block vibrating in a smooth velocity field (a shear and a bending wave), advanced over
    the same time in N, 2N and 4N steps: the velocity and stress errors against a 32N-step midpoint
    run fall 4 times per halving of dt (second order) for both integrators, which tend to the same
    solution. Measured (CPU): error ratios 3.8 to 4.3; the extrapolated midpoint's error is about 2.6
    times the midpoint's at the same dt (Adams-Bashforth 2's error constant 5/12 against 1/6), less
    than the midpoint's at the same number of evaluations. An extrapolation from one state (forward
    Euler) or to the step's end gives first order, ratios near 2."""
    dx = 1e-3
    x = lattice(16, 12, dx)
    model = block_model(x, dx, device)
    v0 = np.stack([0.5 * np.sin(np.pi * x[:, 1] / (12 * dx)), np.sin(2 * np.pi * x[:, 0] / (16 * dx))], axis=1)
    n = 12

    def run(integrator, k):
        a = model.state(v=v0)
        b = State(model.n_total, model.device)
        solver = Solver(model, get_scheme(scheme, muscl), integrator=integrator)
        solver.set_dt(solver.stable_dt(a) / k)
        solver.advance(a, b, n * k)
        return a.v.numpy()[: len(x)].astype(np.float64), a.S.numpy()[: len(x)].astype(np.float64)

    ref = run("midpoint", 32)
    for integrator in ("midpoint", "extrapolated"):
        err = np.array([[np.abs(got - want).max() for got, want in zip(run(integrator, k), ref)] for k in (1, 2, 4)])
        ratios = err[:-1] / err[1:]
        assert np.all((ratios > 3.3) & (ratios < 4.8)), (integrator, err, ratios)
        assert err[-1, 0] < 1e-3 * np.abs(v0).max()  # the same solution as the midpoint's


def _vibrating_block(device):
    dx = 1e-3
    x = lattice(16, 12, dx)
    v0 = np.stack([0.5 * np.sin(np.pi * x[:, 1] / (12 * dx)), np.sin(2 * np.pi * x[:, 0] / (16 * dx))], axis=1)
    return block_model(x, dx, device), v0


def test_leapfrog_is_second_order_without_dissipation_and_first_order_in_it(device):
    """The leapfrog (kick-drift-kick, `integrate.py`) on the vibrating block of the test above, advanced over the same
    time in N, 2N and 4N steps against a 32N-step midpoint run, under the quadratic fit and the consistent sums:
    without dissipation (plain) the velocity and stress errors fall 4 times per halving of dt, and are 2.5 to 3.5
    times smaller than the midpoint's at the same dt (measured, CPU: ratios 4.3 to 4.6); riemann_sigma+test1,
    whose interface terms and MUSCL slopes the leapfrog takes half a step behind, converges at first order (ratios
    1.5 to 2.3) to the same solution. With a whole kick where the half kick belongs (v^{n+1/2} = v^n + dt B^n) the
    plain errors stay at a third of the velocity amplitude at every dt (ratios 1.0)."""
    model, v0 = _vibrating_block(device)
    n = 12

    def run(name, muscl, integrator, k):
        a = model.state(v=v0)
        b = State(model.n_total, model.device)
        solver = Solver(model, get_scheme(name, muscl, "quadratic", "consistent"), integrator=integrator)
        solver.set_dt(solver.stable_dt(a) / k)
        solver.advance(a, b, n * k)
        return a.v.numpy()[: model.n_real].astype(np.float64), a.S.numpy()[: model.n_real].astype(np.float64)

    for (name, muscl), (lo, hi) in (((("plain", "none"), (3.3, 4.8))), ((("riemann_sigma", "test1"), (1.3, 2.8)))):
        ref = run(name, muscl, "midpoint", 32)
        err = np.array([[np.abs(got - want).max() for got, want in zip(run(name, muscl, "leapfrog", k), ref)]
                        for k in (1, 2, 4)])
        ratios = err[:-1] / err[1:]
        assert np.all((ratios > lo) & (ratios < hi)), (name, err, ratios)
        assert err[-1, 0] < 2e-2 * np.abs(v0).max()  # the same solution as the midpoint's


def test_leapfrog_keeps_the_energy_of_an_undamped_block(device):
    """Plain SPH under the quadratic fit and the consistent sums has no dissipation: its energy (kinetic plus
    elastic, the probes') must stay where it starts. The leapfrog at its accurate Courant number (0.3) holds it
    within 0.5 % over 20 000 steps, about 30 periods of the block's fundamental shear mode (measured, CPU: +0.16 % at
    most, oscillating); the midpoint grows every undamped mode (|1 + i z - z^2/2| > 1) and on this block blows up
    within 4 000 steps at CFL 0.2, and a whole kick in place of the half kick swings the energy by 14 %."""
    from warpsph.runtime.probes import ProbeSet
    from warpsph.scenes.base import Probe
    from warpsph.schemes.base import LEAPFROG_CFL

    model, v0 = _vibrating_block(device)
    a = model.state(v=v0)
    b = State(model.n_total, model.device)
    solver = Solver(model, get_scheme("plain", "none", "quadratic", "consistent"), integrator="leapfrog",
                    cfl=LEAPFROG_CFL)
    solver.set_dt(solver.stable_dt(a))
    probes = ProbeSet([Probe("ke", "kinetic_energy"), Probe("se", "strain_energy")], model, 42)
    probes.sample(a, 0.0)
    for k in range(40):
        solver.advance(a, b, 500)
        probes.sample(a, float(k))
    energy = probes.values().sum(axis=1)
    assert np.all(np.isfinite(energy)) and np.abs(energy / energy[0] - 1.0).max() < 5e-3, energy / energy[0]


def test_stable_dt_is_the_acoustic_cfl_limit(device):
    """SPEC 6: dt = cfl h / (c_l + max |U|), with |U| comparable to c_l so that dropping it shows."""
    dx = 0.01
    x = lattice(6, 4, dx)
    model = block_model(x, dx, device)
    v = np.zeros_like(x)
    v[5] = (3000.0, -4000.0)
    solver = Solver(model, get_scheme("delta"), cfl=0.3)
    assert solver.stable_dt(model.state(v=v)) == pytest.approx(0.3 * 1.5 * dx / (STEEL.cl + 5000.0), rel=1e-6)
