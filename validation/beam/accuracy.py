#!/usr/bin/env python3
"""Beam accuracy table: every scheme variant at several resolutions, one JSON line per run.

    python -m validation.beam.accuracy --device cuda:0 --resolutions 10 20 40 --variants all \\
        --end 0.0095 --table out/beam_accuracy.jsonl

A variant is ``scheme[+muscl][:gradient,momentum]``, e.g. ``delta``, ``riemann_p+pu``,
``delta:quadratic,consistent``. Rows already in the table (same variant, resolution and
end time) are skipped, so an interrupted table resumes. Each row holds the report of
``warpsph report`` (period error against the thin-plate period, amplitude ratio per period,
root-moment error) plus wall time, steps and ns per particle-step. The quadratic fit runs
at its stability limit cfl = 0.2 (0.1 with --integrator extrapolated), the others at the case's 0.3.
"""

import argparse
import json
import sys
from pathlib import Path

import warpsph
from benchmarks.common import at_least, device_arg, device_name, positive, variant_or_all_arg
from warpsph.analysis.report import report
from warpsph.runtime.runner import resolve_device
from warpsph.schemes.base import MUSCL_OPTIONS, QUADRATIC_SCHEMES, parse_variant, quadratic_cfl
from warpsph.solver import INTEGRATORS, MIDPOINT_GRADIENTS

BEAM = Path(__file__).resolve().parents[2] / "cases" / "beam.toml"


def all_variants():
    out = [s if m == "none" else f"{s}+{m}" for s, ms in MUSCL_OPTIONS.items() if s != "plain" for m in ms]
    out += [v + ":linear,consistent" for v in ("delta", "riemann_p+pu", "riemann_sigma+test1")]
    out += [s + ":quadratic,consistent" for s in QUADRATIC_SCHEMES if s != "plain"]
    return out


def overrides(variant: str, resolution: int, end: float, clamp: str, fast_math: bool = False,
              integrator: str = "midpoint", gradients: str = "fresh") -> dict:
    scheme, muscl, gradient, momentum = parse_variant(variant)
    # the paper's formulation as the base (CFL 0.3), every option the variant names set explicitly
    o = {"solver.formulation": "paper", "geometry.resolution": resolution, "solver.scheme": scheme, "solver.muscl": muscl,
         "solver.gradient": gradient, "solver.momentum": momentum, "time.end": end, "time.snapshot_interval": 0.0,
         "time.progress_interval": 60.0, "geometry.clamp": clamp}
    if gradient == "quadratic":
        o["solver.cfl"] = quadratic_cfl(integrator)
    if fast_math:
        o["solver.fast_math"] = True
    if integrator != "midpoint":
        o["solver.integrator"] = integrator
    if gradients != "fresh":
        o["solver.midpoint_gradients"] = gradients
    return o


def main():
    p = argparse.ArgumentParser(prog="python -m validation.beam.accuracy", description=__doc__.splitlines()[0])
    p.add_argument("--device", type=device_arg, default="cpu")
    p.add_argument("--resolutions", type=at_least(int, 2, "H/dx"), nargs="+", default=[10])
    p.add_argument("--variants", type=variant_or_all_arg, nargs="+", default=["all"])
    p.add_argument("--end", type=positive(), default=0.0095, help="simulated time [s]")
    p.add_argument("--clamp", default="particles", choices=("particles", "ghosts"), help="geometry.clamp")
    p.add_argument("--math", choices=("exact", "fast"), default="exact",
                   help="fast: solver.fast_math (CUDA's approximate division and square root in the pair loops)")
    p.add_argument("--integrator", choices=INTEGRATORS, default="midpoint", help="solver.integrator")
    p.add_argument("--midpoint-gradients", choices=MIDPOINT_GRADIENTS, default="fresh",
                   help="solver.midpoint_gradients (previous_step: with --integrator extrapolated)")
    p.add_argument("--table", default="out/beam_accuracy.jsonl")
    p.add_argument("--runs", default="out/accuracy_runs", help="folder for the runs' HDF5 files")
    a = p.parse_args()
    variants = list(dict.fromkeys(v for s in a.variants for v in (all_variants() if s == "all" else [s])))
    table, runs = Path(a.table), Path(a.runs)
    table.parent.mkdir(parents=True, exist_ok=True)
    runs.mkdir(parents=True, exist_ok=True)
    done = set()
    if table.exists():
        for line in table.read_text().splitlines():
            r = json.loads(line)
            done.add((r["variant"], r["resolution"], r["end"], r.get("clamp", "particles"), r.get("math", "exact"),
                      r.get("integrator", "midpoint"), r.get("midpoint_gradients", "fresh")))
    dev_name = device_name(resolve_device(a.device))
    for res in a.resolutions:
        for v in variants:
            if (v, res, a.end, a.clamp, a.math, a.integrator, a.midpoint_gradients) in done:
                continue
            case = warpsph.load_case(BEAM, overrides(v, res, a.end, a.clamp, a.math == "fast", a.integrator,
                                                     a.midpoint_gradients))
            path = runs / (f"{v.replace(':', '_').replace(',', '_').replace('+', '_')}_{a.clamp}_{a.math}_r{res}"
                           + ("" if a.integrator == "midpoint" else f"_{a.integrator}")
                           + ("" if a.midpoint_gradients == "fresh" else f"_{a.midpoint_gradients}") + ".h5")
            result = warpsph.run(case, device=a.device, out=path, log=lambda m: None)
            m = report(path)
            m.update(variant=v, end=a.end, clamp=a.clamp, math=a.math, integrator=a.integrator,
                     midpoint_gradients=a.midpoint_gradients, device_name=dev_name, ns_per_particle_step=result.ns_per_particle_step,
                     steps_per_s=result.n_steps / max(result.wall_time_s, 1e-12))
            with table.open("a") as f:
                f.write(json.dumps(m, default=float) + "\n")
            def pct(key, fmt):  # None where the report could not measure it (no period: first-order schemes)
                return "n/a" if m.get(key) is None else format(100 * m[key], fmt) + " %"

            amp = m.get("amplitude_ratio_per_period")
            print(f"{v:40s} {a.clamp:9s} {a.math:5s} {a.integrator:12s} H/dx {res:3d}  period error "
                  f"{pct('period_error', '+7.2f')}  amp/period {'n/a' if amp is None else format(amp, '.4f')}  "
                  f"moment rms {pct('moment_rms_error', '6.2f')}  "
                  f"wall {m['wall_time_s']:7.1f} s  {m['ns_per_particle_step']:7.1f} ns/p-step  [{m['status']}]",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
