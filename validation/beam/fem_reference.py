#!/usr/bin/env python3
"""Converged 2D finite-element periods of the clamped cantilever, against thin-plate theory.

    python -m validation.beam.fem_reference [--json docs/results/fem_periods.json] [--max-refine 32]

For each case (the steel beam of cases/beam.toml, an aluminium plate with L/H = 20 and a soft plate
of the rings' material with L/H = 5) the first bending period is computed with biquadratic (Q2)
quadrilaterals on meshes of 2, 4, ... elements through the thickness (warpsph.references.fem),
Richardson-extrapolated with the observed order, and compared with the thin-plate
(Euler-Bernoulli, plane strain) period of warpsph.references.beam_theory at beta L = 1.87510.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

from warpsph.references.beam_theory import BeamTheory
from warpsph.references.fem import cantilever_convergence

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

BEAM = Path(__file__).resolve().parents[2] / "cases" / "beam.toml"
#: first root of cos(b) cosh(b) = -1 (clamped-free Euler-Bernoulli beam)
BETA1_L = 1.8751040687119611


def cases() -> list[dict]:
    d = tomllib.loads(BEAM.read_text())
    m, g = d["material"], d["geometry"]
    steel = {"name": "steel beam (cases/beam.toml)", "density": m["density"], "youngs_modulus": m["youngs_modulus"],
             "poisson_ratio": m["poisson_ratio"], "length": g["length"], "thickness": g["thickness"],
             "case_k": d["initial"]["k"]}
    aluminium = {"name": "aluminium plate, L/H = 20 (wedge material)", "density": 2700.0, "youngs_modulus": 67.5e9,
                 "poisson_ratio": 0.34, "length": 0.5, "thickness": 0.025}
    soft = {"name": "soft plate, L/H = 5 (rings material)", "density": 1010.0, "youngs_modulus": 4.507e8,
            "poisson_ratio": 0.3975, "length": 0.2, "thickness": 0.04}
    return [steel, aluminium, soft]


def _finite(v: float):
    """v, or None (JSON null) where it is nan or infinite (too few meshes for the quantity)."""
    return v if math.isfinite(v) else None


def run_case(c: dict, refine: tuple, plane: str = "strain") -> dict:
    t0 = time.perf_counter()
    conv = cantilever_convergence(c["length"], c["thickness"], c["density"], c["youngs_modulus"], c["poisson_ratio"],
                                  plane=plane, order=2, refine=refine, element="quad")
    wall = time.perf_counter() - t0
    thin = BeamTheory(c["youngs_modulus"], c["poisson_ratio"], c["density"], c["length"], c["thickness"],
                      BETA1_L / c["length"], 0.0).period
    out = dict(c)
    out.update({
        "slenderness": c["length"] / c["thickness"],
        "plane": plane, "element": "quad", "order": 2,
        "refine": list(conv.refine), "n_dofs": list(conv.n_dofs), "periods": list(conv.periods),
        "changes": [_finite(ch) for ch in conv.changes],
        "observed_order": _finite(conv.observed_order),
        "period": conv.extrapolated,
        "period_spread": _finite(conv.spread),
        "thin_plate_period": thin,
        "ratio_to_thin_plate": conv.extrapolated / thin,
        "wall_s": wall,
    })
    if "case_k" in c:
        # the period the solver's report compares with (the case's k, kL = 1.875 rounded)
        case_thin = BeamTheory(c["youngs_modulus"], c["poisson_ratio"], c["density"], c["length"], c["thickness"],
                               c["case_k"], 0.0).period
        out["thin_plate_period_case_k"] = case_thin
        out["ratio_to_thin_plate_case_k"] = conv.extrapolated / case_thin
    return out


def print_case(r: dict) -> None:
    print(f"\n{r['name']}: rho {r['density']:g}, E {r['youngs_modulus'] / 1e9:g} GPa, nu {r['poisson_ratio']:g}, "
          f"L {r['length']:g} m, H {r['thickness']:g} m, plane {r['plane']}, Q2 quads ({r['wall_s']:.1f} s)")
    print(f"  {'H/h':>4} {'dofs':>8} {'period (ms)':>14} {'change':>10}")
    for n, d, T, ch in zip(r["refine"], r["n_dofs"], r["periods"], r["changes"]):
        print(f"  {n:>4} {d:>8} {T * 1e3:>14.7f} {'' if ch is None else f'{ch * 100:+.4f} %':>10}")
    order = "n/a" if r["observed_order"] is None else f"{r['observed_order']:.2f}"
    spread = "" if r["period_spread"] is None else (
        f" (+- {r['period_spread'] / r['period'] * 100:.4f} %: change from the previous three meshes' value)")
    print(f"  Richardson (observed order {order}): {r['period'] * 1e3:.7f} ms{spread}")
    print(f"  thin plate (beta L = 1.87510): {r['thin_plate_period'] * 1e3:.7f} ms, "
          f"FEM / thin plate = {r['ratio_to_thin_plate']:.5f}")
    if "thin_plate_period_case_k" in r:
        print(f"  thin plate at the case's k = {r['case_k']:g} /m: {r['thin_plate_period_case_k'] * 1e3:.7f} ms, "
              f"FEM / that = {r['ratio_to_thin_plate_case_k']:.5f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, help="write the results here (docs/results/fem_periods.json)")
    p.add_argument("--max-refine", type=int, default=32, help="finest mesh: elements through the thickness")
    p.add_argument("--plane", default="strain", choices=["strain", "stress"])
    a = p.parse_args(argv)
    if a.max_refine < 8:
        p.error("--max-refine must be at least 8 (three meshes from 2 for the extrapolation)")
    refine = []
    n = 2
    while n <= a.max_refine:
        refine.append(n)
        n *= 2
    results = [run_case(c, tuple(refine), a.plane) for c in cases()]
    for r in results:
        print_case(r)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"reference": "warpsph.references.fem (scikit-fem Q2, eigsh shift-invert)",
                                      "command": "python -m validation.beam.fem_reference " + " ".join(
                                          sys.argv[1:] if argv is None else argv),
                                      "cases": results}, indent=2) + "\n")
        print(f"\nwrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
