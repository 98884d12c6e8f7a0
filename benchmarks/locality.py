#!/usr/bin/env python3
"""Memory locality of a run's particle order, per snapshot: does the state need reordering?

    python -m benchmarks.locality out/wedge.h5 [--shuffled]

For every group of 32 consecutive particles in the solver's storage order (``/storage_order``,
``solver.particle_order``; one GPU warp in the pair loops) it counts the
distinct 32-byte sectors of a float32 array (8 consecutive particles each) that hold the group's
neighbours within 2h, and prints the mean per snapshot. Lattice order gives a few tens; a state
in random order several hundred. ``--shuffled`` also prints the first snapshot in random order,
for scale. The smoothing length is the run's ``info.h``.
"""

from __future__ import annotations

import argparse
import sys

import h5py
import numpy as np

from warpsph.schema import CaseError
from warpsph.runtime.output import check_run_file

WARP = 32
SECTOR = 8  #: float32 values per 32-byte sector


def sectors_per_warp(x: np.ndarray, radius: float) -> float:
    """Mean over groups of 32 consecutive points of the distinct 8-point sectors of their neighbours."""
    cell = np.floor(x / radius).astype(np.int64)
    cell -= cell.min(axis=0)
    stride = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * stride + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    starts = np.searchsorted(key[order], np.arange(key.max() + stride + 3))
    counts = []
    for w0 in range(0, len(x), WARP):
        seen = set()
        for i in range(w0, min(w0 + WARP, len(x))):
            for dcx in (-1, 0, 1):
                k0 = key[i] + dcx * stride
                js = order[starts[k0 - 1]:starts[k0 + 2]]
                d = np.linalg.norm(x[js] - x[i], axis=1)
                seen.update((js[d < radius] // SECTOR).tolist())
        counts.append(len(seen))
    return float(np.mean(counts))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.locality", description=__doc__.splitlines()[0])
    p.add_argument("run", help="a run's HDF5 file (with snapshots)")
    p.add_argument("--shuffled", action="store_true", help="also the first snapshot in random order")
    a = p.parse_args(argv)
    try:
        check_run_file(a.run, "locality", probes=False, prefix=False)
    except CaseError as exc:
        p.error("; ".join(exc.problems))
    with h5py.File(a.run, "r") as f:
        radius = 2.0 * float(f.attrs["info.h"])
        snaps = sorted(f["snapshots"].keys(), key=int)
        if not snaps:
            print("no snapshots in", a.run, file=sys.stderr)
            return 1
        # snapshots are in the scene's numbering; the solver stores particle storage_order[k] in slot k
        slot = f["storage_order"][:] if "storage_order" in f else slice(None)
        print(f"{'snapshot':>8s} {'time ms':>8s} {'N':>7s} {'sectors per warp':>17s}")
        for s in snaps:
            g = f["snapshots"][s]
            x = g["x"][:][slot]
            print(f"{s:>8s} {1e3 * float(g.attrs.get('time', np.nan)):8.3f} {len(x):7d} {sectors_per_warp(x, radius):17.1f}")
        if a.shuffled:
            x = f["snapshots"][snaps[0]]["x"][:]
            x = x[np.random.default_rng(0).permutation(len(x))]
            print(f"{'random':>8s} {'':8s} {len(x):7d} {sectors_per_warp(x, radius):17.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
