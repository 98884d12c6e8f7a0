"""Reliability: bad cases are refused with clear messages, the guard stops a diverging run,
checkpoints survive SIGTERM and SIGKILL and resume bit for bit on the CPU, and the VTK export
carries the HDF5 values."""

import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpsph
from warpsph.runtime import checkpoint as ckpt
from warpsph.runtime.output import snapshot_groups
from warpsph.schema import CaseError
from warpsph.cli import main

ROOT = Path(__file__).resolve().parents[2]
BEAM = str(ROOT / "cases" / "beam.toml")

# A coarse beam (212 particles, ~4000 steps) with frequent outputs, shared by the restart tests.
# the paper's formulation: the runs' step counts and the CFL change the resume test refuses are its own
COARSE = ["--set", "solver.formulation=paper", "--set", "geometry.resolution=4", "--set", "time.end=0.003",
          "--set", "time.snapshot_interval=5e-4", "--set", "time.checkpoint_interval=1e-4"]


def _errors_only(err: str):
    """stderr holds only our error lines (and Warp's native no-driver warning on GPU-less hosts)."""
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("Warp CUDA warning")]
    return lines and all(ln.startswith("warpsph: error:") for ln in lines)


# -- 1. case validation ------------------------------------------------------------------------

BAD_OVERRIDES = [
    (["time.end=-1"], "time.end"),
    (["time.end=soon"], "time.end must be a number"),
    (["time.dt=1e-5"], "exceeds the acoustic limit"),
    (["time.dt=2e-7", "time.probe_interval=3e-7"], "half of time.probe_interval"),
    (["time.probe_interval=0"], "time.probe_interval"),
    (["time.snapshot_interval=1e-6"], "time.snapshot_interval"),
    (["time.checkpoint_interval=-1"], "time.checkpoint_interval"),
    (["solver.h_over_dx=0.5"], "solver.h_over_dx"),
    (["solver.h_over_dx=3.5"], "solver.h_over_dx"),
    (["solver.cfl=0"], "solver.cfl"),
    (["solver.alpha=2"], "solver.alpha"),
    (["solver.delta=-0.1"], "solver.delta"),
    (["solver.sheme=delta"], "did you mean 'scheme'"),
    (["run.max_energy_growth=0.5"], "run.max_energy_growth"),
    (["run.max_energy_grwth=10"], "did you mean 'max_energy_growth'"),
    (["runn.max_energy_growth=10"], "did you mean 'run'"),
    (["material.density=true"], "material.density must be a number"),
    (["material.youngs_modulus=200GPa"], "material.youngs_modulus must be a number"),
    (["material.youngs_modulus=2e14"], "material.youngs_modulus"),
    (["geometry.thickness=0"], "geometry.thickness"),
    (["geometry.resolution=0"], "geometry.resolution"),
    (["geometry.clamp=welded"], "geometry.clamp"),
    (["geometry.clamp=ghosts", "geometry.clamp_layers=3"], "geometry.clamp_layers"),
    (["initial.velocity=no_such_function"], "initial.velocity"),
    (["case.hooks=missing.py"], "case.hooks"),
    (["case.name=a/b"], "case.name"),
    (["case.scene=bem"], "did you mean 'beam'"),
    (["case.hooks=../README.md"], "README.md is not a Python file"),
    (["solver.cfl"], "expected section.key=value"),
    (["solver.integrator=rk4"], "solver.integrator = 'rk4': must be one of midpoint, extrapolated, leapfrog"),
    (["solver.formulation=paper", "solver.integrator=leapfrog"], "'leapfrog' takes solver.momentum = 'consistent'"),
    (["solver.cfl=0.4"], "above 0.35, the measured stability limit with solver.gradient = 'quadratic' and "
                         "solver.integrator = 'leapfrog'"),
    (["solver.integrator=extrapolated", "solver.midpoint_gradients=step_start"], "needs solver.integrator = 'midpoint'"),
    (["solver.midpoint_gradients=previous_step"], "'previous_step' needs solver.integrator = 'extrapolated'"),
    (["solver.integrator=extrapolated", "solver.midpoint_gradients=previous_step", "solver.gradient=quadratic",
      "solver.cfl=0.1"], "'previous_step' takes solver.gradient = 'linear'"),
    (["solver.integrator=extrapolated", "solver.gradient=quadratic", "solver.cfl=0.2"],
     "stability limit with solver.gradient = 'quadratic' and solver.integrator = 'extrapolated'"),
    (["solver.integrator=midpoint", "solver.gradient=quadratic", "solver.cfl=0.25"], "is above 0.2, the measured stability limit with solver.gradient"),
]


@pytest.mark.parametrize("sets,needle", BAD_OVERRIDES, ids=[s[0] for s, _ in BAD_OVERRIDES])
def test_bad_override_is_refused(sets, needle, capsys, tmp_path):
    args = [a for s in sets for a in ("--set", s)]
    rc = main(["run", BEAM, "--out", str(tmp_path / "x.h5"), *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err
    assert "Traceback" not in err
    assert _errors_only(err)
    assert not (tmp_path / "x.h5").exists()


def test_a_malformed_set_item_does_not_hide_the_others(capsys, tmp_path):
    assert main(["run", BEAM, "--out", str(tmp_path / "x.h5"), "--set", "foo", "--set", "solver.alpha=3"]) == 2
    err = capsys.readouterr().err
    assert "--set foo: expected section.key=value" in err and "solver.alpha" in err and _errors_only(err)


def test_an_unknown_scene_is_the_one_error(capsys, tmp_path):
    """The beam's sections are not reported as unknown because the scene name is misspelt."""
    assert main(["run", BEAM, "--out", str(tmp_path / "x.h5"), "--set", "case.scene=bem"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown scene 'bem'" in err[0]


def test_fixed_dt_beyond_the_cfl_is_accepted_when_asked():
    """A stability study (validation/stability/cfl_limit.py, cases/sweeps/beam_cfl.toml) asks for fixed steps
    above solver.cfl h / c_l: ``time.dt_beyond_cfl`` accepts them; the probe interval rule stays."""
    case = warpsph.load_case(BEAM, {"time.dt": 1e-5, "time.probe_interval": 4e-5, "time.dt_beyond_cfl": True})
    assert case["time.dt"] == 1e-5
    with pytest.raises(CaseError, match="half of time.probe_interval"):
        warpsph.load_case(BEAM, {"time.dt": 1e-5, "time.probe_interval": 1e-5, "time.dt_beyond_cfl": True})


BEAM_TEXT = Path(BEAM).read_text()
BAD_FILES = [
    ("malformed", "[case\nscene = 'beam'", "malformed TOML"),
    ("no_material", BEAM_TEXT.replace("[material]", "[materials]"), "section [material] is missing"),
    ("no_time", BEAM_TEXT.replace("[time]\nend", "[tyme]\nend"), "section [time] is missing"),
    ("section_is_value", "run = 3\n" + BEAM_TEXT, "[run] must be a table"),
    ("string_resolution", BEAM_TEXT.replace("resolution = 10", 'resolution = "10"'), "geometry.resolution"),
    ("empty", "", "case.scene is missing"),
    ("table_as_key", BEAM_TEXT + "\n[solver.cfl_table]\nx = 1\n", "solver.cfl_table"),
]


@pytest.mark.parametrize("name,text,needle", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_case_file_is_refused(name, text, needle, capsys, tmp_path):
    case = tmp_path / f"{name}.toml"
    case.write_text(text)
    shutil.copy(ROOT / "cases" / "beam_hooks.py", tmp_path)
    rc = main(["run", str(case), "--out", str(tmp_path / "x.h5")])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err
    assert "Traceback" not in err and _errors_only(err)


@pytest.mark.parametrize("device", ["gpu", "cuda:7", "cuda:x", "CPU"])
def test_bad_device_is_refused(device, capsys, tmp_path):
    rc = main(["run", BEAM, "--device", device, "--out", str(tmp_path / "x.h5")])
    err = capsys.readouterr().err
    assert rc == 2
    assert f"--device {device}" in err or f"--device {device!r}" in err
    assert "Traceback" not in err and _errors_only(err)


def test_case_and_device_problems_are_listed_together(capsys, tmp_path):
    rc = main(["run", BEAM, "--device", "gpu", "--set", "solver.alpha=3", "--set", "time.end=-1",
               "--set", "geometry.lenght=1", "--out", str(tmp_path / "x.h5")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    for needle in ("solver.alpha", "time.end", "did you mean 'length'", "--device 'gpu'"):
        assert sum(needle in ln for ln in lines) == 1, needle


# -- 2. run guard --------------------------------------------------------------------------------

def test_guard_names_field_particles_and_step():
    import warp as wp

    from helpers import block_model, lattice
    from warpsph.runtime.guard import Guard

    x = lattice(6, 4, 0.01)
    model = block_model(x, 0.01, "cpu")
    guard = Guard(model, (x.min(axis=0), x.max(axis=0)), 0.03, max_energy_growth=100.0)
    state = model.state(v=np.full((len(x), 2), 0.1))
    guard.scan(state, 0, 0.0)
    assert guard.check() is None
    v = state.v.numpy()
    v[3] = np.nan
    state.v.assign(v)
    xs = state.x.numpy()
    xs[5] = (10.0, 0.0)
    state.x.assign(xs)
    guard.scan(state, 7, 1.5e-3)
    guard.scan(state, 9, 2.0e-3)
    msg = guard.check()
    assert "non-finite velocity v at step 7 (t = 0.0015 s): 1 particle(s), indices 3" in msg
    assert "outside the domain" in msg and "indices 5" in msg
    assert "rho" not in msg and "stress" not in msg
    wp.synchronize()


def test_guard_energy_growth():
    from helpers import block_model, lattice
    from warpsph.runtime.guard import REFERENCE_SAMPLES, Guard

    x = lattice(4, 4, 0.01)
    model = block_model(x, 0.01, "cpu")
    guard = Guard(model, (x.min(axis=0), x.max(axis=0)), 0.03, max_energy_growth=100.0)
    state = model.state(v=np.full((len(x), 2), 0.1))
    for k in range(REFERENCE_SAMPLES + 1):
        guard.scan(state, k, k * 1e-5)
    assert guard.check() is None
    state.v.assign(np.full((len(x), 2), 1.1, np.float32))  # 121 x the energy
    guard.scan(state, 50, 5e-4)
    assert "runaway kinetic energy at step 50" in guard.check()


@pytest.mark.parametrize("integrator", ["midpoint", "extrapolated"])
def test_unstable_run_is_stopped_with_last_good_snapshot(capsys, tmp_path, integrator):
    """Unstabilised SPH blows up; the guard stops the run and keeps the last good snapshot. Under the
    extrapolated integrator the message also says how to widen its thinner stability margin."""
    out = tmp_path / "plain.h5"
    rc = main(["run", BEAM, "--set", "solver.formulation=paper", "--set", "geometry.resolution=4",
               "--set", "solver.scheme=plain", "--set", "solver.cfl=1.0",
               "--set", "time.end=0.004", "--set", "time.snapshot_interval=3e-5", "--set", f"solver.integrator={integrator}",
               "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 3
    assert "warpsph: failed: runaway kinetic energy at step" in err and "Traceback" not in err
    assert ("lower solver.cfl" in err) == (integrator == "extrapolated")
    assert ("solver.midpoint_gradients = 'previous_step' widens it" in err) == (integrator == "extrapolated")
    with h5py.File(out) as f:
        status = f.attrs["status"]
        assert status.startswith("failed: runaway kinetic energy") and not f.attrs["complete"]
        t_fail = float(status.split("(t = ")[1].split(" s)")[0])
        snaps = snapshot_groups(f)  # the complete ones: the groups planned after the failure stay unwritten
        assert len(snaps) >= 3
        assert snaps[-1].attrs["time"] < t_fail < 0.004
        for g in snaps:
            for k in ("x", "v", "rho", "p", "stress"):
                assert np.all(np.isfinite(g[k][()])), k
        ke = f["probes/kinetic_energy"][()]
        assert ke.max() > 100 * ke[0]  # the probes keep the evidence of the blow-up


# -- 3. checkpoints and restart ------------------------------------------------------------------

def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


def _start_and_signal(out: Path, sig, after_lines: int):
    """Start a coarse run as a subprocess and send ``sig`` after ``after_lines`` progress lines."""
    p = subprocess.Popen([sys.executable, "-m", "warpsph.cli", "run", BEAM, *COARSE, "--set", "time.progress_interval=0.2",
                          "--out", str(out)], stderr=subprocess.PIPE, text=True, env=_env(), cwd=ROOT)
    seen = 0
    for line in p.stderr:
        seen += line.startswith("t =")
        if seen >= after_lines:
            p.send_signal(sig)
            break
    rest = p.stderr.read()
    p.wait(timeout=60)
    return p.returncode, rest


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The coarse run, uninterrupted."""
    out = tmp_path_factory.mktemp("ref") / "ref.h5"
    assert main(["run", BEAM, *COARSE, "--out", str(out)]) == 0
    return out


def _assert_same_run(a_path: Path, b_path: Path):
    with h5py.File(a_path) as a, h5py.File(b_path) as b:
        assert a.attrs["status"] == b.attrs["status"] == "ok" and a.attrs["complete"]
        assert a.attrs["n_steps"] == b.attrs["n_steps"] and a.attrs["dt"] == b.attrs["dt"]
        ga, gb = ckpt.latest(a), ckpt.latest(b)
        assert ckpt.read_progress(ga).time == ckpt.read_progress(gb).time
        for name in ckpt.ARRAYS:
            np.testing.assert_array_equal(ga[name][()], gb[name][()], err_msg=name)
        assert sorted(a["probes"]) == sorted(b["probes"])
        for name in b["probes"]:
            np.testing.assert_array_equal(a["probes"][name][()], b["probes"][name][()], err_msg=name)
        assert sorted(a["snapshots"], key=int) == sorted(b["snapshots"], key=int)
        for s in b["snapshots"]:
            assert a["snapshots"][s].attrs["time"] == b["snapshots"][s].attrs["time"]
            for k in b["snapshots"][s]:
                np.testing.assert_array_equal(a["snapshots"][s][k][()], b["snapshots"][s][k][()], err_msg=f"{s}/{k}")


def test_sigterm_checkpoints_and_resume_is_bitwise(reference, tmp_path, capsys):
    out = tmp_path / "killed.h5"
    rc, err = _start_and_signal(out, signal.SIGTERM, after_lines=1)
    assert rc == 128 + signal.SIGTERM
    assert "interrupted (SIGTERM)" in err and "--resume" in err and "Traceback" not in err
    with h5py.File(out) as f:
        assert f.attrs["status"].startswith("interrupted (SIGTERM)") and not f.attrs["complete"]
        pr = ckpt.read_progress(ckpt.latest(f))
        assert 0 < pr.time < 0.003 and pr.n_probe_rows == f["probes/time"].shape[0]
    assert main(["run", "--resume", str(out)]) == 0
    assert "resuming" in capsys.readouterr().err
    _assert_same_run(out, reference)


def test_sigkill_leaves_a_readable_file_that_resumes(reference, tmp_path):
    out = tmp_path / "killed9.h5"
    rc, _ = _start_and_signal(out, signal.SIGKILL, after_lines=2)
    assert rc == -signal.SIGKILL
    with h5py.File(out) as f:
        assert f.attrs["status"] == "running"
        assert f["snapshots/0/x"].shape == (f.attrs["n_particles"], 2) and ckpt.latest(f) is not None
    assert main(["run", "--resume", str(out)]) == 0
    _assert_same_run(out, reference)


def test_reopen_drops_outputs_after_the_checkpoint(reference, tmp_path):
    from warpsph.runtime.output import Writer, lock_existing

    path = tmp_path / "older.h5"
    shutil.copy(reference, path)
    with h5py.File(path) as f:
        newest = ckpt.latest(f)
        older = ckpt.read_progress(f["checkpoint"]["b" if newest.name.endswith("a") else "a"])
        n_snap, n_rows = len(f["snapshots"]), f["probes/time"].shape[0]
    assert older.n_snapshots < n_snap and older.n_probe_rows < n_rows
    Writer.reopen(path, None, older, lock_existing(path, write=True)).close()
    with h5py.File(path) as f:
        assert len(snapshot_groups(f)) == older.n_snapshots
        assert all(f["probes"][k].shape == (older.n_probe_rows,) for k in f["probes"])
        assert f.attrs["status"] == "running" and not f.attrs["complete"]


def test_resume_refusals_and_extension(reference, tmp_path, capsys):
    done = tmp_path / "done.h5"
    shutil.copy(reference, done)
    assert main(["run", "--resume", str(done)]) == 2
    assert "already reached time.end" in capsys.readouterr().err
    assert main(["run", "--resume", str(done), "--set", "solver.cfl=0.2"]) == 2
    assert "cannot change on --resume" in capsys.readouterr().err
    # every problem at once: a bad device, two keys that cannot change, a malformed item
    assert main(["run", "--resume", str(done), "--device", "gpu", "--set", "solver.cfl=0.2",
                 "--set", "solver.alpha=0.3", "--set", "time.end"]) == 2
    err = capsys.readouterr().err
    for needle in ("--device 'gpu'", "solver.cfl: cannot change", "solver.alpha: cannot change",
                   "--set time.end: expected"):
        assert needle in err, needle
    assert main(["run", "--resume", str(tmp_path / "nope.h5")]) == 2
    assert "not found" in capsys.readouterr().err
    (tmp_path / "junk.h5").write_text("not hdf5")
    assert main(["run", "--resume", str(tmp_path / "junk.h5")]) == 2
    assert "Traceback" not in capsys.readouterr().err
    assert main(["run", "--resume", str(done), "--set", "time.end=0.0032"]) == 0
    with h5py.File(done) as f, h5py.File(reference) as r:
        t = f["probes/time"][()]
        assert f.attrs["complete"] and abs(t[-1] - 0.0032) < 1e-12
        n = r["probes/time"].shape[0]
        np.testing.assert_array_equal(f["probes/tip_deflection"][:n], r["probes/tip_deflection"][()])


# -- 4. export -----------------------------------------------------------------------------------

def _decode(array: ET.Element) -> np.ndarray:
    """A base64 DataArray with a UInt64 header, header and data encoded separately."""
    text = array.text.strip()
    nbytes = int(np.frombuffer(base64.b64decode(text[:12]), "<u8")[0])
    dtype = {"Float32": "<f4", "Float64": "<f8", "Int32": "<i4", "Int64": "<i8"}[array.get("type")]
    data = np.frombuffer(base64.b64decode(text[12:]), dtype)
    assert data.nbytes == nbytes
    comps = int(array.get("NumberOfComponents", 1))
    return data.reshape(-1, comps) if comps > 1 else data


def test_export_vtk_round_trip(reference, tmp_path):
    assert main(["export", str(reference), "--vtk", str(tmp_path / "vtk")]) == 0
    pvd = ET.parse(tmp_path / "vtk" / "ref.pvd").getroot()
    sets = pvd.findall("./Collection/DataSet")
    with h5py.File(reference) as f:
        assert len(sets) == len(f["snapshots"])
        for k, ds in enumerate(sets):
            g = f["snapshots"][str(k)]
            assert float(ds.get("timestep")) == g.attrs["time"]
            piece = ET.parse(tmp_path / "vtk" / ds.get("file")).getroot().find("./PolyData/Piece")
            arrays = {a.get("Name"): _decode(a) for a in piece.findall("./PointData/DataArray")}
            pts = _decode(piece.find("./Points/DataArray"))
            np.testing.assert_array_equal(pts[:, :2], g["x"][()])
            np.testing.assert_array_equal(arrays["velocity"][:, :2], g["v"][()])
            np.testing.assert_array_equal(arrays["displacement"][:, :2], g["u"][()])
            np.testing.assert_array_equal(arrays["rho"], g["rho"][()])
            np.testing.assert_array_equal(arrays["p"], g["p"][()])
            np.testing.assert_array_equal(arrays["stress"].reshape(-1, 3, 3), g["stress"][()])
            np.testing.assert_array_equal(arrays["sigma_xy"], g["stress"][:, 0, 1])
            np.testing.assert_array_equal(arrays["kind"], g["kind"][()])


def test_export_loads_in_pyvista(reference, tmp_path):
    pv = pytest.importorskip("pyvista")
    assert main(["export", str(reference), "--vtk", str(tmp_path)]) == 0
    reader = pv.get_reader(str(tmp_path / "ref.pvd"))
    with h5py.File(reference) as f:
        times = [f["snapshots"][k].attrs["time"] for k in sorted(f["snapshots"], key=int)]
        np.testing.assert_allclose(reader.time_values, times, rtol=0, atol=0)
        last = f["snapshots"][str(len(times) - 1)]
        mesh = pv.read(tmp_path / f"ref_{len(times) - 1:04d}.vtp")
        assert mesh.n_points == mesh.n_cells == last["x"].shape[0]
        np.testing.assert_array_equal(mesh.points[:, :2], last["x"][()])
        np.testing.assert_array_equal(mesh["sigma_xx"], last["stress"][:, 0, 0])
        np.testing.assert_array_equal(mesh["velocity"][:, :2], last["v"][()])
        np.testing.assert_array_equal(mesh["rho"], last["rho"][()])


def test_export_errors(tmp_path, capsys):
    assert main(["export", str(tmp_path / "nope.h5"), "--vtk", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err
    with h5py.File(tmp_path / "empty.h5", "w"):
        pass
    assert main(["export", str(tmp_path / "empty.h5"), "--vtk", str(tmp_path)]) == 2
    assert "not a warpsph run file" in capsys.readouterr().err
    with h5py.File(tmp_path / "started.h5", "w") as f:
        f.attrs["case_data"] = json.dumps({"case": {"scene": "beam"}})
    assert main(["export", str(tmp_path / "started.h5"), "--vtk", str(tmp_path)]) == 2
    assert "no snapshots" in capsys.readouterr().err


def test_a_run_killed_before_its_first_scheduled_checkpoint_resumes_from_the_start(tmp_path):
    """With the default intervals (0: snapshots and checkpoints first and last) the start's snapshot
    comes with a checkpoint: a run killed before the end resumes from it, and ends as the uninterrupted run."""
    whole = tmp_path / "whole.h5"
    assert main(["run", BEAM, *COARSE[:6], "--set", "time.snapshot_interval=0", "--out", str(whole)]) == 0
    killed = tmp_path / "killed.h5"
    shutil.copy(whole, killed)
    with h5py.File(killed, "r+") as f:  # as if killed before the end: only the start's checkpoint
        newest = ckpt.latest(f)
        newest.attrs["valid"] = False
        start = ckpt.read_progress(ckpt.latest(f))
        assert start.time == 0.0 and start.step == 0 and start.n_snapshots == 1 and start.n_probe_rows == 1
        f.attrs["status"], f.attrs["complete"] = "running", False
    assert main(["run", "--resume", str(killed)]) == 0
    _assert_same_run(killed, whole)


def test_the_file_commands_refuse_files_they_cannot_read(reference, tmp_path, capsys):
    wedge = tmp_path / "wedge.h5"
    shutil.copy(reference, wedge)
    with h5py.File(wedge, "r+") as f:
        data = json.loads(f.attrs["case_data"])
        data["case"]["scene"] = "wedge"
        f.attrs["case_data"] = json.dumps(data)
    assert main(["report", str(wedge)]) == 2
    assert "is a wedge run without the probe(s) keel_pressure" in capsys.readouterr().err
    bare = tmp_path / "bare.h5"
    shutil.copy(reference, bare)
    with h5py.File(bare, "r+") as f:
        del f["probes"]["time"]
    for command in ("report", "stability"):
        assert main([command, str(bare)]) == 2
        assert "holds no probe rows" in capsys.readouterr().err
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    for command in (["stability", str(text)], ["report", str(text)], ["export", str(text), "--vtk", str(tmp_path)],
                    ["render", str(text), "--field", "p", "--time", "0", "--out", str(tmp_path / "x.png")]):
        assert main(command) == 2
        assert f"{command[0]}: {text} is not an HDF5 file" in capsys.readouterr().err


def test_the_summary_of_an_interrupted_run_reads_cleanly():
    from warpsph.runtime.runner import RunResult

    r = RunResult(Path("x.h5"), 10, 4, 1.0, 1e-4, 2.5e-5, "cpu",
                  "interrupted (SIGTERM) at t = 0.0001 s (step 4); checkpoint written, continue with: warpsph run --resume x.h5")
    assert r.summary.startswith("interrupted (SIGTERM): 10 particles, 4 steps")
    assert RunResult(Path("x.h5"), 10, 4, 1.0, 1e-4, 2.5e-5, "cpu", "failed: NaN in v").summary.startswith("failed: 10")


def test_a_fixed_step_that_does_not_divide_the_probe_interval_is_flagged(tmp_path):
    """time.dt = 3e-7 s takes 34 steps per 1e-5 s probe interval: probes every 1.02e-5 s, which the run says."""
    lines = []
    case = warpsph.load_case(BEAM, {"geometry.resolution": 4, "time.end": 1e-4, "time.dt": 3e-7})
    warpsph.run(case, out=tmp_path / "dt.h5", log=lines.append)
    assert any("a probe every 34 steps, 1.02e-05 s" in line for line in lines)
    with h5py.File(tmp_path / "dt.h5") as f:
        assert np.allclose(np.diff(f["probes/time"][:3]), 34 * 3e-7)
    lines.clear()
    warpsph.run(warpsph.load_case(BEAM, {"geometry.resolution": 4, "time.end": 1e-4, "time.dt": 2.5e-7}),
                out=tmp_path / "dt2.h5", log=lines.append)
    assert not any("probe every" in line for line in lines)


def test_allow_outside_hooks_and_resume_without_hooks(tmp_path, capsys):
    """``--allow-outside-hooks`` reaches the case loader (a hooks file beside the case's folder is refused
    without it), the hooks file is never a run's --out, and a resume imports no hooks file: it continues
    after the hooks file is gone."""
    sub = tmp_path / "sub"
    sub.mkdir()
    shutil.copy(ROOT / "cases" / "beam_hooks.py", tmp_path / "hooks.py")
    (sub / "beam.toml").write_text(BEAM_TEXT.replace("[case]\n", '[case]\nhooks = "../hooks.py"\n', 1))
    args = ["run", str(sub / "beam.toml"), *COARSE[:6], "--set", "time.end=4e-5", "--set", "time.snapshot_interval=2e-5"]
    out = tmp_path / "o.h5"
    assert main([*args, "--out", str(out)]) == 2
    assert "--allow-outside-hooks" in capsys.readouterr().err and not out.exists()
    assert main([*args, "--allow-outside-hooks", "--overwrite", "--out", str(tmp_path / "hooks.py")]) == 2
    assert "never writes over its case or hooks file" in capsys.readouterr().err
    assert main([*args, "--allow-outside-hooks", "--set", "time.end=2e-5", "--out", str(out)]) == 0
    (tmp_path / "hooks.py").unlink()
    assert main(["run", "--resume", str(out), "--set", "time.end=4e-5"]) == 0
    whole = tmp_path / "whole.h5"
    shutil.copy(ROOT / "cases" / "beam_hooks.py", tmp_path / "hooks.py")
    assert main([*args, "--allow-outside-hooks", "--out", str(whole)]) == 0
    _assert_same_run(out, whole)
