"""Per-pair Riemann solvers against the exact 1D linear-elastic interface state."""

import functools

import numpy as np
import pytest
import warp as wp

from helpers import STEEL, block_model, exact, lattice, minmod_eq_48
from warpsph.sim.fields import mat42
from warpsph.physics.riemann import (muscl_pair, muscl_pair_vec2, muscl_pair_vec4, solve_pressure, solve_pressure_one, solve_stress, solve_stress_one)
from warpsph.schemes import get_scheme
from warpsph.schemes.base import MOMENTUM_OPTIONS, MUSCL_OPTIONS, QUADRATIC_SCHEMES
from warpsph.solver import Solver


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


@pytest.mark.parametrize("fluid", ["left", "right", "both"])
def test_fluid_sides_have_no_transverse_impedance(device, fluid):
    """A fluid side has Zt = 0: against a solid the shear traction is the fluid side's (the exact state of
    Zt_fluid -> 0); fluid against fluid, where the jump conditions leave it open, it is the mean of the two."""
    rng = np.random.default_rng(9)
    e, vL, sL, zL, vR, sR, zR = _random_states(64, rng)
    if fluid in ("left", "both"):
        zL[:, 1] = 0.0
    if fluid in ("right", "both"):
        zR[:, 1] = 0.0
    _, os_ = _run(device, e, vL, sL, zL, vR, sR, zR)
    t = np.stack([-e[:, 1], e[:, 0]], 1)
    for k in range(len(e)):
        tL, tR = sL[k] @ e[k], sR[k] @ e[k]
        un, sn = exact(vL[k] @ e[k], tL @ e[k], zL[k, 0], vR[k] @ e[k], tR @ e[k], zR[k, 0])
        ss = {"left": tL @ t[k], "right": tR @ t[k], "both": 0.5 * (tL + tR) @ t[k]}[fluid]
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


@wp.kernel
def _solve_one(e: wp.array(dtype=wp.vec2), vL: wp.array(dtype=wp.vec2), sL: wp.array(dtype=wp.mat22),
               rhoL: wp.array(dtype=float), vR: wp.array(dtype=wp.vec2), sR: wp.array(dtype=wp.mat22),
               rhoR: wp.array(dtype=float), c: wp.vec3, out_p: wp.array(dtype=wp.vec2), out_s: wp.array(dtype=wp.vec3)):
    k = wp.tid()
    ek = e[k]
    pL = -wp.dot(ek, sL[k] * ek)
    pR = -wp.dot(ek, sR[k] * ek)
    out_p[k] = solve_pressure_one(wp.dot(vL[k], ek), pL, rhoL[k], wp.dot(vR[k], ek), pR, rhoR[k], c[0], 1.0 / c[0])
    out_s[k] = solve_stress_one(ek, vL[k], sL[k], rhoL[k], vR[k], sR[k], rhoR[k], c[0], 1.0 / c[0], c[1])


@pytest.mark.parametrize("ct", [3200.0, 0.0])
def test_one_material_interface_states_are_exact(device, ct):
    """Both sides of one material (Z = rho c, unequal densities): the solves with the wave speeds divided
    out give the exact interface state, Riemann-p's with c = cl; a fluid (ct = 0) the mean shear traction."""
    rng = np.random.default_rng(11)
    n, cl = 64, 5900.0
    e, vL, sL, _, vR, sR, _ = _random_states(n, rng)
    rhoL, rhoR = rng.uniform(7000.0, 8600.0, n), rng.uniform(7000.0, 8600.0, n)
    arr = lambda a, t: wp.array(np.asarray(a, np.float32), dtype=t, device=device)  # noqa: E731
    op = wp.zeros(n, dtype=wp.vec2, device=device)
    os_ = wp.zeros(n, dtype=wp.vec3, device=device)
    wp.launch(_solve_one, dim=n, inputs=[arr(e, wp.vec2), arr(vL, wp.vec2), arr(sL, wp.mat22), arr(rhoL, float),
                                          arr(vR, wp.vec2), arr(sR, wp.mat22), arr(rhoR, float), wp.vec3(cl, ct, 0.0),
                                          op, os_], device=device)
    op, os_ = op.numpy().astype(np.float64), os_.numpy().astype(np.float64)
    t = np.stack([-e[:, 1], e[:, 0]], 1)
    for k in range(n):
        tL, tR = sL[k] @ e[k], sR[k] @ e[k]
        un, sn = exact(vL[k] @ e[k], tL @ e[k], rhoL[k] * cl, vR[k] @ e[k], tR @ e[k], rhoR[k] * cl)
        if ct > 0.0:
            _, ss = exact(vL[k] @ t[k], tL @ t[k], rhoL[k] * ct, vR[k] @ t[k], tR @ t[k], rhoR[k] * ct)
        else:
            ss = 0.5 * (tL + tR) @ t[k]
        assert np.allclose(op[k], [un, -sn], rtol=1e-4, atol=1e-3 * max(1, abs(sn) * 1e-6))
        assert np.isclose(os_[k, 0], un, rtol=1e-4, atol=1e-5)
        assert np.allclose(os_[k, 1:], sn * e[k] + ss * t[k], rtol=1e-4, atol=1e2)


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
def _muscl_pairs(phi: wp.array(dtype=wp.vec2), s: wp.array(dtype=wp.vec2), out: wp.array(dtype=wp.vec2)):
    k = wp.tid()
    out[k] = muscl_pair(phi[k][0], s[k][0], phi[k][1], s[k][1])


@functools.cache
def _muscl_pair_fields(mask: tuple):
    pair_vec4 = muscl_pair_vec4(tuple(bool(m) for m in mask))

    @wp.kernel
    def fields(v: wp.array(dtype=wp.mat22), gv: wp.array(dtype=wp.mat22), sig: wp.array(dtype=mat42),
               gs: wp.array(dtype=mat42), d: wp.array(dtype=wp.vec2), out_v: wp.array(dtype=wp.mat22),
               out_s: wp.array(dtype=mat42)):
        k = wp.tid()
        i = 2 * k
        out_v[k] = muscl_pair_vec2(v[k][0], gv[i], v[k][1], gv[i + 1], d[k])
        sL, sR = pair_vec4(wp.vec4(sig[k][0, 0], sig[k][1, 0], sig[k][2, 0], sig[k][3, 0]), gs[i],
                           wp.vec4(sig[k][0, 1], sig[k][1, 1], sig[k][2, 1], sig[k][3, 1]), gs[i + 1], d[k])
        out_s[k] = mat42(sL[0], sR[0], sL[1], sR[1], sL[2], sR[2], sL[3], sR[3])

    return fields


def test_muscl_pair_is_eq_46_to_48(device):
    """Both sides of a pair's reconstruction (one shared minmod interval) against eq. 46-48 as the paper
    writes them, on every sign combination of slope and difference, equal and zero arguments."""
    rng = np.random.default_rng(48)
    v = np.concatenate([rng.normal(size=60), [0.0, -0.0, 1.0, -1.0, 2.5, -2.5]]).astype(np.float32)
    phi_j, s_i, s_j = (x.ravel() for x in np.meshgrid(v, v, v[::3]))
    phi_i = rng.normal(size=phi_j.size).astype(np.float32) * (rng.uniform(size=phi_j.size) < 0.8)
    phi = np.stack([phi_i, phi_j], 1)
    out = wp.zeros(phi_i.size, dtype=wp.vec2, device=device)
    wp.launch(_muscl_pairs, phi_i.size, inputs=[wp.array(phi, dtype=wp.vec2, device=device),
              wp.array(np.stack([s_i, s_j], 1), dtype=wp.vec2, device=device), out], device=device)
    # the slopes are grad . d; side j's is taken towards -d (eq. 47 from j's side)
    ref_L = phi_i + minmod_eq_48(s_i, phi_j - phi_i)
    ref_R = phi_j + minmod_eq_48(-s_j, phi_i - phi_j)
    got = out.numpy()
    np.testing.assert_array_equal(got[:, 0], ref_L)
    np.testing.assert_array_equal(got[:, 1], ref_R)


@pytest.mark.parametrize("mask", [(1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 0.0, 1.0), (1.0, 1.0, 1.0, 0.0)])
def test_muscl_pair_fields_are_eq_46_to_48(device, mask):
    """The vector (velocity) and stress-vector forms, slopes from gradient matrices along d, against eq.
    46-48 per component; a zero in the stress mask (test2's sigma_xy, test1's sigma_zz) keeps that
    component first order."""
    rng = np.random.default_rng(46)
    n = 500
    v = rng.normal(size=(n, 2, 2)).astype(np.float32)  # [pair, side, component]; sigma: [pair, component, side]
    gv = rng.normal(size=(2 * n, 2, 2)).astype(np.float32)
    sig = rng.normal(size=(n, 4, 2)).astype(np.float32)
    gs = rng.normal(size=(2 * n, 4, 2)).astype(np.float32)
    d = rng.normal(size=(n, 2)).astype(np.float32)
    out_v = wp.zeros(n, dtype=wp.mat22, device=device)
    out_s = wp.zeros(n, dtype=mat42, device=device)
    wp.launch(_muscl_pair_fields(mask), n, inputs=[wp.array(v, dtype=wp.mat22, device=device),
              wp.array(gv, dtype=wp.mat22, device=device), wp.array(sig, dtype=mat42, device=device),
              wp.array(gs, dtype=mat42, device=device), wp.array(d, dtype=wp.vec2, device=device),
              out_v, out_s], device=device)
    got_v = out_v.numpy().transpose(0, 2, 1)  # rows phi_L, phi_R -> [pair, component, side]
    for phi, grad, got, m in ((v.transpose(0, 2, 1), gv, got_v, np.ones(2)), (sig, gs, out_s.numpy(), np.array(mask))):
        s_i = np.einsum("kab,kb->ka", grad[0::2], d)
        s_j = np.einsum("kab,kb->ka", grad[1::2], d)
        ref_L = phi[..., 0] + m * minmod_eq_48(s_i, phi[..., 1] - phi[..., 0])
        ref_R = phi[..., 1] + m * minmod_eq_48(-s_j, phi[..., 0] - phi[..., 1])
        # the kernels' slopes are grad . d in float32 with fused multiply-adds: round-off
        np.testing.assert_allclose(got[..., 0], ref_L, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(got[..., 1], ref_R, rtol=1e-6, atol=1e-6)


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
