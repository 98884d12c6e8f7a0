"""Stability detectors: every failure is a number compared with a threshold, not a picture.

The detectors take plain arrays (snapshot positions and stresses, probe time series), so the
same functions serve a run's HDF5 file (:func:`assess_file`) and a live ``State``
(``state.x.numpy()[:n]``, ``state.cauchy_stress(n)``). Each returns a :class:`Finding`:

* ``non_finite``: first time a probe or snapshot value is NaN or infinite;
* ``energy_growth``: kinetic energy over the run against its maximum in a reference window at
  the start (an impulsively started elastic body can only lose kinetic energy to strain
  energy and dissipation, so sustained growth beyond the initial level is energy creation); not
  applicable to a driven scene, whose prescribed particles move or whose frame does work on it
  (``info.driven``: the wedge);
* ``clumping``: minimum pair distance over the initial spacing dx (tensile-instability
  clumping and fracture pull pairs together, < 0.5 dx); with the stress, how many of the close
  pairs are in tension along the pair, beside the share of all nearest pairs that are;
* ``edge_noise``: RMS, over free-edge particles, of sigma_xx minus its kernel-weighted local
  linear fit (the smooth part), over the largest |sigma_xx|; a linear fit rather than a plain
  kernel average so that a smooth bending stress (linear across the beam) gives zero;
* ``amplitude_growth``: ratio of successive same-sign peaks of an oscillating probe; a ratio
  above 1 per period is an instability, its complement ``1 - ratio`` the numerical damping.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import h5py
import numpy as np

from warpsph.analysis.report import half_period_peaks, zero_crossings
from warpsph.physics.smoothing import SUPPORT, W_numpy
from warpsph.runtime.output import probe_rows, snapshot_groups
from warpsph.sim.model import PRESCRIBED


@dataclass
class Finding:
    detector: str
    value: float  #: the measured number (dimensionless unless the detector says otherwise)
    threshold: float
    failed: bool
    time: float | None = None  #: first time [s] the threshold was crossed, if it was
    detail: str = ""  #: what was measured; for a detector that did not apply, why not
    applicable: bool = True  #: False: the detector had nothing to measure (it neither passed nor failed)


@dataclass(frozen=True)
class Thresholds:
    energy_factor: float = 1.2  #: kinetic energy above this times its initial maximum fails
    reference_time: float = 0.0  #: end of the kinetic-energy reference window [s]; 0 = initial value
    clump_ratio: float = 0.5  #: minimum pair distance / dx below this fails
    edge_noise: float = 0.1  #: free-edge sigma_xx noise / max |sigma_xx| above this fails
    amplitude_ratio: float = 1.02  #: same-sign peak ratio per period above this fails


@dataclass
class Assessment:
    findings: list = field(default_factory=list)

    @property
    def healthy(self) -> bool:
        return not any(f.failed for f in self.findings)

    @property
    def failure_time(self) -> float | None:
        """Earliest time [s] a failed detector fired (None if healthy or untimed)."""
        times = [f.time for f in self.findings if f.failed and f.time is not None]
        return min(times) if times else None

    @property
    def failed_detectors(self) -> list[str]:
        return [f.detector for f in self.findings if f.failed]

    @property
    def not_applicable(self) -> list[str]:
        return [f.detector for f in self.findings if not f.applicable]

    def to_dict(self) -> dict:
        return {"healthy": self.healthy, "failure_time_s": self.failure_time, "failed": self.failed_detectors,
                "not_applicable": self.not_applicable, "findings": [asdict(f) for f in self.findings]}


def not_applicable(detector: str, threshold: float, why: str) -> Finding:
    """The finding of a detector that had nothing to measure, and why."""
    return Finding(detector, float("nan"), threshold, False, None, why, applicable=False)


# -- detectors on arrays -------------------------------------------------------------

def non_finite(times, values) -> Finding:
    """``values``: (n_times, ...) sampled at ``times`` [s]."""
    v = np.asarray(values, float).reshape(len(times), -1)
    bad = ~np.all(np.isfinite(v), axis=1)
    t = float(np.asarray(times)[np.argmax(bad)]) if bad.any() else None
    return Finding("non_finite", float(bad.sum()), 0.0, bool(bad.any()), t, "rows with NaN or inf")


def energy_growth(times, energy, reference_time: float = 0.0, factor: float = Thresholds.energy_factor) -> Finding:
    """max E(t > reference_time) / max E(t <= reference_time); fails above ``factor``.

    The default reference is the initial value, the maximum for a body started impulsively
    (a reference window that reaches into a fast blow-up would hide it). A case started at
    rest has no kinetic-energy reference: the finding is then not applicable (NaN, passes).
    """
    t, e = np.asarray(times, float), np.asarray(energy, float)
    ref_mask = t <= max(reference_time, t[0])
    ref = float(np.nanmax(e[ref_mask]))
    later = e[~ref_mask]
    if not ref > 0:
        return not_applicable("energy_growth", factor, "no kinetic energy to refer to (a case started at rest)")
    grew = ~np.isfinite(later) | (later > factor * ref)
    finite = later[np.isfinite(later)]
    ratio = float(np.inf if (~np.isfinite(later)).any() else (finite.max() / ref if finite.size else 0.0))
    when = float(t[~ref_mask][np.argmax(grew)]) if grew.any() else None
    return Finding("energy_growth", ratio, factor, bool(grew.any()), when,
                   f"max kinetic energy after t = {max(reference_time, t[0]):.3g} s over its maximum until then")


def _cell_pairs(xq, x, radius: float, exclude=None, chunk: int = 65536):
    """Pairs (q, j) of query points ``xq`` (m, 2) and points ``x`` (n, 2) closer than ``radius`` [m],
    and their squared distances, from a cell list of cell size ``radius`` (each query visits the
    3 x 3 cells around its own): O(m + n) work and memory for a bounded number of points per cell.
    ``exclude`` (m,): the index into ``x`` of each query point itself, left out of its pairs; ``chunk``:
    queries searched at once."""
    xq, x = np.asarray(xq, float), np.asarray(x, float)
    exclude = None if exclude is None else np.asarray(exclude)
    empty = np.zeros(0, np.int64)
    if len(xq) == 0 or len(x) == 0:
        return empty, empty, np.zeros(0)
    origin = np.minimum(xq.min(axis=0), x.min(axis=0))
    cell = lambda p: np.floor((p - origin) / radius).astype(np.int64) + 1  # noqa: E731  (>= 1: room for -1)
    cq, cx = cell(xq), cell(x)
    ny = int(max(cq[:, 1].max(), cx[:, 1].max())) + 2  # a row of cells more than the offsets reach
    key = cx[:, 0] * ny + cx[:, 1]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    Q, J, D2 = [], [], []
    for a in range(0, len(xq), chunk):  # a chunk of queries at a time bounds the candidates held at once
        rows = np.arange(a, min(a + chunk, len(xq)))
        for ox in (-1, 0, 1):
            for oy in (-1, 0, 1):
                want = (cq[rows, 0] + ox) * ny + cq[rows, 1] + oy
                lo, hi = np.searchsorted(sorted_key, want, "left"), np.searchsorted(sorted_key, want, "right")
                count = hi - lo
                q = np.repeat(rows, count)
                # the candidates of query k fill output slots [S_k, S_k + count_k): slot s reads sorted
                # position lo_k + s - S_k
                j = order[np.arange(int(count.sum())) + np.repeat(lo - (np.cumsum(count) - count), count)]
                d2 = ((x[j] - xq[q]) ** 2).sum(axis=1)
                keep = d2 < radius * radius
                if exclude is not None:
                    keep &= j != exclude[q]
                Q.append(q[keep])
                J.append(j[keep])
                D2.append(d2[keep])
    return np.concatenate(Q), np.concatenate(J), np.concatenate(D2)


def nearest_neighbours(x) -> tuple[np.ndarray, np.ndarray]:
    """Distance [m] from each of the points ``x`` (n, 2) to its nearest other point, and that
    point's index (inf and -1 for a lone point). A cell-list search: first within the mean spacing
    of the points' bounding box, then, for the points with no other point that close, within twice
    that radius, and so on."""
    x = np.asarray(x, float)
    n = len(x)
    dist, index = np.full(n, np.inf), np.full(n, -1)
    if n < 2:
        return dist, index
    span = x.max(axis=0) - x.min(axis=0)
    diagonal = float(np.hypot(*span))
    radius = float(np.sqrt(np.prod(np.maximum(span, diagonal / n)) / n)) if diagonal > 0 else 1.0
    todo = np.arange(n)
    while len(todo):
        q, j, d2 = _cell_pairs(x[todo], x, radius, exclude=todo)
        pick = np.lexsort((j, d2, q))  # per query the nearest, the lower index on a tie
        q, j, d2 = q[pick], j[pick], d2[pick]
        first = np.ones(len(q), bool)
        first[1:] = q[1:] != q[:-1]
        found = todo[q[first]]
        dist[found], index[found] = np.sqrt(d2[first]), j[first]
        todo = todo[index[todo] < 0]
        radius *= 2.0
    return dist, index


def min_pair_distance(x) -> float:
    """Smallest distance [m] between two of the points ``x`` (n, 2)."""
    return float(nearest_neighbours(x)[0].min(initial=np.inf))


def clumping(x, dx: float, threshold: float = Thresholds.clump_ratio, time=None, stress=None) -> Finding:
    """Minimum pair distance over the initial spacing ``dx`` [m]; the detail counts the
    particles whose nearest neighbour is closer than ``threshold`` dx.

    With ``stress`` (the Cauchy stress, (n, 2, 2) or (n, 3, 3) [Pa], tension positive) the detail
    also says how many of those close pairs are in tension along the pair: n . sigma . n > 0, with
    n the unit vector from the particle to its nearest neighbour and sigma the mean of the two
    particles' stresses, and, for comparison, the share of all nearest-neighbour pairs in tension
    along the pair. The tensile instability pulls particles together where the stress is tensile:
    if it is what clumps them, the close pairs are in tension more often than the others.
    """
    x = np.asarray(x, float)
    finite = np.all(np.isfinite(x), axis=1)
    dist, j = nearest_neighbours(x[finite])
    near = dist / dx
    ratio = float(near.min(initial=np.inf))
    failed = ratio < threshold
    close = np.nonzero(near < threshold)[0]
    detail = f"min pair distance / dx; {len(close)} particles closer than {threshold:g} dx"
    if stress is not None and len(close):
        sig = np.asarray(stress, float)[finite][:, :2, :2]
        xf = x[finite]
        with np.errstate(invalid="ignore", divide="ignore"):  # coincident points: no direction, not counted
            n = (xf[j] - xf) / dist[:, None]
        snn = np.einsum("ki,kij,kj->k", n, 0.5 * (sig + sig[j]), n)
        detail += (f", {int((snn[close] > 0).sum())} of them in tension along the pair"
                   f" (of all nearest pairs {100.0 * np.mean(snn > 0):.0f} %)")
    return Finding("clumping", ratio, threshold, failed, time if failed else None, detail)


def neighbour_pairs(x, radius: float):
    """All ordered pairs (i, j), i != j, closer than ``radius``, and their offsets x_j - x_i (a cell list)."""
    x = np.asarray(x, float)
    I, J, _ = _cell_pairs(x, x, radius, exclude=np.arange(len(x)))
    return I, J, x[J] - x[I]


def edge_noise(x, field_values, dx: float, h: float, threshold: float = Thresholds.edge_noise, time=None,
               edge_shepard: float = 0.85) -> Finding:
    """Noise of a field (e.g. sigma_xx, Pa) at free edges, relative to its largest magnitude.

    Free-edge particles have a truncated support: their Shepard sum sum_j dx^2 W_ij (1 in the
    bulk) is below ``edge_shepard``. The smooth part of the field at particle i is the value
    at x_i of the linear function fitted to f over its neighbours j != i with weights W_ij
    (leaving i out, so that its own deviation is not absorbed by the fit).
    """
    x, f = np.asarray(x, float), np.asarray(field_values, float)
    n = len(x)
    I, J, d = neighbour_pairs(x, SUPPORT * h)
    w = W_numpy(np.linalg.norm(d, axis=1), h)
    w0 = float(W_numpy(np.zeros(1), h)[0])
    shepard = dx * dx * (w0 + np.bincount(I, w, n))
    basis = np.concatenate([np.ones((len(I), 1)), d], axis=1)  # (pairs, 3): 1, dx, dy
    A = np.zeros((n, 3, 3))
    rhs = np.zeros((n, 3))
    for a in range(3):  # per-particle sums of the pairs, by bincount (np.add.at is ~10 x slower)
        rhs[:, a] = np.bincount(I, w * f[J] * basis[:, a], n)
        for b in range(a, 3):
            A[:, a, b] = A[:, b, a] = np.bincount(I, w * basis[:, a] * basis[:, b], n)
    fit = np.bincount(I, minlength=n) >= 3  # a particle with fewer neighbours has no linear fit
    A[fit] += 1e-12 * np.trace(A[fit], axis1=1, axis2=2)[:, None, None] * np.eye(3)
    smooth = f.copy()
    smooth[fit] = np.linalg.solve(A[fit], rhs[fit][..., None])[:, 0, 0]
    edge = (shepard < edge_shepard) & fit
    scale = np.abs(f).max()
    if not edge.any():
        return not_applicable("edge_noise", threshold, "no free-edge particles with enough neighbours for a fit")
    if not scale > 0:
        return not_applicable("edge_noise", threshold, "the field is zero everywhere (e.g. the snapshot at t = 0)")
    value = float(np.sqrt(np.mean((f[edge] - smooth[edge]) ** 2)) / scale)
    failed = value > threshold
    return Finding("edge_noise", value, threshold, failed, time if failed else None,
                   f"RMS (f - local linear fit) over {int(edge.sum())} free-edge particles / max |f|")


def amplitude_ratio(times, y, threshold: float = Thresholds.amplitude_ratio) -> Finding:
    """Geometric-mean ratio of successive same-sign peaks (one period apart) of ``y(t)``."""
    t, y = np.asarray(times, float), np.asarray(y, float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    peaks = half_period_peaks(t, y, zero_crossings(t, y))
    if len(peaks) < 3:
        return not_applicable("amplitude_growth", threshold, f"{len(peaks)} half-period peak(s), three are needed: "
                              "a run of more than about 1.5 periods of the oscillation")
    ratios = peaks[2:] / peaks[:-2]
    value = float(np.exp(np.mean(np.log(ratios))))
    return Finding("amplitude_growth", value, threshold, value > threshold, None,
                   f"peak ratio per period over {len(ratios)} pairs; amplitude loss per period {1 - value:.4f}")


# -- a run's HDF5 file -----------------------------------------------------------------

def assess_file(path, thresholds: Thresholds = Thresholds(), oscillator: str = "tip_deflection") -> Assessment:
    """Every detector over a run file: probes (non-finite, energy, amplitude) and each snapshot
    (non-finite, clumping, free-edge sigma_xx noise). dx and h come from the root attributes
    ``info.dx``, ``info.h`` that the scene builders write."""
    out = Assessment()
    with h5py.File(path, "r") as f:
        dx, h = float(f.attrs["info.dx"]), float(f.attrs["info.h"])
        g = f["probes"]
        n = probe_rows(g)
        t = g["time"][:n]
        names = [k for k in g if k != "time"]
        out.findings.append(non_finite(t, np.stack([g[k][:n] for k in names], axis=1)))
        snaps = sorted(snapshot_groups(f), key=lambda s: s.attrs["time"])
        if "kinetic_energy" in g:
            if f.attrs.get("info.driven") or (snaps and _driven(snaps[0])):
                out.findings.append(not_applicable("energy_growth", thresholds.energy_factor,
                                                   "the scene is driven: prescribed particles or a "
                                                   "moving frame (the wedge) do work on it, so its kinetic energy "
                                                   "may grow"))
            else:
                out.findings.append(energy_growth(t, g["kinetic_energy"][:n], thresholds.reference_time,
                                                  thresholds.energy_factor))
        else:
            out.findings.append(not_applicable("energy_growth", thresholds.energy_factor, "no kinetic_energy probe"))
        if oscillator in g:
            out.findings.append(amplitude_ratio(t, g[oscillator][:n], thresholds.amplitude_ratio))
        else:
            out.findings.append(not_applicable("amplitude_growth", thresholds.amplitude_ratio,
                                               f"no {oscillator} probe (an oscillator of the beam)"))
        worst = {}
        for s in snaps:
            ts = float(s.attrs["time"])
            x, stress = s["x"][()], s["stress"][()]
            sxx = stress[:, 0, 0]
            nf = non_finite([ts], np.concatenate([x.ravel(), sxx])[None, :])
            if nf.failed:
                worst.setdefault("non_finite_snapshot", Finding("non_finite_snapshot", nf.value, 0.0, True, ts,
                                                                "snapshot with NaN or inf positions or stress"))
                continue
            for found in (clumping(x, dx, thresholds.clump_ratio, ts, stress),
                          edge_noise(x, sxx, dx, h, thresholds.edge_noise, ts)):
                prev = worst.get(found.detector)
                # keep the first failing snapshot, or else the healthy one nearest to failing; a snapshot the
                # detector could not measure (no stress yet at t = 0) only until one it could
                if prev is None or (not prev.failed and found.applicable and
                                    (not prev.applicable or found.failed or _worse(found, prev))):
                    worst[found.detector] = found
        if not snaps:
            for name, limit in (("clumping", thresholds.clump_ratio), ("edge_noise", thresholds.edge_noise)):
                worst[name] = not_applicable(name, limit, "the file holds no snapshots")
        out.findings.extend(worst.values())
    return out


def _driven(snapshot) -> bool:
    """Whether the snapshot has PRESCRIBED particles that move (a scene driven by prescribed motion)."""
    if "kind" not in snapshot:
        return False
    moving = snapshot["kind"][()] == PRESCRIBED
    return bool(moving.any() and np.any(snapshot["v"][()][moving] != 0.0))


def _worse(a: Finding, b: Finding) -> bool:
    """Whether ``a`` is further towards failure than ``b`` (same detector)."""
    return a.value < b.value if a.detector == "clumping" else a.value > b.value
