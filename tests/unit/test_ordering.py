"""Particle storage order (``solver.particle_order = "morton"``): the Z-order key against a
bit-by-bit reference, the locality it buys, and a scene stored in Z-order giving the same
neighbours, rates and run as the scene in its builder's order, particle by particle (ids
travel with the data)."""

from pathlib import Path

import h5py
import numpy as np
import pytest

import warpsph
from helpers import block_model, lattice
from warpsph.sim.layout import morton_order
from warpsph.scenes import build_scene
from warpsph.schemes import get_scheme
from warpsph.solver import Solver

BEAM = Path(__file__).resolve().parents[2] / "cases" / "beam.toml"


def _reference_key(cx: int, cy: int) -> int:
    return sum((((cx >> b) & 1) << (2 * b)) | (((cy >> b) & 1) << (2 * b + 1)) for b in range(32))


def test_morton_order_sorts_by_the_interleaved_cell_bits():
    rng = np.random.default_rng(5)
    spacing = 1e-5
    x = np.concatenate([rng.uniform(-3.0, 5.0, (1500, 2)), np.repeat(rng.uniform(0, 1, (20, 2)), 3, axis=0)])
    order = morton_order(x, spacing)
    assert np.array_equal(np.sort(order), np.arange(len(x)))
    cell = np.floor((x - x.min(axis=0)) / spacing).astype(np.int64)
    assert cell.max() > 2**19  # keys use the upper bits too
    key = np.array([_reference_key(int(a), int(b)) for a, b in cell[order]], dtype=object)
    assert all(key[k] < key[k + 1] or (key[k] == key[k + 1] and order[k] < order[k + 1]) for k in range(len(x) - 1))


def test_z_order_roughly_halves_the_neighbours_of_a_warp_in_a_block():
    """Groups of 32 consecutive particles (a GPU warp): distinct neighbours within 2h (h = 1.5 dx),
    brute force, in a 64 x 32 lattice stored column by column and in Z-order."""
    x = lattice(64, 32, 1.0)
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2) < 3.0

    def per_warp(order):
        near = d[np.ix_(order, order)]
        return np.mean([np.count_nonzero(near[w:w + 32].any(axis=0)) for w in range(0, len(x), 32)])

    column, z = per_warp(np.arange(len(x))), per_warp(morton_order(x, 1.0))
    assert z < 0.65 * column, (z, column)


def test_permuted_model_keeps_ids_and_rejects_non_permutations():
    x = lattice(6, 4, 0.01)
    m = block_model(x, 0.01, "cpu")
    order = np.random.default_rng(1).permutation(len(x))
    p = m.permuted(order)
    assert np.array_equal(p.ids, order) and np.array_equal(p.x0.numpy(), x[order].astype(np.float32))
    assert np.array_equal(p.permuted(np.argsort(order)).ids, np.arange(len(x)))
    for bad in (order[:-1], np.zeros(len(x), int)):
        with pytest.raises(ValueError, match="permutation"):
            m.permuted(bad)


def _beam_case(order, **extra):
    o = {"solver.formulation": "paper", "geometry.resolution": 4, "geometry.clamp": "ghosts", "solver.scheme": "riemann_sigma",
         "solver.muscl": "test1", "solver.particle_order": order, "time.progress_interval": 1e9}
    return warpsph.load_case(BEAM, {**o, **extra})


def test_z_order_gives_the_same_neighbours_and_rates(device):
    """Beam with a ghost clamp: every particle's real neighbours (by id), its ghost count and its
    rates are those of the same particle in the builder's order, to round-off."""
    out = {}
    for order in ("scene", "morton"):
        scene = build_scene(_beam_case(order), device)
        m = scene.model
        solver = Solver(m, get_scheme("riemann_sigma", "test1"), bounds=scene.bounds)
        rng = np.random.default_rng(2)  # the same velocity per particle id, whatever the storage order
        v = scene.velocity + rng.normal(0.0, 0.05, scene.velocity.shape)[m.ids]
        solver.evaluate(m.state(v=v))
        nb, n = solver.neighbours, m.n_real
        count, index = nb.count.numpy()[:n], nb.index.numpy()
        by_id = np.argsort(m.ids)  # storage slot of each id
        lists = {}
        for k in range(n):
            js = index[: count[k], k]
            lists[m.ids[k]] = (frozenset(m.ids[js[js < n]].tolist()), int(np.count_nonzero(js >= n)))
        r = solver.rates
        out[order] = (m.ids, lists, [a.numpy()[:n][by_id] for a in (r.drho, r.dv, r.dS, r.dp)])
    assert not np.array_equal(out["morton"][0], out["scene"][0])
    assert out["morton"][1] == out["scene"][1]
    for a, b in zip(out["morton"][2], out["scene"][2]):
        assert np.allclose(a, b, rtol=1e-5, atol=1e-5 * np.abs(b).max())


def test_run_in_z_order_equals_the_run_in_scene_order(tmp_path):
    """Snapshots (written in the scene's numbering), probes and the recorded storage order."""
    files = {}
    for order in ("scene", "morton"):
        files[order] = tmp_path / f"{order}.h5"
        res = warpsph.run(_beam_case(order, **{"time.end": 4e-4, "time.snapshot_interval": 2e-4}), device="cpu",
                          out=files[order], log=lambda msg: None)
        assert res.status == "ok"
    with h5py.File(files["scene"], "r") as s, h5py.File(files["morton"], "r") as z:
        n = int(s.attrs["n_particles"])
        assert np.array_equal(s["storage_order"][:], np.arange(n))
        ids = z["storage_order"][:]
        assert not np.array_equal(ids, np.arange(n)) and np.array_equal(np.sort(ids), np.arange(n))
        assert np.array_equal(z["snapshots/0/x"][:][ids], np.asarray(build_scene(_beam_case("morton"), "cpu").model.x0.numpy()))
        assert sorted(s["snapshots"]) == sorted(z["snapshots"]) == ["0", "1", "2"]
        for snap in s["snapshots"]:
            for f in ("x", "u", "v", "rho", "p", "stress", "kind"):
                a, b = s["snapshots"][snap][f][:], z["snapshots"][snap][f][:]
                scale = max(float(np.abs(a).max()), 1e-30)
                assert np.allclose(b, a, rtol=0, atol=1e-4 * scale), (snap, f)
        for name in ("tip_deflection", "root_moment", "kinetic_energy", "strain_energy"):
            a, b = s["probes"][name][:], z["probes"][name][:]
            assert np.allclose(b, a, rtol=0, atol=1e-4 * np.abs(a).max()), name


@pytest.mark.parametrize("integrator,gradients", [("midpoint", "fresh"), ("extrapolated", "fresh"),
                                                   ("extrapolated", "previous_step")])
def test_z_order_run_resumes_bit_for_bit(tmp_path, integrator, gradients):
    """Checkpoints hold the state in storage order; the resumed build must store it alike. The extrapolated
    integrator keeps no history across a checkpoint: every advance call (one probe interval) starts with a
    midpoint step, resumed or not, which also makes the gradients that previous_step's first pass reads."""
    whole, split = tmp_path / "whole.h5", tmp_path / "split.h5"
    extra = {"time.snapshot_interval": 2e-4, "time.checkpoint_interval": 1e-4, "solver.integrator": integrator,
             "solver.midpoint_gradients": gradients}
    warpsph.run(_beam_case("morton", **{"time.end": 4e-4, **extra}), device="cpu", out=whole, log=lambda m: None)
    warpsph.run(_beam_case("morton", **{"time.end": 2e-4, **extra}), device="cpu", out=split, log=lambda m: None)
    assert warpsph.resume(split, overrides={"time.end": 4e-4}, log=lambda m: None).status == "ok"
    with h5py.File(whole, "r") as a, h5py.File(split, "r") as b:
        assert sorted(a["snapshots"]) == sorted(b["snapshots"])
        for snap in a["snapshots"]:
            for f in ("x", "v", "stress"):
                np.testing.assert_array_equal(a["snapshots"][snap][f][:], b["snapshots"][snap][f][:], err_msg=f"{snap}/{f}")
        np.testing.assert_array_equal(a["probes/tip_deflection"][:], b["probes/tip_deflection"][:])


def test_guard_names_particles_by_id():
    """A diagnostic names the particle as the snapshots do, not by its storage slot."""
    from warpsph.runtime.guard import Guard

    x = lattice(6, 4, 0.01)
    order = np.random.default_rng(4).permutation(len(x))
    model = block_model(x, 0.01, "cpu").permuted(order)
    guard = Guard(model, (x.min(axis=0), x.max(axis=0)), 0.03, max_energy_growth=100.0)
    state = model.state(v=np.full((len(x), 2), 0.1))
    v = state.v.numpy()
    v[3] = np.nan
    state.v.assign(v)
    guard.scan(state, 7, 1.5e-3)
    assert order[3] != 3 and f"1 particle(s), indices {order[3]}" in guard.check()
