#!/usr/bin/env python3
"""Beam step-rate benchmark: steps/s, ns per particle-step and wall time per scheme and resolution.

    python -m benchmarks.bench_beam --device cuda:0 --resolutions 10 20 40 --steps 2000 --json out/bench_beam.json

Kernels are compiled and (on CUDA) the step graph captured before the clock starts; the
timed section is ``Solver.advance`` over ``--steps`` steps followed by a device
synchronisation. ``--no-graph`` times plain launches instead.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import warp as wp

import warpsph
from warpsph.sim.model import State
from warpsph.engine.neighbours import SKIN
from warpsph.scenes import build_scene
from warpsph.schemes.base import MUSCL_OPTIONS, parse_variant, quadratic_cfl
from warpsph.solver import Solver

from benchmarks.common import at_least, device_arg, device_name, measure, output_arg, variant_or_all_arg, variant_scheme

BEAM = Path(__file__).resolve().parents[1] / "cases" / "beam.toml"


def beam_solver(resolution, label, device, use_graph, skin=SKIN, lanes=1, order="lattice", **build):
    """(solver, a, b) for the beam case at H/dx = ``resolution`` with variant ``label``, its
    particles stored in ``order``: lattice (the scene builder's, the default) or morton (Z-order);
    ``build``: the Solver's fast_math and max_registers.

    ``a`` holds the initial state (first-mode velocity), ``b`` is the swap state; dt is the
    acoustic CFL limit. The quadratic fit runs at the accurate formulation's Courant number for the integrator
    (`schemes.base.quadratic_cfl`: 0.3 with the leapfrog, 0.2 with the midpoint, 0.1 with the extrapolated one).
    """
    scheme, muscl, gradient, momentum = parse_variant(label)
    # the paper's formulation as the base (CFL 0.3, particle clamp), the variant's options set explicitly
    o = {"solver.formulation": "paper", "geometry.resolution": resolution, "solver.scheme": scheme,
         "solver.muscl": muscl, "solver.gradient": gradient, "solver.momentum": momentum,
         "solver.particle_order": {"morton": "morton", "lattice": "scene"}[order]}
    o["solver.integrator"] = build.get("integrator", "midpoint")
    if gradient == "quadratic":
        o["solver.cfl"] = quadratic_cfl(o["solver.integrator"])
    case = warpsph.load_case(BEAM, o)
    scene = build_scene(case, device)
    m = scene.model
    solver = Solver(m, variant_scheme(label), cfl=case["solver.cfl"], bounds=scene.bounds, use_graph=use_graph,
                    skin=skin, lanes=lanes, **build)
    a = m.state(v=scene.velocity)
    b = State(m.n_total, m.device)
    b.assign(a)
    solver.set_dt(solver.stable_dt(a))
    solver.advance(a, b, 2)  # compile, capture
    return solver, a, b


def bench(resolution, label, device, steps, use_graph, target_s=1.0):
    """One row: steps/s and ns per particle-step of ``Solver.advance`` on the beam.

    ``steps`` None picks the count from a 2-step probe so the timing lasts ``target_s`` [s].
    """
    solver, a, b = beam_solver(resolution, label, device, use_graph)
    n = solver.model.n_real
    steps, wall = measure(lambda k: solver.advance(a, b, k), solver.model.device, steps, target_s)
    return {"scheme": solver.scheme.label, "resolution": resolution, "n_particles": n,
            "steps": steps, "wall_s": wall, "steps_per_s": steps / wall,
            "ns_per_particle_step": 1e9 * wall / (steps * n), "graph": bool(solver.use_graph)}


def main():
    p = argparse.ArgumentParser(prog="python -m benchmarks.bench_beam", description=__doc__.splitlines()[0])
    p.add_argument("--device", type=device_arg, default="cpu")
    p.add_argument("--resolutions", type=at_least(int, 2, "H/dx"), nargs="+", default=[10, 20])
    p.add_argument("--schemes", type=variant_or_all_arg, nargs="+", default=["delta"],
                   help="variant labels scheme[+muscl][:gradient,momentum], or 'all'")
    p.add_argument("--steps", type=at_least(int, 2), default=200, help="even (default 200)")
    p.add_argument("--no-graph", action="store_true")
    p.add_argument("--json", type=output_arg)
    args = p.parse_args()
    if args.steps % 2:
        p.error("--steps must be even (a Solver advances in double steps)")
    wp.config.quiet = True
    wp.init()
    dev = wp.get_device(args.device)
    every = [f"{s}+{m}" if m != "none" else s for s, ms in MUSCL_OPTIONS.items() for m in ms]
    labels = list(dict.fromkeys(v for s in args.schemes for v in (every if s == "all" else [s])))
    name = device_name(dev)
    rows = []
    print(f"device {dev} ({name}), warp {wp.__version__}, {args.steps} steps per point")
    print(f"{'scheme':22s} {'H/dx':>5s} {'particles':>9s} {'steps/s':>10s} {'ns/p-step':>10s} {'wall s':>8s}")
    for label in labels:
        for res in args.resolutions:
            r = bench(res, label, args.device, args.steps, not args.no_graph)
            r["device"], r["device_name"] = str(dev), name
            rows.append(r)
            print(f"{r['scheme']:22s} {res:5d} {r['n_particles']:9d} {r['steps_per_s']:10.0f} "
                  f"{r['ns_per_particle_step']:10.2f} {r['wall_s']:8.2f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
