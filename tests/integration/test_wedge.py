"""Fluid particles and the wedge impact (SPEC 7.2): water at rest, Wagner's keel pressure,
fluid constitutive law, and the plate's clamps against the FEM strip clamped at both ends."""

import math
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpsph
from warpsph.analysis.report import zero_crossings
from warpsph.scenes.wedge import build_wedge
from warpsph.sim.model import FREE, Material, Model, Wall
from warpsph.schemes import get_scheme
from warpsph.solver import Solver
from warpsph.analysis.stability import assess_file
from warpsph.references.wagner import wagner_keel_pressure

pytestmark = pytest.mark.slow  # every test here runs a scene or a tool end to end

WEDGE = Path(__file__).resolve().parents[2] / "cases" / "wedge.toml"
WATER = Material("water", 1000.0, sound_speed=1480.0, fluid=True)


@pytest.mark.parametrize("scheme,muscl", [("riemann_p", "pu"), ("riemann_sigma", "test1")])
def test_water_at_rest_in_a_box_stays_hydrostatic(device, scheme, muscl):
    """Gravity on, free surface on top, free-slip ghost walls on three sides, hydrostatic start.

    The code supports body forces and the hydrostatic ghost density (eq. 50), so the state at
    rest is hydrostatic, not p = 0. Over 2400 steps (about 35 acoustic crossings of the depth) the
    discrete start rings acoustically without growing. Measured (both schemes alike): pressure
    error rms 4-6 % of rho g H, 7 % at most away from the two bottom corners (which miss their
    diagonal ghost: 25 %), speed below 7e-4 m/s = 5e-4 sqrt(g H).
    """
    g, W, H, dx = 9.81, 0.3, 0.2, 0.01
    X, Y = np.meshgrid((np.arange(int(W / dx)) + 0.5) * dx, (np.arange(int(H / dx)) + 0.5) * dx, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], axis=1)
    n = len(x)
    h = 1.5 * dx
    walls = [Wall((0.0, 0.0), (1.0, 0.0)), Wall((W, 0.0), (-1.0, 0.0)), Wall((0.0, 0.0), (0.0, 1.0))]
    near = np.count_nonzero(x[:, 0] < 2 * h) + np.count_nonzero(x[:, 0] > W - 2 * h) + np.count_nonzero(x[:, 1] < 2 * h)
    model = Model(x0=x, mass=np.full(n, WATER.density * dx * dx), material=np.zeros(n, np.int32),
                  kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)), materials=[WATER], dx=dx, h=h,
                  walls=walls, ghost_capacity=near + 64, body_force=(0.0, -g), device=device)
    rho_hydro = WATER.density * (1.0 + g * (H - x[:, 1]) / WATER.c0**2)
    p_hydro = WATER.density * g * (H - x[:, 1])
    corner = (x[:, 1] < 3 * dx) & ((x[:, 0] < 3 * dx) | (x[:, 0] > W - 3 * dx))
    solver = Solver(model, get_scheme(scheme, muscl), bounds=(np.array([-0.1, -0.1]), np.array([W + 0.1, H + 0.1])))
    a, b = model.state(rho=rho_hydro), model.state()
    solver.set_dt(solver.stable_dt(a))
    rms, worst, speed = [], [], []
    for _ in range(8):
        solver.advance(a, b, 300)
        err = a.p.numpy()[:n] - p_hydro
        rms.append(np.sqrt(np.mean(err**2)))
        worst.append(np.abs(err[~corner]).max())
        speed.append(np.linalg.norm(a.v.numpy()[:n], axis=1).max())
    assert solver.ghosts.overflow() == 0
    scale = WATER.density * g * H
    assert max(rms) < 0.08 * scale and max(worst) < 0.10 * scale, (rms, worst)
    assert max(speed) < 1e-3 * np.sqrt(g * H), speed
    assert max(rms[4:]) < 1.3 * max(rms[:4]) and max(speed[4:]) < 1.3 * max(speed[:4])  # not growing


def _wedge(tmp_path, name, device="cpu", **over):
    base = {"time.end": 6e-4, "time.progress_interval": 1e9, "time.snapshot_interval": 0.0}
    base.update(over)
    case = warpsph.load_case(WEDGE, base)
    out = tmp_path / f"{name}.h5"
    res = warpsph.run(case, device=device, out=out, log=lambda m: None)
    assert res.status == "ok"
    return out


@pytest.fixture(scope="module", params=[("riemann_p", "pu"), ("riemann_sigma", "test1")], ids=lambda p: p[0])
def wagner_run(request, tmp_path_factory):
    scheme, muscl = request.param
    return _wedge(tmp_path_factory.mktemp("wedge"), scheme, **{"geometry.resolution": 3, "solver.scheme": scheme,
                                                              "solver.muscl": muscl})


def test_early_keel_pressure_near_wagner(wagner_run):
    """Keel pressure averaged over 0.2-0.6 ms after contact within 15 % of rho V c_dot (8.0 MPa).

    Before 0.2 ms the keel probe (radius 2h = 4 cm at H/dx = 3) still holds the spray root and the
    impact transient; after 0.6 ms the plate's deflection relieves the keel (an elastic wedge is not
    Wagner's rigid one). Measured at H/dx = 3 with the accurate formulation (the default): Riemann-p 7.45 MPa
    (-7 %), Riemann-sigma 7.54 MPa (-6 %); the paper formulation 6.64 and 6.07 MPa, which fail here; the
    consistent momentum in the water too 4.56 MPa.
    """
    with h5py.File(wagner_run) as f:
        g = f["probes"]
        t, pk = g["time"][()], g["keel_pressure"][()]
        t_c = f.attrs["info.first_contact_time"]
        assert g.attrs["time_origin"] == pytest.approx(t_c)
        for key in ("keel_pressure", "pressure_x045", "midspan_deflection"):
            assert np.all(np.isfinite(g[key][()]))
    wagner = wagner_keel_pressure(1000.0, 30.0, 10.0)
    assert wagner == pytest.approx(8.02e6, rel=1e-3)
    assert t[0] == pytest.approx(-t_c) and t[-1] == pytest.approx(6e-4)
    early = pk[(t >= 2e-4) & (t <= 6e-4)].mean()
    assert abs(early / wagner - 1.0) < 0.15, early


def test_impact_transient_is_the_acoustic_interface_pressure(wagner_run):
    """The first plate rows hit the water rows like two elastic half-spaces: the interface pressure
    is Z_w Z_s V / (Z_w + Z_s) (Z_w = rho0 c0 = 1.48e6 kg/m^2/s; Z_s = rho c0 = 13.8e6 for Riemann-p,
    rho c_l = 16.7e6 for Riemann-sigma): 40.1 and 40.8 MPa. Measured keel-probe peak at H/dx = 3:
    38.1 MPa (Riemann-p). This checks the size of the transient, not which impedance the mixed pairs
    use: with particle i's c0 on both sides of every pair the peak is 40.4 MPa, as before."""
    with h5py.File(wagner_run) as f:
        t, pk = f["probes/time"][()], f["probes/keel_pressure"][()]
    z_w = 1000.0 * 1480.0
    z_s = 2700.0 * (5103.0 if "riemann_p" in str(wagner_run.name) else 6203.0)
    acoustic = z_w * z_s * 30.0 / (z_w + z_s)
    assert abs(pk[t <= 1e-4].max() / acoustic - 1.0) < 0.15, pk.max()


def test_delta_sph_carries_the_impact(tmp_path):
    """delta-SPH on the wedge, which the paper could not make work: the density diffusion within a material
    only, the pressures alone in a water-plate pair and the viscosity of such a pair with the harmonic mean
    of the two impedances (`schemes.central`). Keel pressure averaged over 0.2-0.6 ms within 15 % of
    Wagner's at H/dx = 4: measured 8.60 MPa (+7 %; +17 % at H/dx = 3). With the diffusion across the
    interface the run blows up at 0.14 ms (the accurate formulation; the paper's gives 1.3 GPa)."""
    run = _wedge(tmp_path, "delta", **{"geometry.resolution": 4, "solver.scheme": "delta", "solver.muscl": "none"})
    with h5py.File(run) as f:
        t, pk = f["probes/time"][()], f["probes/keel_pressure"][()]
    early = pk[(t >= 2e-4) & (t <= 6e-4)].mean()
    assert abs(early / wagner_keel_pressure(1000.0, 30.0, 10.0) - 1.0) < 0.15, early


def test_fluid_has_no_deviatoric_stress_and_eos_pressure(wagner_run):
    """G = 0 keeps S = 0 in the fluid (eq. 12), and even under Riemann-sigma, which integrates the
    solid pressure from the stress rate, the fluid pressure is the EOS p = c0^2 (rho - rho0)."""
    with h5py.File(wagner_run) as f:
        s = f["snapshots"][str(len(f["snapshots"]) - 1)]
        fluid = slice(int(f.attrs["info.n_solid"]), None)
        stress, p, rho = s["stress"][()][fluid], s["p"][()][fluid], s["rho"][()][fluid].astype(np.float64)
    dev = stress + p[:, None, None] * np.eye(3)
    assert np.abs(p).max() > 1e6  # the water is loaded
    assert np.abs(dev).max() == 0.0
    np.testing.assert_allclose(p, 1480.0**2 * (rho - 1000.0), atol=2e-3 * np.abs(p).max())


def test_energy_detector_does_not_apply_to_the_driven_wedge(wagner_run):
    """The wedge is driven at 30 m/s: it does work on the water, whose kinetic energy (in the lab frame, the
    probe's) grows beyond the start's (the plate's), so `stability.energy_growth`'s premise, a body that can
    only lose kinetic energy, does not hold and the file's assessment marks it not applicable
    (``info.driven``). Applied, the detector failed every full wedge run (H/dx = 3, Riemann-sigma + test1:
    1.2 x the start's at 0.79 ms, 3.7 x by 2.5 ms)."""
    with h5py.File(wagner_run) as f:
        e = f["probes/kinetic_energy"][()]
        plate = 0.5 * 2700.0 * 0.04 * 0.6 / np.cos(np.radians(10.0)) * 30.0**2  # the plate at V, the water at rest
    assert e[0] == pytest.approx(plate, rel=1e-3)
    assert e.max() > 1.1 * e[0]  # the growth that the detector reads as energy creation
    a = assess_file(wagner_run)
    (energy,) = [x for x in a.findings if x.detector == "energy_growth"]
    assert not energy.failed and not energy.applicable and math.isnan(energy.value)
    assert "driven" in energy.detail
    assert a.healthy, a.failed_detectors


def test_solid_snapshot_stress_and_clamps(wagner_run):
    """The snapshot's full Cauchy stress of the plate holds p = -tr(sigma) / 3 (eq. 4; sigma_zz from the
    plane strain S_zz = -(S_xx + S_yy)). Every plate particle is free: the clamps are ghost walls at keel
    and chine (their period: `test_dry_plate_is_clamped_at_both_ends_of_the_side`)."""
    with h5py.File(wagner_run) as f:
        n_s = int(f.attrs["info.n_solid"])
        s = f["snapshots"][str(len(f["snapshots"]) - 1)]
        kind = s["kind"][()][:n_s]
        stress, p = s["stress"][()][:n_s].astype(np.float64), s["p"][()][:n_s]
        assert f.attrs["info.free_span"] == pytest.approx(0.6 / np.cos(np.radians(10.0)))
    assert np.abs(p).max() > 1e6  # the plate is loaded
    np.testing.assert_allclose(-np.trace(stress, axis1=1, axis2=2) / 3, p, atol=1e-5 * np.abs(p).max())
    assert np.all(kind == FREE)


def _dry_plate_period(device, scheme, muscl, resolution, shorten=0):
    """Period of the wedge's plate alone (no water), started in the first clamped-clamped mode shape of
    Euler-Bernoulli (velocity 0.5 m/s at mid-span along the normal), over the FEM period of the plane-strain
    strip of the side's length clamped at both ends. ``shorten``: clamp walls moved that many columns into the
    side (the earlier supports: prescribed columns covering 2h inside the span)."""
    from dataclasses import replace

    fem = pytest.importorskip("warpsph.references.fem", reason="scikit-fem is not installed")  # the test extra has it
    case = warpsph.load_case(WEDGE, {"geometry.resolution": resolution, "solver.scheme": scheme, "solver.muscl": muscl})
    scene = build_wedge(case, device, water=False)
    m = scene.model
    beta = np.radians(10.0)
    t, nrm = np.array([np.cos(beta), np.sin(beta)]), np.array([-np.sin(beta), np.cos(beta)])
    S, ds = scene.info["free_span"], scene.info["ds"]
    if shorten:
        walls = [replace(w, point=tuple(np.asarray(w.point) + shorten * ds * np.asarray(w.normal))) for w in m.walls]
        m = m.replaced(walls=walls)
    x0 = m.x0.numpy().astype(np.float64)
    s = ((x0 - np.array([0.0, 0.1 * m.dx])) @ t) / S
    k = 4.730040745  # first root of cos k cosh k = 1
    sig = (np.cosh(k) - np.cos(k)) / (np.sinh(k) - np.sin(k))
    phi = np.cosh(k * s) - np.cos(k * s) - sig * (np.sinh(k * s) - np.sin(k * s))
    phi = np.where((s > 0) & (s < 1), phi, 0.0)
    solver = Solver(m, get_scheme(scheme, muscl, "quadratic", "consistent"), integrator="leapfrog", cfl=0.3,
                    bounds=scene.bounds)
    a, b = m.state(v=0.5 * phi[:, None] / phi.max() * nrm), m.state()
    dt = solver.stable_dt(a)
    solver.set_dt(dt)
    T_fem = fem.cantilever_period(S, 0.04, 2700.0, 67.5e9, 0.34, refine=(4, 8, 16), ends="both")
    middle = np.abs(s - 0.5) < 0.6 * ds / S
    times, w = [0.0], [0.0]
    while times[-1] < 1.8 * T_fem:
        solver.advance(a, b, 16)
        times.append(times[-1] + 16 * dt)
        w.append(float((a.u.numpy()[: m.n_real][middle] @ nrm).mean()))
    c = zero_crossings(times, w)
    return (c[2] - c[0]) / T_fem


@pytest.mark.parametrize("scheme,muscl", [("riemann_p", "pu"), ("riemann_sigma", "test1")])
def test_dry_plate_is_clamped_at_both_ends_of_the_side(device, scheme, muscl):
    """The clamps are the reference problem's: the free span is the whole side, clamped at keel and chine
    (no-slip ghost walls on the sections at right angles to the side), whatever dx. The plate alone then
    vibrates with the period of the FEM strip clamped at both ends (1.7472 ms, Richardson-extrapolated
    Q2 meshes): measured at H/dx = 6 with the accurate formulation, riemann_p + pu +3.6 %, riemann_sigma +
    test1 +3.2 % (+2.3 % and +2.1 % at H/dx = 8; the paper formulation +14 % at 8). The supports the
    wedge had before, columns covering 2h inside the span (3 columns a side here), give -9 %: the bound
    fails them, as it does the clamp walls moved to where those supports ended."""
    ratio = _dry_plate_period(device, scheme, muscl, 6)
    assert abs(ratio - 1.0) < 0.05, ratio


def test_clamps_moved_into_the_span_fail_the_dry_plate_bound():
    """The counter-case of the bound above: clamps 3 columns inside the side, the span the earlier supports
    left free at H/dx = 6, shorten the period by about 9 % (T ~ span^2)."""
    ratio = _dry_plate_period("cpu", "riemann_p", "pu", 6, shorten=3)
    assert ratio < 0.95, ratio


def test_wedge_summary_chart_references_and_solid_render(tmp_path, monkeypatch):
    """warpsph/analysis/wedge.py --plot (paper fig. 8) on a 0.2 ms H/dx = 2 run: the chart is drawn and
    its reference values are Wagner's and the static strip's; ``render --solid`` draws the plate only."""
    pytest.importorskip("matplotlib")
    from warpsph.analysis import wedge as wedge_summary

    from warpsph.analysis.render import load_frame

    run = _wedge(tmp_path, "short", **{"time.end": 2e-4, "geometry.resolution": 2, "time.snapshot_interval": 1e-4})
    ref = wedge_summary.references(run)
    c_dot = np.pi * 30.0 / (2 * np.tan(np.radians(10.0)))
    assert ref["spray_root_pressure"] == pytest.approx(0.5 * 1000.0 * c_dot**2, rel=1e-9)  # 35.7 MPa
    assert ref["spray_root_time_x045"] == pytest.approx(0.45 / c_dot, rel=1e-9)  # 1.68 ms
    span = 0.6 / np.cos(np.radians(10.0))  # the free span: the whole side
    EI = 67.5e9 / (1 - 0.34**2) * 0.04**3 / 12
    assert ref["free_span"] == pytest.approx(span) and ref["static_deflection"] == pytest.approx(8.0176e6 * span**4 / (384 * EI), rel=1e-4)
    png = tmp_path / "probes.png"
    assert wedge_summary.main([str(run), str(run), "--plot", str(png), "--json", str(tmp_path / "w.json")]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    assert wedge_summary.main([str(tmp_path / "none.h5"), "--plot", str(png)]) == 2
    with h5py.File(run) as f:
        n_solid, n = int(f.attrs["info.n_solid"]), int(f.attrs["n_particles"])
    assert len(load_frame(run, "S_yy", 1e-4, solid=True).x) == n_solid < n == len(load_frame(run, "S_yy", 1e-4).x)


def test_the_wedge_takes_the_accurate_formulation_for_its_plate():
    """The wedge's default is the accurate formulation (the quadratic fit and the consistent momentum for the
    plate's own pairs, the water keeping the linear fit and the paper's momentum; the leapfrog); the paper's
    is one setting away."""
    case = warpsph.load_case(WEDGE)
    s = case.data["solver"]
    assert (s["formulation"], s["gradient"], s["momentum"], s["integrator"]) == ("accurate", "quadratic", "consistent",
                                                                                "leapfrog")
    paper = warpsph.load_case(WEDGE, {"solver.formulation": "paper"}).data["solver"]
    assert (paper["gradient"], paper["momentum"], paper["integrator"]) == ("linear", "paper", "midpoint")


@pytest.mark.parametrize("key,value", [("material.density", 1e9), ("material.youngs_modulus", 1e20)])
def test_the_plate_material_has_the_beams_ranges(key, value):
    with pytest.raises(warpsph.CaseError, match=key):
        warpsph.load_case(WEDGE, {key: value})
