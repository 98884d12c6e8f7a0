"""Beam report: period from zero crossings, amplitude ratio per period, root-moment error."""

from __future__ import annotations

import json
import math

import h5py
import numpy as np

from warpsph.references.beam_theory import BeamTheory


def zero_crossings(t, y):
    """Times where y changes sign (linear interpolation), excluding t = 0."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    s = np.sign(y)
    idx = np.flatnonzero((s[:-1] * s[1:] < 0) | ((s[1:] == 0) & (s[:-1] != 0)))
    out = []
    for i in idx:
        if t[i] <= 0 and y[i] == 0:
            continue
        tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i]) if y[i + 1] != y[i] else t[i]
        if tc > 0:
            out.append(tc)
    return np.array(out)


def half_period_extrema(t, y, crossings):
    """(|y| maxima, their times) between consecutive zero crossings (the first from t = 0)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    edges = np.concatenate([[0.0], crossings])
    peaks, times = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (t >= a) & (t <= b)
        if m.any():
            k = np.argmax(np.abs(y[m]))
            peaks.append(abs(y[m][k]))
            times.append(t[m][k])
    return np.array(peaks), np.array(times)


def half_period_peaks(t, y, crossings):
    """|y| maxima between consecutive zero crossings (the first from t = 0)."""
    return half_period_extrema(t, y, crossings)[0]


def beam_metrics(t, tip, moment, theory: BeamTheory, x_tip=None, x_root=None):
    """Accuracy figures of a beam run against the thin-plate theory."""
    t, tip, moment = (np.asarray(a, float) for a in (t, tip, moment))
    cr = zero_crossings(t, tip)
    out = {"theory_period_s": theory.period, "crossings": len(cr)}
    if len(cr) >= 2:
        T = 2.0 * (cr[-1] - cr[0]) / (len(cr) - 1)
        out["period_s"] = T
        out["period_error"] = T / theory.period - 1.0
    peaks = half_period_peaks(t, tip, cr)
    out["peaks_m"] = peaks.tolist()
    if len(peaks) >= 3:
        out["amplitude_ratio_per_period"] = float((peaks[2] / peaks[0]))
    if len(peaks) >= 5:
        out["amplitude_ratio_two_periods"] = float(peaks[4] / peaks[0])
    x_tip = theory.L if x_tip is None else x_tip
    x_root = 0.0 if x_root is None else x_root
    out["theory_tip_amplitude_m"] = float(abs(theory.amplitude_scale * theory.f(x_tip)))
    m_th = theory.moment(x_root, t)
    scale = np.abs(theory.moment(x_root, np.pi / (2 * theory.omega)))
    out["moment_rms_error"] = float(np.sqrt(np.mean((moment - m_th) ** 2)) / scale)
    out["moment_max_error"] = float(np.abs(moment - m_th).max() / scale)
    first = t <= min(t[-1], theory.period / 2)
    out["moment_peak_ratio_first_half_period"] = float(np.abs(moment[first]).max() / scale)
    return out


def report(path) -> dict:
    """Metrics of a beam run file (uses its stored, validated case parameters)."""
    with h5py.File(path, "r") as f:
        case = json.loads(f.attrs["case_data"])
        g = f["probes"]
        t, tip, mom = g["time"][()], g["tip_deflection"][()], g["root_moment"][()]
        x_tip = float(g["tip_deflection"].attrs["position"][0])
        x_root = float(g["root_moment"].attrs["position"][0])
        meta = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
    m = beam_metrics(t, tip, mom, BeamTheory.from_case(case), x_tip, x_root)
    m.update({k: meta[k] for k in ("scheme", "device", "n_particles", "n_steps", "dt", "wall_time_s", "status")})
    m["resolution"] = case["geometry"]["resolution"]
    return m


def format_report(m: dict) -> str:
    lines = [f"scheme {m.get('scheme')}  H/dx = {m.get('resolution')}  device {m.get('device')}  "
             f"{m.get('n_particles')} particles  {m.get('n_steps')} steps  wall {m.get('wall_time_s', 0):.2f} s",
             f"thin-plate period      {m['theory_period_s'] * 1e3:.4f} ms"]
    if "period_s" in m:
        lines.append(f"period (zero crossings) {m['period_s'] * 1e3:.4f} ms  error {100 * m['period_error']:+.2f} %")
    else:
        lines.append("period: fewer than two zero crossings (run longer than one period)")
    if "amplitude_ratio_per_period" in m:
        lines.append(f"amplitude ratio / period {m['amplitude_ratio_per_period']:.4f}")
    if "amplitude_ratio_two_periods" in m:
        lines.append(f"amplitude ratio, 2 periods {m['amplitude_ratio_two_periods']:.4f}")
    lines.append(f"root moment error: rms {100 * m['moment_rms_error']:.2f} %, max {100 * m['moment_max_error']:.2f} % "
                 f"of the theoretical amplitude; first peak ratio {m['moment_peak_ratio_first_half_period']:.4f}")
    return "\n".join(lines)


def _strict(obj):
    """``obj`` with NaN and infinities as None (null): strict JSON, which ``json.dumps`` does not write."""
    if isinstance(obj, dict):
        return {k: _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def to_json(m: dict) -> str:
    """``m`` as strict JSON (NaN and infinities as null)."""
    return json.dumps(_strict(m), indent=2, default=float, allow_nan=False)
