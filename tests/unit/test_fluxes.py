"""Each scheme's pair flux (what neighbour j adds to particle i's rates) against the paper's equations
written out in numpy, on random pairs: MUSCL reconstruction of the fields each variant names (eq. 46-48),
the exact linear interface state of the reconstructed sides, and the continuity and momentum terms of
eq. 16-18, 21, 28-29 and 42-43, with the consistent sums of docs/PHYSICS.md. The states are far from
uniform and the slopes large, so that the limiter is active for some pairs and not for others, and a
field reconstructed or not (the density under test1, sigma_xy under test2) changes the interface state.
Then the whole rates pass on an affine velocity field, whose rates are exact.
"""

import functools

import numpy as np
import pytest
import warp as wp

from helpers import STEEL, block_model, exact, lattice, minmod_eq_48
from warpsph.sim.fields import PairParams, Particle, mat42
from warpsph.sim.model import Material
from warpsph.schemes import get_scheme
from warpsph.schemes.base import MOMENTUM_OPTIONS, MUSCL_OPTIONS, QUADRATIC_SCHEMES
from warpsph.solver import Solver

ALU = Material("aluminium", 2700.0, 70e9, 0.33)
WATER = Material("water", 1000.0, sound_speed=1480.0, fluid=True)
ALPHA, DELTA, H = 0.5, 0.1, 1.5e-3
VARIANTS = [(s, m, mom) for s, ms in MUSCL_OPTIONS.items() for m in ms for mom in MOMENTUM_OPTIONS]


@functools.cache
def _flux_kernel(scheme):
    flux = scheme.flux(False)

    @wp.kernel(module="unique")
    def pair_fluxes(a: wp.array(dtype=Particle), b: wp.array(dtype=Particle), x_ji: wp.array(dtype=wp.vec2),
                    gW: wp.array(dtype=wp.vec2), Vj: wp.array(dtype=float), prm: PairParams,
                    drho: wp.array(dtype=float), acc: wp.array(dtype=wp.vec2), face: wp.array(dtype=wp.vec2)):
        k = wp.tid()
        r = wp.length(x_ji[k])
        fl = wp.static(flux)(a[k], b[k], x_ji[k], r, 1.0 / r, gW[k], Vj[k], prm)
        drho[k] = fl.drho
        acc[k] = fl.acc
        face[k] = fl.face_dv

    return pair_fluxes


def _sym(rng, n, scale):
    a = rng.normal(scale=scale, size=(n, 2, 2))
    return 0.5 * (a + a.transpose(0, 2, 1))


def _side(rng, n, mats, dx):
    """Random fields of n particles, materials drawn from ``mats``; slopes of a few percent per dx."""
    which = rng.integers(0, len(mats), n)
    rho0 = np.array([mats[w].density for w in which])
    L = np.eye(2) + rng.normal(scale=0.1, size=(n, 2, 2))
    return dict(material=which, rho=rho0 * (1 + 0.01 * rng.normal(size=n)), v=rng.normal(size=(n, 2)),
                p=rng.normal(scale=1e7, size=n), S=_sym(rng, n, 1e7), L=L,
                grad_rho=rng.normal(scale=0.02 / dx, size=(n, 2)) * rho0[:, None],
                grad_p=rng.normal(scale=1e7 / dx, size=(n, 2)), grad_v=rng.normal(scale=1.0 / dx, size=(n, 2, 2)),
                grad_sigma=rng.normal(scale=1e7 / dx, size=(n, 4, 2)))


def _particles(side, mats, device):
    out = []
    for k in range(len(side["rho"])):
        q = Particle()
        q.v = wp.vec2(*side["v"][k])
        q.rho, q.p = float(side["rho"][k]), float(side["p"][k])
        q.S = wp.mat22(*side["S"][k].ravel())
        q.material = int(side["material"][k])
        q.props = mats[side["material"][k]].props()
        q.L = wp.mat22(*side["L"][k].ravel())
        q.grad_rho, q.grad_p = wp.vec2(*side["grad_rho"][k]), wp.vec2(*side["grad_p"][k])
        q.grad_v_slope = wp.mat22(*side["grad_v"][k].ravel())
        q.grad_sigma = mat42(*side["grad_sigma"][k].ravel())
        out.append(q)
    return wp.array(out, dtype=Particle, device=device)


def _sigma4(p, S):
    return np.array([S[0, 0] - p, S[1, 1] - p, S[0, 1], -(S[0, 0] + S[1, 1]) - p])


def _tensor(s4):
    return np.array([[s4[0], s4[2]], [s4[2], s4[1]]])


def _muscl(phi_i, s_i, phi_j, s_j):
    """Eq. 46-48 from both sides of a pair: s = the side's gradient . d, d = x_ji / 2 (j's towards -d)."""
    return phi_i + minmod_eq_48(s_i, phi_j - phi_i), phi_j + minmod_eq_48(-s_j, phi_i - phi_j)


def _reference(scheme, muscl, momentum, a, b, x_ji, gW, Vj, mats):
    """(drho, acc, face_dv) of one pair in float64, from the paper's equations."""
    mi, mj = mats[a["material"]], mats[b["material"]]
    r = np.linalg.norm(x_ji)
    e, t, d = x_ji / r, np.array([-x_ji[1], x_ji[0]]) / r, 0.5 * x_ji
    sig_i, sig_j = a["S"] - a["p"] * np.eye(2), b["S"] - b["p"] * np.eye(2)
    consistent = momentum == "consistent" and a["material"] == b["material"]
    solid_pair = consistent and not mi.fluid  # the consistent momentum: pairs of one solid; a fluid's is the paper's
    vbar = 0.5 * (a["v"] + b["v"])
    if scheme in ("plain", "delta"):
        drho = 0.0 if consistent else -a["rho"] * (b["v"] - a["v"]) @ gW * Vj  # eq. 16's first sum
        if solid_pair:
            acc = (sig_i @ (a["L"] @ gW) - sig_j @ (b["L"] @ -gW)) * Vj / a["rho"]
        else:
            acc = (sig_i + sig_j) @ gW * Vj / a["rho"]  # eq. 17
        if scheme == "delta":
            z = mi.c0 * mi.density
            if a["material"] == b["material"]:  # the diffusion within a material only
                psi = 2 * (b["rho"] - a["rho"]) * x_ji / r**2 - (a["grad_rho"] + b["grad_rho"])  # eq. 18
                drho += DELTA * H * mi.c0 * psi @ gW * Vj
            else:  # two materials: the viscosity with the impedances' harmonic mean
                z = 2 * z * mj.c0 * mj.density / (z + mj.c0 * mj.density)
            pi = (b["v"] - a["v"]) @ x_ji / r**2  # eq. 21
            acc = acc + ALPHA * H * z / a["rho"] * pi * gW * Vj
        return drho, acc, np.zeros(2)
    vL, vR, rhoL, rhoR = a["v"], b["v"], a["rho"], b["rho"]
    if muscl != "none":
        vL, vR = _muscl(a["v"], a["grad_v"] @ d, b["v"], b["grad_v"] @ d)
    if scheme == "riemann_p":
        pL, pR = a["p"], b["p"]
        if muscl == "pu":
            pL, pR = _muscl(a["p"], a["grad_p"] @ d, b["p"], b["grad_p"] @ d)
            rhoL, rhoR = mi.density + pL / mi.c0**2, mj.density + pR / mj.c0**2  # eq. 13 inverted
        u, s = exact(vL @ e, -pL, rhoL * mi.c0, vR @ e, -pR, rhoR * mj.c0)
        p_star = -s
        if solid_pair:
            acc = (sig_i @ (a["L"] @ gW) - sig_j @ (b["L"] @ -gW)) * Vj / a["rho"]
            acc = acc - 2 * (p_star - 0.5 * (a["p"] + b["p"])) * gW * Vj / a["rho"]
            drho = -2 * a["rho"] * (u * e - vbar) @ gW * Vj
        elif consistent:  # a fluid: eq. 29, the continuity's consistent part
            acc = -2 * p_star * gW * Vj / a["rho"]
            drho = -2 * a["rho"] * (u * e - vbar) @ gW * Vj
        else:
            acc = -2 * p_star * gW * Vj / a["rho"]  # eq. 29
            if not (mi.fluid or mj.fluid):
                acc = acc + (a["S"] + b["S"]) @ gW * Vj / a["rho"]
            drho = -2 * a["rho"] * (u * e - a["v"]) @ gW * Vj  # eq. 28
        return drho, acc, (u - vbar @ e) * e
    sL, sR = _sigma4(a["p"], a["S"]), _sigma4(b["p"], b["S"])
    if muscl == "test1":  # every stress component and the density
        rhoL, rhoR = _muscl(a["rho"], a["grad_rho"] @ d, b["rho"], b["grad_rho"] @ d)
        sL, sR = _muscl(sL, a["grad_sigma"] @ d, sR, b["grad_sigma"] @ d)
    if muscl == "test2":  # the normal stresses only; the density from the reconstructed pressure
        rL, rR = _muscl(sL, a["grad_sigma"] @ d, sR, b["grad_sigma"] @ d)
        keep = np.array([True, True, False, True])
        sL, sR = np.where(keep, rL, sL), np.where(keep, rR, sR)
        rhoL = mi.density - (sL[0] + sL[1] + sL[3]) / 3 / mi.c0**2
        rhoR = mj.density - (sR[0] + sR[1] + sR[3]) / 3 / mj.c0**2
    tL, tR = _tensor(sL) @ e, _tensor(sR) @ e
    un, sn = exact(vL @ e, tL @ e, rhoL * mi.cl, vR @ e, tR @ e, rhoR * mj.cl)
    if mi.ct + mj.ct > 0:
        _, st = exact(vL @ t, tL @ t, rhoL * mi.ct, vR @ t, tR @ t, rhoR * mj.ct)
    else:  # two fluids: no shear wave, the mean shear traction (`physics.riemann.solve_stress`)
        st = 0.5 * (tL @ t + tR @ t)
    traction = sn * e + st * t
    if solid_pair:
        acc = (sig_i @ (a["L"] @ gW) - sig_j @ (b["L"] @ -gW)) * Vj / a["rho"]
        acc = acc + 2 * (gW @ e) * Vj / a["rho"] * (traction - 0.5 * (sig_i + sig_j) @ e)
        drho = -2 * a["rho"] * (un * e - vbar) @ gW * Vj
    elif consistent:  # a fluid: eq. 43, the continuity's consistent part
        acc = 2 * (gW @ e) * Vj / a["rho"] * traction
        drho = -2 * a["rho"] * (un * e - vbar) @ gW * Vj
    else:
        acc = 2 * (gW @ e) * Vj / a["rho"] * traction  # eq. 43
        drho = -2 * a["rho"] * (un * e - a["v"]) @ gW * Vj  # eq. 42
    return drho, acc, (un - vbar @ e) * e


@pytest.mark.parametrize("scheme,muscl,momentum", VARIANTS)
def test_pair_flux_is_the_papers(device, scheme, muscl, momentum):
    rng = np.random.default_rng(43)
    n, dx = 200, 1e-3
    mats = [STEEL, ALU, WATER]
    A, B = _side(rng, n, mats[:2], dx), _side(rng, n, mats[:2], dx)
    B["material"][: n // 2] = A["material"][: n // 2]  # half the pairs of one material (the consistent sums)
    for side in (A, B):  # a quarter of water against water (the consistent continuity, the paper's momentum)
        water = _side(rng, n // 4, [WATER], dx)
        for key, val in water.items():
            side[key][: n // 4] = val
        side["material"][: n // 4] = 2
    ang = rng.uniform(0, 2 * np.pi, n)
    x_ji = dx * rng.uniform(0.5, 2.0, n)[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
    gW = -rng.uniform(1e5, 1e6, n)[:, None] * x_ji  # grad_i W_ij = -F x_ji, F > 0
    Vj = rng.uniform(0.8, 1.2, n) * dx * dx
    prm = PairParams()
    prm.h, prm.radius, prm.alpha, prm.delta = H, 2 * H, ALPHA, DELTA
    f32 = lambda v, t: wp.array(np.asarray(v, np.float32), dtype=t, device=device)  # noqa: E731
    out = wp.zeros(n, dtype=float, device=device), wp.zeros(n, dtype=wp.vec2, device=device), \
        wp.zeros(n, dtype=wp.vec2, device=device)
    # the float32 states, read back, are the reference's inputs: the comparison measures the flux, not the rounding
    A32, B32 = ({k: np.asarray(v, np.float32).astype(np.float64) if k != "material" else v for k, v in s.items()}
                for s in (A, B))
    x32, g32, V32 = (np.asarray(v, np.float32).astype(np.float64) for v in (x_ji, gW, Vj))
    wp.launch(_flux_kernel(get_scheme(scheme, muscl, "linear", momentum)), n,
              inputs=[_particles(A32, mats, device), _particles(B32, mats, device), f32(x32, wp.vec2), f32(g32, wp.vec2),
                      f32(V32, float), prm, *out], device=device)
    drho, acc, face = (o.numpy().astype(np.float64) for o in out)
    for k in range(n):
        pick = lambda s: {key: val[k] for key, val in s.items()}  # noqa: E731
        r_drho, r_acc, r_face = _reference(scheme, muscl, momentum, pick(A32), pick(B32), x32[k], g32[k], V32[k], mats)
        # scales: the pair's largest terms (a sum of products of large magnitudes cancels to small ones)
        acc_scale = (np.abs(A32["p"][k]) + np.abs(B32["p"][k]) + 1e7) * np.linalg.norm(g32[k]) * V32[k] / A32["rho"][k]
        drho_scale = A32["rho"][k] * np.linalg.norm(g32[k]) * V32[k] * 3.0
        assert abs(drho[k] - r_drho) < 1e-5 * abs(r_drho) + 2e-4 * drho_scale, (k, drho[k], r_drho)
        np.testing.assert_allclose(acc[k], r_acc, rtol=1e-5, atol=2e-4 * acc_scale, err_msg=str(k))
        np.testing.assert_allclose(face[k], r_face, atol=1e-4, err_msg=str(k))


AFFINE = [(s, m, "linear", mom) for s, m, mom in VARIANTS]
AFFINE += [(s, m, "quadratic", mom) for s in QUADRATIC_SCHEMES for m in MUSCL_OPTIONS[s] for mom in MOMENTUM_OPTIONS]


@pytest.mark.parametrize("scheme,muscl,gradient,momentum", AFFINE)
def test_affine_velocity_gives_the_exact_rates(device, scheme, muscl, gradient, momentum):
    """The whole pass on U = A x, stress-free at rho0, interior particles (full supports): the strain rate
    is exact, so D S/Dt = 2 G dev(sym A) (eq. 12; no Jaumann term at S = 0) and D p/Dt = -K tr A; every
    interface state is the pair mean, so D rho/Dt = -rho0 tr A, exactly under the consistent sums (the
    renormalised divergence) and to the lattice's kernel-gradient sum under the paper's (eq. 16, 28, 42)."""
    dx = 1e-3
    x = lattice(14, 14, dx)
    A = np.array([[2.0, 0.7], [-0.3, -0.5]])  # 1/s: dilatation, shear and rotation
    model = block_model(x, dx, device)
    state = model.state(v=x @ A.T)
    solver = Solver(model, get_scheme(scheme, muscl, gradient, momentum))
    solver.evaluate(state)
    margin = 2 * model.h + 0.5 * dx
    inner = np.all((x > margin) & (x < 14 * dx - margin), axis=1)
    assert inner.sum() == 36
    lam, G = STEEL.lame
    eps = 0.5 * (A + A.T)
    dev = eps - np.trace(eps) / 3 * np.eye(2)
    r = solver.rates
    np.testing.assert_allclose(r.dS.numpy()[: len(x)][inner], np.broadcast_to(2 * G * dev, (36, 2, 2)),
                               rtol=1e-4, atol=1e-4 * 2 * G * np.abs(dev).max())
    np.testing.assert_allclose(r.dp.numpy()[: len(x)][inner], -(lam + 2 * G / 3) * np.trace(A), rtol=1e-4)
    # paper's sums: sum_j x_ji (x) grad W_ij V_j = -I up to the lattice's quadrature error (measured: 0.26 %)
    tol = 1e-4 if momentum == "consistent" else 5e-3
    np.testing.assert_allclose(r.drho.numpy()[: len(x)][inner], -STEEL.density * np.trace(A), rtol=tol)




@pytest.mark.parametrize("muscl", MUSCL_OPTIONS["riemann_sigma"])
def test_riemann_sigma_fluid_solid_pair_is_the_fluid_against_a_moving_wall(device, muscl):
    """A pair of water and aluminium under Riemann-sigma, both orders (water = i, then the solid = i), on
    random oblique pairs with uniform states (no slopes, so MUSCL leaves them as they are, and test2 takes each
    side's density from its own pressure by the inverse EOS): the interface
    state is the exact one of the water's normal traction on both sides with the two velocities and the
    longitudinal impedances, u* = (Z_w u_w + Z_s u_s) / (Z_w + Z_s), s* = -p_w + Z_w Z_s (u_s - u_w) . e_ws /
    (Z_w + Z_s), with no shear traction; so the solid's own stress, here an in-plane tension of up to
    300 MPa that a flat interface does not transmit, changes neither side's rates. Where each side read
    its own stress the water's rates moved with it (the wedge's keel pressure fell, 6.09 MPa against 7.44 at
    H/dx = 3: tests/integration/test_wedge.py)."""
    rng = np.random.default_rng(7)
    n, dx = 64, 1e-3
    mats = [WATER, ALU]
    zero = lambda *shape: np.zeros((n,) + shape)  # noqa: E731
    water = dict(material=np.zeros(n, int), rho=1000.0 * (1 + 0.002 * rng.normal(size=n)), v=rng.normal(size=(n, 2)),
                 p=rng.uniform(1e6, 1e7, n), S=zero(2, 2), L=np.tile(np.eye(2), (n, 1, 1)), grad_rho=zero(2),
                 grad_p=zero(2), grad_v=zero(2, 2), grad_sigma=zero(4, 2))
    tension = rng.uniform(-3e8, 3e8, n)
    solid = dict(water, material=np.ones(n, int), rho=2700.0 * (1 + 0.002 * rng.normal(size=n)),
                 v=rng.normal(size=(n, 2)), p=-tension / 3, S=tension[:, None, None] * np.diag([2 / 3, -1 / 3]))
    ang = rng.uniform(0, 2 * np.pi, n)
    x_ji = dx * rng.uniform(0.5, 2.0, n)[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
    gW = -rng.uniform(1e5, 1e6, n)[:, None] * x_ji
    Vj = np.full(n, dx * dx)
    prm = PairParams()
    prm.h, prm.radius = H, 2 * H
    f32 = lambda v, t: wp.array(np.asarray(v, np.float32), dtype=t, device=device)  # noqa: E731
    r32 = lambda s: {k: np.asarray(v, np.float32).astype(np.float64) if k != "material" else v for k, v in s.items()}  # noqa: E731
    x32, g32 = (np.asarray(v, np.float32).astype(np.float64) for v in (x_ji, gW))
    kernel = _flux_kernel(get_scheme("riemann_sigma", muscl))
    for a, b in ((r32(water), r32(solid)), (r32(solid), r32(water))):
        out = wp.zeros(n, dtype=float, device=device), wp.zeros(n, dtype=wp.vec2, device=device), \
            wp.zeros(n, dtype=wp.vec2, device=device)
        wp.launch(kernel, n, inputs=[_particles(a, mats, device), _particles(b, mats, device), f32(x32, wp.vec2),
                                     f32(g32, wp.vec2), f32(Vj, float), prm, *out], device=device)
        drho, acc, face = (o.numpy().astype(np.float64) for o in out)
        w = a if a["material"][0] == 0 else b
        # the impedances' densities: the states', under test2 the inverse EOS of each side's own pressure
        rho = [s["rho"] if muscl != "test2" else mats[s["material"][0]].density + s["p"] / mats[s["material"][0]].c0**2
               for s in (a, b)]
        for k in range(n):
            e = x32[k] / np.linalg.norm(x32[k])
            u, s = exact(a["v"][k] @ e, -w["p"][k], rho[0][k] * mats[a["material"][k]].cl,
                         b["v"][k] @ e, -w["p"][k], rho[1][k] * mats[b["material"][k]].cl)
            r_drho = -2 * a["rho"][k] * (u * e - a["v"][k]) @ g32[k] * Vj[k]  # eq. 42
            r_acc = 2 * (g32[k] @ e) * Vj[k] / a["rho"][k] * s * e  # eq. 43, no shear traction
            scale = a["rho"][k] * np.linalg.norm(g32[k]) * Vj[k] * 3.0
            assert abs(drho[k] - r_drho) < 1e-5 * abs(r_drho) + 2e-4 * scale, (k, drho[k], r_drho)
            acc_scale = (w["p"][k] + 1e7) * np.linalg.norm(g32[k]) * Vj[k] / a["rho"][k]
            np.testing.assert_allclose(acc[k], r_acc, rtol=1e-5, atol=2e-4 * acc_scale, err_msg=str(k))
            np.testing.assert_allclose(face[k], (u - 0.5 * (a["v"][k] + b["v"][k]) @ e) * e, atol=1e-4)
