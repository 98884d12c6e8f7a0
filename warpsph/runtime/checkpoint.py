"""Checkpoints in the run's HDF5 file: everything needed to continue a run bit for bit, verified.

``/checkpoint/a`` and ``/checkpoint/b`` are two slots written alternately, both created with the
file (:func:`create_slots`: every array allocated, every attribute present) so that a write only
overwrites values in place. A slot holds every State array over all ``n_total`` slots (``x``,
``u``, ``v``, ``rho``, ``e``, ``p``, ``S``) in their device dtype, and as attributes the loop
counters of :class:`Progress` (time and time steps as float64, so nothing is rounded), a
``serial`` number, ``crc32`` (one CRC-32 per array, in :data:`ARRAYS` order), ``probes_crc32``
(of the probe rows up to the checkpoint) and ``meta_crc32`` (of the counters, the serial and
those checksums). :func:`write` goes to the slot that does not hold the newest valid checkpoint:
mark it invalid, flush; overwrite the arrays, flush; write the counters and checksums and mark it
valid, flush. A kill or a failed write at any point leaves the other slot complete, and a slot
whose write was torn, or whose bytes were damaged later, fails :func:`verify`. :func:`usable`
lists the slots newest first with what is wrong with each, for ``--resume`` to take the first
intact one.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import asdict, dataclass, fields

import h5py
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


class Damaged(Exception):
    """A checkpoint slot that is not valid or does not match its checksums."""


def crc32(data) -> int:
    """CRC-32 of an array's bytes (C order) or of a byte string."""
    if isinstance(data, (bytes, bytearray)):
        return zlib.crc32(data)
    return zlib.crc32(np.ascontiguousarray(data).view(np.uint8).reshape(-1))


def early_dataset(g, name, shape, dtype, chunks=None, maxshape=None):
    """A dataset whose space is allocated now (not at its first write, which would change the file's
    structure during the run) and never filled (the run writes every byte that counts)."""
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    dcpl.set_fill_time(h5py.h5d.FILL_TIME_NEVER)
    return g.create_dataset(name, shape=shape, dtype=dtype, chunks=chunks, maxshape=maxshape, dcpl=dcpl)


def _meta_crc(progress: Progress, serial: int, array_crcs, probes_crc: int) -> int:
    text = json.dumps(asdict(progress), sort_keys=True) + f"|{int(serial)}|{list(map(int, array_crcs))}|{int(probes_crc)}"
    return crc32(text.encode())


def _serial(g) -> int:
    try:
        return int(g.attrs.get("serial", -1)) if g.attrs.get("valid", False) else -1
    except (OSError, RuntimeError, KeyError, TypeError, ValueError):
        return -1


def probe_crc(get, names, rows: int) -> int:
    """CRC-32 of the first ``rows`` probe rows of the probe datasets ``names`` (``time`` first, then by
    name); ``get(path)`` gives the dataset at ``path``."""
    crc = 0
    for name in ["time"] + sorted(k for k in names if k != "time"):
        crc = zlib.crc32(np.ascontiguousarray(get(f"probes/{name}")[:rows], np.float64).view(np.uint8), crc)
    return crc


def create_slots(f, state) -> list:
    """Both slots with every array of ``state``'s shape and dtype allocated and every attribute present,
    marked invalid (written by the first :func:`write`); returns the groups and datasets made."""
    root = f.create_group("checkpoint")
    made = [root]
    for s in SLOTS:
        g = root.create_group(s)
        made.append(g)
        for name in ARRAYS:
            data = getattr(state, name).numpy()
            made.append(early_dataset(g, name, data.shape, data.dtype))
        for fd in fields(Progress):
            g.attrs[fd.name] = np.int64(0) if fd.type == "int" else np.float64(0.0)
        g.attrs["serial"] = np.int64(-1)
        g.attrs.create("crc32", np.zeros(len(ARRAYS), np.uint32))
        g.attrs["probes_crc32"] = np.int64(0)
        g.attrs["meta_crc32"] = np.int64(0)
        g.attrs["valid"] = False
    return made


def write(get, state, progress: Progress, probes_crc: int, sync):
    """Write ``state`` and ``progress`` into the slot that does not hold the newest valid checkpoint;
    ``get(path)`` gives the group or dataset at ``path``, ``sync()`` flushes the file (and waits for the
    disk) between the three phases."""
    slots = [get(f"checkpoint/{s}") for s in SLOTS]
    newest = max(slots, key=_serial)
    g = next(s for s in slots if s is not newest) if _serial(newest) >= 0 else slots[0]
    serial = max(_serial(s) for s in slots) + 1
    g.attrs.modify("valid", False)
    sync()
    crcs = []
    for name in ARRAYS:
        data = getattr(state, name).numpy()
        ds = get(f"{g.name.lstrip('/')}/{name}")
        ds[...] = data
        crcs.append(crc32(np.asarray(data, ds.dtype)))
    sync()
    for k, v in asdict(progress).items():
        g.attrs.modify(k, v)
    g.attrs.modify("serial", serial)
    g.attrs.modify("crc32", np.array(crcs, np.uint32))
    g.attrs.modify("probes_crc32", probes_crc)
    g.attrs.modify("meta_crc32", _meta_crc(progress, serial, crcs, probes_crc))
    g.attrs.modify("valid", True)
    sync()
    return g.name


def read_progress(g) -> Progress:
    kw = {}
    for fd in fields(Progress):
        v = g.attrs[fd.name]
        kw[fd.name] = int(v) if fd.type == "int" else float(v)
    return Progress(**kw)


def verify(f, g) -> tuple[Progress, dict]:
    """(progress, {array: data}) of slot ``g`` of file ``f`` if it is valid and matches every checksum
    (its counters, its arrays, the probe rows it counts); :class:`Damaged` saying what is wrong otherwise."""
    name = g.name.rsplit("/", 1)[-1]
    try:
        if not g.attrs.get("valid", False) or int(g.attrs.get("serial", -1)) < 0:
            raise Damaged(f"checkpoint {name} is not valid (never written, or its write did not finish)")
        if "meta_crc32" not in g.attrs:
            raise Damaged(f"checkpoint {name} has no checksums (written by an older version of warpsph)")
        progress = read_progress(g)
        serial = int(g.attrs["serial"])
        crcs = [int(c) for c in np.asarray(g.attrs["crc32"]).tolist()]
        probes = int(g.attrs["probes_crc32"])
        if _meta_crc(progress, serial, crcs, probes) != int(g.attrs["meta_crc32"]):
            raise Damaged(f"checkpoint {name}: its counters do not match their checksum (damaged or torn)")
        arrays = {}
        for a, want in zip(ARRAYS, crcs):
            data = np.asarray(g[a][()])
            if crc32(data) != want:
                raise Damaged(f"checkpoint {name}: array {a} does not match its checksum (damaged)")
            arrays[a] = data
        rows = progress.n_probe_rows
        if "probes" not in f or any(ds.shape[0] < rows for ds in f["probes"].values()):
            raise Damaged(f"checkpoint {name}: the file holds fewer than its {rows} probe rows")
        if probe_crc(lambda p: f[p], list(f["probes"]), rows) != probes:
            raise Damaged(f"checkpoint {name}: the probe rows it counts do not match their checksum (damaged)")
    except Damaged:
        raise
    except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
        raise Damaged(f"checkpoint {name} cannot be read: {exc}") from exc
    return progress, arrays


def usable(f) -> list:
    """[(slot group, (progress, arrays) or None, problem or None)] for the written slots, newest first."""
    if "checkpoint" not in f:
        return []
    out = []
    for s in SLOTS:
        try:
            g = f["checkpoint"][s]
        except (OSError, RuntimeError, KeyError):
            continue
        try:
            out.append((g, verify(f, g), None, _serial(g)))
        except Damaged as exc:
            out.append((g, None, str(exc), _serial(g)))
    out.sort(key=lambda r: -r[3])
    return [r[:3] for r in out]


def latest(f):
    """The newest checkpoint slot of ``f`` that verifies, or None."""
    for g, ok, _ in usable(f):
        if ok is not None:
            return g
    return None


def restore(arrays: dict, state):
    """Copy verified checkpoint ``arrays`` (from :func:`verify`) into ``state`` (same model, same n_total)."""
    for name in ARRAYS:
        arr = getattr(state, name)
        data = arrays[name]
        if data.shape[0] != arr.shape[0]:
            raise ValueError(f"checkpoint {name} has {data.shape[0]} slots, the model {arr.shape[0]}")
        arr.assign(data)
