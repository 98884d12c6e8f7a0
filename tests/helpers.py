"""Small builders shared by the tests."""

import numpy as np

from warpsph.model import FREE, Material, Model

STEEL = Material("steel", 7800.0, 200e9, 0.3)


def lattice(nx, ny, dx, origin=(0.0, 0.0)):
    X, Y = np.meshgrid(origin[0] + (np.arange(nx) + 0.5) * dx, origin[1] + (np.arange(ny) + 0.5) * dx, indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], axis=1)


def block_model(x, dx, device, material=STEEL, h_over_dx=1.5, kind=None, walls=(), ghost_capacity=0):
    n = len(x)
    return Model(x0=x, mass=np.full(n, material.density * dx * dx), material=np.zeros(n, np.int32),
                 kind=np.full(n, FREE, np.int32) if kind is None else kind, v_prescribed=np.zeros((n, 2)),
                 materials=[material], dx=dx, h=h_over_dx * dx, walls=walls, ghost_capacity=ghost_capacity,
                 device=device)
