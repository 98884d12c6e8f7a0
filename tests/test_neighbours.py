import numpy as np

from warpsph.neighbours import neighbour_lists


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
