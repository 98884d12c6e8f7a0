"""Finite-element reference for the first bending period of a 2D elastic cantilever.

The cantilever is the rectangle 0 <= x <= L, -H/2 <= y <= H/2, clamped on its whole x = 0 edge
(both displacement components zero there, free elsewhere), in plane strain (default) or plane
stress. Unlike thin-plate theory (beam_theory.py) the 2D continuum carries shear deformation,
rotary inertia and the clamp's local deformation, so its period is the one an exact solver of the
2D elasticity equations should reproduce.

The generalized eigenproblem K u = omega^2 M u (consistent mass) is solved with scipy's eigsh in
shift-invert mode about 0; the elements are Lagrange quadrilaterals (Q1, Q2) or triangles (P1, P2)
of scikit-fem on a structured mesh with `refine` elements through the thickness and elements of
aspect ratio about 1 along the length. A conforming discretization with consistent mass bounds the
eigenvalues from above, so the period grows monotonically towards the continuum value as the mesh is
refined. The corners where the clamped edge meets the free surfaces carry a stress singularity, which
holds the rate below the smooth-solution h^(2p) (about h^1.4 here), so the Richardson extrapolation
uses the order observed on the last three meshes.

The fully clamped edge also restrains the root section (no shear warping, no Poisson contraction
there), which makes the 2D cantilever stiffer than a Timoshenko beam with only its rotation
clamped: for the steel beam, L/H = 12.5, thin-plate theory is 0.37 % short of this period and
Timoshenko (kappa = 5/6) 0.18 % long, whereas for the free-free beam the two agree within 0.05 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import skfem
from scipy.sparse.linalg import LinearOperator, eigsh, splu
from skfem.helpers import dot
from skfem.models.elasticity import lame_parameters, plane_stress

_ELEMENTS = {
    ("quad", 1): (skfem.MeshQuad, skfem.ElementQuad1),
    ("quad", 2): (skfem.MeshQuad, skfem.ElementQuad2),
    ("tri", 1): (skfem.MeshTri, skfem.ElementTriP1),
    ("tri", 2): (skfem.MeshTri, skfem.ElementTriP2),
}


@skfem.BilinearForm
def _mass(u, v, w):
    # unit density; scaled by rho after assembly (uniform material)
    return dot(u, v)


def _stiffness(lam: float, mu: float):
    """sigma(u) : eps(v) of an isotropic 2D solid, written out component by component (the same
    form as skfem.models.elasticity.linear_elasticity, about three times faster to assemble)."""

    @skfem.BilinearForm
    def form(u, v, w):
        gu, gv = u.grad, v.grad
        exx_u, eyy_u, gxy_u = gu[0, 0], gu[1, 1], gu[0, 1] + gu[1, 0]
        exx_v, eyy_v, gxy_v = gv[0, 0], gv[1, 1], gv[0, 1] + gv[1, 0]
        return ((lam + 2 * mu) * (exx_u * exx_v + eyy_u * eyy_v) + lam * (exx_u * eyy_v + eyy_u * exx_v)
                + mu * gxy_u * gxy_v)

    return form


def lame(youngs_modulus: float, poisson_ratio: float, plane: str = "strain") -> tuple[float, float]:
    """2D Lame parameters (lambda, mu): plane strain keeps the 3D ones, plane stress uses
    lambda* = E nu / (1 - nu^2) (out-of-plane stress zero)."""
    if plane == "strain":
        return lame_parameters(youngs_modulus, poisson_ratio)
    if plane == "stress":
        return plane_stress(youngs_modulus, poisson_ratio)
    raise ValueError(f"plane must be 'strain' or 'stress', not {plane!r}")


def cantilever_mesh(length: float, thickness: float, refine: int, element: str = "quad"):
    """Structured mesh of [0, L] x [-H/2, H/2]: `refine` elements through the thickness and
    round(refine L / H) along the length (square cells; triangles split each square in two)."""
    if refine < 1:
        raise ValueError("refine (elements through the thickness) must be >= 1")
    nx = max(1, int(round(refine * length / thickness)))
    x = np.linspace(0.0, length, nx + 1)
    y = np.linspace(-thickness / 2, thickness / 2, refine + 1)
    mesh_cls = _ELEMENTS[(element, 1)][0]
    return mesh_cls.init_tensor(x, y)


@dataclass(frozen=True)
class CantileverMode:
    """One eigenmode of the clamped 2D cantilever."""

    omega: float  # rad/s
    transverse_fraction: float  # share of the modal kinetic energy in u_y (about 1 for bending)
    n_dofs: int  # free degrees of freedom

    @property
    def period(self) -> float:
        return 2 * math.pi / self.omega


ENDS = ("root", "both")  #: the clamped edges: x = 0 (a cantilever), or x = 0 and x = L (a clamped-clamped plate)


def cantilever_modes(length: float, thickness: float, density: float, youngs_modulus: float, poisson_ratio: float,
                     plane: str = "strain", order: int = 2, refine: int = 8, element: str = "quad",
                     n_modes: int = 2, ends: str = "root") -> list[CantileverMode]:
    """The n_modes lowest eigenmodes (ascending omega) of the strip clamped on x = 0 (``ends = "root"``)
    or on x = 0 and x = L (``"both"``)."""
    if ends not in ENDS:
        raise ValueError(f"ends must be one of {ENDS}, not {ends!r}")
    try:
        _, elem_cls = _ELEMENTS[(element, order)]
    except KeyError:
        raise ValueError(f"no {element!r} element of order {order} (quad/tri, order 1 or 2)") from None
    mesh = cantilever_mesh(length, thickness, refine, element)
    basis = skfem.Basis(mesh, skfem.ElementVector(elem_cls()))
    lam, mu = lame(youngs_modulus, poisson_ratio, plane)
    K = _stiffness(lam, mu).assemble(basis)
    M = density * _mass.assemble(basis)
    # every dof (both components, vertex and edge-midpoint nodes) on the x = 0 edge
    clamped = basis.get_dofs(lambda p: np.isclose(p[0], 0.0) | ((ends == "both") & np.isclose(p[0], length))).all()
    free = basis.complement_dofs(clamped)
    Kf, Mf = K[free][:, free].tocsc(), M[free][:, free].tocsc()
    k = min(n_modes, len(free) - 2)
    # shift-invert about 0: K is positive definite once clamped, so K^-1 M's largest eigenvalues are
    # the lowest modes; a symmetric fill-reducing ordering makes the LU of K about twice as quick
    lu = splu(Kf, permc_spec="MMD_AT_PLUS_A")
    op_inv = LinearOperator(Kf.shape, matvec=lu.solve, dtype=float)
    w2, vecs = eigsh(Kf, k=k, M=Mf, sigma=0.0, which="LM", OPinv=op_inv)
    order_ = np.argsort(w2)
    # modal kinetic-energy share of u_y (split_indices: the dofs of u_x, then of u_y)
    n_total = basis.N
    is_y = np.zeros(n_total, bool)
    is_y[basis.split_indices()[1]] = True
    modes = []
    for j in order_:
        u = np.zeros(n_total)
        u[free] = vecs[:, j]
        Mu = M @ u
        total = float(u @ Mu)
        ty = float(u[is_y] @ Mu[is_y])
        modes.append(CantileverMode(math.sqrt(w2[j]), ty / total, len(free)))
    return modes


def cantilever_period(length: float, thickness: float, density: float, youngs_modulus: float, poisson_ratio: float,
                      plane: str = "strain", order: int = 2, refine=(4, 8, 16), element: str = "quad",
                      ends: str = "root") -> float:
    """First bending eigenperiod (s) of the clamped 2D cantilever: the lowest mode whose kinetic
    energy is mostly transverse. `refine` is the number of elements through the thickness (one
    mesh), or a sequence of them, each twice the previous, whose Richardson extrapolation is
    returned (the default: within 5e-6 of the converged period for L/H = 12.5 and 20, 5e-5 for
    L/H = 5, where the corner singularity weighs more). ``ends = "both"``: the plate clamped at both ends."""
    if not isinstance(refine, (int, np.integer)):
        return cantilever_convergence(length, thickness, density, youngs_modulus, poisson_ratio, plane, order,
                                      refine, element, ends).extrapolated
    return _first_bending(length, thickness, density, youngs_modulus, poisson_ratio, plane, order, int(refine),
                          element, ends).period


def _first_bending(length, thickness, density, youngs_modulus, poisson_ratio, plane, order, refine,
                   element, ends="root") -> CantileverMode:
    """The lowest mode whose kinetic energy is mostly transverse (the lowest mode for L/H >~ 1)."""
    modes = cantilever_modes(length, thickness, density, youngs_modulus, poisson_ratio, plane, order, refine, element,
                             ends=ends)
    bending = next((m for m in modes if m.transverse_fraction > 0.5), None)
    if bending is None:
        raise RuntimeError(f"no bending-dominated mode among the lowest eigenmodes (refine {refine})")
    return bending


@dataclass(frozen=True)
class Convergence:
    """Periods on successively refined meshes and their Richardson extrapolation."""

    refine: tuple[int, ...]  # elements through the thickness, each twice the previous
    periods: tuple[float, ...]  # s
    n_dofs: tuple[int, ...]
    observed_order: float  # p in |T_h - T| ~ h^p, from the last three meshes (nan with fewer)
    extrapolated: float  # s
    #: |extrapolated - the extrapolation from the three meshes before the last| (nan with fewer
    #: than four meshes): an estimate of the extrapolated value's error
    spread: float = math.nan

    @property
    def changes(self) -> tuple[float, ...]:
        """Relative change of each period from the previous mesh's (nan for the first)."""
        T = self.periods
        return (math.nan,) + tuple(T[i] / T[i - 1] - 1 for i in range(1, len(T)))


def richardson(periods, ratio: float = 2.0) -> tuple[float, float]:
    """(extrapolated value, observed order) from the last three of a sequence at mesh sizes
    h, h/ratio, h/ratio^2; with fewer than three values, or outside the asymptotic range, the last
    value and nan."""
    T = [float(t) for t in periods]
    if len(T) < 3:
        return T[-1], math.nan
    d1, d2 = T[-2] - T[-3], T[-1] - T[-2]
    if d2 == 0.0:
        return T[-1], math.inf
    if d1 == 0.0 or d1 * d2 < 0 or abs(d2) >= abs(d1):
        # not in the asymptotic range: no trustworthy order, keep the finest value
        return T[-1], math.nan
    p = math.log(abs(d1 / d2)) / math.log(ratio)
    return T[-1] + d2 / (ratio**p - 1), p


def cantilever_convergence(length: float, thickness: float, density: float, youngs_modulus: float,
                           poisson_ratio: float, plane: str = "strain", order: int = 2, refine=(2, 4, 8, 16),
                           element: str = "quad", ends: str = "root") -> Convergence:
    """First bending period on each mesh of `refine` (elements through the thickness, each twice
    the previous) and the Richardson-extrapolated period from the last three."""
    refine = tuple(int(n) for n in refine)
    if any(b != 2 * a for a, b in zip(refine, refine[1:])):
        raise ValueError("each refinement must double the previous one")
    periods, dofs = [], []
    for n in refine:
        bending = _first_bending(length, thickness, density, youngs_modulus, poisson_ratio, plane, order, n, element,
                                 ends)
        periods.append(bending.period)
        dofs.append(bending.n_dofs)
    T_inf, p = richardson(periods)
    spread = abs(T_inf - richardson(periods[:-1])[0]) if len(periods) >= 4 else math.nan
    return Convergence(refine, tuple(periods), tuple(dofs), p, T_inf, spread)
