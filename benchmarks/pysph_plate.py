#!/usr/bin/env python3
"""PySPH's oscillating plate beside warpsph (CPU): first-mode period error against wall time.

    python -m benchmarks.pysph_plate --pysph-python /work/pysph-venv/bin/python --out out/pysph_plate

What it measures. The plate of Gray, Monaghan & Swift (2001) as PySPH ships it
(``pysph/examples/solid_mech/oscillating_plate.py``): free length L = 0.2 m, thickness H = 0.02 m,
E = 2 MPa, nu = 0.3975, rho = 1000 kg/m^3, first bending mode excited by an initial velocity
v_y = V_f c_s f(x) / f(L) (c_s = sqrt(K / rho), kL = 1.875). Both codes run it on the CPU, one thread
(OMP_NUM_THREADS=1, PySPH with --no-openmp), each as its own process:

* PySPH: the example's ElasticSolidsScheme (Gray et al. 2001: artificial stress eps = 0.3, Monaghan
  viscosity alpha = beta = 1, XSPH eps = 0.5, cubic spline h = 1.3 dx, EPEC integrator) and its clamp
  (the plate goes L/4 into a 3-layer sandwich of motionless wall particles), with only the spacing
  dx = H / (H/dx), the fixed step dt = 1e-5 s x dx / 0.002 m (the example's CFL number), V_f and the
  end time changed. Its particles lie on the plate's surfaces (H/dx + 1 across the thickness).
* warpsph: the beam scene (`warpsph run`, a TOML case written here) with the same material and
  geometry, ``initial.velocity = "first_mode"``, k = 1.875 / L and xi = V_f c_s / c (c = sqrt(E / rho):
  the same tip velocity), per scheme and formulation (accurate: ghost clamp at x = 0; paper: a
  motionless particle block at x < 0).

Amplitude: ``--vf`` (default 0.0005, a tip amplitude of about 1.2 mm = 0.06 H, root strain ~0.1 %) keeps
both codes in the linear regime the FEM period belongs to. The example's V_f = 0.05 moves the tip about
0.115 m (0.58 L), outside the domain of warpsph's beam scene (|y| < 0.06 m at H/dx = 6: the run stops),
and V_f = 0.005 (0.58 H, ~1 % strain) lengthens warpsph's period several times more than its
discretization error does (docs/results.md); PySPH's period barely moves between the three.

Each run lasts ``--periods`` FEM periods (default 1.2: two zero crossings of the tip, which measure one
period); the period is 2 (t_last - t_first) / (crossings - 1) of the tip's mid-thickness y-displacement
(PySPH: the example's ``amplitude_idx`` particle at x = L, read from its output files with
``pysph.solver.utils.iter_output``; warpsph: the ``tip_deflection`` probe), the zero crossings found as
``warpsph.analysis.report`` finds them. Wall time is the process's (kernels compiled beforehand by a
warm-up run of each configuration, so no compilation is counted); each code's own solver-loop time is kept
beside it.

Reference: the converged plane-strain FEM first-mode period of the cantilever 0 <= x <= L,
|y| <= H/2 clamped on x = 0 (`warpsph.references.fem.cantilever_convergence`, Q2 quadrilaterals,
Richardson-extrapolated as ``validation/beam/fem_reference.py`` does). PySPH's scheme is plane strain: its
pressure comes from the 3D bulk modulus K = E / (3 (1 - 2 nu)) and its deviatoric stress rate from the
3D shear modulus with eps_zz = 0 (s_zz evolves, -2G tr(eps)/3), i.e. sigma_zz != 0 and eps_zz = 0.

``--json FILE`` (default OUT/pysph_plate.json) gets the table with the reference and the machine;
OUT/pysph_plate.png the chart (|period error| against wall time, log-log). Without PySPH (the
interpreter missing or ``import pysph`` failing) the warpsph rows still run and the PySPH rows say why
they are missing. The same file is also PySPH's driver: ``PYSPH_PYTHON benchmarks/pysph_plate.py
pysph-run|pysph-tip ...`` (it imports neither warp nor warpsph at module level).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# -- the plate (PySPH's oscillating_plate.py) --
L, H = 0.2, 0.02  # m: free length, thickness
RHO, E, NU = 1000.0, 2e6, 0.3975
KL = 1.875
PYSPH_VF = 0.05  #: the example's V_f: a tip amplitude of about 0.58 L (far from the linear FEM reference)
PYSPH_DX, PYSPH_DT = 0.002, 1e-5  #: the example's spacing and fixed time step
OUTPUT_INTERVAL = 1e-3  #: s between PySPH output files (the tip history): ~250 samples a period
PROBE_INTERVAL = 1e-4  #: s, warpsph's probes


def bulk_sound_speed() -> float:
    """PySPH's c_s = sqrt(E / (3 (1 - 2 nu) rho)) (pysph.sph.solid_mech.basic.get_speed_of_sound)."""
    return math.sqrt(E / (3 * (1 - 2 * NU) * RHO))


def xi_for(vf: float) -> float:
    """warpsph's initial.xi giving PySPH's tip velocity V_f c_s: xi c = V_f c_s with c = sqrt(E / rho)."""
    return vf * bulk_sound_speed() / math.sqrt(E / RHO)


def period_from_tip(t, y):
    """(period or None, zero-crossing times) of the tip history: warpsph.analysis.report's rule (repeated here
    for PySPH's interpreter, which has no warpsph): T = 2 (t_last - t_first) / (n - 1)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    s = np.sign(y)
    idx = np.flatnonzero((s[:-1] * s[1:] < 0) | ((s[1:] == 0) & (s[:-1] != 0)))
    cr = []
    for i in idx:
        if t[i] <= 0 and y[i] == 0:
            continue
        tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i]) if y[i + 1] != y[i] else t[i]
        if tc > 0:
            cr.append(float(tc))
    period = 2.0 * (cr[-1] - cr[0]) / (len(cr) - 1) if len(cr) >= 2 else None
    return period, cr


# ---------------------------------------------------------------------------------------------------
# PySPH side: run under PySPH's interpreter (numpy and pysph only)
# ---------------------------------------------------------------------------------------------------

def pysph_spacing(resolution: int):
    """(dx, dt, output frequency in steps) of PySPH's plate at H/dx = resolution."""
    dx = H / resolution
    dt = PYSPH_DT * dx / PYSPH_DX
    return dx, dt, max(1, int(round(OUTPUT_INTERVAL / dt)))


def pysph_run(argv) -> int:
    """``pysph-run --resolution R --t-end T --vf V --out DIR``: the example at that spacing, nothing else changed
    but dt (same CFL number), V_f, the end time and the arrays written (x, y, v: the tip history needs y)."""
    p = argparse.ArgumentParser(prog="pysph_plate.py pysph-run")
    p.add_argument("--resolution", type=int, required=True)
    p.add_argument("--t-end", type=float, required=True)
    p.add_argument("--vf", type=float, required=True)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    from pysph.examples.solid_mech.oscillating_plate import OscillatingPlate

    dx, dt, pfreq = pysph_spacing(a.resolution)

    class Plate(OscillatingPlate):
        def initialize(self):
            super().initialize()
            self.dx_plate, self.h = dx, 1.3 * dx  # the example's h / dx
            self.dt, self.tf, self.Vf = dt, a.t_end, a.vf

        def create_particles(self):
            plate, wall = super().create_particles()
            plate.set_output_arrays(["x", "y", "v"])
            wall.set_output_arrays(["x", "y"])
            return [plate, wall]

    app = Plate(fname="plate")
    app.run(["--no-openmp", "-q", "-d", a.out, "--pfreq", str(pfreq)])
    return 0


def pysph_tip(argv) -> int:
    """``pysph-tip --out DIR``: the tip history of a finished pysph-run (iter_output over its files), its counts
    and PySPH's own run time, as JSON on stdout."""
    p = argparse.ArgumentParser(prog="pysph_plate.py pysph-tip")
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    import glob

    import pysph
    from pysph.solver.utils import get_files, iter_output, load

    files = get_files(a.out, "plate")
    t, y, count = [], [], []
    for sd, plate in iter_output(files, "plate"):
        t.append(float(sd["t"]))
        y.append(float(plate.y[plate.amplitude_idx[0]]))
        count.append(int(sd["count"]))
    data = load(files[0])
    plate, wall = data["arrays"]["plate"], data["arrays"]["wall"]
    x0 = plate.x[plate.amplitude_idx[0]]
    info = json.loads(Path(glob.glob(os.path.join(a.out, "*.info"))[0]).read_text())
    print(json.dumps({
        "pysph_version": pysph.__version__, "t": t, "y": (np.array(y) - y[0]).tolist(), "steps": count[-1],
        "tip_x0": float(x0), "tip_y0": float(y[0]), "n_plate": int(plate.get_number_of_particles()),
        "n_plate_free": int(np.sum(plate.x > 1e-12)), "n_wall": int(wall.get_number_of_particles()),
        "solver_s": float(info.get("cpu_time", float("nan"))), "completed": bool(info.get("completed"))}))
    return 0


# ---------------------------------------------------------------------------------------------------
# benchmark side: warpsph's interpreter
# ---------------------------------------------------------------------------------------------------

def env1() -> dict:
    """The environment of every run: one thread."""
    e = dict(os.environ)
    e["OMP_NUM_THREADS"] = "1"
    return e


def timed(cmd, cwd=None, env=None, timeout=None):
    """(CompletedProcess or None on timeout, process wall s, load averages before/after)."""
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    try:
        cp = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        cp = None
    return cp, time.perf_counter() - t0, [round(v, 2) for v in (*load0, *os.getloadavg())]


def pysph_version(python: str):
    """(version, None) or (None, why PySPH cannot be used)."""
    if not python:
        return None, "no --pysph-python given"
    exe = shutil.which(python) or (python if Path(python).is_file() else None)
    if exe is None:
        return None, f"PySPH's interpreter {python!r} not found (python3 -m venv DIR && DIR/bin/pip install pysph)"
    try:
        cp = subprocess.run([exe, "-c", "import pysph, pysph.examples.solid_mech.oscillating_plate; "
                             "print(pysph.__version__)"], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"{python}: {exc}"
    if cp.returncode:
        last = (cp.stderr.strip().splitlines() or ["?"])[-1]
        return None, f"{python} cannot import pysph ({last}); install it with {python} -m pip install pysph"
    return cp.stdout.strip(), None


def fem_reference(refine=(4, 8, 16, 32)) -> dict:
    """The converged first-mode periods (plane strain, the reference; plane stress for comparison)."""
    try:
        from warpsph.references.fem import cantilever_convergence
    except ImportError as exc:  # scikit-fem missing
        return {"error": f"warpsph.references.fem unavailable ({exc}): pip install scikit-fem"}
    from warpsph.references.beam_theory import BeamTheory

    t0 = time.perf_counter()
    strain = cantilever_convergence(L, H, RHO, E, NU, plane="strain", order=2, refine=refine, element="quad")
    stress = cantilever_convergence(L, H, RHO, E, NU, plane="stress", order=2, refine=refine[:3], element="quad")
    thin = BeamTheory(E, NU, RHO, L, H, KL / L, 0.0).period
    return {"what": "first bending period of the 2D cantilever clamped on x = 0 (warpsph.references.fem, "
                    "scikit-fem Q2 quads, Richardson extrapolation with the observed order)",
            "length_m": L, "thickness_m": H, "density": RHO, "youngs_modulus": E, "poisson_ratio": NU,
            "plane": "strain", "refine": list(strain.refine), "periods_s": list(strain.periods),
            "observed_order": strain.observed_order, "period_s": strain.extrapolated,
            "period_spread_s": strain.spread, "plane_stress_period_s": stress.extrapolated,
            "thin_plate_period_s": thin, "wall_s": time.perf_counter() - t0}


def pysph_particle_extent_period(resolution: int):
    """FEM period (plane strain, Q2, refine 4-8-16) of the plate PySPH's particles fill: H + dx thick (H/dx + 1
    rows, each dx thick) and L + dx/2 free: an indication of how much of PySPH's error is its geometry."""
    try:
        from warpsph.references.fem import cantilever_period
    except ImportError:
        return None
    dx = H / resolution
    return cantilever_period(L + dx / 2, H + dx, RHO, E, NU, plane="strain", order=2, refine=(4, 8, 16))


def run_pysph(python, resolution, t_end, vf, work: Path, timeout) -> dict:
    dx, dt, pfreq = pysph_spacing(resolution)
    out = work / f"pysph_r{resolution}_vf{vf:g}"
    shutil.rmtree(out, ignore_errors=True)
    me = str(Path(__file__).resolve())
    row = {"code": "pysph", "scheme": "ElasticSolidsScheme (Gray 2001)", "formulation": "example defaults",
           "clamp": "plate L/4 into a 3-layer sandwich of fixed wall particles", "resolution": resolution,
           "vf": vf, "dx_m": dx, "dt_s": dt, "output_interval_s": pfreq * dt, "t_end_s": t_end}
    cp, wall, load = timed([python, me, "pysph-run", "--resolution", str(resolution), "--t-end", repr(t_end),
                            "--vf", repr(vf), "--out", str(out)], env=env1(), timeout=timeout)
    row.update({"wall_s": wall, "loadavg_before_after": load})
    if cp is None or cp.returncode:
        row["error"] = f"timed out after {timeout} s" if cp is None else cp.stderr.strip()[-2000:]
        return row
    cp2 = subprocess.run([python, me, "pysph-tip", "--out", str(out)], capture_output=True, text=True, env=env1())
    if cp2.returncode:
        row["error"] = "reading the output: " + cp2.stderr.strip()[-2000:]
        return row
    tip = json.loads(cp2.stdout)
    period, cr = period_from_tip(tip["t"], tip["y"])
    row.update({"particles": tip["n_plate"] + tip["n_wall"], "n_plate": tip["n_plate"],
                "n_plate_free": tip["n_plate_free"], "n_wall": tip["n_wall"], "steps": tip["steps"],
                "solver_s": tip["solver_s"], "completed": tip["completed"], "tip_x0_m": tip["tip_x0"],
                "tip_y0_m": tip["tip_y0"], "samples": len(tip["t"]), "crossings_s": cr, "period_s": period,
                "tip_peak_m": float(np.max(np.abs(tip["y"]))), "pysph_version": tip["pysph_version"]})
    return row


def warpsph_case(resolution, scheme, muscl, formulation, t_end, xi) -> str:
    return f"""# the oscillating plate of PySPH's solid_mech/oscillating_plate.py (benchmarks/pysph_plate.py)
[case]
name = "plate"
scene = "beam"
[material]
density = {RHO!r}
youngs_modulus = {E!r}
poisson_ratio = {NU!r}
[geometry]
length = {L!r}
thickness = {H!r}
resolution = {resolution}
[initial]
velocity = "first_mode"
xi = {xi!r}
k = {KL / L!r}
[time]
end = {t_end!r}
probe_interval = {PROBE_INTERVAL!r}
[solver]
formulation = "{formulation}"
scheme = "{scheme}"
muscl = "{muscl}"
"""


def run_warpsph(root: Path, resolution, variant, formulation, t_end, vf, work: Path, timeout,
                warm=True) -> dict:
    import h5py

    scheme, _, muscl = variant.partition("+")
    muscl = muscl or "none"
    tag = f"warpsph_{variant.replace('+', '_')}_{formulation}_r{resolution}_vf{vf:g}"
    case = work / f"{tag}.toml"
    h5 = work / f"{tag}.h5"
    row = {"code": "warpsph", "scheme": variant, "formulation": formulation,
           "clamp": "ghost wall at x = 0" if formulation == "accurate" else "motionless particle block at x < 0",
           "resolution": resolution, "vf": vf, "xi": xi_for(vf), "dx_m": H / resolution, "t_end_s": t_end}
    cmd = [sys.executable, "-m", "warpsph", "run", str(case), "--device", "cpu", "--out", str(h5), "--overwrite"]
    env = env1()
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    if warm:  # compile (or load) this variant's kernels outside the timed run
        case.write_text(warpsph_case(resolution, scheme, muscl, formulation, 2e-3, xi_for(vf)))
        subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=timeout)
    case.write_text(warpsph_case(resolution, scheme, muscl, formulation, t_end, xi_for(vf)))
    cp, wall, load = timed(cmd, cwd=root, env=env, timeout=timeout)
    row.update({"wall_s": wall, "loadavg_before_after": load})
    if cp is None or cp.returncode:
        row["error"] = f"timed out after {timeout} s" if cp is None else (cp.stderr or cp.stdout).strip()[-2000:]
        return row
    with h5py.File(h5, "r") as f:
        a = f.attrs
        g = f["probes"]
        n = min(ds.shape[0] for ds in g.values())
        t, y = g["time"][:n], g["tip_deflection"][:n]
        x_tip = float(g["tip_deflection"].attrs["position"][0])
        row.update({"particles": int(a["n_particles"]), "steps": int(a["n_steps"]), "dt_s": float(a["dt"]),
                    "solver_s": float(a["wall_time_s"]), "status": str(a.get("status", "")),
                    "scheme_label": str(a.get("scheme", ""))})
    period, cr = period_from_tip(t, y)
    row.update({"tip_x0_m": x_tip, "samples": int(n), "crossings_s": cr, "period_s": period,
                "tip_peak_m": float(np.max(np.abs(y)))})
    return row


def label(r) -> str:
    if r["code"] == "pysph":
        return "PySPH ElasticSolidsScheme"
    return f"warpsph {r['scheme']} ({r['formulation']})"


def fmt(v, spec, none="–"):
    return none if v is None else format(v, spec)


def markdown(rows) -> str:
    head = ("| code | scheme | formulation | H/dx | V_f | particles | steps | wall s | solver s | period ms "
            "| error vs FEM |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        err = r.get("period_error_fem")
        lines.append("| " + " | ".join([
            r["code"], r["scheme"], r["formulation"], str(r["resolution"]), f"{r['vf']:g}",
            fmt(r.get("particles"), "d"), fmt(r.get("steps"), "d"), fmt(r.get("wall_s"), ".1f"),
            fmt(r.get("solver_s"), ".1f"), fmt(None if r.get("period_s") is None else r["period_s"] * 1e3, ".2f"),
            "–" if err is None else f"{err * 100:+.2f} %"]) + " |")
    failed = [r for r in rows if r.get("error")]
    for r in failed:
        lines.append(f"\nfailed: {r['code']} {r['scheme']} {r['formulation']} H/dx = {r['resolution']}: "
                     f"{r['error'].splitlines()[-1][:300]}")
    return "\n".join(lines)


def chart(rows, ref, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    fig, ax = plt.subplots(figsize=(7.5, 5))
    markers = {"PySPH ElasticSolidsScheme": "s", "warpsph delta (accurate)": "o",
               "warpsph riemann_sigma+test1 (accurate)": "^", "warpsph delta (paper)": "D"}
    groups = {}
    for r in rows:
        if r.get("period_error_fem") is None or not r.get("wall_s"):
            continue
        key = label(r) + ("" if r["vf"] == rows[0]["vf"] else f", V_f = {r['vf']:g}")
        groups.setdefault(key, []).append(r)
    for key, rs in groups.items():
        rs = sorted(rs, key=lambda r: r["resolution"])
        x = [r["wall_s"] for r in rs]
        y = [abs(r["period_error_fem"]) * 100 for r in rs]
        base = key.split(", V_f")[0]
        ax.plot(x, y, marker=markers.get(base, "x"), linestyle="-" if ", V_f" not in key else ":", label=key,
                fillstyle="full" if ", V_f" not in key else "none")
        for r, xi, yi in zip(rs, x, y):
            ax.annotate(f"{r['resolution']}", (xi, yi), textcoords="offset points", xytext=(5, 4), fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    from matplotlib.ticker import FuncFormatter

    plain = FuncFormatter(lambda v, _: f"{v:g}")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(plain)
        axis.set_minor_formatter(plain)
    ax.tick_params(which="minor", labelsize=7)
    ax.set_xlabel("wall time of the process [s] (one CPU thread)")
    ax.set_ylabel("|period error| vs plane-strain FEM [%]")
    ax.set_title(f"Oscillating plate (L/H = 10), FEM period {ref['period_s'] * 1e3:.2f} ms; filled: V_f = "
                 f"{rows[0]['vf']:g}; labels: H/dx", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def commit_of(root: Path, given: str | None) -> str:
    if given:
        return given
    try:
        c = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
        if c.returncode:
            return "unknown (not a git checkout; pass --warpsph-commit)"
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "warpsph"],
                               capture_output=True, text=True).stdout.strip()
        return c.stdout.strip() + (" + uncommitted changes in warpsph/" if dirty else "")
    except OSError:
        return "unknown"


def cpu_model() -> str:
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("pysph-run", "pysph-tip"):  # PySPH's interpreter, driving its example
        return (pysph_run if argv[0] == "pysph-run" else pysph_tip)(argv[1:])
    p = argparse.ArgumentParser(prog="python -m benchmarks.pysph_plate", description=__doc__.splitlines()[0])
    p.add_argument("--pysph-python", default="", help="PySPH's interpreter (a venv with pysph installed)")
    p.add_argument("--out", type=Path, default=Path("out/pysph_plate"), help="work folder (run files, chart)")
    p.add_argument("--json", type=Path, help="the table (default OUT/pysph_plate.json)")
    p.add_argument("--pysph-resolutions", type=int, nargs="*", default=[4, 6, 10], help="H/dx (the example's: 10)")
    p.add_argument("--warpsph-resolutions", type=int, nargs="*", default=[6, 10])
    p.add_argument("--schemes", nargs="*", default=["delta", "riemann_sigma+test1"],
                   help="warpsph variants with the accurate formulation")
    p.add_argument("--paper-resolutions", type=int, nargs="*", default=[10],
                   help="warpsph delta with the paper's formulation at these H/dx")
    p.add_argument("--vf", type=float, default=0.0005,
                   help=f"V_f of both codes (default: the linear regime; the example's {PYSPH_VF:g} gives a tip "
                        "amplitude of ~0.58 L, 0.005 one of 0.58 H, where warpsph's period is amplitude-dependent)")
    p.add_argument("--shipped-vf-resolution", type=int, default=0,
                   help=f"also run PySPH and warpsph delta (accurate) at the example's V_f = {PYSPH_VF:g} at this "
                        "H/dx (0: not)")
    p.add_argument("--periods", type=float, default=1.2, help="run length in FEM periods (> 1: two crossings)")
    p.add_argument("--warpsph-root", type=Path, default=ROOT,
                   help="the warpsph checkout to run (e.g. a `git archive` export of a commit)")
    p.add_argument("--warpsph-commit", help="the commit of --warpsph-root, where it is no git checkout")
    p.add_argument("--timeout", type=int, default=590, help="s per run")
    p.add_argument("--chart-only", type=Path, metavar="JSON",
                   help="run nothing: print the table and redraw the chart (OUT/pysph_plate.png) of this JSON")
    args = p.parse_args(argv)
    if args.chart_only:
        doc = json.loads(args.chart_only.read_text())
        args.out.mkdir(parents=True, exist_ok=True)
        print(markdown(doc["rows"]))
        chart(doc["rows"], doc["reference"], args.out / "pysph_plate.png")
        print(f"\nwrote {args.out / 'pysph_plate.png'}")
        return 0
    if args.periods <= 1.0:
        p.error("--periods must exceed 1 (two zero crossings of the tip)")
    # absolute: warpsph runs in --warpsph-root
    args.out, args.warpsph_root = args.out.resolve(), args.warpsph_root.resolve()
    args.out.mkdir(parents=True, exist_ok=True)
    json_path = args.json or args.out / "pysph_plate.json"
    os.environ["OMP_NUM_THREADS"] = "1"

    version, why = pysph_version(args.pysph_python)
    if why:
        print(f"PySPH rows skipped: {why}", file=sys.stderr)
    print("FEM reference (plane strain) ...", flush=True)
    ref = fem_reference()
    if "error" in ref:
        print(ref["error"], file=sys.stderr)
        return 2
    T = ref["period_s"]
    t_end = round(args.periods * T, 4)
    print(f"  T_FEM = {T * 1e3:.4f} ms (plane stress {ref['plane_stress_period_s'] * 1e3:.4f} ms, thin plate "
          f"{ref['thin_plate_period_s'] * 1e3:.4f} ms); runs to t = {t_end:g} s", flush=True)

    plan = []
    if version:
        plan += [("pysph", r, None, None, args.vf) for r in args.pysph_resolutions]
    plan += [("warpsph", r, s, "accurate", args.vf) for s in args.schemes for r in args.warpsph_resolutions]
    plan += [("warpsph", r, "delta", "paper", args.vf) for r in args.paper_resolutions]
    if args.shipped_vf_resolution:
        if version:
            plan.append(("pysph", args.shipped_vf_resolution, None, None, PYSPH_VF))
        plan.append(("warpsph", args.shipped_vf_resolution, "delta", "accurate", PYSPH_VF))

    if version:  # compile PySPH's equations (cached in ~/.pysph) outside the timed runs
        run_pysph(args.pysph_python, min(args.pysph_resolutions or [4]), 2e-3, args.vf, args.out, args.timeout)

    rows = []
    for code, res, scheme, formulation, vf in plan:
        print(f"{code} H/dx = {res} {scheme or ''} {formulation or ''} V_f = {vf:g} ...", flush=True)
        if code == "pysph":
            r = run_pysph(args.pysph_python, res, t_end, vf, args.out, args.timeout)
            r["fem_period_particle_extent_s"] = pysph_particle_extent_period(res)
        else:
            r = run_warpsph(args.warpsph_root, res, scheme, formulation, t_end, vf, args.out, args.timeout)
        r["period_error_fem"] = None if r.get("period_s") is None else r["period_s"] / T - 1.0
        rows.append(r)
        print(f"  wall {r['wall_s']:.1f} s, period "
              f"{fmt(None if r.get('period_s') is None else r['period_s'] * 1e3, '.3f')} ms, error "
              f"{fmt(None if r['period_error_fem'] is None else r['period_error_fem'] * 100, '+.2f')} %"
              + (f"  FAILED: {r['error'][-300:]}" if r.get("error") else ""), flush=True)
        doc = {"what": "PySPH's oscillating plate beside warpsph: first-mode period error vs the plane-strain FEM "
                       "period, and wall time, one CPU thread",
               "command": "python -m benchmarks.pysph_plate " + " ".join(argv),
               "machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "threads": 1,
                           "python": platform.python_version()},
               "date": time.strftime("%Y-%m-%d"), "pysph_version": version, "pysph_missing": why,
               "warpsph_commit": commit_of(args.warpsph_root, args.warpsph_commit),
               "warpsph_root": str(args.warpsph_root), "reference": ref, "t_end_s": t_end,
               "periods": args.periods, "rows": rows}
        json_path.write_text(json.dumps(doc, indent=2) + "\n")  # rewritten after every row
    print()
    print(markdown(rows))
    png = args.out / "pysph_plate.png"
    chart(rows, ref, png)
    print(f"\nwrote {json_path}" + (f" and {png}" if rows else " (no rows: no chart)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
