"""Per-pair Riemann solvers against the exact 1D linear-elastic interface state."""

import numpy as np
import pytest
import warp as wp

from helpers import STEEL, block_model, lattice
from warpsph.riemann import minmod, solve_pressure, solve_stress
from warpsph.schemes import MOMENTUM_OPTIONS, MUSCL_OPTIONS, QUADRATIC_SCHEMES, get_scheme
from warpsph.solver import Solver


def exact(uL, sL, ZL, uR, sR, ZR):
    """Solve the jump conditions s*-sL = ZL (u*-uL), sR-s* = -ZR (uR-u*) as a linear system."""
    A = np.array([[-ZL, 1.0], [ZR, 1.0]])
    b = np.array([sL - ZL * uL, sR + ZR * uR])
    return np.linalg.solve(A, b)  # (u*, s*)


@wp.kernel
def _solve(e: wp.array(dtype=wp.vec2), vL: wp.array(dtype=wp.vec2), sL: wp.array(dtype=wp.mat22),
           zL: wp.array(dtype=wp.vec2), vR: wp.array(dtype=wp.vec2), sR: wp.array(dtype=wp.mat22),
           zR: wp.array(dtype=wp.vec2), out_p: wp.array(dtype=wp.vec2), out_s: wp.array(dtype=wp.vec3)):
    k = wp.tid()
    ek = e[k]
    pL = -wp.dot(ek, sL[k] * ek)
    pR = -wp.dot(ek, sR[k] * ek)
    out_p[k] = solve_pressure(wp.dot(vL[k], ek), pL, zL[k][0], wp.dot(vR[k], ek), pR, zR[k][0])
    out_s[k] = solve_stress(ek, vL[k], sL[k], zL[k][0], zL[k][1], vR[k], sR[k], zR[k][0], zR[k][1])


def _random_states(n, rng):
    ang = rng.uniform(0, 2 * np.pi, n)
    e = np.stack([np.cos(ang), np.sin(ang)], 1)
    def sym():
        a = rng.normal(scale=1e7, size=(n, 2, 2))
        return 0.5 * (a + a.transpose(0, 2, 1))
    # unequal impedances (steel against aluminium-like), longitudinal and transverse
    zL = np.stack([rng.uniform(2e7, 5e7, n), rng.uniform(0.5e7, 2e7, n)], 1)
    zR = np.stack([rng.uniform(1e7, 5e7, n), rng.uniform(0.5e7, 2e7, n)], 1)
    return e, rng.normal(size=(n, 2)), sym(), zL, rng.normal(size=(n, 2)), sym(), zR


def _run(device, e, vL, sL, zL, vR, sR, zR):
    n = len(e)
    arr = lambda a, t: wp.array(np.asarray(a, np.float32), dtype=t, device=device)  # noqa: E731
    op = wp.zeros(n, dtype=wp.vec2, device=device)
    os_ = wp.zeros(n, dtype=wp.vec3, device=device)
    wp.launch(_solve, dim=n, inputs=[arr(e, wp.vec2), arr(vL, wp.vec2), arr(sL, wp.mat22), arr(zL, wp.vec2),
                                      arr(vR, wp.vec2), arr(sR, wp.mat22), arr(zR, wp.vec2), op, os_], device=device)
    return op.numpy().astype(np.float64), os_.numpy().astype(np.float64)


def test_interface_states_are_exact(device):
    rng = np.random.default_rng(5)
    e, vL, sL, zL, vR, sR, zR = _random_states(64, rng)
    op, os_ = _run(device, e, vL, sL, zL, vR, sR, zR)
    t = np.stack([-e[:, 1], e[:, 0]], 1)
    for k in range(len(e)):
        tL, tR = sL[k] @ e[k], sR[k] @ e[k]
        un, sn = exact(vL[k] @ e[k], tL @ e[k], zL[k, 0], vR[k] @ e[k], tR @ e[k], zR[k, 0])
        us, ss = exact(vL[k] @ t[k], tL @ t[k], zL[k, 1], vR[k] @ t[k], tR @ t[k], zR[k, 1])
        assert np.allclose(op[k], [un, -sn], rtol=1e-4, atol=1e-3 * max(1, abs(sn) * 1e-6))
        assert np.isclose(os_[k, 0], un, rtol=1e-4, atol=1e-5)
        assert np.allclose(os_[k, 1:], sn * e[k] + ss * t[k], rtol=1e-4, atol=1e2)


def test_equal_states_give_the_mean_and_swap_mirrors(device):
    rng = np.random.default_rng(8)
    e, vL, sL, zL, vR, sR, zR = _random_states(32, rng)
    # equal states: no dissipation, the interface state is the state itself
    op, os_ = _run(device, e, vL, sL, zL, vL, sL, zL)
    assert np.allclose(op[:, 0], np.sum(vL * e, 1), atol=1e-5)
    assert np.allclose(os_[:, 1:], np.einsum("nij,nj->ni", sL, e), rtol=1e-4, atol=1e2)
    # swapping i and j (e -> -e): same traction scalar, mirrored velocity and traction vector
    a_p, a_s = _run(device, e, vL, sL, zL, vR, sR, zR)
    b_p, b_s = _run(device, -e, vR, sR, zR, vL, sL, zL)
    assert np.allclose(b_p[:, 0], -a_p[:, 0], rtol=1e-4, atol=1e-5)
    assert np.allclose(b_p[:, 1], a_p[:, 1], rtol=1e-4, atol=1e2)
    assert np.allclose(b_s[:, 1:], -a_s[:, 1:], rtol=1e-4, atol=1e2)


def test_two_bars_meeting_compress(device):
    Z, V = 4.6e7, 3.0
    e = np.array([[1.0, 0.0]])
    zero = np.zeros((1, 2, 2))
    z = np.array([[Z, Z / 2]])
    op, os_ = _run(device, e, [[V, 0.0]], zero, z, [[-V, 0.0]], zero, z)
    assert abs(op[0, 0]) < 1e-6 and np.isclose(op[0, 1], Z * V, rtol=1e-5)  # p* = +ZV
    assert np.isclose(os_[0, 1], -Z * V, rtol=1e-5)  # sigma*_NN = -ZV (compression)


ALL = [(s, m, "linear", mom) for s, ms in MUSCL_OPTIONS.items() for m in ms for mom in MOMENTUM_OPTIONS]
ALL += [(s, m, "quadratic", mom) for s in QUADRATIC_SCHEMES for m in MUSCL_OPTIONS[s] for mom in MOMENTUM_OPTIONS]


@wp.kernel
def _minmod(a: wp.array(dtype=float), b: wp.array(dtype=float), out: wp.array(dtype=float)):
    k = wp.tid()
    out[k] = minmod(a[k], b[k])


def test_minmod_is_eq_48(device):
    """minmod against eq. 48 as the paper writes it, max(0, min(a, b)) + min(0, max(a, b)), on every
    sign combination, equal and zero arguments."""
    rng = np.random.default_rng(48)
    v = np.concatenate([rng.normal(size=200), [0.0, -0.0, 1.0, -1.0, 2.5, -2.5]]).astype(np.float32)
    a, b = (x.ravel() for x in np.meshgrid(v, v))
    out = wp.zeros(a.size, dtype=float, device=device)
    wp.launch(_minmod, a.size, inputs=[wp.array(a, device=device), wp.array(b, device=device), out], device=device)
    ref = np.maximum(0.0, np.minimum(a, b)) + np.minimum(0.0, np.maximum(a, b))
    np.testing.assert_array_equal(out.numpy(), ref)


@pytest.mark.parametrize("scheme,muscl,gradient,momentum", ALL)
def test_total_momentum_is_conserved(device, scheme, muscl, gradient, momentum):
    """Free, disordered, stressed, moving body: the pair forces sum to zero."""
    rng = np.random.default_rng(11)
    dx = 0.01
    x = lattice(12, 9, dx) + rng.uniform(-0.1, 0.1, (108, 2)) * dx
    model = block_model(x, dx, device)
    state = model.state(v=rng.normal(size=x.shape), rho=STEEL.density * (1 + 1e-3 * rng.normal(size=len(x))))
    state.x.assign(np.concatenate([x, np.zeros((model.n_total - len(x), 2))]).astype(np.float32))
    S = rng.normal(scale=1e7, size=(len(x), 2, 2))
    state.S.assign((0.5 * (S + S.transpose(0, 2, 1))).astype(np.float32))
    solver = Solver(model, get_scheme(scheme, muscl, gradient, momentum))
    solver.evaluate(state)
    f = model.mass_host[:, None] * solver.rates.dv.numpy()[: len(x)]
    assert np.linalg.norm(f.sum(axis=0)) < 1e-5 * np.abs(f).sum()
    # mass is constant by construction; the density rates are finite
    assert np.all(np.isfinite(solver.rates.drho.numpy()[: len(x)]))
