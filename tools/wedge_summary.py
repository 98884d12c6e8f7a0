"""Summarise wedge runs: probe peaks and window means, and export the probe histories.

    python tools/wedge_summary.py out/wedge.h5 [more.h5 ...] [--json docs/results/x.json]
        [--syy 1.6e-3 --png docs/results/wedge_syy.png]

Prints one line per file. ``--json`` writes, per file, the probe histories (time relative to
first contact, s; pressures Pa; deflection m) decimated to the probe interval, with the run's
attributes and the summary numbers. ``--syy T --png FILE`` draws S_yy of the solid at the
snapshot nearest to T (after first contact) for every file, side by side.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np


def summary(path) -> dict:
    with h5py.File(path) as f:
        g = f["probes"]
        t = g["time"][()]
        pk, p45, w = g["keel_pressure"][()], g["pressure_x045"][()], g["midspan_deflection"][()]
        a = f.attrs
        after = t >= 0

        def mean(lo, hi):
            sel = (t >= lo) & (t <= hi)
            return float(pk[sel].mean()) if sel.any() else float("nan")

        data = json.loads(a["case_data"])
        return {
            "file": str(path), "scheme": str(a["scheme"]), "status": str(a["status"]),
            "resolution": data["geometry"]["resolution"], "model": data["geometry"]["model"],
            "n_particles": int(a["n_particles"]), "n_solid": int(a["info.n_solid"]), "n_fluid": int(a["info.n_fluid"]),
            "water_width": float(a["info.water_width"]), "water_depth": float(a["info.water_depth"]),
            "n_steps": int(a["n_steps"]), "wall_time_s": float(a["wall_time_s"]), "device": str(a["device"]),
            "first_contact_time": float(a["info.first_contact_time"]),
            "wagner_keel_pressure": float(a["info.wagner_keel_pressure"]),
            "keel_peak": float(pk.max()), "keel_peak_time": float(t[np.argmax(pk)]),
            "keel_mean_0.2_0.8ms": mean(0.2e-3, 0.8e-3), "keel_mean_0.8_1.6ms": mean(0.8e-3, 1.6e-3),
            "x045_peak": float(p45[after].max()) if after.any() else float("nan"),
            "x045_peak_time": float(t[after][np.argmax(p45[after])]) if after.any() else float("nan"),
            "deflection_max": float(w.max()), "deflection_max_time": float(t[np.argmax(w)]),
            "deflection_min": float(w.min()), "deflection_end": float(w[-1]), "t_end": float(t[-1]),
        }


def histories(path) -> dict:
    with h5py.File(path) as f:
        g = f["probes"]
        return {k: np.round(g[k][()], 9 if k in ("time", "midspan_deflection") else 1).tolist()
                for k in ("time", "keel_pressure", "pressure_x045", "midspan_deflection")}


def plot_syy(paths, when, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(paths), 1, figsize=(9, 2.2 * len(paths)), squeeze=False)
    for ax, path in zip(axes[:, 0], paths):
        with h5py.File(path) as f:
            snaps = f["snapshots"]
            k = min(snaps, key=lambda s: abs(snaps[s].attrs["time"] - when))
            s = snaps[k]
            mat = np.zeros(len(s["kind"]), bool)
            mat[: int(f.attrs["info.n_solid"])] = True
            x, syy = s["x"][()][mat], s["stress"][()][mat, 1, 1] + s["p"][()][mat]
            sc = ax.scatter(x[:, 0], x[:, 1], c=syy / 1e6, s=8, cmap="RdBu_r")
            fig.colorbar(sc, ax=ax, label="S_yy [MPa]")
            ax.set_title(f"{f.attrs['scheme']}, H/dx = {json.loads(f.attrs['case_data'])['geometry']['resolution']}, "
                         f"t = {s.attrs['time'] * 1e3:.2f} ms after contact", fontsize=9)
            ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("files", nargs="+")
    p.add_argument("--json")
    p.add_argument("--syy", type=float)
    p.add_argument("--png")
    a = p.parse_args()
    out = []
    for path in a.files:
        s = summary(path)
        print(f"{Path(path).name}: {s['scheme']} H/dx={s['resolution']} {s['model']} n={s['n_particles']} "
              f"({s['status']}, {s['wall_time_s']:.0f} s, {s['n_steps']} steps) keel peak {s['keel_peak'] / 1e6:.1f} MPa "
              f"at {s['keel_peak_time'] * 1e3:.3f} ms, keel mean 0.2-0.8 ms {s['keel_mean_0.2_0.8ms'] / 1e6:.2f} MPa, "
              f"0.8-1.6 ms {s['keel_mean_0.8_1.6ms'] / 1e6:.2f} MPa (Wagner {s['wagner_keel_pressure'] / 1e6:.2f}); "
              f"x=0.45 peak {s['x045_peak'] / 1e6:.1f} MPa at {s['x045_peak_time'] * 1e3:.3f} ms; deflection max "
              f"{s['deflection_max'] * 1e3:.3f} mm at {s['deflection_max_time'] * 1e3:.3f} ms, min {s['deflection_min'] * 1e3:.3f} mm, "
              f"end {s['deflection_end'] * 1e3:.3f} mm")
        out.append({"summary": s, "probes": histories(path)})
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    if a.syy is not None and a.png:
        plot_syy(a.files, a.syy, a.png)


if __name__ == "__main__":
    main()
