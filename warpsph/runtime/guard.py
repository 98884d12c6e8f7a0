"""Run guard: detects a run going wrong with one cheap device pass per probe interval.

After every probe interval :meth:`Guard.scan` launches one kernel over the real particles
and one single-thread kernel; together they flag

* non-finite values of ``x``, ``v``, ``rho``, ``p`` or ``S`` (NaN or Inf);
* particles outside the domain box: the scene's neighbour-grid bounds widened by
  ``MARGIN_CELLS`` grid cells (2h each) — beyond them the hash grid wraps and the pairs
  are no longer found efficiently, and unused ghost slots are parked there;
* runaway kinetic energy of the free particles: above ``max_energy_growth`` times the
  largest value seen in the first ``REFERENCE_SAMPLES`` scans (the initial state is the
  first scan); off when the growth factor is 0 or the reference is zero (a case that starts
  at rest has no meaningful reference).

For each check the device keeps the step at which it first failed, how many particles
failed then and up to ``N_INDICES`` of their indices. Nothing is read back until
:meth:`Guard.check`, which the runner calls where it synchronises anyway (snapshots,
checkpoints, progress lines, the end), so the stepping loop stays free of host round trips.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warpsph.sim.model import FREE

wp.set_module_options({"enable_backward": False})  # no adjoints: nothing differentiates the step

CHECKS = ("x", "v", "rho", "p", "S", "domain", "energy")  # the kernels use these positions 0..6
WHAT = {
    "x": "non-finite position x",
    "v": "non-finite velocity v",
    "rho": "non-finite density rho",
    "p": "non-finite pressure p",
    "S": "non-finite deviatoric stress S",
    "domain": "particles outside the domain",
    "energy": "runaway kinetic energy",
}
ENERGY = CHECKS.index("energy")
N_INDICES = 8
REFERENCE_SAMPLES = 10
MARGIN_CELLS = 2
NEVER = 2**31 - 1


@wp.func
def _flag(c: int, i: int, step: int, first_step: wp.array(dtype=wp.int32), count: wp.array(dtype=wp.int32),
          indices: wp.array2d(dtype=wp.int32)):
    """Record particle ``i`` failing check ``c`` at ``step``; only the first failing step is itemised."""
    old = wp.atomic_min(first_step, c, step)
    if old >= step:
        slot = wp.atomic_add(count, c, 1)
        if slot < indices.shape[1]:
            indices[c, slot] = i


@wp.kernel
def _scan_particles(x: wp.array(dtype=wp.vec2), v: wp.array(dtype=wp.vec2), rho: wp.array(dtype=float),
                    p: wp.array(dtype=float), S: wp.array(dtype=wp.mat22), mass: wp.array(dtype=float),
                    kind: wp.array(dtype=wp.int32), lo: wp.vec2, hi: wp.vec2, step: int,
                    first_step: wp.array(dtype=wp.int32), count: wp.array(dtype=wp.int32),
                    indices: wp.array2d(dtype=wp.int32), energy: wp.array(dtype=float)):
    i = wp.tid()
    xi = x[i]
    if not wp.isfinite(xi):
        _flag(0, i, step, first_step, count, indices)
    elif xi[0] < lo[0] or xi[1] < lo[1] or xi[0] > hi[0] or xi[1] > hi[1]:
        _flag(5, i, step, first_step, count, indices)
    if not wp.isfinite(v[i]):
        _flag(1, i, step, first_step, count, indices)
    elif kind[i] == FREE:
        wp.atomic_add(energy, 0, 0.5 * mass[i] * wp.dot(v[i], v[i]))
    if not wp.isfinite(rho[i]):
        _flag(2, i, step, first_step, count, indices)
    if not wp.isfinite(p[i]):
        _flag(3, i, step, first_step, count, indices)
    if not wp.isfinite(S[i]):
        _flag(4, i, step, first_step, count, indices)


@wp.kernel
def _scan_energy(energy: wp.array(dtype=float), reference: wp.array(dtype=float), in_reference: int, growth: float,
                 step: int, first_step: wp.array(dtype=wp.int32), count: wp.array(dtype=wp.int32),
                 indices: wp.array2d(dtype=wp.int32), bad_energy: wp.array(dtype=float)):
    e = energy[0]
    if in_reference == 1:
        reference[0] = wp.max(reference[0], e)
    elif growth > 0.0 and reference[0] > 0.0 and not (e <= growth * reference[0]):
        if first_step[6] == 2147483647:
            bad_energy[0] = e
        _flag(6, -1, step, first_step, count, indices)
    energy[0] = 0.0


class Guard:
    """Device-side health checks of a run (see the module docstring).

    Args:
        model: the :class:`~warpsph.sim.model.Model` whose real particles are checked.
        bounds: ``(lo, hi)`` corners of the neighbour-grid box [m].
        cell: neighbour-grid cell width, the support radius 2h [m].
        max_energy_growth: kinetic-energy factor that stops the run; 0 disables the check.
    """

    def __init__(self, model, bounds, cell: float, max_energy_growth: float):
        d = model.device
        self.model = model
        lo, hi = (np.asarray(b, float) for b in bounds)
        self.lo, self.hi = lo - MARGIN_CELLS * cell, hi + MARGIN_CELLS * cell
        self.growth = float(max_energy_growth)
        self.first_step = wp.full(len(CHECKS), NEVER, dtype=wp.int32, device=d)
        self.count = wp.zeros(len(CHECKS), dtype=wp.int32, device=d)
        self.indices = wp.full((len(CHECKS), N_INDICES), -1, dtype=wp.int32, device=d)
        self.energy = wp.zeros(1, dtype=float, device=d)
        self.reference = wp.zeros(1, dtype=float, device=d)
        self.bad_energy = wp.zeros(1, dtype=float, device=d)
        self.samples = 0
        self.times: dict[int, float] = {}

    def scan(self, state, step: int, time: float):
        """Enqueue the checks of ``state`` after ``step`` steps at ``time`` [s] (no host sync)."""
        m = self.model
        wp.launch(_scan_particles, dim=m.n_real,
                  inputs=[state.x, state.v, state.rho, state.p, state.S, m.mass, m.kind,
                          wp.vec2(*self.lo), wp.vec2(*self.hi), int(step),
                          self.first_step, self.count, self.indices, self.energy], device=m.device)
        wp.launch(_scan_energy, dim=1,
                  inputs=[self.energy, self.reference, int(self.samples < REFERENCE_SAMPLES), self.growth, int(step),
                          self.first_step, self.count, self.indices, self.bad_energy], device=m.device)
        self.samples += 1
        self.times[int(step)] = float(time)

    def check(self) -> str | None:
        """None while every scan passed, else a diagnostic naming step, time, particles and fields (host sync)."""
        first = self.first_step.numpy()
        if (first == NEVER).all():
            self.times.clear()
            return None
        count, idx = self.count.numpy(), self.indices.numpy()
        lines = []
        for c, name in enumerate(CHECKS):
            if first[c] == NEVER:
                continue
            step = int(first[c])
            where = f"at step {step} (t = {self.times.get(step, float('nan')):.6g} s)"
            if c == ENERGY:
                e, ref = float(self.bad_energy.numpy()[0]), float(self.reference.numpy()[0])
                lines.append(f"{WHAT[name]} {where}: {e:.4g} J/m > {self.growth:g} x the early maximum {ref:.4g} J/m "
                             "(run.max_energy_growth)")
                continue
            shown = ", ".join(str(i) for i in sorted(self.model.ids[idx[c][idx[c] >= 0]]))  # the snapshots' numbering
            more = " ..." if count[c] > N_INDICES else ""
            box = (f" [{self.lo[0]:.4g}, {self.hi[0]:.4g}] x [{self.lo[1]:.4g}, {self.hi[1]:.4g}] m"
                   if name == "domain" else "")
            lines.append(f"{WHAT[name]}{box} {where}: {count[c]} particle(s), indices {shown}{more}")
        return "; ".join(lines)

    def reference_energy(self) -> float:
        """The kinetic-energy reference [J/m] (host sync); with ``samples`` a checkpoint restores it."""
        return float(self.reference.numpy()[0])

    def load(self, samples: int, reference: float):
        self.samples = int(samples)
        self.reference.fill_(float(reference))
