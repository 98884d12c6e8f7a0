"""Numerical stress relaxation of a statically bent strip, per scheme (docs/PHYSICS.md).

A free strip (length 48 dx, H/dx particles thick) at rest carries pure bending,
sigma_xx = a (y - H/2), sigma_yy = sigma_xy = 0, sigma_zz = nu sigma_xx (plane strain): an
exact static equilibrium, so the exact stress rate is zero everywhere. One evaluation of the
rates gives each scheme's numerical stress rate. Printed per particle row of the middle
columns: the relaxation rate lambda = -(d sigma_xx/dt) / sigma_xx [1/s], the same for the
pressure, and for the section the moment relaxation rate -(dM/dt)/M with M = sum sigma_xx y.
Compare with c_l/H and with the beam's angular frequency 2 pi / 7.29 ms = 862 1/s.

    python -m validation.beam.bending_relaxation [--resolution 6] [--variants riemann_p riemann_sigma ...]
    python -m validation.beam.bending_relaxation --shear     # tip-load stress (quadratic sigma_xx, sigma_xy) at rest
    python -m validation.beam.bending_relaxation --rate      # unstressed strip, bending velocity field: stress-rate ratio

Variants are labels scheme[+muscl][:gradient,momentum], e.g. riemann_sigma+test1:quadratic,consistent.
What the numbers mean: docs/PHYSICS.md (the statically bent strip); current numbers: docs/results.md.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import warp as wp

from warpsph.sim.model import FREE, Material, Model
from warpsph.schemes import get_scheme
from warpsph.solver import Solver

STEEL = Material("steel", 7800.0, 200e9, 0.3)
VARIANTS = ("delta", "riemann_p", "riemann_p+pu", "riemann_sigma", "riemann_sigma+test1", "riemann_sigma+test2")


def parse(label: str):
    base, _, opts = label.partition(":")
    name, _, muscl = base.partition("+")
    gradient, momentum = (opts.split(",") + ["linear", "paper"])[:2] if opts else ("linear", "paper")
    return name, muscl or "none", gradient, momentum


def _strip(resolution, thickness, nx, device):
    dx = thickness / resolution
    X, Y = np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(resolution) + 0.5) * dx, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], axis=1)
    n = len(x)
    model = Model(x0=x, mass=np.full(n, STEEL.density * dx * dx), material=np.zeros(n, np.int32),
                  kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)), materials=[STEEL], dx=dx,
                  h=1.5 * dx, device=device)
    return dx, x, n, model


def _set(state, name, values, n, total):
    a = np.zeros((total,) + values.shape[1:], np.float32)
    a[:n] = values
    getattr(state, name).assign(a)


def relaxation(label: str, resolution: int = 6, thickness: float = 0.04, surface_stress: float = 10e6,
               device: str = "cpu", nx: int = 48, shear: bool = False) -> dict:
    """``shear``: the stress of a cantilever under a tip load instead of pure bending,
    sigma_xx = a (x + l) eta, sigma_xy = a (H^2/4 - eta^2)/2 (still an equilibrium; sigma_xx and
    sigma_xy are quadratic fields, which a linear fit of the stress slopes misreads at the
    free faces). The returned ``max_rate`` is max |d sigma/dt| over the middle columns in
    units of (c_l/H) max |sigma|."""
    name, muscl, gradient, momentum = parse(label)
    dx, x, n, model = _strip(resolution, thickness, nx, device)
    props = model.materials.numpy()[0]
    c0, cl = float(props["c0"]), float(props["cl"])
    nu = STEEL.poisson_ratio
    eta = x[:, 1] - thickness / 2
    sxx = surface_stress * eta / (thickness / 2)
    sxy = np.zeros(n)
    if shear:
        lever = x[:, 0] / (nx * dx) + 1.0  # 1 .. 2: sigma_xx keeps its sign along the strip
        sxx = sxx * lever
        sxy = surface_stress / (nx * dx) * (thickness**2 / 4 - eta**2) / thickness
    szz = nu * sxx
    p = -(sxx + szz) / 3.0
    S = np.zeros((n, 2, 2))
    S[:, 0, 0] = sxx + p
    S[:, 1, 1] = p
    S[:, 0, 1] = S[:, 1, 0] = sxy
    rho = STEEL.density + p / c0**2
    scheme = get_scheme(name, muscl, gradient, momentum)
    state = model.state(rho=rho)
    _set(state, "e", rho / STEEL.density - 1.0, n, model.n_total)
    _set(state, "p", p, n, model.n_total)
    _set(state, "S", S, n, model.n_total)
    solver = Solver(model, scheme)
    solver.evaluate(state)
    wp.synchronize_device(model.device)
    r = solver.rates
    dS = r.dS.numpy()[:n].astype(np.float64)
    dp = r.dp.numpy()[:n] if scheme.stress_pressure else c0**2 * r.drho.numpy()[:n]
    dsxx = dS[:, 0, 0] - dp
    acc = r.dv.numpy()[:n]
    col = np.floor(x[:, 0] / dx).astype(int)
    row = np.floor(x[:, 1] / dx).astype(int)
    mid = (col >= nx // 3) & (col < nx - nx // 3)
    rows = []
    for k in range(resolution):
        sel = mid & (row == k)
        rows.append({"row": k, "y_over_H": float((k + 0.5) / resolution),
                     "lambda_sxx": float(-(dsxx[sel] / sxx[sel]).mean()),
                     "lambda_p": float(-(dp[sel] / p[sel]).mean())})
    M = np.array([np.sum(sxx[mid & (col == c)] * eta[mid & (col == c)]) for c in np.unique(col[mid])])
    dM = np.array([np.sum(dsxx[mid & (col == c)] * eta[mid & (col == c)]) for c in np.unique(col[mid])])
    scale = cl / thickness * np.abs(sxx[mid]).max()
    rate = np.abs(np.stack([dsxx, dS[:, 0, 1], dS[:, 1, 1] - dp], axis=1)[mid]).max()
    return {"variant": scheme.label, "resolution": resolution, "c_l_over_H": cl / thickness,
            "max_rate": float(rate / scale),
            "lambda_moment": float(-(dM / M).mean()), "rows": rows,
            "max_acc_over_g": float(np.abs(acc[mid]).max() / 9.81)}


def bending_rate(label: str, resolution: int = 6, thickness: float = 0.04, device: str = "cpu", nx: int = 48,
                 kappa_rate: float = 1.0) -> dict:
    """Stress rate of an unstressed strip given the bending velocity field v_x = -k x eta,
    v_y = k x^2 / 2 (x from the strip's middle, eta from its mid-plane): exact strain rate
    eps_xx = -k eta, eps_yy = eps_xy = 0, so d sigma_xx/dt = -(lambda + 2G) k eta. Returns the
    ratio of the numerical to the exact stress rate per row (middle columns) and of the
    bending-moment rate sum sigma_xx' eta (the section's effective stiffness ratio)."""
    name, muscl, gradient, momentum = parse(label)
    dx, x, n, model = _strip(resolution, thickness, nx, device)
    xt = x[:, 0] - nx * dx / 2
    eta = x[:, 1] - thickness / 2
    k = kappa_rate
    v = np.stack([-k * xt * eta, 0.5 * k * xt * xt], axis=1)
    scheme = get_scheme(name, muscl, gradient, momentum)
    state = model.state(v=v)
    solver = Solver(model, scheme)
    solver.evaluate(state)
    wp.synchronize_device(model.device)
    lam, G = STEEL.lame
    c0 = float(model.materials.numpy()[0]["c0"])
    r = solver.rates
    dS = r.dS.numpy()[:n].astype(np.float64)
    dp = r.dp.numpy()[:n] if scheme.stress_pressure else c0**2 * r.drho.numpy()[:n]
    dsxx = dS[:, 0, 0] - dp
    exact = -(lam + 2 * G) * k * eta
    col = np.floor(x[:, 0] / dx).astype(int)
    row = np.floor(x[:, 1] / dx).astype(int)
    mid = (col >= nx // 3) & (col < nx - nx // 3)
    rows = [{"row": j, "y_over_H": float((j + 0.5) / resolution),
             "ratio": float((dsxx[mid & (row == j)] / exact[mid & (row == j)]).mean())} for j in range(resolution)]
    return {"variant": scheme.label, "resolution": resolution,
            "moment_rate_ratio": float(np.sum(dsxx[mid] * eta[mid]) / np.sum(exact[mid] * eta[mid])), "rows": rows}


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m validation.beam.bending_relaxation",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=6)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", action="store_true")
    what = ap.add_mutually_exclusive_group()
    what.add_argument("--rate", action="store_true", help="stress rate of a bending velocity field instead")
    what.add_argument("--shear", action="store_true", help="cantilever tip-load stress (bending + shear) instead")
    a = ap.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    for v in a.variants:
        if a.rate:
            res = bending_rate(v, a.resolution, device=a.device)
            print(json.dumps(res) if a.json else f"{res['variant']:<42} H/dx={a.resolution}  moment-rate ratio "
                  f"{res['moment_rate_ratio']:.4f}  rows " + " ".join(f"{rw['ratio']:.3f}" for rw in res["rows"]))
            continue
        res = relaxation(v, a.resolution, device=a.device, shear=a.shear)
        if a.json:
            print(json.dumps(res))
            continue
        print(f"{res['variant']:<34} H/dx={a.resolution}  moment relaxation rate {res['lambda_moment']:10.4g} 1/s"
              f"  (c_l/H = {res['c_l_over_H']:.4g} 1/s; beam omega = 862 1/s); max rate {res['max_rate']:.3g} c_l/H")
        for rw in res["rows"]:
            print(f"    row {rw['row']}  y/H={rw['y_over_H']:.3f}  -dsxx/sxx = {rw['lambda_sxx']:10.4g}  -dp/p = {rw['lambda_p']:10.4g}")


if __name__ == "__main__":
    main()
