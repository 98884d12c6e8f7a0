"""The run driver: builds a case, steps it to ``time.end`` and writes the HDF5 file.

The loop advances one probe interval (a "chunk" of an even number of steps) at a time and
only enqueues device work: the steps (a CUDA graph replay per double step on CUDA), the
probe sample and the guard scan (:mod:`warpsph.runtime.guard`). It synchronises with the device only
at outputs: scheduled snapshots and checkpoints (simulated-time schedule), progress lines
(wall-clock) and the end. Every output first reads the guard and stops the run, keeping the
last good snapshot and checkpoint, if a scan failed.

Determinism: the CFL time step is re-derived only at scheduled snapshots and checkpoints,
never at the wall-clock progress lines, and a checkpoint stores the loop counters
(:class:`~warpsph.runtime.checkpoint.Progress`) exactly, so :func:`resume` continues a run along the
same sequence of steps as if it had never stopped (bit for bit on the CPU).

Bounded answers: a chunk whose steps take longer than :data:`PIECE_S` wall seconds is stepped in
pieces, with a look at the interrupt flag after each (a signal returns the state to the chunk's start
and checkpoints it); signals are caught from before the model is built, so one that comes while the
kernels compile ends the run cleanly too. Before anything is allocated, :func:`size_problems`
estimates memory, file size and steps and refuses a run beyond the machine (``size_check``).
Failed writes (:class:`~warpsph.runtime.output.WriteFailed`) stop the run with status
``write failed: ...`` (exit 3); the file keeps its last intact checkpoint.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import sys
import tempfile
import time as _time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import warp as wp

from warpsph.engine.neighbours import SKIN
from warpsph.physics.smoothing import SUPPORT
from warpsph.runtime import checkpoint as ckpt
from warpsph.runtime.case import Case, validate
from warpsph.runtime.guard import Guard
from warpsph.runtime.interrupt import Interrupts
from warpsph.runtime.output import (FORMAT, WriteFailed, Writer, case_crc, claim, lock_existing, open_h5,
                                    chunk_span, planned_snapshots, run_attrs)
from warpsph.runtime.probes import ProbeSet
from warpsph.scenes import build_scene
from warpsph.scenes.wedge import water_extent
from warpsph.schema import CaseError
from warpsph.schemes import get_scheme
from warpsph.sim.fields import NEIGHBOUR_GRADIENTS
from warpsph.sim.model import State
from warpsph.solver import Solver

#: case keys a resumed run may change (``--resume FILE --set time.end=...``)
RESUME_KEYS = ("time.end", "time.progress_interval")


@dataclass
class RunResult:
    path: Path
    n_particles: int
    n_steps: int
    wall_time_s: float
    sim_time: float
    dt: float
    device: str
    status: str
    signal: int = 0  #: the signal that interrupted the run, 0 if none
    list_builds: int = 0  #: neighbour-list builds in this (part of the) run

    @property
    def ns_per_particle_step(self) -> float:
        return 1e9 * self.wall_time_s / max(1, self.n_steps * self.n_particles)

    @property
    def summary(self) -> str:
        head = re.split(r":| at t = ", self.status, maxsplit=1)[0]  # ok, failed, interrupted (SIGTERM)
        return (f"{head}: {self.n_particles} particles, {self.n_steps} steps (dt = {self.dt:.3e} s) to "
                f"t = {self.sim_time * 1e3 + 0.0:.4g} ms on {self.device}; wall time {self.wall_time_s:.2f} s, "
                f"{self.n_steps / max(self.wall_time_s, 1e-12):.0f} steps/s, "
                f"{self.ns_per_particle_step:.1f} ns per particle-step, {self.list_builds} neighbour-list builds "
                f"-> {self.path}")


#: what Warp's native library prints (to the process's stderr, from C, whatever ``warp.config``
#: says) when it finds no CUDA driver: on a machine without a GPU every CPU run would open with it
NO_DRIVER_WARNING = "Could not find or load the NVIDIA CUDA driver"
_warp_ready = False


def init_warp():
    """``wp.init()`` without Warp's no-CUDA-driver warning; every other line it prints is passed on.

    Warp 1.19-1.20 has no setting for that line: ``warp.config.quiet`` and ``log_level`` cover its
    Python messages, but the driver probe in ``wp_init`` writes with ``fprintf(stderr)``. So stderr
    (file descriptor 2) goes to a temporary file while Warp initialises, and the lines are copied
    back without the warning. A ``--device cuda`` on such a machine is still refused, by
    :func:`device_problems`, which says that no driver was found.
    """
    global _warp_ready
    if _warp_ready:
        return
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable descriptor 2 (an embedding host): nothing to filter
        wp.init()
        _warp_ready = True
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            wp.init()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode(errors="replace")
    _warp_ready = True
    kept = "".join(line for line in text.splitlines(keepends=True) if NO_DRIVER_WARNING not in line)
    if kept:
        sys.stderr.write(kept)
        sys.stderr.flush()


def device_problems(name: str) -> list[str]:
    """Why ``name`` cannot run here (empty when it can). Initialises Warp; compiles nothing."""
    m = re.fullmatch(r"cpu|cuda(?::(\d+))?", name)
    if m is None:
        return [f"--device {name!r}: expected cpu, cuda or cuda:N"]
    init_warp()
    if name == "cpu":
        return []
    n = wp.get_cuda_device_count()
    if n == 0:
        why = "no NVIDIA CUDA driver was found" if wp.get_cuda_driver_version() is None else "no CUDA device was found"
        return [f"--device {name}: no CUDA device is available on this machine ({why}; use --device cpu)"]
    if m.group(1) is not None and int(m.group(1)) >= n:
        return [f"--device {name}: this machine has {n} CUDA device(s), cuda:0 to cuda:{n - 1}"]
    return []


def resolve_device(name: str):
    problems = device_problems(name)
    if problems:
        raise CaseError(problems)
    return wp.get_device(name)


@dataclass
class _Sim:
    """What one run steps, built the same way for a fresh run and for a resumed one."""

    case: Case
    scheme: object
    model: object
    solver: Solver
    a: State
    b: State
    probes: ProbeSet
    guard: Guard
    info: dict
    time_origin: float  #: simulated time [s] the output clock calls 0 (first contact for the wedge)
    start: State | None = None  #: the state at the start of a chunk stepped in pieces (an interrupt returns to it)


def _probe_rows(t_cfg: dict, time_origin: float) -> int:
    return int(math.ceil((t_cfg["end"] + time_origin) / t_cfg["probe_interval"])) + 2


def _build(case: Case, dev, use_graph) -> _Sim:
    s = case.data["solver"]
    t_cfg = case.data["time"]
    scheme = get_scheme(s["scheme"], s["muscl"], s["gradient"], s["momentum"])
    scene = build_scene(case, dev)
    model = scene.model
    solver = Solver(model, scheme, alpha=s["alpha"], delta=s["delta"], cfl=s["cfl"], bounds=scene.bounds,
                    artificial_stress=s["artificial_stress"],
                    use_graph=use_graph, midpoint_gradients=s["midpoint_gradients"], fast_math=s["fast_math"],
                    integrator=s["integrator"])
    a = model.state(v=scene.velocity)
    b = State(model.n_total, dev)
    b.assign(a)
    probes = ProbeSet(scene.probes, model, _probe_rows(t_cfg, scene.time_origin))
    guard = Guard(model, scene.bounds, solver.neighbours.radius, case["run.max_energy_growth"])
    return _Sim(case, solver.scheme, model, solver, a, b, probes, guard, scene.info, scene.time_origin)


def _build_attrs(sim: _Sim, dev) -> dict:
    return {"lanes": sim.solver.lanes, "fast_math": sim.solver.build.fast_math and dev.is_cuda,
            "max_registers": sim.solver.build.max_registers or 0, "one_material": sim.solver.build.one_material,
            "pair_loops_per_step": sim.solver.pair_loops_per_step}


def _chunk(span: float, dt_fixed: float, dt_cfl: float):
    """(even number of steps, dt) covering ``span`` [s]: exactly with the CFL step, approximately with a fixed one."""
    if dt_fixed > 0:
        return max(2, 2 * int(round(span / (2 * dt_fixed)))), dt_fixed
    n = max(2, 2 * int(math.ceil(span / (2 * dt_cfl) - 1e-9)))
    return n, span / n


def _default_log(msg):
    print(msg, file=sys.stderr, flush=True)


# -- size check ----------------------------------------------------------------------------------

#: a run that needs more steps than this is refused unless ``size_check=False`` (``--no-size-check``)
MAX_STEPS = 100_000_000
#: State bytes per particle slot: the 40-byte record (x, v, rho, p, S) plus u and e
STATE_BYTES = 40 + 8 + 4
#: probe columns the estimate allows for (a scene's probes plus the fluid-pressure denominators)
PROBE_COLUMNS = 8


def _particle_estimate(data: dict) -> int | None:
    """Particles of a case from its geometry, before anything is built (the builders' lattices, to a few
    per cent); None for a scene it does not know."""
    scene, g, s = data["case"]["scene"], data.get("geometry", {}), data["solver"]
    try:
        if scene == "beam":
            dx = g["thickness"] / g["resolution"]
            layers = g["clamp_layers"] or math.ceil(SUPPORT * s["h_over_dx"]) if g["clamp"] == "particles" else 0
            return int((round(g["length"] / dx) + layers + 4) * g["resolution"])
        if scene == "wedge":
            dx = g["thickness"] / g["resolution"]
            h = s["h_over_dx"] * dx
            solid = round(g["length"] / math.cos(math.radians(g["deadrise"])) / dx) * g["resolution"]
            t_c = g["gap"] * dx / data["motion"]["velocity"]
            X, D = water_extent(g["length"], data["fluid"]["sound_speed"], t_c + data["time"]["end"], h)
            X, D = g["water_width"] or X, g["water_depth"] or D
            return int(solid + math.ceil(X / dx) * math.ceil(D / dx))
        if scene == "rings":
            dx = (g["outer_radius"] - g["inner_radius"]) / g["resolution"]
            return int(2 * math.pi * (g["outer_radius"] ** 2 - g["inner_radius"] ** 2) / dx ** 2 * 1.05) + 8
    except (KeyError, TypeError, ZeroDivisionError, OverflowError, ValueError):
        return None
    return None


def _slot_bytes(data: dict) -> int:
    """Device bytes per particle slot the solver allocates: the States (the run's two, the midpoint, the
    extrapolated integrator's second, the compile step's two copies), the rates, the gradient scratch, the
    model's constants, the neighbour list (twice the largest initial count plus 8 entries) and grid."""
    s = data["solver"]
    extrapolated = s["integrator"] == "extrapolated"
    states = 2 + 1 + int(extrapolated) + 2
    grads = sum(wp.types.type_size_in_bytes(dt) for _, _, dt in NEIGHBOUR_GRADIENTS) + 16
    scratch = grads * (2 if s["midpoint_gradients"] == "previous_step" else 1)
    reach = (SUPPORT + SKIN) * s["h_over_dx"]  # list radius in particle spacings
    listed = 2 * math.ceil(math.pi * reach * reach) + 8
    cell_cap = 2 * math.ceil(reach * reach) + 8
    grid = 4 * (cell_cap + 1) * 4 / (reach * reach)  # cells of side reach, the box a quarter full
    return int(states * STATE_BYTES + 32 + scratch + 28 + 12 + 4 * listed + grid + 16)


def _available(dev) -> tuple[int | None, int | None]:
    """(bytes the device can still allocate, bytes of host memory available); None where unknown."""
    host = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    host = int(line.split()[1]) * 1024
    except OSError:
        try:
            host = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            host = None
    if not dev.is_cuda:
        return host, host
    try:
        return int(dev.free_memory), host
    except (AttributeError, RuntimeError):
        return None, host


def _gb(b: float) -> str:
    return f"{b / 1e9:.3g} GB"


def size_problems(data: dict, dev, out: Path, n_particles: int | None = None, dt: float | None = None,
                  t_from: float = 0.0, n_snapshots: int | None = None) -> list[str]:
    """Why a run of the validated ``data`` on ``dev`` is too big to start: device or host memory
    (particles × bytes per slot, probe rows), the run file against the free disk space, the number of
    steps (with ``dt``). ``n_particles`` defaults to the geometry's estimate; ``t_from`` is where a resumed
    run continues. Empty when it fits (or where nothing is known)."""
    t_cfg = data["time"]
    problems = []
    hint = " (--no-size-check, size_check=False, runs it anyway)"
    n = n_particles if n_particles is not None else _particle_estimate(data)
    rows = int(math.ceil(t_cfg["end"] / t_cfg["probe_interval"])) + 2
    probe_dev = rows * PROBE_COLUMNS * 4
    probe_host = rows * PROBE_COLUMNS * 8 * 3  # the float64 values, their copy for the file, the file's chunk
    if n_snapshots is None:
        every = t_cfg["snapshot_interval"] or math.inf
        n_snapshots = 2 + (int((t_cfg["end"] - t_from) / every) if math.isfinite(every) else 0)
    dev_free, host_free = _available(dev)
    if n is not None:
        per = _slot_bytes(data)
        device_bytes = n * per + probe_dev
        host_bytes = n * 400 + probe_host + (device_bytes if not dev.is_cuda else 0)
        what = f"{n:,} particles x {per} bytes + {rows:,} probe rows"
        if dev_free is not None and device_bytes > dev_free:
            problems.append(f"the run needs about {_gb(device_bytes)} of {dev} memory ({what}), more than the "
                            f"{_gb(dev_free)} available{hint}")
        elif host_free is not None and host_bytes > host_free:
            problems.append(f"the run needs about {_gb(host_bytes)} of host memory ({n:,} particles, {rows:,} probe "
                            f"rows), more than the {_gb(host_free)} available{hint}")
        file_bytes = n * (72 * n_snapshots + 2 * STATE_BYTES * 1.1) + rows * PROBE_COLUMNS * 8
        try:
            free = shutil.disk_usage(out.parent if out.parent.exists() else Path.cwd()).free
        except OSError:
            free = None
        if free is not None and file_bytes > free:
            problems.append(f"the run file {out} needs about {_gb(file_bytes)} ({n:,} particles, {n_snapshots} "
                            f"snapshots, 2 checkpoints), more than the {_gb(free)} free on its disk{hint}")
    elif host_free is not None and probe_dev + probe_host > host_free:
        problems.append(f"time.end / time.probe_interval = {rows:,} probe rows need about "
                        f"{_gb(probe_dev + probe_host)}, more than the {_gb(host_free)} available{hint}")
    if dt is not None and dt > 0:
        steps = (t_cfg["end"] - t_from) / dt
        if steps > MAX_STEPS:
            ps = f", {steps * n:.3g} particle-steps" if n else ""
            problems.append(f"the run needs about {steps:.3g} steps (time.end = {t_cfg['end']:g} s at dt = {dt:.3g} s"
                            f"{ps}), more than the limit of {MAX_STEPS:.0e}: check the material (a tiny density or a "
                            f"huge modulus makes the acoustic step tiny) or time.dt{hint}")
    return problems


# -- running ---------------------------------------------------------------------------------------

def _protected(case: Case) -> list[Path]:
    """The files a run never writes over: the case file and its hooks file."""
    out = []
    if case.path is not None:
        out.append(Path(case.path))
        hooks = case.data["case"].get("hooks")
        if hooks:
            out.append(Path(case.path).parent / hooks)
    return out


def run(case: Case, device: str = "cpu", out=None, log=None, use_graph: bool | None = None,
        overwrite: bool = False, size_check: bool = True) -> RunResult:
    """Run ``case`` on ``device`` and write ``out`` (default ``out/<name>.h5``).

    Refused before anything is written (CaseError): an ``out`` another process holds open, the case
    file or its hooks file, a finished run or a file that is not a run unless ``overwrite``, and with
    ``size_check`` a run whose memory, file or step count is beyond what the machine can do
    (:func:`size_problems`). WriteFailed if the file cannot be created."""
    log = log if log is not None else _default_log
    dev = resolve_device(device)
    out = Path(out) if out else Path("out") / f"{case['case.name']}.h5"
    if size_check and (problems := size_problems(case.data, dev, out)):
        raise CaseError(problems)
    out.parent.mkdir(parents=True, exist_ok=True)
    lock_fd = claim(out, overwrite, _protected(case))
    try:
        with Interrupts() as stop:  # from here on a signal ends the run cleanly, compilation included
            sim = _build(case, dev, use_graph)
            t_cfg = case.data["time"]
            dt_cfl = sim.solver.stable_dt(sim.a)
            if size_check and (problems := size_problems(case.data, dev, out, sim.model.n_total,
                                                         t_cfg["dt"] or dt_cfl)):
                raise CaseError(problems)
            if t_cfg["dt"] > dt_cfl * 1.0001:
                log(f"warning: time.dt = {t_cfg['dt']:.3e} s exceeds the CFL estimate {dt_cfl:.3e} s")
            if t_cfg["dt"] > 0:  # a fixed step takes whole double steps per probe interval (`_chunk`)
                dt, interval = t_cfg["dt"], t_cfg["probe_interval"]
                n = _chunk(interval, dt, dt_cfl)[0]
                if abs(n * dt - interval) > 1e-6 * interval:
                    log(f"warning: time.dt = {dt:.4g} s does not divide time.probe_interval = {interval:g} s into an "
                        f"even number of steps: a probe every {n} steps, {n * dt:.6g} s (time.dt = {interval / n:.6g} s "
                        f"keeps {interval:g} s)")
            snap_every = t_cfg["snapshot_interval"] or math.inf
            # the clock reads 0 at the scene's time origin (first contact for the wedge); time.end is
            # counted from there
            t0 = -sim.time_origin
            progress = ckpt.Progress(time=t0, dt_cfl=dt_cfl, next_snapshot=snap_every,
                                     next_checkpoint=t_cfg["checkpoint_interval"] or snap_every)
            sim.probes.sample(sim.a, t0)
            sim.guard.scan(sim.a, 0, t0)
            problem = sim.guard.check()
            n_snap = 1 + planned_snapshots(t0, t_cfg["end"], t_cfg["probe_interval"], t_cfg["dt"], snap_every,
                                           progress.next_snapshot)

            def initial(writer):  # the start, written before the file takes its name: every run file resumes
                writer.snapshot(sim.a, t0)
                progress.n_probe_rows, progress.n_snapshots = len(sim.probes.times), writer.n_snap
                progress.guard_samples, progress.guard_reference = sim.guard.samples, sim.guard.reference_energy()
                writer.checkpoint(sim.a, progress)

            writer = Writer.create(out, case, sim.model, sim.scheme.label, str(dev), sim.info, sim.time_origin,
                                   _build_attrs(sim, dev), sim.probes, sim.a, n_snap, lock_fd,
                                   initial=initial if problem is None else None)
            lock_fd = None
            log(f"{case['case.name']}: {sim.scheme.label}, {sim.model.n_real} particles "
                f"({sim.model.ghost_capacity} ghost slots), h = {sim.model.h:.4g} m, dt(CFL) = {dt_cfl:.3e} s, device {dev}"
                + f", {sim.solver.integrator} integrator"
                + ("" if sim.solver.midpoint_gradients == "fresh" else f" with {sim.solver.midpoint_gradients} gradients")
                + f", {sim.solver.pair_loops_per_step} pair loop{'s' if sim.solver.pair_loops_per_step > 1 else ''} a step"
                + (f", {sim.solver.lanes} threads per particle" if sim.solver.lanes > 1 else "")
                + (", fast math in the pair loops" if sim.solver.build.fast_math and dev.is_cuda else ""))
            return _loop(sim, writer, progress, out, str(dev), log, problem, stop)
    finally:
        if lock_fd is not None:
            os.close(lock_fd)


def _resumed_case(attrs, overrides) -> Case:
    stored = json.loads(attrs["case_data"])
    path = Path(attrs["case_path"]) if attrs.get("case_path") else None
    # the state comes from the checkpoint: no hook file is imported or run
    case = validate(stored, overrides, path, str(attrs["case"]), hooks=False)
    fixed = [f"--set {sec}.{k}: cannot change on --resume (only {', '.join(RESUME_KEYS)})"
             for sec, keys in case.data.items() for k, v in keys.items()
             if f"{sec}.{k}" not in RESUME_KEYS and stored.get(sec, {}).get(k, v) != v]
    if fixed:
        raise CaseError(fixed)
    return case


def _stored_case_problem(path, attrs) -> str | None:
    """Why the stored case of a run file cannot be trusted: unreadable, or not what its checksum says."""
    missing = [k for k in ("case", "case_data", "case_path", "case_crc32") if k not in attrs]
    if missing:
        return (f"--resume {path}: the stored case cannot be read ({', '.join(missing)} damaged or missing); "
                "run the case again")
    if case_crc(str(attrs["case"]), str(attrs["case_data"]), str(attrs["case_path"])) != int(attrs["case_crc32"]):
        return (f"--resume {path}: the stored case (attributes case, case_data, case_path) does not match its "
                "checksum: it was edited or damaged, and resuming would run another case; run the case again")
    try:
        json.loads(attrs["case_data"])
    except json.JSONDecodeError:
        return f"--resume {path}: the stored case_data is not JSON (damaged); run the case again"
    return None


def resume(path, device: str | None = None, overrides: dict | None = None, log=None,
           use_graph: bool | None = None, problems: list | None = None, size_check: bool = True) -> RunResult:
    """Continue the run in ``path`` from its newest intact checkpoint, in the same file.

    ``device`` defaults to the one the run was started on; ``overrides`` may change only
    :data:`RESUME_KEYS` (e.g. a later ``time.end`` to extend a finished run). ``problems``
    found before (malformed ``--set`` items) are raised together with the overrides' and the device's.
    The checkpoint slots are verified (checksums); a damaged newest one falls back to the other. The
    file is continued in place, or, where its layout must change (a later ``time.end``, an override,
    an unreadable attribute), rebuilt beside it and renamed onto it."""
    problems = list(problems or [])
    log = log if log is not None else _default_log
    path = Path(path)
    if not path.is_file():
        raise CaseError(problems + [f"--resume: file not found: {path}"])
    if not h5py.is_hdf5(path):
        raise CaseError(problems + [f"--resume {path}: not an HDF5 file (a warpsph run file is)"])
    lock_fd = lock_existing(path, write=True)
    try:
        with Interrupts() as stop:
            try:
                with open_h5(path, "r") as f:
                    attrs = run_attrs(f)
                    if "case_data" not in attrs and "case_data" not in attrs["_unreadable"]:
                        raise CaseError(problems + [f"--resume {path}: not a warpsph run file (no case_data attribute)"])
                    if attrs.get("format") != FORMAT:
                        raise CaseError(problems + [f"--resume {path}: written by an older version of warpsph (a file "
                                                    "layout without checksums); run the case again"])
                    bad_case = _stored_case_problem(path, attrs)
                    if bad_case:
                        raise CaseError(problems + [bad_case])
                    status = str(attrs.get("status", ""))
                    if status.startswith("failed"):
                        raise CaseError(problems + [f"--resume {path}: the run failed ({status}); resuming would "
                                                    "repeat it"])
                    try:
                        names = json.loads(f["probes"].attrs.get("names", "[]"))
                    except (KeyError, OSError, ValueError):
                        names = []
                    missing = [n for n in names if n not in f["probes"]]
                    if missing:
                        raise CaseError(problems + [f"--resume {path}: the file has no probe {', '.join(missing)} "
                                                    "(removed or written by an older version); run the case again"])
                    slots = ckpt.usable(f)
                    good = next((r for r in slots if r[1] is not None), None)
                    if good is None:
                        why = "; ".join(p for _, _, p in slots) or "none was written"
                        raise CaseError(problems + [f"--resume {path}: the file holds no intact checkpoint ({why})"])
                    slot, (progress, arrays), _ = good
                    slot = slot.name  # the group's path: the file closes below
                    damaged = [(g.name.rsplit("/", 1)[-1], p) for g, ok, p in slots
                               if ok is None and "never written" not in p]
                    finished = False  # killed after its last checkpoint, before its status said ok
                    try:
                        case = _resumed_case(attrs, overrides)
                        if progress.time >= case["time.end"] * (1 - 1e-9):
                            if status == "ok" or overrides:
                                problems.append(f"--resume {path}: the run already reached time.end = "
                                                f"{case['time.end']:g} s (extend it with --set time.end=...)")
                            finished = True
                    except CaseError as exc:
                        problems += exc.problems
                    problems += device_problems(device or str(attrs.get("device", "cpu")))
                    if problems:
                        raise CaseError(problems)
                    rows = progress.n_probe_rows
                    stored_rows = {k: f["probes"][k][:rows] for k in f["probes"]}
                    groups = len(f["snapshots"])
                    row_capacity = min(ds.maxshape[0] or 0 for ds in f["probes"].values())
            except OSError as exc:
                raise CaseError(problems + [f"--resume {path}: cannot read the file: {exc}"]) from exc
            dev = resolve_device(device or str(attrs["device"]))
            t_cfg = case.data["time"]
            snap_every = t_cfg["snapshot_interval"] or math.inf
            n_snap = progress.n_snapshots + (0 if finished else planned_snapshots(
                progress.time, t_cfg["end"], t_cfg["probe_interval"], t_cfg["dt"], snap_every, progress.next_snapshot))
            if size_check and (problems := size_problems(case.data, dev, path, None, None, progress.time, n_snap)):
                raise CaseError(problems)
            for name, why in damaged:
                log(f"warning: {why}; resuming from checkpoint {slot.rsplit('/', 1)[-1]} "
                    f"(t = {progress.time * 1e3:.6g} ms)")
            sim = _build(case, dev, use_graph)
            if size_check and (problems := size_problems(case.data, dev, path, sim.model.n_total,
                                                         t_cfg["dt"] or progress.dt_cfl, progress.time, n_snap)):
                raise CaseError(problems)
            ckpt.restore(arrays, sim.a)
            sim.b.assign(sim.a)
            missing = [n for n in sim.probes.names if n not in stored_rows]
            if missing:
                raise CaseError(f"--resume {path}: the file has no probe {', '.join(missing)} (written by an older "
                                "version); run the case again")
            sim.probes.restore(stored_rows["time"], np.stack([stored_rows[n] for n in sim.probes.names], axis=1))
            sim.guard.load(progress.guard_samples, progress.guard_reference)
            rebuild = bool(overrides) or attrs["_unreadable"] or n_snap > groups \
                or sim.probes.buf.shape[0] > row_capacity
            if rebuild:
                writer = Writer.create(path, case, sim.model, sim.scheme.label, str(dev), sim.info, sim.time_origin,
                                       _build_attrs(sim, dev), sim.probes, sim.a, n_snap, lock_fd,
                                       copy_from=(path, progress, slot))
            else:
                fd, lock_fd = lock_fd, None  # the writer holds it from here on, and closes it
                writer = Writer.reopen(path, sim.model, progress, fd, [n for n, _ in damaged])
            lock_fd = None
            if finished:
                return _finish_finished(writer, path, progress, sim, str(dev), log)
            log(f"{case['case.name']}: resuming {path} at t = {progress.time * 1e3 + 0.0:.6g} ms (step {progress.step}) "
                f"on {dev}, {sim.model.n_real} particles" + (" (file rebuilt)" if rebuild else ""))
            return _loop(sim, writer, progress, path, str(dev), log, None, stop)
    finally:
        if lock_fd is not None:
            os.close(lock_fd)


def _finish_finished(writer: Writer, path: Path, progress: ckpt.Progress, sim: _Sim, device: str, log) -> RunResult:
    """A run whose last checkpoint is its end (the end's snapshot and probe rows are written before it) but
    whose status was not yet ``ok`` when it stopped: write that status, as the run would have."""
    try:
        writer.finish(n_steps=progress.step, dt=progress.dt, wall_time_s=progress.wall_time_s, complete=True,
                      status="ok")
    finally:
        writer.close()
    log(f"{path}: the run had reached its end (t = {progress.time * 1e3:.6g} ms) when it stopped; status set to ok")
    return RunResult(path, sim.model.n_real, progress.step, progress.wall_time_s, progress.time, progress.dt, device,
                     "ok")


def _progress_line(pr: ckpt.Progress, t_end: float, steps: int, span: float, elapsed: float) -> str:
    """Simulated time, step, speed and ETA; ``steps`` and ``span`` [s] were done in ``elapsed`` wall seconds."""
    eta = (t_end - pr.time) / max(span, 1e-30) * elapsed
    return (f"t = {pr.time * 1e3:8.4f} / {t_end * 1e3:.4f} ms  step {pr.step:8d}  "
            f"{steps / max(elapsed, 1e-12):8.0f} steps/s  ETA {eta:6.0f} s")


def extrapolated_hint(midpoint_gradients: str) -> str:
    """Appended to a failure found during the steps of the extrapolated integrator (its thinner stability
    margin); with fresh gradients it also names previous_step, which widens the MUSCL variants' margin."""
    widen = ("" if midpoint_gradients == "previous_step" else
             "; with riemann_p + pu or riemann_sigma + MUSCL, solver.midpoint_gradients = 'previous_step' "
             "widens it (to CFL 0.63 on the beam; the wedge runs at 0.3)")
    return ("; if the run went unstable: solver.integrator = 'extrapolated' is stable to about 60 % of the "
            f"midpoint integrator's Courant number{widen}; else lower solver.cfl or set a fixed time.dt, or use "
            "solver.integrator = 'midpoint' (docs/results.md, 'Largest stable CFL')")


#: wall seconds a piece of a step chunk may take: the loop looks at the interrupt flag after each piece
PIECE_S = 0.5


class _Pace:
    """Wall seconds per double step, measured where the device was waited for (CPU launches always are)."""

    def __init__(self, dev):
        self.per_pair = None
        self.cuda = dev.is_cuda

    def pieces(self, pairs: int) -> int:
        """How many double steps the next piece of a chunk of ``pairs`` takes."""
        if self.per_pair is None:
            return 1
        return max(1, min(pairs, int(PIECE_S / max(self.per_pair, 1e-12))))


def _double_steps(solver: Solver, a: State, b: State, k0: int, k1: int, last: bool):
    """Double steps ``k0`` to ``k1`` of one ``Solver.advance`` call of more than ``k1`` double steps, as that call
    takes them: ``advance`` itself from the first (its list test, its graph capture), then the same launches
    (the replays of the same graphs, or ``_double_step`` without its first-step work); ``last``: the call's last
    piece, after which the leapfrog synchronises the velocity (so that how a chunk is cut leaves the run as it is)."""
    leapfrog = solver.integrator == "leapfrog"
    if k0 == 0:
        solver.advance(a, b, 2 * k1, synchronise=last)
        return
    if not solver.use_graph:
        for k in range(k0, k1):
            solver._double_step(a, b, first=False, check=False)
    else:
        kinds = (True,) if solver.integrator == "midpoint" else (True, False)
        graphs = [solver._graphs[(id(a), id(b), first)] for first in kinds]
        for k in range(k0, k1):
            wp.capture_launch(graphs[min(k, len(graphs) - 1)])
    if leapfrog and last:
        solver.leapfrog_end(a)


def _advance(sim: _Sim, n: int, stop, pace: _Pace) -> bool:
    """``n`` steps from ``sim.a``, in pieces of at most about :data:`PIECE_S` wall seconds with a look at the
    interrupt flag after each, so that a signal is answered within a piece even when one probe interval takes
    hours. Interrupted inside the chunk: ``sim.a`` is set back to the chunk's start and False returned (the
    checkpoint then holds that start, from which the chunk is stepped again on ``--resume``)."""
    solver, a, b = sim.solver, sim.a, sim.b
    pairs = n // 2
    if pace.per_pair is not None and pace.per_pair * pairs <= PIECE_S:
        t = _time.perf_counter()
        solver.advance(a, b, n)
        if not pace.cuda:  # launches on the CPU return when done: a measurement
            pace.per_pair = (_time.perf_counter() - t) / pairs
        return True
    if sim.start is None:
        sim.start = State(sim.model.n_total, sim.model.device)
    sim.start.assign(a)
    done = 0
    while done < pairs:
        m = pace.pieces(pairs - done) if done else 1  # the first double step alone: it may compile or capture
        t = _time.perf_counter()
        _double_steps(solver, a, b, done, done + m, last=done + m >= pairs)
        wp.synchronize_device(sim.model.device)
        elapsed = _time.perf_counter() - t
        if done:  # the first piece may hold a graph capture
            pace.per_pair = elapsed / m
        elif pace.per_pair is None:
            pace.per_pair = elapsed
        done += m
        if stop.signum and done < pairs:
            a.assign(sim.start)
            return False
    return True


def _loop(sim: _Sim, writer: Writer, pr: ckpt.Progress, out: Path, device: str, log, problem, stop) -> RunResult:
    """Step from ``pr`` to ``time.end``; write outputs; stop on a guard failure, a signal or a failed write.
    The file holds a checkpoint at ``pr`` (a fresh run's start is written with the file, before the kernels
    compile, so that a run stopped while they compile resumes from its start)."""
    hint = extrapolated_hint(sim.solver.midpoint_gradients) if sim.solver.integrator == "extrapolated" else ""
    t_cfg = sim.case.data["time"]
    t_end, interval, dt_fixed = t_cfg["end"], t_cfg["probe_interval"], t_cfg["dt"]
    snap_every = t_cfg["snapshot_interval"] or math.inf
    ckpt_every = t_cfg["checkpoint_interval"] or snap_every
    a, solver, probes, guard = sim.a, sim.solver, sim.probes, sim.guard
    pace = _Pace(solver.model.device)
    wall_before, step0, time0 = pr.wall_time_s, pr.step, pr.time
    start = last_report = _time.perf_counter()
    status, signum = ("ok", 0) if problem is None else (f"failed: {problem}", 0)
    last_good = pr.time  #: time of the newest checkpoint in the file

    def save_checkpoint():
        nonlocal last_good
        writer.probes(probes)
        pr.n_probe_rows, pr.n_snapshots = len(probes.times), writer.n_snap
        pr.wall_time_s = wall_before + _time.perf_counter() - start
        pr.guard_samples, pr.guard_reference = guard.samples, guard.reference_energy()
        writer.checkpoint(a, pr)
        last_good = pr.time

    def health():
        """The guard's diagnostic, or an exceeded capacity (ghost slots, neighbour list, grid cells); None if fine."""
        found = guard.check()
        if found is None and solver.ghosts.overflow():
            found = f"ghost capacity {sim.model.ghost_capacity} exceeded at step {pr.step} (t = {pr.time:.6g} s)"
        if found is None and (lost := solver.neighbours.overflow()):
            found = f"{lost}, at step {pr.step} (t = {pr.time:.6g} s)"
        return found

    def interrupted_status():
        return (f"interrupted ({stop.name}) at t = {pr.time + 0.0:.6g} s (step {pr.step}); "
                f"checkpoint written, continue with: warpsph run --resume {out}")

    wall = wall_before
    try:
        t0 = _time.perf_counter()
        solver._warm_up(a)  # compile every kernel before the clock starts
        log(f"kernels ready in {_time.perf_counter() - t0:.1f} s")
        start = last_report = _time.perf_counter()
        if stop.signum and problem is None:  # a signal while the kernels compiled: the checkpoint is the start
            signum, status = stop.signum, interrupted_status()
        while problem is None and not signum and pr.time < t_end * (1 - 1e-9):
            n, dt = _chunk(chunk_span(interval, t_end, pr.time), dt_fixed, pr.dt_cfl)
            solver.set_dt(dt)
            if not _advance(sim, n, stop, pace):  # interrupted inside the chunk: a is back at its start
                problem = health()  # the scans since the last output, as at any output
                if problem is not None:
                    status = f"failed: {problem}{hint}"
                    break
                save_checkpoint()
                signum, status = stop.signum, interrupted_status()
                break
            pr.dt = dt
            pr.time += n * pr.dt
            pr.step += n
            probes.sample(a, pr.time)
            guard.scan(a, pr.step, pr.time)
            before_end = pr.time < t_end * (1 - 1e-9)
            due_snap = before_end and pr.time >= pr.next_snapshot * (1 - 1e-9)
            due_ckpt = before_end and pr.time >= pr.next_checkpoint * (1 - 1e-9)
            now = _time.perf_counter()
            due_report = now - last_report >= t_cfg["progress_interval"]
            interrupted = before_end and stop.signum
            if not (due_snap or due_ckpt or due_report or interrupted):
                continue
            problem = health()
            if problem is not None:
                status = f"failed: {problem}{hint}"
                break
            if due_snap:
                writer.snapshot(a, pr.time)
                pr.next_snapshot += snap_every
            if due_ckpt:
                pr.next_checkpoint += ckpt_every
            if (due_snap or due_ckpt) and dt_fixed == 0:
                pr.dt_cfl = solver.stable_dt(a)
            if due_ckpt or interrupted:
                save_checkpoint()
            if interrupted:
                signum, status = stop.signum, interrupted_status()
                break
            if due_report:
                last_report = now
                writer.probes(probes)
                log(_progress_line(pr, t_end, pr.step - step0, pr.time - time0, now - start))
        if problem is None and not signum:
            problem = guard.check()
            status = "ok" if problem is None else f"failed: {problem}{hint}"
        wp.synchronize_device(solver.model.device)
        wall = wall_before + _time.perf_counter() - start
        writer.probes(probes)
        if status == "ok":
            writer.snapshot(a, pr.time)
            # an end on the output schedule counts as that output, so a resume with a later
            # time.end continues exactly as an uninterrupted run (no second snapshot, same dt)
            on_schedule = False
            if pr.time >= pr.next_snapshot * (1 - 1e-9):
                pr.next_snapshot, on_schedule = pr.next_snapshot + snap_every, True
            if pr.time >= pr.next_checkpoint * (1 - 1e-9):
                pr.next_checkpoint, on_schedule = pr.next_checkpoint + ckpt_every, True
            if on_schedule and dt_fixed == 0:
                pr.dt_cfl = solver.stable_dt(a)
            save_checkpoint()
        else:
            log(f"warpsph: {status}")
        writer.finish(n_steps=pr.step, dt=pr.dt, wall_time_s=wall, complete=status == "ok", status=status)
    except WriteFailed as exc:
        wall = wall_before + _time.perf_counter() - start
        status = (f"write failed: {exc}; the run stopped, the checkpoint at t = {last_good + 0.0:.6g} s is intact: "
                  f"continue with: warpsph run --resume {out}")
        log(f"warpsph: {status}")
        writer.finish(status=status, complete=False)  # best effort: the disk may take it
    except BaseException as exc:
        if writer.failed is None and writer.f is not None and writer.f.id.valid:
            try:
                writer.finish(status=f"aborted: {type(exc).__name__}", complete=False)
            except WriteFailed:
                pass
        raise
    finally:
        try:
            writer.close()
        except WriteFailed as exc:
            status = f"write failed: {exc}"
    result = RunResult(out, sim.model.n_real, pr.step, wall, pr.time, pr.dt, device, status, signum,
                       solver.neighbours.rebuilds())
    log(result.summary)
    return result
