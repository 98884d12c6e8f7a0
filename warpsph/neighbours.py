"""Neighbour search: a ``wp.HashGrid`` that fills a Verlet neighbour list with a skin.

The hash grid is three-dimensional: 2D points are lifted to z = 0 and the grid gets one
cell along z, so a query visits the 3 x 3 cells around a particle. Warp >= 1.19 floors
cell coordinates and wraps them modulo the grid dimensions, so negative coordinates are
handled; a wrapped cell can hold far-away points, which is why the list keeps only points
within its radius.

The pair loops do not query the grid: they walk a stored list of every point within
``2h + skin`` of a real particle, built at some positions ``x_ref``. While no real particle
has moved more than ``skin / 2`` from ``x_ref`` (ghosts move with their sources: the walls
do not move), every pair closer than 2h is in the list, so the list serves many steps. The
check runs on the device and sets a flag: inside the time integrator's advance, on the
positions it writes (`integrate.py`), and as a launch of its own (`check`) on a state the host
wrote. The rebuild runs under ``wp.capture_if`` (a conditional node of the step's CUDA graph),
so the time loop stays free of host synchronisation. ``skin = 0`` rebuilds before every
evaluation.

Each particle's list is sorted by neighbour index, and the pair loops skip the listed points
beyond 2h. The sums therefore run over exactly the pairs within 2h in ascending index order,
whenever the list was built: results do not depend on the rebuild schedule (a resumed run
equals an uninterrupted one bit for bit on the CPU). Kernels index the list as ``index[k, i]``
(k-th entry of particle i). Its storage follows the pair loops' threads: neighbour-major for
one thread per particle, so the threads of a warp (consecutive i) read consecutive words, and
particle-major when a block of threads walks one particle's list (``lanes`` > 1, consecutive k);
then ``index`` is a strided view of that storage.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import warp as wp

from .layout import strided_view
from .smoothing import SUPPORT

SKIN = 0.3  #: default skin, in units of h (a particle may move 0.15 h between rebuilds)


@wp.kernel
def lift_points(x: wp.array(dtype=wp.vec2), points: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    points[i] = wp.vec3(x[i][0], x[i][1], 0.0)


@wp.kernel
def _fill_list(grid: wp.uint64, x: wp.array(dtype=wp.vec2), radius: float, self_pairs: int,
               count: wp.array(dtype=wp.int32), index: wp.array2d(dtype=wp.int32), needed: wp.array(dtype=wp.int32)):
    """List every point within ``radius`` of point i (i itself when ``self_pairs``), sorted by index.

    Writes at most ``index.shape[0]`` entries; ``needed[0]`` receives the largest count."""
    i = wp.tid()
    xi = x[i]
    cap = index.shape[0]
    n = int(0)
    for j in wp.hash_grid_query(grid, wp.vec3(xi[0], xi[1], 0.0), radius):
        if (j != i or self_pairs == 1) and wp.length(x[j] - xi) < radius:
            if n < cap:
                # insertion into the sorted prefix
                k = int(n)
                while k > 0 and index[k - 1, i] > j:
                    index[k, i] = index[k - 1, i]
                    k -= 1
                index[k, i] = j
            n += 1
    wp.atomic_max(needed, 0, n)
    count[i] = wp.min(n, cap)


@wp.func
def flag_if_moved(x: wp.vec2, x_ref: wp.vec2, limit2: float, flag: wp.array(dtype=wp.int32)):
    """The skin test of one particle: set the rebuild flag if it moved sqrt(limit2) since the build."""
    d = x - x_ref
    if wp.dot(d, d) >= limit2:
        flag[0] = 1


@wp.kernel
def _check_displacement(x: wp.array(dtype=wp.vec2), x_ref: wp.array(dtype=wp.vec2), limit2: float,
                        flag: wp.array(dtype=wp.int32)):
    i = wp.tid()
    flag_if_moved(x[i], x_ref[i], limit2, flag)


@wp.kernel
def _mark_built(x: wp.array(dtype=wp.vec2), x_ref: wp.array(dtype=wp.vec2), flag: wp.array(dtype=wp.int32),
                builds: wp.array(dtype=wp.int32)):
    i = wp.tid()
    x_ref[i] = x[i]
    if i == 0:
        flag[0] = 0
        builds[0] = builds[0] + 1


@wp.func
def lane_sum(x: Any):
    """Sum of ``x`` over the threads of a block (a cooperative pair loop's partial sums)."""
    return wp.tile_sum(wp.tile(x, preserve_type=True))[0]


def launch_pairs(kernel, n: int, inputs, lanes: int, device):
    """Launch a pair-loop kernel over ``n`` particles, thread index ``(i, lane)``: one thread
    each (``lanes`` = 1, lane 0), or one block of ``lanes`` threads each that walk the particle's
    list together (kernels built with the same ``lanes``). On the CPU a block is one thread."""
    if lanes > 1:
        wp.launch_tiled(kernel, dim=[n], inputs=inputs, block_dim=lanes, device=device)
    else:
        wp.launch(kernel, dim=(n, 1), inputs=inputs, device=device)


class Neighbours:
    """Verlet neighbour list over ``n_points`` points, ``n_real`` of them owning a list.

    Sized for a 2D domain with bounding box ``lo``..``hi`` [m]. Arrays: ``count`` (n_real,
    int32) listed points per particle; ``index`` (capacity, n_real, int32) their indices, stored
    particle-major (a strided view) with ``particle_major``;
    ``x_ref`` (n_real, vec2, m) the positions at the last build; ``flag`` (1, int32) 1 when a
    rebuild is due; ``builds`` (1, int32) rebuilds so far.
    """

    def __init__(self, n_points: int, n_real: int, h: float, lo, hi, device, skin: float = SKIN,
                 particle_major: bool = False):
        if skin < 0:
            raise ValueError(f"neighbour skin must be >= 0, got {skin}")
        self.radius = SUPPORT * h  #: interaction radius 2h [m]
        self.skin = float(skin) * h  #: [m]
        self.list_radius = self.radius + self.skin
        self.limit2 = 0.25 * self.skin ** 2  #: rebuild when a particle moved sqrt(limit2) = skin / 2 [m^2]
        self.device = device
        self.n_points, self.n_real = n_points, n_real
        self.particle_major = bool(particle_major)  #: list storage (n_real, capacity) instead of (capacity, n_real)
        extent = np.asarray(hi, float) - np.asarray(lo, float)
        dims = [max(16, int(math.ceil(e / self.list_radius)) + 8) for e in extent]
        self.grid = wp.HashGrid(dims[0], dims[1], 1, device=device)
        self.grid.reserve(n_points)
        self.points = wp.zeros(n_points, dtype=wp.vec3, device=device)
        # Parking spot for unused ghost slots: a cell four cells below-left of the domain, which
        # (dims >= extent + 8 cells) never wraps onto a cell holding real particles.
        self.park = wp.vec2(*(np.asarray(lo, float) - 4.5 * self.list_radius))
        self.count = wp.zeros(n_real, dtype=wp.int32, device=device)
        self.index = wp.zeros((0, n_real), dtype=wp.int32, device=device)
        self.needed = wp.zeros(1, dtype=wp.int32, device=device)
        self.x_ref = wp.zeros(n_real, dtype=wp.vec2, device=device)
        self.flag = wp.ones(1, dtype=wp.int32, device=device)
        self.builds = wp.zeros(1, dtype=wp.int32, device=device)

    @property
    def capacity(self) -> int:
        return self.index.shape[0]

    def allocate(self, x: wp.array, margin: float = 2.0):
        """Size the list for the points ``x`` (host sync): ``margin`` times their largest count, plus 8."""
        self.build(x)
        need = int(self.needed.numpy()[0])
        cap = int(math.ceil(margin * need)) + 8
        if self.particle_major:
            store = wp.zeros((self.n_real, cap), dtype=wp.int32, device=self.device)
            self.index = strided_view(store, 0, wp.int32, (cap, self.n_real), (4, 4 * cap))
        else:
            self.index = wp.zeros((cap, self.n_real), dtype=wp.int32, device=self.device)
        self.needed.zero_()
        self.builds.zero_()
        self.flag.fill_(1)

    def check(self, x: wp.array):
        """Set ``flag`` if a real particle of ``x`` moved ``skin / 2`` or more since the last build."""
        wp.launch(_check_displacement, dim=self.n_real, inputs=[x, self.x_ref, self.limit2, self.flag],
                  device=self.device)

    def build(self, x: wp.array):
        """Rebuild the grid and the list at the positions ``x`` (all ``n_points``)."""
        wp.launch(lift_points, dim=self.n_points, inputs=[x, self.points], device=self.device)
        self.grid.build(self.points, self.list_radius)
        wp.launch(_fill_list, dim=self.n_real,
                  inputs=[self.grid.id, x, self.list_radius, 0, self.count, self.index, self.needed], device=self.device)
        wp.launch(_mark_built, dim=self.n_real, inputs=[x, self.x_ref, self.flag, self.builds], device=self.device)

    def overflow(self) -> int:
        """Listed points beyond the capacity at some build so far (host sync; call rarely)."""
        return max(0, int(self.needed.numpy()[0]) - self.capacity)

    def rebuilds(self) -> int:
        """Builds so far (host sync)."""
        return int(self.builds.numpy()[0])


def neighbour_lists(x: np.ndarray, radius: float, device, max_neighbours: int = 256):
    """Neighbour index sets (including i itself) of every point, found with the hash grid.

    A host-side convenience for tests and diagnostics, through the same list kernel as the
    solver's neighbour list.
    """
    x = np.asarray(x, np.float32)
    xa = wp.array(x, dtype=wp.vec2, device=device)
    lo, hi = x.min(axis=0), x.max(axis=0)
    nb = Neighbours(len(x), len(x), radius / SUPPORT, lo, hi, device, skin=0.0)
    wp.launch(lift_points, dim=len(x), inputs=[xa, nb.points], device=device)
    nb.grid.build(nb.points, radius)
    count = wp.zeros(len(x), dtype=wp.int32, device=device)
    index = wp.full((max_neighbours, len(x)), -1, dtype=wp.int32, device=device)
    wp.launch(_fill_list, dim=len(x), inputs=[nb.grid.id, xa, float(radius), 1, count, index, nb.needed], device=device)
    if int(nb.needed.numpy()[0]) > max_neighbours:
        raise RuntimeError(f"more than {max_neighbours} neighbours")
    c, l = count.numpy(), index.numpy()
    return [set(l[: c[i], i].tolist()) for i in range(len(x))]
