"""Neighbour search on ``wp.HashGrid`` for 2D particles.

The hash grid is three-dimensional: 2D points are lifted to z = 0 and the grid gets one
cell along z, so a query visits the 3 x 3 cells around a particle. Warp >= 1.19 floors
cell coordinates and wraps them modulo the grid dimensions, so negative coordinates are
handled; a wrapped cell can hold far-away points, which is why every pair loop filters by
distance (``r < 2h``). The cell width equals the query radius 2h.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .smoothing import SUPPORT


@wp.kernel
def lift_points(x: wp.array(dtype=wp.vec2), points: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    points[i] = wp.vec3(x[i][0], x[i][1], 0.0)


class Neighbours:
    """Hash grid sized for a 2D domain with bounding box ``lo``..``hi`` (m)."""

    def __init__(self, n_points: int, h: float, lo, hi, device):
        self.radius = SUPPORT * h
        self.device = device
        extent = np.asarray(hi, float) - np.asarray(lo, float)
        dims = [max(16, int(math.ceil(e / self.radius)) + 8) for e in extent]
        self.grid = wp.HashGrid(dims[0], dims[1], 1, device=device)
        self.grid.reserve(n_points)
        self.points = wp.zeros(n_points, dtype=wp.vec3, device=device)
        # Parking spot for unused ghost slots: a cell four cells below-left of the domain, which
        # (dims >= extent + 8 cells) never wraps onto a cell holding real particles.
        self.park = wp.vec2(*(np.asarray(lo, float) - 4.5 * self.radius))

    def build(self, x: wp.array):
        wp.launch(lift_points, dim=self.points.shape[0], inputs=[x, self.points], device=self.device)
        self.grid.build(self.points, self.radius)


@wp.kernel
def _list_neighbours(grid: wp.uint64, x: wp.array(dtype=wp.vec2), radius: float,
                     count: wp.array(dtype=wp.int32), lists: wp.array2d(dtype=wp.int32)):
    i = wp.tid()
    xi = x[i]
    n = int(0)
    for j in wp.hash_grid_query(grid, wp.vec3(xi[0], xi[1], 0.0), radius):
        if wp.length(x[j] - xi) < radius:
            if n < lists.shape[1]:
                lists[i, n] = j
            n += 1
    count[i] = n


def neighbour_lists(x: np.ndarray, radius: float, device, max_neighbours: int = 256):
    """Neighbour index sets (including i itself) of every point, found with the hash grid.

    A host-side convenience for tests and diagnostics; the solver's pair loops query the
    grid directly.
    """
    x = np.asarray(x, np.float32)
    xa = wp.array(x, dtype=wp.vec2, device=device)
    lo, hi = x.min(axis=0), x.max(axis=0)
    nb = Neighbours(len(x), radius / SUPPORT, lo, hi, device)
    nb.build(xa)
    count = wp.zeros(len(x), dtype=wp.int32, device=device)
    lists = wp.full((len(x), max_neighbours), -1, dtype=wp.int32, device=device)
    wp.launch(_list_neighbours, dim=len(x), inputs=[nb.grid.id, xa, float(radius), count, lists], device=device)
    c, l = count.numpy(), lists.numpy()
    if c.max(initial=0) > max_neighbours:
        raise RuntimeError(f"more than {max_neighbours} neighbours")
    return [set(l[i, : c[i]].tolist()) for i in range(len(x))]
