"""Scene builders: from a validated case to particles, boundaries and probes.

A scene states only what its physics needs: the beam creates no fluid, and with the
default particle clamp no ghosts either; the wedge (`wedge.py`) models half the symmetric
scene behind a mirror and only the water its probes can hear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from .layout import morton_order
from .model import FREE, PRESCRIBED, Material, Model, Wall
from .probes import Probe
from .smoothing import SUPPORT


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
    from .case import Key

    return {
        "density": Key(float, check=lambda v: 0 < v <= 1e5, rule="in (0, 1e5] kg/m^3", doc="kg/m^3"),
        "youngs_modulus": Key(float, check=lambda v: 0 < v <= 1e13, rule="in (0, 1e13] Pa", doc="Pa"),
        "poisson_ratio": Key(float, check=lambda v: -1.0 < v < 0.5, rule="in (-1, 0.5)"),
    }


def _beam_schema():
    from .case import Key

    pos = lambda v: v > 0  # noqa: E731
    return {
        "material": solid_material_keys(),
        "geometry": {
            "length": Key(float, check=pos, rule="> 0", doc="free length L [m]"),
            "thickness": Key(float, check=pos, rule="> 0", doc="thickness H [m]"),
            "resolution": Key(int, check=lambda v: v >= 2, rule=">= 2", doc="particles across the thickness, H/dx"),
            "clamp": Key(str, "particles", lambda v: v in ("particles", "ghosts"), "particles or ghosts"),
            "clamp_layers": Key(int, 0, lambda v: v >= 0, ">= 0", "layers of clamp particles; 0 = cover the support 2h"),
        },
        "initial": {
            "velocity": Key(str, "", doc="hook function (x, case) -> (n, 2) velocity; empty = at rest", hook=True),
            "xi": Key(float, -65e-6, doc="velocity amplitude factor"),
            "k": Key(float, 3.75, check=pos, rule="> 0", doc="mode wave number [rad/m]"),
        },
    }


def _beam_check(d):
    g = d["geometry"]
    problems = []
    nx = g["length"] / (g["thickness"] / g["resolution"])
    if abs(nx - round(nx)) > 1e-6 * nx:
        problems.append(f"geometry.length / (thickness / resolution) = {nx:.4g} must be a whole number of particles")
    if round(nx) < 2:
        problems.append("geometry.length is shorter than two particle spacings")
    if g["clamp"] == "ghosts" and g["clamp_layers"]:
        problems.append("geometry.clamp_layers applies to clamp = \"particles\" only (clamp is \"ghosts\")")
    return problems


def _beam_acoustic(d):
    """(h, c_l) of a validated beam case, for the fixed-time-step check."""
    g = d["geometry"]
    mat = Material("solid", d["material"]["density"], d["material"]["youngs_modulus"], d["material"]["poisson_ratio"])
    return d["solver"]["h_over_dx"] * g["thickness"] / g["resolution"], mat.cl


def beam_material(case) -> Material:
    m = case.data["material"]
    return Material("solid", m["density"], m["youngs_modulus"], m["poisson_ratio"])


def build_beam(case, device) -> Scene:
    """Cantilever clamped at x = 0 (SPEC 7.1), mid-plane at y = 0.

    Clamp "particles": ``clamp_layers`` columns of PRESCRIBED (motionless) particles of the
    same material at x < 0, whose density and stress evolve; "ghosts": a no-slip ghost wall
    at x = 0 (eq. 49-51 with u_g = -u_i) and no clamp particles.
    """
    g = case.data["geometry"]
    mat = beam_material(case)
    L, H, res = g["length"], g["thickness"], g["resolution"]
    dx = H / res
    h = case["solver.h_over_dx"] * dx
    nx = int(round(L / dx))
    layers = g["clamp_layers"] or int(math.ceil(SUPPORT * h / dx))
    if g["clamp"] == "ghosts":
        layers = 0
    ix = np.arange(-layers, nx)
    jy = np.arange(res)
    X, Y = np.meshgrid((ix + 0.5) * dx, -0.5 * H + (jy + 0.5) * dx, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], axis=1)
    col = np.repeat(ix, res)
    kind = np.where(col < 0, PRESCRIBED, FREE).astype(np.int32)
    n = len(x)
    mass = np.full(n, mat.density * dx * dx)

    walls, capacity = [], 0
    if g["clamp"] == "ghosts":
        walls = [Wall(point=(0.0, 0.0), normal=(1.0, 0.0), no_slip=True)]
        capacity = 2 * res * int(math.ceil(SUPPORT * h / dx) + 1) + 16

    model = Model(x0=x, mass=mass, material=np.zeros(n, np.int32), kind=kind, v_prescribed=np.zeros((n, 2)),
                  materials=[mat], dx=dx, h=h, walls=walls, ghost_capacity=capacity, device=device)

    v = np.zeros((n, 2))
    if case["initial.velocity"]:
        fn = case.hook("initial.velocity")
        free = kind == FREE
        try:
            vf = np.asarray(fn(x[free], case), dtype=np.float64)
        except Exception as exc:
            from .case import CaseError
            raise CaseError(f"initial.velocity: hook {case['initial.velocity']!r} failed: {exc}") from exc
        if vf.shape != (int(free.sum()), 2) or not np.all(np.isfinite(vf)):
            from .case import CaseError
            raise CaseError(f"initial.velocity: hook must return a finite ({int(free.sum())}, 2) array, got shape {vf.shape}")
        v[free] = vf

    tip = np.flatnonzero(col == nx - 1)
    root = np.flatnonzero(col == 0)
    y_root = x[root, 1]
    I = H**3 / 12.0
    probes = [
        Probe("tip_deflection", "displacement", tip, np.full(len(tip), 1.0 / len(tip)), (1,), "m",
              "mean y-displacement of the last particle column (x0 = L - dx/2): the mid-thickness deflection",
              (float(x[tip[0], 0]), 0.0)),
        Probe("root_moment", "stress", root, -I * y_root / np.sum(y_root**2), (0, 0), "N m / m",
              "M = -int sigma_xx y dA at the first free column (x0 = dx/2), as -I times the least-squares slope "
              "of sigma_xx(y); positive when the upper fibres are compressed (w'' > 0)",
              (float(x[root[0], 0]), 0.0)),
        Probe("kinetic_energy", "kinetic_energy", unit="J / m", description="sum 1/2 m |v|^2 of the free particles"),
        STRAIN_ENERGY,
    ]
    margin = 3 * SUPPORT * h
    bounds = (np.array([-layers * dx - margin, -0.5 * H - margin]), np.array([L + margin, 0.5 * H + margin]))
    info = {"dx": dx, "h": h, "nx": nx, "clamp_layers": layers, "E_plane_strain": mat.plane_strain_modulus,
            "c_bar": math.sqrt(mat.youngs_modulus / mat.density), "c0": mat.c0, "cl": mat.cl, "ct": mat.ct}
    return Scene(model, v, probes, bounds, info)


def _rings_schema():
    from .case import Key

    pos = lambda v: v > 0  # noqa: E731
    return {
        "material": _beam_schema()["material"],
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


def _rings_check(d):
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
    # outer radius 0.04 m), which a box of the rings' own height would take for particles flying off
    reach = off + g["outer_radius"] + 3 * SUPPORT * h
    bounds = (np.array([-reach, -reach]), np.array([reach, reach]))
    info = {"dx": dx, "h": h, "particles_per_ring": n1, "c0": mat.c0, "cl": mat.cl, "ct": mat.ct}
    return Scene(model, v, probes, bounds, info)


from .wedge import WEDGE  # noqa: E402  (the wedge module builds on Scene and SceneType above)

SCENES = {"beam": SceneType(_beam_schema(), _beam_check, build_beam, _beam_acoustic),
          "rings": SceneType(_rings_schema(), _rings_check, build_rings),
          "wedge": WEDGE}


def build_scene(case, device) -> Scene:
    """The case's scene, its particles stored in ``solver.particle_order``: ``scene`` (the builder's
    order, column by column) or ``morton`` (Z-order of the initial positions on cells dx wide)."""
    scene = SCENES[case["case.scene"]].build(case, device)
    if case["solver.particle_order"] == "morton":
        scene = scene.reordered(morton_order(scene.model.x0.numpy(), scene.model.dx))
    return scene
