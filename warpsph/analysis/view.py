"""Look at a run's snapshots: an interactive window with a time slider, or an animation file.

    view("out/beam.h5")                            # window where PyVista and a display exist, else a GIF
    view("out/wedge.h5", "S_yy", out="plate.gif", solid=True)

With PyVista importable, a display (``DISPLAY`` or ``WAYLAND_DISPLAY`` on Linux; always assumed on
Windows and macOS) and no ``out``: a PyVista window of the particles coloured by ``field``, with a
slider over the snapshots. Otherwise an animated GIF, one frame per snapshot in time order, drawn with
matplotlib's Agg canvas (off screen) and written by ``matplotlib.animation.PillowWriter``, to ``out``
or, by default, next to the run file as ``<run>_<field>.gif``. Both use one colour scale (the field's
range over every snapshot) and one view box (every snapshot's particles), so that frames compare.
Fields are those of :mod:`warpsph.analysis.render`; ``solid=True`` leaves out the water of a
fluid-structure run.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import h5py
import numpy as np

from warpsph.analysis.render import FIELDS, load_frame
from warpsph.runtime.output import check_run_file, snapshot_groups
from warpsph.schema import CaseError

FPS = 2  #: animation frames per second (runs keep a handful of snapshots)
WIDTH_IN = 10.0  #: animation width [inch] at 100 dpi
MARGIN_PX = 110  #: window rows above and below the particles, for the title, slider and colour bar


def default_out(path, field: str) -> Path:
    """The animation ``view`` writes without ``out``: the run file with suffix ``_<field>.gif``
    (characters other than letters, digits, ``_``, ``.``, ``-`` dropped: ``|U|`` gives ``_U.gif``)."""
    path = Path(path)
    return path.with_name(f"{path.stem}_{re.sub(r'[^A-Za-z0-9_.-]', '', field) or 'field'}.gif")


def load_frames(path, field: str, solid: bool = False):
    """(frames in time order, one per snapshot; the colour limits over all of them). CaseError for a
    file that is not a run file, an unknown field or a run without snapshots."""
    check_run_file(path, "view", probes=False)
    if field not in FIELDS:
        raise CaseError(f"view: unknown field {field!r}; choose one of {', '.join(FIELDS)}")
    with h5py.File(path, "r") as f:
        times = sorted(float(g.attrs["time"]) for g in snapshot_groups(f))
    if not times:
        raise CaseError(f"view: {path} holds no snapshots (the run stopped before it wrote any)")
    frames = [load_frame(path, field, t, solid=solid) for t in times]
    return frames, colour_limits(frames)


def colour_limits(frames) -> tuple[float, float]:
    """(min, max) of the finite field values over all frames; a unit interval around a constant field."""
    vals = np.concatenate([fr.values[np.isfinite(fr.values)] for fr in frames])
    if vals.size == 0:
        return (-1.0, 1.0)
    lo, hi = float(vals.min()), float(vals.max())
    return (lo, hi) if hi > lo else (lo - 1.0, hi + 1.0)


def _box(frames):
    """Lower and upper corner of a box around every frame's particles (one particle spacing of margin)."""
    x = np.concatenate([fr.x for fr in frames])
    return np.nanmin(x, axis=0) - frames[0].dx, np.nanmax(x, axis=0) + frames[0].dx


def _label(frames, k: int) -> str:
    return f"{frames[k].title}  (snapshot {k + 1} of {len(frames)})"


def has_display() -> bool:
    """Whether a window can open: a display server on Linux and other X11/Wayland systems."""
    if sys.platform in ("win32", "darwin"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _pyvista():
    """The pyvista module, or None where it (or the VTK it needs) cannot be imported."""
    try:
        import pyvista
    except (ImportError, OSError):
        return None
    return pyvista


def _window(pv, frames, field: str, unit: str, clim):
    """PyVista window: particles of ``frames[k]`` coloured by the field, k on a slider."""
    lo, hi = _box(frames)
    span = hi - lo
    size = (1200, int(np.clip(1200 * span[1] / span[0], 300, 800)) + 2 * MARGIN_PX)
    p = pv.Plotter(window_size=size, title=f"warpsph view: {field} [{unit}]")
    cloud = pv.PolyData(np.c_[frames[0].x, np.zeros(len(frames[0].x))])
    cloud[field] = frames[0].values
    point_px = max(2.0, 0.85 * size[0] * frames[0].dx / span[0])
    p.add_mesh(cloud, scalars=field, clim=clim, cmap="coolwarm", point_size=point_px,
               scalar_bar_args={"title": f"{field} [{unit}]", "fmt": "%.3g"})
    p.add_text(_label(frames, 0), name="title", font_size=9, position="upper_left")

    def show(value):
        k = int(round(value)) - 1  # the slider counts snapshots from 1
        fr = frames[k]
        cloud.points = np.c_[fr.x, np.zeros(len(fr.x))]
        cloud[field] = fr.values
        p.add_text(_label(frames, k), name="title", font_size=9, position="upper_left")

    if len(frames) > 1:
        p.add_slider_widget(show, [1, len(frames)], value=1, title="snapshot", fmt="%.0f",
                            pointa=(0.35, 0.9), pointb=(0.95, 0.9))
    # fixed camera over the box of every snapshot, so that moving particles stay in view; MARGIN_PX above
    # (title, slider) and below (colour bar) are left free
    centre = np.r_[0.5 * (lo + hi), 0.0]
    p.enable_parallel_projection()
    p.camera.focal_point = centre
    p.camera.position = centre + [0.0, 0.0, 1.0]
    p.camera.up = (0.0, 1.0, 0.0)
    free = size[1] - 2 * MARGIN_PX
    p.camera.parallel_scale = 0.5 * max(span[1], span[0] * free / size[0]) * size[1] / free
    p.show()


def _animate(frames, field: str, unit: str, clim, out: Path):
    """One GIF frame per snapshot: matplotlib scatter, fixed colour scale and view box."""
    from matplotlib.animation import PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    lo, hi = _box(frames)
    span = hi - lo
    plot_h = float(np.clip(WIDTH_IN * 0.88 * span[1] / span[0], 1.0, 7.0))
    height = plot_h + 1.9  # title above, colour bar and its label below
    fig = Figure(figsize=(WIDTH_IN, height), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.08, 1.35 / height, 0.88, plot_h / height))
    cax = fig.add_axes((0.25, 0.6 / height, 0.5, 0.18 / height))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    # marker edge so that neighbours (spacing dx) nearly touch: inches per metre of the equal-aspect axes
    scale = min(0.88 * WIDTH_IN / span[0], plot_h / span[1])
    size_pt = 0.9 * 72.0 * frames[0].dx * scale
    sc = ax.scatter(frames[0].x[:, 0], frames[0].x[:, 1], c=frames[0].values, s=size_pt**2, marker="s",
                    linewidths=0, cmap="coolwarm", vmin=clim[0], vmax=clim[1])
    fig.colorbar(sc, cax=cax, orientation="horizontal").set_label(f"{field} [{unit}]", fontsize=8)
    title = ax.set_title("", fontsize=9)
    writer = PillowWriter(fps=FPS)
    with writer.saving(fig, str(out), dpi=100):
        for k, fr in enumerate(frames):
            sc.set_offsets(fr.x)
            sc.set_array(fr.values)
            title.set_text(_label(frames, k))
            writer.grab_frame()


def view(path, field: str = "sigma_xx", out=None, solid: bool = False) -> Path | None:
    """Show the snapshots of the run file ``path`` coloured by ``field``: an interactive PyVista window
    (returns None) where PyVista and a display are available and ``out`` is None; otherwise write a GIF
    to ``out`` (default :func:`default_out`) and return its path. ``solid`` leaves the water out of a
    fluid-structure run. CaseError for a file that is not a run file, an unknown field, a run without
    snapshots or an ``out`` that is not a ``.gif``."""
    if out is not None and Path(out).suffix.lower() != ".gif":
        raise CaseError(f"view: writes GIF animations; {out} does not end in .gif")
    frames, clim = load_frames(path, field, solid)
    unit = FIELDS[field][0]
    if out is None:
        pv = _pyvista() if has_display() else None
        if pv is not None:
            _window(pv, frames, field, unit, clim)
            return None
        out = default_out(path, field)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _animate(frames, field, unit, clim, out)
    return out
