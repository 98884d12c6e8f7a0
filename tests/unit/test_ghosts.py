import numpy as np
import pytest

from helpers import block_model, lattice
from warpsph.sim.model import FREE, Material, Model, Wall
from warpsph.schemes import get_scheme
from warpsph.solver import Solver


@pytest.mark.parametrize("no_slip", [False, True])
def test_ghosts_mirror_particles_and_complete_the_support(device, no_slip):
    dx = 0.01
    x = lattice(12, 10, dx)  # wall at x = 0, particles at x > 0
    wall = Wall(point=(0.0, 0.0), normal=(1.0, 0.0), velocity=(0.0, 0.2), no_slip=no_slip)
    model = block_model(x, dx, device, walls=[wall], ghost_capacity=200)
    rng = np.random.default_rng(0)
    v = rng.normal(size=x.shape)
    state = model.state(v=v)
    solver = Solver(model, get_scheme("delta"))
    solver.evaluate(state)
    n = model.n_real
    count = int(solver.ghosts.count.numpy()[0])
    radius = 2 * model.h
    sources = np.flatnonzero(x[:, 0] < radius)
    assert count == len(sources)
    src = solver.ghosts.source.numpy()[:count]
    assert sorted(src.tolist()) == sorted(sources.tolist())
    xg, vg = state.x.numpy()[n:n + count], state.v.numpy()[n:n + count]
    assert np.allclose(xg, x[src] * [-1, 1], atol=1e-7)
    uS = np.array([0.0, 0.2])
    if no_slip:
        expect = 2 * uS - v[src]
    else:  # eq. 49: normal component mirrored about the wall's
        expect = v[src].copy()
        expect[:, 0] = 2 * uS[0] - v[src, 0]
    assert np.allclose(vg, expect, atol=1e-6)
    mass = model.mass.numpy()
    assert np.all(mass[n:n + count] > 0) and np.all(mass[n + count:] == 0)
    # the pair loops take every listed point as a particle (no zero-mass test): unused slots are never listed
    listed, index = solver.neighbours.count.numpy(), solver.neighbours.index.numpy()
    assert np.all(mass[np.concatenate([index[:c, i] for i, c in enumerate(listed)])] > 0)
    # with ghosts the support of a wall particle is complete: L is the identity
    L = solver.scratch.L.numpy()[:n]
    wall_row = (x[:, 0] < dx) & (x[:, 1] > 3 * dx) & (x[:, 1] < 7 * dx)
    assert np.allclose(L[wall_row], np.eye(2), atol=0.02)


def test_a_wall_mirrors_its_materials_for_those_it_acts_on(device):
    """Two walls on one plane, as on the wedge's keel: one mirrors the solid (material 0) for the solid
    alone, the other the water (1) for both. Every particle's list holds exactly the real points and the
    ghosts (a source and its wall) within the list radius that a brute-force pass over the rule gives."""
    water = Material("water", 1000.0, sound_speed=1480.0, fluid=True)
    steel = Material("steel", 7800.0, 200e9, 0.3)
    dx = 0.01
    x = lattice(10, 8, dx) + np.random.default_rng(5).uniform(-0.2, 0.2, (80, 2)) * dx
    x[:, 1] = np.abs(x[:, 1]) + 1e-4  # all above the wall y = 0
    material = (x[:, 0] > 5 * dx).astype(np.int32)  # steel left, water right
    n = len(x)
    walls = [Wall((0.0, 0.0), (0.0, 1.0), no_slip=True, materials=(0,), acts_on=(0,)),
             Wall((0.0, 0.0), (0.0, 1.0), materials=(1,))]
    model = Model(x0=x, mass=np.where(material == 0, 7800.0, 1000.0) * dx * dx, material=material,
                  kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)), materials=[steel, water],
                  dx=dx, h=1.5 * dx, walls=walls, ghost_capacity=120, device=device)
    solver = Solver(model, get_scheme("riemann_p", "pu"))
    solver.evaluate(model.state())
    nb, gh = solver.neighbours, solver.ghosts
    count = int(gh.count.numpy()[0])
    src, wall = gh.source.numpy()[:count], gh.wall_of.numpy()[:count]
    search = nb.radius + 0.5 * nb.skin
    expect = {(i, w) for w in (0, 1) for i in range(n) if x[i, 1] < search and material[i] == w}
    assert set(zip(src.tolist(), wall.tolist())) == expect and count == len(expect)
    xg = x[src] * [1.0, -1.0]
    listed, index = nb.count.numpy(), nb.index.numpy()
    for i in range(n):
        got = set(index[: listed[i], i].tolist())
        real = {j for j in range(n) if j != i and np.linalg.norm(x[j] - x[i]) < nb.list_radius}
        ghosts = {n + k for k in range(count) if np.linalg.norm(xg[k] - x[i]) < nb.list_radius
                  and (wall[k] == 1 or material[i] == 0)}
        assert got == real | ghosts, i
    # both kinds were tested: a steel particle sees steel ghosts, a water particle sees water but no steel ghosts
    seen = [{int(material[src[j - n]]) for j in index[: listed[i], i] if j >= n} for i in range(n)]
    assert any(s == {0, 1} for s, m in zip(seen, material) if m == 0)
    assert any(s == {1} for s, m in zip(seen, material) if m == 1)


def test_a_rigid_wall_hides_the_other_material_behind_it(device):
    """A clamp with ``rigid_behind`` (the wedge's chine): the steel it acts on sees no water beyond it, the
    water still sees the steel, and the steel keeps seeing steel (brute force over the same positions)."""
    water = Material("water", 1000.0, sound_speed=1480.0, fluid=True)
    steel = Material("steel", 7800.0, 200e9, 0.3)
    dx = 0.01
    x = lattice(12, 6, dx)
    material = (x[:, 0] > 6 * dx).astype(np.int32)
    n = len(x)
    clamp = Wall((5.5 * dx, 0.0), (-1.0, 0.0), no_slip=True, materials=(0,), acts_on=(0,), rigid_behind=True)
    model = Model(x0=x, mass=np.where(material == 0, 7800.0, 1000.0) * dx * dx, material=material,
                  kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)), materials=[steel, water],
                  dx=dx, h=1.5 * dx, walls=[clamp], ghost_capacity=60, device=device)
    solver = Solver(model, get_scheme("riemann_p", "pu"))
    solver.evaluate(model.state())
    nb = solver.neighbours
    listed, index = nb.count.numpy(), nb.index.numpy()
    behind = x[:, 0] > 5.5 * dx
    for i in range(n):
        got = {j for j in index[: listed[i], i].tolist() if j < n}
        near = {j for j in range(n) if j != i and np.linalg.norm(x[j] - x[i]) < nb.list_radius}
        hidden = {j for j in near if material[i] == 0 and material[j] == 1 and behind[j]}
        assert got == near - hidden, i
    assert any(material[i] == 0 and any(material[j] == 1 for j in index[: listed[i], i] if j < n) for i in range(n)) \
        is False  # here every water particle is behind the clamp
    assert any(material[i] == 1 and any(material[j] == 0 for j in index[: listed[i], i] if j < n) for i in range(n))


def test_ghost_density_is_hydrostatic_below_a_bottom_wall(device):
    """Water under gravity: a ghost mirrored 2d below the bottom wall carries the hydrostatic
    pressure of its depth, p_g - p_i = rho g 2d (eq. 50 with the hydrostatic sign)."""
    water = Material("water", 1000.0, sound_speed=50.0, fluid=True)  # small c0: a resolvable density step
    dx, g = 0.01, 9.81
    x = lattice(8, 6, dx)  # bottom wall at y = 0
    n = len(x)
    model = Model(x0=x, mass=np.full(n, water.density * dx * dx), material=np.zeros(n, np.int32),
                  kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)), materials=[water], dx=dx,
                  h=1.5 * dx, walls=[Wall(point=(0.0, 0.0), normal=(0.0, 1.0))], ghost_capacity=200,
                  body_force=(0.0, -g), device=device)
    state = model.state(v=np.zeros_like(x))
    solver = Solver(model, get_scheme("riemann_p"))
    solver.evaluate(state)
    count = int(solver.ghosts.count.numpy()[0])
    src = solver.ghosts.source.numpy()[:count]
    p = state.p.numpy()
    depth = 2 * x[src, 1]  # the ghost lies 2d below its source
    assert np.allclose(p[n:n + count] - p[src], water.density * g * depth, rtol=0.02)



@pytest.mark.parametrize("scheme", [("plain", "none"), ("delta", "none"), ("riemann_p", "none"),
                                    ("riemann_sigma", "test1")])
def test_a_particle_on_the_wall_gets_no_ghost_of_its_own(device, scheme):
    """A row of particles exactly on a wall: their mirror images would coincide with them (r = 0,
    0 / 0 in every pair loop). They get none, every rate stays finite, and the rows above the wall still
    get their ghosts."""
    dx = 0.01
    x = lattice(8, 6, dx)
    x[:, 1] -= 0.5 * dx  # the bottom row on the wall y = 0
    model = block_model(x, dx, device, walls=[Wall(point=(0.0, 0.0), normal=(0.0, 1.0))], ghost_capacity=60)
    solver = Solver(model, get_scheme(*scheme))
    solver.evaluate(model.state(v=np.random.default_rng(1).normal(0.0, 0.1, x.shape)))
    count = int(solver.ghosts.count.numpy()[0])
    sources = solver.ghosts.source.numpy()[:count]
    expected = np.flatnonzero((x[:, 1] > 0.0) & (x[:, 1] < solver.neighbours.radius + 0.5 * solver.neighbours.skin))
    assert sorted(sources.tolist()) == expected.tolist()
    n = model.n_real
    for rate in (solver.rates.drho, solver.rates.dv, solver.rates.dS):
        assert np.isfinite(rate.numpy()[:n]).all()


def test_ghost_gradients_are_those_of_the_mirror_image(device):
    """A disordered half block with a free-slip mirror at x = 0 against the full, mirror-symmetric block: each
    ghost's renormalisation matrix L and quadratic-fit coupling K (mirrored after the renormalisation pass)
    equal those the full block computes at the mirror particle. On a lattice the components that mirroring
    flips vanish, so the positions are jittered."""
    rng = np.random.default_rng(2)
    dx, nx, ny = 0.01, 8, 8
    xa = lattice(nx, ny, dx) + rng.uniform(-0.2, 0.2, (nx * ny, 2)) * dx
    xb = np.concatenate([xa * [-1.0, 1.0], xa])
    scheme = get_scheme("riemann_sigma", "test1", "quadratic")
    half = block_model(xa, dx, device, walls=[Wall((0.0, 0.0), (1.0, 0.0))], ghost_capacity=200)
    full = block_model(xb, dx, device)
    sa, sb = Solver(half, scheme), Solver(full, scheme)
    sa.evaluate(half.state())
    sb.evaluate(full.state())
    n = half.n_real
    count = int(sa.ghosts.count.numpy()[0])
    assert count > 2 * ny
    src = sa.ghosts.source.numpy()[:count]
    mirror = src  # particle k of xa mirrors to particle k of xb's first half
    for name in ("L", "K"):
        got = getattr(sa.scratch, name).numpy()[n:n + count]
        ref = getattr(sb.scratch, name).numpy()[mirror]
        scale = np.abs(ref).max()
        assert scale > 0.1
        np.testing.assert_allclose(got, ref, atol=1e-4 * scale, err_msg=name)
