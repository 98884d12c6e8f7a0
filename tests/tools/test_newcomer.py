"""What a newcomer meets first on the command line: the version, a quiet CPU run, a render that shows the
field, charts that overwrite nothing, reports that say what they measured against what and what they
could not, detectors that say when they did not run, a sweep's cost before it runs, plot and view."""

import importlib.metadata
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import warpsph
from warpsph.analysis import charts
from warpsph.analysis.report import BEAM_KEYS, MEASURED_PERIOD_ERROR, report
from warpsph.analysis.render import load_frame
from warpsph.cli import main
from warpsph.references.beam_theory import BeamTheory
from warpsph.references.wagner import wagner_keel_pressure

ROOT = Path(__file__).resolve().parents[2]
BEAM = ROOT / "cases" / "beam.toml"
NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"
#: the lab notebook the report's measured period errors come from
BENCHMARKS = ROOT / "docs" / "archive" / "BENCHMARKS.md"


def _cli(*args, cwd=ROOT, **kw):
    return subprocess.run([sys.executable, "-m", "warpsph", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, **kw)


@pytest.fixture(scope="module")
def short_beam(tmp_path_factory):
    """A real beam run, H/dx = 4, 0.2 ms (far shorter than a period), snapshots at 0, 0.1 and 0.2 ms; the
    paper's formulation (delta, particle clamp), whose measured errors the report tests compare with."""
    out = tmp_path_factory.mktemp("beam") / "beam.h5"
    case = warpsph.load_case(BEAM, {"solver.formulation": "paper", "geometry.resolution": 4, "time.end": 2e-4, "time.snapshot_interval": 1e-4,
                                    "time.probe_interval": 1e-5, "time.progress_interval": 1e9})
    warpsph.run(case, device="cpu", out=out, log=lambda m: None)
    return out


# -- 1. version, python -m warpsph ---------------------------------------------------------

def test_version_names_distribution_import_package_and_warp():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    p = _cli("--version")
    assert p.returncode == 0, p.stderr
    out = p.stdout.strip()
    assert len(out.splitlines()) == 1
    assert meta["name"] == "warpsph-solids" and meta["name"] in out
    assert importlib.metadata.version(meta["name"]) in out  # the installed distribution's own metadata
    assert "import package warpsph" in out
    assert f"Warp {importlib.metadata.version('warp-lang')}" in out


def test_python_dash_m_warpsph_runs_the_cli():
    p = _cli("run", BEAM, "--set", "material.poisson_ratio=0.7")
    assert p.returncode == 2 and "warpsph: error:" in p.stderr and "poisson_ratio" in p.stderr


# -- 2. no CUDA-driver warning on the CPU ------------------------------------------------------

def test_cpu_commands_do_not_print_the_cuda_driver_warning(tmp_path):
    raw = subprocess.run([sys.executable, "-c", "import warp; warp.config.quiet = True; warp.init()"],
                         capture_output=True, text=True)
    if NO_DRIVER not in raw.stderr:
        pytest.skip("this machine has a CUDA driver: Warp prints no such warning")
    p = _cli("run", BEAM, "--set", "geometry.resolution=4", "--set", "time.end=2e-5", "--out", tmp_path / "b.h5")
    assert p.returncode == 0, p.stderr
    assert "CUDA" not in p.stderr and p.stderr.startswith("beam: delta")
    cuda = _cli("run", BEAM, "--device", "cuda", "--out", tmp_path / "c.h5")
    assert cuda.returncode == 2 and NO_DRIVER not in cuda.stderr
    assert "no NVIDIA CUDA driver was found" in cuda.stderr
    assert all(line.startswith("warpsph: error:") for line in cuda.stderr.strip().splitlines())


# -- 3. render ----------------------------------------------------------------------------------

def _saturated_pixels(png) -> int:
    from matplotlib.image import imread

    rgb = imread(png)[..., :3]
    return int(((rgb.max(axis=2) - rgb.min(axis=2)) > 0.4).sum())  # strongly red or blue, not the grey of zero


def test_render_defaults_to_the_last_snapshot(short_beam, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    with h5py.File(short_beam) as f:
        last = max(f["snapshots"].values(), key=lambda g: g.attrs["time"])
        sxx, t_last = last["stress"][:, 0, 0], float(last.attrs["time"])
        t_first = float(f["snapshots/0"].attrs["time"])
    fr = load_frame(short_beam, "sigma_xx")
    assert fr.time == t_last and np.array_equal(fr.values, sxx) and "t = 0.2 ms" in fr.title
    assert str(t_first) == "-0.0" and "t = 0 ms" in load_frame(short_beam, "sigma_xx", 0.0).title  # never "-0"
    png, blank = tmp_path / "last.png", tmp_path / "first.png"
    assert main(["render", str(short_beam), "--out", str(png), "--backend", "matplotlib"]) == 0
    assert main(["render", str(short_beam), "--out", str(blank), "--time", "0", "--backend", "matplotlib"]) == 0
    # t = 0 is the unstressed beam: only the colour bar is coloured; at the last snapshot the beam is too
    assert _saturated_pixels(png) > 3 * _saturated_pixels(blank)


def test_render_refuses_a_time_outside_the_snapshots_and_a_file_without_any(short_beam, tmp_path, capsys):
    assert main(["render", str(short_beam), "--time", "5", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "outside the snapshots" in err and "at t = 0, 0.1, 0.2 ms" in err and "Traceback" not in err
    assert main(["render", str(short_beam), "--time", "1e-4", "--out", str(tmp_path / "y.png"),
                 "--backend", "matplotlib"]) == 0
    capsys.readouterr()
    for name, keep_group in (("empty.h5", True), ("nogroup.h5", False)):
        bare = tmp_path / name
        shutil.copy(short_beam, bare)
        with h5py.File(bare, "r+") as f:
            for k in list(f["snapshots"]):
                del f["snapshots"][k]
            if not keep_group:
                del f["snapshots"]
        assert main(["render", str(bare), "--out", str(tmp_path / "z.png")]) == 2
        err = capsys.readouterr().err
        assert "holds no snapshots" in err and err.startswith("warpsph: error:")


# -- 4. chart ------------------------------------------------------------------------------------

def _accuracy_table(path, walls):
    rows = []
    for k, (v, res) in enumerate((("delta", 10), ("delta", 20), ("delta:quadratic,consistent", 10))):
        rows.append({"variant": v, "resolution": res, "end": 0.0095, "status": "ok", "device": "cpu",
                     "wall_time_s": walls[k], "theory_period_s": 0.0073, "period_error": 0.14 / (1 + k),
                     "moment_rms_error": 0.4 / (1 + k)})
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_chart_writes_into_the_current_directory_one_file_per_table_and_says_what_it_skipped(tmp_path, monkeypatch,
                                                                                             capsys):
    pytest.importorskip("matplotlib")
    data = tmp_path / "results"
    data.mkdir()
    a = _accuracy_table(data / "cpu_a.jsonl", (10.0, 30.0, 20.0))
    b = _accuracy_table(data / "cpu_b.jsonl", (100.0, 300.0, 200.0))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["chart", str(a), str(b)]) == 0
    out, err = capsys.readouterr()
    written = [Path(line) for line in out.split()]
    assert sorted(p.name for p in written) == ["cpu_a_accuracy_cost_cpu.png", "cpu_b_accuracy_cost_cpu.png"]
    assert all((work / "charts" / p.name).is_file() for p in written)
    assert (work / "charts" / written[0].name).read_bytes() != (work / "charts" / written[1].name).read_bytes()
    skipped = [line for line in err.splitlines() if line.startswith("skipped ")]
    # the five charts (charts.CHARTS) less the one drawn, for each table, each with its reason
    assert len(skipped) == 2 * 4
    for table in (a, b):
        names = {line.split()[1] for line in skipped if f" of {table.resolve()}: " in line}
        assert names == {"moment_alpha", "moment_delta", "moment_schemes", "stability_map"}
    assert all("names no run files" in line for line in skipped if "moment_" in line)


def _overlapping_labels(fig):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    pairs = []
    for ax in fig.axes:
        box = ax.get_window_extent(r)
        labels = [(t.get_text(), t.get_window_extent(r)) for t in ax.get_xticklabels(which="both")
                  if t.get_visible() and t.get_text()]
        labels = sorted(((s, b) for s, b in labels if b.x1 > box.x0 and b.x0 < box.x1), key=lambda p: p[1].x0)
        assert len(labels) >= 2, [s for s, _ in labels]  # the axis is labelled at all
        pairs += [(s, t) for (s, a), (t, b) in zip(labels, labels[1:]) if a.overlaps(b)]
    return pairs


@pytest.mark.parametrize("walls", [(10.2, 13.3, 11.0), (14.7, 49.9, 20.6), (0.5, 20000.0, 40.0), (95.0, 101.0, 99.0)])
def test_accuracy_cost_wall_time_labels_do_not_overlap(tmp_path, walls):
    pytest.importorskip("matplotlib")
    rows = charts.load_rows(_accuracy_table(tmp_path / "t.jsonl", walls))
    fig = charts.accuracy_cost_figure(rows, "cpu")
    assert _overlapping_labels(fig) == []


# -- 5. report ----------------------------------------------------------------------------------

def _synthetic_beam(src, path, period_error, periods, resolution=10, h_over_dx=1.5, clamp="particles",
                    status="ok", complete=True):
    """``src`` with probes replaced by the thin-plate solution slowed to a period T (1 + period_error),
    over ``periods`` theoretical periods: its period error is ``period_error`` by construction."""
    shutil.copy(src, path)
    with h5py.File(path, "r+") as f:
        case = json.loads(f.attrs["case_data"])
        case["geometry"].update(resolution=resolution, clamp=clamp)
        case["solver"]["h_over_dx"] = h_over_dx
        th = BeamTheory.from_case(case)
        t = np.linspace(0.0, periods * th.period, 4001)
        case["time"]["end"] = float(t[-1])
        f.attrs.update(case_data=json.dumps(case), status=status, complete=complete)
        g = f["probes"]
        pos = {k: g[k].attrs["position"][()] for k in ("tip_deflection", "root_moment")}
        for k in list(g):
            del g[k]
        g["time"] = t
        g["tip_deflection"] = th.deflection(th.L, t / (1 + period_error))
        g["root_moment"] = th.moment(0.0, t / (1 + period_error))
        for k, p in pos.items():
            g[k].attrs["position"] = p
    return path


def test_report_of_a_run_shorter_than_a_period_says_so(short_beam, capsys):
    m = report(short_beam)
    assert set(BEAM_KEYS) <= set(m)
    for key in ("period_s", "period_error", "amplitude_ratio_per_period", "moment_rms_error", "moment_max_error",
                "moment_peak_ratio_first_half_period"):
        assert m[key] is None and key in m["not_measured"]
    assert "shorter than one period" in m["not_measured"]["period_error"]
    assert m["state"] == "ok" and m["complete"] is True
    assert main(["report", str(short_beam)]) == 0
    text = capsys.readouterr().out
    assert "rms" not in text and "%" not in text.split("known for")[0]  # no figure over part of a period
    assert "thin-plate" in text and "status: ok, complete" in text
    assert "period: not measured: the run lasts 0.2 ms, shorter than one period" in text
    assert "amplitude ratio: not measured: needs three zero crossings, a run of more than about 1.5 periods" in text
    assert main(["report", str(short_beam), "--json"]) == 0
    assert set(BEAM_KEYS) <= set(json.loads(capsys.readouterr().out))


def test_report_compares_the_period_error_with_the_measured_one(short_beam, tmp_path, capsys):
    theory = BeamTheory.from_case(json.loads(h5py.File(short_beam).attrs["case_data"]))
    as_measured = _synthetic_beam(short_beam, tmp_path / "a.h5", 0.1401, 1.3)  # delta, particles, H/dx 10: +14.01 %
    m = report(as_measured)
    assert m["period_error"] == pytest.approx(0.1401, abs=2e-4)
    assert m["expected_period_error"] == 0.1401 and m["expected_source"] == "docs/archive/BENCHMARKS.md §1.1"
    assert (ROOT / m["expected_source"].split()[0]) == BENCHMARKS
    assert m["period_error_as_expected"] is True and m["moment_rms_error"] is not None
    assert m["amplitude_ratio_per_period"] is None and "1.5 periods" in m["not_measured"]["amplitude_ratio_per_period"]
    assert m["theory_period_s"] == pytest.approx(theory.period)
    assert main(["report", str(as_measured)]) == 0
    text = capsys.readouterr().out
    assert "known for delta, particle clamp, H/dx = 10: +14.01 %" in text and ": as measured" in text
    off = report(_synthetic_beam(short_beam, tmp_path / "b.h5", 0.30, 2.0))
    assert off["period_error_as_expected"] is False
    assert off["amplitude_ratio_per_period"] == pytest.approx(1.0, abs=1e-3)  # undamped by construction
    unknown = report(_synthetic_beam(short_beam, tmp_path / "c.h5", 0.1, 1.3, h_over_dx=1.2))
    assert unknown["expected_period_error"] is None and unknown["period_error_as_expected"] is None
    assert "no reference measurement for this formulation" in unknown["not_measured"]["expected_period_error"]
    assert main(["report", str(tmp_path / "c.h5")]) == 0
    assert "no reference measurement for this formulation" in capsys.readouterr().out


def _benchmark_percentages():
    """Every signed percentage printed in the benchmarks notebook (U+2212 read as '-')."""
    text = BENCHMARKS.read_text().replace("\u2212", "-")
    return {float(v) for v in re.findall(r"([+-]\d+(?:\.\d+)?) ?%", text)}


def test_measured_period_errors_are_those_of_the_benchmarks_document():
    printed = _benchmark_percentages()
    for (variant, clamp), by_res in MEASURED_PERIOD_ERROR.items():
        for res, (value, where, note) in by_res.items():
            assert where.startswith("§")
            if value is not None:
                assert any(math.isclose(100 * value, p, abs_tol=1e-9) for p in printed), (variant, clamp, res, value)


@pytest.mark.parametrize("status,complete,state,line", [
    ("failed: non-finite state at step 100", False, "failed",
     "status: failed (non-finite state at step 100), incomplete"),
    ("interrupted (SIGTERM) at t = 0.001 s (step 10); checkpoint written", False, "interrupted", "status: interrupted"),
    ("running", False, "running", "status: running (or killed without a word), incomplete"),
])
def test_report_states_the_runs_status(short_beam, tmp_path, capsys, status, complete, state, line):
    f = _synthetic_beam(short_beam, tmp_path / "s.h5", 0.1401, 1.3, status=status, complete=complete)
    m = report(f)
    assert m["state"] == state and m["complete"] is complete
    assert main(["report", str(f)]) == 0
    assert line in capsys.readouterr().out


@pytest.fixture(scope="module")
def short_wedge(tmp_path_factory):
    out = tmp_path_factory.mktemp("wedge") / "wedge.h5"
    case = warpsph.load_case(ROOT / "cases" / "wedge.toml", {"time.end": 1e-4, "time.snapshot_interval": 5e-5,
                                                              "time.progress_interval": 1e9})
    warpsph.run(case, device="cpu", out=out, log=lambda m: None)
    return out


def test_report_of_a_wedge_run_is_its_summary_against_wagner(short_wedge, capsys):
    assert main(["report", str(short_wedge)]) == 0
    text = capsys.readouterr().out
    q = wagner_keel_pressure(1000.0, 30.0, 10.0)  # the case's water, speed and deadrise
    with h5py.File(short_wedge) as f:
        w = f["probes/midspan_deflection"][()]
    assert f"Wagner's {q / 1e6:.2f} MPa" not in text  # the windows were not reached: no ratio to it
    assert "keel pressure mean 0.2-0.8 ms: not measured: the window ends at 0.8 ms; the run reached 0.1 ms" in text
    assert "pressure at x = 0.45 m: not measured: the spray root reaches x = 0.45 m" in text
    assert f"mid-span deflection: max {w.max() * 1e3:.3f} mm" in text and "status: ok, complete" in text
    m = report(short_wedge)
    assert m["ref_wagner_keel_pressure"] == pytest.approx(q) and m["keel_mean_0.2_0.8ms"] is None
    assert m["deflection_max"] == pytest.approx(w.max())


def test_wedge_keel_pressure_means_need_the_whole_window(short_wedge, tmp_path, capsys):
    """The probe clock stretched tenfold (to 1 ms): the 0.2-0.8 ms window is covered, the 0.8-1.6 ms one
    only in part, which is no mean of that window."""
    long = tmp_path / "long.h5"
    shutil.copy(short_wedge, long)
    with h5py.File(long, "r+") as f:
        f["probes/time"][...] = 10 * f["probes/time"][()]
        t, pk = f["probes/time"][()], f["probes/keel_pressure"][()]
    m = report(long)
    window = (t >= 0.2e-3) & (t <= 0.8e-3)
    assert t[-1] == pytest.approx(1e-3) and m["keel_mean_0.2_0.8ms"] == pytest.approx(pk[window].mean())
    assert m["keel_mean_0.8_1.6ms"] is None and "the run reached 1 ms" in m["not_measured"]["keel_mean_0.8_1.6ms"]
    assert main(["report", str(long)]) == 0
    text = capsys.readouterr().out
    assert f"keel pressure mean 0.2-0.8 ms: {pk[window].mean() / 1e6:.2f} MPa" in text
    assert "keel pressure mean 0.8-1.6 ms: not measured" in text


def test_report_refuses_a_run_file_without_its_scenes_probes(short_beam, tmp_path, capsys):
    relabelled = tmp_path / "wedge.h5"
    shutil.copy(short_beam, relabelled)
    with h5py.File(relabelled, "r+") as f:
        data = json.loads(f.attrs["case_data"])
        data["case"]["scene"] = "wedge"
        f.attrs["case_data"] = json.dumps(data)
    assert main(["report", str(relabelled)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("warpsph: error: report:") and "without the probe(s) keel_pressure" in err


def test_report_of_a_rings_run_says_what_the_file_holds(tmp_path, capsys):
    out = tmp_path / "rings.h5"
    case = warpsph.load_case(ROOT / "cases" / "rings.toml", {"geometry.resolution": 3, "time.end": 1e-4,
                                                              "time.progress_interval": 1e9})
    warpsph.run(case, device="cpu", out=out, log=lambda m: None)
    assert main(["report", str(out)]) == 0
    text = capsys.readouterr().out
    with h5py.File(out) as f:
        names = [k for k in f["probes"] if k != "time"]
        n_snap, rows = len(f["snapshots"]), len(f["probes/time"])
        last = f["probes/left_ring_displacement"][-1]
    assert "reference: none" in text and f"probes: {rows} rows" in text and f"snapshots: {n_snap}" in text
    assert all(f"  {name} [" in text for name in names) and f"last {last:.4g}" in text


def test_report_piped_into_head_ends_without_a_traceback(short_beam):
    p = subprocess.Popen([sys.executable, "-m", "warpsph", "report", str(short_beam)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, cwd=ROOT)
    p.stdout.close()  # the reader goes away before the report is written, as `| head -1` does
    err = p.stderr.read().decode()
    assert p.wait() == 141, err
    assert "Traceback" not in err and "BrokenPipe" not in err and err == ""


# -- 6. stability ---------------------------------------------------------------------------------

def test_stability_prints_na_for_a_detector_that_did_not_run(short_beam, capsys):
    assert main(["stability", str(short_beam)]) == 0
    out = capsys.readouterr().out
    # 0.2 ms of a 7.3 ms oscillation: no half-period peak, so no amplitude ratio
    assert re.search(r"^n/a  amplitude_growth +\(0 half-period peak\(s\)", out, re.M)
    assert not re.search(r"^ok +amplitude_growth", out, re.M)
    assert out.rstrip().endswith("healthy (1 detector(s) n/a)")


# -- 7. sweep --dry-run -------------------------------------------------------------------------

def test_sweep_dry_run_counts_points_and_estimates_their_cost(tmp_path, capsys):
    spec = tmp_path / "sweep.toml"
    spec.write_text(f"""
[sweep]
case = "{BEAM.as_posix()}"
output = "{(tmp_path / 'sweep').as_posix()}"
[set]
"solver.formulation" = "paper"
"time.end" = 2e-4
"time.probe_interval" = 2e-5
"time.progress_interval" = 1e9
[grid]
"geometry.resolution" = [4, 6]
""")
    assert main(["sweep", str(spec), "--dry-run", "--set", "geometry.resolution=4"]) == 0
    capsys.readouterr()
    assert main(["sweep", str(spec), "--set", "geometry.resolution=4"]) == 0  # run one point
    capsys.readouterr()
    assert main(["sweep", str(spec), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("done ") and lines[1].startswith("todo ")
    # H/dx = 6: 468 particles (docs/archive/BENCHMARKS.md §1); steps = time.end / (cfl h / c_l), c_l of plane strain
    E, nu, rho, cfl, h = 200e9, 0.3, 7800.0, 0.3, 1.5 * 0.04 / 6
    c_l = math.sqrt(E * (1 - nu) / (rho * (1 + nu) * (1 - 2 * nu)))
    steps = int(re.search(r"468 particles x (\d+) steps", lines[1]).group(1))
    assert steps == pytest.approx(2e-4 / (cfl * h / c_l), rel=2e-3)
    assert lines[2].startswith("2 points: 1 done, 1 to run;")
    assert f"{468 * steps:.3g} particle-steps" in lines[2] and "an estimate" in lines[2]
    assert "ns per particle-step" in lines[2]
    row = json.loads((tmp_path / "sweep" / "results.jsonl").read_text())
    assert row["n_particles"] == 212  # the point that ran: H/dx = 4 (docs/archive/BENCHMARKS.md §1)
    for device in ("gpu", "cuda:99"):
        assert main(["sweep", str(spec), "--dry-run", "--device", device]) == 2
        assert "--device" in capsys.readouterr().err


# -- 8. plot and view ---------------------------------------------------------------------------

def test_plot_and_view_subcommands(short_beam, tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    from warpsph.analysis import view as view_module

    monkeypatch.setattr(view_module, "has_display", lambda: False)  # no window: the animation next to the file
    run = tmp_path / "run.h5"
    shutil.copy(short_beam, run)
    assert main(["plot", str(run)]) == 0
    png = tmp_path / "run_probes.png"
    assert capsys.readouterr().out.strip() == str(png) and png.read_bytes()[:4] == b"\x89PNG"
    assert main(["plot", str(run), "--out", str(tmp_path / "p.png")]) == 0 and (tmp_path / "p.png").is_file()
    gif = tmp_path / "a.gif"
    capsys.readouterr()
    assert main(["view", str(run), "--field", "|U|", "--out", str(gif)]) == 0
    assert capsys.readouterr().out.strip() == str(gif) and gif.read_bytes()[:3] == b"GIF"
    assert main(["view", str(run), "--field", "|U|", "--solid"]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "run_U.gif")  # the field names the default file
    text = tmp_path / "notes.h5"
    text.write_text("not a run")
    for cmd in (["plot", str(text)], ["view", str(text), "--out", str(tmp_path / "b.gif")],
                ["plot", str(tmp_path / "no.h5")]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert err.startswith("warpsph: error:") and "Traceback" not in err
