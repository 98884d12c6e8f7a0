#!/usr/bin/env python3
"""Beam period error against wall time, every scheme and formulation: the chart and the wall time to 1 %.

    python -m validation.beam.headline docs/results/beam_accuracy_leapfrog_ghosts_h100.jsonl \\
        docs/results/beam_accuracy_midpoint_ghosts_r20_r40_h100.jsonl docs/results/beam_accuracy_paper_h100.jsonl \\
        --chart docs/figures/beam_error_vs_wall_h100.png --device-label "NVIDIA H100"

Reads tables of `validation.beam.accuracy` (one JSON line per run: variant, clamp, integrator, resolution, period
and wall time of the whole run, compiled kernels excluded) and groups the rows into series (variant, clamp and
stepper: one formulation and scheme each, over resolution). Each row's error is taken against the converged
plane-strain FEM period of the seed's cantilever (`warpsph.references.fem`, computed here, not read from the
rows). For every series it prints the rows and the wall time at which its error falls to 1 %, interpolated
log-log between the two resolutions that bracket it ("> W s" where the finest row is still above 1 %, "< W s"
where the coarsest is already below), and draws |error| against wall time, log-log, one line per series.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from warpsph.analysis.report import fem_period
from warpsph.runtime.case import load_case

BEAM = Path(__file__).resolve().parents[2] / "cases" / "beam.toml"
TARGET = 0.01  #: the period error the headline asks the wall time for


def seed_fem_period() -> float:
    """The FEM first-mode period [s] of the beam of cases/beam.toml (the accuracy tool's runs)."""
    c = load_case(BEAM)
    return fem_period(c["geometry.length"], c["geometry.thickness"], c["material.density"],
                      c["material.youngs_modulus"], c["material.poisson_ratio"])


def series(rows: list[dict], fem: float) -> dict:
    """{(variant, clamp, integrator): [(resolution, wall s, error vs FEM), ...] by resolution} of the finished rows."""
    out = {}
    for r in rows:
        if r.get("status") != "ok" or not r.get("period_s"):
            continue
        key = (r["variant"], r["clamp"], r.get("integrator", "midpoint"))
        out.setdefault(key, {})[r["resolution"]] = (r["resolution"], r["wall_time_s"], r["period_s"] / fem - 1.0)
    return {k: [v[res] for res in sorted(v)] for k, v in out.items()}


def wall_to(points: list[tuple], target: float = TARGET) -> str:
    """The wall time at which |error| reaches ``target``, log-log between the bracketing rows."""
    errs = [abs(e) for _, _, e in points]
    if errs[0] <= target:
        return f"< {points[0][1]:.1f} s"
    for (_, w0, _), (_, w1, _), e0, e1 in zip(points, points[1:], errs, errs[1:]):
        if e0 > target >= e1:
            f = math.log(e0 / target) / math.log(e0 / e1)
            return f"{math.exp(math.log(w0) + f * math.log(w1 / w0)):.1f} s"
    return f"> {points[-1][1]:.1f} s"


def label(key: tuple) -> str:
    variant, clamp, integrator = key
    formulation = "accurate" if variant.endswith(":quadratic,consistent") and clamp == "ghosts" else "paper"
    return f"{variant.split(':')[0]}, {formulation}, {integrator}"


def chart(groups: dict, path: Path, device: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    for key, pts in sorted(groups.items()):
        walls, errs = [w for _, w, _ in pts], [abs(e) * 100 for _, _, e in pts]
        style = "-o" if label(key).split(", ")[1] == "accurate" else "--s"
        ax.plot(walls, errs, style, label=label(key))
        for res, w, e in pts:
            ax.annotate(str(res), (w, abs(e) * 100), textcoords="offset points", xytext=(4, 3), fontsize=7)
    ax.axhline(TARGET * 100, color="grey", lw=0.8)
    ax.set(xscale="log", yscale="log", xlabel=f"wall time of the 9.5 ms run [s], {device}",
           ylabel="|period error| against the FEM period [%]",
           title="Beam: period error against wall time (labels: H/dx)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m validation.beam.headline", description=__doc__.splitlines()[0])
    p.add_argument("tables", nargs="+", type=Path, help="JSON-lines tables of validation.beam.accuracy")
    p.add_argument("--chart", type=Path, help="PNG to draw")
    p.add_argument("--device-label", help="the device as the chart names it (default: the rows' device field)")
    a = p.parse_args(argv)
    rows = [json.loads(line) for t in a.tables for line in t.read_text().splitlines() if line.strip()]
    fem = seed_fem_period()
    groups = series(rows, fem)
    devices = sorted({r.get("device", "?") for r in rows})
    print(f"FEM period {fem * 1e3:.4f} ms; devices {', '.join(devices)}")
    print(f"{'series':52s} {'H/dx: error vs FEM (wall s)':60s} wall to 1 %")
    for key, pts in sorted(groups.items()):
        cells = "  ".join(f"{res}: {e * 100:+.2f} % ({w:.1f})" for res, w, e in pts)
        print(f"{label(key):52s} {cells:60s} {wall_to(pts)}")
    if a.chart:
        chart(groups, a.chart, a.device_label or ", ".join(devices))
        print(a.chart)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
