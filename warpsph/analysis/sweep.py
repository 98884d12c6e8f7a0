"""Parameter sweeps: a grid of runs of one case file, resumable, into one results table.

A sweep file (TOML) names the base case, the device, the output directory, overrides for
every point and the grid axes::

    [sweep]
    case = "../beam.toml"            # relative to the sweep file
    device = "cpu"
    output = "out/sweeps/beam_schemes"   # relative to the current directory
    max_wall_s = 0                   # stop a run at its next progress line after this; 0 = never
                                     # (a run whose CFL time step collapses never gets there: fix time.dt)

    [set]                            # overrides applied to every point
    "time.end" = 0.0155

    [grid]                           # every combination of the axes
    "solver.scheme,solver.muscl" = [["delta", "none"], ["riemann_p", "pu"]]   # coupled keys
    "geometry.resolution" = [6, 10, 20]

The table ``<output>/results.jsonl`` holds one JSON object per finished point: its
``key`` (the full override set, canonical JSON), every validated case parameter
(``parameters``, dotted keys), the scene's accuracy figures (``metrics``; for the beam those
of :func:`warpsph.report.beam_metrics`), the stability detectors (``stability``), wall time,
steps, ns per particle-step, steps/s, the Courant number of the last step (``cfl``), device and
device name, status and the run's HDF5 file
(``file``, under ``<output>/runs/``, relative to the table). A point whose row exists is not
run again, so an interrupted sweep resumes where it stopped; rows whose status starts with
``error`` (the tool failed, not the physics) are retried.

Points run one after another in this process, or, with ``workers`` or ``scheduler``
(``warpsph sweep --workers N`` / ``--scheduler ADDRESS``), as tasks of a Dask distributed cluster
(the optional ``sweep`` extra; imported only then): a local cluster of N single-threaded worker
processes (with ``dask_cuda`` installed and a CUDA device, one worker per GPU), or a running
scheduler's workers (a SLURM or PBS allocation through dask-jobqueue). Each task runs one point
(:func:`run_point_task`: the point writes its own HDF5 file) and returns its row; only this
process appends rows, as the tasks finish, so the table has one writer and its row order is the
order of completion, not the grid's. A task whose worker dies is run again on another worker by
the scheduler while no more than its ``distributed.scheduler.allowed-failures`` workers died
(Dask's default 3); a task that fails even so is recorded as a failed point (``error: ...``) and
the sweep goes on. The
scheduler blames a death on every task waiting in that worker's queue too, so no more tasks are
sent than the workers have threads: a point waits in this process, not behind another on a worker
that it could be killed with.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import platform
import re
import sys
import time as _time
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np

from warpsph.analysis.report import RUN_KEYS, report
from warpsph.analysis.stability import assess_file
from warpsph.runtime.case import load_case
from warpsph.runtime.runner import device_problems, init_warp, run
from warpsph.scenes import build_scene
from warpsph.schema import CaseError

TABLE = "results.jsonl"
#: seconds between two looks at a Dask cluster's workers while its tasks run (workers that joined get tasks)
POLL_S = 2.0
#: the optional dependency of ``--workers`` and ``--scheduler`` (pyproject.toml's ``sweep`` extra)
DASK_EXTRA = 'pip install "warpsph-solids[sweep]"'


def _beam_metrics(path) -> dict:

    m = report(path)
    return {k: v for k, v in m.items() if k not in RUN_KEYS}


#: per-scene accuracy figures of a finished run file (scenes without a reference add none;
#: the wedge adds its pressure and deflection figures here)
SCENE_METRICS = {"beam": _beam_metrics}


#: Estimated cost of a run for the dry run, by device kind: (ns per particle-step, least seconds a step).
#: CPU: the default step (delta-SPH, midpoint integrator, four pair loops) of the beam at H/dx = 10 on this
#: project's 2-core machine, one Warp thread: about 577 steps/s of 1 280 particles (docs/archive/PERFORMANCE.md);
#: the MUSCL Riemann variants cost up to 2x, a busy machine 2-3x. CUDA: an H100 at 1 M particles, 1.5 ns
#: (docs/archive/BENCHMARKS.md section 3), and no step below about 40 us, launch latency (the beam at H/dx = 20,
#: 5 060 particles: 24 232 steps/s).
COST = {"cpu": (1400.0, 0.0), "cuda": (1.5, 40e-6)}


def point_cost(case) -> dict:
    """Particles, time step and steps of a case, from its scene built on the CPU: dt = cfl h / (max c_l +
    max |U| at the start), the solver's CFL step, or ``time.dt``; steps = (``time.end`` + the scene's
    time origin) / dt. The CFL step is re-derived during a run, so this is the count at the start."""
    init_warp()
    scene = build_scene(case, "cpu")
    m = scene.model
    t = case.data["time"]
    if t["dt"] > 0:
        dt = t["dt"]
    else:
        v = np.asarray(scene.velocity, float)
        vmax = float(np.sqrt((v**2).sum(axis=1).max(initial=0.0)))
        dt = case["solver.cfl"] * m.h / (max(mat.cl for mat in m.material_list) + vmax)
    steps = int(math.ceil((t["end"] + scene.time_origin) / dt))
    return {"particles": m.n_real, "dt": dt, "steps": steps, "particle_steps": m.n_real * steps}


def estimated_wall_s(cost: dict, device: str) -> float:
    """Estimated wall time [s] of a point's run (:data:`COST`)."""
    ns, floor = COST["cpu" if device == "cpu" else "cuda"]
    return cost["steps"] * max(floor, cost["particles"] * ns * 1e-9)


def dry_run(spec) -> list[dict]:
    """Each point of ``spec``: its ``key``, whether it is ``done``, and, for a point to run, its
    :func:`point_cost` and ``wall_s`` (an estimate), or ``invalid`` (why its case is refused)."""
    done = finished_keys(Path(spec["output"]) / TABLE)
    out = []
    for p in points(spec):
        row = {"key": point_key(p), "done": point_key(p) in done}
        if not row["done"]:
            try:
                row.update(point_cost(load_case(spec["case"], p)))
                row["wall_s"] = estimated_wall_s(row, spec["device"])
            except CaseError as exc:
                row["invalid"] = "; ".join(exc.problems)
        out.append(row)
    return out


def _duration(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.0f} min" if s < 7200 else f"{s / 3600:.1f} h"


def format_dry_run(rows, device: str) -> str:
    """One line per point, then the count and the cost estimate of those still to run."""
    lines = []
    for r in rows:
        line = ("done " if r["done"] else "todo ") + r["key"]
        if "invalid" in r:
            line += f"  (refused: {r['invalid']})"
        elif not r["done"]:
            line += (f"  {r['particles']} particles x {r['steps']} steps = {r['particle_steps']:.3g} particle-steps, "
                     f"~{_duration(r['wall_s'])}")
        lines.append(line)
    todo = [r for r in rows if not r["done"]]
    costed = [r for r in todo if "invalid" not in r]
    ns, floor = COST["cpu" if device == "cpu" else "cuda"]
    rate = f"~{ns:g} ns per particle-step" + (f", at least {floor * 1e6:g} us a step" if floor else "")
    lines.append(f"{len(rows)} points: {len(rows) - len(todo)} done, {len(todo)} to run"
                 + (f" ({len(todo) - len(costed)} refused by the case checks)" if len(costed) < len(todo) else "")
                 + (f"; {sum(r['particle_steps'] for r in costed):.3g} particle-steps, about "
                    f"{_duration(sum(r['wall_s'] for r in costed))} on {device}: an estimate, at {rate} (the "
                    "default delta-SPH step measured on this project's machines, docs/archive/PERFORMANCE.md; other "
                    "schemes and a busy machine cost more)" if costed else ""))
    return "\n".join(lines)


class WallLimit(Exception):
    """Raised from the run's progress callback when a point exceeds ``max_wall_s``."""


def load_spec(path, overrides: dict | None = None) -> dict:
    """Read a sweep file. ``overrides`` (``--set``) apply to every point and take precedence
    over the grid: ``--set geometry.resolution=6`` runs only the resolution-6 points."""
    path = Path(path)
    if not path.is_file():
        raise CaseError(f"sweep file not found: {path}")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{path.name}: malformed TOML: {exc}") from exc
    problems = [f"unknown section [{k}] in {path.name} (expected sweep, set, grid)"
                for k in raw if k not in ("sweep", "set", "grid")]
    sw = raw.get("sweep", {})
    problems += [f"unknown key sweep.{k}" for k in sw if k not in ("case", "device", "output", "max_wall_s")]
    if "case" not in sw:
        problems.append("sweep.case is required (the base case file)")
    for axis, values in raw.get("grid", {}).items():
        keys = axis.split(",")
        if not isinstance(values, list) or not values:
            problems.append(f"grid.{axis}: expected a non-empty list of values")
        elif len(keys) > 1 and not all(isinstance(v, list) and len(v) == len(keys) for v in values):
            problems.append(f"grid.{axis}: each value must be a list of {len(keys)} values")
    if "case" in sw and not (path.parent / sw["case"]).is_file():
        problems.append(f"sweep.case: case file not found: {path.parent / sw['case']}")
    if problems:
        raise CaseError(problems)
    return {
        "path": path,
        "case": (path.parent / sw["case"]).resolve(),
        "device": sw.get("device", "cpu"),
        "output": Path(sw.get("output", Path("out") / "sweeps" / path.stem)),
        "max_wall_s": float(sw.get("max_wall_s", 0.0)),
        "set": raw.get("set", {}),
        "pin": dict(overrides or {}),
        "grid": raw.get("grid", {}),
    }


def points(spec) -> list[dict]:
    """Every distinct override set of the grid (``set``, then the axes, then ``pin``), in grid order."""
    axes = []
    for axis, values in spec["grid"].items():
        keys = axis.split(",")
        axes.append([dict(zip(keys, v if len(keys) > 1 else [v])) for v in values])
    out = {}
    for combo in itertools.product(*axes):
        p = dict(spec["set"])
        for part in combo:
            p.update(part)
        p.update(spec.get("pin", {}))
        out.setdefault(point_key(p), p)
    return list(out.values())


def point_key(overrides: dict) -> str:
    return json.dumps(overrides, sort_keys=True, separators=(",", ":"))


def run_file_name(overrides: dict, grid_keys) -> str:
    """Readable, unique HDF5 name: the grid values, then a hash of the whole override set."""
    words = "_".join(str(overrides[k]) for k in grid_keys if k in overrides)
    words = re.sub(r"[^A-Za-z0-9.+-]+", "-", words).strip("-")[:60] or "run"
    digest = hashlib.sha1(point_key(overrides).encode()).hexdigest()[:8]
    return f"{words}_{digest}.h5"


def device_name(device: str) -> str:
    """Human name of a device: the GPU model for CUDA, the processor for the CPU."""
    if device.startswith("cuda"):
        import warp as wp

        return wp.get_device(device).name
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def read_table(path) -> list[dict]:
    """The rows of a results table, one per point (a retried point's last row wins)."""
    path = Path(path)
    if not path.is_file():
        return []
    rows = {}
    for line in path.read_text().splitlines():
        if line.strip():
            row = json.loads(line)
            rows[row["key"]] = row
    return list(rows.values())


def finished_keys(table) -> set[str]:
    """The keys of the rows a sweep does not run again: all but those that failed (``error: ...``) or were
    refused (``invalid: ...``), which a rerun retries after the cause is fixed (the code, the base case)."""
    return {r["key"] for r in read_table(table) if not str(r.get("status", "")).startswith(("error", "invalid"))}


def _flatten(data: dict) -> dict:
    return {f"{sec}.{k}": v for sec, keys in data.items() for k, v in keys.items()}


def _watchdog(limit_s: float, log):
    start = _time.perf_counter()

    def watch(msg):
        log(msg)
        if limit_s and _time.perf_counter() - start > limit_s:
            raise WallLimit(f"stopped: wall-time limit {limit_s:g} s")

    return watch


def _courant(path, dt):
    """The run's Courant number dt c_l / h (last step), from the scene's ``info.cl``, ``info.h``."""
    import h5py

    with h5py.File(path, "r") as f:
        cl, h = f.attrs.get("info.cl"), f.attrs.get("info.h")
        dt = dt if dt is not None else f.attrs.get("dt")
    return float(dt * cl / h) if cl is not None and h is not None and dt else None


def run_point(spec, overrides: dict, out: Path, runner, log) -> dict:
    """Run one point and return its table row (without ``key``)."""

    row = {"overrides": overrides, "device": spec["device"], "device_name": device_name(spec["device"]),
           "file": str(out.relative_to(spec["output"]))}
    try:
        case = load_case(spec["case"], overrides)
    except CaseError as exc:
        return {**row, "status": "invalid: " + "; ".join(exc.problems)}
    row["parameters"] = _flatten(case.data)
    started = _time.perf_counter()
    try:
        res = runner(case, device=spec["device"], out=out, log=_watchdog(spec["max_wall_s"], log))
        row.update(status=res.status, wall_time_s=res.wall_time_s, n_steps=res.n_steps, n_particles=res.n_particles,
                   sim_time_s=res.sim_time, dt_s=res.dt, ns_per_particle_step=res.ns_per_particle_step,
                   steps_per_s=res.n_steps / max(res.wall_time_s, 1e-12))
    except WallLimit as exc:
        row.update(status=str(exc), wall_time_s=_time.perf_counter() - started)
    except CaseError as exc:
        return {**row, "status": "invalid: " + "; ".join(exc.problems)}
    except Exception as exc:  # one bad point must not end the sweep; it is retried on resume
        return {**row, "status": f"error: {type(exc).__name__}: {exc}"}
    row["cfl"] = _courant(out, row.get("dt_s"))
    metrics = SCENE_METRICS.get(case["case.scene"])
    try:
        row["metrics"] = metrics(out) if metrics else {}
    except (KeyError, ValueError, IndexError) as exc:
        row["metrics"] = {"error": str(exc)}
    row["stability"] = assess_file(out).to_dict()
    return row


def run_point_task(spec, overrides: dict, out, label: str = "", runner=None) -> dict:
    """One point as a Dask task: :func:`run_point` (the point writes ``out``) with the run's log on the worker's
    stderr, each line after ``label``; returns the whole row, ``key`` included, for the client to append."""

    def log(msg):
        print(f"{label} {msg}" if label else msg, file=sys.stderr, flush=True)

    return {"key": point_key(overrides), **run_point(spec, overrides, Path(out), runner or run, log)}


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise CaseError(f"--workers and --scheduler run the sweep on Dask distributed, which is not installed "
                        f"({exc}): {DASK_EXTRA}") from exc
    return distributed


def _local_cluster(distributed, workers: int, device: str, log):
    """``workers`` worker processes here: one per GPU through dask-cuda for a CUDA device where it is
    installed, else single-threaded processes (a CPU sweep; or every worker on ``device``)."""
    if device.startswith("cuda"):
        try:
            from dask_cuda import LocalCUDACluster
        except ImportError:
            log(f"dask-cuda is not installed: the {workers} workers all run on {device} "
                "(pip install dask-cuda for one worker per GPU)")
        else:
            log(f"Dask: a LocalCUDACluster of {workers} workers, one per GPU")
            return LocalCUDACluster(n_workers=workers, threads_per_worker=1)
    log(f"Dask: a LocalCluster of {workers} worker processes, one thread each")
    return distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True)


def _run_distributed(spec, pending, runner, log, write, workers, scheduler):
    """Run every ``(label, overrides, out)`` of ``pending`` as a task and ``write`` each row as its task finishes;
    no more tasks are out at a time than the workers have threads."""
    distributed = _import_distributed()
    if scheduler is None:
        cluster = _local_cluster(distributed, workers, spec["device"], log)
        client = distributed.Client(cluster)
    else:
        cluster = None
        try:
            client = distributed.Client(scheduler)
        except (OSError, ValueError) as exc:
            raise CaseError(f"--scheduler {scheduler}: cannot connect: {exc}") from exc
    try:
        if scheduler is not None:  # the workers' devices, not this machine's (a cluster's login node has no GPU)
            if problems := [f"worker {w}: {p}" for w, ps in client.run(device_problems, spec["device"]).items()
                            for p in ps]:
                raise CaseError(problems)
            n = len(client.nthreads())
            log(f"Dask: scheduler {scheduler}, {n} worker{'' if n == 1 else 's'} now")
        # the workers' current directory may differ (a batch job): every path they get is absolute
        task_spec = {**spec, "output": Path(spec["output"]).resolve()}
        queue, running = list(pending), {}
        while queue or running:
            slots = max(1, sum(client.nthreads().values()))  # a restarting worker has none yet
            while queue and len(running) < slots:
                label, p, out = item = queue.pop(0)
                running[client.submit(run_point_task, task_spec, p, Path(out).resolve(), label, runner)] = item
            try:
                finished = distributed.wait(list(running), timeout=POLL_S, return_when="FIRST_COMPLETED").done
            except TimeoutError:
                continue
            for future in finished:
                label, p, out = running.pop(future)
                try:
                    row = future.result()
                except Exception as exc:  # the task failed (its workers died, it could not be sent): a failed point
                    row = {"key": point_key(p), "overrides": p, "device": spec["device"],
                           "file": str(Path(out).relative_to(spec["output"])),
                           "status": f"error: {type(exc).__name__}: {exc}"}
                write(label, row)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_sweep(spec, runner=None, log=None, workers: int | None = None, scheduler: str | None = None) -> list[dict]:
    """Run every point of ``spec`` that has no row yet; return the whole table.

    In this process, point after point, unless ``workers`` (a local Dask cluster of that many worker processes)
    or ``scheduler`` (the address of a running Dask scheduler) is given; then ``runner`` is pickled to the
    workers and the rows come in the order the points finish."""

    if workers is not None and scheduler is not None:
        raise CaseError("--workers and --scheduler: give one (a local cluster of N workers, or a running one)")
    if workers is not None and workers < 1:
        raise CaseError(f"--workers {workers}: expected at least 1 worker")
    if workers is not None or scheduler is not None:
        _import_distributed()  # before any point: a sweep without the extra stops here
    # before any point: each would record the same refusal (a running cluster's workers check their own devices)
    if scheduler is None and (problems := device_problems(spec["device"])):
        raise CaseError(problems)
    runner = runner or run
    log = log if log is not None else (lambda msg: print(msg, file=sys.stderr, flush=True))
    outdir = Path(spec["output"])
    (outdir / "runs").mkdir(parents=True, exist_ok=True)
    table = outdir / TABLE
    done = finished_keys(table)
    grid_keys = [k for axis in spec["grid"] for k in axis.split(",")]
    todo = points(spec)

    def write(label, row):  # this process is the table's only writer
        with table.open("a") as f:
            f.write(json.dumps(row, default=float) + "\n")
        log(f"{label} {row['status']}")

    pending = []
    for n, p in enumerate(todo, 1):
        key, label, out = point_key(p), f"[{n}/{len(todo)}]", outdir / "runs" / run_file_name(p, grid_keys)
        if key in done:
            log(f"{label} done already: {key}")
        elif workers is None and scheduler is None:
            log(f"{label} running: {key}")
            write(label, {"key": key, **run_point(spec, p, out, runner, log)})
        else:
            log(f"{label} queued: {key}")
            pending.append((label, p, out))
    if pending:
        _run_distributed(spec, pending, runner, log, write, workers, scheduler)
    return read_table(table)
