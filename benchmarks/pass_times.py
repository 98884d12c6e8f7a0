"""Time each pair-loop pass on its own: the renormalisation pass and the (fused) rates pass of a block.

    python -m benchmarks.pass_times --device cpu --size 20000 --variants delta riemann_sigma+test1 riemann_p+pu
    python -m benchmarks.pass_times --device cuda:0 --size 1000000 --reps 100

Each pass is launched ``--reps`` times at the state `bench.block_solver` leaves (two steps in, list
built); the row is the fastest launch, synchronised, in ms and in ns per particle. The minimum is
what to compare between two checkouts on a machine whose speed wanders (a shared CPU): slow launches
are interference, never the code. ``--both`` times the one-material loops (the block has one material;
`LoopBuild.one_material`, the Solver's choice on CUDA) and the general loops, launches interleaved.
Run each checkout alternately (``cd <archive> && PYTHONPATH=$PWD python -m benchmarks.pass_times ...``).
On CUDA the launches are direct (no graph), so the times include a launch's few microseconds;
``python -m benchmarks.bench --profile`` has the device time of every kernel in a step.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path


import warp as wp

from benchmarks import bench
from benchmarks.common import device_arg, device_name, output_arg, variant_arg
from warpsph.engine.integrate import make_advance
from warpsph.engine.rates import launch_rates
from warpsph.engine.renormalisation import launch_renormalise


def pass_times(label: str, size: int, device, reps: int, both: bool = False) -> list[dict]:
    """One row of the passes as the Solver builds them; ``both``: instead, one row of the one-material
    loops and one of the general loops (`LoopBuild.one_material` on and off), launches interleaved."""
    model = bench.block_model(size, device)
    solver, a, _ = bench.block_solver(model, label)
    m, nb, f = solver.model, solver.neighbours, solver.fields(a)
    adv = make_advance(m, a, a.v, solver.dt, 0.5, solver.mid, nb, end_of_step=False)  # a step's first half, fused
    # older checkouts have no gradient record (`Scratch.record`); the tool times those too
    record = (solver.scratch.record,) if hasattr(solver.scratch, "record") else ()
    builds = {"solver": solver.build}
    if both:
        builds = {"one": dataclasses.replace(solver.build, one_material=True),
                  "general": dataclasses.replace(solver.build, one_material=False)}
    best = {}
    for rep in range(reps + 1):  # the first round compiles and loads: not timed
        for loops, build in builds.items():
            for name, launch in (
                    ("renorm", lambda: launch_renormalise(solver.scheme, nb, f, m.h, m.n_real, m.device, build)),
                    ("rates", lambda: launch_rates(solver.scheme, nb, f, *record, solver.prm, m.kind, m.body_force,
                                                   solver.rates, m.n_real, m.device, build, adv))):
                t = time.perf_counter()
                launch()
                wp.synchronize_device(device)
                if rep:
                    best[loops, name] = min(best.get((loops, name), float("inf")), time.perf_counter() - t)
    rows = []
    for loops in builds:
        row = {"variant": label, "loops": loops, "n_particles": m.n_real,
               "listed_per_particle": float(nb.count.numpy().mean())}
        for name in ("renorm", "rates"):
            v = best[loops, name]
            row[f"{name}_ms"], row[f"{name}_ns_per_particle"] = 1e3 * v, 1e9 * v / m.n_real
        rows.append(row)
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.pass_times", description=__doc__.splitlines()[0])
    p.add_argument("--device", type=device_arg, default="cpu")
    p.add_argument("--size", type=int, default=20000, help="particles in the block (default 20 000)")
    p.add_argument("--variants", type=variant_arg, nargs="+", default=["delta", "riemann_sigma+test1", "riemann_p+pu"])
    p.add_argument("--reps", type=int, default=40, help="launches per pass; the fastest is kept (default 40)")
    p.add_argument("--both", action="store_true", help="time the one-material and the general loops "
                   "(LoopBuild.one_material on and off; the block has one material), launches interleaved")
    p.add_argument("--json", type=output_arg, help="also write the rows here")
    args = p.parse_args(argv)
    if args.reps < 1 or args.size < 4:
        p.error("--reps must be >= 1 and --size >= 4")
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    print(f"device {device_name(device)}, warp {wp.config.version}, fastest of {args.reps} launches")
    print(f"{'variant':34s} {'loops':8s} {'N':>8s} {'renorm ms':>10s} {'rates ms':>9s} {'renorm ns/p':>12s} "
          f"{'rates ns/p':>11s}")
    rows = []
    for label in args.variants:
        for r in pass_times(label, args.size, device, args.reps, args.both):
            rows.append(r)
            print(f"{label:34s} {r['loops']:8s} {r['n_particles']:8d} {r['renorm_ms']:10.3f} {r['rates_ms']:9.3f} "
                  f"{r['renorm_ns_per_particle']:12.2f} {r['rates_ns_per_particle']:11.2f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"device": device_name(device), "warp": wp.config.version,
                                               "reps": args.reps, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
