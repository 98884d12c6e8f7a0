#!/usr/bin/env python3
"""Free-free beam (no clamp) in its first mode: separates the bulk/free-surface discretisation
error of the bending period from the clamp's.

    python -m validation.beam.freefree --resolution 10 --h-over-dx 1.5 --scheme delta [--device cpu]
        [--gradient quadratic --momentum consistent --cfl 0.2]

Reference: Euler-Bernoulli free-free first mode, kL = 4.730, omega = k^2 sqrt(E' I / (rho H)),
plane strain E' = E / (1 - nu^2); steel beam L = 0.5 m, H = 0.04 m as in cases/beam.toml.
"""

import argparse

import numpy as np
import warp as wp

from benchmarks.common import at_least, device_arg, positive
from warpsph.schema import CaseError
from warpsph.sim.model import FREE, Material, Model, State
from warpsph.analysis.report import zero_crossings
from warpsph.schemes import get_scheme
from warpsph.solver import Solver


def main():
    p = argparse.ArgumentParser(prog="python -m validation.beam.freefree", description=__doc__.splitlines()[0])
    p.add_argument("--resolution", type=at_least(int, 2, "H/dx"), default=6)
    p.add_argument("--h-over-dx", type=positive(), default=1.5)
    p.add_argument("--scheme", default="delta")
    p.add_argument("--muscl", default="none")
    p.add_argument("--gradient", default="linear", help="linear | quadratic")
    p.add_argument("--momentum", default="paper", help="paper | consistent")
    p.add_argument("--device", type=device_arg, default="cpu")
    p.add_argument("--cfl", type=positive(), default=0.3)
    a = p.parse_args()
    try:
        scheme = get_scheme(a.scheme, a.muscl, a.gradient, a.momentum)
    except (CaseError, ValueError) as exc:
        p.error("; ".join(exc.problems) if isinstance(exc, CaseError) else str(exc))
    wp.config.quiet = True
    steel = Material("steel", 7800.0, 200e9, 0.3)
    L, H = 0.5, 0.04
    dx = H / a.resolution
    X, Y = np.meshgrid((np.arange(int(round(L / dx))) + 0.5) * dx, -H / 2 + (np.arange(a.resolution) + 0.5) * dx, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], 1)
    n = len(x)
    model = Model(x0=x, mass=np.full(n, steel.density * dx * dx), material=np.zeros(n, np.int32),
                  kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)), materials=[steel], dx=dx,
                  h=a.h_over_dx * dx, device=a.device)
    k, s = 4.730 / L, 0.9825
    mode = lambda z: np.cosh(k * z) + np.cos(k * z) - s * (np.sinh(k * z) + np.sin(k * z))  # noqa: E731
    v = np.zeros_like(x)
    v[:, 1] = 0.3 * mode(x[:, 0]) / mode(L)
    st, other = model.state(v=v), State(model.n_total, model.device)
    other.assign(st)
    solver = Solver(model, scheme, cfl=a.cfl)
    dt = solver.stable_dt(st)
    solver.set_dt(dt)
    T = 2 * np.pi / (k * k * np.sqrt(steel.plane_strain_modulus * H**3 / 12 / (steel.density * H)))
    tip = np.flatnonzero(x[:, 0] > L - dx)
    chunk = 2 * int(1e-5 / dt / 2) + 2
    ts, ws, t = [0.0], [0.0], 0.0
    while t < 1.3 * T:
        solver.advance(st, other, chunk)
        t += chunk * dt
        ts.append(t)
        ws.append(float(st.u.numpy()[tip, 1].mean()))
    cr = zero_crossings(np.array(ts), np.array(ws))
    Tm = 2 * (cr[-1] - cr[0]) / (len(cr) - 1) if len(cr) > 1 else float("nan")
    print(f"free-free H/dx {a.resolution} h/dx {a.h_over_dx} {solver.scheme.label} on {a.device}: "
          f"T_theory {T * 1e3:.4f} ms, T {Tm * 1e3:.4f} ms, error {100 * (Tm / T - 1):+.2f} %")


if __name__ == "__main__":
    main()
