"""Bad input gives a one-line error and a non-zero exit, never a traceback."""

import subprocess
import sys
from pathlib import Path

import pytest

from warpsph.cli import main

BEAM = str(Path(__file__).resolve().parents[2] / "cases" / "beam.toml")

BAD = [
    (["--set", "material.youngs_modulus=0"], "material.youngs_modulus"),
    (["--set", "material.youngs_modulus=-2e9"], "material.youngs_modulus"),
    (["--set", "material.poisson_ratio=0.5"], "material.poisson_ratio"),
    (["--set", "material.poisson_ratio=-1.2"], "material.poisson_ratio"),
    (["--set", "geometry.resolution=1"], "geometry.resolution"),
    (["--set", "geometry.resolution=2.5"], "geometry.resolution"),
    (["--set", "solver.scheme=sph_magic"], "solver.scheme"),
    (["--set", "solver.muscl=test1"], "solver.muscl"),
    (["--set", "geometry.lenght=0.5"], "did you mean 'length'"),
    (["--set", "solver.cfl=two"], "solver.cfl"),
    (["--set", "geometry.resolution=7"], "whole number"),
    (["--device", "tpu"], "device"),
]


@pytest.mark.parametrize("args,needle", BAD)
def test_bad_input_is_one_line_error(args, needle, capsys, tmp_path):
    rc = main(["run", BEAM, "--out", str(tmp_path / "x.h5"), *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err
    assert "Traceback" not in err
    assert all(line.startswith("warpsph: error:") for line in err.strip().splitlines())


def test_missing_file_and_malformed_toml(capsys, tmp_path):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "not found" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[case\nscene = beam")
    assert main(["run", str(bad)]) == 2
    assert "malformed TOML" in capsys.readouterr().err


def test_every_problem_is_listed(capsys, tmp_path):
    rc = main(["run", BEAM, "--set", "material.density=-1", "--set", "solver.alpha=-3", "--set", "foo.bar=1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "material.density" in err and "solver.alpha" in err and "[foo]" in err


def test_consistency_checks_run_beside_a_type_error(capsys):
    """muscl against scheme and the output intervals are checked although another key is out of range;
    the fixed-dt check that needs the broken material is skipped, not crashed."""
    rc = main(["run", BEAM, "--set", "material.youngs_modulus=-1", "--set", "solver.muscl=test1",
               "--set", "time.snapshot_interval=1e-9", "--set", "time.dt=1e-9"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    assert "material.youngs_modulus" in err and "solver.muscl = 'test1'" in err and "time.snapshot_interval" in err
    assert "acoustic limit" not in err


def test_console_script_has_no_traceback(tmp_path):
    p = subprocess.run([sys.executable, "-m", "warpsph.cli", "run", BEAM, "--set", "material.poisson_ratio=0.7"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "poisson_ratio" in p.stderr


@pytest.mark.parametrize("args,needle", [
    (["run"], "either a case file or --resume"),
    (["run", BEAM, "--resume", "x.h5"], "either a case file or --resume"),
    (["run", "--resume", "x.h5", "--out", "y.h5"], "--out"),
    (["export", "nope.h5", "--vtk", "vtk"], "not found"),
    (["report", "nope.h5"], "not found"),
])
def test_command_misuse_is_one_line_error(args, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_console_script_bad_device_lists_case_problems_too(tmp_path):
    p = subprocess.run([sys.executable, "-m", "warpsph.cli", "run", BEAM, "--device", "cuda:7",
                        "--set", "solver.cfl=3", "--out", str(tmp_path / "x.h5")], capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "cuda:7" in p.stderr and "solver.cfl" in p.stderr
    assert not (tmp_path / "x.h5").exists()
