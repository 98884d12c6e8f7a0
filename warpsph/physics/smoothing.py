"""Wendland C2 smoothing function ("Wendland second-order" in the paper) and its gradient.

Support radius 2h, q = r/h in [0, 2]:

    W(r, h)  = a_d h^-d (1 - q/2)^4 (2q + 1)
    dW/dr    = -5 a_d h^-(d+1) q (1 - q/2)^3

with a_2 = 7/(4 pi) and a_3 = 21/(16 pi). The gradient is used in the form

    grad_i W_ij = F(r, h) (x_i - x_j),    F = (dW/dr)/r = -5 a_d h^-(d+2) (1 - q/2)^3,

which has no 1/r and is therefore finite at r = 0. The word "kernel" is kept for Warp launches.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import warp as wp

NORMALISATION = {2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}
SUPPORT = 2.0  # support radius in units of h


@functools.cache
def smoothing_funcs(dim: int):
    """Return the Warp functions ``(W, F)`` for dimension ``dim`` (2 or 3)."""
    if dim not in NORMALISATION:
        raise ValueError(f"dimension must be 2 or 3, got {dim}")
    a_d = float(NORMALISATION[dim])

    three = dim == 3

    # The powers of 1/h are products of the reciprocal, not wp.pow: h is the same for every pair, so the
    # compiler hoists 1/h and its products out of a pair loop, but not the branches of a pow (a call with
    # special cases, about 60 instructions and a division per listed neighbour in the SASS).
    @wp.func
    def W(r: float, h: float) -> float:
        ih = 1.0 / h
        q = r * ih
        if q >= 2.0:
            return 0.0
        t = 1.0 - 0.5 * q
        scale = a_d * ih * ih
        if wp.static(three):
            scale *= ih
        return scale * t * t * t * t * (2.0 * q + 1.0)

    @wp.func
    def F(r: float, h: float) -> float:
        ih = 1.0 / h
        q = r * ih
        if q >= 2.0:
            return 0.0
        t = 1.0 - 0.5 * q
        ih2 = ih * ih
        scale = -5.0 * a_d * ih2 * ih2
        if wp.static(three):
            scale *= ih
        return scale * t * t * t

    return W, F


def W_numpy(r: np.ndarray, h: float, dim: int = 2) -> np.ndarray:
    """Reference implementation (float64) of W, for tests and post-processing."""
    q = np.asarray(r, dtype=np.float64) / h
    t = np.clip(1.0 - 0.5 * q, 0.0, None)
    return NORMALISATION[dim] / h**dim * t**4 * (2.0 * q + 1.0)
