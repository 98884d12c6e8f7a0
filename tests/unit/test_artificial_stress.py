"""Gray, Monaghan & Swift's artificial stress (`physics.momentum`): the tensile principal part of a stress against
numpy's eigen-decomposition, and the pair force's antisymmetry (momentum)."""

import numpy as np
import warp as wp

from warpsph.physics.momentum import artificial_stress, artificial_stress_force


@wp.kernel
def _parts(sig: wp.array(dtype=wp.mat22), out: wp.array(dtype=wp.mat22)):
    k = wp.tid()
    out[k] = artificial_stress(sig[k])


@wp.kernel
def _pair(Ri: wp.array(dtype=wp.mat22), Rj: wp.array(dtype=wp.mat22), gW: wp.array(dtype=wp.vec2),
          f_ij: wp.array(dtype=wp.vec2)):
    k = wp.tid()
    # particle i's force from j and j's from i (grad_j W_ji = -grad_i W_ij), at one density and volume
    f_ij[2 * k] = artificial_stress_force(Ri[k], Rj[k], 0.7, 1000.0, gW[k], 1e-6)
    f_ij[2 * k + 1] = artificial_stress_force(Rj[k], Ri[k], 0.7, 1000.0, -gW[k], 1e-6)


def test_the_tensile_principal_part_is_numpys(device):
    rng = np.random.default_rng(7)
    a = rng.normal(scale=1e7, size=(400, 2, 2))
    sig = 0.5 * (a + a.transpose(0, 2, 1))
    sig[:100] -= 3e7 * np.eye(2)  # compressive in both directions
    sig[100:200] += 3e7 * np.eye(2)  # tensile in both
    out = wp.zeros(len(sig), dtype=wp.mat22, device=device)
    wp.launch(_parts, len(sig), inputs=[wp.array(sig.astype(np.float32), dtype=wp.mat22, device=device), out],
              device=device)
    lam, vec = np.linalg.eigh(sig)
    want = -np.einsum("kia,ka,kja->kij", vec, np.maximum(lam, 0.0), vec)
    got = out.numpy()
    np.testing.assert_allclose(got, want, atol=1e-5 * np.abs(sig).max())
    assert np.all(got[:100] == 0.0)  # nothing in compression
    np.testing.assert_allclose(got[100:200], -sig[100:200], rtol=1e-6)  # all of it in pure tension


def test_the_pair_force_is_antisymmetric(device):
    rng = np.random.default_rng(8)
    n = 50
    R = rng.normal(size=(2, n, 2, 2))
    R = 0.5 * (R + R.transpose(0, 1, 3, 2))
    gW = rng.normal(size=(n, 2))
    f = wp.zeros(2 * n, dtype=wp.vec2, device=device)
    arr = lambda v, t: wp.array(v.astype(np.float32), dtype=t, device=device)  # noqa: E731
    wp.launch(_pair, n, inputs=[arr(R[0], wp.mat22), arr(R[1], wp.mat22), arr(gW, wp.vec2), f], device=device)
    got = f.numpy()
    np.testing.assert_allclose(got[0::2], -got[1::2], rtol=1e-6, atol=1e-12)
    want = np.einsum("kij,kj->ki", R[0] + R[1], gW) * 0.7**4 * 1e-6 / 1000.0
    np.testing.assert_allclose(got[0::2], want, rtol=1e-5, atol=1e-12)
