"""Memory layout: strided views (one allocation seen as several typed arrays: interleaved records,
transposed lists) and the particles' storage order (``morton_order``)."""

from __future__ import annotations

import numpy as np
import warp as wp


def strided_view(storage: wp.array, offset_bytes: int, dtype, shape: tuple, strides: tuple) -> wp.array:
    """A ``dtype`` array of ``shape`` and byte ``strides`` starting ``offset_bytes`` into ``storage``.

    The view keeps ``storage`` alive, as Warp's own slices do, so a NumPy view of it never reads
    freed memory."""
    view = wp.array(ptr=storage.ptr + offset_bytes, dtype=dtype, shape=shape, strides=strides, device=storage.device)
    view._ref = storage
    return view


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Bit b of each (< 2^32) value moved to bit 2b."""
    v = v.astype(np.uint64) & np.uint64(0xFFFFFFFF)
    for shift, mask in ((16, 0x0000FFFF0000FFFF), (8, 0x00FF00FF00FF00FF), (4, 0x0F0F0F0F0F0F0F0F),
                        (2, 0x3333333333333333), (1, 0x5555555555555555)):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def morton_order(x: np.ndarray, spacing: float) -> np.ndarray:
    """The permutation that sorts 2D points ``x`` (n, 2) along a Z-order (Morton) curve over
    square cells ``spacing`` wide (ties keep their order).

    A lattice stored column by column hands a warp of 32 consecutive particles a 1 x 32 strip,
    whose neighbours within 2h come from about 7 columns; along the Z curve the same warp holds
    a compact patch, with about half as many distinct neighbours in a large block. Measured, it
    is slower all the same, on the CPU and on the GPU (an H100), so the default stays the scene's
    order (``solver.particle_order``)."""
    x = np.asarray(x, np.float64)
    if len(x) == 0:
        return np.zeros(0, np.int64)
    cell = np.floor((x - x.min(axis=0)) / float(spacing))
    if cell.max() >= 2**32:
        raise ValueError(f"morton_order: {cell.max():.3g} cells along an axis exceed 2^32 (spacing {spacing:g})")
    key = _spread_bits(cell[:, 0]) | (_spread_bits(cell[:, 1]) << np.uint64(1))
    return np.argsort(key, kind="stable")
