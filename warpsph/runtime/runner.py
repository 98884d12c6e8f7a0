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
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import tempfile
import time as _time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import warp as wp

from warpsph.runtime import checkpoint as ckpt
from warpsph.runtime.case import Case, validate
from warpsph.runtime.guard import Guard
from warpsph.runtime.interrupt import Interrupts
from warpsph.runtime.output import Writer
from warpsph.runtime.probes import ProbeSet
from warpsph.scenes import build_scene
from warpsph.schema import CaseError
from warpsph.schemes import get_scheme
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
                f"t = {self.sim_time * 1e3:.4g} ms on {self.device}; wall time {self.wall_time_s:.2f} s, "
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


def _build(case: Case, dev, use_graph) -> _Sim:
    s = case.data["solver"]
    t_cfg = case.data["time"]
    scheme = get_scheme(s["scheme"], s["muscl"], s["gradient"], s["momentum"])
    scene = build_scene(case, dev)
    model = scene.model
    solver = Solver(model, scheme, alpha=s["alpha"], delta=s["delta"], cfl=s["cfl"], bounds=scene.bounds,
                    use_graph=use_graph, midpoint_gradients=s["midpoint_gradients"], fast_math=s["fast_math"],
                    integrator=s["integrator"])
    a = model.state(v=scene.velocity)
    b = State(model.n_total, dev)
    b.assign(a)
    n_rows = int(math.ceil((t_cfg["end"] + scene.time_origin) / t_cfg["probe_interval"])) + 2
    probes = ProbeSet(scene.probes, model, n_rows)
    guard = Guard(model, scene.bounds, solver.neighbours.radius, case["run.max_energy_growth"])
    return _Sim(case, scheme, model, solver, a, b, probes, guard, scene.info, scene.time_origin)


def _chunk(span: float, dt_fixed: float, dt_cfl: float):
    """(even number of steps, dt) covering ``span`` [s]: exactly with the CFL step, approximately with a fixed one."""
    if dt_fixed > 0:
        return max(2, 2 * int(round(span / (2 * dt_fixed)))), dt_fixed
    n = max(2, 2 * int(math.ceil(span / (2 * dt_cfl) - 1e-9)))
    return n, span / n


def _default_log(msg):
    print(msg, file=sys.stderr, flush=True)


def run(case: Case, device: str = "cpu", out=None, log=None, use_graph: bool | None = None) -> RunResult:
    """Run ``case`` on ``device`` and write ``out`` (default ``out/<name>.h5``)."""
    log = log if log is not None else _default_log
    dev = resolve_device(device)
    out = Path(out) if out else Path("out") / f"{case['case.name']}.h5"
    out.parent.mkdir(parents=True, exist_ok=True)
    sim = _build(case, dev, use_graph)
    t_cfg = case.data["time"]
    dt_cfl = sim.solver.stable_dt(sim.a)
    if t_cfg["dt"] > dt_cfl * 1.0001:
        log(f"warning: time.dt = {t_cfg['dt']:.3e} s exceeds the CFL estimate {dt_cfl:.3e} s")
    if t_cfg["dt"] > 0:  # a fixed step takes whole double steps per probe interval (`_chunk`)
        dt, interval = t_cfg["dt"], t_cfg["probe_interval"]
        n = _chunk(interval, dt, dt_cfl)[0]
        if abs(n * dt - interval) > 1e-6 * interval:
            log(f"warning: time.dt = {dt:.4g} s does not divide time.probe_interval = {interval:g} s into an even "
                f"number of steps: a probe every {n} steps, {n * dt:.6g} s (time.dt = {interval / n:.6g} s keeps "
                f"{interval:g} s)")
    snap_every = t_cfg["snapshot_interval"] or math.inf
    # the clock reads 0 at the scene's time origin (first contact for the wedge); time.end is
    # counted from there
    t0 = -sim.time_origin
    progress = ckpt.Progress(time=t0, dt_cfl=dt_cfl, next_snapshot=snap_every,
                             next_checkpoint=t_cfg["checkpoint_interval"] or snap_every)
    writer = Writer(out, case, sim.model, sim.scheme.label, str(dev), sim.info, sim.time_origin,
                    {"lanes": sim.solver.lanes, "fast_math": sim.solver.build.fast_math and dev.is_cuda,
                     "max_registers": sim.solver.build.max_registers or 0,
                     "one_material": sim.solver.build.one_material,
                     "pair_loops_per_step": sim.solver.pair_loops_per_step})
    log(f"{case['case.name']}: {sim.scheme.label}, {sim.model.n_real} particles "
        f"({sim.model.ghost_capacity} ghost slots), h = {sim.model.h:.4g} m, dt(CFL) = {dt_cfl:.3e} s, device {dev}"
        + f", {sim.solver.integrator} integrator"
        + ("" if sim.solver.midpoint_gradients == "fresh" else f" with {sim.solver.midpoint_gradients} gradients")
        + f", {sim.solver.pair_loops_per_step} pair loop{'s' if sim.solver.pair_loops_per_step > 1 else ''} a step"
        + (f", {sim.solver.lanes} threads per particle" if sim.solver.lanes > 1 else "")
        + (", fast math in the pair loops" if sim.solver.build.fast_math and dev.is_cuda else ""))
    sim.probes.sample(sim.a, t0)
    sim.guard.scan(sim.a, 0, t0)
    problem = sim.guard.check()
    if problem is None:
        writer.snapshot(sim.a, t0)
    return _loop(sim, writer, progress, out, str(dev), log, problem)


def _resumed_case(attrs, overrides) -> Case:
    stored = json.loads(attrs["case_data"])
    path = Path(attrs["case_path"]) if attrs.get("case_path") else None
    case = validate(stored, overrides, path, str(attrs["case"]))
    fixed = [f"--set {sec}.{k}: cannot change on --resume (only {', '.join(RESUME_KEYS)})"
             for sec, keys in case.data.items() for k, v in keys.items()
             if f"{sec}.{k}" not in RESUME_KEYS and stored.get(sec, {}).get(k, v) != v]
    if fixed:
        raise CaseError(fixed)
    return case


def resume(path, device: str | None = None, overrides: dict | None = None, log=None,
           use_graph: bool | None = None, problems: list | None = None) -> RunResult:
    """Continue the run in ``path`` from its last checkpoint, appending to the same file.

    ``device`` defaults to the one the run was started on; ``overrides`` may change only
    :data:`RESUME_KEYS` (e.g. a later ``time.end`` to extend a finished run). ``problems``
    found before (malformed ``--set`` items) are raised together with the overrides' and the device's.
    """
    problems = list(problems or [])
    log = log if log is not None else _default_log
    path = Path(path)
    if not path.is_file():
        raise CaseError(problems + [f"--resume: file not found: {path}"])
    try:
        with h5py.File(path, "r") as f:
            attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
            g = ckpt.latest(f)
            if g is None:
                raise CaseError(problems + [f"--resume {path}: the file holds no complete checkpoint"])
            progress = ckpt.read_progress(g)
            if "case_data" not in attrs:
                raise CaseError(problems + [f"--resume {path}: not a warpsph run file (no case_data attribute)"])
            status = str(attrs.get("status", ""))
            if status.startswith("failed"):
                raise CaseError(problems + [f"--resume {path}: the run failed ({status}); resuming would repeat it"])
            try:
                case = _resumed_case(attrs, overrides)
                if progress.time >= case["time.end"] * (1 - 1e-9):
                    problems.append(f"--resume {path}: the run already reached time.end = {case['time.end']:g} s "
                                    "(extend it with --set time.end=...)")
            except CaseError as exc:
                problems += exc.problems
            problems += device_problems(device or str(attrs["device"]))
            if problems:
                raise CaseError(problems)
            dev = resolve_device(device or str(attrs["device"]))
            sim = _build(case, dev, use_graph)
            ckpt.restore(g, sim.a)
            sim.b.assign(sim.a)
            rows = progress.n_probe_rows
            missing = [n for n in sim.probes.names if n not in f["probes"]]
            if missing:
                raise CaseError(f"--resume {path}: the file has no probe {', '.join(missing)} (written by an older "
                                "version); run the case again")
            sim.probes.restore(f["probes/time"][:rows],
                               np.stack([f["probes"][n][:rows] for n in sim.probes.names], axis=1))
    except OSError as exc:
        raise CaseError(problems + [f"--resume {path}: cannot read the file: {exc}"]) from exc
    sim.guard.load(progress.guard_samples, progress.guard_reference)
    writer = Writer.reopen(path, sim.model, progress)
    if overrides:
        writer.finish(case=case.text, case_data=json.dumps(case.data))
    log(f"{case['case.name']}: resuming {path} at t = {progress.time * 1e3:.6g} ms (step {progress.step}) "
        f"on {dev}, {sim.model.n_real} particles")
    return _loop(sim, writer, progress, path, str(dev), log, None)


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


def _loop(sim: _Sim, writer: Writer, pr: ckpt.Progress, out: Path, device: str, log, problem) -> RunResult:
    """Step from ``pr`` to ``time.end``; write outputs; stop on a guard failure or a signal."""
    hint = extrapolated_hint(sim.solver.midpoint_gradients) if sim.solver.integrator == "extrapolated" else ""
    t_cfg = sim.case.data["time"]
    t_end, interval, dt_fixed = t_cfg["end"], t_cfg["probe_interval"], t_cfg["dt"]
    snap_every = t_cfg["snapshot_interval"] or math.inf
    ckpt_every = t_cfg["checkpoint_interval"] or snap_every
    a, b, solver, probes, guard = sim.a, sim.b, sim.solver, sim.probes, sim.guard

    def save_checkpoint():
        writer.probes(probes)
        pr.n_probe_rows, pr.n_snapshots = len(probes.times), writer.n_snap
        pr.wall_time_s = wall_before + _time.perf_counter() - start
        pr.guard_samples, pr.guard_reference = guard.samples, guard.reference_energy()
        writer.checkpoint(a, pr)

    t0 = _time.perf_counter()
    solver._warm_up(a)  # compile every kernel before the clock starts
    log(f"kernels ready in {_time.perf_counter() - t0:.1f} s")
    status, signum = ("ok", 0) if problem is None else (f"failed: {problem}", 0)
    wall_before, step0, time0 = pr.wall_time_s, pr.step, pr.time
    start = last_report = _time.perf_counter()
    if problem is None and pr.step == 0:  # with the first snapshot: a run killed (SIGKILL) before its first
        save_checkpoint()                 # scheduled checkpoint resumes from the start
    try:
        with Interrupts() as stop:
            while problem is None and pr.time < t_end * (1 - 1e-9):
                n, pr.dt = _chunk(min(interval, t_end - pr.time), dt_fixed, pr.dt_cfl)
                solver.set_dt(pr.dt)
                solver.advance(a, b, n)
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
                problem = guard.check()
                if problem is None and solver.ghosts.overflow():
                    problem = f"ghost capacity {sim.model.ghost_capacity} exceeded at step {pr.step} (t = {pr.time:.6g} s)"
                if problem is None and (lost := solver.neighbours.overflow()):
                    problem = f"{lost}, at step {pr.step} (t = {pr.time:.6g} s)"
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
                    signum = stop.signum
                    status = (f"interrupted ({stop.name}) at t = {pr.time:.6g} s (step {pr.step}); "
                              f"checkpoint written, continue with: warpsph run --resume {out}")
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
    except BaseException as exc:
        if writer.f.id.valid:
            writer.finish(status=f"aborted: {type(exc).__name__}", complete=False)
        raise
    finally:
        writer.close()
    result = RunResult(out, sim.model.n_real, pr.step, wall, pr.time, pr.dt, device, status, signum,
                       solver.neighbours.rebuilds())
    log(result.summary)
    return result
