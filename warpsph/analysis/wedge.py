"""Summarise wedge runs: probe peaks and window means, probe histories as JSON and as a chart.

    python -m warpsph.analysis.wedge out/wedge.h5 [more.h5 ...] [--json docs/results/x.json]
        [--plot docs/figures/wedge_probes.png]

Prints one line per file. The pressure peaks are given raw and after a centred moving average over
``FILTER_WINDOW`` (50 us), which removes the acoustic ringing of the probes (periods of 10-20 us) and keeps
the spray-root pulse (about 0.2 ms wide); sample the probes every few microseconds (``time.probe_interval``)
for the filter to see the ringing rather than its alias. The deflection is also given at 1.0, 1.5, 2.0 and
2.5 ms after first contact. ``--json`` writes, per file, the probe histories (time relative to
first contact, s; pressures Pa; deflection m) decimated to the probe interval, with the run's
attributes and the summary numbers. ``--plot PNG`` draws keel pressure, pressure at x = 0.45 m
and mid-span deflection against time from first contact, one curve per file (paper fig. 8), with
Wagner's rigid-wedge keel pressure, spray-root pressure and arrival time, and the static
clamped-clamped deflection. S_yy of the plate (paper fig. 9):
``warpsph render FILE... --field S_yy --time 1.6e-3 --solid --out PNG``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import h5py
import numpy as np

from warpsph.schema import CaseError
from warpsph.runtime.output import check_run_file, probe_rows, run_attrs
from warpsph.references.wagner import (static_midspan_deflection, wagner_expansion_speed, wagner_keel_pressure, wagner_spray_root_pressure)
from warpsph.scenes.wedge import PRESSURE_X

FILTER_WINDOW = 5e-5  #: s, the centred moving average of the pressure peaks (module docstring)
DEFLECTION_TIMES = (1.0e-3, 1.5e-3, 2.0e-3, 2.5e-3)  #: s after first contact


def moving_average(t, y, window: float = FILTER_WINDOW) -> np.ndarray:
    """Centred moving average of ``y`` over ``window`` seconds, for samples at the uniform times ``t`` (the ends
    average the samples they have)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if len(t) < 2:
        return y.copy()
    k = max(1, int(round(window / (t[1] - t[0]))))
    k += 1 - k % 2  # odd: centred
    box = np.ones(k)
    return np.convolve(y, box, mode="same") / np.convolve(np.ones_like(y), box, mode="same")


def summary(path) -> dict:
    with h5py.File(path) as f:
        g = f["probes"]
        n = probe_rows(g)
        t = g["time"][:n]
        pk, p45, w = g["keel_pressure"][:n], g["pressure_x045"][:n], g["midspan_deflection"][:n]
        a = run_attrs(f)
        after = t >= 0
        p45f = moving_average(t, p45)

        def mean(lo, hi):
            """Mean keel pressure over [lo, hi] s; NaN unless the run covered the whole window (the mean over
            its first part is another figure)."""
            sel = (t >= lo) & (t <= hi)
            return float(pk[sel].mean()) if sel.any() and t[-1] >= hi * (1 - 1e-9) else float("nan")

        data = json.loads(a["case_data"])
        return {
            "file": str(path), "scheme": str(a["scheme"]), "status": str(a.get("status", "unreadable")),
            "resolution": data["geometry"]["resolution"],
            "n_particles": int(a["n_particles"]), "n_solid": int(a["info.n_solid"]), "n_fluid": int(a["info.n_fluid"]),
            "water_width": float(a["info.water_width"]), "water_depth": float(a["info.water_depth"]),
            "n_steps": int(a["n_steps"]), "wall_time_s": float(a["wall_time_s"]), "device": str(a["device"]),
            "first_contact_time": float(a["info.first_contact_time"]),
            "wagner_keel_pressure": float(a["info.wagner_keel_pressure"]),
            "keel_peak": float(pk.max()), "keel_peak_time": float(t[np.argmax(pk)]),
            "keel_mean_0.2_0.8ms": mean(0.2e-3, 0.8e-3), "keel_mean_0.8_1.6ms": mean(0.8e-3, 1.6e-3),
            "x045_peak_filtered": float(p45f[after].max()) if after.any() else float("nan"),
            "x045_peak_filtered_time": float(t[after][np.argmax(p45f[after])]) if after.any() else float("nan"),
            **{f"deflection_{T * 1e3:.1f}ms": float(np.interp(T, t, w)) if t[-1] >= T * (1 - 1e-9) else float("nan")
               for T in DEFLECTION_TIMES},
            "x045_peak": float(p45[after].max()) if after.any() else float("nan"),
            "x045_peak_time": float(t[after][np.argmax(p45[after])]) if after.any() else float("nan"),
            "deflection_max": float(w.max()), "deflection_max_time": float(t[np.argmax(w)]),
            "deflection_min": float(w.min()), "deflection_end": float(w[-1]), "t_end": float(t[-1]),
        }


def histories(path) -> dict:
    with h5py.File(path) as f:
        g = f["probes"]
        n = probe_rows(g)
        return {k: np.round(g[k][:n], 9 if k in ("time", "midspan_deflection") else 1).tolist()
                for k in ("time", "keel_pressure", "pressure_x045", "midspan_deflection")}


def references(path) -> dict:
    """Rigid-wedge and static reference values of a run (warpsph.wedge): Wagner's keel pressure
    rho V c_dot, the spray-root peak 1/2 rho c_dot^2 and its arrival x / c_dot at x = 0.45 m, and
    the static clamped-clamped mid-span deflection of the free span under the Wagner keel pressure."""
    with h5py.File(path) as f:
        d = json.loads(f.attrs["case_data"])
        span = float(f.attrs["info.free_span"])
    g, m, V, rho = d["geometry"], d["material"], d["motion"]["velocity"], d["fluid"]["density"]
    q = wagner_keel_pressure(rho, V, g["deadrise"])
    return {"wagner_keel_pressure": q, "spray_root_pressure": wagner_spray_root_pressure(rho, V, g["deadrise"]),
            "spray_root_time_x045": PRESSURE_X[1][1] / wagner_expansion_speed(V, g["deadrise"]),
            "free_span": span, "static_deflection": static_midspan_deflection(q, span, m["youngs_modulus"],
                                                                              m["poisson_ratio"], g["thickness"])}


def plot_histories(paths, png):
    """Keel pressure, pressure at x = 0.45 m and mid-span deflection against time from first
    contact (paper fig. 8), one curve per file, with the reference values of the first file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    for k, path in enumerate(paths):
        s = summary(path)
        with h5py.File(path) as f:
            g = f["probes"]
            n = probe_rows(g)
            t, series = g["time"][:n] * 1e3, [g["keel_pressure"][:n] / 1e6, g["pressure_x045"][:n] / 1e6,
                                              g["midspan_deflection"][:n] * 1e3]
        lab = f"{s['scheme']}, H/dx = {s['resolution']}"
        for ax, y in zip(axes, series):
            ax.plot(t, y, color=f"C{k % 10}", linewidth=1.0, label=lab)
    ref = references(paths[0])
    axes[0].axhline(ref["wagner_keel_pressure"] / 1e6, color="k", linestyle="--", linewidth=1.0,
                    label=f"Wagner rho V c_dot = {ref['wagner_keel_pressure'] / 1e6:.2f} MPa")
    axes[1].axhline(ref["spray_root_pressure"] / 1e6, color="k", linestyle="--", linewidth=1.0,
                    label=f"Wagner spray root 1/2 rho c_dot^2 = {ref['spray_root_pressure'] / 1e6:.1f} MPa")
    axes[1].axvline(ref["spray_root_time_x045"] * 1e3, color="k", linestyle=":", linewidth=1.0,
                    label=f"its arrival x / c_dot = {ref['spray_root_time_x045'] * 1e3:.2f} ms")
    axes[2].axhline(ref["static_deflection"] * 1e3, color="k", linestyle="--", linewidth=1.0,
                    label=f"static q l^4/(384 E'I), q = rho V c_dot, l = {ref['free_span']:.3f} m: "
                          f"{ref['static_deflection'] * 1e3:.2f} mm")
    for ax, name in zip(axes, ("keel pressure [MPa]", "pressure at x = 0.45 m [MPa]", "mid-span deflection [mm]")):
        ax.set_xlabel("t after first contact [ms]")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylim(0, 3 * ref["wagner_keel_pressure"] / 1e6)  # the impact transient (about 40 MPa) is clipped
    axes[1].set_ylim(top=1.4 * ref["spray_root_pressure"] / 1e6)  # room for the legend above the reference
    fig.suptitle("Wedge impact: probe histories against the rigid-wedge (Wagner) and static references")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return Path(png)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", nargs="+")
    p.add_argument("--json", help="write the probe histories and summaries here")
    p.add_argument("--plot", metavar="PNG", help="draw the probe histories of every file (paper fig. 8)")
    a = p.parse_args(argv)
    try:
        for f in a.files:
            check_run_file(f, "wedge_summary", scene="wedge", prefix=False)
    except CaseError as exc:
        for line in exc.problems:
            print(f"wedge_summary: error: {line}", file=sys.stderr)
        return 2
    for target in (a.json, a.plot):  # out/ is not in a fresh clone
        if target:
            Path(target).parent.mkdir(parents=True, exist_ok=True)
    out = []
    for path in a.files:
        s = summary(path)
        print(f"{Path(path).name}: {s['scheme']} H/dx={s['resolution']} n={s['n_particles']} "
              f"({s['status']}, {s['wall_time_s']:.0f} s, {s['n_steps']} steps) keel peak {s['keel_peak'] / 1e6:.1f} MPa "
              f"at {s['keel_peak_time'] * 1e3:.3f} ms, keel mean 0.2-0.8 ms {s['keel_mean_0.2_0.8ms'] / 1e6:.2f} MPa, "
              f"0.8-1.6 ms {s['keel_mean_0.8_1.6ms'] / 1e6:.2f} MPa (Wagner {s['wagner_keel_pressure'] / 1e6:.2f}); "
              f"x=0.45 peak {s['x045_peak'] / 1e6:.1f} MPa at {s['x045_peak_time'] * 1e3:.3f} ms "
              f"({s['x045_peak_filtered'] / 1e6:.1f} MPa filtered); deflection at 1.0/1.5/2.0/2.5 ms "
              + "/".join(f"{s[f'deflection_{T * 1e3:.1f}ms'] * 1e3:.2f}" for T in DEFLECTION_TIMES) + " mm, max "
              f"{s['deflection_max'] * 1e3:.3f} mm at {s['deflection_max_time'] * 1e3:.3f} ms, min {s['deflection_min'] * 1e3:.3f} mm, "
              f"end {s['deflection_end'] * 1e3:.3f} mm")
        out.append({"summary": s, "probes": histories(path)})
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    if a.plot:
        print(plot_histories(a.files, a.plot))
    return 0


if __name__ == "__main__":
    sys.exit(main())
