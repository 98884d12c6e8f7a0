"""The bundle of particle arrays the pair loops read (one per State) and the pair-flux type."""

from __future__ import annotations

import warp as wp

from .model import MaterialProps

mat42 = wp.types.matrix(shape=(4, 2), dtype=float)
mat23 = wp.types.matrix(shape=(2, 3), dtype=float)


@wp.struct
class Fields:
    """Views of one State plus the model arrays and the shared gradient scratch."""

    x: wp.array(dtype=wp.vec2)
    v: wp.array(dtype=wp.vec2)
    rho: wp.array(dtype=float)
    p: wp.array(dtype=float)
    S: wp.array(dtype=wp.mat22)
    mass: wp.array(dtype=float)
    material: wp.array(dtype=wp.int32)
    materials: wp.array(dtype=MaterialProps)
    L: wp.array(dtype=wp.mat22)  #: renormalisation matrix (eq. 20; Schur-complement inverse for the quadratic fit)
    K: wp.array(dtype=mat23)  #: quadratic-fit coupling B Q^-1 [1]; zero for the linear fit
    grad_rho: wp.array(dtype=wp.vec2)  #: renormalised grad rho [kg/m^4]
    grad_p: wp.array(dtype=wp.vec2)  #: renormalised grad p [Pa/m]
    grad_v: wp.array(dtype=wp.mat22)  #: renormalised grad U, eq. 30 [1/s]
    grad_v_slope: wp.array(dtype=wp.mat22)  #: grad U of the linear fit for MUSCL slopes (grad_v itself unless quadratic)
    grad_sigma: wp.array(dtype=mat42)  #: rows: grad of sigma_xx, yy, xy, zz [Pa/m]


@wp.struct
class PairParams:
    h: float
    radius: float
    alpha: float  #: delta-SPH artificial viscosity coefficient
    delta: float  #: delta-SPH density diffusion coefficient


@wp.struct
class PairFlux:
    """Contribution of neighbour j to particle i."""

    drho: float  #: to D rho_i / Dt [kg/m^3/s]
    acc: wp.vec2  #: to D U_i / Dt [m/s^2]
    face_dv: wp.vec2  #: interface velocity minus the pair mean (U_i + U_j)/2, for grad U of eq. 45


def make_fields(state, model, scratch) -> Fields:
    f = Fields()
    f.x, f.v, f.rho, f.p, f.S = state.x, state.v, state.rho, state.p, state.S
    f.mass, f.material, f.materials = model.mass, model.material, model.materials
    f.L, f.K, f.grad_rho, f.grad_p = scratch.L, scratch.K, scratch.grad_rho, scratch.grad_p
    f.grad_v, f.grad_v_slope, f.grad_sigma = scratch.grad_v, scratch.grad_v_slope, scratch.grad_sigma
    return f
