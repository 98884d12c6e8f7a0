import numpy as np
import warp as wp

from warpsph.physics.smoothing import W_numpy, smoothing_funcs


def _eval(points, h, device):
    W, F = smoothing_funcs(2)

    @wp.kernel(module="unique")
    def k(x: wp.array(dtype=wp.vec2), h: float, w: wp.array(dtype=float), g: wp.array(dtype=wp.vec2)):
        i = wp.tid()
        r = wp.length(x[i])
        w[i] = W(r, h)
        g[i] = F(r, h) * x[i]  # grad W at x (x_i - x_j = x)

    n = len(points)
    xa = wp.array(points.astype(np.float32), dtype=wp.vec2, device=device)
    w = wp.zeros(n, dtype=float, device=device)
    g = wp.zeros(n, dtype=wp.vec2, device=device)
    wp.launch(k, dim=n, inputs=[xa, h, w, g], device=device)
    return w.numpy().astype(np.float64), g.numpy().astype(np.float64)


def test_normalisation_and_support(device):
    h = 0.7
    # midpoint quadrature on a fine grid over the support square
    n = 800
    s = (np.arange(n) + 0.5) / n * 4 * h - 2 * h
    X, Y = np.meshgrid(s, s)
    pts = np.stack([X.ravel(), Y.ravel()], axis=1)
    w, _ = _eval(pts, h, device)
    area = (4 * h / n) ** 2
    assert abs(w.sum() * area - 1.0) < 2e-4
    assert np.all(w[np.linalg.norm(pts, axis=1) >= 2 * h] == 0.0)
    assert np.allclose(w, W_numpy(np.linalg.norm(pts, axis=1), h), rtol=1e-5, atol=1e-7 * w.max())


def test_gradient_matches_finite_differences(device):
    h = 0.5
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1.1, 1.1, size=(300, 2))
    pts = pts[(np.linalg.norm(pts, axis=1) < 1.95 * h) & (np.linalg.norm(pts, axis=1) > 0.02)]
    _, g = _eval(pts, h, device)
    eps = 1e-5
    fd = np.stack([(W_numpy(np.linalg.norm(pts + eps * e, axis=1), h) - W_numpy(np.linalg.norm(pts - eps * e, axis=1), h)) / (2 * eps)
                   for e in np.eye(2)], axis=1)
    assert np.allclose(g, fd, rtol=1e-3, atol=1e-4 * np.abs(fd).max())
    # finite at r = 0
    _, g0 = _eval(np.zeros((1, 2)), h, device)
    assert np.all(np.isfinite(g0)) and np.allclose(g0, 0.0)
