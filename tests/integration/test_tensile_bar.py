"""The clumping measure (`warpsph.analysis.clumping`) on lattices whose answer is known, then on the tensile bar
(`validation.rings.tensile_bar`: 40 x 10 free particles of the rings' rubber between grips of 6 columns, stretched
or squeezed homogeneously at 100 /s, the paper's formulation, CPU), where plain SPH is known to clump in tension.

Measured (CPU, 2026-12-22; samples every 50 steps; strain = the grips' nominal strain): plain SPH in tension pairs
its columns from 1.6 % and is flagged (5th percentile of the ratio below 0.5) at every sample from 1.9 % on; in
compression it stays on the affine lattice to 6 % (p5 >= 0.997). The stabilised schemes delay the tensile failure
to 4.6 to 5.6 % and do not prevent it: delta and riemann_p+pu clump (flagged from 4.6 % and 4.9 %),
riemann_sigma+test1 fractures next to the grips with its pairs above half the spacing, which the measure does not
flag. ``python -m validation.rings.tensile_bar`` gives the whole table, the accurate formulation included
(validation/rings/README.md).
"""

import functools

import numpy as np
import pytest

from helpers import lattice
from validation.rings.tensile_bar import run_bar
from warpsph.analysis.clumping import clumping

pytestmark = pytest.mark.slow  # the bar runs take about 20 s on a 2-core CPU (more on a cold kernel cache)

DX = 1e-3
ROTATION = np.array([[np.cos(0.4), -np.sin(0.4)], [np.sin(0.4), np.cos(0.4)]])
AFFINE = {"stretch": np.diag([1.06, 0.96]), "half_compression": np.diag([0.5, 1.25]),
          "shear_rotation": ROTATION @ np.array([[1.2, 0.3], [0.1, 0.7]])}


@functools.cache
def bar(scheme, muscl, load, final_strain, artificial_stress=0.0):
    return run_bar(scheme, muscl, "paper", load, "cpu", strain_rate=100.0, final_strain=final_strain, every=50,
                   grip=6, artificial_stress=artificial_stress)


def samples(run, lo=0.0, hi=1.0):
    """The samples of ``run`` with nominal strain in [lo, hi] (a blown-up run has none after its last finite one)."""
    got = [s for s in run["samples"] if lo <= s["strain"] <= hi and "p5" in s]
    assert got, (lo, hi, run["samples"])
    return got


@pytest.mark.parametrize("name", AFFINE)
def test_affine_deformation_with_noise_is_not_clumping(name):
    """Any homogeneous deformation, here with a random jiggle of 0.03 dx per component on top: the ratios stay near 1
    (measured: median 0.95 to 0.98, p5 0.85 to 0.92), and the non-affine residual reads the jiggle (0.05 dx); without
    the jiggle they are 1 to round-off. The uncorrected measure (nearest distance over the initial one) reads the
    compression to half the spacing as clumping, and would fail this test."""
    x0 = lattice(40, 10, DX)
    F = AFFINE[name]
    exact = clumping(x0 @ F.T + [3 * DX, -DX], x0, DX)
    np.testing.assert_allclose(exact.ratio, 1.0, atol=1e-9)
    assert not exact.flagged and exact.fraction == 0.0
    x = x0 @ F.T + 0.03 * DX * np.random.default_rng(1).standard_normal(x0.shape)
    c = clumping(x, x0, DX)
    assert not c.flagged and c.fraction == 0.0, c.summary()
    assert c.p5 > 0.8 and c.median > 0.93, c.summary()
    assert 0.03 < c.nonaffine_median < 0.08, c.summary()
    if name == "half_compression":
        assert clumping(x, x0, DX, affine=False).flagged  # why the affine correction is there


def test_pairs_on_a_stretched_lattice_are_clumping():
    """Columns pulled together in pairs (+-0.35 dx) on top of the stretch x 1.06, y 0.96: every particle's nearest
    neighbour is its partner at 1.06 - 0.7 = 0.36 dx, against the affine nearest distance 0.96 dx (the row
    neighbour): r = 0.375 exactly where the particle has its whole neighbourhood (the pattern is even, so the fit
    returns the stretch); at the edges, whose one-sided fit takes part of the pattern for strain, r = 0.37 to 0.47.
    Half that pull (+-0.175 dx, r = 0.74) is not flagged."""
    x0 = lattice(40, 10, DX)
    column, row = (np.round(x0 / DX - 0.5).astype(int)).T
    inner = (column >= 2) & (column <= 37) & (row >= 2) & (row <= 7)  # a whole neighbourhood within 2 dx
    for pull, want, flagged in ((0.35, 0.36 / 0.96, True), (0.175, 0.71 / 0.96, False)):
        x = x0 @ AFFINE["stretch"].T
        x[:, 0] += np.where(column % 2 == 0, pull, -pull) * DX
        c = clumping(x, x0, DX)
        np.testing.assert_allclose(c.ratio[inner], want, rtol=1e-6)
        np.testing.assert_allclose(c.F[inner], np.broadcast_to(AFFINE["stretch"], (inner.sum(), 2, 2)), atol=1e-9)
        assert c.flagged is flagged and c.fraction == (1.0 if flagged else 0.0), c.summary()


def test_plain_sph_clumps_in_tension():
    """Plain central SPH (unstabilised), bar in tension: on the affine lattice to 1.4 % nominal strain, then its
    columns pair up in the bulk and it is flagged at every sample from 1.9 % on (measured: p5 0.08 to 0.45, 0.11 to
    0.35 from 2.5 %; 35 % of the free particles below half their affine nearest distance at 3.5 %; max |v| 8 times
    the affine motion's). The same run with riemann_sigma+test1 stays at p5 = 1.00."""
    run = bar("plain", "none", "tension", 0.035)
    assert not run["blew_up"]
    for s in samples(run, 0.0, 0.014):
        assert not s["flagged"] and s["p5"] > 0.98, s
    for s in samples(run, 0.025):
        assert s["flagged"] and s["p5"] < 0.45, s
    assert run["final"]["fraction"] > 0.2, run["final"]
    assert run["max_v_growth"] > 3.0, run["max_v_growth"]


def test_plain_sph_stays_affine_in_compression():
    """Plain SPH, the same bar in compression to 6 %: never flagged, no particle below 0.5, and the ratios stay on
    the affine lattice (measured: p5 >= 0.997, non-affine residual <= 0.004 dx), although the bar's nearest
    distances shrink by 6 % (the uncorrected measure, nearest distance over dx, would fail the bounds)."""
    run = bar("plain", "none", "compression", 0.06)
    assert not run["blew_up"] and run["final_strain"] > 0.059
    for s in samples(run):
        assert not s["flagged"] and s["fraction"] == 0.0, s
        assert s["p5"] > 0.98 and s["median"] > 0.995 and s["nonaffine_median"] < 0.01, s
    assert run["final"]["Fxx_minus_1"] < -0.058  # the free particles carry the grips' strain
    assert run["max_v_growth"] < 0.9  # 0.78: no motion beyond the affine one


@pytest.mark.parametrize("scheme,muscl", [("delta", "none"), ("riemann_p", "pu"), ("riemann_sigma", "test1")])
def test_stabilised_schemes_delay_the_tensile_failure_but_do_not_prevent_it(scheme, muscl):
    """The paper's schemes in tension: on the affine lattice (p5 > 0.95; measured 1.00) at every sample to 3.5 %,
    where plain SPH has long clumped, and failed by 6 %, the bar letting go of its strain next to the grips (median
    F_xx - 1 of the free particles from 4 to 5 % down to 1.9 %, 1.0 % and -2.8 %). delta and riemann_p+pu clump:
    flagged from 4.6 % and 4.9 % (p5 0.27 and 0.31 at 6 %). riemann_sigma+test1 fractures instead: at 5.3 to 5.6 %
    gaps open between columns next to the grips, its pairs stay above half the spacing (p5 falls to 0.59, nothing
    below 0.5) and the measure, being one of clumping, does not flag it (a crack leaves each particle's nearest
    neighbour, along the crack face, where the affine fit puts it). Neither the delta term nor the Riemann solvers'
    dissipation removes the tensile instability; they raise the strain it takes from 1.9 % to 4.6 to 5.6 %."""
    run = bar(scheme, muscl, "tension", 0.06)
    assert not run["blew_up"] and run["final_strain"] > 0.059
    for s in samples(run, 0.0, 0.035):
        assert not s["flagged"] and s["p5"] > 0.95, s
    late = samples(run, 0.045)
    assert min(s["p5"] for s in late) < 0.8, late  # departed from the affine lattice
    assert run["final"]["Fxx_minus_1"] < 0.03 and run["max_v_growth"] > 4.0, run["final"]
    clumps = scheme != "riemann_sigma"
    assert run["final"]["flagged"] is clumps, run["final"]
    assert any(s["flagged"] for s in late) is clumps, [s["p5"] for s in late]


@pytest.mark.parametrize("scheme,muscl", [("plain", "none"), ("delta", "none"), ("riemann_p", "pu")])
def test_the_artificial_stress_keeps_the_bar_from_clumping(scheme, muscl):
    """Gray, Monaghan & Swift's artificial stress (epsilon 0.3, n = 4; `solver.artificial_stress`): no sample of the
    bar is flagged to 8 % stretch, for plain SPH (flagged from 1.9 % without it) and the two schemes that clump
    from 4.6 and 4.9 %. Measured with the accurate formulation it delays the onset (delta 3.7 -> 6.7 %, riemann_p+pu
    4.4 -> 7.4 %) without preventing it (`python -m validation.rings.tensile_bar --artificial-stress 0.3`)."""
    run = bar(scheme, muscl, "tension", 0.08, 0.3)
    assert not run["blew_up"] and run["onset_strain"] is None, run["onset_strain"]
    assert samples(run, 0.07)  # it reached 7 % and more
