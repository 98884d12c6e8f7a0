"""The bundle of particle arrays the pair loops read (one per State), one particle's record as a
pair flux reads it, and the pair-flux type."""

from __future__ import annotations

import functools

import warp as wp

from .model import MaterialProps, Record

mat42 = wp.types.matrix(shape=(4, 2), dtype=float)
mat23 = wp.types.matrix(shape=(2, 3), dtype=float)


@wp.struct
class Fields:
    """Views of one State plus the model arrays and the shared gradient scratch."""

    rec: wp.array(dtype=Record)  #: x, v, rho, p and S of the particles, one record each (`State.rec`)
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
class Particle:
    """The fields of one particle a pair flux reads (`particle_reader`): read once for the particle
    whose sums a pair loop takes, and once per listed neighbour within 2h. Fields the scheme does
    not read stay zero."""

    v: wp.vec2
    rho: float
    p: float
    S: wp.mat22
    material: wp.int32
    props: MaterialProps  #: the material's constants
    L: wp.mat22
    K: mat23
    grad_rho: wp.vec2
    grad_p: wp.vec2
    grad_v_slope: wp.mat22
    grad_sigma: mat42


@functools.cache
def particle_reader(grad_rho: bool = False, grad_p: bool = False, slopes: bool = False, grad_sigma: bool = False,
                    L: bool = False, K: bool = False):
    """``read(k, rec, material, materials, L, K, grad_rho, grad_p, grad_v_slope, grad_sigma) -> Particle``:
    the state (from the records), material and the gradients selected at build time (``slopes``: the
    MUSCL velocity slopes; ``L``, ``K``: the gradient's pair weights) from the arrays of `Fields`.

    It takes the arrays, not the `Fields` struct: the pair loops (`interactions.rates_kernel`,
    `renormalisation.gradient_kernel`) unpack the struct's arrays into locals once, before their
    loop, because reading a struct parameter's arrays inside the loop, or passing the struct to a
    function there, keeps far more registers live on CUDA (a test loop over eight arrays: 94
    registers per thread against 56; docs/PERFORMANCE.md item 11)."""

    @wp.func
    def read(k: int, rec: wp.array(dtype=Record), material: wp.array(dtype=wp.int32), materials: wp.array(dtype=MaterialProps),
             L_: wp.array(dtype=wp.mat22), K_: wp.array(dtype=mat23), grad_rho_: wp.array(dtype=wp.vec2),
             grad_p_: wp.array(dtype=wp.vec2), grad_v_slope: wp.array(dtype=wp.mat22),
             grad_sigma_: wp.array(dtype=mat42)) -> Particle:
        q = Particle()
        q.v = rec[k].v
        q.rho = rec[k].rho
        q.p = rec[k].p
        q.S = rec[k].S
        q.material = material[k]
        q.props = materials[q.material]
        if wp.static(L):
            q.L = L_[k]
        if wp.static(K):
            q.K = K_[k]
        if wp.static(grad_rho):
            q.grad_rho = grad_rho_[k]
        if wp.static(grad_p):
            q.grad_p = grad_p_[k]
        if wp.static(slopes):
            q.grad_v_slope = grad_v_slope[k]
        if wp.static(grad_sigma):
            q.grad_sigma = grad_sigma_[k]
        return q

    return read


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
    f.rec = state.rec
    f.mass, f.material, f.materials = model.mass, model.material, model.materials
    f.L, f.K, f.grad_rho, f.grad_p = scratch.L, scratch.K, scratch.grad_rho, scratch.grad_p
    f.grad_v, f.grad_v_slope, f.grad_sigma = scratch.grad_v, scratch.grad_v_slope, scratch.grad_sigma
    return f
