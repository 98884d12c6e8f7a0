"""Probe histories of one run file as one PNG, with the scene's analytic references.

    plot_run("out/beam.h5", "out/beam_probes.png")

* beam: tip deflection and root moment against time with the thin-plate theory of the case's
  material and geometry (:class:`~warpsph.references.beam_theory.BeamTheory`, evaluated at the
  probes' own positions, as ``warpsph report`` does), and the kinetic, strain and total energy;
* wedge: keel pressure, pressure at x = 0.45 m and mid-span deflection against time from first
  contact, with Wagner's rigid-wedge keel pressure, spray-root pressure and its arrival time, and the
  static clamped-clamped deflection (:func:`warpsph.analysis.wedge.references`);
* rings: mean x-displacement of the left ring and the kinetic, strain and total energy.

The title names the scene, scheme, resolution and the run's state (complete, failed, interrupted or
incomplete, with the time reached). Drawn with matplotlib's Agg canvas (off screen, no pyplot state);
reference lines carry a ``gid`` (``theory_tip``, ``theory_moment``, ``wagner_keel``,
``wagner_spray_root``, ``spray_root_arrival``, ``static_deflection``) so that they can be found in the
figure returned by :func:`figure`.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from warpsph.analysis.wedge import histories, references
from warpsph.references.beam_theory import BeamTheory
from warpsph.runtime.output import check_run_file, probe_rows, run_attrs
from warpsph.schema import CaseError

#: probe datasets each scene's plot reads
PROBES = {
    "beam": ("tip_deflection", "root_moment", "kinetic_energy", "strain_energy"),
    "wedge": ("keel_pressure", "pressure_x045", "midspan_deflection"),
    "rings": ("left_ring_displacement", "kinetic_energy", "strain_energy"),
}
REF = {"color": "k", "linestyle": "--", "linewidth": 1.0}


def default_out(path) -> Path:
    """Where ``plot_run`` writes without ``out``: the run file with suffix ``_probes.png``."""
    path = Path(path)
    return path.with_name(f"{path.stem}_probes.png")


def run_state(attrs, t_last: float, t_end: float) -> tuple[str, str]:
    """(one word, detail) for a run's ``status`` and ``complete`` attributes: ``complete``,
    ``failed`` (the guard's diagnostic as detail), ``interrupted`` or ``incomplete`` (a run still
    going or killed without a word: status ``running``); the detail names the time reached."""
    status = str(attrs.get("status", ""))
    reached = f"reached t = {t_last * 1e3:.4g} of {t_end * 1e3:.4g} ms"
    if status.startswith("failed"):
        return "failed", f"{reached}; {status.partition(':')[2].strip()}"
    if status.startswith("interrupted"):
        return "interrupted", f"{reached} (continue with: warpsph run --resume FILE)"
    if status == "ok" and bool(attrs.get("complete", False)):
        return "complete", ""
    return "incomplete", reached


def _read(path):
    """(scene, case data, root attributes, probe times, {probe: values}, {probe: attributes}); CaseError
    unless ``path`` is a run file of a scene this module draws, with that scene's probes."""
    check_run_file(path, "plot")
    with h5py.File(path, "r") as f:
        data = json.loads(f.attrs["case_data"])
        scene = data.get("case", {}).get("scene")
        if scene not in PROBES:
            raise CaseError(f"plot: {path} is a {scene!r} run; plot draws {', '.join(PROBES)} runs")
        g = f["probes"]
        missing = [k for k in PROBES[scene] if k not in g]
        if missing:
            raise CaseError(f"plot: {path} is a {scene} run without the probe(s) {', '.join(missing)}")
        attrs = run_attrs(f)
        n = probe_rows(g)
        t = g["time"][:n]
        values = {k: g[k][:n] for k in PROBES[scene]}
        meta = {k: dict(g[k].attrs) for k in PROBES[scene]}
    return scene, data, attrs, t, values, meta


def _finite(y):
    y = np.asarray(y, float)
    return y[np.isfinite(y)]


def _beam(fig, data, t, v, meta):
    th = BeamTheory.from_case(data)
    x_tip, x_root = float(meta["tip_deflection"]["position"][0]), float(meta["root_moment"]["position"][0])
    ms = t * 1e3
    a, b, c = fig.subplots(1, 3)
    a.plot(ms, v["tip_deflection"] * 1e3, color="C0", linewidth=1.2, label="SPH")
    a.plot(ms, th.deflection(x_tip, t) * 1e3, gid="theory_tip", **REF,
           label=f"thin-plate theory, x = {x_tip:.4g} m (T = {th.period * 1e3:.4g} ms)")
    a.set_ylabel("tip deflection [mm]")
    b.plot(ms, v["root_moment"] / 1e3, color="C1", linewidth=1.2, label="SPH")
    b.plot(ms, th.moment(x_root, t) / 1e3, gid="theory_moment", **REF,
           label=f"thin-plate theory E'I w'', x = {x_root:.4g} m")
    b.set_ylabel("root moment [kN m / m]")
    _energies(c, ms, v)
    return (a, b, c)


def _energies(ax, ms, v):
    ke, se = v["kinetic_energy"], v["strain_energy"]
    ax.plot(ms, ke, color="C2", linewidth=1.0, label="kinetic")
    ax.plot(ms, se, color="C3", linewidth=1.0, label="strain")
    ax.plot(ms, ke + se, color="k", linewidth=1.2, label="total")
    ax.set_ylabel("energy [J / m]")


def _wedge(fig, path):
    ref = references(path)
    h = histories(path)  # the probe series at the precision of the wedge tools' JSON
    ms = np.asarray(h["time"]) * 1e3
    pk, p45, w = (np.asarray(h[k], float) for k in ("keel_pressure", "pressure_x045", "midspan_deflection"))
    q, spray, arrive = ref["wagner_keel_pressure"], ref["spray_root_pressure"], ref["spray_root_time_x045"]
    a, b, c = fig.subplots(1, 3)
    a.plot(ms, pk / 1e6, color="C0", linewidth=1.0, label="SPH")
    a.axhline(q / 1e6, gid="wagner_keel", **REF, label=f"Wagner keel rho V c_dot = {q / 1e6:.2f} MPa")
    a.set_ylabel("keel pressure [MPa]")
    # the impact transient at first contact (tens of MPa) would flatten the rest: clip at 3 x Wagner, say so
    fin = _finite(pk)
    a.set_ylim(min(0.0, max(fin.min(), -q) if fin.size else 0.0) / 1e6, 3 * q / 1e6)
    if fin.size and fin.max() > 3 * q:
        k = int(np.nanargmax(pk))
        a.text(0.98, 0.97, f"clipped: peak {pk[k] / 1e6:.3g} MPa at {ms[k]:.3g} ms", transform=a.transAxes,
               ha="right", va="top", fontsize=7)
    b.plot(ms, p45 / 1e6, color="C1", linewidth=1.0, label="SPH")
    b.axhline(spray / 1e6, gid="wagner_spray_root", **REF,
              label=f"Wagner spray root 1/2 rho c_dot^2 = {spray / 1e6:.1f} MPa")
    b.axvline(arrive * 1e3, gid="spray_root_arrival", color="k", linestyle=":", linewidth=1.0,
              label=f"its arrival x / c_dot = {arrive * 1e3:.3g} ms")
    b.set_ylabel("pressure at x = 0.45 m [MPa]")
    fin = _finite(p45)
    b.set_ylim(top=max(1.4 * spray, min(1.05 * fin.max(), 3 * spray) if fin.size else 0.0) / 1e6)
    c.plot(ms, w * 1e3, color="C2", linewidth=1.0, label="SPH")
    c.axhline(ref["static_deflection"] * 1e3, gid="static_deflection", **REF,
              label=f"static q l^4 / (384 E'I), l = {ref['free_span']:.3f} m: {ref['static_deflection'] * 1e3:.3g} mm")
    c.set_ylabel("mid-span deflection [mm]")
    return (a, b, c)


def _rings(fig, t, v):
    ms = t * 1e3
    a, b = fig.subplots(1, 2)
    a.plot(ms, v["left_ring_displacement"] * 1e3, color="C0", linewidth=1.2, label="SPH")
    a.set_ylabel("left ring x-displacement [mm]")
    _energies(b, ms, v)
    return (a, b)


def _title(scene, data, attrs, t):
    g = data.get("geometry", {})
    res = f"{g.get('resolution')} layers across the wall" if scene == "rings" else f"H/dx = {g.get('resolution')}"
    if scene == "wedge":
        res += ", half model"
    t_end = float(data.get("time", {}).get("end", float("nan")))
    state, detail = run_state(attrs, float(t[-1]) if len(t) else float("nan"), t_end)
    head = f"{scene}: {attrs.get('scheme', '?')}, {res}, {state}"
    return head + (f"\n{detail[:140]}" if detail else "")


def figure(path):
    """The probe-history figure of the run file ``path`` (a matplotlib Figure on the Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    scene, data, attrs, t, values, meta = _read(path)
    panels = 2 if scene == "rings" else 3
    fig = Figure(figsize=(5.0 * panels, 4.4))
    FigureCanvasAgg(fig)
    if scene == "beam":
        axes = _beam(fig, data, t, values, meta)
        xlabel = "t [ms]"
    elif scene == "wedge":
        axes = _wedge(fig, path)
        xlabel = "t after first contact [ms]"
    else:
        axes = _rings(fig, t, values)
        xlabel = "t [ms]"
    for ax in axes:
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(_title(scene, data, attrs, t), fontsize=10)
    fig.tight_layout()
    return fig


def plot_run(path, out=None) -> Path:
    """Draw the probe histories of the run file ``path`` into the PNG ``out`` (default
    :func:`default_out`); returns the PNG's path. CaseError for a file that is not a warpsph run
    file, or a run of a scene without a plot."""
    fig = figure(path)
    out = Path(out) if out is not None else default_out(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
