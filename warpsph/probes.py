"""Device-side probes: weighted sums over particle subsets, written into a device buffer.

A probe is ``value = sum_k w_k q(particle idx_k)`` for a per-particle quantity q, computed by
a kernel that writes row ``row`` of a (n_rows, n_probes) device buffer, so sampling needs no
host synchronisation; the host reads the buffer at output intervals.

quantities: ``displacement`` (component c of u = x - x0, m), ``stress`` (component (a, b) of the
Cauchy stress, Pa; (2, 2) is sigma_zz), ``pressure`` (Pa), ``kinetic_energy``
(sum 1/2 m |v|^2 over free particles, J per m of width; indices/weights unused).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .model import FREE


@dataclass
class Probe:
    name: str
    quantity: str  # displacement | stress | pressure | kinetic_energy
    indices: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    weights: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    component: tuple = ()
    unit: str = ""
    description: str = ""
    position: tuple = ()  # reference position the probe stands for, if any


@wp.kernel
def _probe_displacement(u: wp.array(dtype=wp.vec2), idx: wp.array(dtype=wp.int32),
                        w: wp.array(dtype=float), c: int, buf: wp.array2d(dtype=float), row: int, col: int):
    k = wp.tid()
    i = idx[k]
    wp.atomic_add(buf, row, col, w[k] * u[i][c])


@wp.kernel
def _probe_stress(p: wp.array(dtype=float), S: wp.array(dtype=wp.mat22), idx: wp.array(dtype=wp.int32),
                  w: wp.array(dtype=float), a: int, b: int, buf: wp.array2d(dtype=float), row: int, col: int):
    k = wp.tid()
    i = idx[k]
    s = float(0.0)
    if a == 2 and b == 2:
        s = -(S[i][0, 0] + S[i][1, 1]) - p[i]
    elif a < 2 and b < 2:
        s = S[i][a, b]
        if a == b:
            s = s - p[i]
    wp.atomic_add(buf, row, col, w[k] * s)


@wp.kernel
def _probe_pressure(p: wp.array(dtype=float), idx: wp.array(dtype=wp.int32), w: wp.array(dtype=float),
                    buf: wp.array2d(dtype=float), row: int, col: int):
    k = wp.tid()
    wp.atomic_add(buf, row, col, w[k] * p[idx[k]])


@wp.kernel
def _probe_kinetic(v: wp.array(dtype=wp.vec2), mass: wp.array(dtype=float), kind: wp.array(dtype=wp.int32),
                   buf: wp.array2d(dtype=float), row: int, col: int):
    i = wp.tid()
    if kind[i] == FREE:
        wp.atomic_add(buf, row, col, 0.5 * mass[i] * wp.dot(v[i], v[i]))


class ProbeSet:
    def __init__(self, probes: list[Probe], model, n_rows: int):
        self.probes = list(probes)
        self.model = model
        d = model.device
        self.buf = wp.zeros((max(n_rows, 1), max(len(probes), 1)), dtype=float, device=d)
        self._dev = [(wp.array(np.asarray(p.indices, np.int32), dtype=wp.int32, device=d),
                      wp.array(np.asarray(p.weights, np.float32), dtype=float, device=d)) for p in probes]
        self.times: list[float] = []

    @property
    def names(self):
        return [p.name for p in self.probes]

    def sample(self, state, time: float):
        row = len(self.times)
        if row >= self.buf.shape[0]:
            raise RuntimeError("probe buffer full")
        m = self.model
        for col, (p, (idx, w)) in enumerate(zip(self.probes, self._dev)):
            if p.quantity == "displacement":
                wp.launch(_probe_displacement, dim=len(idx), inputs=[state.u, idx, w, int(p.component[0]), self.buf, row, col], device=m.device)
            elif p.quantity == "stress":
                a, b = p.component
                wp.launch(_probe_stress, dim=len(idx), inputs=[state.p, state.S, idx, w, int(a), int(b), self.buf, row, col], device=m.device)
            elif p.quantity == "pressure":
                wp.launch(_probe_pressure, dim=len(idx), inputs=[state.p, idx, w, self.buf, row, col], device=m.device)
            elif p.quantity == "kinetic_energy":
                wp.launch(_probe_kinetic, dim=m.n_real, inputs=[state.v, m.mass, m.kind, self.buf, row, col], device=m.device)
            else:
                raise ValueError(f"unknown probe quantity {p.quantity!r}")
        self.times.append(float(time))

    def values(self) -> np.ndarray:
        """(n_samples, n_probes) float64 on the host (synchronises)."""
        return self.buf.numpy()[: len(self.times), : len(self.probes)].astype(np.float64)

    def restore(self, times, values):
        """Refill the first rows from a run file (``values``: (n, n_probes)) to continue sampling after them."""
        n = len(times)
        if n > self.buf.shape[0]:
            raise RuntimeError("probe buffer full")
        buf = self.buf.numpy()
        buf[:n, : len(self.probes)] = np.asarray(values, np.float64).reshape(n, len(self.probes))
        self.buf.assign(buf)
        self.times = [float(t) for t in times]
