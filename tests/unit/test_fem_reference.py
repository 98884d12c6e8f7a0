"""The 2D finite-element cantilever reference (warpsph.references.fem) against the Euler-Bernoulli
limit, thin-plate theory and its own mesh convergence."""

import math
from pathlib import Path

import pytest

pytest.importorskip("skfem")

from warpsph.references.fem import cantilever_convergence, cantilever_period, richardson  # noqa: E402

#: first root of cos(b) cosh(b) = -1, the clamped-free Euler-Bernoulli beam
BETA1_L = 1.8751040687119611
STEEL = dict(density=7800.0, youngs_modulus=200e9, poisson_ratio=0.3)


def euler_bernoulli_period(length, thickness, density, youngs_modulus, poisson_ratio, plane="strain"):
    """omega = (beta L / L)^2 sqrt(E' I / (rho A)), I = H^3 / 12, A = H per unit width;
    E' = E / (1 - nu^2) in plane strain, E in plane stress."""
    modulus = youngs_modulus / (1 - poisson_ratio**2) if plane == "strain" else youngs_modulus
    omega = (BETA1_L / length) ** 2 * math.sqrt(modulus * thickness**2 / (12 * density))
    return 2 * math.pi / omega


@pytest.fixture(scope="module")
def seed_convergence():
    # the steel beam of cases/beam.toml, L/H = 12.5, on 2, 4 and 8 Q2 elements through the thickness
    return cantilever_convergence(0.5, 0.04, **STEEL, refine=(2, 4, 8))


@pytest.mark.parametrize("plane", ["strain", "stress"])
def test_slender_limit_is_euler_bernoulli(plane):
    # L/H = 50: shear, rotary inertia and the clamp's restraint of the root section together put the
    # converged plane-strain period 0.009 % below Euler-Bernoulli; 4 elements through the thickness
    # take off another 0.009 % (-0.017 % in all; plane stress +0.006 %). The bound 0.05 % is well
    # inside the 0.3 % asked of the slender limit and tells plane strain from plane stress
    # (sqrt(1 - nu^2) = 0.954 apart).
    L, H = 0.5, 0.01
    T = cantilever_period(L, H, **STEEL, plane=plane, refine=4)
    T_eb = euler_bernoulli_period(L, H, **STEEL, plane=plane)
    assert abs(T / T_eb - 1) < 5e-4, (plane, T, T_eb)


def test_seed_beam_is_longer_than_thin_plate_by_a_few_tenths(seed_convergence):
    # the converged excess over thin-plate theory is 0.370 % (validation/beam/fem_reference.py, Q2 up
    # to 32 elements through the thickness); Timoshenko (kappa = 5/6) would give 0.547 %, the fully
    # clamped root section stiffens the 2D beam. Bound: 0.3 % to 0.45 %.
    T_thin = euler_bernoulli_period(0.5, 0.04, **STEEL)
    excess = seed_convergence.extrapolated / T_thin - 1
    assert 3e-3 < excess < 4.5e-3, excess


def test_mesh_convergence(seed_convergence):
    T = seed_convergence.periods
    # conforming elements with consistent mass bound omega^2 from above on nested meshes: the period
    # grows with every refinement
    assert all(b > a for a, b in zip(T, T[1:])), T
    # the last two meshes agree within 0.05 %, and the extrapolation moves the finest by less again
    assert abs(T[-1] / T[-2] - 1) < 5e-4, T
    assert abs(seed_convergence.extrapolated / T[-1] - 1) < abs(T[-1] / T[-2] - 1)
    # the clamped/free corners hold the order below the smooth h^4 of Q2 eigenvalues
    assert 1.0 < seed_convergence.observed_order < 2.5, seed_convergence.observed_order


def test_triangles_agree_with_quadrilaterals(seed_convergence):
    # an independent discretization (P2 triangles, two per square) of the same continuum: the two
    # extrapolated periods agree within 0.01 % (3.8e-5 apart on these meshes)
    tri = cantilever_convergence(0.5, 0.04, **STEEL, refine=(2, 4, 8), element="tri")
    assert abs(tri.extrapolated / seed_convergence.extrapolated - 1) < 1e-4, (tri.extrapolated,
                                                                              seed_convergence.extrapolated)


def test_richardson_recovers_a_power_law():
    # T_h = T + C h^p on h, h/2, h/4 gives back T and p exactly
    T, C, p = 7.3, -0.02, 1.4
    seq = [T + C * h**p for h in (1.0, 0.5, 0.25)]
    value, order = richardson(seq)
    assert value == pytest.approx(T, rel=1e-12)
    assert order == pytest.approx(p, rel=1e-10)


def test_the_beam_report_states_the_error_against_the_fem_period():
    """`warpsph report` gives the period error against the converged FEM period of the case's own cantilever
    (geometry and material from the run's case), besides the thin-plate one."""
    import warpsph
    from warpsph.analysis.report import _fem_error

    case = warpsph.load_case(Path(__file__).resolve().parents[2] / "cases" / "beam.toml",
                             {"material.youngs_modulus": 100e9, "geometry.length": 0.4})
    m = {"period_s": 9.0e-3, "not_measured": {}}
    _fem_error(m, case.data)
    T = cantilever_period(0.4, 0.04, 7800.0, 100e9, 0.3)
    assert m["fem_period_s"] == pytest.approx(T, rel=1e-12)
    assert m["period_error_fem"] == pytest.approx(9.0e-3 / T - 1.0, rel=1e-12)
    m = {"period_s": None, "not_measured": {"period_error": "too short"}}
    _fem_error(m, case.data)
    assert m.get("period_error_fem") is None and m["not_measured"]["period_error_fem"] == "too short"
