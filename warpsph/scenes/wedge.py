"""Wedge impact scene (SPEC 7.2, paper section IV.B): an elastic V-wedge entering still water.

Geometry (y up, keel on x = 0, undisturbed free surface y = 0). Each side is a plate of
thickness H whose wetted (lower) face rises from the keel at the deadrise angle beta over the
horizontal projection L. Plate particles sit on a lattice aligned with the side: along-side
columns at s_k = (k + 1/2) ds (ds = L / cos(beta) / n_s, the nearest spacing to dx that fits a whole
number of columns) and rows (j + 1/2) dx from the wetted face, every one FREE. Each side is clamped at
keel and chine as the reference problem defines it: its free span is the whole side, s in [0, S],
S = L / cos(beta), and the clamps are no-slip ghost walls on the sections s = 0 and s = S, at right
angles to the side (the beam's ghost clamp, `scenes.beam`), which mirror the plate for the plate alone.
Nothing about them depends on dx.

The scene is computed in the wedge's frame: the wedge is at rest and the water rises at V (Galilean
invariance of the equations: every term reads velocity differences), so the clamps are walls at rest.
Positions in the output are in that frame; the ``kinetic_energy`` probe is the lab frame's. The wedge
starts ``gap`` spacings above the surface; the clock's origin is the geometric first contact
t_c = gap dx / V (the surface reaches the keel's wetted face).

Water is a rectangular block of FREE fluid particles on the same spacing dx, free surface on top
and (in place of an unbounded ocean) on its far side and bottom. Only x > 0 is modelled: the plane
of symmetry x = 0 is a free-slip ghost wall for the water (its mirror images are the other half of
the water, seen by everything) and for the plate's images (the other side, seen by the water only:
each side is clamped on its own).

The default water block is as small as the probes allow over the run (T = t_c + ``time.end``):
the first pressure wave leaves the keel at the start with speed c0, and its reflection off the
block's edges must not reach the wetted side (|x| <= L) before T. The far side at X therefore
needs X + (X - L) >= c0 T and the bottom at depth D needs 2 D >= c0 T; c0 T gets a 10 % margin
and both 2h more (the kernel). A rigid wall or a larger block changes nothing the probes record
(compared on a run).

Probes: ``keel_pressure`` and ``pressure_x045``, the kernel-weighted average pressure of the
fluid within 2h of the point of the wetted face at x = 0 and x = 0.45 m (a point moving with the
nearest wetted-face particle); ``midspan_deflection``, the displacement of the mid-thickness
line at x = 0.3 m (interpolated between the two nearest columns, averaged over the thickness)
along the plate's inward normal (into the wedge, away from the water: positive when the water
pushes the plate in); ``kinetic_energy`` (lab frame).
"""

from __future__ import annotations

import math

import numpy as np

from warpsph.physics.smoothing import SUPPORT
from warpsph.references.wagner import wagner_keel_pressure
from warpsph.scenes.base import Probe, Scene, SceneType, beam_material, solid_material_keys
from warpsph.schema import Key
from warpsph.sim.model import FREE, Material, Model, Wall

PRESSURE_X = (("keel_pressure", 0.0), ("pressure_x045", 0.45))  #: probe points on the wetted face, x [m]
DEFLECTION_X = 0.3  #: mid-span of the side [m]


def _schema():

    pos = lambda v: v > 0  # noqa: E731
    nonneg = lambda v: v >= 0  # noqa: E731
    return {
        "material": solid_material_keys(),
        "fluid": {
            "density": Key(float, 1000.0, pos, "> 0", "rho0 [kg/m^3]"),
            "sound_speed": Key(float, 1480.0, pos, "> 0", "c0 of the EOS p = c0^2 (rho - rho0) [m/s]"),
        },
        "geometry": {
            "deadrise": Key(float, 10.0, lambda v: 0.0 < v < 60.0, "in (0, 60) degrees", "deadrise angle beta [deg]"),
            "length": Key(float, 0.6, pos, "> 0", "horizontal projection L of each side [m]"),
            "thickness": Key(float, 0.04, pos, "> 0", "plate thickness H [m]"),
            "resolution": Key(int, check=lambda v: v >= 2, rule=">= 2", doc="particles across the thickness, H/dx"),
            "gap": Key(float, 0.1, nonneg, ">= 0", "initial height of the keel above the surface [particle spacings]"),
            "water_width": Key(float, 0.0, nonneg, ">= 0", "water block half-width from the keel [m]; 0 = acoustic rule"),
            "water_depth": Key(float, 0.0, nonneg, ">= 0", "water depth [m]; 0 = acoustic rule"),
        },
        "motion": {
            "velocity": Key(float, 30.0, pos, "> 0", "downward wedge speed V [m/s]"),
        },
    }


def _check(d):
    g = d["geometry"]
    problems = []
    for name, x in PRESSURE_X + (("midspan_deflection", DEFLECTION_X),):
        if x >= g["length"]:
            problems.append(f"geometry.length = {g['length']} m: the probe {name} at x = {x} m lies beyond the chine")
    if 0 < g["water_width"] < g["length"]:
        problems.append("geometry.water_width is narrower than the wedge side")
    if g["length"] / math.cos(math.radians(g["deadrise"])) < 4 * g["thickness"]:
        problems.append("geometry.length is under four plate thicknesses: the side is no plate")
    return problems


MARGIN = 1.1  #: reflections arrive 10 % of the run after its end, at the earliest


def water_extent(L: float, c0: float, T: float, h: float) -> tuple[float, float]:
    """Smallest (half-width X, depth D) whose edge reflections miss the wetted side until T.

    T counts from the start of the run: pairs interact from the start (the gap is below the
    support 2h), so the first wave leaves before the geometric contact."""
    reach = MARGIN * c0 * T
    return 0.5 * (reach + L) + SUPPORT * h, 0.5 * reach + SUPPORT * h


def build_wedge(case, device, water: bool = True) -> Scene:
    """The case's scene; ``water=False``: the plate alone, clamped, in vacuum (its dry modes)."""
    g = case.data["geometry"]
    solid = beam_material(case)
    fluid = Material("water", case["fluid.density"], sound_speed=case["fluid.sound_speed"], fluid=True)
    V = case["motion.velocity"]
    L, H, res = g["length"], g["thickness"], g["resolution"]
    beta = math.radians(g["deadrise"])
    dx = H / res
    h = case["solver.h_over_dx"] * dx
    radius = SUPPORT * h

    # plate of the right side (x > 0), lattice aligned with it, clamped on s = 0 and s = S
    t = np.array([math.cos(beta), math.sin(beta)])
    nrm = np.array([-math.sin(beta), math.cos(beta)])  # inward: into the wedge
    keel = np.array([0.0, g["gap"] * dx])  # wetted face at the keel
    S = L / math.cos(beta)
    n_s = max(2, int(round(S / dx)))
    ds = S / n_s
    K, J = np.meshgrid(np.arange(n_s), np.arange(res), indexing="ij")
    xs = keel + ((K.ravel() + 0.5) * ds)[:, None] * t + ((J.ravel() + 0.5) * dx)[:, None] * nrm
    col, row = K.ravel(), J.ravel()
    SOLID, WATER = 0, 1
    # the clamps: rigid behind, so the water beyond the keel's or the chine's section (the jet past the
    # chine) loads those, not the plate
    clamp = dict(no_slip=True, materials=(SOLID,), acts_on=(SOLID,), rigid_behind=True)
    walls = [Wall(point=tuple(keel), normal=tuple(t), **clamp), Wall(point=tuple(keel + S * t), normal=tuple(-t), **clamp)]

    # water block, rising at V in the wedge's frame
    t_c = g["gap"] * dx / V
    X, D = water_extent(L, fluid.c0, t_c + case["time.end"], h)
    X, D = g["water_width"] or X, g["water_depth"] or D
    nx, ny = (int(math.ceil(X / dx)), int(math.ceil(D / dx))) if water else (0, 0)
    I, Jw = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    xw = np.stack([(I.ravel() + 0.5) * dx, -(Jw.ravel() + 0.5) * dx], axis=1)
    if water:  # the plane of symmetry: the water's mirror for all, the plate's (the other side) for the water
        walls += [Wall(point=(0.0, 0.0), normal=(1.0, 0.0), materials=(WATER,)),
                  Wall(point=(0.0, 0.0), normal=(1.0, 0.0), materials=(SOLID,), acts_on=(WATER,))]

    n_solid, n_fluid = len(xs), len(xw)
    x = np.concatenate([xs, xw])
    kind = np.full(len(x), FREE, np.int32)
    material = np.concatenate([np.full(n_solid, SOLID, np.int32), np.full(n_fluid, WATER, np.int32)])
    mass = np.concatenate([np.full(n_solid, solid.density * ds * dx), np.full(n_fluid, fluid.density * dx * dx)])
    v = np.zeros((len(x), 2))
    v[n_solid:, 1] = V
    reach = radius + 2 * dx  # the ghost search radius 2h + skin / 2, with room
    near = sum(int(np.count_nonzero((d > 0) & (d < reach)))
               for d in ((xs - keel) @ t, S - (xs - keel) @ t, x[:, 0]))
    capacity = int(1.5 * near) + 64

    model = Model(x0=x, mass=mass, material=material, kind=kind, v_prescribed=np.zeros((len(x), 2)),
                  materials=[solid, fluid], dx=dx, h=h, walls=walls, ghost_capacity=capacity, device=device)

    idx_side = np.arange(n_solid)

    def column_weights(s):
        """Indices and weights of the mid-thickness point at arc length s (linear in s)."""
        a = s / ds - 0.5
        k0 = int(math.floor(a))
        f = a - k0
        idx, w = [], []
        for k, wk in ((k0, 1.0 - f), (k0 + 1, f)):
            members = idx_side[col == k]
            idx += list(members)
            w += [wk / len(members)] * len(members)
        return np.asarray(idx), np.asarray(w)

    mid_idx, mid_w = column_weights(DEFLECTION_X / math.cos(beta))
    probes = []
    for name, xp in PRESSURE_X if water else ():
        s = xp / math.cos(beta)
        face = keel + s * t
        bottom = idx_side[row == 0]
        anchor = int(bottom[np.argmin(np.abs(col[bottom] - (s / ds - 0.5)))])
        probes.append(Probe(name, "fluid_pressure", np.array([anchor]), np.ones(1), unit="Pa",
                            description=f"kernel-weighted mean pressure of the fluid within 2h of the wetted face at "
                                        f"x = {xp} m (the point moves with the nearest wetted-face particle)",
                            position=(xp, float(face[1])), offset=tuple(map(float, face - x[anchor]))))
    probes += [
        Probe("midspan_deflection", "displacement_along", mid_idx, mid_w, tuple(map(float, nrm)), "m",
              f"displacement of the mid-thickness line at x = {DEFLECTION_X} m along the inward normal (into the "
              "wedge): positive when the water pushes the side in",
              (DEFLECTION_X, float(keel[1] + DEFLECTION_X * math.tan(beta)))),
        Probe("kinetic_energy", "kinetic_energy", component=(0.0, -V), unit="J / m",
              description="sum 1/2 m |v - (0, V)|^2 of the free particles: the kinetic energy in the lab frame, "
                          "where the wedge moves down at V into water at rest"),
    ]

    margin = 3 * SUPPORT * h
    top = keel[1] + L * math.tan(beta) + H
    bounds = (np.array([-H - margin, -D - margin]), np.array([X + margin, top + margin]))
    info = {"dx": dx, "h": h, "ds": ds, "n_solid": n_solid, "n_fluid": n_fluid, "free_span": S,
            "water_width": nx * dx, "water_depth": ny * dx, "first_contact_time": t_c, "frame_velocity": -V,
            "driven": 1, "c0_fluid": fluid.c0, "cl_solid": solid.cl, "ct_solid": solid.ct,
            "wagner_keel_pressure": wagner_keel_pressure(fluid.density, V, g["deadrise"])}
    return Scene(model, v, probes, bounds, info, time_origin=t_c)


WEDGE = SceneType(_schema(), _check, build_wedge, formulation="accurate")
