"""1D elastic bar impact, end to end: two equal steel bars meet at +-V.

The bars lie between two free-slip ghost walls (y = 0 and y = W), so the motion is uniaxial
strain and the exact solution is the linear elastic Riemann problem: two waves leave the
contact at c_l = sqrt((lambda + 2G)/rho); between them the bars are at rest (u* = 0) under the
compressive stress sigma_xx* = -rho c_l V, and ahead of them the bars move at +-V unstressed
(SPEC 4: "two equal bars meeting at +-V give u* = 0 and s* = -Z V"). The lateral stress of
uniaxial strain is sigma_yy* = lambda/(lambda + 2G) sigma_xx*.
"""

import numpy as np
import pytest

from helpers import STEEL, block_model, lattice
from warpsph.sim.model import State, Wall
from warpsph.schemes import get_scheme
from warpsph.schemes.base import MUSCL_OPTIONS
from warpsph.solver import Solver

pytestmark = pytest.mark.slow  # every test here runs a scene or a tool end to end

V = 1.0  # m/s, each bar towards the other
VARIANTS = [(s, m, "paper") for s in ("delta", "riemann_p", "riemann_sigma") for m in MUSCL_OPTIONS[s]]
VARIANTS += [(s, m, "consistent") for s, m in (("delta", "none"), ("riemann_p", "pu"), ("riemann_sigma", "test1"))]


def _impact(device, scheme, muscl, momentum, t_over_crossing=0.5):
    """Run to t = t_over_crossing L / c_l; returns initial x, v, sigma (n, 3, 3) and t."""
    dx, nx, ny = 1.0e-3, 80, 4  # two bars of 40 dx, 4 dx wide
    x = lattice(nx, ny, dx, origin=(-nx / 2 * dx, 0.0))
    walls = [Wall((0.0, 0.0), (0.0, 1.0)), Wall((0.0, ny * dx), (0.0, -1.0))]
    model = block_model(x, dx, device, walls=walls, ghost_capacity=6 * nx + 16)
    v = np.zeros_like(x)
    v[:, 0] = np.where(x[:, 0] < 0, V, -V)
    a = model.state(v=v)
    b = State(model.n_total, model.device)
    b.assign(a)
    solver = Solver(model, get_scheme(scheme, muscl, "linear", momentum))
    dt = solver.stable_dt(a)
    solver.set_dt(dt)
    n = 2 * int(round(t_over_crossing * (nx / 2 * dx) / STEEL.cl / dt / 2))
    solver.advance(a, b, n)
    return x, a.v.numpy()[: len(x)], a.cauchy_stress(len(x)), n * dt, model.h


@pytest.mark.parametrize("scheme,muscl,momentum", VARIANTS)
def test_bar_impact_gives_the_exact_interface_state(device, scheme, muscl, momentum):
    """Measured on the CPU, plateau sigma_xx / sigma*: delta 1.018, riemann_p 0.992, + pu 1.008,
    riemann_sigma 0.975, + test1 and test2 1.004, consistent sums alike (docs/results.md, 'Elastic bar impact (waves)').
    Flipping the sign of the impedance term of the Riemann traction fails every Riemann variant."""
    x0, v, sig, t, h = _impact(device, scheme, muscl, momentum)
    lam, G = STEEL.lame
    front = STEEL.cl * t
    plateau = np.abs(x0[:, 0]) < front - 3 * h  # behind both waves, away from their smeared fronts
    # the first-order Riemann fronts are smeared further (riemann_sigma: v = 0.93 V at 5.1 h ahead)
    first_order = scheme != "delta" and muscl == "none"
    ahead = np.abs(x0[:, 0]) > front + (8 if first_order else 5) * h
    assert plateau.sum() >= 20 and ahead.sum() >= 20
    s_star = -STEEL.density * STEEL.cl * V
    assert abs(v[plateau, 0].mean()) < 0.05 * V
    assert np.isclose(sig[plateau, 0, 0].mean(), s_star, rtol=0.05)
    assert np.isclose(sig[plateau, 1, 1].mean(), lam / (lam + 2 * G) * s_star, rtol=0.10)
    assert np.allclose(np.abs(v[ahead, 0]), V, rtol=0.05)
    assert np.abs(sig[ahead, 0, 0]).max() < 0.1 * abs(s_star)
