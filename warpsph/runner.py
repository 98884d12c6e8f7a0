"""The run driver: builds a case, steps it to ``time.end`` and writes the HDF5 file.

Between outputs the loop only enqueues device work (a CUDA graph replay per double step on
CUDA); it synchronises with the device only at probe flushes, snapshots and progress lines,
which is also where the time step is re-derived from the CFL condition and the run is
checked for non-finite values.
"""

from __future__ import annotations

import math
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import warp as wp

from .case import Case, CaseError
from .model import State
from .output import Writer
from .probes import ProbeSet
from .scenes import build_scene
from .schemes import get_scheme
from .solver import Solver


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

    @property
    def ns_per_particle_step(self) -> float:
        return 1e9 * self.wall_time_s / max(1, self.n_steps * self.n_particles)

    @property
    def summary(self) -> str:
        return (f"{self.status}: {self.n_particles} particles, {self.n_steps} steps (dt = {self.dt:.3e} s) to "
                f"t = {self.sim_time * 1e3:.4g} ms on {self.device}; wall time {self.wall_time_s:.2f} s, "
                f"{self.n_steps / max(self.wall_time_s, 1e-12):.0f} steps/s, "
                f"{self.ns_per_particle_step:.1f} ns per particle-step -> {self.path}")


def resolve_device(name: str):
    wp.config.quiet = True
    wp.init()
    if name == "cpu":
        return wp.get_device("cpu")
    if name.startswith("cuda"):
        if wp.get_cuda_device_count() == 0:
            raise CaseError(f"device {name!r}: no CUDA device is available on this machine (use --device cpu)")
        try:
            return wp.get_device(name)
        except (RuntimeError, ValueError) as exc:
            raise CaseError(f"device {name!r}: {exc}") from exc
    raise CaseError(f"device {name!r}: expected cpu, cuda or cuda:N")


def run(case: Case, device: str = "cpu", out=None, log=None, use_graph: bool | None = None) -> RunResult:
    """Run ``case`` on ``device`` and write ``out`` (default ``out/<name>.h5``)."""
    log = log if log is not None else (lambda msg: print(msg, file=sys.stderr, flush=True))
    dev = resolve_device(device)
    out = Path(out) if out else Path("out") / f"{case['case.name']}.h5"
    out.parent.mkdir(parents=True, exist_ok=True)

    s = case.data["solver"]
    t_cfg = case.data["time"]
    scheme = get_scheme(s["scheme"], s["muscl"])
    scene = build_scene(case, dev)
    model = scene.model
    solver = Solver(model, scheme, alpha=s["alpha"], delta=s["delta"], cfl=s["cfl"], bounds=scene.bounds,
                    use_graph=use_graph)
    a = model.state(v=scene.velocity)
    b = State(model.n_total, dev)
    b.assign(a)

    t_end, interval = t_cfg["end"], t_cfg["probe_interval"]
    n_rows = int(math.ceil((t_end + scene.time_origin) / interval)) + 2
    probes = ProbeSet(scene.probes, model, n_rows)
    writer = Writer(out, case, model, scheme.label, str(dev), scene.info, scene.time_origin)
    snap_every = t_cfg["snapshot_interval"] or math.inf

    dt_fixed = t_cfg["dt"]
    dt_cfl = solver.stable_dt(a)
    if dt_fixed > dt_cfl * 1.0001:
        log(f"warning: time.dt = {dt_fixed:.3e} s exceeds the CFL estimate {dt_cfl:.3e} s")

    def chunk(remaining):
        span = min(interval, remaining)
        if dt_fixed > 0:
            n = max(2, 2 * int(round(span / (2 * dt_fixed))))
            return n, dt_fixed
        n = max(2, 2 * int(math.ceil(span / (2 * dt_cfl) - 1e-9)))
        return n, span / n

    log(f"{case['case.name']}: {scheme.label}, {model.n_real} particles "
        f"({model.ghost_capacity} ghost slots), h = {model.h:.4g} m, dt(CFL) = {dt_cfl:.3e} s, device {dev}")
    t0 = _time.perf_counter()
    solver._warm_up(a)  # compile every kernel before the clock starts
    log(f"kernels ready in {_time.perf_counter() - t0:.1f} s")

    # the clock reads 0 at the scene's time origin (first contact for the wedge); time.end is
    # counted from there
    t_start = -scene.time_origin
    t, steps, dt = t_start, 0, 0.0
    probes.sample(a, t)
    writer.snapshot(a, t)
    next_snap = snap_every
    status = "ok"
    start = _time.perf_counter()
    last_report = start
    try:
        while t < t_end * (1 - 1e-9):
            n, dt = chunk(t_end - t)
            solver.set_dt(dt)
            solver.advance(a, b, n)
            t += n * dt
            steps += n
            probes.sample(a, t)
            if t >= next_snap * (1 - 1e-9) and t < t_end * (1 - 1e-9):
                writer.snapshot(a, t)
                next_snap += snap_every
            now = _time.perf_counter()
            if now - last_report >= t_cfg["progress_interval"]:
                last_report = now
                vals = probes.values()
                writer.probes(probes)
                if not np.all(np.isfinite(vals[-1])):
                    status = f"diverged: non-finite probe values at t = {t:.6g} s (step {steps})"
                    break
                if dt_fixed == 0:
                    dt_cfl = solver.stable_dt(a)
                if solver.ghosts.overflow():
                    raise CaseError(f"ghost capacity {model.ghost_capacity} exceeded at t = {t:.4g} s")
                rate = steps / (now - start)
                eta = (t_end - t) / max(t - t_start, 1e-30) * (now - start)
                log(f"t = {t * 1e3:8.4f} / {t_end * 1e3:.4f} ms  step {steps:8d}  {rate:8.0f} steps/s  ETA {eta:6.0f} s")
        wp.synchronize_device(dev)
        wall = _time.perf_counter() - start
        vals = probes.values()
        if status == "ok" and not np.all(np.isfinite(vals)):
            status = "diverged: non-finite probe values"
        writer.probes(probes)
        writer.snapshot(a, t)
        writer.finish(n_steps=steps, dt=dt, wall_time_s=wall, complete=True, status=status)
    finally:
        writer.close()
    result = RunResult(out, model.n_real, steps, wall, t, dt, str(dev), status)
    log(result.summary)
    return result
