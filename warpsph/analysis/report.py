"""Run reports: what a run file measured, against what reference, and what it could not measure.

* beam: period from the tip's zero crossings and amplitude ratio per period against the thin-plate
  (plane strain) first bending mode (:class:`~warpsph.references.beam_theory.BeamTheory`), root-moment
  error, and whether the period error is what the chosen formulation is known to give
  (:data:`MEASURED_PERIOD_ERROR`, from docs/archive/BENCHMARKS.md);
* wedge: keel pressure means against Wagner's rigid-wedge keel pressure, the peak at x = 0.45 m against
  the spray-root pressure and its arrival, mid-span deflection against the static clamped-clamped strip
  (:mod:`warpsph.analysis.wedge`);
* any other scene (the rings): what the file holds (no analytic reference).

:func:`report` returns every key of its scene, ``None`` where a figure could not be measured, with the
reason under ``not_measured``; every report has the run's ``state`` (``ok``, ``failed``,
``interrupted``, ``running``, ``aborted``) and whether it is ``complete`` (reached ``time.end``).
"""

from __future__ import annotations

import functools
import json
import math

import h5py
import numpy as np

from warpsph.analysis.wedge import references as wedge_references
from warpsph.analysis.wedge import summary as wedge_summary
from warpsph.references.beam_theory import BeamTheory

try:  # the FEM reference needs scikit-fem (a dependency; a bare CUDA host may lack it)
    from warpsph.references.fem import cantilever_period
except ImportError as exc:  # pragma: no cover - exercised where scikit-fem is absent
    cantilever_period, FEM_MISSING = None, f"scikit-fem is not installed ({exc})"
from warpsph.runtime.output import probe_rows, run_attrs, snapshot_groups
from warpsph.schema import CaseError
from warpsph.schemes.base import variant_label

#: what the beam's accuracy figures are measured against
BEAM_REFERENCE = ("thin-plate (plane strain) theory of the clamped beam's first bending mode "
                  "(warpsph/references/beam_theory.py)")
WEDGE_REFERENCE = ("Wagner's rigid-wedge theory (keel pressure rho V c_dot, spray-root pressure 1/2 rho c_dot^2) "
                   "and the static clamped-clamped strip under the Wagner keel pressure (warpsph/references/wagner.py)")

#: Period errors (T / T_thin-plate - 1) measured in docs/archive/BENCHMARKS.md, by (variant label, clamp) and
#: H/dx, each (error or None where the run had no period, where it was measured, and a note). The
#: measurements used h/dx = 1.5, alpha = 0.5, delta = 0.1, CFL 0.3 (0.2 with the quadratic gradient)
#: and the midpoint integrator, on runs of 9.5 to 17.5 ms; they move by about 0.1 point with the run's
#: length (delta, H/dx = 10: +14.01 % in 9.5 ms, +14.11 % in 15.5 ms) and not with alpha or delta (§4.6).
#: A changed h/dx changes the period (§1: +19.4 % at h/dx = 1.2 against +23.5 %), so only runs at
#: h/dx = 1.5 are compared.
MEASURED_PERIOD_ERROR = {
    ("delta", "particles"): {4: (0.470, "§1", ""), 6: (0.264, "§1", ""), 10: (0.1401, "§1.1", ""),
                             20: (0.0665, "§1.1", ""), 40: (0.0348, "§1.1", "")},
    ("riemann_p", "particles"): {4: (None, "§4.4", "one zero crossing in 15.5 ms"),
                                 6: (1.094, "§2", "far too soft: the pressure relaxes at the free faces"),
                                 10: (None, "§1.1", "no period in 9.5 ms: too soft"),
                                 20: (None, "§1.1", "no period in 9.5 ms: too soft")},
    ("riemann_p+pu", "particles"): {4: (0.4244, "§4.4", ""), 6: (0.264, "§2", ""), 10: (0.1382, "§1.1", ""),
                                    20: (0.0667, "§1.1", "")},
    ("riemann_sigma", "particles"): {r: (None, "§1.1, §2, §4.4", "no oscillation: the bending stress relaxes at "
                                               "the free faces") for r in (4, 6, 10, 20)},
    ("riemann_sigma+test1", "particles"): {4: (None, "§4.4", "went unstable (energy growth at 2.3 ms)"),
                                           6: (0.238, "§2", ""), 10: (0.1341, "§1.1", ""), 20: (0.0690, "§1.1", "")},
    ("riemann_sigma+test2", "particles"): {4: (None, "§4.4", "went unstable (energy growth at 4.75 ms)"),
                                           6: (0.214, "§2", ""), 10: (0.0760, "§1.1", ""), 20: (0.0411, "§1.1", "")},
    ("delta:linear,consistent", "particles"): {10: (0.0801, "§1.1", ""), 20: (0.0302, "§1.1", ""),
                                               40: (0.0142, "§1.1", "")},
    ("riemann_p+pu:linear,consistent", "particles"): {10: (0.0790, "§1.1", ""), 20: (0.0303, "§1.1", "")},
    ("riemann_sigma+test1:linear,consistent", "particles"): {10: (0.0782, "§1.1", ""), 20: (0.0329, "§1.1", "")},
    ("delta:quadratic,consistent", "particles"): {6: (0.0655, "§1.2", ""), 10: (0.0373, "§1.1", ""),
                                                  20: (0.0201, "§1.1", ""), 40: (0.0121, "§1.1", "")},
    ("delta", "ghosts"): {6: (0.211, "§1", "")},
    ("delta:linear,consistent", "ghosts"): {6: (0.1443, "§1.2", "")},
    ("riemann_p+pu:linear,consistent", "ghosts"): {6: (0.1394, "§1.2", "")},
    ("riemann_sigma+test1:linear,consistent", "ghosts"): {6: (0.0367, "§1.2", "")},
    ("delta:quadratic,consistent", "ghosts"): {6: (0.0189, "§1.2", ""), 10: (0.0102, "§1.2", ""),
                                               20: (0.0061, "§1.2", "")},
    ("riemann_p+pu:quadratic,consistent", "ghosts"): {6: (0.0110, "§1.2", ""), 10: (0.0098, "§1.2", ""),
                                                      20: (0.0067, "§1.2", ""), 40: (0.0052, "§1.2", "")},
    ("riemann_p:quadratic,consistent", "ghosts"): {6: (0.719, "§1.2", "first order: too soft")},
    ("riemann_sigma+test1:quadratic,consistent", "ghosts"): {6: (0.0162, "§1.2", ""), 10: (0.0141, "§1.2", ""),
                                                             20: (0.0079, "§1.2", ""), 40: (0.0061, "§1.2", "")},
    ("riemann_sigma+test2:quadratic,consistent", "ghosts"): {6: (-0.424, "§1.2", "test2 fails with these options")},
}
MEASURED_AT_H_OVER_DX = 1.5
#: a period error within this of the measured one (half a percentage point) is "as measured": the spread
#: between run lengths and devices is 0.1 point, a changed formulation moves it by points
AGREEMENT = 0.005

#: every key of a beam report (``None`` where not measured)
BEAM_KEYS = ("scene", "file", "scheme", "variant", "clamp", "resolution", "h_over_dx", "device", "n_particles",
             "n_steps", "dt", "wall_time_s", "status", "state", "complete", "t_reached_s", "t_end_s", "reference",
             "theory_period_s", "fem_period_s", "run_length_s", "crossings", "period_s", "period_error",
             "period_error_fem", "expected_period_error",
             "expected_source", "expected_note", "period_error_as_expected", "peaks_m", "amplitude_ratio_per_period",
             "amplitude_ratio_two_periods", "theory_tip_amplitude_m", "moment_rms_error", "moment_max_error",
             "moment_peak_ratio_first_half_period", "not_measured")
#: the run's own figures (the rest are metrics; a sweep's table keeps those apart)
RUN_KEYS = ("scene", "file", "scheme", "device", "n_particles", "n_steps", "dt", "wall_time_s", "status", "state",
            "complete", "t_reached_s", "t_end_s", "resolution")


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


def _ms(t) -> str:
    return f"{t * 1e3 + 0.0:.4g} ms"  # + 0.0: -0.0 prints as 0


def beam_metrics(t, tip, moment, theory: BeamTheory, x_tip=None, x_root=None):
    """Accuracy figures of a beam run against the thin-plate theory: every key, None where the run
    cannot measure it, with the reason in ``not_measured``."""
    t, tip, moment = (np.asarray(a, float) for a in (t, tip, moment))
    T = theory.period
    span = float(t[-1]) if len(t) else 0.0
    bad = ~(np.isfinite(tip) & np.isfinite(moment))
    if bad.any():  # a failed run: measure up to its first non-finite sample
        first = int(np.argmax(bad))
        t, tip, moment = t[:first], tip[:first], moment[:first]
    cr = zero_crossings(t, tip) if len(t) > 1 else np.zeros(0)
    peaks = half_period_peaks(t, tip, cr)
    why = {}
    out = {"theory_period_s": T, "run_length_s": span, "crossings": len(cr), "peaks_m": peaks.tolist(),
           "period_s": None, "period_error": None, "amplitude_ratio_per_period": None,
           "amplitude_ratio_two_periods": None, "moment_rms_error": None, "moment_max_error": None,
           "moment_peak_ratio_first_half_period": None, "not_measured": why}
    nan_note = f" (the probes hold NaN or inf from t = {_ms(t[-1] if len(t) else 0.0)})" if bad.any() else ""
    if len(cr) >= 2:
        Tm = 2.0 * (cr[-1] - cr[0]) / (len(cr) - 1)
        out["period_s"], out["period_error"] = float(Tm), float(Tm / T - 1.0)
    else:
        if span < T:
            reason = (f"the run lasts {_ms(span)}, shorter than one period ({_ms(T)}): it has no period; two zero "
                      "crossings of the tip need a run of more than one (longer, measured) period: time.end = "
                      "0.0095 s (the case's) at H/dx >= 10, 0.0155 s at coarser resolutions")
        else:
            reason = (f"{len(cr)} zero crossing(s) of the tip in {_ms(span)}{nan_note}, two are needed: the beam "
                      "oscillates much more slowly than the theory (a soft formulation, e.g. first-order "
                      "riemann_p) or not at all (first-order riemann_sigma); run longer")
        why["period_s"] = why["period_error"] = reason
    if len(peaks) >= 3:
        out["amplitude_ratio_per_period"] = float(peaks[2] / peaks[0])
    else:
        why["amplitude_ratio_per_period"] = (f"needs three zero crossings, a run of more than about 1.5 periods "
                                             f"(> {_ms(1.5 * T)}); this one has {len(cr)} crossing(s) in "
                                             f"{_ms(span)}{nan_note}")
    if len(peaks) >= 5:
        out["amplitude_ratio_two_periods"] = float(peaks[4] / peaks[0])
    else:
        why["amplitude_ratio_two_periods"] = (f"needs five zero crossings, a run of more than about 2.5 periods "
                                              f"(> {_ms(2.5 * T)}); this one has {len(cr)}")
    x_tip = theory.L if x_tip is None else x_tip
    x_root = 0.0 if x_root is None else x_root
    out["theory_tip_amplitude_m"] = float(abs(theory.amplitude_scale * theory.f(x_tip)))
    scale = np.abs(theory.moment(x_root, np.pi / (2 * theory.omega)))
    if bad.any():
        why["moment_rms_error"] = why["moment_max_error"] = f"the probes hold NaN or inf{nan_note}: the run failed"
    elif span < T:
        why["moment_rms_error"] = why["moment_max_error"] = (
            f"the run lasts {_ms(span)}, shorter than one period ({_ms(T)}): an error over part of a period "
            "compares with none of the measured ones")
    else:
        m_th = theory.moment(x_root, t)
        out["moment_rms_error"] = float(np.sqrt(np.mean((moment - m_th) ** 2)) / scale)
        out["moment_max_error"] = float(np.abs(moment - m_th).max() / scale)
    if len(t) and t[-1] >= T / 2:
        first = t <= T / 2
        out["moment_peak_ratio_first_half_period"] = float(np.abs(moment[first]).max() / scale)
    else:
        why["moment_peak_ratio_first_half_period"] = (f"needs the first half period ({_ms(T / 2)}); the run has "
                                                      f"{_ms(t[-1] if len(t) else 0.0)}{nan_note}")
    return out


def expected_period_error(variant: str, clamp: str, resolution, h_over_dx: float):
    """(measured error or None, where, note) for this formulation and resolution, or None where
    docs/archive/BENCHMARKS.md has no measurement of it."""
    if not math.isclose(h_over_dx, MEASURED_AT_H_OVER_DX):
        return None
    return MEASURED_PERIOD_ERROR.get((variant, clamp), {}).get(resolution)


def run_state(attrs, t_reached: float | None, t_end: float | None) -> dict:
    """``state`` (ok, failed, interrupted, running, aborted), ``complete`` and the times reached."""
    status = str(attrs.get("status", ""))
    state = status.split(":")[0].split(" ")[0] or "unknown"
    return {"status": status, "state": state, "complete": bool(attrs.get("complete", False)),
            "t_reached_s": t_reached, "t_end_s": t_end}


def _attrs(f) -> dict:
    return run_attrs(f)  # a status torn by a kill reads as missing


def _meta(path, f, case: dict) -> dict:
    a = _attrs(f)
    g = f.get("probes")
    t = g["time"][:probe_rows(g)] if g is not None and "time" in g else np.zeros(0)
    out = {"scene": case.get("case", {}).get("scene"), "file": str(path)}
    out.update({k: a.get(k) for k in ("scheme", "device", "n_particles", "n_steps", "dt", "wall_time_s")})
    out.update(run_state(a, float(t[-1]) if len(t) else None, case.get("time", {}).get("end")))
    out["resolution"] = case.get("geometry", {}).get("resolution")
    return out


def beam_report(path) -> dict:
    """Metrics of a beam run file (uses its stored, validated case parameters)."""
    with h5py.File(path, "r") as f:
        case = json.loads(f.attrs["case_data"])
        meta = _meta(path, f, case)
        g = f["probes"]
        n = probe_rows(g)
        t, tip, mom = g["time"][:n], g["tip_deflection"][:n], g["root_moment"][:n]
        x_tip = float(g["tip_deflection"].attrs["position"][0])
        x_root = float(g["root_moment"].attrs["position"][0])
    m = dict.fromkeys(BEAM_KEYS)
    m.update(meta)
    m.update(beam_metrics(t, tip, mom, BeamTheory.from_case(case), x_tip, x_root))
    s, geo = case.get("solver", {}), case.get("geometry", {})
    m["variant"] = variant_label(s.get("scheme", "delta"), s.get("muscl", "none"), s.get("gradient", "linear"),
                                 s.get("momentum", "paper"))
    m["clamp"] = geo.get("clamp", "particles")
    m["h_over_dx"] = s.get("h_over_dx", MEASURED_AT_H_OVER_DX)
    m["reference"] = BEAM_REFERENCE
    _fem_error(m, case)
    known = expected_period_error(m["variant"], m["clamp"], m["resolution"], m["h_over_dx"])
    if known is not None:
        m["expected_period_error"], where, m["expected_note"] = known
        m["expected_note"] = m["expected_note"] or None
        m["expected_source"] = f"docs/archive/BENCHMARKS.md {where}"
        if m["period_error"] is not None and m["expected_period_error"] is not None:
            m["period_error_as_expected"] = bool(abs(m["period_error"] - m["expected_period_error"]) <= AGREEMENT)
        elif m["period_error"] is None and m["expected_period_error"] is None:
            m["period_error_as_expected"] = True  # no period, as measured
        elif m["period_error"] is not None:
            m["period_error_as_expected"] = False  # it has a period where the measurement had none
    else:
        m["not_measured"]["expected_period_error"] = (
            "no reference measurement for this formulation" + (
                f" at h/dx = {m['h_over_dx']:g} (measured at {MEASURED_AT_H_OVER_DX:g})"
                if not math.isclose(m["h_over_dx"], MEASURED_AT_H_OVER_DX) else f" at H/dx = {m['resolution']}"))
    return m


@functools.lru_cache(maxsize=32)
def fem_period(length: float, thickness: float, density: float, youngs_modulus: float, poisson_ratio: float) -> float:
    """The converged plane-strain FEM first-mode period [s] of the clamped cantilever (`references.fem`), cached."""
    return cantilever_period(length, thickness, density, youngs_modulus, poisson_ratio)


def _fem_error(m: dict, case: dict) -> None:
    """``fem_period_s`` and ``period_error_fem``: the period against the converged plane-strain FEM period of the
    same cantilever (thin-plate theory ignores shear and rotary inertia: 0.37 % short for the seed's beam)."""
    if cantilever_period is None:
        m["not_measured"]["period_error_fem"] = FEM_MISSING
        return
    g, mat = case["geometry"], case["material"]
    m["fem_period_s"] = fem_period(g["length"], g["thickness"], mat["density"], mat["youngs_modulus"],
                                   mat["poisson_ratio"])
    if m["period_s"] is not None:
        m["period_error_fem"] = m["period_s"] / m["fem_period_s"] - 1.0
    else:
        m["not_measured"]["period_error_fem"] = m["not_measured"].get("period_error", "no period")


def _none_if_nan(v):
    return None if isinstance(v, float) and not math.isfinite(v) else v


def wedge_report(path) -> dict:
    """The wedge summary (:func:`warpsph.analysis.wedge.summary`) with its references and the run's state."""
    with h5py.File(path, "r") as f:
        case = json.loads(f.attrs["case_data"])
        meta = _meta(path, f, case)
    m = {k: _none_if_nan(v) for k, v in wedge_summary(path).items()}
    m.update(meta)
    m["reference"] = WEDGE_REFERENCE
    m.update({f"ref_{k}": v for k, v in wedge_references(path).items()})
    why = {}
    t_end = m["t_end"]
    for key, hi in (("keel_mean_0.2_0.8ms", 0.8e-3), ("keel_mean_0.8_1.6ms", 1.6e-3)):
        if m[key] is None:
            why[key] = f"the window ends at {_ms(hi)}; the run reached {_ms(t_end)}"
    if m["x045_peak"] is None:
        why["x045_peak"] = "no probe rows after first contact"
    elif t_end < m["ref_spray_root_time_x045"]:  # the largest pressure so far is not the spray root's peak
        why["x045_peak"] = (f"the spray root reaches x = 0.45 m at {_ms(m['ref_spray_root_time_x045'])} (Wagner); "
                            f"the run reached {_ms(t_end)}")
        m["x045_peak"] = m["x045_peak_time"] = None
    m["not_measured"] = why
    return m


def contents_report(path) -> dict:
    """What a run file of a scene without an analytic reference (the rings) holds."""
    with h5py.File(path, "r") as f:
        case = json.loads(f.attrs["case_data"])
        m = _meta(path, f, case)
        probes = {}
        g = f.get("probes", {})
        n = probe_rows(g) if "time" in g else 0
        t = g["time"][:n] if "time" in g else np.zeros(0)
        for name in g:
            if name == "time":
                continue
            y = g[name][:n]
            fin = y[np.isfinite(y)]
            probes[name] = {"unit": str(g[name].attrs.get("unit", "")),
                            "description": str(g[name].attrs.get("description", "")),
                            "first": float(y[0]) if len(y) else None, "last": float(y[-1]) if len(y) else None,
                            "min": float(fin.min()) if fin.size else None,
                            "max": float(fin.max()) if fin.size else None}
        snaps = sorted(float(s.attrs["time"]) for s in snapshot_groups(f))
    m.update(reference=None, probe_rows=int(len(t)), probes=probes, snapshot_times_s=snaps,
             not_measured={"accuracy": f"no analytic reference for the {m['scene']} scene in warpsph"})
    return m


#: the probes each scene's report reads
SCENE_PROBES = {"beam": ("tip_deflection", "root_moment"),
                "wedge": ("keel_pressure", "pressure_x045", "midspan_deflection")}


def report(path) -> dict:
    """The report of a run file, by its scene: :func:`beam_report`, :func:`wedge_report` or
    :func:`contents_report`. CaseError for a run file without what its scene's report reads."""
    with h5py.File(path, "r") as f:
        scene = json.loads(f.attrs["case_data"]).get("case", {}).get("scene")
        missing = [p for p in SCENE_PROBES.get(scene, ()) if p not in f.get("probes", {})]
    if missing:
        raise CaseError(f"report: {path} is a {scene} run without the probe(s) {', '.join(missing)} that its "
                        "report reads")
    try:
        return {"beam": beam_report, "wedge": wedge_report}.get(scene, contents_report)(path)
    except KeyError as exc:  # an attribute or dataset the scene writes is not there
        raise CaseError(f"report: {path} is not a complete {scene} run file ({exc.args[0]} missing)") from exc


# -- text ----------------------------------------------------------------------------------

def _pct(v) -> str:
    return f"{100 * v:+.2f} %"


def _state_line(m) -> str:
    reached = ("" if m.get("t_reached_s") is None or m.get("t_end_s") is None else
               f"reached t = {_ms(m['t_reached_s'])} of time.end = {_ms(m['t_end_s'])}")
    state = m.get("state")
    if state == "ok":
        head = "ok, complete" if m["complete"] else "ok, incomplete"
    elif state == "failed":
        head = f"failed ({m['status'].partition(':')[2].strip()}), incomplete"
    elif state == "interrupted":
        head = (f"interrupted, incomplete (continue with: warpsph run --resume {m['file']})")
    elif state == "running":
        head = "running (or killed without a word), incomplete"
    else:
        head = f"{m.get('status') or 'unknown'}, {'complete' if m.get('complete') else 'incomplete'}"
    return f"status: {head}" + (f"; {reached}" if reached else "")


def _head(m, what: str) -> str:
    wall = m.get("wall_time_s")
    return (f"{m.get('scene')} run {m.get('file')}: {m.get('scheme')}, H/dx = {m.get('resolution')}{what}; device "
            f"{m.get('device')}, {m.get('n_particles')} particles, {m.get('n_steps')} steps, wall "
            f"{0.0 if wall is None else wall:.2f} s")


def format_beam_report(m: dict) -> str:
    m = {**dict.fromkeys(BEAM_KEYS), **m}  # a dict of beam_metrics alone has no run keys
    why = m["not_measured"] or {}
    clamp = {"particles": "particle clamp", "ghosts": "ghost clamp"}.get(m["clamp"], m["clamp"])
    lines = [_head(m, f", {clamp}"), _state_line(m),
             f"reference: {m['reference']}, period {m['theory_period_s'] * 1e3:.4f} ms"]
    if m["period_s"] is not None:
        lines.append(f"period (zero crossings of the tip): {_ms(m['period_s'])}, error {_pct(m['period_error'])}")
        if m["period_error_fem"] is not None:
            lines.append(f"against the converged plane-strain FEM period {_ms(m['fem_period_s'])} "
                         f"(warpsph/references/fem.py): error {_pct(m['period_error_fem'])}")
    else:
        lines.append(f"period: not measured: {why['period_error']}")
    if m["expected_source"] is not None:
        what = f"{m['variant']}, {clamp}, H/dx = {m['resolution']}"
        known = ("no period" if m["expected_period_error"] is None else _pct(m["expected_period_error"]))
        note = f" ({m['expected_note']})" if m["expected_note"] else ""
        off = ("" if m["period_error"] is None or m["expected_period_error"] is None else
               f" ({100 * (m['period_error'] - m['expected_period_error']):+.2f} points)")
        verdict = {True: "as measured" + (f" (within {100 * AGREEMENT:g} points)" if m["period_s"] is not None else ""),
                   False: f"NOT as measured{off}: a setting other than the measurement's (h/dx 1.5, CFL, integrator) "
                          "or a change in the code",
                   None: "cannot be compared (this run has no period yet)"}[m["period_error_as_expected"]]
        lines.append(f"known for {what}: {known}{note}, {m['expected_source']}: {verdict}")
    else:
        lines.append(f"known error: {why['expected_period_error']}")
    if m["amplitude_ratio_per_period"] is not None:
        lines.append(f"amplitude ratio per period: {m['amplitude_ratio_per_period']:.4f}")
    else:
        lines.append(f"amplitude ratio: not measured: {why['amplitude_ratio_per_period']}")
    if m["amplitude_ratio_two_periods"] is not None:
        lines.append(f"amplitude ratio over two periods: {m['amplitude_ratio_two_periods']:.4f}")
    if m["moment_rms_error"] is not None:
        lines.append(f"root moment error: rms {100 * m['moment_rms_error']:.2f} %, max "
                     f"{100 * m['moment_max_error']:.2f} % of the theoretical amplitude (includes the phase drift of "
                     "the period error)")
    else:
        lines.append(f"root moment error: not measured: {why['moment_rms_error']}")
    if m["moment_peak_ratio_first_half_period"] is not None:
        lines.append(f"first root-moment peak / theory: {m['moment_peak_ratio_first_half_period']:.4f}")
    else:
        lines.append(f"first root-moment peak: not measured: {why['moment_peak_ratio_first_half_period']}")
    return "\n".join(lines)


def _mpa(v) -> str:
    return "–" if v is None else f"{v / 1e6:.2f} MPa"


def format_wedge_report(m: dict) -> str:
    why = m["not_measured"]
    q = m["ref_wagner_keel_pressure"]
    lines = [_head(m, f", half model, {m['n_solid']} plate + {m['n_fluid']} water particles"), _state_line(m),
             f"reference: {m['reference']}"]
    for key, window in (("keel_mean_0.2_0.8ms", "0.2-0.8 ms"), ("keel_mean_0.8_1.6ms", "0.8-1.6 ms")):
        if m[key] is None:
            lines.append(f"keel pressure mean {window}: not measured: {why[key]}")
        else:
            lines.append(f"keel pressure mean {window}: {_mpa(m[key])}, {m[key] / q:.2f} x Wagner's {_mpa(q)}")
    lines.append(f"keel pressure peak: {_mpa(m['keel_peak'])} at {_ms(m['keel_peak_time'])} (the impact transient)")
    if m["x045_peak"] is None:
        lines.append(f"pressure at x = 0.45 m: not measured: {why['x045_peak']}")
    else:
        lines.append(f"pressure at x = 0.45 m: peak {_mpa(m['x045_peak'])} at {_ms(m['x045_peak_time'])}; Wagner's "
                     f"spray root {_mpa(m['ref_spray_root_pressure'])} arriving at "
                     f"{_ms(m['ref_spray_root_time_x045'])}")
    lines.append(f"mid-span deflection: max {m['deflection_max'] * 1e3:.3f} mm at {_ms(m['deflection_max_time'])}, "
                 f"end {m['deflection_end'] * 1e3:.3f} mm; static deflection under Wagner's keel pressure "
                 f"{m['ref_static_deflection'] * 1e3:.3f} mm (free span {m['ref_free_span']:.3f} m)")
    return "\n".join(lines)


def format_contents_report(m: dict) -> str:
    lines = [_head(m, ""), _state_line(m),
             f"reference: none ({m['not_measured']['accuracy']}); what the file holds:",
             f"probes: {m['probe_rows']} rows"]
    for name, p in m["probes"].items():
        num = lambda v: "–" if v is None else f"{v:.4g}"  # noqa: E731
        lines.append(f"  {name} [{p['unit']}]: first {num(p['first'])}, last {num(p['last'])}, "
                     f"min {num(p['min'])}, max {num(p['max'])}  ({p['description']})")
    snaps = m["snapshot_times_s"]
    lines.append(f"snapshots: {len(snaps)}" + (f", at t = {', '.join(_ms(t)[:-3] for t in snaps[:12])}"
                                               f"{', ...' if len(snaps) > 12 else ''} ms" if snaps else ""))
    return "\n".join(lines)


def format_report(m: dict) -> str:
    """The report ``m`` (of :func:`report`) as text, one figure a line."""
    if m.get("scene") == "wedge":
        return format_wedge_report(m)
    if "theory_period_s" in m:
        return format_beam_report(m)
    return format_contents_report(m)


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
