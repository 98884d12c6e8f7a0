"""HDF5 output, one file per run.

Contract (other tools rely on it):

* root attributes: ``scheme`` (label, e.g. ``riemann_p+pu``), ``device``, ``n_particles``
  (real particles), ``n_steps``, ``dt`` (last step, s), ``wall_time_s``, ``version``,
  ``case`` (the case text with overrides), ``case_data`` (the validated parameters as JSON), ``complete`` (False until the run ends cleanly),
  ``status`` (``ok`` or the reason the run stopped);
* ``/probes/time`` (s, counted from the scene's time origin: the start for the beam, first
  contact for the wedge; the group attribute ``time_origin`` is that instant in simulated time
  since the start) and one dataset per probe (``tip_deflection`` [m], ``root_moment``
  [N m/m], ``kinetic_energy`` [J/m] for the beam; ``keel_pressure``, ``pressure_x045`` [Pa],
  ``midspan_deflection`` [m] for the wedge), each with ``unit`` and ``description``;
  snapshot ``time`` attributes use the same clock;
* ``/snapshots/<n>/`` with ``x`` (n, 2) m, ``u`` (n, 2) displacement m, ``v`` (n, 2) m/s, ``rho`` kg/m^3, ``p`` Pa,
  ``stress`` (n, 3, 3) the full Cauchy stress sigma = -p I + S (plane strain), ``kind``,
  and attribute ``time``.

Probes are rewritten and the file flushed at every output interval, so a run that is killed
leaves a readable file with everything up to its last output.
"""

from __future__ import annotations

import json

import h5py
import numpy as np

from . import __version__


class Writer:
    def __init__(self, path, case, model, scheme_label: str, device: str, info: dict, time_origin: float = 0.0):
        self.f = h5py.File(path, "w")
        a = self.f.attrs
        a["scheme"] = scheme_label
        a["device"] = device
        a["n_particles"] = model.n_real
        a["n_steps"] = 0
        a["dt"] = 0.0
        a["wall_time_s"] = 0.0
        a["version"] = __version__
        a["case"] = case.text
        a["case_data"] = json.dumps(case.data)
        a["complete"] = False
        a["status"] = "running"
        for k, v in info.items():
            a[f"info.{k}"] = v
        self.f.create_group("probes").attrs["time_origin"] = float(time_origin)
        self.f.create_group("snapshots")
        self.model = model
        self.n_snap = 0

    def snapshot(self, state, time: float):
        n = self.model.n_real
        g = self.f["snapshots"].create_group(str(self.n_snap))
        g.attrs["time"] = float(time)
        g["x"] = state.x.numpy()[:n]
        g["u"] = state.u.numpy()[:n]
        g["v"] = state.v.numpy()[:n]
        g["rho"] = state.rho.numpy()[:n]
        g["p"] = state.p.numpy()[:n]
        g["stress"] = state.cauchy_stress(n).astype(np.float32)
        g["kind"] = self.model.kind_host
        self.n_snap += 1
        self.f.flush()

    def probes(self, probeset):
        g = self.f["probes"]
        vals = probeset.values()
        for name in list(g.keys()):
            del g[name]
        g["time"] = np.asarray(probeset.times)
        for k, p in enumerate(probeset.probes):
            ds = g.create_dataset(p.name, data=vals[:, k])
            ds.attrs["unit"] = p.unit
            ds.attrs["description"] = p.description
            if p.position:
                ds.attrs["position"] = p.position
        self.f.flush()

    def finish(self, **attrs):
        for k, v in attrs.items():
            self.f.attrs[k] = v
        self.f.flush()

    def close(self):
        if self.f.id.valid:
            self.f.close()
