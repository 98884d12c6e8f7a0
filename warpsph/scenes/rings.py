"""Colliding rubber rings (Gray, Monaghan & Swift 2001): the tensile-instability test; its case keys, check and
builder."""

from __future__ import annotations

import math

import numpy as np

from warpsph.physics.smoothing import SUPPORT
from warpsph.scenes.base import STRAIN_ENERGY, Probe, Scene, beam_material
from warpsph.scenes.beam import beam_schema
from warpsph.schema import Key
from warpsph.sim.model import FREE, Model


def rings_schema():

    pos = lambda v: v > 0  # noqa: E731
    return {
        "material": beam_schema()["material"],
        "geometry": {
            "inner_radius": Key(float, check=pos, rule="> 0", doc="ring inner radius [m]"),
            "outer_radius": Key(float, check=pos, rule="> 0", doc="ring outer radius [m]"),
            "gap": Key(float, check=lambda v: v >= 0, rule=">= 0", doc="initial distance between the rings [m]"),
            "resolution": Key(int, check=lambda v: v >= 2, rule=">= 2", doc="particle layers across the ring wall"),
        },
        "initial": {
            "speed": Key(float, check=lambda v: v >= 0, rule=">= 0", doc="speed of each ring towards the other [m/s]"),
        },
    }


def rings_check(d):
    g = d["geometry"]
    if g["outer_radius"] <= g["inner_radius"]:
        return ["geometry.outer_radius must exceed geometry.inner_radius"]
    return []


def ring_particles(r_in: float, r_out: float, layers: int):
    """Concentric circles of particles filling the annulus r_in < r < r_out, centred at 0.

    Layer k sits at r_k = r_in + (k + 1/2) dx, dx = (r_out - r_in) / layers, with
    round(2 pi r_k / dx) particles (every other layer turned by half a spacing); each carries
    the area 2 pi r_k dx / n_k, so the particle areas sum to the annulus exactly.
    Returns positions (n, 2) [m], areas (n,) [m^2] and dx [m].
    """
    dx = (r_out - r_in) / layers
    xs, areas = [], []
    for k in range(layers):
        r = r_in + (k + 0.5) * dx
        n = max(3, int(round(2 * math.pi * r / dx)))
        th = 2 * math.pi * (np.arange(n) + 0.5 * (k % 2)) / n
        xs.append(np.stack([r * np.cos(th), r * np.sin(th)], axis=1))
        areas.append(np.full(n, 2 * math.pi * r * dx / n))
    return np.concatenate(xs), np.concatenate(areas), dx


def build_rings(case, device) -> Scene:
    """Two identical elastic rings approaching each other along x (Gray, Monaghan & Swift 2001).

    Ring centres at x = -+(r_out + gap/2), y = 0; the left ring moves at +speed, the right one
    at -speed. The rings meet through the SPH interactions themselves (no contact model), as in
    the paper. No walls, no ghosts; every particle is free.
    """
    g = case.data["geometry"]
    mat = beam_material(case)
    ring, area, dx = ring_particles(g["inner_radius"], g["outer_radius"], g["resolution"])
    h = case["solver.h_over_dx"] * dx
    off = g["outer_radius"] + 0.5 * g["gap"]
    n1 = len(ring)
    x = np.concatenate([ring - [off, 0.0], ring + [off, 0.0]])
    n = len(x)
    v = np.zeros((n, 2))
    v[:n1, 0], v[n1:, 0] = case["initial.speed"], -case["initial.speed"]
    model = Model(x0=x, mass=mat.density * np.concatenate([area, area]), material=np.zeros(n, np.int32),
                  kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)), materials=[mat], dx=dx, h=h,
                  device=device)
    left = np.arange(n1)
    probes = [
        Probe("left_ring_displacement", "displacement", left, np.full(n1, 1.0 / n1), (0,), "m",
              "mean x-displacement of the left ring (its centre of mass)", (-off, 0.0)),
        Probe("kinetic_energy", "kinetic_energy", unit="J / m", description="sum 1/2 m |v|^2 of all particles"),
        STRAIN_ENERGY,
    ]
    # as high as wide: the rings flatten against each other and bulge in y (0.064 m at 1 ms, against the
    # outer radius 0.04 m), which a box of the rings' own height would take for particles flying off; and as
    # far out as the rings can go by time.end once they have bounced apart (no faster than they came: the
    # delta-SPH rings with the artificial stress left a box without that room at 1.7 ms)
    reach = off + g["outer_radius"] + case["initial.speed"] * case["time.end"] + 3 * SUPPORT * h
    bounds = (np.array([-reach, -reach]), np.array([reach, reach]))
    info = {"dx": dx, "h": h, "particles_per_ring": n1, "c0": mat.c0, "cl": mat.cl, "ct": mat.ct}
    return Scene(model, v, probes, bounds, info)
