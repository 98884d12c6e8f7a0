"""Scene builders: from a validated case to particles, boundaries and probes.

A scene states only what its physics needs: the beam creates no fluid, and with the
default particle clamp no ghosts either; the wedge (`wedge.py`) models half the symmetric
scene behind a mirror and only the water its probes can hear.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from warpsph.schema import Key
from warpsph.sim.model import Material, Model


@dataclass
class Probe:
    name: str
    quantity: str  # see the module docstring
    indices: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    weights: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    component: tuple = ()
    unit: str = ""
    description: str = ""
    position: tuple = ()  # reference position the probe stands for, if any
    offset: tuple = ()  # fluid_pressure: the point is x[indices[0]] + offset [m]



STRAIN_ENERGY = Probe("strain_energy", "strain_energy", unit="J / m",
                      description="sum V (S:S / (4G) + p^2 / (2K)), V = m / rho, over the solid particles (free and "
                      "prescribed): the elastic energy in plane strain")


@dataclass
class Scene:
    model: Model
    velocity: np.ndarray  # initial velocity of the real particles (n_real, 2)
    probes: list
    bounds: tuple
    info: dict = field(default_factory=dict)
    time_origin: float = 0.0  #: simulated time [s] that the output clock calls 0 (time.end counts from it)

    def reordered(self, order) -> "Scene":
        """The scene with particle ``order[k]`` stored in slot ``k``: the model, the initial
        velocities and the probes' particle indices follow (ids travel with the particles)."""
        order = np.asarray(order)
        model = self.model.permuted(order)
        slot = np.empty(len(order), np.int64)
        slot[order] = np.arange(len(order))
        probes = [replace(p, indices=slot[p.indices].astype(np.int32)) if len(p.indices) else p for p in self.probes]
        return Scene(model, self.velocity[order], probes, self.bounds, self.info, self.time_origin)


@dataclass(frozen=True)
class SceneType:
    schema: dict
    check: Callable[[dict], list]
    build: Callable
    acoustic: Callable[[dict], tuple] | None = None  # validated data -> (h [m], fastest wave speed [m/s])


def solid_material_keys():
    """The [material] section of a scene with one elastic solid (the beam's, the wedge's plate)."""

    return {
        "density": Key(float, check=lambda v: 0 < v <= 1e5, rule="in (0, 1e5] kg/m^3", doc="kg/m^3"),
        "youngs_modulus": Key(float, check=lambda v: 0 < v <= 1e13, rule="in (0, 1e13] Pa", doc="Pa"),
        "poisson_ratio": Key(float, check=lambda v: -1.0 < v < 0.5, rule="in (-1, 0.5)"),
    }


def beam_material(case) -> Material:
    m = case.data["material"]
    return Material("solid", m["density"], m["youngs_modulus"], m["poisson_ratio"])




