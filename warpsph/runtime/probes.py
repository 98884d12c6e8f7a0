"""Device-side probes: weighted sums over particle subsets, written into a device buffer.

A probe is ``value = sum_k w_k q(particle idx_k)`` for a per-particle quantity q, computed by
a kernel that writes row ``row`` of a (n_rows, n_probes) device buffer, so sampling needs no
host synchronisation; the host reads the buffer at output intervals.

quantities: ``displacement`` (component c of u = x - x0, m), ``displacement_along``
(u . d for the unit vector ``component = d``, m), ``stress`` (component (a, b) of the
Cauchy stress, Pa; (2, 2) is sigma_zz), ``pressure`` (Pa), ``kinetic_energy``
(sum 1/2 m |v + u_f|^2 over free particles, J per m of width, with the velocity ``component = u_f`` of
the computing frame in the frame the energy is wanted in, zero if empty; indices/weights unused),
``strain_energy`` (elastic energy of the solid particles, free and prescribed, J per m of
width: sum V (S:S / (4G) + p^2 / (2K)) with V = m / rho and the plane-strain S_zz =
-(S_xx + S_yy); indices/weights unused), and
``fluid_pressure``: the kernel-weighted (Shepard) average sum W p / sum W of the pressures of
the fluid particles within 2h of the point x[indices[0]] + offset, a point that moves with a
particle (e.g. a point on a wetted surface). Its numerator and denominator are accumulated in
two buffer columns, in parallel over the particles, and divided on the host.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warpsph.physics.smoothing import SUPPORT, smoothing_funcs
from warpsph.scenes.base import Probe
from warpsph.sim.model import FREE, MaterialProps

wp.set_module_options({"enable_backward": False})  # no adjoints: nothing differentiates the step

_W, _ = smoothing_funcs(2)


@wp.kernel
def _probe_displacement(u: wp.array(dtype=wp.vec2), idx: wp.array(dtype=wp.int32),
                        w: wp.array(dtype=float), c: int, buf: wp.array2d(dtype=float), row: int, col: int):
    k = wp.tid()
    i = idx[k]
    wp.atomic_add(buf, row, col, w[k] * u[i][c])


@wp.kernel
def _probe_displacement_along(u: wp.array(dtype=wp.vec2), idx: wp.array(dtype=wp.int32), w: wp.array(dtype=float),
                              d: wp.vec2, buf: wp.array2d(dtype=float), row: int, col: int):
    k = wp.tid()
    wp.atomic_add(buf, row, col, w[k] * wp.dot(d, u[idx[k]]))


@wp.kernel
def _probe_fluid_pressure(x: wp.array(dtype=wp.vec2), p: wp.array(dtype=float), material: wp.array(dtype=wp.int32),
                          materials: wp.array(dtype=MaterialProps), anchor: int, offset: wp.vec2, h: float,
                          buf: wp.array2d(dtype=float), row: int, col: int, col_den: int):
    i = wp.tid()
    if materials[material[i]].fluid == 1:
        r = wp.length(x[i] - (x[anchor] + offset))
        if r < SUPPORT * h:
            wk = _W(r, h)
            wp.atomic_add(buf, row, col, wk * p[i])
            wp.atomic_add(buf, row, col_den, wk)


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
                   frame: wp.vec2, buf: wp.array2d(dtype=float), row: int, col: int):
    i = wp.tid()
    if kind[i] == FREE:
        u = v[i] + frame
        wp.atomic_add(buf, row, col, 0.5 * mass[i] * wp.dot(u, u))


@wp.kernel
def _probe_strain_energy(p: wp.array(dtype=float), S: wp.array(dtype=wp.mat22), rho: wp.array(dtype=float),
                         mass: wp.array(dtype=float), material: wp.array(dtype=wp.int32),
                         materials: wp.array(dtype=MaterialProps), buf: wp.array2d(dtype=float), row: int, col: int):
    i = wp.tid()
    mp = materials[material[i]]
    if mp.fluid == 0:
        s = S[i]
        szz = -(s[0, 0] + s[1, 1])
        ss = s[0, 0] * s[0, 0] + s[1, 1] * s[1, 1] + 2.0 * s[0, 1] * s[0, 1] + szz * szz
        wp.atomic_add(buf, row, col, mass[i] / rho[i] * (ss / (4.0 * mp.shear) + p[i] * p[i] / (2.0 * mp.bulk)))


class ProbeSet:
    def __init__(self, probes: list[Probe], model, n_rows: int):
        self.probes = list(probes)
        self.model = model
        d = model.device
        # one extra column per fluid_pressure probe for its denominator sum W
        self._den = {k: len(probes) + n for n, k in enumerate(k for k, p in enumerate(probes) if p.quantity == "fluid_pressure")}
        self.buf = wp.zeros((max(n_rows, 1), max(len(probes) + len(self._den), 1)), dtype=float, device=d)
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
            elif p.quantity == "displacement_along":
                wp.launch(_probe_displacement_along, dim=len(idx), inputs=[state.u, idx, w, wp.vec2(*p.component), self.buf, row, col], device=m.device)
            elif p.quantity == "fluid_pressure":
                wp.launch(_probe_fluid_pressure, dim=m.n_real,
                          inputs=[state.x, state.p, m.material, m.materials, int(p.indices[0]), wp.vec2(*p.offset), m.h,
                                  self.buf, row, col, self._den[col]], device=m.device)
            elif p.quantity == "stress":
                a, b = p.component
                wp.launch(_probe_stress, dim=len(idx), inputs=[state.p, state.S, idx, w, int(a), int(b), self.buf, row, col], device=m.device)
            elif p.quantity == "pressure":
                wp.launch(_probe_pressure, dim=len(idx), inputs=[state.p, idx, w, self.buf, row, col], device=m.device)
            elif p.quantity == "kinetic_energy":
                frame = wp.vec2(*p.component) if p.component else wp.vec2()
                wp.launch(_probe_kinetic, dim=m.n_real, inputs=[state.v, m.mass, m.kind, frame, self.buf, row, col],
                          device=m.device)
            elif p.quantity == "strain_energy":
                wp.launch(_probe_strain_energy, dim=m.n_real,
                          inputs=[state.p, state.S, state.rho, m.mass, m.material, m.materials, self.buf, row, col],
                          device=m.device)
            else:
                raise ValueError(f"unknown probe quantity {p.quantity!r}")
        self.times.append(float(time))

    def values(self) -> np.ndarray:
        """(n_samples, n_probes) float64 on the host (synchronises)."""
        raw = self.buf.numpy()[: len(self.times)].astype(np.float64)
        out = raw[:, : len(self.probes)].copy()
        for col, den in self._den.items():  # no fluid within 2h yet: 0
            out[:, col] = np.divide(raw[:, col], raw[:, den], out=np.zeros(len(raw)), where=raw[:, den] > 0)
        return out

    def restore(self, times, values):
        """Refill the first rows from a run file (``values``: (n, n_probes)) to continue sampling after them."""
        n = len(times)
        if n > self.buf.shape[0]:
            raise RuntimeError("probe buffer full")
        buf = self.buf.numpy()
        buf[:n, : len(self.probes)] = np.asarray(values, np.float64).reshape(n, len(self.probes))
        for den in self._den.values():  # restored averages are final values: denominator 1
            buf[:n, den] = 1.0
        self.buf.assign(buf)
        self.times = [float(t) for t in times]
