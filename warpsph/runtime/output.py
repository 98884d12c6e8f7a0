"""HDF5 output, one file per run, laid out so that a kill or a failed write at any point leaves it readable.

Contract (other tools rely on it):

* root attributes: ``scheme`` (label, e.g. ``riemann_p+pu``), ``device``, ``n_particles``
  (real particles), ``n_steps``, ``dt`` (last step, s), ``wall_time_s``, ``version``,
  ``case`` (the case text with overrides), ``case_data`` (the validated parameters as JSON),
  ``case_path`` (absolute path of the case file), ``case_crc32`` (CRC-32 of those three, checked on
  ``--resume``), ``format`` (:data:`FORMAT`), ``complete`` (True once the run has reached
  ``time.end``), ``status`` (``running``, ``ok``, ``failed: <guard diagnostic>``,
  ``interrupted (SIGTERM): ...``, ``write failed: ...`` or ``aborted: ...``);
* ``/probes/time`` (s, counted from the scene's time origin: the start for the beam, first
  contact for the wedge; the group attribute ``time_origin`` is that instant in simulated time
  since the start) and one dataset per probe (``tip_deflection`` [m], ``root_moment``
  [N m/m], ``kinetic_energy``, ``strain_energy`` [J/m] for the beam; ``keel_pressure``, ``pressure_x045`` [Pa],
  ``midspan_deflection`` [m] for the wedge), each with ``unit`` and ``description``; their length is
  the number of rows written; snapshot ``time`` attributes use the same clock;
* ``/snapshots/<n>/`` with ``x`` (n, 2) m, ``u`` (n, 2) displacement m, ``v`` (n, 2) m/s, ``rho`` kg/m^3, ``p`` Pa,
  ``stress`` (n, 3, 3) the full Cauchy stress sigma = -p I + S (plane strain), ``kind``,
  and attributes ``time``, ``complete`` and ``crc32`` (one CRC-32 per dataset, in
  :data:`SNAPSHOT_FIELDS` order); particles in the scene's numbering, whatever the solver's
  storage order. **A snapshot counts only when its ``complete`` attribute is true**: the groups of
  the snapshots the run will write exist from the start (see below), so a run that stopped early
  has groups with ``complete = False``; :func:`snapshot_groups` gives the complete ones;
* ``/storage_order`` (n,): the scene number of the particle in each storage slot of the solver
  (``solver.particle_order``), for memory-locality studies (``benchmarks/locality.py``);
* ``/checkpoint/a``, ``/checkpoint/b``: restart data, see :mod:`warpsph.runtime.checkpoint`.

Crash safety. HDF5 writes its metadata without a journal, in several writes per flush (in
address order, the superblock last), so a kill between two of them leaves a file whose changed
structure (a new group, a grown dataset) is half written: such a file cannot be opened or listed.
Hence the run's structure is built once, complete, in a temporary file beside the target, which is
then renamed onto it (an atomic step): every group, dataset and attribute the run will write,
with its space allocated and reserved on disk (``posix_fallocate``, so a later write does not
meet a full disk). After that the run only overwrites bytes in place: array values, probe rows in
a probe dataset's one preallocated chunk (growing its extent rewrites a fixed-size message),
fixed-size attributes. A write is committed by a marker written after its data and a flush:
a snapshot's ``complete``, a checkpoint slot's ``valid`` and its checksums. A kill or a failed
write at any point therefore leaves a file that opens, whose complete snapshots and verified
checkpoint are intact. The one variable-length value rewritten in place is ``status``
(at the start and the end of a run): a kill inside that flush may leave it unreadable;
:func:`run_attrs` reads it as missing and ``--resume`` rewrites it.

Refusals before anything is written (:func:`claim`): an existing target is locked first (an
exclusive ``flock``, the lock HDF5 itself takes, so a file another process holds open is refused
with nothing changed), a finished run or a file that is not a warpsph run is replaced only with
``overwrite``, and the case file and its hooks file never.
"""

from __future__ import annotations

import errno
import fcntl
import json
import math
import os
import re
from pathlib import Path

import h5py
import numpy as np

from warpsph.runtime import checkpoint as ckpt
from warpsph.schema import CaseError
from warpsph.version import __version__

#: layout version of the run file (root attribute ``format``); files without it predate the crash-safe layout
FORMAT = 2
SNAPSHOT_FIELDS = ("x", "u", "v", "rho", "p", "stress", "kind")


class WriteFailed(Exception):
    """A write to the run file failed (a full disk, a quota, an I/O error): the run stops (exit 3)."""

    def __init__(self, path, what: str, exc: BaseException):
        self.path, self.what = Path(path), what
        super().__init__(f"cannot write {self.path} ({what}): {_why(exc)}")


def _why(exc: BaseException) -> str:
    """One line saying why a write failed: the system's message (HDF5 puts it inside a longer text)."""
    raw = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
    text = " ".join(str(raw).split()) or type(exc).__name__
    m = re.search(r"errno = (\d+), error message = '([^']*)'", text)
    if m:
        return f"{text.split(' (')[0]}: {m.group(2)} (errno {m.group(1)})"
    return text[:300]


def open_h5(path, mode: str) -> h5py.File:
    """The one place run files are opened by the writer: HDF5's own locking off (the writer holds its own
    ``flock`` on the file, :func:`claim`, which HDF5's lock would conflict with) and, for writing, no
    raw-data caches (sieve buffer, chunk cache), so that data are written, and a failure raised, in the
    call that writes them rather than when a dataset is closed."""
    if mode == "r":
        return h5py.File(path, mode, locking=False)
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_fclose_degree(h5py.h5f.CLOSE_STRONG)
    fapl.set_sieve_buf_size(0)
    fapl.set_cache(0, 0, 0, 0.75)
    fapl.set_file_locking(False, True)
    name = os.fsencode(path)
    fid = h5py.h5f.create(name, h5py.h5f.ACC_TRUNC, fapl=fapl) if mode == "w" else \
        h5py.h5f.open(name, h5py.h5f.ACC_RDWR, fapl=fapl)
    return h5py.File(fid)


crc32 = ckpt.crc32


def case_crc(text: str, data: str, path: str) -> int:
    """The checksum of the stored case (``case``, ``case_data``, ``case_path``)."""
    return crc32("\0".join((text, data, path)).encode())


def _value(v):
    return v.item() if hasattr(v, "item") and getattr(v, "size", 1) == 1 else v


def run_attrs(f) -> dict:
    """The root attributes of an open run file as plain values; one that cannot be read (a status torn
    by a kill while it was rewritten) is left out, its name listed under ``"_unreadable"``."""
    out, bad = {}, []
    for k in f.attrs:
        try:
            out[k] = _value(f.attrs[k])
        except (OSError, RuntimeError, KeyError, ValueError):
            bad.append(k)
    out["_unreadable"] = bad
    return out


def _is_complete(g) -> bool:
    try:
        a = g.attrs
        if "complete" in a:  # this layout: the commit marker
            return bool(a["complete"])
        return "time" in a  # an older file: a group with a time was written whole (as far as we know)
    except (OSError, RuntimeError, KeyError):
        return False


def snapshot_groups(f) -> list:
    """The complete snapshot groups of an open run file, in order (torn or unwritten ones left out)."""
    snaps = f.get("snapshots")
    if snaps is None:
        return []
    out = []
    try:
        names = sorted((k for k in snaps if k.isdigit()), key=int)
    except (OSError, RuntimeError):
        return []
    for k in names:
        try:
            g = snaps[k]
        except (OSError, RuntimeError, KeyError):
            continue
        if _is_complete(g):
            out.append(g)
    return out


def snapshot_problem(g) -> str | None:
    """Why the data of complete snapshot group ``g`` fail their checksums (None: intact or unchecked)."""
    a = g.attrs
    if "crc32" not in a:
        return None
    for name, want in zip(SNAPSHOT_FIELDS, np.asarray(a["crc32"]).tolist()):
        if crc32(g[name][()]) != want:
            return f"snapshot {g.name.rsplit('/', 1)[-1]}: {name} does not match its checksum (damaged)"
    return None


def probe_rows(g) -> int:
    """Probe rows every probe dataset of group ``g`` holds: a kill while rows were appended may leave the
    datasets one write apart, and a reader takes the rows they all have."""
    return min((ds.shape[0] for ds in g.values()), default=0)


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
    try:
        with h5py.File(path, "r") as f:
            attrs = run_attrs(f)
            if "case_data" not in attrs:
                refuse(f"{path} is not a warpsph run file (no readable case_data attribute)")
            got = json.loads(attrs["case_data"]).get("case", {}).get("scene")
            if scene is not None and got != scene:
                hint = "; warpsph report and warpsph plot read wedge runs" if got == "wedge" else ""
                refuse(f"{path} is a {got} run; {command} reads {scene} runs{hint}")
            if probes and "time" not in f.get("probes", {}):
                refuse(f"{path} holds no probe rows (the run stopped before it wrote any)")
    except OSError as exc:
        refuse(f"cannot read {path}: {exc}")
    except json.JSONDecodeError:
        refuse(f"{path}: its case_data attribute is not valid JSON (the file is damaged)")


# -- claiming the output path ------------------------------------------------------------------

def _lock(fd: int, path) -> None:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
            raise CaseError(f"{path} is open in another process (a run writing it, or a reader): "
                            "nothing was written; close it or choose another --out") from exc
        raise


def lock_existing(path, write: bool = False) -> int:
    """An exclusive ``flock`` on the existing file ``path`` (its descriptor); CaseError if another process holds it."""
    fd = os.open(path, os.O_RDWR if write else os.O_RDONLY)
    try:
        _lock(fd, path)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _describe(path) -> tuple[str, str]:
    """(kind, what) of an existing file: kind ``run`` (an unfinished warpsph run), ``finished`` or ``other``."""
    if path.stat().st_size == 0:
        return "other", "an empty file"
    if not h5py.is_hdf5(path):
        return "other", "not a warpsph run file (not HDF5)"
    try:
        with h5py.File(path, "r", locking=False) as f:
            a = run_attrs(f)
    except OSError:
        return "other", "an HDF5 file that cannot be read"
    if "case_data" not in a:
        return "other", "an HDF5 file that is not a warpsph run"
    if a.get("status") == "ok":
        return "finished", f"a finished run (status ok, {a.get('n_steps', '?')} steps)"
    return "run", f"an unfinished run ({a.get('status', 'status unreadable')})"


def claim(path, overwrite: bool = False, protected=()) -> int | None:
    """Check that a run may write ``path`` before anything is written; return the descriptor holding an
    exclusive lock on the existing file (None when there is none), to be released once it is replaced.

    Refused (CaseError): a directory; one of ``protected`` (the case file, its hooks file), even with
    ``overwrite``; a file another process holds open; a finished run or a file that is not a warpsph run,
    unless ``overwrite``. An unfinished run (failed, interrupted, killed) is replaced."""
    path = Path(path)
    for p in protected:
        p = Path(p)
        same = p.exists() and path.exists() and os.path.samefile(p, path)
        if same or path.resolve() == p.resolve():
            raise CaseError(f"--out {path} is the case's own file {p}: a run never writes over its case or hooks "
                            "file (--overwrite does not change that); choose another --out")
    if path.is_dir():
        raise CaseError(f"--out {path} is a directory; give a file name (e.g. {path / 'run.h5'})")
    if not path.exists():
        return None
    try:
        fd = lock_existing(path)
    except PermissionError as exc:
        raise CaseError(f"--out {path}: cannot open the existing file: {exc.strerror}") from exc
    try:
        kind, what = _describe(path)
        if kind != "run" and not overwrite:
            raise CaseError(f"--out {path} is {what}; nothing was written: choose another --out, or pass --overwrite "
                            "(overwrite=True) to replace it")
    except BaseException:
        os.close(fd)
        raise
    return fd


# -- the writer --------------------------------------------------------------------------------

def _fsync(fd):
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP):  # a file system without fsync: nothing to wait for
            raise


class Writer:
    """Writes one run file; :meth:`create` builds it (and :meth:`reopen` continues an existing one).

    Every write that fails raises :class:`WriteFailed`; after one, the writer writes nothing but
    a best-effort status (:meth:`finish`). Every group and dataset the writer touches stays open until
    :meth:`close` (``_o``): an h5py object freed by Python closes in HDF5, and a close may write (a
    dataset's caches), where a failure could not be raised to anyone and leaves h5py's bookkeeping
    broken (a segmentation fault at the next close); the file is opened without those caches too."""

    def __init__(self):
        self.f = None
        self.failed = None  #: the first WriteFailed, once a write failed
        self.fd = None  #: descriptor holding the exclusive lock on the run file
        self._o = {}  #: open groups and datasets by path

    def obj(self, path: str):
        """The group or dataset at ``path`` (kept open)."""
        got = self._o.get(path)
        if got is None:
            got = self._o[path] = self.f[path]
        return got

    def _keep(self, *objs):
        for o in objs:
            self._o[o.name.lstrip("/")] = o
        return objs[0] if objs else None

    # creation ----------------------------------------------------------------------------------
    @classmethod
    def create(cls, path, case, model, scheme_label: str, device: str, info: dict, time_origin: float,
               build: dict, probeset, state, n_snapshots: int, lock_fd: int | None = None, copy_from=None,
               initial=None):
        """Build the whole file in a temporary file beside ``path`` (root attributes, the probe datasets
        with the rows sampled so far, ``n_snapshots`` snapshot groups, both checkpoint slots), reserve its
        space on disk and rename it onto ``path``. ``lock_fd`` (from :func:`claim`) is closed once the
        old file is replaced (on failure the caller still holds it). ``copy_from`` = (old file, progress,
        checkpoint slot name): a resumed run's file rebuilt, with the old file's probe rows, snapshots and
        verified checkpoint up to ``progress``. ``initial(writer)`` writes a fresh run's first snapshot and
        checkpoint before the rename, so that every file at ``path`` holds a checkpoint to resume from.
        WriteFailed (nothing at ``path`` changed) if it cannot be written."""
        self = cls()
        self.path = Path(path)
        self.model = model
        self.n_snap = 0
        self.n_probe_rows = 0
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        _remove_stale(self.path)
        fd = None
        try:
            fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
            _lock(fd, tmp)
            self.f = open_h5(tmp, "w")
            self._layout(case, model, scheme_label, device, info, time_origin, build, probeset, state, n_snapshots)
            if copy_from is None:
                self.probes(probeset, _sync=False)
            else:
                self._copy(*copy_from)
            self.fd = fd
            if initial is not None:
                initial(self)
            self._sync()
            _reserve(fd)
            _fsync(fd)
            os.replace(tmp, self.path)
            _fsync_dir(self.path.parent)
        except BaseException as exc:
            self._shut()  # already failing: closing the temporary file writes nothing, and it goes
            self.fd = None
            for cleanup in (lambda: fd is not None and os.close(fd), lambda: tmp.unlink(missing_ok=True)):
                try:
                    cleanup()
                except OSError:
                    pass
            if isinstance(exc, WriteFailed):
                raise WriteFailed(self.path, "creating the file", exc.__cause__ or exc) from exc
            if isinstance(exc, (OSError, RuntimeError)):
                raise WriteFailed(self.path, "creating the file", exc) from exc
            raise
        if lock_fd is not None:  # the old file is replaced: its lock has done its work
            os.close(lock_fd)
        self.fd = fd
        return self

    def _layout(self, case, model, scheme_label, device, info, time_origin, build, probeset, state, n_snapshots):
        f = self.f
        a = f.attrs
        text, data = case.text, json.dumps(case.data)
        case_path = str(case.path.resolve()) if case.path else ""
        a["format"] = FORMAT
        a["scheme"] = scheme_label
        a["device"] = device
        a["n_particles"] = model.n_real
        a["n_steps"] = np.int64(0)
        a["dt"] = 0.0
        a["wall_time_s"] = 0.0
        a["version"] = __version__
        a["case"] = text
        a["case_data"] = data
        a["case_path"] = case_path
        a["case_crc32"] = np.int64(case_crc(text, data, case_path))
        a["complete"] = False
        a["status"] = "running"
        for k, v in info.items():
            a[f"info.{k}"] = v
        for k, v in (build or {}).items():  # how the solver built its pair loops (`neighbours.LoopBuild`; max_registers 0: no cap)
            a[f"build.{k}"] = v
        g = self._keep(f.create_group("probes"))
        g.attrs["time_origin"] = float(time_origin)
        g.attrs["names"] = json.dumps(["time"] + [p.name for p in probeset.probes])  # to tell a missing one
        cap = probeset.buf.shape[0]
        rows = max(1, len(probeset.times))  # an extent of at least 1 keeps the one chunk allocated
        for name, p in [("time", None)] + [(p.name, p) for p in probeset.probes]:
            ds = self._keep(ckpt.early_dataset(g, name, (rows,), np.float64, chunks=(cap,), maxshape=(cap,)))
            if p is not None:
                ds.attrs["unit"] = p.unit
                ds.attrs["description"] = p.description
                if p.position:
                    ds.attrs["position"] = p.position
        self._keep(f.create_group("snapshots"))
        n = model.n_real
        self._snapshot_shapes = {"x": ((n, 2), np.float32), "u": ((n, 2), np.float32), "v": ((n, 2), np.float32),
                                 "rho": ((n,), np.float32), "p": ((n,), np.float32),
                                 "stress": ((n, 3, 3), np.float32), "kind": ((n,), model.kind_host.dtype)}
        for k in range(n_snapshots):
            self._new_snapshot_group(k)
        self._keep(f.create_dataset("storage_order", data=model.ids.astype(np.int32)))
        self._keep(*ckpt.create_slots(f, state))

    def _copy(self, old, progress, slot: str):
        """Copy into the new file what a resumed run keeps of ``old``: the probe rows, the snapshots and the
        checkpoint (into slot a) up to ``progress``, bytes and attributes as they are."""
        rows = progress.n_probe_rows
        with open_h5(old, "r") as o:
            for name in self.f["probes"]:
                ds = self.obj(f"probes/{name}")
                ds.resize((max(1, rows),))
                ds[:rows] = o["probes"][name][:rows]
            for k in range(progress.n_snapshots):
                src, dst = o["snapshots"][str(k)], self.obj(f"snapshots/{k}")
                for name in SNAPSHOT_FIELDS:
                    self.obj(f"snapshots/{k}/{name}")[...] = src[name][()]
                for name in ("time", "crc32", "complete"):
                    dst.attrs.modify(name, src.attrs[name])
            src, dst = o[slot], self.obj("checkpoint/a")
            for name in ckpt.ARRAYS:
                self.obj(f"checkpoint/a/{name}")[...] = src[name][()]
            for name in src.attrs:
                dst.attrs.modify(name, src.attrs[name])
        self.n_snap = progress.n_snapshots
        self.n_probe_rows = rows

    def _new_snapshot_group(self, k):
        g = self._keep(self.obj("snapshots").create_group(str(k)))
        for name in SNAPSHOT_FIELDS:
            shape, dtype = self._snapshot_shapes[name]
            self._keep(ckpt.early_dataset(g, name, shape, dtype))
        g.attrs["time"] = float("nan")
        g.attrs["complete"] = False
        g.attrs.create("crc32", np.zeros(len(SNAPSHOT_FIELDS), np.uint32))
        return g

    # continuing -------------------------------------------------------------------------------
    @classmethod
    def reopen(cls, path, model, progress: "ckpt.Progress", lock_fd: int, drop_slots=()):
        """Open ``path`` in place to continue from ``progress`` (whose slot verified): snapshots after it
        are marked incomplete, probe rows after it dropped (the extent shrinks, the chunk stays), the slots
        in ``drop_slots`` (damaged) marked invalid. Only values are rewritten, as during a run. The writer
        holds ``lock_fd`` from here on (closed by :meth:`close`, or here if this fails)."""
        self = cls()
        self.path = Path(path)
        self.fd = lock_fd
        self.model = model
        try:
            self.f = open_h5(path, "r+")
            for g in snapshot_groups(self.f):
                self._keep(g)
                if int(g.name.rsplit("/", 1)[-1]) >= progress.n_snapshots:
                    g.attrs.modify("complete", False)
            for name in self.f["probes"]:
                ds = self.obj(f"probes/{name}")
                ds.resize((max(1, min(ds.shape[0], progress.n_probe_rows)),))
            for s in drop_slots:
                self.obj(f"checkpoint/{s}").attrs.modify("valid", False)
            self.f.attrs.modify("complete", False)
            self.f.attrs.modify("status", "running")
            self._sync()
        except (OSError, RuntimeError) as exc:
            self.failed = WriteFailed(self.path, "continuing the file", exc)
            self.close()
            raise self.failed from exc
        self.n_snap = progress.n_snapshots
        self.n_probe_rows = progress.n_probe_rows
        return self

    # writes -----------------------------------------------------------------------------------
    def _fail(self, what, exc):
        if self.failed is None:
            self.failed = WriteFailed(self.path, what, exc)
        raise self.failed from exc

    def _guard(self, what):
        if self.failed is not None:
            raise self.failed

    def _sync(self):
        """Flush HDF5's caches to the file and wait for the disk (so that a commit marker follows its data)."""
        self.f.flush()
        if self.fd is not None:
            _fsync(self.fd)

    def snapshot(self, state, time: float):
        """Write the next snapshot: data, flush, then its checksums and ``complete``, flush."""
        self._guard("snapshot")
        n, k = self.model.n_real, np.argsort(self.model.ids)  # k: the storage slot of each scene particle
        data = {"x": state.x.numpy()[:n][k], "u": state.u.numpy()[:n][k], "v": state.v.numpy()[:n][k],
                "rho": state.rho.numpy()[:n][k], "p": state.p.numpy()[:n][k],
                "stress": state.cauchy_stress(n).astype(np.float32)[k], "kind": self.model.kind_host[k]}
        try:
            name = str(self.n_snap)
            # a group beyond those planned (a schedule the plan missed by rounding) is created here, the one
            # structural change a run can make
            g = self.obj(f"snapshots/{name}") if name in self.obj("snapshots") else self._new_snapshot_group(self.n_snap)
            crcs = []
            for key in SNAPSHOT_FIELDS:
                ds = self.obj(f"snapshots/{name}/{key}")
                ds[...] = data[key]
                crcs.append(crc32(np.asarray(data[key], ds.dtype)))
            self._sync()
            g.attrs.modify("time", float(time))
            g.attrs.modify("crc32", np.array(crcs, np.uint32))
            g.attrs.modify("complete", True)
            self._sync()
        except (OSError, RuntimeError) as exc:
            self._fail(f"snapshot {self.n_snap}", exc)
        self.n_snap += 1

    def probes(self, probeset, _sync: bool = True):
        """Write the probe rows sampled since the last call (into the preallocated chunk)."""
        self._guard("probe rows")
        n = len(probeset.times)
        if n <= self.n_probe_rows:
            return
        try:
            vals = probeset.values()
            new = slice(self.n_probe_rows, n)
            cols = [("time", np.asarray(probeset.times[new], np.float64))]
            cols += [(p.name, vals[new, k]) for k, p in enumerate(probeset.probes)]
            for name, col in cols:
                ds = self.obj(f"probes/{name}")
                if ds.shape[0] < n:
                    ds.resize((n,))
                ds[new] = col
            if _sync:
                self._sync()
        except (OSError, RuntimeError) as exc:
            self._fail("probe rows", exc)
        self.n_probe_rows = n

    def checkpoint(self, state, progress: "ckpt.Progress"):
        """Write a checkpoint into the slot that does not hold the newest valid one (see checkpoint.write)."""
        self._guard("checkpoint")
        try:
            names = sorted(self.obj("probes"))
            crc = ckpt.probe_crc(self.obj, names, progress.n_probe_rows)
            ckpt.write(self.obj, state, progress, crc, self._sync)
        except (OSError, RuntimeError) as exc:
            self._fail("checkpoint", exc)

    def finish(self, **attrs):
        """Set root attributes (values of the types they were created with) and flush. After a failed write
        this is a best effort that raises nothing: the status may still reach the file."""
        try:
            for k, v in attrs.items():
                if k in self.f.attrs:
                    self.f.attrs.modify(k, v)
                else:
                    self.f.attrs[k] = v
            self._sync()
        except (OSError, RuntimeError) as exc:
            if self.failed is None:
                self._fail("root attributes", exc)

    def _shut(self):
        """Close after a failure: detach the file, then close every object and the file, raising nothing."""
        if self.f is not None:
            detach(self.f)
            _close_quietly(self.f)
        self._o.clear()

    def close(self):
        """Close the file and release the lock. After a failed write the file is detached first
        (:func:`detach`), so that closing it writes nothing more and cannot fail."""
        try:
            if self.f is not None and self.f.id.valid:
                if self.failed is not None:
                    self._shut()
                else:
                    try:
                        self.f.close()
                    except (OSError, RuntimeError) as exc:
                        self.failed = WriteFailed(self.path, "closing the file", exc)
                        self._shut()
                        raise self.failed from exc
            self._o.clear()
        finally:
            if self.fd is not None:
                os.close(self.fd)
                self.fd = None


def detach(f):
    """Point HDF5's descriptor of ``f`` at an anonymous in-memory file, so that what HDF5 still holds to
    write (metadata a failed flush could not write) goes nowhere: the run file keeps what reached it, and
    closing ``f`` (which flushes) succeeds instead of failing again, in Python's garbage collector if not
    here. Only for HDF5's default (sec2) driver; with another, nothing is done."""
    try:
        fd = f.id.get_vfd_handle()
    except (OSError, RuntimeError, ValueError, TypeError):
        return
    if not isinstance(fd, int) or fd < 0:
        return
    try:
        mem = os.memfd_create("warpsph-detached")
    except (OSError, AttributeError):
        return
    try:
        os.dup2(mem, fd)
    finally:
        os.close(mem)


def _close_quietly(f):
    try:
        if f.id.valid:
            f.close()
    except (OSError, RuntimeError):
        pass


def _remove_stale(path: Path):
    """Remove the temporary files of runs at ``path`` that died while making their file (no process holds
    their lock any more)."""
    for stale in path.parent.glob(f".{path.name}.*.tmp"):
        try:
            fd = os.open(stale, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            stale.unlink(missing_ok=True)
        except OSError:  # held: another run is making it right now
            pass
        finally:
            os.close(fd)


def _reserve(fd):
    """Reserve the file's blocks on disk, so that writing into its preallocated space cannot meet a full disk."""
    size = os.fstat(fd).st_size
    try:
        os.posix_fallocate(fd, 0, max(size, 1))
    except OSError as exc:
        if exc.errno in (errno.EINVAL, errno.EOPNOTSUPP, errno.ENOTSUP):  # the file system cannot: writes may still fail
            return
        raise


def _fsync_dir(folder):
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        _fsync(fd)
    finally:
        os.close(fd)


def chunk_span(interval: float, t_end: float, t: float) -> float:
    """Simulated time [s] the next chunk covers from ``t``: the probe interval, or what is left before
    ``t_end`` when that is shorter. What is left is taken as a whole interval when it differs from one by
    rounding only, so that a run ending on the probe schedule takes its last chunk exactly as a longer run
    takes that chunk (the same step, the same times: an extended run equals the longer one bit for bit)."""
    left = t_end - t
    return interval if left > interval * (1 - 1e-9) else left


def planned_snapshots(t: float, t_end: float, interval: float, dt_fixed: float, snap_every: float,
                      next_snapshot: float, max_chunks: int = 2_000_000) -> int:
    """How many snapshots a run from ``t`` to ``t_end`` writes after ``t``: the scheduled ones before the end
    (the runner's rule: at the first probe time on or after each, one per chunk) and the end's. The chunks
    are taken as the runner takes them, their length the probe interval (CFL step) or a whole even number
    of fixed steps. Past ``max_chunks`` the count is the schedule's length (the runner adds a group if that
    is one short)."""
    if not math.isfinite(snap_every):
        return 1
    n_chunks = (t_end - t) / interval
    if n_chunks > max_chunks:
        return int(math.ceil(max(0.0, t_end - max(t, next_snapshot)) / snap_every)) + 2
    count = 0
    while t < t_end * (1 - 1e-9):
        if dt_fixed > 0:
            n = max(2, 2 * int(round(chunk_span(interval, t_end, t) / (2 * dt_fixed))))
            t += n * dt_fixed
        else:
            t += chunk_span(interval, t_end, t)
        if t < t_end * (1 - 1e-9) and t >= next_snapshot * (1 - 1e-9):
            count += 1
            next_snapshot += snap_every
    return count + 1
