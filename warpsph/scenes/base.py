"""What every scene builder returns and shares: `Scene` (the model, initial velocities, probes and
bounds of a built case), `SceneType` (a scene's case schema, consistency check, builder and acoustic
estimate), `Probe` (a weighted sum over particles that the run records), the ``STRAIN_ENERGY`` probe,
and the [material] keys of a scene with one elastic solid (`solid_material_keys`, `beam_material`).
The builders themselves are `beam`, `rings` and `wedge`; the registry is `warpsph.scenes.SCENES`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from warpsph.schema import Key
from warpsph.sim.model import Material, Model


@dataclass
class Probe:
    """A recorded value ``sum_k weights[k] q(particle indices[k])`` of a per-particle quantity q; the
    run evaluates it on the device (`warpsph.runtime.probes`, whose docstring lists the quantities)."""

    name: str
    quantity: str  # displacement, displacement_along, stress, pressure, kinetic_energy, strain_energy, fluid_pressure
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
    """A built case: the model, the real particles' initial velocities, the probes and the domain bounds."""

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
    """A scene as the case validation and the runner see it: its case keys, its check of the validated data
    (a list of problems), its builder ``(case, device) -> Scene``, optionally its acoustic estimate, and its
    named built-in formulas: {hook key: {name: function}}, which a hook key may name instead of a function
    in case.hooks (so that a shipped case needs no code), and its default ``solver.formulation`` with the scene
    keys each formulation sets."""

    schema: dict
    check: Callable[[dict], list]
    build: Callable
    acoustic: Callable[[dict], tuple] | None = None  # validated data -> (h [m], fastest wave speed [m/s])
    formulas: dict = field(default_factory=dict)
    #: ``solver.formulation`` when the case does not name one: the most accurate one measured stable on the scene
    formulation: str = "paper"
    #: {formulation: {case key: value}}: the scene's own keys each formulation sets (the beam's clamp)
    presets: dict = field(default_factory=dict)


def solid_material_keys():
    """The [material] section of a scene with one elastic solid (the beam's, the wedge's plate)."""

    return {
        "density": Key(float, check=lambda v: 0 < v <= 1e5, rule="in (0, 1e5] kg/m^3", doc="kg/m^3"),
        "youngs_modulus": Key(float, check=lambda v: 0 < v <= 1e13, rule="in (0, 1e13] Pa", doc="Pa"),
        "poisson_ratio": Key(float, check=lambda v: -1.0 < v < 0.5, rule="in (-1, 0.5)"),
    }


def beam_material(case) -> Material:
    """The elastic solid of the case's [material] section (`solid_material_keys`)."""
    m = case.data["material"]
    return Material("solid", m["density"], m["youngs_modulus"], m["poisson_ratio"])




