#!/usr/bin/env python3
"""Largest stable Courant number of each scheme on the beam, by bisection over short runs.

    python -m validation.stability.cfl_limit --schemes all --resolution 6 --end 0.003 --output out/cfl_limit

Each probe is a beam run with the fixed time step dt = CFL h / c_l (so CFL may exceed the case
schema's cap of 1), judged healthy or not by the stability detectors (`warpsph.analysis.stability`:
non-finite values, kinetic-energy growth, clumping, free-edge noise, amplitude growth). The
bisection keeps the largest healthy and the smallest failing CFL until they are ``--tol``
apart and reports both, with the time to failure of the failing run. Rows go to
``<output>/results.jsonl`` in the sweep table format (plus ``cfl``), so the probes already
made are reused on a rerun (their detectors re-evaluated from the stored files) and
``warpsph chart`` draws them as a stability map.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import warp as wp

import warpsph
from benchmarks.common import at_least, device_arg, positive, variant_or_all_arg
from warpsph.scenes.base import beam_material
from warpsph.schemes.base import MUSCL_OPTIONS
from warpsph.solver import INTEGRATORS, MIDPOINT_GRADIENTS
from warpsph.analysis.stability import assess_file
from warpsph.analysis.sweep import TABLE, point_key, read_table, run_file_name, run_point

BEAM = Path(__file__).resolve().parents[2] / "cases" / "beam.toml"


def probe(spec, scheme, muscl, cfl, base, log):
    """One run at ``cfl``; returns its table row (from the table if it was run before)."""
    case = warpsph.load_case(BEAM, {**base, "solver.scheme": scheme, "solver.muscl": muscl})
    h = case["solver.h_over_dx"] * case["geometry.thickness"] / case["geometry.resolution"]
    dt = float(f"{cfl * h / beam_material(case).cl:.6g}")
    # a probe interval of whole double steps, so the runner's probe rows match its chunks
    interval = 2 * dt * math.ceil(base["time.probe_interval"] / (2 * dt))
    over = {**base, "solver.scheme": scheme, "solver.muscl": muscl, "time.dt": dt,
            "time.probe_interval": float(f"{interval:.9g}")}
    table = spec["output"] / TABLE
    key = point_key(over)
    for row in read_table(table):
        if row["key"] == key and not row["status"].startswith("error"):
            fresh = assess_file(spec["output"] / row["file"]).to_dict()  # the detectors may have changed
            if fresh != row["stability"]:
                row["stability"] = fresh
                with table.open("a") as f:
                    f.write(json.dumps(row, default=float) + "\n")
            return row
    out = spec["output"] / "runs" / run_file_name(over, ["solver.scheme", "solver.muscl", "time.dt"])
    row = {"key": key, **run_point(spec, over, out, warpsph.run, log), "cfl": cfl}  # the nominal CFL
    with table.open("a") as f:
        f.write(json.dumps(row, default=float) + "\n")
    if not row["status"].startswith(("ok", "diverged", "stopped", "failed")):  # failed: the run guard stopped it
        raise RuntimeError(f"{scheme}+{muscl} at CFL {cfl}: {row['status']}")  # a tool failure, not instability
    return row


def healthy(row) -> bool:
    return row["status"] == "ok" and row["stability"]["healthy"]


def bisect(spec, scheme, muscl, lo, hi, tol, base, log):
    """(largest healthy CFL or None, smallest failing CFL or None, its failing row)."""
    r_lo = probe(spec, scheme, muscl, lo, base, log)
    if not healthy(r_lo):
        return None, lo, r_lo
    r_hi = probe(spec, scheme, muscl, hi, base, log)
    if healthy(r_hi):
        return hi, None, None
    while hi - lo > tol:
        mid = round(0.5 * (lo + hi), 4)
        r = probe(spec, scheme, muscl, mid, base, log)
        if healthy(r):
            lo = mid
        else:
            hi, r_hi = mid, r
    return lo, hi, r_hi


def main():
    p = argparse.ArgumentParser(prog="python -m validation.stability.cfl_limit", description=__doc__.splitlines()[0])
    p.add_argument("--schemes", type=variant_or_all_arg, nargs="+", default=["all"], help="scheme or scheme+muscl labels, or 'all'")
    p.add_argument("--resolution", type=at_least(int, 2, "H/dx"), default=6)
    p.add_argument("--end", type=positive(), default=0.003, help="simulated time per probe run [s]")
    p.add_argument("--lo", type=positive(), default=0.3)
    p.add_argument("--hi", type=positive(), default=2.0)
    p.add_argument("--tol", type=positive(), default=0.05)
    p.add_argument("--device", type=device_arg, default="cpu")
    p.add_argument("--output", default="out/cfl_limit")
    p.add_argument("--midpoint-gradients", default="fresh", choices=MIDPOINT_GRADIENTS,
                   help="solver.midpoint_gradients of every probe (default fresh)")
    p.add_argument("--integrator", default="midpoint", choices=INTEGRATORS,
                   help="solver.integrator of every probe (default midpoint)")
    p.add_argument("--verbose", action="store_true", help="show the runs' progress lines")
    args = p.parse_args()
    if not args.lo < args.hi:
        p.error("--lo must be below --hi (the bracket of Courant numbers)")
    wp.config.quiet = True
    every = [f"{s}+{m}" if m != "none" else s for s, ms in MUSCL_OPTIONS.items() for m in ms]
    labels = list(dict.fromkeys(v for s in args.schemes for v in (every if s == "all" else [s])))
    spec = {"case": BEAM, "device": args.device, "output": Path(args.output), "max_wall_s": 170.0}
    (spec["output"] / "runs").mkdir(parents=True, exist_ok=True)
    log = (lambda m: print(m, file=sys.stderr, flush=True)) if args.verbose else (lambda m: None)
    base = {"solver.formulation": "paper", "geometry.resolution": args.resolution, "time.end": args.end, "time.snapshot_interval": args.end / 10,
            "time.progress_interval": 0.5, "time.probe_interval": 1e-5, "time.dt_beyond_cfl": True}
    if args.midpoint_gradients != "fresh":
        base["solver.midpoint_gradients"] = args.midpoint_gradients
    if args.integrator != "midpoint":
        base["solver.integrator"] = args.integrator
    print(f"beam H/dx = {args.resolution}, {args.end * 1e3:g} ms per run, device {args.device}, "
          f"midpoint gradients {args.midpoint_gradients}, integrator {args.integrator}, "
          f"CFL in [{args.lo}, {args.hi}], tol {args.tol}")
    print(f"{'scheme':22s} {'stable CFL':>10s} {'fails at':>9s} {'failure t [ms]':>14s}  detectors")
    for lab in labels:
        scheme, _, muscl = lab.partition("+")
        ok, bad, row = bisect(spec, scheme, muscl or "none", args.lo, args.hi, args.tol, base, log)
        t = row["stability"]["failure_time_s"] if row and "stability" in row else None
        dets = ", ".join(row["stability"]["failed"]) if row and "stability" in row else (row or {}).get("status", "")
        print(f"{lab:22s} {('< %g' % args.lo) if ok is None else ('>= %g' % ok):>10s} "
              f"{'-' if bad is None else f'{bad:g}':>9s} {'-' if t is None else f'{t * 1e3:.3g}':>14s}  {dets}",
              flush=True)


if __name__ == "__main__":
    main()
