"""Probe-history plots (warpsph.analysis.plot) and snapshot animations (warpsph.analysis.view) of tiny
CPU runs, against the thin-plate theory, Wagner's rigid-wedge values and the run files' own data."""

import json
import math
import shutil
import sys
import types
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
from PIL import Image

import warpsph
from warpsph.analysis import plot, view as view_mod
from warpsph.analysis.view import view
from warpsph.references.beam_theory import BeamTheory
from warpsph.references.wagner import wagner_keel_pressure, wagner_spray_root_pressure
from warpsph.schema import CaseError

ROOT = Path(__file__).resolve().parents[2]
QUIET = {"time.progress_interval": 1e9, "solver.formulation": "paper"}  # the titles name the paper variant


def _run(tmp, name, overrides):
    out = tmp / f"{name}.h5"
    case = warpsph.load_case(ROOT / "cases" / f"{name}.toml", {**QUIET, **overrides})
    assert warpsph.run(case, device="cpu", out=out, log=lambda m: None).status == "ok"
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("runs")
    return SimpleNamespace(
        beam=_run(tmp, "beam", {"geometry.resolution": 4, "time.end": 2e-3, "time.snapshot_interval": 5e-4}),
        wedge=_run(tmp, "wedge", {"time.end": 2e-4, "time.snapshot_interval": 1e-4}),
        rings=_run(tmp, "rings", {"geometry.resolution": 4, "time.end": 2e-4}))


def _line(fig, gid):
    found = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(found) == 1, f"one line with gid {gid!r}, found {len(found)}"
    return found[0]


def _probes(path, *names):
    with h5py.File(path) as f:
        return [f["probes"][n][()] for n in ("time",) + names]


# -- plot -----------------------------------------------------------------------------------

def test_beam_plot_draws_the_thin_plate_theory_at_the_probe_positions(runs, tmp_path):
    """The dashed curves are BeamTheory of cases/beam.toml (period 7.289 ms) at the tip column
    x = L - dx/2 and the root column x = dx/2 (dx = H / 4), over the probe times."""
    th = BeamTheory(E=200e9, nu=0.3, rho=7800.0, L=0.5, H=0.04, k=3.75, xi=-65e-6)
    assert th.period == pytest.approx(7.289e-3, abs=1e-6)
    dx = 0.04 / 4
    t, tip, mom = _probes(runs.beam, "tip_deflection", "root_moment")
    fig = plot.figure(runs.beam)
    tip_th, mom_th = _line(fig, "theory_tip"), _line(fig, "theory_moment")
    np.testing.assert_allclose(tip_th.get_xdata() / 1e3, t, rtol=1e-12)
    np.testing.assert_allclose(tip_th.get_ydata() / 1e3, th.deflection(0.5 - dx / 2, t), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(mom_th.get_ydata() * 1e3, th.moment(dx / 2, t), rtol=1e-9, atol=1e-9)
    assert abs(tip_th.get_ydata()).max() > 0.3  # mm: the curve is not flat over 2 ms
    sph = [ln for ln in tip_th.axes.get_lines() if ln.get_label() == "SPH"][0]
    np.testing.assert_allclose(sph.get_ydata() / 1e3, tip)
    out = plot.plot_run(runs.beam, tmp_path / "sub" / "beam.png")
    assert out == tmp_path / "sub" / "beam.png"
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 1000


def test_plot_writes_next_to_the_run_by_default(runs, tmp_path):
    src = tmp_path / "b.h5"
    shutil.copy(runs.beam, src)
    assert plot.plot_run(src) == tmp_path / "b_probes.png" and (tmp_path / "b_probes.png").stat().st_size > 0


def test_wedge_plot_references_are_wagners_rigid_wedge_values(runs):
    """rho V c_dot, 1/2 rho c_dot^2 and x / c_dot at x = 0.45 m, c_dot = pi V / (2 tan 10 deg),
    water 1000 kg/m^3, V = 30 m/s (cases/wedge.toml: 8.0 MPa)."""
    c_dot = math.pi * 30.0 / (2 * math.tan(math.radians(10.0)))
    keel, spray = 1000.0 * 30.0 * c_dot, 0.5 * 1000.0 * c_dot**2
    assert keel == pytest.approx(wagner_keel_pressure(1000.0, 30.0, 10.0)) and keel == pytest.approx(8.0e6, rel=0.01)
    assert spray == pytest.approx(wagner_spray_root_pressure(1000.0, 30.0, 10.0))
    fig = plot.figure(runs.wedge)
    np.testing.assert_allclose(_line(fig, "wagner_keel").get_ydata(), keel / 1e6, rtol=1e-12)
    np.testing.assert_allclose(_line(fig, "wagner_spray_root").get_ydata(), spray / 1e6, rtol=1e-12)
    np.testing.assert_allclose(_line(fig, "spray_root_arrival").get_xdata(), 0.45 / c_dot * 1e3, rtol=1e-9)
    t, pk = _probes(runs.wedge, "keel_pressure")
    assert t[0] < 0 < t[-1]  # time from first contact: the run starts before it
    sph = [ln for ln in _line(fig, "wagner_keel").axes.get_lines() if ln.get_label() == "SPH"][0]
    np.testing.assert_allclose(sph.get_xdata() / 1e3, t, atol=1e-9)
    np.testing.assert_allclose(sph.get_ydata() * 1e6, pk, atol=0.1)


def test_rings_plot_shows_the_left_ring_and_the_energies(runs, tmp_path):
    t, d, ke, se = _probes(runs.rings, "left_ring_displacement", "kinetic_energy", "strain_energy")
    fig = plot.figure(runs.rings)
    lines = {(ax.get_ylabel(), ln.get_label()): ln for ax in fig.axes for ln in ax.get_lines()}
    np.testing.assert_allclose(lines[("left ring x-displacement [mm]", "SPH")].get_ydata() / 1e3, d)
    np.testing.assert_allclose(lines[("energy [J / m]", "total")].get_ydata(), ke + se)
    assert d[-1] > 0  # the left ring moves right, towards the other
    assert plot.plot_run(runs.rings, tmp_path / "r.png").stat().st_size > 0


@pytest.mark.parametrize("status, complete, word", [
    ("ok", True, "complete"), ("failed: non-finite v at step 12", False, "failed"),
    ("interrupted (SIGTERM): checkpoint written", False, "interrupted"), ("running", False, "incomplete")])
def test_plot_title_states_the_run_state(runs, tmp_path, status, complete, word):
    src = tmp_path / "b.h5"
    shutil.copy(runs.beam, src)
    with h5py.File(src, "r+") as f:
        f.attrs["status"], f.attrs["complete"] = status, complete
    title = plot.figure(src)._suptitle.get_text()
    head = title.splitlines()[0]
    assert head.startswith("beam: delta, H/dx = 4") and head.endswith(word)
    if word == "failed":
        assert "non-finite v at step 12" in title
    if not complete:
        assert "reached t = 2 of 2 ms" in title


def test_files_that_are_not_runs_of_a_plotted_scene_raise_case_error(runs, tmp_path):
    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as f:
        f["data"] = np.arange(3)
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    other = tmp_path / "other.h5"
    shutil.copy(runs.rings, other)
    with h5py.File(other, "r+") as f:
        d = json.loads(f.attrs["case_data"])
        d["case"]["scene"] = "bar"
        f.attrs["case_data"] = json.dumps(d)
    with pytest.raises(CaseError, match="not a warpsph run file"):
        plot.plot_run(plain, tmp_path / "x.png")
    with pytest.raises(CaseError, match="not an HDF5 file"):
        plot.plot_run(text, tmp_path / "x.png")
    with pytest.raises(CaseError, match="'bar' run; plot draws beam, wedge, rings"):
        plot.plot_run(other, tmp_path / "x.png")
    with pytest.raises(CaseError, match="not a warpsph run file"):
        view(plain, out=tmp_path / "x.gif")
    with pytest.raises(CaseError, match="unknown field 'sigma_zz'"):
        view(runs.beam, "sigma_zz", out=tmp_path / "x.gif")
    with pytest.raises(CaseError, match="does not end in .gif"):
        view(runs.beam, out=tmp_path / "x.mp4")
    assert not list(tmp_path.glob("x.*"))


# -- view -----------------------------------------------------------------------------------

@pytest.fixture
def grabs(monkeypatch):
    """What each animation frame shows when PillowWriter grabs it: colour limits and positions."""
    from matplotlib.animation import PillowWriter

    seen = []
    grab = PillowWriter.grab_frame

    def spy(self, **kw):
        sc = self.fig.axes[0].collections[0]
        seen.append((sc.get_clim(), np.asarray(sc.get_offsets()).copy(), np.asarray(sc.get_array()).copy()))
        return grab(self, **kw)

    monkeypatch.setattr(PillowWriter, "grab_frame", spy)
    return seen


def _snapshots(path):
    with h5py.File(path) as f:
        snaps = sorted(f["snapshots"].values(), key=lambda g: g.attrs["time"])
        return [(g["x"][()], g["stress"][:, 0, 0]) for g in snaps]


def test_view_writes_one_gif_frame_per_snapshot_on_one_colour_scale(runs, tmp_path, monkeypatch, grabs):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    src = tmp_path / "beam.h5"
    shutil.copy(runs.beam, src)
    snaps = _snapshots(src)
    assert len(snaps) == 5  # t = 0, 0.5, ..., 2 ms
    out = view(src)  # no display: an animation, next to the run file
    assert out == tmp_path / "beam_sigma_xx.gif"
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == len(snaps)
    lo = min(float(s.min()) for _, s in snaps)
    hi = max(float(s.max()) for _, s in snaps)
    assert hi - lo > 1e6 and abs(float(snaps[0][1].max())) < 1e-3 * (hi - lo)  # one frame's own range is far smaller
    assert len(grabs) == len(snaps)
    for (clim, xy, vals), (x, sxx) in zip(grabs, snaps):
        assert clim == pytest.approx((lo, hi), rel=1e-6)
        np.testing.assert_allclose(xy, x)
        np.testing.assert_allclose(vals, sxx)


def test_view_solid_leaves_the_water_out(runs, tmp_path, grabs):
    with h5py.File(runs.wedge) as f:
        n_solid, n = int(f.attrs["info.n_solid"]), int(f.attrs["n_particles"])
    out = view(runs.wedge, "S_yy", out=tmp_path / "plate.gif", solid=True)
    assert out == tmp_path / "plate.gif" and out.is_file()
    assert grabs and all(len(xy) == n_solid for _, xy, _ in grabs)
    del grabs[:]
    view(runs.wedge, "p", out=tmp_path / "all.gif")
    assert n > n_solid and all(len(xy) == n for _, xy, _ in grabs)


def _fake_pyvista():
    """Records what view asks of PyVista (no VTK, no window)."""
    pv = types.ModuleType("pyvista")
    pv.plotters = []

    class PolyData(dict):
        def __init__(self, points):
            super().__init__()
            self.points = points

    class Plotter:
        def __init__(self, **kw):
            self.camera, self.texts, self.slider, self.shown = SimpleNamespace(), {}, None, False
            pv.plotters.append(self)

        def add_mesh(self, mesh, **kw):
            self.mesh, self.mesh_kw = mesh, kw

        def add_text(self, text, name=None, **kw):
            self.texts[name] = text

        def add_slider_widget(self, callback, rng, **kw):
            self.slider = (callback, rng)

        def enable_parallel_projection(self):
            pass

        def show(self):
            self.shown = True

    pv.PolyData, pv.Plotter = PolyData, Plotter
    return pv


def test_view_opens_a_window_with_a_snapshot_slider_where_pyvista_and_a_display_exist(runs, tmp_path, monkeypatch):
    pv = _fake_pyvista()
    monkeypatch.setitem(sys.modules, "pyvista", pv)
    monkeypatch.setenv("DISPLAY", ":99")
    src = tmp_path / "beam.h5"
    shutil.copy(runs.beam, src)
    snaps = _snapshots(src)
    assert view(src) is None and not list(tmp_path.glob("*.gif"))
    (p,) = pv.plotters
    assert p.shown and p.mesh_kw["scalars"] == "sigma_xx"
    lo, hi = min(s.min() for _, s in snaps), max(s.max() for _, s in snaps)
    assert p.mesh_kw["clim"] == pytest.approx((lo, hi), rel=1e-6)
    callback, rng = p.slider
    assert list(rng) == [1, len(snaps)]
    callback(float(len(snaps)))  # the slider at the last snapshot
    np.testing.assert_allclose(p.mesh["sigma_xx"], snaps[-1][1])
    np.testing.assert_allclose(p.mesh.points[:, :2], snaps[-1][0])
    assert f"snapshot {len(snaps)} of {len(snaps)}" in p.texts["title"]
    # an output file, or no display: the animation instead
    assert view(src, out=tmp_path / "a.gif") == tmp_path / "a.gif" and len(pv.plotters) == 1
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert view(src) == tmp_path / "beam_sigma_xx.gif" and len(pv.plotters) == 1
    assert view_mod.has_display() is False
