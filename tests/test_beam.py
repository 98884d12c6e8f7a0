"""End-to-end beam runs (coarse, short) against the thin-plate theory and conservation laws."""

from pathlib import Path

import h5py
import numpy as np
import pytest

import warpsph
from warpsph.beam_theory import BeamTheory
from warpsph.report import beam_metrics, report

BEAM = Path(__file__).resolve().parents[1] / "cases" / "beam.toml"


def _run(tmp_path, device, **over):
    base = {"geometry.resolution": 6, "time.end": 0.0145, "time.probe_interval": 2e-5, "time.progress_interval": 1e9}
    base.update(over)
    case = warpsph.load_case(BEAM, base)
    out = tmp_path / "beam.h5"
    res = warpsph.run(case, device=device, out=out, log=lambda m: None)
    return case, res, out


def test_delta_beam_oscillates_near_thin_plate_period(tmp_path, device):
    case, res, out = _run(tmp_path, device)
    assert res.status == "ok"
    m = report(out)
    # Measured at H/dx = 6: +26 % (first-order boundary error ~0.9 h/H, see docs/BENCHMARKS.md).
    # The bound catches a wrong stiffness (half the shear modulus gives > +35 %) or a dead beam.
    assert m["crossings"] >= 2
    assert 0.0 < m["period_error"] < 0.30
    assert m["amplitude_ratio_per_period"] > 0.9  # oscillates, not damped out
    # the root moment builds up with the theory's sign and order of magnitude
    assert 0.7 < m["moment_peak_ratio_first_half_period"] < 1.5
    with h5py.File(out) as f:
        for key in ("scheme", "device", "n_particles", "n_steps", "dt", "wall_time_s", "version", "case"):
            assert key in f.attrs
        for key in ("time", "tip_deflection", "root_moment", "kinetic_energy"):
            assert key in f["probes"]
        snap = f["snapshots"]["0"]
        assert snap["stress"].shape == (f.attrs["n_particles"], 3, 3)
        ke = f["probes"]["kinetic_energy"][()]
    assert np.all(np.isfinite(ke)) and ke.max() < 1.05 * ke[0]  # no energy growth beyond the initial KE


def test_metrics_on_exact_theory_signal():
    """The report recovers period and amplitude of the analytic solution itself."""
    th = BeamTheory(200e9, 0.3, 7800.0, 0.5, 0.04, 3.75, -65e-6)
    t = np.linspace(0, 2.2 * th.period, 4001)
    m = beam_metrics(t, th.deflection(0.5, t) * np.exp(-t / 0.2), th.moment(0.0, t), th)
    assert abs(m["period_error"]) < 1e-3
    assert np.isclose(m["amplitude_ratio_per_period"], np.exp(-th.period / 0.2), rtol=2e-3)
    assert m["moment_rms_error"] < 1e-9
    assert np.isclose(th.period, 7.289e-3, rtol=2e-4)  # SPEC 7.1
