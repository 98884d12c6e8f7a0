"""ParaView export: one VTK XML PolyData file (``.vtp``) per snapshot plus a ``.pvd`` index.

Written with numpy alone (no VTK or PyVista needed): every array is stored inline as
base64 binary with a UInt64 byte-count header, in the dtype of the HDF5 snapshot, so the
values are exact. Each particle is a point (z = 0) and a vertex cell. Point data, from the
snapshot datasets:

* ``velocity`` (from ``v``) and ``displacement`` (from ``u``): 3 components, z = 0 [m/s, m];
* ``stress``: the full Cauchy stress as a 9-component tensor [Pa], plus the scalars
  ``sigma_xx``, ``sigma_yy``, ``sigma_zz``, ``sigma_xy`` for colouring;
* every other per-particle dataset under its own name (``rho`` [kg/m^3], ``p`` [Pa],
  ``kind``, ...), vectors of 2 components padded with z = 0.

The ``.pvd`` collection lists the files with the snapshot times [s] as ``timestep``.
"""

from __future__ import annotations

import base64
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np

from warpsph.runtime.output import snapshot_groups, snapshot_problem
from warpsph.schema import CaseError

RENAME = {"v": "velocity", "u": "displacement"}
VTK_TYPES = {np.dtype(np.float32): "Float32", np.dtype(np.float64): "Float64", np.dtype(np.int32): "Int32",
             np.dtype(np.int64): "Int64", np.dtype(np.uint8): "UInt8"}
STRESS_COMPONENTS = {"sigma_xx": (0, 0), "sigma_yy": (1, 1), "sigma_zz": (2, 2), "sigma_xy": (0, 1)}


def _data_array(name: str | None, values: np.ndarray) -> str:
    a = np.ascontiguousarray(values)
    if a.dtype not in VTK_TYPES:
        a = a.astype(np.float64)
    a = a.astype(a.dtype.newbyteorder("<"), copy=False)
    comps = 1 if a.ndim == 1 else int(np.prod(a.shape[1:]))
    raw = a.tobytes()
    payload = (base64.b64encode(np.uint64(len(raw)).astype("<u8").tobytes()) + base64.b64encode(raw)).decode()
    label = f" Name={quoteattr(name)}" if name else ""
    return (f'<DataArray type="{VTK_TYPES[a.dtype]}"{label} NumberOfComponents="{comps}" format="binary">'
            f"{payload}</DataArray>")


def _pad3(a: np.ndarray) -> np.ndarray:
    return np.concatenate([a, np.zeros((len(a), 3 - a.shape[1]), a.dtype)], axis=1) if a.shape[1] < 3 else a


def point_data(snapshot) -> dict:
    """Name -> (n, k) array of the point data written for one snapshot group."""
    out = {}
    n = snapshot["x"].shape[0]
    for key in snapshot:
        if key == "x":
            continue
        a = snapshot[key][()]
        if a.shape[:1] != (n,):
            continue
        if key == "stress":
            out["stress"] = a.reshape(n, 9)
            for name, (i, j) in STRESS_COMPONENTS.items():
                out[name] = a[:, i, j]
        elif a.ndim == 2 and a.shape[1] == 2:
            out[RENAME.get(key, key)] = _pad3(a)
        else:
            out[RENAME.get(key, key)] = a
    return out


def write_vtp(path: Path, x: np.ndarray, data: dict):
    """One PolyData file: points ``x`` (n, 2) at z = 0, one vertex per point, point ``data``."""
    n = len(x)
    conn = np.arange(n, dtype=np.int64)
    attrs = []
    for role, name in (("Scalars", "rho"), ("Vectors", "velocity"), ("Tensors", "stress")):
        if name in data:
            attrs.append(f'{role}="{name}"')
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
             "<PolyData>",
             f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">',
             f"<PointData {' '.join(attrs)}>",
             *(_data_array(name, a) for name, a in data.items()),
             "</PointData>",
             "<Points>", _data_array(None, _pad3(np.asarray(x))), "</Points>",
             "<Verts>", _data_array("connectivity", conn), _data_array("offsets", conn + 1), "</Verts>",
             "</Piece>", "</PolyData>", "</VTKFile>", ""]
    path.write_text("\n".join(lines))


def export_vtk(h5_path, out_dir) -> Path:
    """Write ``<stem>_<n>.vtp`` for every snapshot of ``h5_path`` and ``<stem>.pvd``; returns the .pvd path."""
    h5_path, out_dir = Path(h5_path), Path(out_dir)
    if not h5_path.is_file():
        raise CaseError(f"export: file not found: {h5_path}")
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    with h5py.File(h5_path, "r") as f:
        snaps = snapshot_groups(f)  # complete ones; one whose data fail their checksums is skipped, and said
        if not snaps:
            raise CaseError(f"export: {h5_path} holds no snapshots")
        for g in snaps:
            key = g.name.rsplit("/", 1)[-1]
            problem = snapshot_problem(g)
            if problem is not None:
                print(f"warpsph: warning: export: {problem}: not exported", file=sys.stderr)
                continue
            name = f"{h5_path.stem}_{int(key):04d}.vtp"
            write_vtp(out_dir / name, g["x"][()], point_data(g))
            entries.append((float(g.attrs["time"]), name))
    pvd = out_dir / f"{h5_path.stem}.pvd"
    rows = "\n".join(f'<DataSet timestep="{t!r}" group="" part="0" file={quoteattr(name)}/>' for t, name in entries)
    pvd.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                   f"<Collection>\n{rows}\n</Collection>\n</VTKFile>\n")
    return pvd
