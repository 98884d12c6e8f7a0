import numpy as np
import pytest

from helpers import STEEL, block_model, lattice
from warpsph.schemes import get_scheme
from warpsph.solver import Solver

G = np.array([[0.8, -1.3], [0.45, -0.6]])
g_rho = np.array([3000.0, -2000.0])  # kg/m^4: large enough for float32 densities of 7800


@pytest.mark.parametrize("jitter", [0.0, 0.15])
def test_renormalised_gradients_of_linear_fields_are_exact(device, jitter):
    dx = 0.01
    x = lattice(16, 12, dx)
    x += np.random.default_rng(3).uniform(-jitter, jitter, x.shape) * dx  # disordered particles too
    model = block_model(x, dx, device)
    state = model.state(v=x @ G.T, rho=STEEL.density + x @ g_rho)
    state.x.assign(np.concatenate([x, np.zeros((model.n_total - len(x), 2))]).astype(np.float32))
    solver = Solver(model, get_scheme("riemann_sigma", "test1"))  # needs grad rho, grad U and grad sigma
    solver.evaluate(state)
    grad_v = solver.scratch.grad_v.numpy()
    grad_rho = solver.scratch.grad_rho.numpy()
    L = solver.scratch.L.numpy()
    # interior (full support): exact to round-off; L close to the identity on a lattice
    inner = np.all((x > 3 * dx) & (x < np.array([13, 9]) * dx), axis=1)
    assert np.allclose(grad_v[inner], G, atol=2e-4)
    assert np.allclose(grad_rho[inner], g_rho, rtol=2e-3)
    if jitter == 0:  # lattice: L near the identity (volumes vary with rho by up to 6 % here)
        assert np.allclose(L[inner], np.eye(2), atol=0.07)
    # edges and corners: still exact for linear fields wherever the guard did not clamp L ...
    unclamped = np.linalg.eigvalsh(L).max(axis=1) < 3.99
    assert unclamped.sum() > 0.9 * len(x)
    assert np.allclose(grad_v[unclamped], G, atol=5e-4)
    # ... and bounded where it did (corners of the disordered block): no amplification
    norms = np.linalg.norm(grad_v, axis=(1, 2))
    assert np.all(np.isfinite(norms)) and norms.max() < 1.5 * np.linalg.norm(G)


def test_quadratic_fit_is_exact_for_quadratic_fields_up_to_the_free_surface(device):
    """The linear fit sees a bending strain at the centroid of a truncated support; the
    quadratic fit gives grad U of a quadratic velocity field on every edge particle too."""
    dx = 0.01
    x = lattice(16, 8, dx)
    X, Y = x[:, 0] / dx, x[:, 1] / dx
    v = np.stack([X * Y + 0.3 * X * X, 0.5 * Y * Y - X * Y], axis=1)  # m/s
    exact = np.stack([np.stack([Y + 0.6 * X, X], 1), np.stack([-Y, Y - X], 1)], axis=1) / dx  # d v_a / d x_b
    err = {}
    for gradient in ("linear", "quadratic"):
        model = block_model(x, dx, device)
        solver = Solver(model, get_scheme("delta", "none", gradient))
        solver.evaluate(model.state(v=v))
        err[gradient] = np.abs(solver.scratch.grad_v.numpy()[: len(x)] - exact).max(axis=(1, 2))
    edge = ~np.all((x > 3 * dx) & (x < np.array([13, 5]) * dx), axis=1)
    scale = np.abs(exact).max()
    assert err["quadratic"].max() < 2e-3 * scale  # every particle, corners included
    assert err["linear"][edge].max() > 0.05 * scale  # the error the quadratic fit removes


def test_a_fluid_keeps_the_linear_fit(device):
    """The quadratic fit is a solid's: a fluid particle's grad U, L and K are the linear fit's (K = 0), where
    the fit on the same support differs from it by tens of per cent (the block's edges, a quadratic field).
    Water under the quadratic fit blew the wedge up at 0.17 ms (H/dx = 3)."""
    from warpsph.sim.model import Material

    water = Material("water", 1000.0, sound_speed=1480.0, fluid=True)
    dx = 0.01
    x = lattice(16, 8, dx)
    X, Y = x[:, 0] / dx, x[:, 1] / dx
    v = np.stack([X * Y + 0.3 * X * X, 0.5 * Y * Y - X * Y], axis=1)
    out = {}
    for name, material in (("water", water), ("steel", STEEL)):
        for gradient in ("linear", "quadratic"):
            model = block_model(x, dx, device, material=material)
            solver = Solver(model, get_scheme("delta", "none", gradient))
            solver.evaluate(model.state(v=v))
            sc = solver.scratch
            out[name, gradient] = (sc.grad_v.numpy()[: len(x)], sc.L.numpy()[: len(x)], sc.K.numpy()[: len(x)])
    for a, b in zip(out["water", "quadratic"], out["water", "linear"]):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6 * np.abs(b).max())
    assert np.all(out["water", "quadratic"][2] == 0.0)
    steel_change = np.abs(out["steel", "quadratic"][0] - out["steel", "linear"][0]).max()
    assert steel_change > 0.05 * np.abs(out["steel", "linear"][0]).max()  # the fit the fluid does not take


@pytest.mark.parametrize("muscl", ["test1", "test2"])
def test_stress_gradients_of_linear_fields_are_exact_in_the_rows_the_scheme_reads(device, muscl):
    """grad sigma of a linear stress field, exact in the interior in the rows the MUSCL variant reconstructs
    (test1 sigma_xx, yy and xy; test2 xx, yy and zz); the rows left out of `Scheme.sigma_rows` are not summed."""
    dx = 0.01
    x = lattice(16, 12, dx)
    model = block_model(x, dx, device)
    state = model.state(rho=STEEL.density + x @ g_rho)
    gS = np.array([[[2e8, -1e8], [0.5e8, 3e8]], [[0.5e8, 3e8], [-1.5e8, 0.7e8]]])  # dS_ab/dx_c [Pa/m], S symmetric
    S = np.zeros((model.n_total, 2, 2), np.float32)
    S[: len(x)] = np.einsum("abc,nc->nab", gS, x)
    state.S.assign(S)
    scheme = get_scheme("riemann_sigma", muscl)
    solver = Solver(model, scheme)
    solver.evaluate(state)
    p = state.p.numpy()[: len(x)]
    gp = np.linalg.lstsq(np.c_[x, np.ones(len(x))], p, rcond=None)[0][:2]  # p is linear in rho, so in x
    exact = np.stack([gS[0, 0] - gp, gS[1, 1] - gp, gS[0, 1], -(gS[0, 0] + gS[1, 1]) - gp])  # rows xx, yy, xy, zz
    grad_sigma = solver.scratch.grad_sigma.numpy()[: len(x)]
    inner = np.all((x > 3 * dx) & (x < np.array([13, 9]) * dx), axis=1)
    read = [0, 1, 2] if muscl == "test1" else [0, 1, 3]  # the components the variant reconstructs (SPEC)
    scale = np.abs(exact).max()
    assert np.abs(grad_sigma[inner][:, read] - exact[read]).max() < 2e-3 * scale
    assert np.all(grad_sigma[:, [r for r in range(4) if r not in scheme.sigma_rows]] == 0.0)
