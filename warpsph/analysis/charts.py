"""Charts (matplotlib, Agg, PNG) from sweep results tables (:mod:`warpsph.sweep`).

Each chart is drawn where a table has what it needs, so ``warpsph chart TABLE... --out DIR``
regenerates every chart of every table in one command:

* ``accuracy_cost_<device>.png``: |period error| and root-moment rms error (log) against wall
  time (log), one marker per scheme/MUSCL, one point per resolution, Pareto front drawn;
* ``moment_alpha_r<R>.png`` / ``moment_delta_r<R>.png``: delta-SPH root moment M(t) for each
  alpha (at delta = 0.1) / each delta (at alpha = 0.5) against the thin-plate M_th(t) (paper
  fig. 3-4); the time series come from the runs' HDF5 files;
* ``moment_schemes_r<R>.png``: M(t) of every scheme against M_th(t) (paper fig. 5);
* ``stability_map.png``: scheme against CFL, stable or failed with the time to failure.

A table is a sweep's ``results.jsonl`` or a ``validation/beam/accuracy.py`` table (one row per
variant and resolution, no run files: only the accuracy-against-cost chart applies). File names
start with the table's own name (:func:`table_names`: the file's stem, or for a sweep's
``results.jsonl`` its directory's, the sweep's name; parent directories are added where two tables
would share one), so that the charts of two tables never overwrite each other; ``<device>`` is
``cpu`` or the GPU model (``h100``) read from the rows' device name. A chart a table cannot give is
skipped with the reason (``skipped``).
"""

from __future__ import annotations

import json
import math
import re
from collections import defaultdict
from pathlib import Path

import h5py
import numpy as np

from warpsph.references.beam_theory import BeamTheory
from warpsph.runtime.output import probe_rows
from warpsph.schema import CaseError
from warpsph.schemes.base import parse_variant, variant_label


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def label(row) -> str:
    """Variant label ``scheme[+muscl][:gradient,momentum]``, and the clamp when it is the ghost wall."""
    p = row["parameters"]
    lab = variant_label(p["solver.scheme"], p["solver.muscl"], p.get("solver.gradient", "linear"),
                        p.get("solver.momentum", "paper"))
    return lab + (", ghost clamp" if p.get("geometry.clamp") == "ghosts" else "")


def _from_accuracy_row(r) -> dict:
    """A validation/beam/accuracy.py row (the report's metrics at top level) in the sweep row layout."""
    scheme, muscl, gradient, momentum = parse_variant(r["variant"])
    clamp = r.get("clamp", "particles")
    return {"key": json.dumps([r["variant"], r["resolution"], r["end"], clamp]), "status": r["status"],
            "device": r["device"], "device_name": r.get("device_name"), "wall_time_s": r["wall_time_s"],
            "ns_per_particle_step": r.get("ns_per_particle_step"), "metrics": r,
            "parameters": {"solver.scheme": scheme, "solver.muscl": muscl, "solver.gradient": gradient,
                           "solver.momentum": momentum, "geometry.resolution": r["resolution"],
                           "geometry.clamp": clamp, "time.end": r["end"]}}


def load_rows(table) -> list[dict]:
    """Rows of a sweep or validation/beam/accuracy.py table in the sweep layout, one per point (a
    rerun point's last row wins), each with ``path``: its HDF5 file resolved against the table
    (None for a table that names no files)."""
    table = Path(table)
    rows = {}
    for n, line in enumerate(table.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            r = json.loads(line)
        except json.JSONDecodeError as exc:
            raise CaseError(f"{table}: line {n} is not JSON ({exc.msg})") from exc
        if "variant" in r and "key" not in r:
            try:
                r = _from_accuracy_row(r)
            except (KeyError, ValueError) as exc:
                raise CaseError(f"{table}: line {n}: not a validation/beam/accuracy.py row ({exc!r} missing or malformed)") from exc
        elif "key" not in r:
            raise CaseError(f"{table}: line {n} is neither a sweep row (no 'key') nor a validation/beam/accuracy.py row "
                            "(no 'variant')")
        r["path"] = table.parent / r["file"] if r.get("file") else None
        rows[r["key"]] = r
    return list(rows.values())


def _has_file(r) -> bool:
    return r["path"] is not None and Path(r["path"]).is_file()


def _no_files(rows, what: str) -> str:
    """Why none of ``rows`` gives a time-series chart: no rows of ``what``, no run files named, or not on disk."""
    if not any(r["path"] is not None for r in rows):
        return f"no {what} with its HDF5 file: the table names no run files (validation/beam/accuracy.py tables do not)"
    if not any(_has_file(r) for r in rows):
        return f"no {what} with its HDF5 file: the run files the table names are not there (moved or deleted?)"
    return f"no {what} with its HDF5 file"


def device_tag(device: str, name: str | None) -> str:
    """``cpu``, the GPU model from its name ("NVIDIA H100 80GB HBM3" -> ``h100``) or the device."""
    if device == "cpu":
        return "cpu"
    m = re.search(r"\b([A-Z]\d{2,4})\b", name or "")
    return m.group(1).lower() if m else device.replace(":", "")


def _ok(rows):
    """Finished beam runs of at least one theoretical period (short stability probes, e.g. of
    validation/stability/cfl_limit.py, are left to the stability map)."""
    return [r for r in rows if r.get("status") == "ok" and "parameters" in r and "theory_period_s" in r.get("metrics", {})
            and r["parameters"]["time.end"] >= r["metrics"]["theory_period_s"]]


def _not_failed(rows):
    """Rows whose stability detectors passed or were not run (validation/beam/accuracy.py tables)."""
    return [r for r in rows if r.get("stability", {}).get("healthy", True)]


def _tagged(curve_label):
    """A curve label that says when a run failed its stability detectors."""
    def tag(r):
        st = r.get("stability", {})
        t = st.get("failure_time_s")
        bad = "" if st.get("healthy", True) else (" (failed" + ("" if t is None else f" at {t * 1e3:.3g} ms") + ")")
        return curve_label(r) + bad
    return tag


def pareto_front(xy):
    """Points (x, y) not beaten on both cost x and error y, sorted by x."""
    front, best = [], np.inf
    for x, y in sorted(xy):
        if y < best:
            front.append((x, y))
            best = y
    return front


MARKERS = "osD^vP*Xh<>"


def _measured(r, metric) -> bool:
    """Whether the row has ``metric`` (a report writes None where it could not measure it)."""
    return r["metrics"].get(metric) is not None


def cost_ticks(lo: float, hi: float) -> list[float]:
    """Ticks for a log axis of wall time from ``lo`` to ``hi`` [s], few enough that their labels
    never overlap: 1-2-5 per decade over up to two decades, 1-3 up to four, powers of ten beyond; over
    less than a factor of about 2.5, where those give fewer than three, four evenly spaced round values."""
    from matplotlib.ticker import MaxNLocator

    decades = math.log10(hi / lo)
    subs = (1, 2, 5) if decades <= 2 else (1, 3) if decades <= 4 else (1,)
    ticks = [m * 10.0**e for e in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1) for m in subs]
    ticks = [v for v in ticks if lo <= v <= hi]
    if len(ticks) < 3:
        ticks = [float(v) for v in MaxNLocator(nbins=4).tick_values(lo, hi) if lo <= v <= hi and v > 0]
    return ticks


def _cost_axis(ax):
    """Label the wall-time axis at :func:`cost_ticks` as plain numbers (s), slanted, no minor labels."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    lo, hi = ax.get_xlim()
    ax.xaxis.set_major_locator(FixedLocator(cost_ticks(lo, hi)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    for t in ax.get_xticklabels():
        t.set_rotation(30)
        t.set_horizontalalignment("right")


def accuracy_cost_figure(rs, device):
    """The accuracy-against-cost figure of the rows ``rs`` of one device (matplotlib Figure)."""
    plt = _plt()
    labels = sorted({label(r) for r in rs})
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.2))
    for ax, metric, name in ((axes[0], "period_error", "|period error|"),
                             (axes[1], "moment_rms_error", "root-moment rms error / amplitude")):
        pts = []
        for k, lab in enumerate(labels):
            sel = sorted((r for r in rs if label(r) == lab and _measured(r, metric)),
                         key=lambda r: r["parameters"]["geometry.resolution"])
            if not sel:
                continue
            x = [r["wall_time_s"] for r in sel]
            y = [abs(r["metrics"][metric]) for r in sel]
            ax.plot(x, y, marker=MARKERS[k % len(MARKERS)], color=f"C{k % 10}", linestyle=":")
            for r, xi, yi in zip(sel, x, y):
                ax.annotate(f"{r['parameters']['geometry.resolution']}", (xi, yi), textcoords="offset points",
                            xytext=(4, 3), fontsize=7)
            pts += list(zip(x, y))
        front = pareto_front(pts)
        if front:
            fx, fy = zip(*front)
            ax.step(fx, fy, where="post", color="k", linewidth=1.0, alpha=0.6)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel(name)
        ax.grid(True, which="both", alpha=0.3)
        if pts:
            _cost_axis(ax)
    handles = [plt.Line2D([], [], marker=MARKERS[k % len(MARKERS)], color=f"C{k % 10}", linestyle=":", label=lab)
               for k, lab in enumerate(labels)] + [plt.Line2D([], [], color="k", alpha=0.6, label="Pareto front")]
    rows_legend = (len(handles) + 3) // 4
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=7)
    name = rs[0].get("device_name") or device
    fig.suptitle(f"Beam: accuracy against cost on {device} ({name}); labels: H/dx")
    fig.tight_layout(rect=(0, 0.045 * rows_legend + 0.02, 1, 1))
    return fig


def accuracy_cost(rows, out_dir, prefix="", skipped=None) -> list[Path]:
    """One chart per device of the beam's accuracy against wall time (no run that failed its
    stability detectors: it is on the stability map, not on the front)."""
    skipped = [] if skipped is None else skipped
    plt = _plt()
    by_device = defaultdict(list)
    ok = _not_failed(_ok(rows))
    for r in ok:
        if _measured(r, "period_error") or _measured(r, "moment_rms_error"):
            by_device[r["device"]].append(r)
    if not by_device:
        skipped.append(("accuracy_cost", "no finished beam run of at least one period with a period or "
                        "root-moment error that passed its stability detectors "
                        f"({len(rows)} rows, {len(ok)} such runs)"))
    tags = {d: device_tag(d, rs[0].get("device_name") or d) for d, rs in by_device.items()}
    written = []
    for device, rs in by_device.items():
        tag = tags[device]
        if list(tags.values()).count(tag) > 1:  # two devices of one model (cuda:0, cuda:1): one chart each
            tag += "_" + device.replace(":", "")
        fig = accuracy_cost_figure(rs, device)
        out = Path(out_dir) / f"{prefix}accuracy_cost_{tag}.png"
        fig.savefig(out, dpi=110)
        plt.close(fig)
        written.append(out)
    return written


def _nested(parameters: dict) -> dict:
    out = defaultdict(dict)
    for k, v in parameters.items():
        sec, key = k.split(".", 1)
        out[sec][key] = v
    return out


def moment_series(path):
    """(t [s], M [N m/m], x_root [m]) of a beam run file."""
    with h5py.File(path, "r") as f:
        g = f["probes"]
        n = probe_rows(g)
        return g["time"][:n], g["root_moment"][:n], float(g["root_moment"].attrs["position"][0])


def moment_curves(rows, curve_label, title, out) -> Path:
    """M(t) of each row against the thin-plate M_th(t) of the first one."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    t_max, theory, x_root = 0.0, None, 0.0
    for r in rows:
        t, m, x_root = moment_series(r["path"])
        ax.plot(t * 1e3, m / 1e3, linewidth=1.0, label=curve_label(r))
        t_max = max(t_max, t[-1])
        theory = theory or BeamTheory.from_case(_nested(r["parameters"]))
    tt = np.linspace(0.0, t_max, 800)
    ax.plot(tt * 1e3, theory.moment(x_root, tt) / 1e3, "k--", linewidth=1.4, label="thin-plate theory")
    ax.set_xlabel("t [ms]")
    ax.set_ylabel("root moment M [kN m / m]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return Path(out)


def _group(rows, key):
    g = defaultdict(list)
    for r in rows:
        g[key(r)].append(r)
    return g


def sensitivity(rows, out_dir, prefix="", skipped=None) -> list[Path]:
    """delta-SPH moment against theory: each alpha at delta = 0.1, each delta at alpha = 0.5."""
    skipped = [] if skipped is None else skipped
    written = []
    ok = [r for r in _ok(rows) if r["parameters"]["solver.scheme"] == "delta" and _has_file(r)]
    for vary, fixed, value in (("alpha", "delta", 0.1), ("delta", "alpha", 0.5)):
        sel = [r for r in ok if np.isclose(r["parameters"].get(f"solver.{fixed}", np.nan), value)]
        before = len(written)
        for res, rs in sorted(_group(sel, lambda r: r["parameters"]["geometry.resolution"]).items()):
            if len({r["parameters"][f"solver.{vary}"] for r in rs}) < 2:
                continue
            rs = sorted(rs, key=lambda r: r["parameters"][f"solver.{vary}"])
            out = Path(out_dir) / f"{prefix}moment_{vary}_r{res}.png"
            written.append(moment_curves(rs, _tagged(lambda r, v=vary: f"{v} = {r['parameters'][f'solver.{v}']:g}"),
                                         f"delta-SPH, {fixed} = {value:g}, H/dx = {res}: root moment, "
                                         f"{rs[0]['device']}", out))
        if len(written) == before:
            why = (_no_files(rows, "finished delta-SPH beam run of at least one period") if not ok else
                   f"no resolution with two or more values of {vary} at {fixed} = {value:g} among the "
                   f"{len(ok)} finished delta-SPH runs with files")
            skipped.append((f"moment_{vary}", why))
    return written


def schemes_moment(rows, out_dir, prefix="", skipped=None) -> list[Path]:
    """M(t) of every scheme at each resolution that has more than one scheme."""
    skipped = [] if skipped is None else skipped
    written = []
    ok = [r for r in _ok(rows) if _has_file(r)]
    for res, rs in sorted(_group(ok, lambda r: r["parameters"]["geometry.resolution"]).items()):
        by_label = _group(rs, label)
        if len(by_label) < 2:
            continue
        pick = [v[0] for _, v in sorted(by_label.items())]
        out = Path(out_dir) / f"{prefix}moment_schemes_r{res}.png"
        written.append(moment_curves(pick, _tagged(label), f"Root moment of every scheme, H/dx = {res}, {pick[0]['device']}",
                                     out))
    if not written:
        skipped.append(("moment_schemes", _no_files(rows, "finished beam run of at least one period") if not ok
                        else f"no resolution with two or more schemes among the {len(ok)} finished runs with files"))
    return written


def stability_cfl(row):
    """The Courant number of a row: ``cfl`` (dt c_l / h of the run's last step, recorded by
    the sweep) or else the case's ``solver.cfl``."""
    cfl = row.get("cfl")
    return cfl if cfl is not None else row.get("parameters", {}).get("solver.cfl")


def stability_map(rows, out_dir, prefix="", skipped=None) -> list[Path]:
    """Scheme (rows) against CFL (x): stable (circle) or failed (cross); the failure at the
    smallest failing CFL of each scheme is labelled with its time to failure (ms)."""
    skipped = [] if skipped is None else skipped
    rs = [r for r in rows if "stability" in r and stability_cfl(r) is not None]
    if len({stability_cfl(r) for r in rs}) < 2:
        skipped.append(("stability_map", "needs rows with stability detectors at two or more CFL numbers "
                        f"({len(rs)} rows with detectors, at {len({stability_cfl(r) for r in rs})} CFL number(s))"))
        return []
    plt = _plt()
    labels = sorted({label(r) for r in rs})
    first_failure = {}
    for r in rs:
        if not r["stability"]["healthy"] and stability_cfl(r) < first_failure.get(label(r), (np.inf,))[0]:
            first_failure[label(r)] = (stability_cfl(r), r)
    fig, ax = plt.subplots(figsize=(9, 0.6 * len(labels) + 1.8))
    for r in rs:
        y = labels.index(label(r))
        x = stability_cfl(r)
        st = r["stability"]
        if st["healthy"]:
            ax.plot(x, y, "o", color="tab:green", markersize=8)
        else:
            ax.plot(x, y, "x", color="tab:red", markersize=9, markeredgewidth=2)
            t = st.get("failure_time_s")
            if first_failure[label(r)][1] is not r:
                continue
            ax.annotate("?" if t is None else f"{t * 1e3:.2g}", (x, y), textcoords="offset points", xytext=(0, 7),
                        ha="center", fontsize=7, color="tab:red")
    ax.set_yticks(range(len(labels)), labels)
    ax.set_ylim(-0.7, len(labels) - 0.3)
    ax.set_xlabel("CFL number (dt = CFL h / c_l)")
    ax.set_title("Stability map: o healthy, x failed (label: time to failure at the first failing CFL, ms)")
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    out = Path(out_dir) / f"{prefix}stability_map.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return [out]


CHARTS = (accuracy_cost, sensitivity, schemes_moment, stability_map)


def table_names(tables) -> list[str]:
    """A distinct name for each table, for its charts' file names: the file's stem, or for a sweep's
    ``results.jsonl`` its directory's name (the sweep's); where two tables would get one name, the
    names of their parent directories are put in front until the names differ."""
    paths = [Path(t).resolve() for t in tables]

    def name(p, extra):
        own = [] if p.stem == "results" else [p.stem]
        dirs = [q.name for q in p.parents][: extra + (1 if p.stem == "results" else 0)]
        return re.sub(r"[^A-Za-z0-9._+-]+", "-", "_".join(dirs[::-1] + own)).strip("-") or "table"

    extra = [0] * len(paths)
    names = [name(p, 0) for p in paths]
    for _ in range(max((len(p.parts) for p in paths), default=0)):
        clash = [k for k, n in enumerate(names) if names.count(n) > 1 and paths.count(paths[k]) == 1]
        if not clash:
            break
        for k in clash:
            extra[k] += 1
            names[k] = name(paths[k], extra[k])
    return names


def chart_tables(tables, out_dir, prefix: str | None = None, device_name: str | None = None,
                 skipped: list | None = None) -> list[Path]:
    """Every chart each table supports, into ``out_dir``; returns the files written. Each table's
    file names start with its name (:func:`table_names`) and ``_``; ``prefix`` replaces that for a
    single table and goes in front of it for several. ``device_name`` stands in for rows that record
    none (validation/beam/accuracy.py tables written before it recorded the name). ``skipped`` gets a
    (table, chart, reason) for each chart a table cannot give."""
    tables = list(dict.fromkeys(Path(t).resolve() for t in tables))  # a table named twice is charted once
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    names = table_names(tables)
    for table, name in zip(tables, names):
        rows = load_rows(table)
        for r in rows:
            r["device_name"] = r.get("device_name") or device_name
        pre = name + "_" if prefix is None else prefix if len(tables) == 1 else f"{prefix}{name}_"
        notes = []
        for chart in CHARTS:
            written += chart(rows, out_dir, pre, notes)
        if skipped is not None:
            skipped += [(table, chart, why) for chart, why in notes]
    return written


def summary_table(tables) -> str:
    """A Markdown table of every row (for the results documents, docs/results.md)."""
    lines = ["| sweep | scheme | H/dx | alpha | delta | CFL | status | period error | moment rms error | "
             "wall [s] | ns/particle-step | healthy | failure [ms] |", "|" + "---|" * 13]
    for table, name in zip(tables, table_names(tables)):
        for r in load_rows(table):
            if "parameters" not in r:
                continue
            p, m, st = r["parameters"], r.get("metrics", {}), r.get("stability", {})
            pe = f"{100 * m['period_error']:+.2f} %" if m.get("period_error") is not None else "–"
            me = f"{100 * m['moment_rms_error']:.1f} %" if m.get("moment_rms_error") is not None else "–"
            ft = st.get("failure_time_s")
            num = lambda v: "–" if v is None else f"{v:.3g}"  # noqa: E731
            lines.append(f"| {name} | {label(r)} | {p.get('geometry.resolution', '–')} | {num(p.get('solver.alpha'))} | "
                         f"{num(p.get('solver.delta'))} | {num(stability_cfl(r))} | {r['status'][:40]} | {pe} | {me} | "
                         f"{r.get('wall_time_s', float('nan')):.1f} | {r.get('ns_per_particle_step') or float('nan'):.0f} | "
                         f"{st.get('healthy', '–')} | {'–' if ft is None else f'{ft * 1e3:.3g}'} |")
    return "\n".join(lines)
