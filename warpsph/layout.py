"""Strided views: one allocation seen as several typed arrays (interleaved records, transposed lists)."""

from __future__ import annotations

import warp as wp


def strided_view(storage: wp.array, offset_bytes: int, dtype, shape: tuple, strides: tuple) -> wp.array:
    """A ``dtype`` array of ``shape`` and byte ``strides`` starting ``offset_bytes`` into ``storage``.

    The view keeps ``storage`` alive, as Warp's own slices do, so a NumPy view of it never reads
    freed memory."""
    view = wp.array(ptr=storage.ptr + offset_bytes, dtype=dtype, shape=shape, strides=strides, device=storage.device)
    view._ref = storage
    return view
