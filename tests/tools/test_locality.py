import numpy as np

from benchmarks.locality import sectors_per_warp


def _brute_force(x, radius):
    out = []
    for w0 in range(0, len(x), 32):
        seen = set()
        for i in range(w0, min(w0 + 32, len(x))):
            d = np.linalg.norm(x - x[i], axis=1)
            seen.update((np.flatnonzero(d < radius) // 8).tolist())
        out.append(len(seen))
    return float(np.mean(out))


def test_sectors_per_warp_equals_brute_force_and_sees_disorder():
    dx = 0.01
    X, Y = np.meshgrid(np.arange(40) * dx, np.arange(25) * dx, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], axis=1) + np.random.default_rng(2).uniform(-0.2, 0.2, (1000, 2)) * dx
    radius = 2.6 * dx
    shuffled = x[np.random.default_rng(0).permutation(len(x))]
    ordered_count, shuffled_count = sectors_per_warp(x, radius), sectors_per_warp(shuffled, radius)
    assert ordered_count == _brute_force(x, radius)
    assert shuffled_count == _brute_force(shuffled, radius)
    assert shuffled_count > 3 * ordered_count
