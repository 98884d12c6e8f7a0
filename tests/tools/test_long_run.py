"""validation/beam/long_run.py on the CPU at H/dx = 4 over a quarter period: row, energy, resume, chart."""

import json

import h5py
import numpy as np
import pytest

import warpsph
from warpsph.runtime.output import case_crc

pytestmark = pytest.mark.slow  # every test here runs a scene or a tool end to end

PERIODS = 0.25


@pytest.fixture
def long_run(monkeypatch):
    from validation.beam import long_run as module
    return module


def _args(tmp_path, *extra):
    return ["--device", "cpu", "--resolution", "4", "--periods", str(PERIODS), "--table", str(tmp_path / "t.jsonl"),
            "--runs", str(tmp_path / "runs"), "--chart", str(tmp_path / "chart.png"), *extra]


def _no_runs(monkeypatch, long_run):
    def refuse(*a, **kw):
        raise AssertionError("ran a variant that should have been skipped or resumed")
    monkeypatch.setattr(long_run.warpsph, "run", refuse)


def test_rows_energy_skip_and_chart(long_run, tmp_path, monkeypatch):
    assert long_run.main(_args(tmp_path, "--variants", "delta")) == 0
    table = tmp_path / "t.jsonl"
    (row,) = [json.loads(line) for line in table.read_text().splitlines()]
    assert (row["variant"], row["clamp"], row["resolution"], row["periods"], row["status"]) == \
        ("delta", "particles", 4, PERIODS, "ok")
    assert row["end"] == pytest.approx(PERIODS * row["theory_period_s"])
    assert row["device_name"] and row["n_steps"] > 0 and row["wall_time_s"] > 0
    # kinetic energy turns into strain energy over the first quarter period and the sum holds
    # (measured: within 0.4 %, strain energy 0.76 of the total at the end; a strain-energy probe off
    # by a factor 2 would miss by more than 30 %)
    e = [v / row["energy_initial_J"] for v in row["energy_J"]]
    assert row["energy_initial_J"] > 0 and max(abs(v - 1.0) for v in e) < 0.03
    with h5py.File(row["file"]) as f:
        assert f["probes/strain_energy"][-1] > 0.5 * row["energy_initial_J"]
    assert len(row["peaks_m"]) == len(row["peak_times_s"])
    png = tmp_path / "chart.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000

    before = table.read_text()
    png.unlink()
    _no_runs(monkeypatch, long_run)
    assert long_run.main(_args(tmp_path, "--variants", "delta")) == 0  # the row exists: nothing runs
    assert table.read_text() == before and png.is_file()  # the chart is redrawn from the table


def test_interrupted_run_file_is_continued(long_run, tmp_path, monkeypatch):
    """A run file left with a checkpoint half-way (as SIGTERM leaves it) is resumed, not rerun."""
    period = 7.2896e-3
    o = long_run.variant_overrides("delta", 4, "particles")
    o.update({"time.end": 0.5 * PERIODS * period, "time.checkpoint_interval": period})
    case = warpsph.load_case(long_run.BEAM, o)
    path = long_run.run_file(tmp_path / "runs", "delta", "particles", 4, PERIODS)
    path.parent.mkdir()
    warpsph.run(case, device="cpu", out=path, log=lambda m: None)
    with h5py.File(path, "r+") as f:  # what an interruption leaves: incomplete, the full time.end
        data = json.loads(f.attrs["case_data"])
        T = long_run.BeamTheory.from_case(data).period
        data["time"]["end"] = PERIODS * T
        f.attrs.update({"case_data": json.dumps(data), "complete": False, "status": "interrupted (SIGTERM)"})
        # the file states the longer run it was started as, so its case checksum covers the edited data
        f.attrs["case_crc32"] = np.int64(case_crc(str(f.attrs["case"]), f.attrs["case_data"], str(f.attrs["case_path"])))
        half = f["probes/time"][-1]
    _no_runs(monkeypatch, long_run)
    assert long_run.main(_args(tmp_path, "--variants", "delta")) == 0
    (row,) = [json.loads(line) for line in (tmp_path / "t.jsonl").read_text().splitlines()]
    assert row["status"] == "ok" and row["t_end_s"] == pytest.approx(PERIODS * T, rel=1e-3) and row["t_end_s"] > 1.9 * half


def test_bad_variant_is_reported(long_run, tmp_path, capsys):
    assert long_run.main(_args(tmp_path, "--variants", "delta", "riemann_p+test9")) == 2
    err = capsys.readouterr().err
    assert "long_run: error:" in err and "test9" in err
    assert not (tmp_path / "t.jsonl").exists()  # nothing ran: every variant is checked first
    assert long_run.main(_args(tmp_path, "--variants", "delta:quadratic")) == 2


def test_a_run_file_another_process_writes_is_left_alone(long_run, tmp_path):
    """A second long_run of the same variant must not take a run file that another process holds open for
    writing (HDF5's lock) for an unreadable one and start it over, which destroyed the first run's file."""
    import subprocess
    import sys

    path = tmp_path / "busy.h5"
    code = ("import sys, time, h5py; f = h5py.File(sys.argv[1], 'w'); f.attrs['status'] = 'running'; f.flush(); "
            "print('open', flush=True); time.sleep(30)")
    holder = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "open"
        with pytest.raises(warpsph.CaseError, match="open for writing by another process"):
            long_run._continuable(path)
    finally:
        holder.kill()
        holder.wait()
    assert path.stat().st_size > 0
