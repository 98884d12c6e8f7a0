"""Wedge impact scene (SPEC 7.2, paper section IV.B): an elastic V-wedge entering still water.

Geometry (y up, keel on x = 0, undisturbed free surface y = 0). Each side is a plate of
thickness H whose wetted (lower) face rises from the keel at the deadrise angle beta over the
horizontal projection L. Plate particles sit on a lattice aligned with the side: along-side
columns at s_k = (k + 1/2) ds (ds = L / cos(beta) / n_s, the nearest spacing to dx that fits a whole
number of columns) and rows (j + 1/2) dx from the wetted face. The first and last
``clamp_layers`` columns of each side (default: enough to cover the kernel support 2h) are the
supports: PRESCRIBED particles moving with the wedge velocity (0, -V); the span between them is
free and deforms. The wedge starts ``gap`` spacings above the surface and every plate particle
starts at (0, -V); the clock's origin is the geometric first contact t_c = gap dx / V (the wetted
face at the keel reaches y = 0).

Water is a rectangular block of FREE fluid particles on the same spacing dx, free surface on top
and (in place of an unbounded ocean) on its far side and bottom. ``model = "half"`` models x > 0
only, with a free-slip ghost wall on x = 0: the mirror images of the fluid and of the keel end of
the plate are exactly the other half of the symmetric scene. ``"full"`` builds both sides.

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
pushes the plate in), minus that of the supports; ``kinetic_energy``.
"""

from __future__ import annotations

import math

import numpy as np

from warpsph.physics.smoothing import SUPPORT
from warpsph.references.wagner import wagner_keel_pressure
from warpsph.scenes.base import Probe, Scene, SceneType, beam_material, solid_material_keys
from warpsph.schema import Key
from warpsph.sim.model import FREE, PRESCRIBED, Material, Model, Wall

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
            "clamp_layers": Key(int, 0, nonneg, ">= 0", "support columns at each end of a side; 0 = cover 2h"),
            "gap": Key(float, 0.1, nonneg, ">= 0", "initial height of the keel above the surface [particle spacings]"),
            "water_width": Key(float, 0.0, nonneg, ">= 0", "water block half-width from the keel [m]; 0 = acoustic rule"),
            "water_depth": Key(float, 0.0, nonneg, ">= 0", "water depth [m]; 0 = acoustic rule"),
            "model": Key(str, "half", lambda v: v in ("half", "full"), "half or full",
                         "half: x > 0 with a mirror (free-slip ghost wall) at the keel; full: both sides"),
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
    if g["thickness"] / g["resolution"] * 2 * (g["clamp_layers"] or 3) >= g["length"] / 2:
        problems.append("the supports cover more than half of the side: raise geometry.resolution")
    if d["solver"]["gradient"] == "quadratic":
        problems.append("solver.gradient = 'quadratic' is not available for the wedge: with water it was measured "
                        "unstable (riemann_p + pu blows up at 0.18 ms, riemann_sigma + test1 at 2.0 ms, H/dx = 3; "
                        "docs/results.md, 'Options on the wedge, and what fails')")
    return problems


MARGIN = 1.1  #: reflections arrive 10 % of the run after its end, at the earliest


def water_extent(L: float, c0: float, T: float, h: float) -> tuple[float, float]:
    """Smallest (half-width X, depth D) whose edge reflections miss the wetted side until T.

    T counts from the start of the run: pairs interact from the start (the gap is below the
    support 2h), so the first wave leaves before the geometric contact."""
    reach = MARGIN * c0 * T
    return 0.5 * (reach + L) + SUPPORT * h, 0.5 * reach + SUPPORT * h


def build_wedge(case, device) -> Scene:
    g = case.data["geometry"]
    solid = beam_material(case)
    water = Material("water", case["fluid.density"], sound_speed=case["fluid.sound_speed"], fluid=True)
    V = case["motion.velocity"]
    L, H, res = g["length"], g["thickness"], g["resolution"]
    beta = math.radians(g["deadrise"])
    dx = H / res
    h = case["solver.h_over_dx"] * dx
    full = g["model"] == "full"

    # plate of the right side (x > 0), lattice aligned with it
    t = np.array([math.cos(beta), math.sin(beta)])
    nrm = np.array([-math.sin(beta), math.cos(beta)])  # inward: into the wedge
    keel = np.array([0.0, g["gap"] * dx])  # wetted face at the keel
    n_s = max(2, int(round(L / math.cos(beta) / dx)))
    ds = L / math.cos(beta) / n_s
    K, J = np.meshgrid(np.arange(n_s), np.arange(res), indexing="ij")
    xs = keel + ((K.ravel() + 0.5) * ds)[:, None] * t + ((J.ravel() + 0.5) * dx)[:, None] * nrm
    col, row = K.ravel(), J.ravel()
    keep = xs[:, 0] > 0.25 * dx  # the inner face crosses x = 0 near the keel: cut the side there
    xs, col, row = xs[keep], col[keep], row[keep]
    layers = g["clamp_layers"] or int(math.ceil(SUPPORT * h / dx))
    support = (col < layers) | (col >= n_s - layers)

    # water block
    t_c = g["gap"] * dx / V
    X, D = water_extent(L, water.c0, t_c + case["time.end"], h)
    X, D = g["water_width"] or X, g["water_depth"] or D
    nx, ny = int(math.ceil(X / dx)), int(math.ceil(D / dx))
    I, Jw = np.meshgrid(np.arange(-nx if full else 0, nx), np.arange(ny), indexing="ij")
    xw = np.stack([(I.ravel() + 0.5) * dx, -(Jw.ravel() + 0.5) * dx], axis=1)

    if full:  # mirror the side onto x < 0
        xs = np.concatenate([xs, xs * [-1.0, 1.0]])
        col, row, support = np.tile(col, 2), np.tile(row, 2), np.tile(support, 2)
    n_solid, n_fluid = len(xs), len(xw)
    x = np.concatenate([xs, xw])
    kind = np.concatenate([np.where(support, PRESCRIBED, FREE), np.full(n_fluid, FREE)]).astype(np.int32)
    material = np.concatenate([np.zeros(n_solid, np.int32), np.ones(n_fluid, np.int32)])
    mass = np.concatenate([np.full(n_solid, solid.density * ds * dx), np.full(n_fluid, water.density * dx * dx)])
    v = np.zeros((len(x), 2))
    v[:n_solid, 1] = -V
    v_prescribed = np.where((kind == PRESCRIBED)[:, None], v, 0.0)

    walls, capacity = [], 0
    if not full:
        walls = [Wall(point=(0.0, 0.0), normal=(1.0, 0.0))]  # free-slip mirror
        near = int(np.count_nonzero(x[:, 0] < SUPPORT * h + 2 * dx))
        capacity = int(1.5 * near) + 64

    model = Model(x0=x, mass=mass, material=material, kind=kind, v_prescribed=v_prescribed,
                  materials=[solid, water], dx=dx, h=h, walls=walls, ghost_capacity=capacity, device=device)

    # probes (on the right side: the first n_side solid particles)
    n_side = n_solid // 2 if full else n_solid
    idx_side = np.arange(n_side)

    def column_weights(s):
        """Indices and weights of the mid-thickness point at arc length s (linear in s)."""
        a = s / ds - 0.5
        k0 = int(math.floor(a))
        f = a - k0
        idx, w = [], []
        for k, wk in ((k0, 1.0 - f), (k0 + 1, f)):
            members = idx_side[col[:n_side] == k]
            idx += list(members)
            w += [wk / len(members)] * len(members)
        return np.asarray(idx), np.asarray(w)

    sup = idx_side[support[:n_side]]
    mid_idx, mid_w = column_weights(DEFLECTION_X / math.cos(beta))
    probes = []
    for name, xp in PRESSURE_X:
        s = xp / math.cos(beta)
        face = keel + s * t
        bottom = idx_side[row[:n_side] == 0]
        anchor = int(bottom[np.argmin(np.abs(col[bottom] - (s / ds - 0.5)))])
        probes.append(Probe(name, "fluid_pressure", np.array([anchor]), np.ones(1), unit="Pa",
                            description=f"kernel-weighted mean pressure of the fluid within 2h of the wetted face at "
                                        f"x = {xp} m (the point moves with the nearest wetted-face particle)",
                            position=(xp, float(face[1])), offset=tuple(map(float, face - x[anchor]))))
    probes += [
        Probe("midspan_deflection", "displacement_along", np.concatenate([mid_idx, sup]),
              np.concatenate([mid_w, np.full(len(sup), -1.0 / len(sup))]), tuple(map(float, nrm)), "m",
              f"displacement of the mid-thickness line at x = {DEFLECTION_X} m along the inward normal (into the "
              "wedge) minus that of the supports: positive when the water pushes the side in",
              (DEFLECTION_X, float(keel[1] + DEFLECTION_X * math.tan(beta)))),
        Probe("kinetic_energy", "kinetic_energy", unit="J / m", description="sum 1/2 m |v|^2 of the free particles"),
    ]

    margin = 3 * SUPPORT * h
    top = keel[1] + L * math.tan(beta) + H
    bounds = (np.array([(-X if full else 0.0) - margin, -D - margin]), np.array([X + margin, top + margin]))
    info = {"dx": dx, "h": h, "ds": ds, "n_solid": n_solid, "n_fluid": n_fluid, "clamp_layers": layers,
            "water_width": nx * dx, "water_depth": ny * dx, "first_contact_time": t_c,
            "c0_fluid": water.c0, "cl_solid": solid.cl, "ct_solid": solid.ct,
            "wagner_keel_pressure": wagner_keel_pressure(water.density, V, g["deadrise"])}
    return Scene(model, v, probes, bounds, info, time_origin=t_c)


WEDGE = SceneType(_schema(), _check, build_wedge)
