"""Fault injection: a run file survives a kill or a failed write at every write, damaged bytes are found,
a refused run leaves its --out as it was, signals are answered within a probe interval and while the
kernels compile, and runs too big for the machine are refused before anything is allocated.

Every write HDF5 makes goes through the writer's file object here (`Disk`) and is logged: a kill after
write k is the file made of the first k writes (what is on disk when a process dies is what it wrote).
Failed writes are real ones: from the k-th write call, HDF5's descriptor is read-only (`FailingDisk`). Every outcome must be a file that resumes and
ends bit for bit as the uninterrupted run (CPU), or a clear refusal (exit 2 or 3), never a traceback.
The counts are printed (``pytest -s``) and kept in ``COUNTS``.
"""

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpsph
from warpsph.cli import main
from warpsph.runtime import checkpoint as ckpt
from warpsph.runtime import output, runner
from warpsph.runtime.output import run_attrs, snapshot_groups
from warpsph.runtime.probes import ProbeSet
from warpsph.solver import Solver

ROOT = Path(__file__).resolve().parents[2]
BEAM = str(ROOT / "cases" / "beam.toml")
#: the short run every fault is injected into: about 200 particles, 6 probe intervals, snapshots and checkpoints
#: at 0, 30 and 60 us
SHORT = {"geometry.resolution": 4, "time.end": 6e-5, "time.snapshot_interval": 3e-5, "time.checkpoint_interval": 3e-5}
SETS = [a for k, v in SHORT.items() for a in ("--set", f"{k}={v}")]
COUNTS = {}


def _quiet(msg):
    pass


# -- the instrumented disk ------------------------------------------------------------------------

class Disk:
    """Every write of the run file, in order: (path, op, offset or size, bytes); renames as ("r", dst)."""

    def __init__(self):
        self.log = []


class _File(io.FileIO):
    def __init__(self, path, mode, disk):
        super().__init__(path, mode)
        self.disk, self.where = disk, str(path)
        if "w" in mode:  # opened truncated
            disk.log.append((self.where, "t", 0, b""))

    def write(self, b):
        self.disk.log.append((self.where, "w", self.tell(), bytes(b)))
        return super().write(b)

    def truncate(self, size=None):
        size = self.tell() if size is None else size
        self.disk.log.append((self.where, "t", size, b""))
        return super().truncate(size)


@pytest.fixture
def disk(monkeypatch):
    d = Disk()
    modes = {"w": "w+b", "r+": "r+b", "r": "rb"}
    monkeypatch.setattr(output, "open_h5", lambda path, mode: h5py.File(_File(path, modes[mode], d), mode))
    replace = os.replace

    def logged_replace(src, dst):
        d.log.append((str(src), "r", 0, str(dst).encode()))
        replace(src, dst)

    monkeypatch.setattr(os, "replace", logged_replace)
    return d


def _image(log, k, target, before=None):
    """The bytes at ``target`` after the first ``k`` writes of ``log``, where it held ``before`` (None: no file
    there). A file object keeps writing to its file after a rename: ``name`` follows it."""
    files, writes, name = ({} if before is None else {str(target): bytearray(before)}), 0, {}
    for where, op, off, data in log:
        where = name.get(where, where)
        if op == "w":
            if writes == k:
                break
            writes += 1
            b = files.setdefault(where, bytearray())
            if len(b) < off:
                b.extend(b"\0" * (off - len(b)))
            b[off:off + len(data)] = data
        elif op == "t":
            b = files.setdefault(where, bytearray())
            del b[off:]
            b.extend(b"\0" * (off - len(b)))
        else:
            files[data.decode()] = files.pop(where, bytearray())
            name[where] = data.decode()
    got = files.get(str(target))
    return None if got is None else bytes(got)


def _writes(log):
    return sum(1 for e in log if e[1] == "w")


def _record_checkpoints(monkeypatch):
    """{serial: (progress, arrays)} of every checkpoint the run writes (a fresh run numbers them 0, 1, ...)."""
    seen = {}
    write = ckpt.write

    def recording(f, state, progress, probes_crc, sync):
        name = write(f, state, progress, probes_crc, sync)
        seen[len(seen)] = (asdict(progress), {a: getattr(state, a).numpy().copy() for a in ckpt.ARRAYS})
        return name

    monkeypatch.setattr(ckpt, "write", recording)
    return seen


# -- comparing runs -----------------------------------------------------------------------------

def assert_same_run(a_path, b_path):
    """Two finished run files hold the same run: status, counters, final checkpoint, every probe row and
    every complete snapshot, bit for bit."""
    with h5py.File(a_path) as a, h5py.File(b_path) as b:
        assert a.attrs["status"] == b.attrs["status"] == "ok" and a.attrs["complete"] and b.attrs["complete"]
        assert a.attrs["n_steps"] == b.attrs["n_steps"] and a.attrs["dt"] == b.attrs["dt"]
        ga, gb = ckpt.latest(a), ckpt.latest(b)
        assert ckpt.read_progress(ga).time == ckpt.read_progress(gb).time
        for name in ckpt.ARRAYS:
            np.testing.assert_array_equal(ga[name][()], gb[name][()], err_msg=name)
        assert sorted(a["probes"]) == sorted(b["probes"])
        for name in b["probes"]:
            np.testing.assert_array_equal(a["probes"][name][()], b["probes"][name][()], err_msg=name)
        sa, sb = snapshot_groups(a), snapshot_groups(b)
        assert [g.name for g in sa] == [g.name for g in sb]
        for ga_, gb_ in zip(sa, sb):
            assert ga_.attrs["time"] == gb_.attrs["time"]
            for k in output.SNAPSHOT_FIELDS:
                np.testing.assert_array_equal(ga_[k][()], gb_[k][()], err_msg=f"{ga_.name}/{k}")


def _clear(err: str) -> bool:
    """stderr of a refusal: our lines only, no traceback."""
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("Warp CUDA warning")]
    return "Traceback" not in err and all(ln.startswith("warpsph:") for ln in lines)


def _readers_work(path, tmp, capsys):
    """report, stability, export, render, plot and view read the file or refuse it cleanly."""
    for cmd in (["report", str(path)], ["stability", str(path)], ["export", str(path), "--vtk", str(tmp / "vtk")],
                ["render", str(path), "--field", "p", "--backend", "matplotlib", "--out", str(tmp / "r.png")],
                ["plot", str(path), "--out", str(tmp / "p.png")],
                ["view", str(path), "--field", "p", "--out", str(tmp / "v.gif")]):
        rc = main(cmd)
        err = capsys.readouterr().err
        assert rc in (0, 2, 4), (cmd, rc, err)
        assert "Traceback" not in err, (cmd, err)


def _light_read(path):
    """What every reader reads, through the output helpers: must not raise on any image."""
    with h5py.File(path, "r") as f:
        run_attrs(f)
        for g in snapshot_groups(f):
            for k in output.SNAPSHOT_FIELDS:
                g[k][()]
        for ds in f["probes"].values():
            ds[()]
        ckpt.usable(f)


def _outputs(path):
    """(probe rows, complete snapshots) of a run file, as arrays."""
    with h5py.File(path) as f:
        rows = {k: f["probes"][k][()] for k in f["probes"]}
        snaps = {g.name: {"time": g.attrs["time"], **{k: g[k][()] for k in output.SNAPSHOT_FIELDS}}
                 for g in snapshot_groups(f)}
    return rows, snaps


def _resumable_as(path, seen, ref, where):
    """The (serial, status torn) of the checkpoint --resume takes from ``path``, after checking that it is
    the uninterrupted run's checkpoint of that serial (``seen``) and that the probe rows and snapshots it keeps
    are the uninterrupted run's (``ref``): a resume from it then continues the uninterrupted run."""
    ref_rows, ref_snaps = ref
    with h5py.File(path) as f:
        good = next(((g, ok) for g, ok, _ in ckpt.usable(f) if ok is not None), None)
        assert good is not None, f"{where}: no intact checkpoint"
        g, (progress, arrays) = good
        serial = int(g.attrs["serial"])
        want_progress, want_arrays = seen[serial]
        got = asdict(progress)
        assert {**got, "wall_time_s": 0} == {**want_progress, "wall_time_s": 0}, where  # wall time: this run's
        for a in ckpt.ARRAYS:
            np.testing.assert_array_equal(arrays[a], want_arrays[a], err_msg=f"{where}: {a}")
        for name, rows in ref_rows.items():
            np.testing.assert_array_equal(f["probes"][name][:progress.n_probe_rows], rows[:progress.n_probe_rows])
        kept = snapshot_groups(f)
        assert len(kept) >= progress.n_snapshots, where
        for s in kept:  # every snapshot a reader sees is whole, also those after the checkpoint
            assert s.attrs["time"] == ref_snaps[s.name]["time"], where
            for key in output.SNAPSHOT_FIELDS:
                np.testing.assert_array_equal(s[key][()], ref_snaps[s.name][key], err_msg=f"{where}: {s.name}/{key}")
        return serial, bool(run_attrs(f)["_unreadable"])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The short run, uninterrupted."""
    out = tmp_path_factory.mktemp("ref") / "ref.h5"
    assert warpsph.run(warpsph.load_case(BEAM, SHORT), out=out, log=_quiet).status == "ok"
    return out


# -- 2. a kill at every write -------------------------------------------------------------------

def test_a_kill_at_every_write_leaves_a_file_that_resumes_bit_for_bit(disk, reference, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run.h5"
    shutil.copy(reference, out)  # an unfinished run there, which the new run replaces
    with h5py.File(out, "r+") as f:
        f.attrs.modify("status", "running")
    old = out.read_bytes()
    seen = _record_checkpoints(monkeypatch)
    assert warpsph.run(warpsph.load_case(BEAM, SHORT), out=out, log=_quiet).status == "ok"
    monkeypatch.undo()  # the images are read and resumed without instrumentation
    assert_same_run(out, reference)
    log, n = list(disk.log), _writes(disk.log)
    ref = _outputs(reference)
    outcomes = {"the old file as it was": 0, "resumes from its newest intact checkpoint": 0}
    classes = {}
    img = tmp_path / "killed.h5"
    for k in range(n + 1):
        data = _image(log, k, out, old)
        if data == old:
            outcomes["the old file as it was"] += 1
            continue
        img.write_bytes(data)
        _light_read(img)
        key = _resumable_as(img, seen, ref, f"kill after write {k}")
        if k % 40 == 0 or key[1] or k == n:  # the command-line readers: every 40th image, every torn status
            _readers_work(img, tmp_path, capsys)
        classes.setdefault(key, k)
        outcomes["resumes from its newest intact checkpoint"] += 1
    # one full resume per kind of image (newest intact checkpoint, a torn status): the resumed run is the
    # uninterrupted one, bit for bit; the others hold the same checkpoint and outputs, checked above
    resumed = 0
    for key, k in sorted(classes.items(), key=lambda kv: kv[1]):
        img.write_bytes(_image(log, k, out))
        rc = main(["run", "--resume", str(img)])
        err = capsys.readouterr().err
        assert rc == 0, (k, err)
        assert_same_run(img, reference)
        resumed += 1
    COUNTS["kill"] = {"kill points": n + 1, **outcomes, "kinds of image (checkpoint, torn status)": sorted(classes),
                      "full resumes compared bit for bit": resumed}
    print("\nkill at every write:", json.dumps(COUNTS["kill"], indent=1))
    assert sum(outcomes.values()) == n + 1 and all(outcomes.values())
    assert resumed >= 3  # the start's, the middle's and the end's checkpoint


# -- 3. a failed write at every write -----------------------------------------------------------

#: the h5py calls through which the writer writes: from the k-th on, HDF5's own writes fail
WRITE_CALLS = ((h5py.Dataset, "__setitem__"), (h5py.Dataset, "resize"), (h5py.AttributeManager, "modify"),
               (h5py.AttributeManager, "__setitem__"), (h5py.File, "flush"), (h5py.Group, "create_dataset"),
               (h5py.Group, "create_group"))


class FailingDisk:
    """At the ``fail_at``-th write call of h5py (`WRITE_CALLS`), the run file's descriptor (HDF5's sec2
    driver's) is swapped for a read-only one on the same file, so that every write HDF5 makes from then on
    fails in the system (EBADF), as on a disk that stopped taking writes, while reads still work.
    ``persistent=False``: the descriptor is given back after that one call (a failure that passes)."""

    def __init__(self, monkeypatch):
        self.calls, self.fail_at, self.persistent = 0, None, True
        for cls, name in WRITE_CALLS:
            monkeypatch.setattr(cls, name, self._wrap(getattr(cls, name)))

    def _wrap(self, orig):
        def call(obj, *args, **kwargs):
            k, self.calls = self.calls, self.calls + 1
            if k != self.fail_at:
                return orig(obj, *args, **kwargs)
            fid = h5py.h5i.get_file_id(obj._id if isinstance(obj, h5py.AttributeManager) else obj.id)
            fd = fid.get_vfd_handle()
            saved, ro = os.dup(fd), os.open(f"/proc/self/fd/{fd}", os.O_RDONLY)  # the same file (renamed or not)
            os.dup2(ro, fd)
            os.close(ro)
            try:
                return orig(obj, *args, **kwargs)
            finally:
                if not self.persistent:
                    os.dup2(saved, fd)
                os.close(saved)

        return call


@pytest.mark.parametrize("persistent", [True, False], ids=["from-then-on", "one-call"])
def test_a_failed_write_at_every_write_is_a_clear_error_and_resumes(reference, tmp_path, capsys, monkeypatch,
                                                                       persistent):
    """Writes failing from the k-th write call on (or at that call alone), for every k of the short run: exit 3
    with one clear line, nothing at --out if it failed while the file was made (the temporary file removed),
    else a status saying so where it could still be written and a file that resumes to the uninterrupted
    run bit for bit."""
    disk = FailingDisk(monkeypatch)
    disk.persistent = persistent
    seen = _record_checkpoints(monkeypatch)
    out = tmp_path / "run.h5"
    assert main(["run", BEAM, *SETS, "--out", str(out)]) == 0
    capsys.readouterr()
    n, ref, seen = disk.calls, _outputs(reference), dict(seen)  # the uninterrupted run's checkpoints
    counts = {"write calls": n, "exit 3 with a clear error": 0, "no file (failed while making it)": 0,
              "status 'write failed' written": 0, "resumable from the run's own checkpoint": 0,
              "full resumes compared bit for bit": 0, "ended ok (HDF5 wrote it again at the next flush)": 0}
    classes = {}
    step = 1 if persistent else 10
    for k in range(0, n, step):
        out.unlink(missing_ok=True)
        disk.fail_at, disk.calls = k, 0
        rc = main(["run", BEAM, *SETS, "--out", str(out)])
        err = capsys.readouterr().err
        disk.fail_at = None
        if rc == 0 and not persistent:  # the failed call only filled HDF5's cache, written at the next flush
            assert_same_run(out, reference)
            counts["ended ok (HDF5 wrote it again at the next flush)"] += 1
            continue
        assert rc == 3 and "Traceback" not in err, (k, rc, err)
        # one line says it: an error before the run started, the run's status once it had
        said = [ln for ln in err.splitlines() if ln.startswith(("warpsph: error: cannot write", "warpsph: write failed"))]
        assert len(said) == 1 and (_clear(err) or said[0].startswith("warpsph: write failed")), (k, err)
        counts["exit 3 with a clear error"] += 1
        assert not list(tmp_path.glob(".*.tmp")), k
        if not out.exists():
            assert "creating the file" in err, (k, err)
            counts["no file (failed while making it)"] += 1
            continue
        with h5py.File(out) as f:
            status = run_attrs(f).get("status", "")
        assert status == "running" or status.startswith("write failed"), (k, status)
        written = status.startswith("write failed")
        counts["status 'write failed' written"] += written
        key = (*_resumable_as(out, seen, ref, f"write failing from call {k}"), written)
        counts["resumable from the run's own checkpoint"] += 1
        if key not in classes:  # one full resume per kind (checkpoint, torn status, status written)
            classes[key] = k
            rc = main(["run", "--resume", str(out)])
            err = capsys.readouterr().err
            assert rc == 0, (k, err)
            assert_same_run(out, reference)
            counts["full resumes compared bit for bit"] += 1
    what = "from then on" if persistent else "one call, every 10th"
    COUNTS[f"failed write ({what})"] = counts
    print(f"\nfailed write at every write call ({what}):", json.dumps(counts, indent=1))
    assert counts["full resumes compared bit for bit"] >= 2 and counts["no file (failed while making it)"]
    if persistent:
        assert counts["exit 3 with a clear error"] == n
    else:
        assert counts["status 'write failed' written"] == counts["resumable from the run's own checkpoint"]


# -- 4. damaged bytes ---------------------------------------------------------------------------

def _flip(path, offset):
    with open(path, "r+b") as fh:
        fh.seek(offset)
        b = fh.read(1)
        fh.seek(offset)
        fh.write(bytes([b[0] ^ 0x5A]))


@pytest.fixture(scope="module")
def extended(tmp_path_factory):
    """The short run to 90 us, uninterrupted: what an extended resume must equal."""
    out = tmp_path_factory.mktemp("ext") / "ext.h5"
    assert warpsph.run(warpsph.load_case(BEAM, {**SHORT, "time.end": 9e-5}), out=out, log=_quiet).status == "ok"
    return out


def test_damaged_bytes_are_detected(reference, extended, tmp_path, capsys):
    """One byte flipped in each checkpoint array, each probe dataset, the stored case text and data, and an
    edit of a checkpoint counter and of the stored scheme: the damaged checkpoint is passed over for the
    other one (the run then resumes to the uninterrupted result bit for bit) or the resume is refused with a
    clear error; never a silently different run."""
    with h5py.File(reference) as f:
        newest = ckpt.latest(f).name
        targets = [(f"{s}/{a}", f[f"checkpoint/{s}/{a}"].id.get_offset()) for s in ckpt.SLOTS for a in ckpt.ARRAYS]
        targets += [(f"probes/{k}", f["probes"][k].id.get_chunk_info(0).byte_offset) for k in f["probes"]]
        raw = reference.read_bytes()
        for attr in ("case", "case_data"):  # the stored case lives in HDF5's global heap: find its bytes
            text = str(f.attrs[attr]).encode()
            at = raw.find(text[len(text) // 2: len(text) // 2 + 40])
            assert at > 0
            targets.append((f"attribute {attr}", at + 10))
    counts = {"damages tried": 0, "resumed from the other checkpoint, bit for bit": 0, "refused with a clear error": 0}
    for what, offset in targets:
        path = tmp_path / "damaged.h5"
        shutil.copy(reference, path)
        _flip(path, offset)
        rc = main(["run", "--resume", str(path), "--set", "time.end=9e-5"])
        err = capsys.readouterr().err
        counts["damages tried"] += 1
        assert "Traceback" not in err, (what, err)
        if what.startswith(("a/", "b/")):
            assert rc == 0, (what, err)
            assert "does not match its checksum" in err
            assert_same_run(path, extended)
            counts["resumed from the other checkpoint, bit for bit"] += 1
        else:  # rows both checkpoints count, or the stored case: nothing intact to resume from
            assert rc == 2 and _clear(err), (what, rc, err)
            assert "checksum" in err or "damaged" in err, err
            counts["refused with a clear error"] += 1
    for what, edit in (("counter", lambda f: f[newest].attrs.modify("step", 3)),
                       ("scheme", lambda f: f.attrs.__setitem__("case_data", f.attrs["case_data"].replace(
                           '"scheme": "delta"', '"scheme": "plain"')))):
        path = tmp_path / "edited.h5"
        shutil.copy(reference, path)
        with h5py.File(path, "r+") as f:
            edit(f)
        rc = main(["run", "--resume", str(path), "--set", "time.end=9e-5"])
        err = capsys.readouterr().err
        counts["damages tried"] += 1
        if what == "counter":
            assert rc == 0 and "counters do not match their checksum" in err, err
            assert_same_run(path, extended)
            counts["resumed from the other checkpoint, bit for bit"] += 1
        else:
            assert rc == 2 and "does not match its checksum" in err and "another case" in err and _clear(err), err
            counts["refused with a clear error"] += 1
    COUNTS["damage"] = counts
    print("\ndamaged bytes:", json.dumps(counts, indent=1))


def test_a_damaged_snapshot_is_skipped_by_export(reference, tmp_path, capsys):
    path = tmp_path / "snap.h5"
    shutil.copy(reference, path)
    with h5py.File(path) as f:
        offset = f["snapshots/1/v"].id.get_offset()
    _flip(path, offset + 3)
    assert main(["export", str(path), "--vtk", str(tmp_path / "vtk")]) == 0
    err = capsys.readouterr().err
    assert "snapshot 1: v does not match its checksum" in err
    assert sorted(p.name for p in (tmp_path / "vtk").glob("*.vtp")) == ["snap_0000.vtp", "snap_0002.vtp"]


# -- 1. a refused run leaves --out as it was ------------------------------------------------------

def test_out_that_may_not_be_written_is_left_untouched(reference, tmp_path, capsys):
    cases = tmp_path / "cases"
    cases.mkdir()
    text = Path(BEAM).read_text()
    if "hooks =" not in text:  # a case with a hooks file (the shipped beam may use a built-in formula only)
        text = text.replace("[case]\n", '[case]\nhooks = "beam_hooks.py"\n', 1)
    (cases / "beam.toml").write_text(text)
    shutil.copy(ROOT / "cases" / "beam_hooks.py", cases / "beam_hooks.py")
    case = str(cases / "beam.toml")
    done = tmp_path / "done.h5"
    shutil.copy(reference, done)
    text = tmp_path / "notes.txt"
    text.write_text("my notes\n")
    for target, needle in ((done, "is a finished run"), (text, "not a warpsph run file")):
        before = target.read_bytes()
        assert main(["run", case, *SETS, "--out", str(target)]) == 2
        err = capsys.readouterr().err
        assert needle in err and "--overwrite" in err and _clear(err), err
        assert target.read_bytes() == before
    for target in (cases / "beam.toml", cases / "beam_hooks.py"):
        before = target.read_bytes()
        for extra in ([], ["--overwrite"]):
            assert main(["run", case, *SETS, "--out", str(target), *extra]) == 2
            err = capsys.readouterr().err
            assert "never writes over its case or hooks file" in err and _clear(err), err
            assert target.read_bytes() == before
    assert main(["run", case, *SETS, "--out", str(text), "--overwrite"]) == 0  # asked for: replaced
    capsys.readouterr()
    assert_same_run(text, reference)
    unfinished = tmp_path / "unfinished.h5"
    shutil.copy(reference, unfinished)
    with h5py.File(unfinished, "r+") as f:
        f.attrs.modify("status", "interrupted (SIGTERM) at t = 3e-05 s")
    assert main(["run", case, *SETS, "--out", str(unfinished)]) == 0  # a run not finished is replaced
    assert_same_run(unfinished, reference)


def test_a_temporary_file_left_by_a_killed_run_is_removed(reference, tmp_path):
    """A run killed while it made its file leaves ``.NAME.PID.tmp`` beside it; the next run there removes it,
    but not one that another run, still making its file, holds."""
    import fcntl

    out = tmp_path / "run.h5"
    stale, held = tmp_path / ".run.h5.1.tmp", tmp_path / ".run.h5.2.tmp"
    stale.write_bytes(b"half a file")
    held.write_bytes(b"being made")
    fd = os.open(held, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        assert main(["run", BEAM, *SETS, "--out", str(out)]) == 0
    finally:
        os.close(fd)
    assert not stale.exists() and held.exists()
    assert_same_run(out, reference)


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


def test_a_file_held_by_another_process_is_refused_and_left_intact(reference, tmp_path, capsys):
    """A run in progress holds its file: a second run with the same --out is refused (exit 2) and the
    first one ends ok with its file intact; a file a reader holds open is refused and unchanged."""
    held = tmp_path / "held.h5"
    shutil.copy(reference, held)
    before = held.read_bytes()
    reader = subprocess.Popen([sys.executable, "-c", f"import h5py, sys; f = h5py.File({str(held)!r}); print('open', "
                               "flush=True); sys.stdin.read()"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert reader.stdout.readline().strip() == "open"
        assert main(["run", BEAM, *SETS, "--out", str(held), "--overwrite"]) == 2
        err = capsys.readouterr().err
        assert "is open in another process" in err and _clear(err), err
    finally:
        reader.communicate("")
    assert held.read_bytes() == before
    running = tmp_path / "running.h5"
    p = subprocess.Popen([sys.executable, "-m", "warpsph.cli", "run", BEAM, "--set", "geometry.resolution=4",
                          "--set", "time.end=1.5e-3", "--set", "time.progress_interval=0.1", "--out", str(running)],
                         stderr=subprocess.PIPE, text=True, env=_env(), cwd=ROOT)
    try:
        for line in p.stderr:
            if line.startswith("t ="):
                break
        assert main(["run", BEAM, *SETS, "--out", str(running), "--overwrite"]) == 2
        err = capsys.readouterr().err
        assert "is open in another process" in err and _clear(err), err
        assert p.communicate(timeout=120)[0] is None and p.returncode == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    with h5py.File(running) as f:
        assert f.attrs["status"] == "ok" and ckpt.latest(f) is not None
        assert len(snapshot_groups(f)) == len(f["snapshots"]) >= 2


# -- 5. bounded answers and sizes -----------------------------------------------------------------

@pytest.mark.parametrize("sets,needle", [
    (["geometry.resolution=20000"], "of cpu memory"),
    (["time.probe_interval=1e-13", "time.end=0.01"], "probe rows"),
    (["material.density=1e-9"], "steps"),
], ids=["resolution", "probe-interval", "tiny-density"])
def test_a_run_beyond_the_machine_is_refused_before_anything_is_allocated(sets, needle, tmp_path, capsys):
    out = tmp_path / "big.h5"
    t = time.perf_counter()
    rc = main(["run", BEAM, *[a for s in sets for a in ("--set", s)], "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and "--no-size-check" in err and _clear(err), err
    assert not out.exists() and time.perf_counter() - t < 20


def test_sigterm_is_answered_inside_a_long_probe_interval(tmp_path):
    """A tiny density (an acoustic step of about 1e-13 s: a probe interval of 1e8 steps) run past the size
    check: SIGTERM ends it within seconds, status interrupted, at the start's checkpoint."""
    out = tmp_path / "slow.h5"
    p = subprocess.Popen([sys.executable, "-m", "warpsph.cli", "run", BEAM, "--set", "geometry.resolution=4",
                          "--set", "material.density=1e-9", "--no-size-check", "--out", str(out)],
                         stderr=subprocess.PIPE, text=True, env=_env(), cwd=ROOT)
    for line in p.stderr:
        if line.startswith("kernels ready"):
            break
    time.sleep(1.0)
    t = time.perf_counter()
    p.send_signal(signal.SIGTERM)
    try:
        rest = p.communicate(timeout=20)[1]
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        pytest.fail("SIGTERM was not answered within 20 s")
    assert p.returncode == 128 + signal.SIGTERM, rest
    assert time.perf_counter() - t < 5.0
    assert "interrupted (SIGTERM)" in rest and "Traceback" not in rest
    with h5py.File(out) as f:
        assert f.attrs["status"].startswith("interrupted (SIGTERM) at t = 0 s")
        assert ckpt.read_progress(ckpt.latest(f)).step == 0


def _signal_after(monkeypatch, target, name, calls, sig):
    """Send ``sig`` to this process at the ``calls``-th call of ``target.name`` (it is then caught by the run)."""
    orig = getattr(target, name)
    seen = [0]

    def wrapper(*args, **kwargs):
        out = orig(*args, **kwargs)
        seen[0] += 1
        if seen[0] == calls:
            os.kill(os.getpid(), sig)
        return out

    monkeypatch.setattr(target, name, wrapper)


@pytest.mark.parametrize("integrator", ["midpoint", "extrapolated"])
def test_an_interrupt_between_pieces_of_a_chunk_resumes_bit_for_bit(integrator, tmp_path, monkeypatch, capsys):
    """Every chunk stepped one double step at a time (as a slow run would be): the result is the same, and a
    SIGTERM inside a chunk returns to the chunk's start, checkpoints it and resumes to the same result. (The
    extrapolated integrator's first double step of a chunk differs from the others: a piece must not restart it.)"""
    sets = [*SETS, "--set", f"solver.integrator={integrator}"]
    reference = tmp_path / "plain.h5"
    assert main(["run", BEAM, *sets, "--out", str(reference)]) == 0
    monkeypatch.setattr(runner, "PIECE_S", 0.0)
    calls, ends = [0], []  # double steps taken (not the compile step's), their number at each chunk's end
    step, sample, warm = Solver._double_step, ProbeSet.sample, Solver._warm_up
    compiling = [False]

    def counted(*args, **kwargs):
        calls[0] += not compiling[0]
        return step(*args, **kwargs)

    def warming(*args, **kwargs):
        compiling[0] = True
        try:
            return warm(*args, **kwargs)
        finally:
            compiling[0] = False

    def sampled(*args, **kwargs):
        ends.append(calls[0])
        return sample(*args, **kwargs)

    monkeypatch.setattr(Solver, "_double_step", counted)
    monkeypatch.setattr(Solver, "_warm_up", warming)
    monkeypatch.setattr(ProbeSet, "sample", sampled)
    whole = tmp_path / "pieces.h5"
    assert main(["run", BEAM, *sets, "--out", str(whole)]) == 0
    assert_same_run(whole, reference)
    monkeypatch.setattr(Solver, "_double_step", step)
    monkeypatch.setattr(Solver, "_warm_up", warm)
    monkeypatch.setattr(ProbeSet, "sample", sample)
    out = tmp_path / "cut.h5"
    start, end = ends[4], ends[5]  # the 5th of 6 chunks
    assert end - start >= 2
    compile_calls = 1 if integrator == "extrapolated" else 0  # the compile step is one double step there
    _signal_after(monkeypatch, Solver, "_double_step", compile_calls + start + (end - start) // 2, signal.SIGTERM)
    steps_before = 2 * start
    assert main(["run", BEAM, *sets, "--out", str(out)]) == 128 + signal.SIGTERM
    monkeypatch.undo()
    with h5py.File(out) as f:
        pr = ckpt.read_progress(ckpt.latest(f))
        assert f.attrs["status"].startswith("interrupted (SIGTERM)") and pr.step == steps_before  # the chunk's start
    assert main(["run", "--resume", str(out)]) == 0
    assert_same_run(out, reference)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_kernels_compile_ends_the_run_cleanly(sig, reference, tmp_path, monkeypatch, capsys):
    out = tmp_path / "compiling.h5"
    _signal_after(monkeypatch, Solver, "_warm_up", 1, sig)
    assert main(["run", BEAM, *SETS, "--out", str(out)]) == 128 + sig
    err = capsys.readouterr().err
    monkeypatch.undo()
    assert f"interrupted ({signal.Signals(sig).name})" in err and "Traceback" not in err
    with h5py.File(out) as f:
        assert f.attrs["status"].startswith(f"interrupted ({signal.Signals(sig).name}) at t = 0 s")
    assert main(["run", "--resume", str(out)]) == 0
    assert_same_run(out, reference)


def test_resume_on_the_device(device, tmp_path, monkeypatch, capsys):
    """A run interrupted by SIGTERM and resumed on the same device; on the CPU bit for bit with the
    uninterrupted run, on CUDA to float32 round-off (ghost-free beam, graph replays: docs/RELIABILITY.md)."""
    sets = [*SETS, "--device", device]
    whole = tmp_path / "whole.h5"
    assert main(["run", BEAM, *sets, "--out", str(whole)]) == 0
    out = tmp_path / "cut.h5"
    _signal_after(monkeypatch, ProbeSet, "sample", 4, signal.SIGTERM)
    assert main(["run", BEAM, *sets, "--out", str(out)]) == 128 + signal.SIGTERM
    monkeypatch.undo()
    assert main(["run", "--resume", str(out)]) == 0
    if device == "cpu":
        assert_same_run(out, whole)
        return
    with h5py.File(out) as a, h5py.File(whole) as b:
        assert a.attrs["status"] == "ok" and a.attrs["n_steps"] == b.attrs["n_steps"]
        for name in b["probes"]:
            np.testing.assert_allclose(a["probes"][name][()], b["probes"][name][()], rtol=1e-4, atol=1e-9)
