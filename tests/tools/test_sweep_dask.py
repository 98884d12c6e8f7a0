"""`warpsph sweep --workers N` on Dask distributed: the same table as the serial sweep, no row lost with a worker,
failed points recorded as in the serial sweep, resume, and no Dask import without the option.

Each test that needs Dask starts its own local cluster of 2 worker processes (a few seconds) on coarse beam points
whose runs take well under a second (H/dx = 4, 0.2 ms); a worker's first point also pays its imports and the beam's
FEM reference period, which the short beam (L/H = 5, kL = 1.875 kept) keeps to a second or two."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

import warpsph.cli
from warpsph.analysis import sweep
from warpsph.analysis.sweep import load_spec, point_key, read_table, run_sweep

pytestmark = pytest.mark.slow
#: the tests that start a cluster (the others check what a sweep does without Dask)
needs_dask = pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                                reason='dask distributed is not installed (pip install "warpsph-solids[sweep]")')

ROOT = Path(__file__).resolve().parents[2]
BEAM = ROOT / "cases" / "beam.toml"
#: what legitimately differs between two runs of one point: the clock
CLOCK = ("wall_time_s", "ns_per_particle_step", "steps_per_s")
#: the FEM reference period (an eigensolve, in each process that reports a beam) repeats to about 1e-14 only
FEM = ("fem_period_s", "period_error_fem")


def _spec(tmp_path, case=BEAM, schemes=(("delta", "none"), ("riemann_p", "pu")), resolutions=(4,), name="sweep"):
    spec = tmp_path / f"{name}.toml"
    spec.write_text(f"""
[sweep]
case = "{Path(case).as_posix()}"
output = "{(tmp_path / name).as_posix()}"
[set]
"geometry.length" = 0.2
"initial.k" = 9.375
"time.end" = 2e-4
"time.probe_interval" = 2e-5
"time.progress_interval" = 1e9
[grid]
"solver.scheme,solver.muscl" = {json.dumps([list(s) for s in schemes])}
"geometry.resolution" = {list(resolutions)}
""")
    return load_spec(spec)


def _lines(spec):
    return [json.loads(line) for line in (Path(spec["output"]) / sweep.TABLE).read_text().splitlines()]


def _measured(rows):
    """The rows by point key (the order of a Dask sweep's rows is that of completion), without the clock, and the
    FEM figures rounded to 12 digits."""
    out = {}
    for r in rows:
        r = {k: v for k, v in r.items() if k not in CLOCK}
        if "metrics" in r:
            r["metrics"] = {k: float(f"{v:.12g}") if k in FEM and v is not None else v for k, v in r["metrics"].items()}
        out[r["key"]] = r
    return out


@needs_dask
def test_dask_sweep_gives_the_serial_table_and_resumes(tmp_path, monkeypatch):
    """Three points serially, then on 2 worker processes into a table that already holds one of them (a resumed
    sweep): the other two run, each row once, every measured value equal to the serial run's (CPU runs are
    deterministic); the run files are written by the workers, the rows by this process only (the table's name is
    changed here, not in the workers: a row a worker wrote would be in results.jsonl). A rerun starts no cluster
    and adds no row."""
    monkeypatch.setattr(sweep, "TABLE", "written_by_the_client.jsonl")
    quiet = lambda m: None  # noqa: E731
    schemes = (("delta", "none"), ("riemann_p", "pu"), ("riemann_sigma", "test1"))
    serial = run_sweep(_spec(tmp_path, name="serial", schemes=schemes), log=quiet)
    spec = _spec(tmp_path, name="dask", schemes=schemes)
    table = Path(spec["output"]) / sweep.TABLE
    table.parent.mkdir(parents=True)
    table.write_text((tmp_path / "serial" / sweep.TABLE).read_text().splitlines()[0] + "\n")
    logged = []
    rows = run_sweep(spec, log=logged.append, workers=2)
    assert any("LocalCluster of 2 worker processes" in m for m in logged)
    assert sum("queued" in m for m in logged) == 2 and sum("done already" in m for m in logged) == 1
    lines = _lines(spec)
    assert len(lines) == 3 and len({r["key"] for r in lines}) == 3
    assert len(serial) == 3 and all(r["status"] == "ok" for r in rows)
    assert _measured(rows) == _measured(serial)
    assert sorted(p.name for p in (tmp_path / "dask" / "runs").glob("*.h5")) == sorted(
        Path(r["file"]).name for r in lines[1:])
    assert not (tmp_path / "dask" / "results.jsonl").exists()
    before = table.read_text()
    logged.clear()
    run_sweep(spec, log=logged.append, workers=2)
    assert table.read_text() == before and not any("LocalCluster" in m for m in logged)


HOOKS = '''
import os
from pathlib import Path


def dying_first_mode_velocity(x, case):
    """The first mode; but delta's first attempt kills its process, as a lost worker (the marker tells it happened)."""
    marker = Path(__file__).with_name(f"deaths_{case['solver.scheme']}")
    if case["solver.scheme"] == "delta" and not marker.exists():
        marker.write_text(f"{os.getpid()}\\n")
        os._exit(70)
    return first_mode_velocity(x, case)
'''


def _dying_spec(tmp_path, schemes):
    """A sweep whose base case takes its initial velocity from :data:`HOOKS`: delta's first attempt kills the worker."""
    base = tmp_path / "base.toml"
    base.write_text(BEAM.read_text().replace('velocity = "first_mode"', 'velocity = "dying_first_mode_velocity"')
                    .replace('scene = "beam"', 'scene = "beam"\nhooks = "hooks.py"'))
    (tmp_path / "hooks.py").write_text((ROOT / "cases" / "beam_hooks.py").read_text() + HOOKS)
    return _spec(tmp_path, case=base, schemes=schemes)


@needs_dask
def test_a_worker_lost_mid_sweep_loses_no_row(tmp_path):
    """The worker running delta dies; the scheduler runs delta again on another worker: both points end ``ok``,
    each with exactly one row."""
    spec = _dying_spec(tmp_path, (("delta", "none"), ("riemann_p", "pu")))
    run_sweep(spec, log=lambda m: None, workers=2)
    assert (tmp_path / "deaths_delta").is_file()
    lines = _lines(spec)
    assert sorted(json.loads(r["key"])["solver.scheme"] for r in lines) == ["delta", "riemann_p"]
    assert all(r["status"] == "ok" and "moment_rms_error" in r["metrics"] for r in lines)


@needs_dask
def test_a_task_that_fails_is_a_failed_point_and_blames_no_other(tmp_path):
    """With a scheduler that tries a task on no second worker (``allowed-failures`` 0), delta's lost worker makes
    its task fail: delta is recorded as a failed point (``error: KilledWorker``, retried by a rerun) and the sweep
    goes on. The other three points end ``ok``: none waited in the queue of the worker that died."""
    spec = _dying_spec(tmp_path, (("delta", "none"), ("riemann_p", "pu"), ("riemann_sigma", "test1"),
                                  ("plain", "none")))
    import dask
    import distributed  # noqa: F401  (its defaults must be in dask's config before the set, which undoes all it adds)

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        run_sweep(spec, log=lambda m: None, workers=2)
    rows = {json.loads(r["key"])["solver.scheme"]: r for r in _lines(spec)}
    assert len(_lines(spec)) == 4 and len(rows) == 4
    failed = rows.pop("delta")  # the serial sweep's failed row: key, overrides, device, run file, status
    assert failed["status"].startswith("error: KilledWorker")
    assert point_key(failed["overrides"]) == failed["key"] and failed["device"] == "cpu"
    assert failed["file"].startswith("runs/delta-none-4_") and failed["file"].endswith(".h5")
    assert all(r["status"] == "ok" for r in rows.values()), {k: r["status"] for k, r in rows.items()}
    assert sweep.finished_keys(Path(spec["output"]) / sweep.TABLE) == {r["key"] for r in rows.values()}


@needs_dask
def test_a_running_cluster_takes_the_points_and_checks_its_devices(tmp_path):
    """``scheduler``: the points run on the workers of a cluster started elsewhere (here by the test), which check
    the device themselves before any point; the sweep leaves the cluster running."""
    import distributed
    import warp as wp

    spec = _spec(tmp_path, schemes=(("delta", "none"),))
    logged = []
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True) as cluster:
        if wp.get_cuda_device_count() == 0:  # the workers here have no GPU either
            with pytest.raises(sweep.CaseError, match=r"worker tcp://\S+: --device cuda: no CUDA device"):
                run_sweep({**spec, "device": "cuda"}, log=logged.append, scheduler=cluster.scheduler_address)
            assert not (tmp_path / "sweep" / sweep.TABLE).exists()
        rows = run_sweep(spec, log=logged.append, scheduler=cluster.scheduler_address)
        assert len(cluster.scheduler_info["workers"]) == 1
    assert len(rows) == 1 and rows[0]["status"] == "ok"
    assert f"Dask: scheduler {cluster.scheduler_address}, 1 worker now" in logged


@needs_dask
def test_a_point_that_raises_on_a_worker_is_recorded_as_in_the_serial_sweep(tmp_path):
    """A runner that fails (here a picklable builtin called with the wrong arguments) gives the serial sweep's
    ``error: ...`` row for every point, from the workers, and a rerun retries them."""
    spec = _spec(tmp_path)
    rows = run_sweep(spec, runner=len, log=lambda m: None, workers=2)
    serial = run_sweep(_spec(tmp_path, name="serial"), runner=len, log=lambda m: None)
    assert len(rows) == 2 and all(r["status"].startswith("error: TypeError") for r in rows)
    assert _measured(rows) == _measured(serial)
    assert sweep.finished_keys(Path(spec["output"]) / sweep.TABLE) == set()


def test_serial_sweep_imports_no_dask_and_workers_without_dask_name_the_extra(tmp_path):
    """Without --workers a sweep (a real point) runs without importing dask; with --workers where dask is missing
    the sweep stops before any point with an error that names the pip extra (exit 2)."""
    _spec(tmp_path, schemes=(("delta", "none"),))
    code = f"""
import sys
import warpsph.cli
spec = {str(tmp_path / 'sweep.toml')!r}
assert warpsph.cli.main(["sweep", spec]) == 0
print("imported:", sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed", "dask_cuda")))
sys.modules["distributed"] = None  # as if not installed
assert warpsph.cli.main(["sweep", spec, "--set", "geometry.resolution=3", "--workers", "2"]) == 2
"""
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "imported: []" in out.stdout
    assert 'pip install "warpsph-solids[sweep]"' in out.stderr
    assert len(read_table(tmp_path / "sweep" / sweep.TABLE)) == 1  # the refused --workers sweep wrote nothing


def test_workers_options_are_checked(tmp_path, capsys):
    spec = _spec(tmp_path)
    assert warpsph.cli.main(["sweep", str(spec["path"]), "--workers", "0"]) == 2
    assert "--workers 0: expected at least 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        warpsph.cli.main(["sweep", str(spec["path"]), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert "not allowed with argument" in capsys.readouterr().err
    with pytest.raises(sweep.CaseError, match="give one"):
        run_sweep(spec, workers=2, scheduler="tcp://127.0.0.1:1")
    assert not (tmp_path / "sweep" / sweep.TABLE).exists()
