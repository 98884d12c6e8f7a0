#!/usr/bin/env python3
"""Long beam runs: amplitude per period and energy drift over many periods, one JSON line per variant.

    python -m validation.beam.long_run --device cuda:0 --resolution 10 --periods 20 \\
        --variants delta riemann_p+pu riemann_sigma+test1 --table out/long_run.jsonl \\
        --chart docs/figures/beam_long_run.png

A variant is ``scheme[+muscl][:gradient,momentum]`` (``warpsph.schemes.base.parse_variant``), run
with the case settings of ``validation.beam.accuracy`` (the quadratic fit at cfl 0.2; ``--integrator`` and
``--midpoint-gradients`` set the stepper, the quadratic fit then at that integrator's limit) for
``periods`` thin-plate periods (T = 7.2896 ms). Each finished run appends one row to the
table: period, the tip-deflection peaks (one per half period, between zero crossings), the
amplitude of each period over the first one, and the total energy E = kinetic + strain
(probes ``kinetic_energy`` and ``strain_energy``) against time, decimated to about 32 samples
per period, with its drift E(last period) / E(0) - 1.

Resumable at two levels: a variant whose row is in the table (same variant, clamp,
resolution and periods) is skipped, and a run file left behind by an interrupted or killed
invocation (checkpoints every period, written on SIGINT/SIGTERM too) is continued from its
last checkpoint. A signal stops the tool with exit code 128 + signal after the checkpoint;
run it again to continue. ``--chart-only`` redraws the chart from the table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import h5py
import numpy as np

import warpsph
from validation.beam.accuracy import BEAM, overrides
from benchmarks.common import device_name
from warpsph.references.beam_theory import BeamTheory
from warpsph.schema import CaseError
from warpsph.analysis.report import beam_metrics, half_period_extrema, zero_crossings
from warpsph.runtime.runner import resolve_device, resume
from warpsph.solver import INTEGRATORS, MIDPOINT_GRADIENTS

SAMPLES_PER_PERIOD = 32  #: energy samples kept per theoretical period in a row


def row_key(r) -> tuple:
    return (r["variant"], r["clamp"], r["resolution"], r["periods"], r.get("integrator", "midpoint"),
            r.get("midpoint_gradients", "fresh"))


def read_rows(table) -> list[dict]:
    table = Path(table)
    if not table.is_file():
        return []
    rows = []
    for n, line in enumerate(table.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as exc:
            raise CaseError(f"{table}: line {n} is not JSON ({exc.msg})") from exc
    return rows


def row_from_file(path, variant: str, clamp: str, periods: float, integrator: str = "midpoint",
                  gradients: str = "fresh") -> dict:
    """The table row of a finished (or failed) run file."""
    with h5py.File(path, "r") as f:
        case = json.loads(f.attrs["case_data"])
        g = f["probes"]
        t, tip, mom = g["time"][()], g["tip_deflection"][()], g["root_moment"][()]
        total = g["kinetic_energy"][()] + g["strain_energy"][()]
        x_tip, x_root = float(g["tip_deflection"].attrs["position"][0]), float(g["root_moment"].attrs["position"][0])
        attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
    theory = BeamTheory.from_case(case)
    T = theory.period
    m = beam_metrics(t, tip, mom, theory, x_tip, x_root)
    amp, amp_t = (a.tolist() for a in half_period_extrema(t, tip, zero_crossings(t, tip)))
    per_period = amp[0::2]  # same-sign peaks: one per period
    keep = max(1, int(round(T / (SAMPLES_PER_PERIOD * case["time"]["probe_interval"]))))
    last = t >= t[-1] - T
    row = {"variant": variant, "clamp": clamp, "resolution": case["geometry"]["resolution"], "periods": periods,
           "integrator": integrator, "midpoint_gradients": gradients,
           "end": case["time"]["end"], "status": str(attrs["status"]), "device": str(attrs["device"]),
           "n_particles": int(attrs["n_particles"]), "n_steps": int(attrs["n_steps"]), "dt": float(attrs["dt"]),
           "wall_time_s": float(attrs["wall_time_s"]), "theory_period_s": T, "t_end_s": float(t[-1]),
           "period_s": m.get("period_s"), "period_error": m.get("period_error"), "crossings": m["crossings"],
           "peaks_m": amp, "peak_times_s": amp_t,
           "amplitude_per_period": [a / per_period[0] for a in per_period] if per_period else [],
           "energy_initial_J": float(total[0]), "energy_drift": float(total[last].mean() / total[0] - 1.0),
           "energy_t_s": t[::keep].tolist(), "energy_J": total[::keep].tolist(), "file": str(path)}
    row["ns_per_particle_step"] = 1e9 * row["wall_time_s"] / max(1, row["n_steps"] * row["n_particles"])
    row["steps_per_s"] = row["n_steps"] / max(row["wall_time_s"], 1e-12)
    return row


def variant_overrides(variant: str, res: int, clamp: str, integrator: str = "midpoint", gradients: str = "fresh") -> dict:
    """The case overrides of a variant (time.end a placeholder, 1 s); a malformed label is a CaseError."""
    try:
        return overrides(variant, res, 1.0, clamp, integrator=integrator, gradients=gradients)
    except ValueError as exc:
        raise CaseError(f"variant {variant!r}: expected scheme[+muscl][:gradient,momentum] ({exc})") from exc


def run_file(runs: Path, variant: str, clamp: str, res: int, periods: float, integrator: str = "midpoint",
             gradients: str = "fresh") -> Path:
    safe = variant.replace(":", "_").replace(",", "_").replace("+", "_")
    stepper = ("" if integrator == "midpoint" else f"_{integrator}") + ("" if gradients == "fresh" else f"_{gradients}")
    return runs / f"{safe}_{clamp}_r{res}_p{periods:g}{stepper}.h5"


def _continuable(path: Path) -> str:
    """``done`` (finished or failed: read it), ``resume`` (has a checkpoint) or ``new``."""
    if not path.is_file():
        return "new"
    try:
        with h5py.File(path, "r") as f:
            status = str(f.attrs.get("status", ""))
            complete = bool(f.attrs.get("complete", False))
            ckpt = "checkpoint" in f and len(f["checkpoint"]) > 0
    except BlockingIOError:  # HDF5's file lock: another process writes it right now
        raise CaseError(f"{path} is open for writing by another process (a long_run of the same variant?)") from None
    except OSError:
        return "new"  # unreadable (killed while the file was created): start over
    if complete or status.startswith("failed"):
        return "done"
    return "resume" if ckpt else "new"


def run_variant(variant, clamp, res, periods, period_s, device, runs, log, integrator="midpoint", gradients="fresh"):
    """Run (or continue) one variant for ``periods`` periods of ``period_s`` [s]; returns (row, 0),
    or (None, signal number) when a signal stopped it (its checkpoint is kept)."""
    o = variant_overrides(variant, res, clamp, integrator, gradients)
    o["time.end"] = periods * period_s
    o["time.checkpoint_interval"] = period_s
    case = warpsph.load_case(BEAM, o)
    path = run_file(runs, variant, clamp, res, periods, integrator, gradients)
    state = _continuable(path)
    result = None
    if state == "resume":
        try:
            result = resume(path, device=device, log=log)
        except CaseError as exc:  # no complete checkpoint after all
            log(f"{path}: cannot resume ({exc.problems[0]}); starting over")
            state = "new"
    if state == "new":
        result = warpsph.run(case, device=device, out=path, log=log)
    if result is not None and result.signal:
        return None, result.signal
    row = row_from_file(path, variant, clamp, periods, integrator, gradients)
    row["device_name"] = device_name(resolve_device(row["device"]))
    return row, 0


def _label(r, multi_res: bool, multi_clamp: bool) -> str:
    lab = r["variant"]
    stepper = [o for o, default in ((r.get("integrator", "midpoint"), "midpoint"),
                                    (r.get("midpoint_gradients", "fresh"), "fresh")) if o != default]
    if stepper:
        lab += " [" + ", ".join(stepper) + "]"
    if multi_clamp:
        lab += f" ({r['clamp']} clamp)"
    if multi_res:
        lab += f", H/dx {r['resolution']}"
    return lab + ("" if r["status"] == "ok" else " [failed]")


def chart(rows, out) -> Path:
    """Tip peaks (one per half period) over the first one, and E / E(0), against t / T."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        raise CaseError("chart: the table has no rows")
    multi_res = len({r["resolution"] for r in rows}) > 1
    multi_clamp = len({r["clamp"] for r in rows}) > 1
    fig, (ax_a, ax_e) = plt.subplots(1, 2, figsize=(12, 4.6))
    for k, r in enumerate(sorted(rows, key=lambda r: (r["resolution"], r["variant"], r["clamp"]))):
        lab = _label(r, multi_res, multi_clamp)
        T = r["theory_period_s"]
        pk = np.asarray(r["peaks_m"])
        line, = ax_a.plot(np.asarray(r["peak_times_s"]) / T, pk / pk[0] if len(pk) else pk,
                          marker="osD^vP*Xh<>"[k % 11], markersize=3, linewidth=0.8, label=lab)
        ax_e.plot(np.asarray(r["energy_t_s"]) / T, np.asarray(r["energy_J"]) / r["energy_initial_J"],
                  color=line.get_color(), linewidth=1.0, label=f"{lab}: drift {100 * r['energy_drift']:+.1f} %")
    ax_a.set_xlabel("t / T (thin-plate period)")
    ax_a.set_ylabel("tip peak per half period / first peak")
    ax_a.grid(True, alpha=0.3)
    ax_a.legend(fontsize=7)
    ax_e.set_xlabel("t / T (thin-plate period)")
    ax_e.set_ylabel("(kinetic + strain energy) / initial")
    ax_e.grid(True, alpha=0.3)
    ax_e.legend(fontsize=7)
    res = sorted({r["resolution"] for r in rows})
    devices = sorted({r.get("device_name") or r["device"] for r in rows})
    fig.suptitle(f"Beam over {max(r['periods'] for r in rows):g} periods, H/dx = {', '.join(map(str, res))}, "
                 f"{', '.join(devices)}")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m validation.beam.long_run", description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    p.add_argument("--resolution", type=int, default=10, help="H/dx")
    p.add_argument("--periods", type=float, default=20.0, help="run length in thin-plate periods")
    p.add_argument("--variants", nargs="+", default=["delta"], help="scheme[+muscl][:gradient,momentum] ...")
    p.add_argument("--clamp", default="particles", help="geometry.clamp: particles | ghosts")
    p.add_argument("--integrator", choices=INTEGRATORS, default="midpoint", help="solver.integrator")
    p.add_argument("--midpoint-gradients", choices=MIDPOINT_GRADIENTS, default="fresh", help="solver.midpoint_gradients")
    p.add_argument("--table", default="out/long_run.jsonl")
    p.add_argument("--runs", default="out/long_runs", help="folder for the runs' HDF5 files")
    p.add_argument("--chart", help="PNG drawn from the whole table (default: the table's path with .png)")
    p.add_argument("--chart-only", action="store_true", help="draw the chart from the table, run nothing")
    a = p.parse_args(argv)
    a.chart = a.chart or str(Path(a.table).with_suffix(".png"))
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    try:
        if a.periods <= 0:
            raise CaseError(f"--periods {a.periods:g}: must be > 0")
        rows = read_rows(a.table)
        if not a.chart_only:
            period = None
            for v in a.variants:  # every variant is valid before the first one runs
                period = BeamTheory.from_case(warpsph.load_case(BEAM, variant_overrides(
                    v, a.resolution, a.clamp, a.integrator, a.midpoint_gradients))).period
            resolve_device(a.device)
            table, runs = Path(a.table), Path(a.runs)
            table.parent.mkdir(parents=True, exist_ok=True)
            runs.mkdir(parents=True, exist_ok=True)
            done = {row_key(r) for r in rows}
            for v in a.variants:
                if (v, a.clamp, a.resolution, a.periods, a.integrator, a.midpoint_gradients) in done:
                    log(f"{v} ({a.clamp}, H/dx {a.resolution}, {a.periods:g} periods): in {table}, skipped")
                    continue
                stepper = (a.integrator, a.midpoint_gradients)
                row, signum = run_variant(v, a.clamp, a.resolution, a.periods, period, a.device, runs, log, *stepper)
                if row is None:
                    log(f"{v}: interrupted, checkpoint kept in "
                        f"{run_file(runs, v, a.clamp, a.resolution, a.periods, *stepper)}; "
                        "run the same command again to continue")
                    return 128 + signum
                with table.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                rows.append(row)
                amp = row["amplitude_per_period"]
                pe = row["period_error"]
                print(f"{v:36s} {a.clamp:9s} H/dx {a.resolution:3d}  period error "
                      f"{'–' if pe is None else f'{100 * pe:+.2f} %'}  amplitude period {len(amp)} / 1 "
                      f"{amp[-1] if amp else float('nan'):.4f}  energy drift {100 * row['energy_drift']:+.2f} %  "
                      f"{row['n_steps']} steps  wall {row['wall_time_s']:.1f} s  [{row['status'][:60]}]", flush=True)
        print(chart(rows, a.chart))
    except CaseError as exc:
        for line in exc.problems:
            print(f"long_run: error: {line}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
