"""An example hooks file (docs/user-guide.md, 'Hooks'): the first-mode initial velocity
U_y = xi c f(x) / f(L) of the beam, written as a hook.

cases/beam.toml does not use it: it names the built-in ``initial.velocity = "first_mode"``, which
computes the same floats (tests/unit/test_hooks.py checks it bit for bit). To use this file instead,
put it beside the case and set ``case.hooks = "beam_hooks.py"`` and
``initial.velocity = "first_mode_velocity"``. A hooks file is code: warpsph imports and runs it.
"""

import numpy as np


def mode_shape(x, k, L):
    kL = k * L
    return (np.cos(kL) + np.cosh(kL)) * (np.cosh(k * x) - np.cos(k * x)) + (np.sin(kL) - np.sinh(kL)) * (
        np.sinh(k * x) - np.sin(k * x)
    )


def first_mode_velocity(x, case):
    """x: (n, 2) positions [m]; returns (n, 2) velocities [m/s]. c = sqrt(E / rho)."""
    c = np.sqrt(case["material.youngs_modulus"] / case["material.density"])
    L, k = case["geometry.length"], case["initial.k"]
    v = np.zeros_like(x)
    v[:, 1] = case["initial.xi"] * c * mode_shape(x[:, 0], k, L) / mode_shape(L, k, L)
    return v
