"""HDF5 output, one file per run.

Contract (other tools rely on it):

* root attributes: ``scheme`` (label, e.g. ``riemann_p+pu``), ``device``, ``n_particles``
  (real particles), ``n_steps``, ``dt`` (last step, s), ``wall_time_s``, ``version``,
  ``case`` (the case text with overrides), ``case_data`` (the validated parameters as JSON),
  ``case_path`` (absolute path of the case file, to find its hooks on ``--resume``),
  ``complete`` (True once the run has reached ``time.end``), ``status`` (``running``, ``ok``,
  ``failed: <guard diagnostic>`` or ``interrupted (SIGTERM): ...``);
* ``/probes/time`` (s, counted from the scene's time origin: the start for the beam, first
  contact for the wedge; the group attribute ``time_origin`` is that instant in simulated time
  since the start) and one dataset per probe (``tip_deflection`` [m], ``root_moment``
  [N m/m], ``kinetic_energy``, ``strain_energy`` [J/m] for the beam; ``keel_pressure``, ``pressure_x045`` [Pa],
  ``midspan_deflection`` [m] for the wedge), each with ``unit`` and ``description``;
  snapshot ``time`` attributes use the same clock;
* ``/snapshots/<n>/`` with ``x`` (n, 2) m, ``u`` (n, 2) displacement m, ``v`` (n, 2) m/s, ``rho`` kg/m^3, ``p`` Pa,
  ``stress`` (n, 3, 3) the full Cauchy stress sigma = -p I + S (plane strain), ``kind``,
  and attribute ``time``; particles in the scene's numbering, whatever the solver's storage order;
* ``/storage_order`` (n,): the scene number of the particle in each storage slot of the solver
  (``solver.particle_order``), for memory-locality studies (``benchmarks/locality.py``);
* ``/checkpoint/a``, ``/checkpoint/b``: restart data, see :mod:`warpsph.runtime.checkpoint`.

Crash safety: the file is flushed after every write (snapshot, probe rows, checkpoint,
attributes). Probe series are chunked datasets that grow by appending (never deleted and
rewritten) and checkpoints overwrite their arrays in place, alternating between two slots,
so a run that is killed, even with SIGKILL, leaves a readable file with everything up to its
last flush and at least one complete checkpoint once the first one has been written.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from warpsph.runtime import checkpoint as ckpt
from warpsph.schema import CaseError
from warpsph.version import __version__


def check_run_file(path, command: str, scene: str | None = None, probes: bool = True, prefix: bool = True):
    """CaseError unless ``path`` is a warpsph run file (of ``scene``, if given; with probe rows if ``probes``).
    ``command`` is what reads the file (a CLI command, a tool), named in the message and, with ``prefix``,
    opening it."""

    def refuse(msg):
        raise CaseError(f"{command}: {msg}" if prefix else msg)

    path = Path(path)
    if not path.is_file():
        refuse(f"file not found: {path}")
    if not h5py.is_hdf5(path):
        refuse(f"{path} is not an HDF5 file (a warpsph run file is)")
    with h5py.File(path, "r") as f:
        if "case_data" not in f.attrs:
            refuse(f"{path} is not a warpsph run file (no case_data attribute)")
        got = json.loads(f.attrs["case_data"]).get("case", {}).get("scene")
        if scene is not None and got != scene:
            hint = "; warpsph report and warpsph plot read wedge runs" if got == "wedge" else ""
            refuse(f"{path} is a {got} run; {command} reads {scene} runs{hint}")
        if probes and "time" not in f.get("probes", {}):
            refuse(f"{path} holds no probe rows (the run stopped before it wrote any)")


class Writer:
    """Writes one run file; :meth:`reopen` continues an existing one from its checkpoint."""

    def __init__(self, path, case, model, scheme_label: str, device: str, info: dict, time_origin: float = 0.0,
                 build: dict | None = None):
        self.f = h5py.File(path, "w")
        self.model = model
        self.n_snap = 0
        self.n_probe_rows = 0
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
        a["case_path"] = str(case.path.resolve()) if case.path else ""
        a["complete"] = False
        a["status"] = "running"
        for k, v in info.items():
            a[f"info.{k}"] = v
        for k, v in (build or {}).items():  # how the solver built its pair loops (`neighbours.LoopBuild`; max_registers 0: no cap)
            a[f"build.{k}"] = v
        self.f.create_group("probes").attrs["time_origin"] = float(time_origin)
        self.f.create_group("snapshots")
        self.f["storage_order"] = model.ids.astype(np.int32)
        self.f.flush()

    @classmethod
    def reopen(cls, path, model, progress: "ckpt.Progress"):
        """Open ``path`` to continue from ``progress``: drop snapshots and probe rows written after it."""
        self = cls.__new__(cls)
        self.f = h5py.File(path, "r+")
        self.model = model
        snaps = self.f["snapshots"]
        for name in list(snaps):
            if int(name) >= progress.n_snapshots:
                del snaps[name]
        for ds in self.f["probes"].values():
            ds.resize((min(ds.shape[0], progress.n_probe_rows),))
        self.n_snap = progress.n_snapshots
        self.n_probe_rows = progress.n_probe_rows
        self.f.attrs["complete"] = False
        self.f.attrs["status"] = "running"
        self.f.flush()
        return self

    def snapshot(self, state, time: float):
        n, k = self.model.n_real, np.argsort(self.model.ids)  # k: the storage slot of each scene particle
        g = self.f["snapshots"].create_group(str(self.n_snap))
        g.attrs["time"] = float(time)
        g["x"] = state.x.numpy()[:n][k]
        g["u"] = state.u.numpy()[:n][k]
        g["v"] = state.v.numpy()[:n][k]
        g["rho"] = state.rho.numpy()[:n][k]
        g["p"] = state.p.numpy()[:n][k]
        g["stress"] = state.cauchy_stress(n).astype(np.float32)[k]
        g["kind"] = self.model.kind_host[k]
        self.n_snap += 1
        self.f.flush()

    def probes(self, probeset):
        """Append the probe rows sampled since the last call (chunked, growing datasets)."""
        g = self.f["probes"]
        n = len(probeset.times)
        if "time" not in g:
            g.create_dataset("time", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(1024,))
            for p in probeset.probes:
                ds = g.create_dataset(p.name, shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(1024,))
                ds.attrs["unit"] = p.unit
                ds.attrs["description"] = p.description
                if p.position:
                    ds.attrs["position"] = p.position
        if n > self.n_probe_rows:
            vals = probeset.values()
            new = slice(self.n_probe_rows, n)
            g["time"].resize((n,))
            g["time"][new] = np.asarray(probeset.times[new])
            for k, p in enumerate(probeset.probes):
                g[p.name].resize((n,))
                g[p.name][new] = vals[new, k]
            self.n_probe_rows = n
        self.f.flush()

    def checkpoint(self, state, progress: "ckpt.Progress"):
        ckpt.write(self.f, state, progress)

    def finish(self, **attrs):
        for k, v in attrs.items():
            self.f.attrs[k] = v
        self.f.flush()

    def close(self):
        if self.f.id.valid:
            self.f.close()
