#!/usr/bin/env python3
"""The tensile bar: a case where SPH's tensile instability is known to clump the particles, to check the
clumping measure (`warpsph.analysis.clumping`) and each scheme against it.

    python -m validation.rings.tensile_bar --device cpu --out out/tensile_bar.json

A straight piece of the rings' wall: a block of 40 x 10 free particles (dx = 1 mm, the rings' 10 layers across
the wall) between two grips of 6 columns (PRESCRIBED particles; 52 x 10 in all), the rings' rubber and smoothing
length (`cases/rings.toml`: rho0 = 1010 kg/m^3, E = 4.507e8 Pa, nu = 0.3975, h = 1.5 dx), no walls. The grips are
twice the support 2h deep, so that the free particles see only grip particles with a whole neighbourhood (with
grips of 2 columns, ``--grip 2``, the grips' truncated end faces seed the failure next to them earlier:
validation/rings/README.md). Every particle starts in the homogeneous uniaxial-stress motion of the continuum,

    v_x = s eps_dot (x - x_c),   v_y = -s eps_dot nu / (1 - nu) (y - y_c)     (plane strain, sigma_yy = 0),

s = +1 (tension) or -1 (compression), which the grips keep up: the nominal strain grows as s eps_dot t and the
continuum stays homogeneous and free of waves (the lateral velocity is the one the free top and bottom faces
take, so nothing is released at t = 0). eps_dot = 100 /s by default reaches 6 % in 0.6 ms (about 1300 steps),
the order of the rings' (each ring strains by about speed / c0 = 6 % within the first half millisecond of
contact). At 1 % the axial stress is about E / 80. Any departure from the affine motion is numerical: in tension
the tensile instability (plain central SPH with the Wendland C2 at h = 1.5 dx is unstable in tension from the
start: its W'' > 0 at the nearest neighbour, q = 0.67 > 0.5), in compression none is expected.

Every scheme (plain, delta, riemann_p+pu, riemann_sigma+test1) under both formulations (`FORMULATIONS`: "paper", the
linear fit, the paper's sums and the midpoint at CFL 0.3; "accurate", the quadratic fit, the consistent sums and the
leapfrog at CFL 0.3), in tension and in compression, sampled every ``--every`` steps: the clumping measure of the
free (non-grip) particles (ratio of each particle's nearest distance to the one its fitted affine deformation
predicts; fraction below 0.5, 5th percentile, median non-affine residual), the median fitted F_xx - 1 (the strain
the free particles actually carry: it falls back when the bar clumps and lets go), and max |v| of the free particles
over the grips' largest (0.75 in the affine motion: the grips' ends are the fastest particles; growth is motion the
stretch does not explain). The table gives the last finite sample (nominal strain, F_xx - 1, fraction below 0.5, p5,
median non-affine residual over dx), the nominal strain at the first sample with p5 < 0.8 (the lattice departs from
the affine one: pairing or disorder) and at the first flagged one (p5 < 0.5: more than 5 % of the free particles at
less than half their affine nearest distance; "onset"), and the largest |v| growth; ``blow-up`` marks a run that
went non-finite (its last row is the sample before). The JSON holds every sample.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

import warpsph
from warpsph.analysis.clumping import clumping
from warpsph.scenes.base import beam_material
from warpsph.schemes.base import formulation_options
from warpsph.sim.model import FREE, PRESCRIBED, Model, State

ROOT = Path(__file__).resolve().parents[2]
RINGS = ROOT / "cases" / "rings.toml"
SCHEMES = (("plain", "none"), ("delta", "none"), ("riemann_p", "pu"), ("riemann_sigma", "test1"))
FORMULATIONS = ("paper", "accurate")
LOADS = ("tension", "compression")
#: free particles along and across the bar; grip columns at each end: 6 = twice the support 2h = 3 dx, so that the
#: free particles see only grip particles of whole support (with 2 the grips' end faces seed the failure earlier)
NX, NY, GRIP = 40, 10, 6
#: p5 below this: the first departure from the affine lattice (pairing or disorder), reported beside the onset
DEPARTURE = 0.8


def rings_material():
    """(Material, h / dx, dx [m]) of cases/rings.toml."""
    case = warpsph.load_case(RINGS)
    g = case.data["geometry"]
    return beam_material(case), case["solver.h_over_dx"], (g["outer_radius"] - g["inner_radius"]) / g["resolution"]


def bar(load: str, strain_rate: float, device, nx: int = NX, ny: int = NY, grip: int = GRIP):
    """(Model, x0 (n, 2) [m], initial velocity (n, 2) [m/s], free mask) of the bar of ``nx`` x ``ny`` free particles
    between grips of ``grip`` columns (module docstring)."""
    material, h_over_dx, dx = rings_material()
    nx = nx + 2 * grip
    X, Y = np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dx, indexing="ij")
    x0 = np.stack([X.ravel(), Y.ravel()], axis=1)
    n = len(x0)
    s = {"tension": 1.0, "compression": -1.0}[load]
    nu = material.poisson_ratio
    v = np.stack([s * strain_rate * (x0[:, 0] - x0[:, 0].mean()),
                  -s * strain_rate * nu / (1.0 - nu) * (x0[:, 1] - x0[:, 1].mean())], axis=1)
    gripped = (x0[:, 0] < grip * dx) | (x0[:, 0] > (nx - grip) * dx)
    kind = np.where(gripped, PRESCRIBED, FREE).astype(np.int32)
    model = Model(x0=x0, mass=np.full(n, material.density * dx * dx), material=np.zeros(n, np.int32), kind=kind,
                  v_prescribed=np.where(gripped[:, None], v, 0.0), materials=[material], dx=dx, h=h_over_dx * dx,
                  device=device)
    return model, x0, v, ~gripped


def run_bar(scheme: str, muscl: str, formulation: str, load: str, device="cpu", strain_rate: float = 100.0,
            final_strain: float = 0.06, every: int = 50, grip: int = GRIP, artificial_stress: float = 0.0) -> dict:
    """One run to the nominal strain ``final_strain`` (the grips' strain, eps_dot t), the clumping measure every
    ``every`` (even) steps; the run's row: options, dt, steps, the samples and the summary (module docstring).
    ``grip``: grip columns at each end (the free part keeps its NX x NY); ``artificial_stress``: its epsilon
    (`Solver`)."""
    model, x0, v0, free = bar(load, strain_rate, device, grip=grip)
    opts = formulation_options(formulation)
    sch = warpsph.get_scheme(scheme, muscl, opts["solver.gradient"], opts["solver.momentum"])
    margin = 0.25 * (x0.max(axis=0) - x0.min(axis=0)).max()  # room for the stretch in the neighbour grid
    solver = warpsph.Solver(model, sch, cfl=opts["solver.cfl"], integrator=opts["solver.integrator"],
                            bounds=(x0.min(axis=0) - margin, x0.max(axis=0) + margin),
                            artificial_stress=artificial_stress)
    a = model.state(v=v0)
    b = State(model.n_total, model.device)
    dt = solver.stable_dt(a)
    solver.set_dt(dt)
    n = model.n_real
    chunks = max(1, math.ceil(final_strain / (strain_rate * dt * every)))
    v_grip = float(np.linalg.norm(v0[~free], axis=1).max())
    samples, blew_up, onset, departure = [], False, None, None
    t_wall = time.perf_counter()
    for k in range(1, chunks + 1):
        solver.advance(a, b, every)
        x = a.x.numpy()[:n].astype(np.float64)
        v = a.v.numpy()[:n].astype(np.float64)
        steps = k * every
        strain = strain_rate * steps * dt
        if not (np.isfinite(x).all() and np.isfinite(v).all()):
            blew_up = True
            samples.append({"steps": steps, "strain": strain, "non_finite": True})
            break
        c = clumping(x, x0, model.dx, mask=free)
        row = {"steps": steps, "time_s": steps * dt, "strain": strain,
               "Fxx_minus_1": float(np.nanmedian(c.F[free, 0, 0]) - 1.0),
               "v_growth": float(np.linalg.norm(v[free], axis=1).max() / v_grip), **c.summary()}
        samples.append(row)
        if onset is None and c.flagged:
            onset = strain
        if departure is None and c.p5 < DEPARTURE:
            departure = strain
    wall = time.perf_counter() - t_wall
    last = next((s for s in reversed(samples) if not s.get("non_finite")), {})
    return {"scheme": scheme, "muscl": muscl, "formulation": formulation, "load": load, "grip": grip,
            "integrator": opts["solver.integrator"], "gradient": opts["solver.gradient"],
            "momentum": opts["solver.momentum"], "cfl": opts["solver.cfl"], "strain_rate": strain_rate, "dt": dt,
            "steps": samples[-1]["steps"], "wall_s": wall, "blew_up": blew_up, "onset_strain": onset,
            "departure_strain": departure,
            "final_strain": last.get("strain", 0.0), "blow_up_strain": samples[-1]["strain"] if blew_up else None,
            "final": last,
            "max_v_growth": max((s["v_growth"] for s in samples if "v_growth" in s), default=float("nan")),
            "max_fraction": max((s["fraction"] for s in samples if "fraction" in s), default=float("nan")),
            "samples": samples}


def table(rows) -> str:
    head = (f"{'scheme':<20} {'formulation':<9} {'load':<11} {'strain':>7} {'F_xx-1':>7} {'fraction':>8} "
            f"{'p5':>6} {'non-affine':>10} {'p5<0.8':>6} {'onset':>6} {'max|v|':>7}  blow-up")
    lines = [head, "-" * len(head)]
    for r in rows:
        f = r["final"]
        name = r["scheme"] + ("" if r["muscl"] == "none" else "+" + r["muscl"])
        onset, dep = ("-" if r[k] is None else f"{100 * r[k]:.1f}%" for k in ("onset_strain", "departure_strain"))
        blown = f"yes, at {100 * r['blow_up_strain']:.2f}%" if r["blew_up"] else "no"
        lines.append(f"{name:<20} {r['formulation']:<9} {r['load']:<11} {100 * r['final_strain']:6.2f}% "
                     f"{100 * f.get('Fxx_minus_1', float('nan')):6.2f}% {f.get('fraction', float('nan')):8.3f} "
                     f"{f.get('p5', float('nan')):6.3f} {f.get('nonaffine_median', float('nan')):10.3f} {dep:>6} "
                     f"{onset:>6} "
                     f"{r['max_v_growth']:7.2f}  {blown}")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", type=Path, default=Path("out/tensile_bar.json"))
    p.add_argument("--strain-rate", type=float, default=100.0, help="eps_dot [1/s]")
    p.add_argument("--final-strain", type=float, default=0.06, help="nominal strain at the end of each run")
    p.add_argument("--every", type=int, default=50, help="steps between samples (even)")
    p.add_argument("--grip", type=int, default=GRIP, help="grip columns at each end (the free part stays 40 x 10)")
    p.add_argument("--artificial-stress", type=float, default=0.0, help="its epsilon (0: none)")
    args = p.parse_args(argv)
    if args.every <= 0 or args.every % 2:
        p.error("--every takes a positive even number of steps")
    if args.grip < 1:
        p.error("--grip takes at least one column (the grips hold the stretch)")
    wp.init()
    rows = []
    for scheme, muscl in SCHEMES:
        for formulation in FORMULATIONS:
            for load in LOADS:
                r = run_bar(scheme, muscl, formulation, load, args.device, args.strain_rate, args.final_strain,
                            args.every, args.grip, args.artificial_stress)
                rows.append(r)
                print(table([r]).splitlines()[-1], f"({r['wall_s']:.1f} s)", file=sys.stderr, flush=True)
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    print(table(rows))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"device": str(wp.get_device(args.device)), "commit": commit,
                                    "date": datetime.date.today().isoformat(), "strain_rate": args.strain_rate,
                                    "final_strain": args.final_strain, "every": args.every, "grip": args.grip,
                                    "runs": rows},
                                   indent=1, default=float))


if __name__ == "__main__":
    main()
