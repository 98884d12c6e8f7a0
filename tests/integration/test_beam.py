"""End-to-end beam runs (coarse, short) against the thin-plate theory and conservation laws."""

from pathlib import Path

import h5py
import numpy as np
import pytest
import warp as wp

import warpsph
from warpsph.references.beam_theory import BeamTheory
from warpsph.analysis.report import beam_metrics, report
from warpsph.scenes.beam import first_mode_velocity

pytestmark = pytest.mark.slow  # every test here runs a scene or a tool end to end

ROOT = Path(__file__).resolve().parents[2]
BEAM = ROOT / "cases" / "beam.toml"


def _run(tmp_path, device, formulation="paper", **over):
    """A coarse beam run; ``formulation=None`` leaves the case's own (the accurate one)."""
    base = {"geometry.resolution": 6, "time.end": 0.0145, "time.probe_interval": 2e-5, "time.progress_interval": 1e9}
    if formulation is not None:
        base["solver.formulation"] = formulation
    base.update(over)
    case = warpsph.load_case(BEAM, base)
    out = tmp_path / "beam.h5"
    res = warpsph.run(case, device=device, out=out, log=lambda m: None)
    return case, res, out


def test_delta_beam_oscillates_near_thin_plate_period(tmp_path, device):
    case, res, out = _run(tmp_path, device)
    assert res.status == "ok"
    m = report(out)
    # Measured at H/dx = 6: +26 % (first-order boundary error ~0.9 h/H; docs/results.md, 'Paper formulation').
    # The bound catches a wrong stiffness (half the shear modulus gives > +35 %) or a dead beam.
    assert m["crossings"] >= 2
    assert 0.20 < m["period_error"] < 0.30  # the paper's formulation fails the default's 3 % bound below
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


@pytest.mark.parametrize("scheme,muscl", [("delta", "none"), ("riemann_p", "pu"), ("riemann_sigma", "test1")])
def test_default_beam_is_the_accurate_formulation_within_three_percent(tmp_path, device, scheme, muscl):
    """The case's default formulation ("accurate"): the quadratic gradient fit with the energy-consistent sums and
    the ghost clamp, stepped by the leapfrog at CFL 0.3 (docs/PHYSICS.md).
    Measured at H/dx = 6 (CPU, 2026-12-22), against thin-plate theory / the FEM period: delta +2.11 % / +1.74 %,
    riemann_p+pu +1.91 % / +1.55 %, riemann_sigma+test1 +1.67 % / +1.30 % (the midpoint at CFL 0.2: +1.89 %,
    +1.10 %, +1.62 % against thin-plate theory), against +21 % for the paper's sums with the same clamp and +6.6 %
    with the particle clamp; the 3 % bound fails for either. For riemann_sigma+test1 it also fails with eq. 45's
    correction weighted by S^-1 grad W instead of the fit's pair weight (the run blows up) or with
    linear-fit MUSCL stress slopes (-6.9 %)."""
    case, res, out = _run(tmp_path, device, formulation=None,
                          **{"solver.scheme": scheme, "solver.muscl": muscl, "time.end": 0.0095})
    assert (case["solver.formulation"], case["solver.gradient"], case["solver.momentum"], case["solver.integrator"],
            case["solver.cfl"], case["geometry.clamp"]) == ("accurate", "quadratic", "consistent", "leapfrog", 0.3,
                                                             "ghosts")
    assert res.status == "ok"
    m = report(out)
    assert m["scheme"].endswith("[quadratic,consistent]")
    assert m["crossings"] >= 2
    assert abs(m["period_error"]) < 0.03
    if m["period_error_fem"] is not None:  # scikit-fem is a dependency; the FEM period of this beam is 7.316 ms
        assert abs(m["period_error_fem"]) < 0.03
    assert 0.9 < m["moment_peak_ratio_first_half_period"] < 1.1


def test_step_start_midpoint_beam_within_three_percent(tmp_path, device):
    """The case key ``solver.midpoint_gradients = "step_start"`` end to end (the midpoint without its
    renormalisation pass; docs/results.md, 'Steppers') on the most accurate settings: riemann_sigma+test1
    [quadratic, consistent], ghost clamp. Measured (CPU): +1.66 % against +1.62 % for the fresh stepper,
    whose bound this is."""
    case, res, out = _run(tmp_path, device, **{"solver.scheme": "riemann_sigma", "solver.muscl": "test1",
                                               "solver.gradient": "quadratic", "solver.momentum": "consistent",
                                               "solver.cfl": 0.2, "geometry.clamp": "ghosts", "time.end": 0.0095,
                                               "solver.midpoint_gradients": "step_start"})
    assert res.status == "ok"
    m = report(out)
    assert m["crossings"] >= 2
    assert abs(m["period_error"]) < 0.03
    assert 0.9 < m["moment_peak_ratio_first_half_period"] < 1.1


def test_extrapolated_integrator_beam_follows_the_midpoint_one(tmp_path, device):
    """The case key ``solver.integrator = "extrapolated"`` end to end (docs/results.md, 'Steppers'):
    riemann_sigma+test1 at H/dx = 6 over one period, against the same run with the midpoint integrator
    (second order both, so they agree far below the discretisation error): the tip deflection to 5e-4
    of its amplitude (measured 1.0e-4 here, 1.3e-5 at H/dx = 10), the root moment to 1 % of its peak
    (measured 0.25 %). The runs must differ (the key reached the solver). With forward Euler in place of
    the extrapolation the run blows up within the period. The run with one pair loop a step
    (``solver.midpoint_gradients = "previous_step"``) follows within 3 %."""
    runs = {}
    for integrator, gradients in (("midpoint", "fresh"), ("extrapolated", "fresh"), ("extrapolated", "previous_step")):
        sub = tmp_path / f"{integrator}_{gradients}"
        sub.mkdir()
        case, res, out = _run(sub, device, **{"solver.scheme": "riemann_sigma", "solver.muscl": "test1",
                                              "time.end": 0.0075, "solver.integrator": integrator,
                                              "solver.midpoint_gradients": gradients})
        assert res.status == "ok"
        with h5py.File(out) as f:
            runs[gradients if integrator == "extrapolated" else integrator] = (f["probes/tip_deflection"][()],
                                                                               f["probes/root_moment"][()])
            # what the step costs, recorded: 4 pair loops (midpoint), 2 (extrapolated), 1 (previous_step)
            assert int(f.attrs["build.pair_loops_per_step"]) == {"midpoint": 4, "fresh": 2, "previous_step": 1}[
                gradients if integrator == "extrapolated" else integrator]
    (w0, m0), (w1, m1) = runs["midpoint"], runs["fresh"]
    assert len(w0) == len(w1) and not np.array_equal(w0, w1)
    assert np.abs(w1 - w0).max() < 5e-4 * np.abs(w0).max()
    assert np.abs(m1 - m0).max() < 1e-2 * np.abs(m0).max()
    # one pair loop a step (solver.midpoint_gradients = "previous_step"): the MUSCL slopes lag one step, an
    # effect first order in dt, twice step_start's (measured 1.6 % and 1.7 %; step_start 0.87 % and 0.90 %)
    (w2, m2) = runs["previous_step"]
    assert not np.array_equal(w2, w1)
    assert np.abs(w2 - w0).max() < 3e-2 * np.abs(w0).max()
    assert np.abs(m2 - m0).max() < 3e-2 * np.abs(m0).max()


def test_metrics_on_exact_theory_signal():
    """The report recovers period and amplitude of the analytic solution itself."""
    th = BeamTheory(200e9, 0.3, 7800.0, 0.5, 0.04, 3.75, -65e-6)
    t = np.linspace(0, 2.2 * th.period, 4001)
    m = beam_metrics(t, th.deflection(0.5, t) * np.exp(-t / 0.2), th.moment(0.0, t), th)
    assert abs(m["period_error"]) < 1e-3
    assert np.isclose(m["amplitude_ratio_per_period"], np.exp(-th.period / 0.2), rtol=2e-3)
    assert m["moment_rms_error"] < 1e-9
    assert np.isclose(th.period, 7.289e-3, rtol=2e-4)  # SPEC 7.1


def test_theory_is_the_plane_strain_cantilever_mode():
    """The reference every accuracy figure uses, against the beam equation written out: E' I w_xxxx = -rho H
    w_tt (M_xx = rho H omega^2 w), M = E' I w_xx with E' = E / (1 - nu^2) and I = H^3 / 12, the clamp
    (w = w_x = 0 at x = 0), the case's built-in initial velocity first_mode (xi c f / f(L), c = sqrt(E / rho),
    SPEC 7.1), and the period from the first root of 1 + cos(kL) cosh(kL) = 0, lambda_1 = 1.8751041
    (Blevins, Formulas for Natural Frequency and Mode Shape, cantilever table; SPEC's k = 3.75 gives
    kL = 1.875)."""
    E, nu, rho, L, H = 200e9, 0.3, 7800.0, 0.5, 0.04
    th = BeamTheory(E, nu, rho, L, H, 3.75, -65e-6)
    x, d, t = np.linspace(0.05, 0.45, 9), 1e-4, th.period / 4
    second = lambda g: (g(x + d) - 2 * g(x) + g(x - d)) / d**2  # noqa: E731
    np.testing.assert_allclose(second(lambda y: th.moment(y, t)), rho * H * th.omega**2 * th.deflection(x, t),
                               rtol=1e-4)
    np.testing.assert_allclose(th.moment(x, t), E / (1 - nu**2) * H**3 / 12 * second(lambda y: th.deflection(y, t)),
                               rtol=1e-4)
    assert abs(th.deflection(0.0, t)) < 1e-15 and abs(th.deflection(d, t)) < 1e-6 * abs(th.deflection(L, t))
    keys = {"material.youngs_modulus": E, "material.density": rho, "geometry.length": L, "initial.k": 3.75,
            "initial.xi": -65e-6}
    # the built-in initial.velocity = "first_mode" (equal to the example hook cases/beam_hooks.py: test_hooks.py)
    v0 = first_mode_velocity(np.stack([x, 0 * x], 1), keys)[:, 1]
    dt = 1e-9
    np.testing.assert_allclose((th.deflection(x, dt) - th.deflection(x, 0.0)) / dt, v0, rtol=1e-5)
    lam = 1.8751040687
    omega = lam**2 / L**2 * np.sqrt(E / (1 - nu**2) * H**3 / 12 / (rho * H))
    assert np.isclose(th.period, 2 * np.pi / omega, rtol=2e-4)


@pytest.mark.parametrize("scheme,muscl,min_ratio", [("riemann_p", "pu", 0.85), ("riemann_sigma", "test1", 0.8),
                                                    ("riemann_sigma", "test2", 0.6)])
def test_muscl_riemann_beams_oscillate(tmp_path, device, scheme, muscl, min_ratio):
    """Measured at H/dx = 6 (CPU): pu +26 %, 0.92/period; test1 +24 %, 0.87; test2 +21 %, 0.74
    (test2 loses amplitude fastest, the deterioration the paper reports)."""
    case, res, out = _run(tmp_path, device, **{"solver.scheme": scheme, "solver.muscl": muscl})
    assert res.status == "ok"
    m = report(out)
    assert m["scheme"] == f"{scheme}+{muscl}"
    assert m["crossings"] >= 2
    assert 0.0 < m["period_error"] < 0.30
    assert min_ratio < m["amplitude_ratio_per_period"] < 1.0
    assert 0.7 < m["moment_peak_ratio_first_half_period"] < 1.5


@pytest.mark.parametrize("scheme", ["riemann_p", "riemann_sigma"])
def test_first_order_riemann_beams_are_stable(tmp_path, device, scheme):
    """Without MUSCL (Parshikov-Medin's original first order) the runs stay finite and gain no
    energy, and the tip first moves with the initial velocity. Their accuracy is poor and is
    recorded in docs/results.md, 'Paper formulation' (Riemann-p: period about +110 % at H/dx = 6; Riemann-sigma:
    creeps to a permanent deflection) rather than asserted here."""
    case, res, out = _run(tmp_path, device, **{"solver.scheme": scheme, "time.end": 0.008})
    assert res.status == "ok"
    with h5py.File(out) as f:
        ke = f["probes"]["kinetic_energy"][()]
        tip = f["probes"]["tip_deflection"][()]
    assert np.all(np.isfinite(ke)) and ke.max() <= 1.001 * ke[0]
    assert tip[5] < 0  # xi < 0: the beam moves down first


def test_fast_math_key_keeps_the_beam(tmp_path, device):
    """``solver.fast_math`` (CUDA's approximate division and square root in the pair loops; the CPU ignores
    it) end to end: a short beam run's tip deflection and root moment equal the exact build's to round-off."""
    short = {"time.end": 4e-4, "solver.scheme": "riemann_sigma", "solver.muscl": "test1"}
    _, exact_res, exact = _run(tmp_path, device, **short)
    fast_dir = tmp_path / "fast"
    fast_dir.mkdir()
    _, fast_res, fast = _run(fast_dir, device, **short, **{"solver.fast_math": True})
    assert exact_res.status == fast_res.status == "ok"
    with h5py.File(exact) as a, h5py.File(fast) as b:
        # the key reached the Solver, and the run file says where it took effect
        assert bool(b.attrs["build.fast_math"]) == wp.get_device(device).is_cuda and not bool(a.attrs["build.fast_math"])
        for key in ("tip_deflection", "root_moment"):
            x, y = a["probes"][key][:], b["probes"][key][:]
            assert np.abs(x).max() > 0
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-3 * np.abs(x).max())
