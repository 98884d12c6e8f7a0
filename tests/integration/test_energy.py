"""The energy and stress probes: the strain energy of a uniformly strained block, the root moment and sigma_zz of a
bent beam; older files without the strain-energy probe."""

from pathlib import Path

import numpy as np
import pytest

from helpers import STEEL, lattice
from warpsph.sim.model import FREE, PRESCRIBED, Material, Model
from warpsph.runtime.probes import ProbeSet
from warpsph.scenes.base import Probe

pytestmark = pytest.mark.slow  # every test here runs a scene or a tool end to end

WATER = Material("water", 1000.0, sound_speed=1480.0, fluid=True)


@pytest.mark.parametrize("strain", [(1e-3, 0.0, 0.0), (2e-4, -5e-4, 3e-4)], ids=["uniaxial", "general"])
def test_strain_energy_of_uniform_plane_strain(device, strain):
    """A block under a uniform plane strain (e_xx, e_yy, e_xy; e_zz = 0) holds the elastic energy
    1/2 sigma:e per unit volume, sigma = lambda tr(e) I + 2 G e; the probe gets it from S and p
    over the solid particles (a prescribed one included, the compressed water left out)."""
    dx, nx, ny = 0.01, 6, 4
    xs = lattice(nx, ny, dx)
    xw = lattice(3, 2, dx, origin=(0.0, -0.05))
    n_s = len(xs)
    x = np.concatenate([xs, xw])
    material = np.r_[np.zeros(n_s, np.int32), np.ones(len(xw), np.int32)]
    kind = np.full(len(x), FREE, np.int32)
    kind[0] = PRESCRIBED
    mass = np.r_[np.full(n_s, STEEL.density * dx * dx), np.full(len(xw), WATER.density * dx * dx)]
    model = Model(x0=x, mass=mass, material=material, kind=kind, v_prescribed=np.zeros((len(x), 2)),
                  materials=[STEEL, WATER], dx=dx, h=1.5 * dx, device=device)

    exx, eyy, exy = strain
    e = np.array([[exx, exy, 0.0], [exy, eyy, 0.0], [0.0, 0.0, 0.0]])
    lam, G = STEEL.lame
    sigma = lam * np.trace(e) * np.eye(3) + 2.0 * G * e
    p = -np.trace(sigma) / 3.0
    S = (sigma + p * np.eye(3))[:2, :2]
    rho_s = STEEL.density * (1.0 - np.trace(e))  # compressed or stretched: V = m / rho
    state = model.state(rho=np.r_[np.full(n_s, rho_s), np.full(len(xw), 1.01 * WATER.density)])
    ps = state.p.numpy()
    ps[:n_s] = p
    state.p.assign(ps)
    Ss = state.S.numpy()
    Ss[:n_s] = S
    state.S.assign(Ss)

    probes = ProbeSet([Probe("strain_energy", "strain_energy")], model, 1)
    probes.sample(state, 0.0)
    expected = 0.5 * np.sum(sigma * e) * n_s * STEEL.density * dx * dx / rho_s
    assert probes.values()[0, 0] == pytest.approx(expected, rel=1e-5)


def test_resume_of_a_file_without_the_strain_energy_probe_is_refused(tmp_path):
    """A beam file written before the probe existed cannot be continued: a clear error, not a KeyError."""
    import h5py

    import warpsph
    from warpsph.schema import CaseError
    from warpsph.runtime.runner import resume

    beam = Path(__file__).resolve().parents[2] / "cases" / "beam.toml"
    case = warpsph.load_case(beam, {"geometry.resolution": 4, "time.end": 1e-4, "time.progress_interval": 1e9})
    out = tmp_path / "old.h5"
    warpsph.run(case, device="cpu", out=out, log=lambda m: None)
    with h5py.File(out, "r+") as f:
        del f["probes/strain_energy"]
    with pytest.raises(CaseError, match="no probe strain_energy"):
        resume(out, overrides={"time.end": 2e-4}, log=lambda m: None)


def _bent_beam(device, moment):
    """The H/dx = 6 beam scene in the plane-strain state of pure bending, sigma_xx = -M(x) y / I, sigma_yy = 0,
    sigma_zz = nu sigma_xx (e_zz = 0); returns the scene, its state and the stresses."""
    import warpsph
    from warpsph.scenes.beam import build_beam

    case = warpsph.load_case(Path(__file__).resolve().parents[2] / "cases" / "beam.toml",
                             {"geometry.resolution": 6, "solver.formulation": "paper"})  # the particle clamp
    scene = build_beam(case, device)
    m = scene.model
    n = m.n_real
    x0 = m.x0.numpy()[:n].astype(np.float64)
    H, nu = case["geometry.thickness"], case["material.poisson_ratio"]
    sxx = -moment(x0[:, 0]) * x0[:, 1] / (H**3 / 12)
    szz = nu * sxx
    p = -(sxx + szz) / 3.0
    state = m.state()
    S = state.S.numpy()
    S[:n, 0, 0], S[:n, 1, 1] = sxx + p, p  # S = sigma + p I, in plane
    state.S.assign(S)
    ps = state.p.numpy()
    ps[:n] = p
    state.p.assign(ps)
    return scene, state, x0, sxx, szz


def test_root_moment_probe_reads_a_static_bending_moment(device):
    """M = -int sigma_xx y dA (positive when the upper fibres are compressed, the theory's E' I w'' sign):
    from sigma_xx linear in y the probe's least-squares slope is exact, M(x_root) = -P (L - x_root)."""
    P, L = 1.0e5, 0.5  # N/m tip load on the 0.5 m cantilever
    scene, state, x0, _, _ = _bent_beam(device, lambda x: -P * (L - x))
    probe = next(q for q in scene.probes if q.name == "root_moment")
    ps = ProbeSet([probe], scene.model, 1)
    ps.sample(state, 0.0)
    x_root = probe.position[0]
    assert x_root == pytest.approx(scene.info["dx"] / 2) and np.allclose(x0[probe.indices, 0], x_root)
    assert ps.values()[0, 0] == pytest.approx(-P * (L - x_root), rel=1e-4)


def test_stress_probe_gives_the_plane_strain_sigma_zz(device):
    """A (2, 2) stress probe reads sigma_zz = -(S_xx + S_yy) - p, which in plane strain (e_zz = 0) is
    nu (sigma_xx + sigma_yy) (Timoshenko and Goodier); here over the upper half of a bent beam."""
    scene, state, x0, _, szz = _bent_beam(device, lambda x: 2.0e4 * (1.0 + x))
    up = np.flatnonzero(x0[:, 1] > 0)
    ps = ProbeSet([Probe("szz", "stress", up, np.full(len(up), 1.0 / len(up)), (2, 2))], scene.model, 1)
    ps.sample(state, 0.0)
    assert ps.values()[0, 0] == pytest.approx(szz[up].mean(), rel=1e-4)
