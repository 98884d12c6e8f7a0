"""Neighbour search: a 2D cell grid that fills a Verlet neighbour list with a skin.

The grid has square cells as wide as the list radius over the domain's bounding box plus a
margin, and wraps cell coordinates modulo its dimensions: a point outside the box lands in a
cell with far-away points, which is why the list keeps only points within its radius. Each
cell holds up to ``cell_capacity`` point indices in a fixed bucket, filled by one atomic
counter per cell; no sort and no allocation, so a rebuild is a few kernel launches that a
conditional node of a CUDA graph can hold (``wp.HashGrid.build`` allocates its sort buffer, which
a conditional body may not). The capacity is sized at the first build (twice the fullest cell,
plus 8); a fuller cell later is reported (``overflow``). Unused ghost slots (parked) are not
binned.

The pair loops do not query the grid: they walk a stored list of every point within
``2h + skin`` of a real particle, built at some positions ``x_ref``. While no real particle
has moved more than ``skin / 2`` from ``x_ref`` (ghosts move with their sources: the walls
do not move), every pair closer than 2h is in the list, so the list serves many steps.

The decision is taken once per time step, for both of its evaluations: at the start of a
step the list is rebuilt if some particle's displacement from ``x_ref`` plus the distance it
will move to the step's midpoint, ``dt/2 |U|``, reaches ``skin / 2`` (`flag_if_due`). By the
triangle inequality the midpoint state is then within ``skin / 2`` of ``x_ref`` too, and its
evaluation needs no test of its own. The test runs on the device and sets a flag: inside the
time integrator's advance, on the positions and velocities it writes at the end of a step
(`integrate.py`), and as a launch of its own (`check`) on a state the host wrote. The rebuild
runs under ``wp.capture_if`` (a conditional node of the step's CUDA graph), so the time loop
stays free of host synchronisation. A rebuild keeps the promise only if the half step itself,
``dt/2 |U|``, stays below ``skin / 2`` (a particle moving 0.15 h in half a step, far beyond any
acoustic CFL): `verify_half_step` tests that after a rebuild, and `overflow` reports a stale
list otherwise. ``skin = 0`` rebuilds before every evaluation. Under the extrapolated integrator
(one evaluation a step, `solver.py`) the advance that ends a step tests the next step's midpoint
itself, where that evaluation is, and a rebuild there serves that evaluation alone.

Each particle's list is sorted by neighbour index, and the pair loops skip the listed points
beyond 2h. The sums therefore run over exactly the pairs within 2h in ascending index order,
whenever the list was built: results do not depend on the rebuild schedule (a resumed run
equals an uninterrupted one bit for bit on the CPU). Kernels index the list as ``index[k, i]``
(k-th entry of particle i). Its storage follows the pair loops' threads: neighbour-major for
one thread per particle, so the threads of a warp (consecutive i) read consecutive words, and
particle-major when several threads walk one particle's list (``lanes`` > 1, consecutive k);
then ``index`` is a strided view of that storage.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from warpsph.physics.smoothing import SUPPORT
from warpsph.sim.layout import strided_view
from warpsph.sim.model import PRESCRIBED

wp.set_module_options({"enable_backward": False})  # no adjoints: nothing differentiates the step

SKIN = 0.3  #: default skin, in units of h (a particle may move 0.15 h between rebuilds)


@wp.func
def _wrap(c: int, n: int):
    return ((c % n) + n) % n


@wp.func
def cell_of(x: wp.vec2, origin: wp.vec2, inv_size: float, nx: int, ny: int):
    """(column, row) of the wrapped cell holding ``x``."""
    return wp.vec2i(_wrap(int(wp.floor((x[0] - origin[0]) * inv_size)), nx),
                    _wrap(int(wp.floor((x[1] - origin[1]) * inv_size)), ny))


@wp.kernel
def _zero_cells(cell_count: wp.array(dtype=wp.int32)):
    cell_count[wp.tid()] = 0


@wp.kernel
def _bin_points(x: wp.array(dtype=wp.vec2), n_real: int, ghost_count: wp.array(dtype=wp.int32), origin: wp.vec2,
                inv_size: float, nx: int, ny: int, cell_count: wp.array(dtype=wp.int32),
                items: wp.array2d(dtype=wp.int32), needed: wp.array(dtype=wp.int32)):
    """Put point p in its cell's bucket (real points and live ghost slots); a full bucket records
    the count it needed in ``needed[1]``."""
    p = wp.tid()
    if p >= n_real + ghost_count[0]:
        return
    cell = cell_of(x[p], origin, inv_size, nx, ny)
    c = cell[1] * nx + cell[0]
    k = wp.atomic_add(cell_count, c, 1)
    if k < items.shape[1]:
        items[c, k] = p
    else:
        wp.atomic_max(needed, 1, k + 1)


@wp.struct
class WallView:
    """What the list build reads of the walls (`sim.model.Wall`): the wall of each ghost slot (points from
    ``n_real`` on), each wall's acted-on and hiding material masks, and its plane."""

    n_real: int
    n_walls: int
    ghost_wall: wp.array(dtype=wp.int32)
    acts_on: wp.array(dtype=wp.int32)
    hides: wp.array(dtype=wp.int32)
    point: wp.array(dtype=wp.vec2)
    normal: wp.array(dtype=wp.vec2)


@wp.func
def _seen(i: int, j: int, x: wp.array(dtype=wp.vec2), material: wp.array(dtype=wp.int32), walls: WallView):
    """Whether particle i sees point j: a ghost only if its wall acts on i's material, and a point of
    another material not beyond a wall that hides such points from i's (``rigid_behind``)."""
    mi = material[i]
    if j >= walls.n_real:
        if ((walls.acts_on[walls.ghost_wall[j - walls.n_real]] >> mi) & 1) == 0:
            return False
    if material[j] != mi:
        for w in range(walls.n_walls):
            if ((walls.hides[w] >> mi) & 1) == 1 and wp.dot(x[j] - walls.point[w], walls.normal[w]) < 0.0:
                return False
    return True


@wp.kernel
def _fill_list(x: wp.array(dtype=wp.vec2), origin: wp.vec2, inv_size: float, nx: int, ny: int,
               cell_count: wp.array(dtype=wp.int32), items: wp.array2d(dtype=wp.int32), radius: float,
               self_pairs: int, material: wp.array(dtype=wp.int32), walls: WallView, count: wp.array(dtype=wp.int32),
               index: wp.array2d(dtype=wp.int32), needed: wp.array(dtype=wp.int32)):
    """List every binned point within ``radius`` of point i (i itself when ``self_pairs``), sorted
    by index, from the 3 x 3 cells around it (cells at least ``radius`` wide), that i sees (`_seen`:
    the walls' material rules, `sim.model.Wall`).

    Writes at most ``index.shape[0]`` entries; ``needed[0]`` receives the largest count."""
    i = wp.tid()
    xi = x[i]
    cap = index.shape[0]
    n = int(0)
    cell = cell_of(xi, origin, inv_size, nx, ny)
    for dy in range(-1, 2):
        for dx in range(-1, 2):
            c = _wrap(cell[1] + dy, ny) * nx + _wrap(cell[0] + dx, nx)
            for k in range(wp.min(cell_count[c], items.shape[1])):
                j = items[c, k]
                if ((j != i or self_pairs == 1) and wp.length(x[j] - xi) < radius
                        and _seen(i, j, x, material, walls)):
                    if n < cap:
                        # insertion into the sorted prefix
                        m = int(n)
                        while m > 0 and index[m - 1, i] > j:
                            index[m, i] = index[m - 1, i]
                            m -= 1
                        index[m, i] = j
                    n += 1
    wp.atomic_max(needed, 0, n)
    count[i] = wp.min(n, cap)


@wp.func
def flag_if_due(x: wp.vec2, x_ref: wp.vec2, v: wp.vec2, dt: float, limit: float, flag: wp.array(dtype=wp.int32),
                slot: int):
    """The skin test of one particle at ``x`` with velocity ``v``: set ``flag[slot]`` if its
    distance from ``x_ref`` plus the half step dt/2 |v| it moves to a step's midpoint reaches
    ``limit`` (half the skin) [m]."""
    if wp.length(x - x_ref) + 0.5 * dt * wp.length(v) >= limit:
        flag[slot] = 1


@wp.kernel
def _check_displacement(x: wp.array(dtype=wp.vec2), v: wp.array(dtype=wp.vec2), kind: wp.array(dtype=wp.int32),
                        v_prescribed: wp.array(dtype=wp.vec2), dt: wp.array(dtype=float),
                        x_ref: wp.array(dtype=wp.vec2), limit: float, flag: wp.array(dtype=wp.int32), slot: int):
    i = wp.tid()
    vi = v[i]
    if kind[i] == PRESCRIBED:  # moves with its prescribed velocity (`integrate.py`)
        vi = v_prescribed[i]
    flag_if_due(x[i], x_ref[i], vi, dt[0], limit, flag, slot)


@wp.kernel
def _mark_built(x: wp.array(dtype=wp.vec2), x_ref: wp.array(dtype=wp.vec2), flag: wp.array(dtype=wp.int32),
                builds: wp.array(dtype=wp.int32)):
    i = wp.tid()
    x_ref[i] = x[i]
    if i == 0:
        flag[0] = 0
        builds[0] = builds[0] + 1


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
        self.limit = 0.5 * self.skin  #: rebuild when a particle is due to move skin / 2 from x_ref [m]
        self.device = device
        self.n_points, self.n_real = n_points, n_real
        self.particle_major = bool(particle_major)  #: list storage (n_real, capacity) instead of (capacity, n_real)
        size = self.list_radius
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        dims = [max(16, int(math.ceil(e / size)) + 8) for e in hi - lo]
        limit = max(256, 4 * n_points)  # far-flung points (a test's) wrap onto fewer cells rather than allocate
        if dims[0] * dims[1] > limit:
            f = math.sqrt(limit / (dims[0] * dims[1]))
            dims = [max(16, int(d * f)) for d in dims]
        self.nx, self.ny = dims
        self.origin = wp.vec2(*(lo - 4.0 * size))
        self.inv_size = 1.0 / size
        self.cell_count = wp.zeros(self.nx * self.ny, dtype=wp.int32, device=device)
        self.items = wp.zeros((self.nx * self.ny, 0), dtype=wp.int32, device=device)
        #: live ghost slots (the solver points it at its ghosts' counter; zero: no ghost is binned), the
        #: material of every point and the walls' rules (`use_walls`; none by default)
        self.ghost_count = wp.zeros(1, dtype=wp.int32, device=device)
        self.material = wp.zeros(n_points, dtype=wp.int32, device=device)
        self.walls = WallView()
        self.walls.n_real, self.walls.n_walls = n_real, 0
        self.walls.ghost_wall = self.walls.acts_on = self.walls.hides = wp.zeros(1, dtype=wp.int32, device=device)
        self.walls.point = self.walls.normal = wp.zeros(1, dtype=wp.vec2, device=device)
        # Parking spot for unused ghost slots, which are not binned: below-left of the domain.
        self.park = wp.vec2(*(lo - 4.5 * self.list_radius))
        self.count = wp.zeros(n_real, dtype=wp.int32, device=device)
        self.index = wp.zeros((0, n_real), dtype=wp.int32, device=device)
        #: largest list; largest cell beyond capacity; 1 if a rebuild's half step reached skin / 2 (stale list)
        self.needed = wp.zeros(3, dtype=wp.int32, device=device)
        self.x_ref = wp.zeros(n_real, dtype=wp.vec2, device=device)
        self.flag = wp.ones(1, dtype=wp.int32, device=device)
        self.builds = wp.zeros(1, dtype=wp.int32, device=device)

    def use_walls(self, model, ghost_wall: wp.array):
        """List by the walls' material rules of ``model`` (`_seen`), its ghost slots' walls in ``ghost_wall``."""
        self.material = model.material
        w = WallView()
        w.n_real, w.n_walls = model.n_real, model.n_walls
        w.ghost_wall, w.acts_on, w.hides = ghost_wall, model.wall_acts_on, model.wall_hides
        w.point, w.normal = model.wall_point, model.wall_normal
        self.walls = w

    @property
    def capacity(self) -> int:
        return self.index.shape[0]

    def size_cells(self, x: wp.array, margin: float = 2.0):
        """Size the cell buckets for the points ``x`` (host sync): ``margin`` times the fullest cell, plus 8."""
        self.items = wp.zeros((self.nx * self.ny, 0), dtype=wp.int32, device=self.device)
        self.bin(x)  # empty buckets: counts only
        cap = int(math.ceil(margin * int(self.needed.numpy()[1]))) + 8
        self.items = wp.zeros((self.nx * self.ny, cap), dtype=wp.int32, device=self.device)
        self.needed.zero_()

    def allocate(self, x: wp.array, margin: float = 2.0):
        """Size the cells and the list for the points ``x`` (host sync): ``margin`` times the fullest
        cell and the largest count, plus 8."""
        self.size_cells(x, margin)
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

    @property
    def cell_capacity(self) -> int:
        return self.items.shape[1]

    def check(self, x: wp.array, v: wp.array, kind: wp.array, v_prescribed: wp.array, dt: wp.array):
        """Set ``flag`` if a real particle at ``x`` with velocity ``v`` (``v_prescribed`` where
        ``kind`` is PRESCRIBED) is due to be ``skin / 2`` or more from its position at the last
        build by the midpoint of a step of ``dt[0]`` (`flag_if_due`)."""
        wp.launch(_check_displacement, dim=self.n_real,
                  inputs=[x, v, kind, v_prescribed, dt, self.x_ref, self.limit, self.flag, 0], device=self.device)

    def verify_half_step(self, v: wp.array, kind: wp.array, v_prescribed: wp.array, dt: wp.array):
        """After a build at a step's start: record a stale list (`overflow`) if a real particle with
        velocity ``v`` (``v_prescribed`` where ``kind`` is PRESCRIBED) reaches ``skin / 2`` in the half
        step ``dt[0] / 2`` to the midpoint, which the list must serve too. Nothing to test with a
        skin of 0 (every evaluation rebuilds)."""
        if self.skin > 0:  # the test of `check` at the build positions themselves, into needed[2]
            wp.launch(_check_displacement, dim=self.n_real,
                      inputs=[self.x_ref, v, kind, v_prescribed, dt, self.x_ref, self.limit, self.needed, 2],
                      device=self.device)

    def bin(self, x: wp.array):
        """Sort the points ``x`` into the cells (real points and live ghost slots)."""
        wp.launch(_zero_cells, dim=self.nx * self.ny, inputs=[self.cell_count], device=self.device)
        wp.launch(_bin_points, dim=self.n_points,
                  inputs=[x, self.n_real, self.ghost_count, self.origin, self.inv_size, self.nx, self.ny,
                          self.cell_count, self.items, self.needed], device=self.device)

    def build(self, x: wp.array):
        """Rebuild the cells and the list at the positions ``x`` (all ``n_points``)."""
        self.bin(x)
        wp.launch(_fill_list, dim=self.n_real,
                  inputs=[x, self.origin, self.inv_size, self.nx, self.ny, self.cell_count, self.items,
                          self.list_radius, 0, self.material, self.walls, self.count, self.index, self.needed],
                  device=self.device)
        wp.launch(_mark_built, dim=self.n_real, inputs=[x, self.x_ref, self.flag, self.builds], device=self.device)

    def overflow(self) -> str | None:
        """What a build so far lost, if anything (host sync; call rarely): listed points beyond the
        list's capacity, or points beyond a cell's."""
        need_list, need_cell, stale = (int(v) for v in self.needed.numpy())
        if stale:
            return (f"a particle moved half the list skin ({self.limit:.3g} m) or more within half a time step: an "
                    "evaluation missed pairs (lower the time step, or give the Solver a larger skin)")
        if need_cell > self.cell_capacity:
            return (f"a neighbour-grid cell held {need_cell} points, beyond its capacity {self.cell_capacity} "
                    "(clumping or collapse)")
        if need_list > self.capacity:
            return (f"neighbour list capacity {self.capacity} exceeded by {need_list - self.capacity}: a particle has "
                    "more than twice the largest initial neighbour count (clumping or collapse)")
        return None

    def rebuilds(self) -> int:
        """Builds so far (host sync)."""
        return int(self.builds.numpy()[0])


def neighbour_lists(x: np.ndarray, radius: float, device, max_neighbours: int = 256):
    """Neighbour index sets (including i itself) of every point within ``radius``.

    A host-side convenience for tests and diagnostics, through the same cell and list kernels as
    the solver's neighbour list.
    """
    x = np.asarray(x, np.float32)
    xa = wp.array(x, dtype=wp.vec2, device=device)
    nb = Neighbours(len(x), len(x), radius / SUPPORT, x.min(axis=0), x.max(axis=0), device, skin=0.0)
    nb.size_cells(xa)
    nb.bin(xa)
    count = wp.zeros(len(x), dtype=wp.int32, device=device)
    index = wp.full((max_neighbours, len(x)), -1, dtype=wp.int32, device=device)
    wp.launch(_fill_list, dim=len(x), inputs=[xa, nb.origin, nb.inv_size, nb.nx, nb.ny, nb.cell_count, nb.items,
                                              float(radius), 1, nb.material, nb.walls, count, index, nb.needed],
              device=device)
    if int(nb.needed.numpy()[0]) > max_neighbours:
        raise RuntimeError(f"more than {max_neighbours} neighbours")
    c, l = count.numpy(), index.numpy()
    return [set(l[: c[i], i].tolist()) for i in range(len(x))]
