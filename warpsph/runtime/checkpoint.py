"""Checkpoints in the run's HDF5 file: everything needed to continue a run bit for bit.

``/checkpoint/a`` and ``/checkpoint/b`` are two slots written alternately. A slot holds
every State array over all ``n_total`` slots (``x``, ``u``, ``v``, ``rho``, ``e``, ``p``,
``S``) in their device dtype, and as attributes the loop counters of :class:`Progress`
(time and time steps as float64, so nothing is rounded). A write first marks its slot
invalid and flushes, then overwrites the arrays in place (no new allocation, the file does
not grow), then stores the counters, marks the slot valid and flushes again. A run killed
during a write therefore still has the other, complete slot; :func:`latest` returns the
valid slot with the highest serial number.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

ARRAYS = ("x", "u", "v", "rho", "e", "p", "S")
SLOTS = ("a", "b")


@dataclass
class Progress:
    """Loop counters of a run; with the State they determine the rest of the run exactly."""

    time: float = 0.0  #: simulated time [s]
    step: int = 0  #: steps taken
    dt: float = 0.0  #: last time step [s]
    dt_cfl: float = 0.0  #: current CFL estimate the step chunks are derived from [s]
    next_snapshot: float = 0.0  #: time of the next scheduled snapshot [s]
    next_checkpoint: float = 0.0  #: time of the next scheduled checkpoint [s]
    n_probe_rows: int = 0  #: probe samples taken
    n_snapshots: int = 0  #: snapshot groups written
    wall_time_s: float = 0.0  #: stepping wall time so far [s]
    guard_samples: int = 0  #: guard scans so far (energy reference window)
    guard_reference: float = 0.0  #: guard's kinetic-energy reference [J/m]


def _serial(g) -> int:
    return int(g.attrs.get("serial", -1)) if g.attrs.get("valid", False) else -1


def write(f, state, progress: Progress):
    """Write ``state`` and ``progress`` into the older slot of ``f["/checkpoint"]`` and flush."""
    root = f.require_group("checkpoint")
    slots = [root.require_group(s) for s in SLOTS]
    newest = max(_serial(g) for g in slots)
    g = min(slots, key=_serial)
    g.attrs["valid"] = False
    f.flush()
    for name in ARRAYS:
        data = getattr(state, name).numpy()
        if name in g and g[name].shape == data.shape and g[name].dtype == data.dtype:
            g[name][...] = data
        else:
            if name in g:
                del g[name]
            g.create_dataset(name, data=data)
    for k, v in asdict(progress).items():
        g.attrs[k] = v
    g.attrs["serial"] = newest + 1
    g.attrs["valid"] = True
    f.flush()


def latest(f):
    """The newest valid checkpoint group of ``f``, or None."""
    if "checkpoint" not in f:
        return None
    slots = [f["checkpoint"][s] for s in SLOTS if s in f["checkpoint"]]
    best = max(slots, key=_serial, default=None)
    return best if best is not None and _serial(best) >= 0 else None


def read_progress(g) -> Progress:
    kw = {}
    for fd in fields(Progress):
        v = g.attrs[fd.name]
        kw[fd.name] = int(v) if fd.type == "int" else float(v)
    return Progress(**kw)


def restore(g, state):
    """Copy the arrays of checkpoint group ``g`` into ``state`` (same model, same n_total)."""
    for name in ARRAYS:
        arr = getattr(state, name)
        data = np.asarray(g[name][()])
        if data.shape[0] != arr.shape[0]:
            raise ValueError(f"checkpoint {name} has {data.shape[0]} slots, the model {arr.shape[0]}")
        arr.assign(data)
