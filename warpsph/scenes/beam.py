"""The vibrating cantilever (SPEC 7.1, paper section IV.A): its case keys, check, builder and acoustic estimate;
the thin-plate reference is `warpsph.references.beam_theory`."""

from __future__ import annotations

import math

import numpy as np

from warpsph.physics.smoothing import SUPPORT
from warpsph.scenes.base import STRAIN_ENERGY, Probe, Scene, beam_material, solid_material_keys
from warpsph.schema import FROM_FORMULATION, CaseError, Key
from warpsph.sim.model import FREE, PRESCRIBED, Material, Model, Wall


def beam_schema():

    pos = lambda v: v > 0  # noqa: E731
    return {
        "material": solid_material_keys(),
        "geometry": {
            "length": Key(float, check=pos, rule="> 0", doc="free length L [m]"),
            "thickness": Key(float, check=pos, rule="> 0", doc="thickness H [m]"),
            "resolution": Key(int, check=lambda v: v >= 2, rule=">= 2", doc="particles across the thickness, H/dx"),
            "clamp": Key(str, FROM_FORMULATION, lambda v: v in ("particles", "ghosts"), "particles or ghosts",
                         "particles: a motionless clamp block at x < 0; ghosts: a no-slip ghost wall at x = 0 "
                         "(solver.formulation: accurate ghosts, paper particles)"),
            "clamp_layers": Key(int, 0, lambda v: v >= 0, ">= 0", "layers of clamp particles; 0 = cover the support 2h"),
        },
        "initial": {
            "velocity": Key(str, "", rule="empty, or first_mode (built-in)",
                            doc="initial velocity of the free particles: empty = at rest; \"first_mode\" = the "
                            "built-in first bending mode U_y = xi c f(x) / f(L), c = sqrt(E / rho), f the cantilever's "
                            "mode shape of wave number initial.k (SPEC 7.1); any other name = a function (x, case) -> "
                            "(n, 2) velocity [m/s] in case.hooks (a built-in's name wins over a hook's)", hook=True),
            "xi": Key(float, -65e-6, doc="velocity amplitude factor"),
            "k": Key(float, 3.75, check=pos, rule="> 0", doc="mode wave number [rad/m]"),
        },
    }


def mode_shape(x, k, L):
    """The cantilever's bending mode shape f(x) of wave number k on length L (clamped at x = 0)."""
    kL = k * L
    return (np.cos(kL) + np.cosh(kL)) * (np.cosh(k * x) - np.cos(k * x)) + (np.sin(kL) - np.sinh(kL)) * (
        np.sinh(k * x) - np.sin(k * x)
    )


def first_mode_velocity(x, case):
    """The built-in ``initial.velocity = "first_mode"``: U_y = xi c f(x) / f(L), c = sqrt(E / rho), at the
    (n, 2) positions ``x`` [m]; (n, 2) velocities [m/s]. The same operations, in the same order, as
    cases/beam_hooks.py, so the two give the same floats (tests/unit/test_hooks.py)."""
    c = np.sqrt(case["material.youngs_modulus"] / case["material.density"])
    L, k = case["geometry.length"], case["initial.k"]
    v = np.zeros_like(x)
    v[:, 1] = case["initial.xi"] * c * mode_shape(x[:, 0], k, L) / mode_shape(L, k, L)
    return v


#: the beam's named built-in formulas (`SceneType.formulas`)
BEAM_FORMULAS = {"initial.velocity": {"first_mode": first_mode_velocity}}


def beam_check(d):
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


def beam_acoustic(d):
    """(h, c_l) of a validated beam case, for the fixed-time-step check."""
    g = d["geometry"]
    mat = Material("solid", d["material"]["density"], d["material"]["youngs_modulus"], d["material"]["poisson_ratio"])
    return d["solver"]["h_over_dx"] * g["thickness"] / g["resolution"], mat.cl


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

    # the built-in or the hook that initial.velocity names; none for an empty key, and none for a hook when
    # hooks are off (a resumed run: its velocities come from the checkpoint)
    v = np.zeros((n, 2))
    fn = case.formula("initial.velocity")
    if fn is not None:
        free = kind == FREE
        name = case["initial.velocity"]
        try:
            vf = np.asarray(fn(x[free], case), dtype=np.float64)
        except CaseError:  # a hook's own failure, reported by Case.hook
            raise
        except (TypeError, ValueError) as exc:  # a return value that is no array of numbers
            raise CaseError(f"initial.velocity: {name!r} must return a finite ({int(free.sum())}, 2) array: "
                            f"{exc}") from exc
        if vf.shape != (int(free.sum()), 2) or not np.all(np.isfinite(vf)):
            raise CaseError(f"initial.velocity: {name!r} must return a finite ({int(free.sum())}, 2) array, "
                            f"got shape {vf.shape}")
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
