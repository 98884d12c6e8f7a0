"""How the pair loops are built and launched: threads per particle (lanes), the lane reduction,
flattened partial sums and the launch of a pair-loop kernel (`LoopBuild`).

The pair-loop kernels themselves are written once, in `engine/renormalisation.py` and
`engine/rates.py`, and specialised at build time through these helpers and ``wp.static``; the
neighbour list they walk is `engine/neighbours.py`'s.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import warp as wp

#: threads per block of a pair loop, but at 32 lanes (`LoopBuild.block_dim`)
PAIR_BLOCK = 128


LANE_OPTIONS = (1, 2, 4, 8, 16, 32)  #: threads per particle a pair loop can be built with


@dataclass(frozen=True)
class LoopBuild:
    """How the pair-loop kernels are built and launched. Lanes and the register cap change the sums at
    round-off only (their order), fast math by CUDA's approximate division and square root; ``one_material``
    is exact for a model of one material and wrong for any other.

    ``lanes``: threads per particle (one of LANE_OPTIONS); ``fast_math``: CUDA's approximate
    division, square root and transcendentals (``--use_fast_math``); ``max_registers``: a cap on
    the registers per thread (CUDA ``__maxnreg__``; fewer registers let more warps share a
    multiprocessor, at the price of spills). The last two are ignored on the CPU.

    ``one_material``: the model has a single material (`Solver` sets it from the model on CUDA, not the
    user). The loops then take a neighbour's material constants to be the particle's own and every
    neighbour to be of its body, and read neither at j: the material index and the dependent load of
    its constants leave each neighbour's chain, and the Riemann solves divide the wave speeds out
    (`physics.riemann.solve_stress_one`, `solve_pressure_one`). On the CPU the Solver keeps the general
    loops: LLVM's code for riemann_sigma+test1's one-material rates pass measured 16 % slower.
    """

    lanes: int = 1
    fast_math: bool = False
    max_registers: int | None = None
    one_material: bool = False

    def __post_init__(self):
        if self.lanes not in LANE_OPTIONS:
            raise ValueError(f"lanes must be one of {', '.join(map(str, LANE_OPTIONS))}, got {self.lanes}")
        if self.max_registers is not None and not 16 <= self.max_registers <= 255:
            raise ValueError(f"max_registers must be in 16..255, got {self.max_registers}")

    @property
    def block_dim(self) -> int:
        """Threads per block: PAIR_BLOCK (128), or at 32 lanes one block of 32 per particle, whose
        reduction stays inside one warp (the form the lanes default was measured with).

        128 rather than Warp's 256: the heavy pair loops need 100 to 220 registers per thread and
        a multiprocessor holds whole blocks, so smaller blocks waste fewer of its 64 K registers
        (at 168 registers three blocks of 128 fit, one of 256)."""
        return 32 if self.lanes == 32 else PAIR_BLOCK

    @property
    def per_block(self) -> int:
        """Particles one block serves (a plain launch of one thread per particle: 1 per "row")."""
        return self.block_dim // self.lanes if self.lanes > 1 else 1

    def kernel_options(self) -> dict:
        """Keyword arguments of ``wp.kernel`` for a pair-loop kernel (``module="unique"``; no adjoint:
        nothing differentiates the step, and the adjoint doubled the compile time)."""
        o = {"module": "unique", "module_options": {"fast_math": self.fast_math, "enable_backward": False}}
        if self.max_registers is not None:
            o["cuda_max_registers"] = self.max_registers
        return o


@functools.cache
def pair_thread(build: LoopBuild):
    """``thread(a, b, count) -> (i, lane, listed, real)`` of the pair-loop thread ``wp.tid() = (a, b)``
    over a list with ``count`` entries per particle: (i, 0) in a plain launch of dim (n, 1); in a
    tiled launch, block a's thread b serves particle a P + b // lanes (P = ``build.per_block``) as
    its lane b % lanes. A particle index at or beyond n pads the last block: such a thread gets the
    last particle's index, an empty list (``listed`` = 0) and ``real`` = 0; it joins the block's
    reductions and writes nothing."""
    per_block, lanes = build.per_block, build.lanes

    @wp.func
    def thread(a: int, b: int, count: wp.array(dtype=wp.int32)) -> wp.vec4i:
        k = a * wp.static(per_block) + b // wp.static(lanes)
        n = count.shape[0]
        i = wp.min(k, n - 1)
        real = int(k < n)
        return wp.vec4i(i, b % wp.static(lanes), count[i] * real, real)

    return thread


@functools.cache
def lane_sum(build: LoopBuild):
    """``sum(x, b)``: the sum of ``x`` over the ``lanes`` threads that share thread b's particle
    (a cooperative pair loop's partial sums; every one of them gets the sum); every thread of the
    block must call it. One particle per block: the block's tile sum. Several: the block's values
    form a (particles, lanes) tile, reduced along its rows."""
    per_block, lanes = build.per_block, build.lanes

    @wp.func
    def total(x: Any, b: int):
        if wp.static(per_block == 1):
            return wp.tile_sum(wp.tile(x, preserve_type=True))[0]
        rows = wp.tile_reshape(wp.tile(x, preserve_type=True), shape=(wp.static(per_block), wp.static(lanes)))
        return wp.tile_sum(rows, axis=1)[b // wp.static(lanes)]

    return total


@functools.cache
def flat(shape: tuple, rows: tuple | None = None, symmetric: bool = False):
    """``(put, get)`` for a float vector (``shape`` = (n,)) or matrix (``shape`` = (rows, cols)):
    ``put(s, o, x) -> s`` writes x's entries (row-major) into the float vector ``s`` from offset
    ``o``; ``get(s, o) -> x`` reads them back. The pair loops pack their partial sums into one
    vector this way, so that the lanes of a particle reduce them in one `lane_sum` (each
    reduction of a tile is a round of block synchronisations; one per pass instead of one per
    sum). ``rows`` (a matrix): only those rows are stored, the others read back as zeros;
    ``symmetric`` (a square matrix): the upper triangle only, read back mirrored; `flat_size` counts
    the entries stored."""
    vector = len(shape) == 1
    if vector:
        T = wp.types.vector(length=shape[0], dtype=float)
        cells = [(k, 0) for k in range(shape[0])]
    else:
        T = wp.types.matrix(shape=shape, dtype=float)
        kept = range(shape[0]) if rows is None else rows
        cells = [(r, c) for r in kept for c in range(shape[1]) if not symmetric or c >= r]
    rs, cs = [r for r, _ in cells], [c for _, c in cells]
    mirrored = [(r, c) for r, c in cells if symmetric and c > r]
    ms, mc = [r for r, _ in mirrored], [c for _, c in mirrored]
    n = len(cells)

    @wp.func
    def put(s: Any, o: int, x: Any):
        for k in range(wp.static(n)):
            if wp.static(vector):
                s[o + k] = x[wp.static(rs[k])]
            else:
                s[o + k] = x[wp.static(rs[k]), wp.static(cs[k])]
        return s

    @wp.func
    def get(s: Any, o: int):
        x = T()
        for k in range(wp.static(n)):
            if wp.static(vector):
                x[wp.static(rs[k])] = s[o + k]
            else:
                x[wp.static(rs[k]), wp.static(cs[k])] = s[o + k]
        for k in range(wp.static(len(mirrored))):
            x[wp.static(mc[k]), wp.static(ms[k])] = x[wp.static(ms[k]), wp.static(mc[k])]
        return x

    return put, get


def flat_size(shape: tuple, rows: tuple | None = None, symmetric: bool = False) -> int:
    """Entries `flat` (``shape``, ``rows``, ``symmetric``) stores."""
    if len(shape) == 1:
        return shape[0]
    kept = shape[0] if rows is None else len(rows)
    return kept * shape[1] - (kept * (kept - 1) // 2 if symmetric else 0)


def launch_pairs(kernel, n: int, inputs, build: LoopBuild, device):
    """Launch a pair-loop kernel (built with ``build``) over ``n`` particles in blocks of
    ``build.block_dim`` threads: one thread per particle (``lanes`` = 1), or ``lanes`` threads per
    particle that walk its list together (`pair_thread`). On the CPU a block is one thread unless
    ``wp.config.enable_cpu_blocks`` (the Solver then takes ``lanes`` = 1)."""
    if build.lanes > 1:
        wp.launch_tiled(kernel, dim=[(n + build.per_block - 1) // build.per_block], inputs=inputs,
                        block_dim=build.block_dim, device=device)
    else:
        wp.launch(kernel, dim=(n, 1), inputs=inputs, block_dim=build.block_dim, device=device)
