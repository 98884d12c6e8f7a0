"""Tensile clumping against the local affine deformation: a measure that tells the SPH tensile instability
(particles pairing up and clustering where the material is in tension) from the smooth stretch of the body
and from ordinary disorder.

Definition, per particle i (positions in metres, every ratio dimensionless):

1. The initial neighbours N_i: the particles j with |X_j - X_i| <= ``fit_radius`` dx in the initial
   positions X = ``x0``.
2. The local deformation gradient F_i, fitted by least squares over N_i (no weights):
   x_j - x_i ~ F_i (X_j - X_i), i.e. F_i = (sum_j dx_ij dX_ij^T) (sum_j dX_ij dX_ij^T)^-1, with dX_ij =
   X_j - X_i and dx_ij = x_j - x_i now.
3. The nearest distance the smooth deformation predicts: e_i = min over N_i of |F_i dX_ij| [m].
4. The nearest distance now: d_i = min over all other particles k (not just N_i, and not just the masked
   ones) of |x_k - x_i| [m].
5. The ratio r_i = d_i / e_i.

Why it separates clumping from the stretch: a homogeneous deformation x = F X + c (any F, stretch,
compression, shear, rotation) maps the initial neighbourhood onto the affine image the fit recovers exactly,
so d_i = e_i and r_i = 1 for every particle, whatever the strain. The plain nearest distance over dx
(`warpsph.analysis.stability.clumping`) cannot tell a uniform compression to half the spacing (0.5) from two particles
collapsing onto each other; r can. The tensile instability is not affine: it moves neighbouring particles in
opposite senses (pairs and clusters), which the least-squares fit over the dozen or so neighbours within 2 dx
averages out, so F_i stays the mean stretch while d_i falls: r_i well below 1 (0.5 = the pair at half the
spacing the material's own deformation gives it). Disorder without clumping (float noise, the free-edge
errors of SPH, a particle jiggle of a few per cent of dx) scatters r around 1 with a spread of the order of
the jiggle over the local spacing; being a minimum over several neighbours, r sits somewhat below 1 (measured on
a 40 x 10 lattice with a random jiggle of s dx per component: s = 0.03 gives median 0.97, 5th percentile 0.91;
s = 0.1 gives 0.87 and 0.72), far from 0.5. The size of the disorder is reported beside r as the non-affine
residual (the r.m.s. of dx_ij - F_i dX_ij over N_i, over dx; Falk and Langer's D^2_min, unweighted; 0.05 and 0.17
at those jiggles): a disordered, unclumped body has a large residual and ratios near 1, a clumped one ratios
near 0.5 or below.

Limits. r is geometric: it flags collapsed pairs whatever collapsed them (a compressive instability that
drives pairs together reads as clumping too; telling tension apart takes the stress, as
`warpsph.analysis.stability.clumping` counts the close pairs in tension). Disorder of about a fifth of the
local spacing or more brings random pairs below 0.5 (on a lattice compressed to half its spacing in x, a
jiggle of 0.1 dx gives p5 = 0.48). Pairing that saturates above half the spacing (ratios 0.55 to 0.8 over the
bulk) shows in the median and p5 well before it is flagged. A fracture is not clumping: where a gap opens
between two columns the particles of its faces keep their nearest neighbour along the face and r stays near 1
(the fitted F_i of the face particles carries the opening instead).

Summary: ``fraction`` of the considered particles with r < ``threshold`` (0.5), the 5th percentile ``p5`` and
the median of r, the median non-affine residual; ``flagged`` when p5 < threshold, i.e. more than 5 % of
the considered particles have come to less than half the nearest distance of the smooth deformation. A
particle whose position (now or initially) is not finite, or whose neighbourhood gives no fit (fewer than two
non-collinear initial neighbours), has r = NaN and is counted apart (``non_finite``), not in the statistics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: r below this is a collapsed pair (half the nearest distance of the affine deformation)
CLUMP_RATIO = 0.5
#: the share of the considered particles that must be collapsed for `Clumping.flagged` (the p5 < 0.5 test)
FLAG_SHARE = 0.05
#: the initial neighbourhood of the fit, in units of dx
FIT_RADIUS = 2.0


@dataclass
class Clumping:
    """The measure of `clumping`. Arrays have one entry per particle of the input (NaN where not considered)."""

    ratio: np.ndarray  #: r_i = d_i / e_i [-] (module docstring); NaN outside the mask or without a fit
    nearest: np.ndarray  #: d_i, the nearest distance now [m]
    expected: np.ndarray  #: e_i, the nearest distance of the fitted affine deformation [m]
    nonaffine: np.ndarray  #: r.m.s. of x_ij - F_i X_ij over the initial neighbours, over dx [-]
    F: np.ndarray  #: (n, 2, 2) the fitted deformation gradients [-]
    threshold: float  #: r below this counts as collapsed
    considered: int  #: particles in the mask with a finite ratio
    non_finite: int  #: particles in the mask without one (non-finite position, or no fit)
    fraction: float  #: share of the considered particles with r < threshold
    p5: float  #: 5th percentile of r
    median: float  #: median of r
    nonaffine_median: float  #: median non-affine residual over dx
    raw_p5: float  #: 5th percentile of d_i / dx, the measure without the affine correction (for comparison)

    @property
    def flagged(self) -> bool:
        """Clumped: more than `FLAG_SHARE` of the considered particles below ``threshold`` (p5 < threshold)."""
        return bool(self.p5 < self.threshold)

    def summary(self) -> dict:
        """The scalars, JSON-ready."""
        return {"flagged": self.flagged, "fraction": self.fraction, "p5": self.p5, "median": self.median,
                "nonaffine_median": self.nonaffine_median, "raw_p5": self.raw_p5, "threshold": self.threshold,
                "considered": self.considered, "non_finite": self.non_finite}


def initial_neighbours(x0, dx: float, fit_radius: float = FIT_RADIUS):
    """Ordered pairs (i, j), i != j, with |x0_j - x0_i| <= fit_radius dx (a hair over, so that a lattice's
    neighbours at exactly 2 dx are in), from a k-d tree."""
    x0 = np.asarray(x0, float)
    pairs = cKDTree(x0).query_pairs(fit_radius * dx * (1.0 + 1e-9), output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    return np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])


def affine_fit(x, x0, I, J):
    """Per-particle least-squares deformation gradient over the pairs (I, J): (F (n, 2, 2), residual (n,) [m],
    fitted (n,) bool). ``residual`` is the r.m.s. of x_ij - F_i X_ij over the particle's pairs."""
    n = len(x0)
    dX, dx_ = x0[J] - x0[I], x[J] - x[I]
    A, B = np.zeros((n, 2, 2)), np.zeros((n, 2, 2))
    for a in range(2):  # sums over each particle's pairs, by bincount
        for b in range(2):
            A[:, a, b] = np.bincount(I, dX[:, a] * dX[:, b], n)
            B[:, a, b] = np.bincount(I, dx_[:, a] * dX[:, b], n)
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    scale = np.trace(A, axis1=1, axis2=2) ** 2
    fitted = np.isfinite(B).all(axis=(1, 2)) & (det > 1e-8 * scale) & (scale > 0)
    F = np.full((n, 2, 2), np.nan)
    F[fitted] = B[fitted] @ np.linalg.inv(A[fitted])
    miss = dx_ - np.einsum("kab,kb->ka", F[I], dX)
    count = np.bincount(I, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        residual = np.sqrt(np.bincount(I, (miss * miss).sum(axis=1), n) / count)
    return F, residual, fitted


def clumping(x, x0, dx: float, mask=None, threshold: float = CLUMP_RATIO, fit_radius: float = FIT_RADIUS,
             affine: bool = True) -> Clumping:
    """The clumping measure of the positions ``x`` (n, 2) [m] against the initial positions ``x0`` (n, 2) [m] of
    spacing ``dx`` [m] (module docstring); ``mask`` (n,) bool: the particles to report (default all; the nearest
    distance is still taken over every particle). ``affine=False`` divides d_i by the initial nearest distance
    instead of the affine one (F = identity): the uncorrected measure, for comparison and for the tests."""
    x, x0 = np.asarray(x, float), np.asarray(x0, float)
    n = len(x0)
    if x.shape != (n, 2) or x0.shape != (n, 2):
        raise ValueError(f"x and x0 must both be (n, 2); got {x.shape} and {x0.shape}")
    mask = np.ones(n, bool) if mask is None else np.asarray(mask, bool)
    I, J = initial_neighbours(x0, dx, fit_radius)
    finite = np.isfinite(x).all(axis=1) & np.isfinite(x0).all(axis=1)
    keep = finite[I] & finite[J]  # a pair with a lost particle takes no part in the fit
    I, J = I[keep], J[keep]
    F, residual, fitted = affine_fit(x, x0, I, J)
    if not affine:
        F = np.where(fitted[:, None, None], np.eye(2), np.nan)
    expected = np.full(n, np.inf)
    np.minimum.at(expected, I, np.linalg.norm(np.einsum("kab,kb->ka", F[I], x0[J] - x0[I]), axis=1))
    nearest = np.full(n, np.nan)
    idx = np.nonzero(finite)[0]
    if len(idx) > 1:
        d, _ = cKDTree(x[idx]).query(x[idx], k=2)
        nearest[idx] = d[:, 1]
    ok = mask & finite & fitted & np.isfinite(expected) & (expected > 0)
    ratio = np.full(n, np.nan)
    ratio[ok] = nearest[ok] / expected[ok]
    r = ratio[ok]
    nan = float("nan")
    return Clumping(
        ratio=ratio, nearest=nearest, expected=np.where(ok, expected, np.nan),
        nonaffine=np.where(ok, residual / dx, np.nan), F=F, threshold=float(threshold), considered=int(ok.sum()),
        non_finite=int((mask & ~ok).sum()), fraction=float(np.mean(r < threshold)) if r.size else nan,
        p5=float(np.percentile(r, 100 * FLAG_SHARE)) if r.size else nan, median=float(np.median(r)) if r.size else nan,
        nonaffine_median=float(np.median(residual[ok] / dx)) if r.size else nan,
        raw_p5=float(np.percentile(nearest[ok] / dx, 100 * FLAG_SHARE)) if r.size else nan)
