import dataclasses

import numpy as np
import pytest
import warp as wp

from helpers import STEEL, block_model, lattice
from warpsph.sim.model import FREE, PRESCRIBED, Material, Model, Wall
from warpsph.engine.neighbours import neighbour_lists
from warpsph.schemes import get_scheme
from warpsph.solver import INTEGRATORS, Solver, one_material_loops


def test_hash_grid_matches_brute_force(device):
    rng = np.random.default_rng(7)
    # negative and positive coordinates, some clustered, some far apart
    x = np.concatenate([rng.uniform(-1.3, 0.9, size=(600, 2)), rng.normal(-0.5, 0.05, size=(200, 2)),
                        rng.uniform(-40.0, 35.0, size=(50, 2))]).astype(np.float32)
    radius = 0.11
    found = neighbour_lists(x, radius, device)
    d = np.linalg.norm(x[:, None, :].astype(np.float64) - x[None, :, :], axis=2)
    for i in range(len(x)):
        ref = set(np.flatnonzero(d[i] < radius).tolist())
        # float32 vs float64 distance: ignore pairs within 1e-6 of the radius
        border = set(np.flatnonzero(np.abs(d[i] - radius) < 1e-6).tolist())
        assert found[i] - border == ref - border, f"particle {i}"


def _rates(solver, state):
    solver.evaluate(state)
    r = solver.rates
    n = solver.model.n_real
    return [a.numpy()[:n] for a in (r.drho, r.dv, r.dS, r.dp)]


@pytest.mark.parametrize("scheme", [("delta", "none"), ("riemann_sigma", "test1")])
def test_list_with_skin_gives_the_rates_of_a_fresh_list(device, scheme):
    """A list built at the reference lattice serves a slightly deformed state, and is rebuilt
    for a strongly deformed one; either way the rates equal those of a list built at the
    current positions (skin 0), against a ghost wall (free-slip, y = 0) too."""
    dx = 0.01
    x = lattice(14, 10, dx)
    walls = [Wall(point=(0.0, 0.0), normal=(0.0, 1.0), no_slip=False)]
    model = block_model(x, dx, device, walls=walls, ghost_capacity=14 * 4)
    rng = np.random.default_rng(11)
    v = rng.normal(0.0, 0.1, x.shape)
    reused = Solver(model, get_scheme(*scheme))
    reused.evaluate(model.state(v=v))  # builds the list at the lattice
    assert reused.neighbours.rebuilds() == 1
    centre = x.mean(axis=0)
    # scale 0.995: every particle moves < skin/2 (0.1125 dx); pairs at exactly 3 dx come within 2h
    # scale 0.80: pairs at sqrt(13) dx, beyond the list radius 2h + skin, come within 2h
    for scale, builds in ((0.995, 1), (0.80, 2)):
        y = centre + scale * (x - centre) + np.array([0.0, 0.05 * dx])
        state = model.state(v=v)
        state.x.assign(np.concatenate([y, np.zeros((model.n_total - len(y), 2))]).astype(np.float32))
        got = _rates(reused, state)
        assert reused.neighbours.rebuilds() == builds
        fresh = Solver(model, get_scheme(*scheme), skin=0.0)
        ref = _rates(fresh, state)
        for a, b in zip(got, ref):
            assert np.allclose(a, b, rtol=1e-6, atol=1e-6 * np.abs(b).max()), f"scale {scale}"
    # the list after the rebuild: every point (ghosts included) within 2h + skin, sorted, brute force
    nb = reused.neighbours
    reused.evaluate(state)  # its own ghost slots again (the fresh solver filled its own into state)
    pts = state.x.numpy().astype(np.float64)
    live = np.concatenate([np.ones(len(x), bool), np.arange(model.n_total - len(x)) < reused.ghosts.count.numpy()[0]])
    count, index = nb.count.numpy(), nb.index.numpy()
    for i in range(len(x)):
        d = np.linalg.norm(pts - pts[i], axis=1)
        ref = np.flatnonzero(live & (d < nb.list_radius) & (np.arange(len(pts)) != i))
        border = set(np.flatnonzero(np.abs(d - nb.list_radius) < 1e-6).tolist())
        listed = index[: count[i], i]
        assert np.all(np.diff(listed) > 0)
        assert set(listed.tolist()) - border == set(ref.tolist()) - border, f"particle {i}"


def test_list_overflow_is_reported(device):
    dx = 0.01
    x = lattice(10, 10, dx)
    model = block_model(x, dx, device)
    solver = Solver(model, get_scheme("delta"))
    state = model.state()
    assert solver.neighbours.overflow() is None
    y = x.mean(axis=0) + 0.3 * (x - x.mean(axis=0))  # ten times the density: fuller cells and longer lists
    state.x.assign(np.concatenate([y, np.zeros((model.n_total - len(y), 2))]).astype(np.float32))
    solver.evaluate(state)
    lost = solver.neighbours.overflow()
    assert lost is not None and "capacity" in lost and "clumping" in lost


@pytest.mark.parametrize("scheme, lanes", [(("delta", "none", "quadratic", "consistent"), 32),
                                           (("riemann_sigma", "test1"), 4), (("riemann_p", "pu"), 16)])
def test_cooperative_pair_loops_give_the_serial_rates(device, scheme, lanes, monkeypatch):
    """Several threads per particle (their partial sums reduced as a tile, the list stored
    particle-major) = one thread per particle, to round-off: the rates, and four fused steps
    (every lane advances the particle), ghosts of a free-slip wall included. At 32 lanes a block
    serves one particle (the whole block's sum); at 4 and 16 lanes a block of 128 serves 32 and 8
    (row sums of a tile), and 104 particles fill 3.25 blocks at 4 lanes: the last block's padding
    threads must write nothing. On the CPU the blocks run as cooperative fibers (``wp.config.enable_cpu_blocks``;
    without it a CPU block is one thread and the Solver builds one lane)."""
    monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    dx = 0.01
    x = lattice(13, 8, dx) + np.random.default_rng(5).uniform(-0.1, 0.1, (104, 2)) * dx
    model = block_model(x, dx, device, walls=[Wall(point=(0.0, 0.0), normal=(0.0, 1.0))], ghost_capacity=13 * 4)
    v = np.random.default_rng(6).normal(0.0, 0.1, x.shape)
    state = model.state(v=v)
    serial, coop = Solver(model, get_scheme(*scheme), lanes=1), Solver(model, get_scheme(*scheme), lanes=lanes)
    assert coop.lanes == lanes
    cap = coop.neighbours.capacity
    assert coop.neighbours.index.strides == (4, 4 * cap)  # particle-major storage for the blocks
    ref = _rates(serial, state)
    got = _rates(coop, state)
    assert int(coop.ghosts.count.numpy()[0]) >= 24  # two rows' ghosts at least
    for a, b in zip(got, ref):
        assert np.allclose(a, b, rtol=1e-4, atol=1e-5 * np.abs(b).max())
    out = []
    for solver in (serial, coop):
        a, b = model.state(v=v), model.state()
        solver.set_dt(0.5 * serial.stable_dt(a))
        solver.advance(a, b, 4)
        out.append([getattr(a, k).numpy()[: len(x)] for k in ("u", "v", "S")])
    for a, b in zip(out[1], out[0]):
        assert np.allclose(a, b, rtol=1e-4, atol=1e-5 * np.abs(b).max())


def test_lanes_are_checked_and_a_plain_cpu_takes_one():
    dx = 0.01
    model = block_model(lattice(6, 4, dx), dx, "cpu")
    with pytest.raises(ValueError, match="lanes must be one of"):
        Solver(model, get_scheme("delta"), lanes=3)
    with pytest.raises(ValueError, match="max_registers"):
        Solver(model, get_scheme("delta"), max_registers=8)
    assert not wp.config.enable_cpu_blocks
    assert Solver(model, get_scheme("delta"), lanes=8).lanes == 1  # a CPU block would be one thread


def test_register_cap_and_fast_math_keep_the_rates(device):
    """CUDA build options (a register cap, with spills; approximate division and square root)
    change no sum: the rates equal the default build's to float32 round-off."""
    if not wp.get_device(device).is_cuda:
        pytest.skip("CUDA build options: the CPU ignores them")
    dx = 0.01
    x = lattice(13, 8, dx) + np.random.default_rng(5).uniform(-0.1, 0.1, (104, 2)) * dx
    model = block_model(x, dx, device)
    state = model.state(v=np.random.default_rng(6).normal(0.0, 0.1, x.shape))
    scheme = get_scheme("riemann_sigma", "test1")
    ref = _rates(Solver(model, scheme, lanes=1), state)
    for options in ({"max_registers": 96}, {"fast_math": True}):
        got = _rates(Solver(model, scheme, lanes=1, **options), state)
        for a, b in zip(got, ref):
            assert np.allclose(a, b, rtol=1e-4, atol=1e-5 * np.abs(b).max()), options


def _general(solver):
    """``solver`` with the pair loops of a model of several materials (they read each neighbour's)."""
    solver.build = dataclasses.replace(solver.build, one_material=False)
    return solver


@pytest.mark.parametrize("scheme", [("riemann_sigma", "test1"), ("riemann_p", "pu", "linear", "consistent"),
                                    ("delta", "none", "quadratic", "consistent")])
def test_one_material_loops_give_the_general_rates(device, scheme):
    """A model of one material gets pair loops that read no material at a neighbour
    (`LoopBuild.one_material`, on CUDA); their rates equal those of the general loops, which read each
    neighbour's material index and constants, ghosts of a no-slip wall included, in a stressed state.
    The variants cover every use of a neighbour's material: its wave speeds (Riemann-sigma's and
    Riemann-p's interface states of one material, `riemann.solve_stress_one`, `solve_pressure_one`), its
    EOS (Riemann-p's MUSCL on p), the own-body factor of eq. 45 and the consistent sums of one material."""
    dx = 0.01
    x = lattice(12, 8, dx) + np.random.default_rng(3).uniform(-0.1, 0.1, (96, 2)) * dx
    model = block_model(x, dx, device, walls=[Wall(point=(0.0, 0.0), normal=(0.0, 1.0), no_slip=True)],
                        ghost_capacity=12 * 4)
    rng = np.random.default_rng(4)
    state = model.state(v=rng.normal(0.0, 0.1, x.shape), rho=STEEL.density * (1.0 + 1e-3 * rng.normal(size=len(x))))
    a = rng.normal(0.0, 1e7, (model.n_total, 2, 2))
    state.S.assign((0.5 * (a + a.transpose(0, 2, 1))).astype(np.float32))  # stressed, unequal densities and pressures
    one = Solver(model, get_scheme(*scheme))
    assert one.build.one_material == wp.get_device(device).is_cuda  # the CPU keeps the general loops
    one.build = dataclasses.replace(one.build, one_material=True)
    ref = _rates(_general(Solver(model, get_scheme(*scheme))), state)
    got = _rates(one, state)
    assert int(one.ghosts.count.numpy()[0]) >= 12
    for a, b in zip(got, ref):
        assert np.allclose(a, b, rtol=1e-6, atol=1e-6 * np.abs(b).max())


def test_a_model_of_two_materials_reads_each_neighbours(device):
    """With two materials the Solver builds the general loops; the one-material loops would give
    other rates there (aluminium read as steel across the interface), so the test above can tell them
    apart."""
    dx = 0.01
    x = lattice(12, 8, dx)
    n = len(x)
    material = (x[:, 0] > x[:, 0].mean()).astype(np.int32)
    steel, aluminium = STEEL, Material("aluminium", 2700.0, 67.5e9, 0.34)
    mass = np.where(material == 1, aluminium.density, steel.density) * dx * dx
    model = Model(x0=x, mass=mass, material=material, kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)),
                  materials=[steel, aluminium], dx=dx, h=1.5 * dx, device=device)
    state = model.state(v=np.random.default_rng(4).normal(0.0, 0.1, x.shape))
    general = Solver(model, get_scheme("riemann_sigma", "test1"))
    assert not general.build.one_material  # on the CPU for any model; the rule itself: the test below
    wrong = Solver(model, get_scheme("riemann_sigma", "test1"))
    wrong.build = dataclasses.replace(wrong.build, one_material=True)
    ref, got = _rates(general, state), _rates(wrong, state)
    assert not np.allclose(got[1], ref[1], rtol=1e-3, atol=1e-3 * np.abs(ref[1]).max())


def test_only_a_cuda_model_of_one_material_gets_the_one_material_loops():
    assert one_material_loops(1, is_cuda=True)
    assert not one_material_loops(2, is_cuda=True)
    assert not one_material_loops(1, is_cuda=False) and not one_material_loops(2, is_cuda=False)


@pytest.mark.parametrize("integrator", [i for i in INTEGRATORS if i != "leapfrog"])  # the leapfrog is fused only
@pytest.mark.parametrize("scheme", [("delta", "none"), ("riemann_sigma", "test2")])
def test_fused_step_equals_rates_then_advance(device, scheme, integrator):
    """The stepper advances inside the rates pass; the same steps with stored rates and a
    separate advance launch give the same state (prescribed particles and a wall included)."""
    dx = 0.01
    x = lattice(10, 8, dx)
    kind = np.where(x[:, 0] < 2 * dx, PRESCRIBED, FREE).astype(np.int32)
    model = block_model(x, dx, device, kind=kind, walls=[Wall(point=(0.0, 0.0), normal=(0.0, 1.0))],
                        ghost_capacity=40)
    v = np.random.default_rng(8).normal(0.0, 0.5, x.shape)
    out = {}
    for fused in (True, False):
        solver = Solver(model, get_scheme(*scheme), fused=fused, integrator=integrator)
        a, b = model.state(v=v), model.state()
        solver.set_dt(0.5 * solver.stable_dt(a))
        solver.advance(a, b, 4)
        out[fused] = [getattr(a, k).numpy()[: len(x)] for k in ("u", "v", "e", "p", "S")]
    for got, ref in zip(out[True], out[False]):
        assert np.allclose(got, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())


def _momentum(integrator):
    return "consistent" if integrator == "leapfrog" else "paper"  # the leapfrog takes the consistent sums


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_graph_replay_with_conditional_rebuilds_equals_direct_steps(device, integrator):
    """The captured double step (rebuild under wp.capture_if) replayed 200 times equals the same
    steps launched directly, list rebuilds during the replay included. On the CPU Warp records
    the capture (APIC) and replays the callback, so the path runs here too."""
    dx = 0.01
    x = lattice(12, 8, dx)
    model = block_model(x, dx, device, walls=[Wall(point=(0.0, 0.0), normal=(0.0, 1.0))], ghost_capacity=40)
    v = np.random.default_rng(1).normal(0.0, 200.0, x.shape)  # fast enough to rebuild during the run
    out = {}
    for graph in (False, True):
        solver = Solver(model, get_scheme("riemann_sigma", "test1", "linear", _momentum(integrator)), integrator=integrator)
        solver.use_graph = graph
        a, b = model.state(v=v), model.state()
        solver.set_dt(0.3 * solver.stable_dt(a))
        solver.advance(a, b, 400)
        out[graph] = a.x.numpy()[: len(x)], solver.neighbours.rebuilds()
    assert out[True][1] == out[False][1] >= 2  # the warm-up build and at least one during the run
    assert np.allclose(out[True][0], out[False][0], rtol=0, atol=1e-7)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("graph", [False, True])
def test_run_with_the_skin_list_equals_rebuilding_every_evaluation(device, graph, integrator):
    """Particles fast enough to leave the list's skin: the run that rebuilds only when the
    advance flags a displacement of skin/2 (and checks the host-written start state) equals,
    to round-off, the run that rebuilds before every evaluation (skin 0, fresh lists). It fails
    when the advance does not flag (stale lists lose pairs); under the extrapolated integrator,
    when the extrapolation does not test its midpoint."""
    dx = 0.01
    x = lattice(12, 8, dx)
    model = block_model(x, dx, device)
    v = np.random.default_rng(3).normal(0.0, 300.0, x.shape)
    out = {}
    for skin in (0.3, 0.0):
        solver = Solver(model, get_scheme("delta", "none", "linear", _momentum(integrator)), skin=skin,
                        integrator=integrator)
        solver.use_graph = graph
        a, b = model.state(v=v), model.state()
        solver.set_dt(0.3 * solver.stable_dt(a))
        for _ in range(3):  # separate advance calls: each starts from a state the host could have changed
            solver.advance(a, b, 60)
        out[skin] = a.x.numpy()[: len(x)], solver.neighbours.rebuilds()
    assert 3 <= out[0.3][1] < out[0.0][1]
    assert np.allclose(out[0.3][0], out[0.0][0], rtol=0, atol=1e-6 * dx)


def test_the_step_start_decision_serves_the_midpoint(device):
    """One rebuild decision per step: two particles rush head-on, a pair beyond the list radius
    at the build. After step 1 each is 0.21 dx from where the list was built (below skin/2 =
    0.225 dx), and step 2's midpoint brings them within 2h. The end-of-step look-ahead (plus
    dt/2 |U| = 0.105 dx) must rebuild at step 2's start: then the midpoint rates equal those of a
    fresh list (they fail without the look-ahead, the pair missing). A half step of dt/2 |U| >= skin/2,
    which no list kept for a whole step can serve, is reported as a stale list."""
    dx = 0.01
    x = lattice(12, 8, dx)
    A, B = 4 * 8 + 3, 7 * 8 + 5  # columns 4 and 7, rows 3 and 5: lattice offset (3, 2)
    h = 1.5 * dx  # block_model's
    radius = 2.0 * h
    e = (x[B] - x[A]) / np.linalg.norm(x[B] - x[A])
    x[B] = x[A] + (radius + 0.3 * h + 0.01 * dx) * e  # just beyond the list radius 2h + skin
    model = block_model(x, dx, device)
    assert model.h == h
    dt = 0.1 * h / STEEL.cl
    for step_dx, stale in ((0.21, False), (0.5, True)):
        v = np.zeros_like(x)
        v[A], v[B] = step_dx * dx / dt * e, -step_dx * dx / dt * e
        solver = Solver(model, get_scheme("delta"), fused=False)
        solver.set_dt(dt)
        a, b = model.state(v=v), model.state()
        solver.step(a, b)
        solver.step(b, a, check=False)
        lost = solver.neighbours.overflow()
        if stale:
            assert lost is not None and "half the list skin" in lost
            continue
        mid = solver.mid.x.numpy()
        assert np.linalg.norm(mid[A] - mid[B]) < radius - 0.1 * dx  # the pair is inside 2h at the midpoint
        got = [arr.numpy()[: len(x)].copy() for arr in (solver.rates.drho, solver.rates.dv, solver.rates.dS)]
        fresh = Solver(model, get_scheme("delta"), skin=0.0)
        ref = _rates(fresh, solver.mid)[:3]
        for g, r in zip(got, ref):
            assert np.allclose(g, r, rtol=1e-6, atol=1e-6 * np.abs(r).max())
        assert lost is None and solver.neighbours.rebuilds() == 2  # step 1's start (the first build) and step 2's
