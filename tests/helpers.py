"""Small builders shared by the tests."""

import numpy as np

from warpsph.sim.model import FREE, Material, Model

STEEL = Material("steel", 7800.0, 200e9, 0.3)


def lattice(nx, ny, dx, origin=(0.0, 0.0)):
    X, Y = np.meshgrid(origin[0] + (np.arange(nx) + 0.5) * dx, origin[1] + (np.arange(ny) + 0.5) * dx, indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], axis=1)


def block_model(x, dx, device, material=STEEL, h_over_dx=1.5, kind=None, walls=(), ghost_capacity=0,
                body_force=(0.0, 0.0)):
    n = len(x)
    return Model(x0=x, mass=np.full(n, material.density * dx * dx), material=np.zeros(n, np.int32),
                 kind=np.full(n, FREE, np.int32) if kind is None else kind, v_prescribed=np.zeros((n, 2)),
                 materials=[material], dx=dx, h=h_over_dx * dx, walls=walls, ghost_capacity=ghost_capacity,
                 body_force=body_force, device=device)


def exact(uL, sL, ZL, uR, sR, ZR):
    """Solve the jump conditions s*-sL = ZL (u*-uL), sR-s* = -ZR (uR-u*) as a linear system."""
    A = np.array([[-ZL, 1.0], [ZR, 1.0]])
    b = np.array([sL - ZL * uL, sR + ZR * uR])
    return np.linalg.solve(A, b)  # (u*, s*)


def minmod_eq_48(a, b):
    """Eq. 48 as the paper prints it (numpy)."""
    return np.maximum(0.0, np.minimum(a, b)) + np.minimum(0.0, np.maximum(a, b))
