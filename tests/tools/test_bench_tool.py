"""benchmarks/bench.py on the CPU at a tiny size: JSON rows, baselines, and the bytes-floor count."""

import json
import math

import pytest

from warpsph.schemes import get_scheme

pytestmark = pytest.mark.slow  # every test here runs a scene or a tool end to end

FIELDS = ("case", "variant", "n_particles", "steps", "wall_s", "ns_per_particle_step", "steps_per_s",
          "ratio_to_baseline", "floor_ns_per_particle_step", "time_over_floor")


@pytest.fixture
def bench(monkeypatch):
    from benchmarks import bench as module
    return module


def test_rows_on_cpu(bench, tmp_path):
    out = tmp_path / "bench.json"
    bench.main(["--device", "cpu", "--sizes", "600", "--steps", "2", "--beam", "4", "--schemes", "delta",
                "--json", str(out)])
    data = json.loads(out.read_text())
    assert data["warp"] and data["device_name"] and data["bandwidth_B_per_s"] > 0
    rows = data["rows"]
    assert {(r["case"], r["variant"]) for r in rows} == {("beam", "baseline"), ("beam", "delta"),
                                                          ("block", "baseline"), ("block", "delta")}
    for r in rows:
        assert all(k in r for k in FIELDS), r
        for k in FIELDS[2:]:
            assert math.isfinite(r[k]) and r[k] > 0, (k, r)
        assert r["finite"]
    base = {r["case"]: r["ns_per_particle_step"] for r in rows if r["variant"] == "baseline"}
    for r in rows:
        assert r["ratio_to_baseline"] == pytest.approx(r["ns_per_particle_step"] / base[r["case"]])


def test_floor_counts(bench):
    """The delta step's floor with 30 listed neighbours: 2 x (renorm 84 + 124 + rates 76 + 124)
    + advances (28 + 52) + (68 + 52) bytes (the list: 4 B per entry, streamed by both pair loops; the
    40-byte state record read whole; the advance fused into the rates pass, with the list's skin
    test on x_ref)."""
    delta = bench.step_passes(get_scheme("delta"), 30.0)
    assert delta == {"renorm": 416, "rates": 400, "advance": 200}
    richer = bench.step_passes(get_scheme("riemann_sigma", "test1"), 30.0)
    assert sum(richer.values()) > sum(delta.values())
    assert bench.baseline_bytes(0.0) == 40 + 4 + 12 + 4 + 4


def test_extrapolated_rows_and_floor(bench, tmp_path):
    """--integrators: a row set per integrator, each row naming its own; the extrapolated step's floor is one
    evaluation and its advance, with the base state's record read and the next midpoint written besides the
    new state (68 + 52 + 52 bytes), against the midpoint step's two evaluations; with previous_step the
    evaluation is the rates pass alone, which reads and writes delta's grad rho record (2 x 8 bytes) and
    reads no grad U."""
    out = tmp_path / "bench.json"
    bench.main(["--device", "cpu", "--sizes", "600", "--steps", "2", "--beam", "--schemes", "delta",
                "--integrators", "midpoint", "extrapolated", "--midpoint-gradients", "fresh", "step_start",
                "previous_step", "--json", str(out)])
    rows = [r for r in json.loads(out.read_text())["rows"] if r["variant"] != "baseline"]
    assert [(r["integrator"], r["midpoint_gradients"]) for r in rows] == [  # step_start and previous_step: one each
        ("midpoint", "fresh"), ("extrapolated", "fresh"), ("midpoint", "step_start"), ("extrapolated", "previous_step")]
    ex = bench.step_passes(get_scheme("delta"), 30.0, "extrapolated")
    assert ex == {"renorm": 208, "rates": 200, "advance": 172}
    one = bench.step_passes(get_scheme("delta"), 30.0, "extrapolated", "previous_step")
    assert one == {"rates": 124 + 52 + 2 * 8, "advance": 172}


def test_pass_times_both_loops(monkeypatch, tmp_path):
    """benchmarks/pass_times.py --both: one row of the one-material loops and one of the general loops per
    variant, each pass timed (positive, finite), in the JSON it writes."""
    from benchmarks import pass_times

    out = tmp_path / "passes.json"
    pass_times.main(["--device", "cpu", "--size", "300", "--reps", "2", "--both", "--variants", "riemann_p",
                     "--json", str(out)])
    rows = json.loads(out.read_text())["rows"]
    assert [(r["variant"], r["loops"]) for r in rows] == [("riemann_p", "one"), ("riemann_p", "general")]
    for r in rows:
        for k in ("renorm_ms", "rates_ms", "renorm_ns_per_particle", "rates_ns_per_particle"):
            assert math.isfinite(r[k]) and r[k] > 0, (k, r)


@pytest.mark.parametrize("args,needle", [
    (["--schemes", "delta", "bogus"], "'bogus': not a variant"),
    (["--schemes", "delta:cubic"], "after ':' give gradient,momentum"),
    (["--sizes", "-5"], "must be >= 100"),
    (["--device", "gpu"], "expected cpu, cuda or cuda:N"),
    (["--lanes", "3"], "invalid choice: 3"),
    (["--device", "cpu", "--lanes", "1", "8"], "the CPU runs one thread per particle"),
    (["--bandwidth", "-1"], "must be > 0"),
    (["--sizes", "--beam"], "nothing to run"),
])
def test_bad_arguments_stop_before_any_row(bench, tmp_path, capsys, args, needle):
    """Every argument is checked before the first point runs: one argparse error line, exit 2, no JSON."""
    out = tmp_path / "b.json"
    with pytest.raises(SystemExit) as stop:
        bench.main(["--sizes", "600", "--steps", "2", "--beam", "4", "--json", str(out), *args])
    assert stop.value.code == 2 and needle in capsys.readouterr().err and not out.exists()


def test_the_json_folder_is_created(bench, tmp_path):
    out = tmp_path / "not" / "yet" / "bench.json"
    bench.main(["--device", "cpu", "--sizes", "--steps", "2", "--beam", "4", "--schemes", "delta", "--json", str(out)])
    assert json.loads(out.read_text())["rows"]


def test_points_past_the_budget_are_listed(bench, tmp_path):
    """A block size whose baseline falls past --budget-s lists its variants as skipped too."""
    out = tmp_path / "b.json"
    bench.main(["--device", "cpu", "--sizes", "600", "--beam", "--schemes", "delta", "riemann_p", "--steps", "2",
                "--budget-s", "1e-9", "--json", str(out)])
    data = json.loads(out.read_text())
    assert data["rows"] == [] and len(data["skipped"]) == 3
    assert [s.split()[1] for s in data["skipped"]] == ["baseline", "delta", "riemann_p"]
