import numpy as np
import warp as wp

from warpsph.physics.stress import deviatoric_rate, volumetric_rate


@wp.kernel
def _spin(S: wp.array(dtype=wp.mat22), grad_v: wp.mat22, G: float, dt: float, n: int):
    s = S[0]
    for _ in range(n):  # midpoint rule, as the solver
        half = s + 0.5 * dt * deviatoric_rate(grad_v, s, G)
        s = s + dt * deviatoric_rate(grad_v, half, G)
    S[0] = s


def test_jaumann_rigid_rotation_co_rotates_stress(device):
    """A rigidly spinning, pre-stressed body: stress turns with the material (R S0 R^T)."""
    omega, t_end, n = 3.0, 0.4, 4000
    grad_v = wp.mat22(0.0, -omega, omega, 0.0)  # U = omega x (-y, x), (grad U)_ab = dU_a/dx_b
    S0 = np.array([[2.0e6, 0.7e6], [0.7e6, -1.1e6]], np.float32)
    S = wp.array([S0], dtype=wp.mat22, device=device)
    wp.launch(_spin, dim=1, inputs=[S, grad_v, 80e9, t_end / n, n], device=device)
    th = omega * t_end
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    expect = R @ S0 @ R.T
    got = S.numpy()[0]
    assert np.allclose(got, expect, rtol=0, atol=1e-4 * np.abs(S0).max())
    # invariants
    assert abs(np.trace(got) - np.trace(S0)) < 1e-4 * np.abs(S0).max()
    assert abs(np.linalg.det(got) - np.linalg.det(S0)) < 1e-3 * abs(np.linalg.det(S0))
    # the opposite sign convention would turn the stress the other way
    assert not np.allclose(got, R.T @ S0 @ R, atol=1e-2 * np.abs(S0).max())


@wp.kernel
def _rates(grad_v: wp.mat22, S: wp.mat22, G: float, K: float, out: wp.array(dtype=wp.mat22), dp: wp.array(dtype=float)):
    out[0] = deviatoric_rate(grad_v, S, G)
    dp[0] = volumetric_rate(grad_v, K)


def test_hooke_rates_plane_strain(device):
    E, nu = 200e9, 0.3
    lam, G = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    K = lam + 2 * G / 3
    gv = np.array([[1e-3, 4e-4], [-2e-4, -5e-4]])
    out = wp.zeros(1, dtype=wp.mat22, device=device)
    dp = wp.zeros(1, dtype=float, device=device)
    wp.launch(_rates, dim=1, inputs=[wp.mat22(*gv.ravel()), wp.mat22(), G, K, out, dp], device=device)
    eps = 0.5 * (gv + gv.T)
    eps3 = np.zeros((3, 3))
    eps3[:2, :2] = eps
    sigma_rate = lam * np.trace(eps3) * np.eye(3) + 2 * G * eps3  # eq. 6 without rotation
    p_rate = -np.trace(sigma_rate) / 3
    S_rate = sigma_rate + p_rate * np.eye(3)
    assert np.allclose(out.numpy()[0], S_rate[:2, :2], rtol=1e-5)
    assert np.isclose(dp.numpy()[0], p_rate, rtol=1e-5)
    # S_zz = -(S_xx + S_yy) reproduces the out-of-plane rate of eq. 6
    assert np.isclose(-np.trace(out.numpy()[0]), S_rate[2, 2], rtol=1e-5)
