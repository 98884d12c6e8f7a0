"""Off-screen field renderings of run snapshots to PNG.

PyVista (VTK) renders off screen (``pyvista.OFF_SCREEN``, ``Plotter(off_screen=True)``), no
display needed; where VTK cannot render (no OpenGL context) the same picture is drawn with a
matplotlib scatter instead, and the caller is told which backend was used.

Fields, from the snapshot nearest the requested time (default: the last snapshot, the run's
final state; a time outside the run's snapshots is refused, naming those it has): ``sigma_xx``,
``sigma_yy``, ``sigma_xy``
(Cauchy stress, Pa), ``S_yy`` (deviatoric, sigma_yy + p, Pa), ``p`` (Pa), ``|U|`` (speed, m/s),
``rho`` (kg/m^3). A panel stacks several files (e.g. one per scheme) at the same instant with
one shared colour scale (paper fig. 6). ``solid=True`` draws the solid particles only (the
first ``info.n_solid`` of a fluid-structure run, e.g. the wedge's plate; every particle of a
run without fluid).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from warpsph.runtime.output import snapshot_groups
from warpsph.schema import CaseError

FIELDS = {
    "sigma_xx": ("Pa", lambda g: g["stress"][:, 0, 0]),
    "sigma_yy": ("Pa", lambda g: g["stress"][:, 1, 1]),
    "sigma_xy": ("Pa", lambda g: g["stress"][:, 0, 1]),
    "S_yy": ("Pa", lambda g: g["stress"][:, 1, 1] + g["p"][()]),
    "p": ("Pa", lambda g: g["p"][()]),
    "|U|": ("m/s", lambda g: np.linalg.norm(g["v"][()], axis=1)),
    "rho": ("kg/m^3", lambda g: g["rho"][()]),
}


@dataclass
class Frame:
    x: np.ndarray  #: (n, 2) positions [m]
    values: np.ndarray  #: (n,) field values
    time: float  #: snapshot time [s]
    dx: float  #: particle spacing [m]
    title: str


def ms(t: float) -> str:
    """A time [s] in ms for a title, 4 significant digits; never ``-0`` (the beam's clock starts at -0.0)."""
    v = t * 1e3
    return f"{0.0 if abs(v) < 5e-13 else v:.4g} ms"


def _times_text(times) -> str:
    """The snapshot times [s] as a short list in ms: every one up to 12, else the first and last few."""
    shown = [ms(t)[:-3] for t in times]
    if len(shown) > 12:
        shown = shown[:5] + ["..."] + shown[-5:]
    return f"{len(times)} snapshot(s), at t = {', '.join(shown)} ms"


def pick_snapshot(path, snaps, time: float | None):
    """The snapshot group nearest ``time`` [s] (None: the last one). CaseError for a file without
    snapshots or a time outside the run's snapshot times (beyond a rounding tolerance)."""
    if not snaps:
        raise CaseError(f"render: {path} holds no snapshots (the run stopped before it wrote any)")
    snaps = sorted(snaps, key=lambda s: float(s.attrs["time"]))
    if time is None:
        return snaps[-1]
    times = [float(s.attrs["time"]) for s in snaps]
    tol = 1e-6 * max(abs(times[0]), abs(times[-1]), 1e-9)
    if not times[0] - tol <= time <= times[-1] + tol:
        raise CaseError(f"render: --time {time:g} s is outside the snapshots of {path}: {_times_text(times)} "
                        "(--time is in seconds)")
    return min(snaps, key=lambda s: abs(float(s.attrs["time"]) - time))


def load_frame(path, field: str, time: float | None = None, title: str | None = None, solid: bool = False) -> Frame:
    """The field of the snapshot nearest ``time`` [s] in a run file, the last one if ``time`` is None
    (its solid particles only if ``solid``); see :func:`pick_snapshot` for what is refused."""
    if field not in FIELDS:
        raise CaseError(f"render: unknown field {field!r}; choose one of {', '.join(FIELDS)}")
    with h5py.File(path, "r") as f:
        g = pick_snapshot(path, snapshot_groups(f), time)
        unit, get = FIELDS[field]
        x, v, t = g["x"][()], np.asarray(get(g), float), float(g.attrs["time"])
        if solid and "info.n_solid" in f.attrs:
            n = int(f.attrs["info.n_solid"])
            x, v = x[:n], v[:n]
        dx = float(f.attrs.get("info.dx", np.sqrt(np.ptp(x[:, 0]) * np.ptp(x[:, 1]) / len(x))))
        name = title or str(f.attrs.get("scheme", Path(path).stem))
    return Frame(x, v, t, dx, f"{name}, {field} [{unit}], t = {ms(t)}")


def _limits(frames, clim):
    if clim is not None:
        return clim
    lo = min(float(np.nanmin(fr.values)) for fr in frames)
    hi = max(float(np.nanmax(fr.values)) for fr in frames)
    return (lo, hi) if hi > lo else (lo - 1.0, hi + 1.0)


def _size(frames, width_px):
    """Window size and point size (px) so that particles of spacing dx nearly touch."""
    x = np.concatenate([fr.x for fr in frames])
    span = np.ptp(x, axis=0) + 2 * frames[0].dx
    row_px = int(np.clip(width_px * span[1] / span[0], 120, 1200))
    return (width_px, (row_px + 40) * len(frames)), max(2.0, 0.85 * width_px * frames[0].dx / span[0])


def _render_pyvista(frames, out, field, clim, width_px):
    import pyvista as pv

    pv.OFF_SCREEN = True
    (w, hgt), point_px = _size(frames, width_px)
    n = len(frames)
    bar_px = 90
    p = pv.Plotter(off_screen=True, shape=(n + 1, 1), row_weights=[hgt / n] * n + [bar_px],
                   window_size=(w, hgt + bar_px), border=False)
    x = np.concatenate([fr.x for fr in frames])
    lo, hi = x.min(axis=0) - frames[0].dx, x.max(axis=0) + frames[0].dx
    centre = np.r_[0.5 * (lo + hi), 0.0]
    aspect = w / (hgt / n)  # viewport width / height
    scale = 0.5 * max(hi[1] - lo[1], (hi[0] - lo[0]) / aspect) * 1.15
    for k, fr in enumerate(frames + [frames[-1]]):
        p.subplot(k, 0)
        cloud = pv.PolyData(np.c_[fr.x, np.zeros(len(fr.x))])
        cloud[field] = fr.values
        bar = k == n  # the last row only carries the colour bar
        p.add_mesh(cloud, scalars=field, clim=clim, cmap="coolwarm", point_size=point_px, opacity=0.0 if bar else 1.0,
                   show_scalar_bar=bar, scalar_bar_args={"title": field, "n_labels": 5, "fmt": "%.3g",
                                                         "vertical": False, "position_x": 0.25, "position_y": 0.3,
                                                         "width": 0.5, "height": 0.6})
        if not bar:
            p.add_text(fr.title, font_size=8, position="upper_left")
        p.enable_parallel_projection()
        p.camera.focal_point = centre
        p.camera.position = centre + [0.0, 0.0, 1.0]
        p.camera.up = (0.0, 1.0, 0.0)
        p.camera.parallel_scale = scale
    p.screenshot(str(out))
    p.close()


def _render_matplotlib(frames, out, field, clim, width_px):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (w, hgt), point_px = _size(frames, width_px)
    dpi = 100
    fig, axes = plt.subplots(len(frames), 1, figsize=(w / dpi, (hgt + 90) / dpi), squeeze=False)  # + the colour bar
    for ax, fr in zip(axes[:, 0], frames):
        sc = ax.scatter(fr.x[:, 0], fr.x[:, 1], c=fr.values, s=(point_px * 72 / dpi) ** 2, cmap="coolwarm",
                        vmin=clim[0], vmax=clim[1], marker="s", linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(fr.title, fontsize=8)
        ax.tick_params(labelsize=7)
    fig.colorbar(sc, ax=axes[:, 0].tolist(), orientation="horizontal", fraction=0.08, label=field)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")  # the colour bar with its label and exponent
    plt.close(fig)


def render(paths, field: str, time: float | None, out, titles=None, clim=None, backend: str = "auto",
           width_px: int = 1400, solid: bool = False) -> str:
    """Render ``field`` of each run file in ``paths`` (one panel row each) near ``time`` [s], at
    each file's last snapshot if ``time`` is None, into the PNG ``out``; returns the backend used
    (``pyvista`` or ``matplotlib``)."""
    paths = [paths] if isinstance(paths, (str, Path)) else list(paths)
    titles = titles or [None] * len(paths)
    frames = [load_frame(p, field, time, t, solid) for p, t in zip(paths, titles)]
    clim = _limits(frames, clim)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if backend in ("auto", "pyvista"):
        try:
            _render_pyvista(frames, out, field, clim, width_px)
            if out.is_file() and out.stat().st_size > 0:
                return "pyvista"
        except (ImportError, RuntimeError, OSError):
            if backend == "pyvista":
                raise
    _render_matplotlib(frames, out, field, clim, width_px)
    return "matplotlib"
