"""Model and material input: what the pair loops rely on is refused up front with a clear message."""

import numpy as np
import pytest

from helpers import lattice
from warpsph.sim.model import FREE, Material, Model


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_a_particle_without_positive_mass_is_refused(bad):
    """Zero mass marks an unused ghost slot, which is never listed; the pair loops take every listed point
    as a particle, so a real particle's mass must be positive (and finite)."""
    x = lattice(3, 3, 0.01)
    mass = np.full(len(x), 0.78)
    mass[4] = bad
    with pytest.raises(ValueError, match="mass must hold one finite, positive value"):
        Model(x0=x, mass=mass, material=np.zeros(len(x), np.int32), kind=np.full(len(x), FREE, np.int32),
              v_prescribed=np.zeros((len(x), 2)), materials=[Material("steel", 7800.0, 200e9, 0.3)], dx=0.01,
              h=0.015, device="cpu")


@pytest.mark.parametrize("kwargs,match", [({"density": 0.0}, "density must be positive"),
                                          ({"youngs_modulus": -1.0}, "positive youngs_modulus"),
                                          ({"poisson_ratio": 0.5}, "poisson_ratio must be in"),
                                          ({"fluid": True, "sound_speed": 0.0}, "positive sound_speed")])
def test_a_material_with_a_constant_the_loops_divide_by_out_of_range_is_refused(kwargs, match):
    """Every material constant the pair loops divide by (rho0, c0, the impedances) is checked up front."""
    args = {"name": "m", "density": 1000.0, "youngs_modulus": 1e9, "poisson_ratio": 0.3, **kwargs}
    with pytest.raises(ValueError, match=match):
        Material(**args)
