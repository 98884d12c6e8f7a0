"""The wedge's plate alone, clamped at both ends, under a suddenly applied uniform pressure: how much the
columns next to the clamps disorder, against resolution and load.

The plate of `cases/wedge.toml` without water (`scenes.wedge.build_wedge(..., water=False)`), loaded by a
body force along the side's inward normal equal to a pressure q on the wetted face (f = q / (rho H)), run
for ``--time`` from rest. The disorder of a clamp column is its displacement along the side minus the
linear fit of that displacement across the thickness (bending moves a column as a line; anything else is
particle-to-particle scatter); the script prints the largest over the two columns next to each clamp, the
mid-span deflection, and their ratio, one line per resolution.

    python -m validation.wedge.clamp_scatter --resolutions 4 6 8 12 [--pressure 8e6] [--time 6e-4]
        [--scheme riemann_p --muscl pu] [--formulation accurate|paper] [--artificial-stress EPS] [--json FILE]

A discretisation error would fall with resolution at a fixed load, and scale with the load; docs/results.md
§3.1 has the measurement.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import warpsph
from warpsph.scenes.wedge import build_wedge
from warpsph.schemes import get_scheme
from warpsph.schemes.base import FORMULATIONS
from warpsph.solver import Solver

WEDGE = Path(__file__).resolve().parents[2] / "cases" / "wedge.toml"


def clamp_scatter(resolution: int, pressure: float, time: float, scheme: str, muscl: str, formulation: str,
                  device: str = "cpu", artificial_stress: float = 0.0) -> dict:
    case = warpsph.load_case(WEDGE, {"geometry.resolution": resolution, "solver.scheme": scheme,
                                     "solver.muscl": muscl, "solver.formulation": formulation})
    scene = build_wedge(case, device, water=False)
    m = scene.model
    beta = math.radians(case["geometry.deadrise"])
    t = np.array([math.cos(beta), math.sin(beta)])
    n = np.array([-t[1], t[0]])
    f = pressure / (case["material.density"] * case["geometry.thickness"])
    loaded = m.replaced(body_force=tuple(f * n))
    s = case.data["solver"]
    solver = Solver(loaded, get_scheme(scheme, muscl, s["gradient"], s["momentum"]), integrator=s["integrator"],
                    cfl=s["cfl"], bounds=scene.bounds, artificial_stress=artificial_stress)
    a, b = loaded.state(), loaded.state()
    dt = solver.stable_dt(a)
    solver.set_dt(dt)
    steps = max(2, int(time / dt) // 2 * 2)
    solver.advance(a, b, steps)
    u = a.u.numpy()[: loaded.n_real].astype(np.float64)
    x = loaded.x0.numpy().astype(np.float64)
    ds = scene.info["ds"]
    along = (x - np.array([0.0, case["geometry.gap"] * m.dx])) @ t
    col = np.floor(along / ds).astype(int)
    scatter = 0.0
    for c in (0, 1, col.max() - 1, col.max()):
        sel = col == c
        eta, ut = x[sel] @ n, u[sel] @ t
        A = np.stack([np.ones_like(eta), eta], 1)
        scatter = max(scatter, float(np.abs(ut - A @ np.linalg.lstsq(A, ut, rcond=None)[0]).max()))
    mid = float((u[np.abs(along - scene.info["free_span"] / 2) < ds] @ n).mean())
    return {"resolution": resolution, "pressure": pressure, "time": steps * dt, "scheme": scheme, "muscl": muscl,
            "formulation": formulation, "artificial_stress": artificial_stress, "scatter_m": scatter, "midspan_m": mid, "ratio": scatter / mid}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m validation.wedge.clamp_scatter", description=__doc__.split("\n")[0])
    p.add_argument("--resolutions", type=int, nargs="+", default=[4, 6, 8, 12])
    p.add_argument("--pressure", type=float, default=8e6, help="Pa (Wagner's keel pressure: 8.02e6)")
    p.add_argument("--time", type=float, default=6e-4, help="s from the load's application")
    p.add_argument("--scheme", default="riemann_p")
    p.add_argument("--muscl", default="pu")
    p.add_argument("--formulation", default="accurate", choices=sorted(FORMULATIONS))
    p.add_argument("--device", default="cpu")
    p.add_argument("--artificial-stress", type=float, default=0.0, help="its epsilon (0: none)")
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    rows = []
    for r in args.resolutions:
        row = clamp_scatter(r, args.pressure, args.time, args.scheme, args.muscl, args.formulation, args.device,
                            args.artificial_stress)
        rows.append(row)
        print(f"H/dx = {r:3d}: clamp-column scatter {row['scatter_m'] * 1e6:8.1f} um, mid-span deflection "
              f"{row['midspan_m'] * 1e3:7.3f} mm, ratio {row['ratio']:.4f}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
