"""Stress rates of a bent strip after one evaluation (validation/beam/bending_relaxation.py), against exact
rates: a statically bent strip at rest is an equilibrium (exact stress rate zero), and a
bending velocity field has the exact strain rate eps_xx = -k eta (docs/PHYSICS.md, "Why the
first-order Riemann schemes fail in bending")."""

import numpy as np
import pytest

from warpsph.physics.smoothing import NORMALISATION

pytestmark = pytest.mark.slow  # every test here runs a scene or a tool end to end

OMEGA = 2 * np.pi / 7.2896e-3  # the cantilever's angular frequency [1/s]


@pytest.fixture
def tool(monkeypatch):
    from validation.beam import bending_relaxation as module
    return module


@pytest.mark.parametrize("variant", ["delta", "riemann_p+pu", "riemann_sigma+test1", "riemann_sigma+test2",
                                     "riemann_sigma+test1:quadratic,consistent"])
def test_static_bending_is_kept(tool, variant):
    """Measured at H/dx = 6: moment relaxation rate below 1e-3 1/s for all of these."""
    res = tool.relaxation(variant, 6)
    assert abs(res["lambda_moment"]) < 1e-3 * OMEGA


def _first_order_pressure_rate(resolution, nx=48, thickness=0.04, c0=None):
    """-(dp/dt)/p per row of the middle columns from dp_i/dt = c0 sum_j (p_j - p_i) |W'(r_ij)| V_j,
    the first-order Riemann-p jump term at rest (derivation in docs/PHYSICS.md), on the lattice, for
    p linear in eta: exact kernel sums in float64, independent of the solver."""
    dx = thickness / resolution
    h = 1.5 * dx
    X, Y = np.meshgrid(np.arange(nx) + 0.5, np.arange(resolution) + 0.5, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], axis=1) * dx
    eta = x[:, 1] - thickness / 2
    out = []
    for k in range(resolution):
        i = np.flatnonzero((np.abs(x[:, 0] - (nx // 2 + 0.5) * dx) < 1e-9) & (np.abs(x[:, 1] - (k + 0.5) * dx) < 1e-9))[0]
        r = np.linalg.norm(x - x[i], axis=1)
        q = r / h
        dW = np.where(q < 2, 5 * NORMALISATION[2] / h**3 * q * np.clip(1 - q / 2, 0, None) ** 3, 0.0)  # |dW/dr|
        out.append(-c0 * np.sum((eta - eta[i]) * dW * dx * dx) / eta[i])
    return np.array(out)


@pytest.mark.parametrize("resolution", [6, 10])
def test_first_order_riemann_relaxes_bending_like_a_maxwell_fluid(tool, resolution):
    """The unreconstructed jump terms relax the bending stress at the free faces at a rate ~c/H,
    hundreds of times the beam's frequency; for Riemann-p the surface-row pressure rate is the
    derived jump term exactly (so not a sign or factor slip). Measured moment relaxation rate at
    H/dx = 6 / 10: Riemann-p 6.0e4 / 4.0e4 1/s, Riemann-sigma 4.8e4 / 3.1e4 1/s (omega = 862 1/s)."""
    rp = tool.relaxation("riemann_p", resolution)
    rs = tool.relaxation("riemann_sigma", resolution)
    for res in (rp, rs):
        assert res["lambda_moment"] > 20 * OMEGA
        assert res["rows"][0]["lambda_sxx"] > 0.3 * res["c_l_over_H"]  # surface row, relaxing (not growing)
    c0 = float(np.sqrt((200e9 / (3 * (1 - 2 * 0.3))) / 7800.0))
    expected = _first_order_pressure_rate(resolution, c0=c0)
    got = np.array([rw["lambda_p"] for rw in rp["rows"]])
    surface = [0, 1, resolution - 2, resolution - 1]
    assert np.allclose(got[surface], expected[surface], rtol=0.02)


def test_riemann_sigma_quadratic_bending_strain_rate(tool):
    """Eq. 45 under the quadratic fit: the interface-velocity correction must use the fit's own pair
    weight. Measured at H/dx = 6: moment-rate ratio 1.011 (with S^-1 grad W, the weight without the
    K q term, 1.172: a beam 7 % too stiff); delta [quadratic] 1.000."""
    for variant, tol in (("delta:quadratic,consistent", 1e-3), ("riemann_sigma+test1:quadratic,consistent", 0.02),
                         ("riemann_sigma+test2:quadratic,consistent", 0.02)):
        res = tool.bending_rate(variant, 6)
        assert abs(res["moment_rate_ratio"] - 1.0) < tol, (variant, res)


def test_riemann_sigma_quadratic_stress_slopes_keep_a_cantilever_stress(tool):
    """Tip-load stress field (sigma_xx and sigma_xy quadratic) at rest: with the MUSCL stress slopes
    of the quadratic fit the reconstructed jumps vanish; measured max rate 5e-6 (c_l/H) max|sigma|
    against 3.1e-3 with the linear-fit slopes (and 1.3e-3 for the linear scheme)."""
    res = tool.relaxation("riemann_sigma+test1:quadratic,consistent", 6, shear=True)
    assert res["max_rate"] < 2e-4
