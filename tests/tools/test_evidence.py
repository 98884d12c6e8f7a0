"""Evidence tooling: stability detectors, resumable sweeps, charts, off-screen renderings."""

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpsph
import warpsph.cli
from warpsph.analysis import stability as st
from warpsph.references.beam_theory import BeamTheory
from warpsph.schema import CaseError
from warpsph.scenes import build_scene
from warpsph.analysis.sweep import load_spec, read_table, run_sweep

ROOT = Path(__file__).resolve().parents[2]
BEAM = ROOT / "cases" / "beam.toml"
DX = 0.004
H = 1.5 * DX


def beam_lattice(nx=40, ny=6, dx=DX):
    X, Y = np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5 - ny / 2) * dx, indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], axis=1)


def bending_stress(x):
    """sigma_xx of a bent cantilever: linear in y, decaying along x (smooth)."""
    return -2e7 * x[:, 1] / 0.012 * (1 - x[:, 0] / 0.2)


def write_run(path, snapshots, t, ke, tip=None, moment=None, scheme="delta", parameters=None):
    """A run file in the layout of warpsph.output (only what the tools read)."""
    with h5py.File(path, "w") as f:
        f.attrs.update({"scheme": scheme, "status": "ok", "info.dx": DX, "info.h": H,
                        "case_data": json.dumps({"time": {"end": float(t[-1])}})})
        g = f.create_group("probes")
        g["time"] = t
        g["kinetic_energy"] = ke
        if tip is not None:
            g["tip_deflection"] = tip
        if moment is not None:
            g["root_moment"] = moment
            g["root_moment"].attrs["position"] = (DX / 2, 0.0)
        s = f.create_group("snapshots")
        for k, (time, x, sxx) in enumerate(snapshots):
            n = len(x)
            stress = np.zeros((n, 3, 3), np.float32)
            stress[:, 0, 0] = sxx
            stress[:, 1, 1] = -0.3 * sxx
            gg = s.create_group(str(k))
            gg.attrs["time"] = time
            gg["x"], gg["v"] = x, np.full((n, 2), 0.1)
            gg["rho"], gg["p"], gg["stress"] = np.full(n, 7800.0), -sxx / 3, stress


# -- detectors: a healthy input passes, a deliberately broken one fails ---------------

def test_clumping_flags_two_particles_on_top_of_each_other():
    x = beam_lattice()
    assert not st.clumping(x, DX).failed
    bad = x.copy()
    bad[7] = bad[8] + [0.05 * DX, 0.0]
    found = st.clumping(bad, DX, time=1e-3)
    assert found.failed and found.value == pytest.approx(0.05, rel=1e-3) and found.time == 1e-3


def test_clumping_counts_the_close_pairs_in_tension_along_the_pair():
    x = beam_lattice()
    bad = x.copy()
    bad[7] = bad[8] + [0.2 * DX, 0.2 * DX]  # one close pair along the diagonal
    n = np.array([1.0, 1.0]) / np.sqrt(2.0)
    sigma = np.zeros((len(x), 3, 3))
    def count(s2):
        sigma[:, :2, :2] = s2
        return st.clumping(bad, DX, stress=sigma).detail
    assert count(np.diag([1e6, 1e6])).endswith("2 particles closer than 0.5 dx, 2 of them in tension along the pair"
                                               " (of all nearest pairs 100 %)")
    assert count(np.diag([-1e6, -1e6])).endswith(", 0 of them in tension along the pair (of all nearest pairs 0 %)")
    # tension across the pair, compression along it: n . sigma . n = -1e6 < 0
    shear = 1e6 * (np.eye(2) - 2.0 * np.outer(n, n))
    assert ", 0 of them in tension along the pair" in count(shear)
    assert ", 2 of them in tension along the pair" in count(-shear)
    # only the pair's own stresses count, their mean: one particle at +3, the other at -1
    sigma[:] = 0.0
    sigma[7, :2, :2], sigma[8, :2, :2] = np.diag([3e6, 3e6]), np.diag([-1e6, -1e6])
    assert ", 2 of them in tension along the pair" in st.clumping(bad, DX, stress=sigma).detail
    sigma[7, :2, :2] = np.diag([0.5e6, 0.5e6])
    assert ", 0 of them in tension along the pair" in st.clumping(bad, DX, stress=sigma).detail
    # the share of all nearest pairs, against a brute-force count: tension in x, compression in y, so a
    # pair is in tension where it lies closer to x than to y
    sigma[:, :2, :2] = np.diag([1e6, -2e6])
    d = np.linalg.norm(bad[:, None] - bad[None], axis=2)
    np.fill_diagonal(d, np.inf)
    e = bad[d.argmin(axis=1)] - bad
    share = 100.0 * np.mean(e[:, 0] ** 2 * 1e6 - e[:, 1] ** 2 * 2e6 > 0)
    assert 0 < share < 100
    assert st.clumping(bad, DX, stress=sigma).detail.endswith(f"(of all nearest pairs {share:.0f} %)")


def _brute_distances(x):
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    np.fill_diagonal(d, np.inf)
    return d


def _point_sets():
    rng = np.random.default_rng(3)
    cluster = 1e-3 * rng.random((250, 2))  # a dense cluster, a sparse cloud, far outliers and a lone pair
    sets = {"uniform": rng.random((300, 2)),
            "clustered": np.concatenate([cluster, rng.random((40, 2)), [[50.0, -20.0], [50.0, -20.5], [-30.0, 7.0]]]),
            "lattice": 0.01 * np.stack(np.meshgrid(np.arange(12), np.arange(9)), -1).reshape(-1, 2),  # ties
            "line": np.stack([np.linspace(0, 1, 50) ** 2, np.zeros(50)], 1)}
    sets["coincident"] = np.concatenate([sets["uniform"][:30], sets["uniform"][:5]])
    return sets


@pytest.mark.parametrize("name", ["uniform", "clustered", "lattice", "line", "coincident"])
def test_nearest_neighbours_equal_brute_force(name):
    x = _point_sets()[name]
    dist, index = st.nearest_neighbours(x)
    d = _brute_distances(x)
    np.testing.assert_allclose(dist, d.min(axis=1), rtol=1e-12, atol=0)
    assert np.array_equal(d[np.arange(len(x)), index], d.min(axis=1))  # a nearest one, whichever of a tie
    if name != "coincident":  # distinct distances but for ties: the lowest index of a tie, as argmin gives
        assert np.array_equal(index, d.argmin(axis=1))
    lone_d, lone_i = st.nearest_neighbours(x[:1])
    assert lone_d[0] == np.inf and lone_i[0] == -1


@pytest.mark.parametrize("name", ["uniform", "clustered", "lattice", "coincident"])
@pytest.mark.parametrize("radius", [0.02, 0.15])
def test_neighbour_pairs_equal_brute_force(name, radius):
    x = _point_sets()[name]
    I, J, offset = st.neighbour_pairs(x, radius)
    d = _brute_distances(x)
    want = set(zip(*np.nonzero(d < radius)))
    got = list(zip(I.tolist(), J.tolist()))
    assert len(got) == len(set(got)) and set(got) == want
    np.testing.assert_array_equal(offset, x[J] - x[I])


def test_non_finite_gives_first_bad_time():
    t = np.linspace(0, 1e-3, 11)
    v = np.ones((11, 3))
    assert not st.non_finite(t, v).failed
    v[6, 1] = np.nan
    v[8, 0] = np.inf
    found = st.non_finite(t, v)
    assert found.failed and found.time == pytest.approx(t[6]) and found.value == 2


def test_energy_growth_flags_exponential_growth_only():
    t = np.linspace(0, 0.01, 1001)
    healthy = 2.0 * np.cos(860 * t) ** 2 * np.exp(-t / 0.05)  # KE of a damped oscillation
    assert not st.energy_growth(t, healthy).failed
    grows = healthy * np.exp(t / 1e-3)
    found = st.energy_growth(t, grows)
    assert found.failed and found.value > 100
    assert 0 < found.time < 2e-3  # crosses 1.2 x the initial energy early
    assert not st.energy_growth(t, np.zeros_like(t)).failed  # no reference: not applicable


def test_edge_noise_passes_smooth_bending_and_flags_edge_zigzag():
    x = beam_lattice()
    sxx = bending_stress(x)
    smooth = st.edge_noise(x, sxx, DX, H)
    assert not smooth.failed and smooth.value < 0.01  # only the small xy term is not fitted
    zig = sxx.copy()
    edge = np.abs(x[:, 1]) > 0.008  # the two outer rows
    column = np.round(x[:, 0] / DX - 0.5)
    zig[edge] += 0.2 * np.abs(sxx).max() * (-1.0) ** column[edge]  # particle-to-particle zigzag
    found = st.edge_noise(x, zig, DX, H, time=2e-3)
    assert found.failed and found.time == 2e-3


def test_amplitude_ratio_flags_growing_oscillation():
    th = BeamTheory(200e9, 0.3, 7800.0, 0.5, 0.04, 3.75, -65e-6)
    t = np.linspace(0, 5 * th.period, 5001)
    y = np.sin(th.omega * t)
    damped = st.amplitude_ratio(t, y * np.exp(-t / 0.05))
    assert not damped.failed and damped.value == pytest.approx(math.exp(-th.period / 0.05), rel=1e-2)
    assert st.amplitude_ratio(t, y * np.exp(t / 0.05)).failed


def test_assess_file_passes_healthy_and_fails_broken_run(tmp_path):
    x = beam_lattice()
    t = np.linspace(0, 4e-3, 401)
    ke = 2.0 * np.cos(860 * t) ** 2
    good = tmp_path / "good.h5"
    write_run(good, [(0.0, x, bending_stress(x)), (4e-3, x + 1e-5, bending_stress(x))], t, ke)
    a = st.assess_file(good)
    assert a.healthy and a.failure_time is None

    clumped = x.copy()
    clumped[100] = clumped[101] + [1e-4, 0.0]
    ke_bad = ke.copy()
    ke_bad[300:] = np.nan
    bad = tmp_path / "bad.h5"
    write_run(bad, [(0.0, x, bending_stress(x)), (2e-3, clumped, bending_stress(x))], t, ke_bad)
    a = st.assess_file(bad)
    assert not a.healthy
    assert {"non_finite", "energy_growth", "clumping"} <= set(a.failed_detectors)
    assert a.failure_time == pytest.approx(2e-3)  # the clumped snapshot comes before the NaNs (3 ms)


def _short_run(tmp_path, scheme, end):
    case = warpsph.load_case(BEAM, {"geometry.resolution": 6, "solver.formulation": "paper", "solver.scheme": scheme,
                                    "time.end": end,
                                    "time.snapshot_interval": end / 4, "time.progress_interval": 1e9,
                                    "time.probe_interval": 2e-5})
    out = tmp_path / f"{scheme}.h5"
    warpsph.run(case, device="cpu", out=out, log=lambda m: None)
    return st.assess_file(out)


def test_plain_sph_beam_is_detected_as_failing(tmp_path):
    """Unstabilised SPH at H/dx = 6: the kinetic energy grows past 1.2 x its initial value at
    t = 2.45 ms (docs/results.md, 'Unstabilised SPH and the free edge'); delta-SPH over the same time passes."""
    plain = _short_run(tmp_path, "plain", 0.003)
    assert not plain.healthy and "energy_growth" in plain.failed_detectors
    assert 2e-3 < plain.failure_time < 3e-3
    assert _short_run(tmp_path, "delta", 0.003).healthy


# -- rings scene -------------------------------------------------------------------------

def test_rings_scene_geometry_and_short_run(tmp_path):
    case = warpsph.load_case(ROOT / "cases" / "rings.toml", {"geometry.resolution": 3, "time.end": 1e-4,
                                                              "time.progress_interval": 1e9})
    scene = build_scene(case, "cpu")
    m = scene.model
    ri, ro, rho = 0.03, 0.04, case["material.density"]
    assert m.mass_host.sum() == pytest.approx(2 * rho * math.pi * (ro**2 - ri**2), rel=1e-9)
    x = m.x0.numpy()
    assert st.min_pair_distance(x) / m.dx > 0.5  # the initial layout is not "clumped"
    left = x[:, 0] < 0
    assert x[left, 0].max() < -0.001 + 1e-9 and np.allclose(scene.velocity[left, 0], case["initial.speed"])
    assert np.allclose(scene.velocity[~left, 0], -case["initial.speed"])
    assert m.material_list[0].c0 == pytest.approx(852.0, rel=2e-3)  # GMS 2001: c0 = 852 m/s
    assert m.material_list[0].shear == pytest.approx(0.22 * rho * 852.0**2, rel=5e-3)  # G = 0.22 rho c0^2
    out = tmp_path / "rings.h5"
    res = warpsph.run(case, device="cpu", out=out, log=lambda msg: None)
    assert res.status == "ok" and st.assess_file(out).healthy


def test_rings_bulge_stays_inside_the_scene_bounds(tmp_path):
    """Through the impact the rings flatten and bulge in y past their outer radius; the scene's bounds
    (the guard's domain) must hold them: a run to 0.8 ms ends ok, with particles beyond the rings' initial
    height plus the guard's margin (0.061 m against 0.055 m; a box of the rings' own height stopped every
    run at 0.54-0.74 ms as "particles outside the domain"). Without the artificial stress, which the case sets
    and which holds the rings together (they bulge to 0.050 m with it)."""
    from warpsph.runtime.guard import MARGIN_CELLS
    from warpsph.physics.smoothing import SUPPORT

    case = warpsph.load_case(ROOT / "cases" / "rings.toml", {"time.end": 8e-4, "time.snapshot_interval": 4e-4,
                                                              "time.progress_interval": 1e9,
                                                              "solver.artificial_stress": 0.0})  # the case's dx = 1 mm
    out = tmp_path / "rings.h5"
    res = warpsph.run(case, device="cpu", out=out, log=lambda msg: None)
    assert res.status == "ok", res.status
    scene = build_scene(case, "cpu")
    old_top = case["geometry.outer_radius"] + (3 + MARGIN_CELLS) * SUPPORT * scene.model.h  # the guard's cell: 2h
    with h5py.File(out) as f:
        y = max(np.abs(f["snapshots"][k]["x"][:, 1]).max() for k in f["snapshots"])
    assert y > old_top


# -- sweeps --------------------------------------------------------------------------------

def _spec(tmp_path, resolutions):
    spec = tmp_path / "sweep.toml"
    spec.write_text(f"""
[sweep]
case = "{BEAM.as_posix()}"
output = "{(tmp_path / 'sweep').as_posix()}"
[set]
"time.end" = 2e-4
"time.probe_interval" = 2e-5
"time.progress_interval" = 1e9
[grid]
"solver.scheme,solver.muscl" = [["delta", "none"], ["riemann_p", "pu"]]
"geometry.resolution" = {resolutions}
""")
    return load_spec(spec)


def test_sweep_resumes_without_recomputing(tmp_path):
    calls = []

    def counting(case, **kw):
        calls.append(case["solver.scheme"])
        return warpsph.run(case, **kw)

    quiet = lambda m: None  # noqa: E731
    rows = run_sweep(_spec(tmp_path, [4]), runner=counting, log=quiet)
    assert len(calls) == 2 and len(rows) == 2
    table = tmp_path / "sweep" / "results.jsonl"
    files = sorted((tmp_path / "sweep" / "runs").glob("*.h5"))
    mtimes = [f.stat().st_mtime_ns for f in files]
    before = table.read_text()
    r = rows[0]
    assert r["status"] == "ok" and r["device"] == "cpu" and r["device_name"]
    assert {"wall_time_s", "ns_per_particle_step", "steps_per_s", "n_steps"} <= set(r)
    assert "moment_rms_error" in r["metrics"] and "healthy" in r["stability"]
    assert r["parameters"]["solver.alpha"] == 0.5 and json.loads(r["key"])["geometry.resolution"] == 4

    calls.clear()
    run_sweep(_spec(tmp_path, [4]), runner=counting, log=quiet)
    assert calls == [] and table.read_text() == before
    assert [f.stat().st_mtime_ns for f in files] == mtimes

    run_sweep(_spec(tmp_path, [4, 6]), runner=counting, log=quiet)  # a grown grid runs only the new points
    assert sorted(calls) == ["delta", "riemann_p"] and len(read_table(table)) == 4


def test_sweep_retries_tool_errors_but_keeps_results(tmp_path):
    def broken(case, **kw):
        raise MemoryError("out of memory")

    spec = _spec(tmp_path, [4])
    rows = run_sweep(spec, runner=broken, log=lambda m: None)
    assert all(r["status"].startswith("error: MemoryError") for r in rows)
    calls = []
    rows = run_sweep(spec, runner=lambda case, **kw: calls.append(1) or warpsph.run(case, **kw), log=lambda m: None)
    assert len(calls) == 2 and all(r["status"] == "ok" for r in rows)


def test_sweep_retries_refused_points_once_their_cause_is_fixed(tmp_path, capsys):
    """A point the case checks refuse is recorded as invalid; after the base case is fixed a rerun runs it
    (the key, the overrides, is the same), and the dry run lists it as still to do."""
    base = tmp_path / "base.toml"
    text = BEAM.read_text()  # its initial velocity is the built-in first_mode: no hooks file to carry along
    base.write_text(text.replace("alpha = 0.5", "alpha = -1.0"))
    spec = _spec(tmp_path, [4])
    spec["case"] = base
    rows = run_sweep(spec, log=lambda m: None)
    assert len(rows) == 2 and all(r["status"].startswith("invalid: ") and "alpha" in r["status"] for r in rows)
    base.write_text(text)
    assert warpsph.cli.main(["sweep", str(tmp_path / "sweep.toml"), "--dry-run"]) == 0
    listed = capsys.readouterr().out.splitlines()  # one line a point, then the count and the cost
    assert len(listed) == 3 and all(line.startswith("todo ") for line in listed[:2])
    assert listed[2].startswith("2 points: 0 done, 2 to run")
    rows = run_sweep(spec, log=lambda m: None)
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows)


def test_sweep_refuses_a_bad_device_or_a_missing_case_before_any_point(tmp_path, capsys):
    spec = _spec(tmp_path, [4])
    for device in ("gpu", "cuda:99"):
        assert warpsph.cli.main(["sweep", str(tmp_path / "sweep.toml"), "--device", device]) == 2
        assert "--device" in capsys.readouterr().err
    assert not (tmp_path / "sweep" / "results.jsonl").exists()
    text = (tmp_path / "sweep.toml").read_text().replace(BEAM.as_posix(), "no_such_case.toml")
    (tmp_path / "sweep.toml").write_text(text)
    with pytest.raises(CaseError, match="case file not found"):
        load_spec(tmp_path / "sweep.toml")
    assert spec["case"] == BEAM.resolve()


# -- charts and renderings -----------------------------------------------------------------

def _chart_table(tmp_path):
    th = BeamTheory(200e9, 0.3, 7800.0, 0.5, 0.04, 3.75, -65e-6)
    t = np.linspace(0, 0.01, 201)
    x = beam_lattice()
    (tmp_path / "runs").mkdir()
    rows = []
    base = {"time.end": 0.01, "solver.alpha": 0.5, "solver.delta": 0.1, "solver.cfl": 0.3, "material.youngs_modulus": 200e9,
            "material.poisson_ratio": 0.3, "material.density": 7800.0, "geometry.length": 0.5,
            "geometry.thickness": 0.04, "initial.k": 3.75, "initial.xi": -65e-6}
    points = [("delta", "none", r, 0.5, 0.1, 0.3) for r in (6, 10)] + [("riemann_p", "pu", r, 0.5, 0.1, 0.3) for r in (6, 10)]
    points += [("delta", "none", 10, a, 0.1, 0.3) for a in (0.1, 1.0)] + [("delta", "none", 10, 0.5, d, 0.3) for d in (0.0,)]
    points += [("plain", "none", 6, 0.5, 0.1, 0.9)]
    for k, (s, mu, res, a, d, cfl) in enumerate(points):
        name = f"runs/{k}.h5"
        write_run(tmp_path / name, [(0.0, x, bending_stress(x))], t, np.ones_like(t),
                  moment=th.moment(0.0, t * (1 - 0.1 * k / len(points))))
        healthy = s != "plain"
        rows.append({"key": str(k), "file": name, "status": "ok", "device": "cpu", "device_name": "test cpu",
                     "wall_time_s": res**2 * (1 + k), "ns_per_particle_step": 2000.0,
                     "parameters": {**base, "solver.scheme": s, "solver.muscl": mu, "geometry.resolution": res,
                                    "solver.alpha": a, "solver.delta": d, "solver.cfl": cfl},
                     "metrics": {"period_error": 2.0 / res + 0.01 * k, "moment_rms_error": 4.0 / res, "theory_period_s": 0.0073},
                     "stability": {"healthy": healthy, "failure_time_s": None if healthy else 2.5e-3}})
    table = tmp_path / "results.jsonl"
    table.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return table


def test_charts_from_a_tiny_table(tmp_path):
    pytest.importorskip("matplotlib")
    from warpsph.analysis.charts import chart_tables, pareto_front, summary_table

    assert pareto_front([(1, 5), (2, 6), (3, 1), (4, 2)]) == [(1, 5), (3, 1)]
    table = _chart_table(tmp_path)
    written = chart_tables([table], tmp_path / "fig")
    names = {p.name for p in written}
    prefix = tmp_path.name + "_"
    for expected in ("accuracy_cost_cpu", "moment_alpha_r10", "moment_delta_r10", "moment_schemes_r10", "stability_map"):
        assert prefix + expected + ".png" in names
    for p in written:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000
    assert "riemann_p+pu" in summary_table([table])


def test_accuracy_cost_chart_from_a_beam_accuracy_table(tmp_path):
    """validation/beam/accuracy.py rows (report metrics at top level, no run files, no device name in
    the older tables) give the accuracy-against-cost chart, named after the GPU model."""
    pytest.importorskip("matplotlib")
    from warpsph.schema import CaseError
    from warpsph.analysis.charts import chart_tables, load_rows

    rows = []
    for k, v in enumerate(("delta", "riemann_p", "delta:quadratic,consistent")):
        for res in (10, 20):
            r = {"variant": v, "resolution": res, "end": 0.0095, "status": "ok", "device": "cuda:0",
                 "wall_time_s": 10.0 * res / 10 * (1 + k), "ns_per_particle_step": 250.0, "theory_period_s": 0.0073,
                 "moment_rms_error": 0.4 / res * 10 / (1 + k)}
            if v != "riemann_p":
                r["period_error"] = 0.14 * 10 / res / (1 + 2 * k)
            rows.append(r)
    rows.append({**rows[0], "wall_time_s": 99.0})  # a rerun point: its last row counts
    table = tmp_path / "beam_accuracy_h100.jsonl"
    table.write_text("".join(json.dumps(r) + "\n" for r in rows))
    loaded = load_rows(table)
    assert len(loaded) == 6 and max(r["wall_time_s"] for r in loaded) == 99.0
    assert {r["parameters"]["solver.gradient"] for r in loaded} == {"linear", "quadratic"}
    written = chart_tables([table], tmp_path / "fig", prefix="beam_", device_name="NVIDIA H100 80GB HBM3")
    assert [p.name for p in written] == ["beam_accuracy_cost_h100.png"]
    assert written[0].stat().st_size > 5000
    assert [p.name for p in chart_tables([table], tmp_path / "fig2")] == ["beam_accuracy_h100_accuracy_cost_cuda0.png"]
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps({"resolution": 10}) + "\n")
    with pytest.raises(CaseError, match="neither a sweep row"):
        load_rows(bad)


@pytest.mark.parametrize("backend", ["matplotlib", "pyvista"])
def test_render_writes_png_from_a_tiny_file(tmp_path, backend):
    pytest.importorskip(backend)
    from warpsph.analysis.render import render

    x = beam_lattice()
    t = np.linspace(0, 1e-3, 11)
    files = []
    for k in range(2):
        files.append(tmp_path / f"run{k}.h5")
        write_run(files[-1], [(0.0, x, 0 * x[:, 0]), (1e-3, x, bending_stress(x) * (1 + k))], t, np.ones_like(t),
                  scheme=f"scheme{k}")
    for field in ("sigma_xx", "S_yy", "|U|"):
        out = tmp_path / f"{backend}_{field.strip('|')}.png"
        assert render(files[0], field, 9e-4, out, backend=backend) == backend
        assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 1000
    panel = tmp_path / f"{backend}_panel.png"
    assert render(files, "sigma_xx", 1e-3, panel, backend=backend) == backend
    assert panel.stat().st_size > 1000


def test_cli_stability_exit_codes_and_sweep_dry_run(tmp_path, capsys):
    from warpsph.cli import main

    empty = tmp_path / "empty.jsonl"
    empty.write_text(json.dumps({"key": "x", "status": "ok", "parameters": {}, "metrics": {}}) + "\n")
    assert main(["chart", str(empty), "--out", str(tmp_path / "fig")]) == 2  # no chart drawn is an error, said
    assert "nothing to draw" in capsys.readouterr().err

    x = beam_lattice()
    t = np.linspace(0, 1e-3, 11)
    good, bad = tmp_path / "good.h5", tmp_path / "bad.h5"
    write_run(good, [(0.0, x, bending_stress(x))], t, np.ones_like(t))
    write_run(bad, [(0.0, x, bending_stress(x))], t, np.exp(t / 1e-4))
    assert main(["stability", str(good)]) == 0 and "healthy" in capsys.readouterr().out
    assert main(["stability", str(bad)]) == 4 and "FAIL energy_growth" in capsys.readouterr().out
    assert main(["stability", str(tmp_path / "none.h5")]) == 2
    capsys.readouterr()
    assert main(["stability", str(good), "--json"]) == 0
    text = capsys.readouterr().out
    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    assert json.loads(text, parse_constant=refuse)["healthy"] is True
    from warpsph.analysis.report import to_json

    assert json.loads(to_json({"a": float("nan"), "b": [np.float32("inf"), 1.5]}), parse_constant=refuse) == \
        {"a": None, "b": [None, 1.5]}
    _spec(tmp_path, [4, 6])
    assert main(["sweep", str(tmp_path / "sweep.toml"), "--dry-run", "--set", "geometry.resolution=4"]) == 0
    assert capsys.readouterr().out.count("todo ") == 2  # the pinned axis collapses to one value
