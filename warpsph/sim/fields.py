"""The bundle of particle arrays the pair loops read (one per State), the renormalisation outputs a
scheme reads of a neighbour as one record, one particle's fields as a pair flux reads them, and the
pair-flux type."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import warp as wp

from warpsph.sim.model import Constants, MaterialProps, Record

mat42 = wp.types.matrix(shape=(4, 2), dtype=float)
mat23 = wp.types.matrix(shape=(2, 3), dtype=float)

#: the renormalisation pass's outputs a pair flux may read of a neighbour: name, shape, Warp type
NEIGHBOUR_GRADIENTS = (("L", (2, 2), wp.mat22), ("K", (2, 3), mat23), ("grad_rho", (2,), wp.vec2),
                       ("grad_p", (2,), wp.vec2), ("grad_v_slope", (2, 2), wp.mat22), ("grad_sigma", (4, 2), mat42))


@dataclass(frozen=True)
class GradientRecord:
    """The renormalisation outputs a scheme's flux reads of a neighbour (``names``, a subset of
    `NEIGHBOUR_GRADIENTS` in its order), interleaved in one Warp struct per particle (``dtype``;
    `Scratch.record`; the arrays of `Fields` are strided views of it). A neighbour's gradients then
    cost one address computation, not one per array, and the pair loop loads the fields it reads,
    field by field, as it does the state's `Record`."""

    names: tuple = ()

    def __post_init__(self):
        order = [name for name, _, _ in NEIGHBOUR_GRADIENTS]
        if any(n not in order for n in self.names) or list(self.names) != [n for n in order if n in self.names]:
            raise ValueError(f"GradientRecord: {self.names} must be distinct names of {order}, in that order")

    @property
    def dtype(self):
        """The record's struct: one field per name (a placeholder float when there is none)."""
        return _record_struct(self.names)

    @property
    def offsets(self) -> dict:
        """name -> (offset in bytes, Warp type) of each field in the record."""
        c = self.dtype.ctype
        return {name: (getattr(c, name).offset, dtype) for name, _, dtype in NEIGHBOUR_GRADIENTS if name in self.names}

    @property
    def size(self) -> int:
        """Bytes per record."""
        return wp.types.type_size_in_bytes(self.dtype)


@functools.cache
def _record_struct(names: tuple):
    fields = {name: dtype for name, _, dtype in NEIGHBOUR_GRADIENTS if name in names} or {"unused": float}
    doc = "Renormalisation outputs a pair flux reads of a neighbour (`GradientRecord`): " + (", ".join(names) or "none")
    cls = type("Gradients_" + ("_".join(names) or "none"), (), {"__annotations__": fields, "__doc__": doc,
                                                                "__module__": __name__})
    return wp.struct(cls)


@wp.struct
class Fields:
    """Views of one State plus the model arrays and the shared gradient scratch."""

    rec: wp.array(dtype=Record)  #: x, v, rho, p and S of the particles, one record each (`State.rec`)
    constants: wp.array(dtype=Constants)  #: mass and material of the particles (`Model.constants`)
    materials: wp.array(dtype=MaterialProps)
    L: wp.array(dtype=wp.mat22)  #: renormalisation matrix (eq. 20; Schur-complement inverse for the quadratic fit)
    K: wp.array(dtype=mat23)  #: quadratic-fit coupling B Q^-1 [1]; zero for the linear fit
    grad_rho: wp.array(dtype=wp.vec2)  #: renormalised grad rho [kg/m^4]
    grad_p: wp.array(dtype=wp.vec2)  #: renormalised grad p [Pa/m]
    grad_v: wp.array(dtype=wp.mat22)  #: renormalised grad U, eq. 30 [1/s]
    grad_v_slope: wp.array(dtype=wp.mat22)  #: grad U of the linear fit for MUSCL slopes (grad_v itself unless quadratic)
    grad_sigma: wp.array(dtype=mat42)  #: rows: grad of sigma_xx, yy, xy, zz [Pa/m]
    # L, K, grad_rho, grad_p, grad_v_slope, grad_sigma: views of `Scratch.record` where the scheme's
    # GradientRecord holds them, separate arrays otherwise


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
def particle_reader(record: GradientRecord = GradientRecord(), one_material: bool = False):
    """``read(k, rec, constants, materials, grads) -> Particle``: the state (from the records), the material
    index (from the constants), the material's constants and the renormalisation outputs that ``record``
    holds, from ``grads`` (`Scratch.record`, one ``record.dtype`` per particle). ``one_material`` (the model
    has one, `engine.loops.LoopBuild`): material 0 and its constants, read at no particle's index.

    It takes the arrays, not the `Fields` struct: the pair loops (`engine.rates.rates_kernel`,
    `engine.renormalisation.gradient_kernel`) unpack the struct's arrays into locals once, before their
    loop, because reading a struct parameter's arrays inside the loop, or passing the struct to a
    function there, keeps far more registers live on CUDA (a test loop over eight arrays: 94
    registers per thread against 56)."""
    has = {name: name in record.names for name, _, _ in NEIGHBOUR_GRADIENTS}

    @wp.func
    def read(k: int, rec: wp.array(dtype=Record), constants: wp.array(dtype=Constants),
             materials: wp.array(dtype=MaterialProps), grads: Any) -> Particle:
        q = Particle()
        q.v = rec[k].v
        q.rho = rec[k].rho
        q.p = rec[k].p
        q.S = rec[k].S
        if wp.static(one_material):
            q.props = materials[0]
        else:
            q.material = constants[k].material
            q.props = materials[wp.max(q.material, 0)]  # an index >= 0: no negative-index wrap
        if wp.static(has["L"]):
            q.L = grads[k].L
        if wp.static(has["K"]):
            q.K = grads[k].K
        if wp.static(has["grad_rho"]):
            q.grad_rho = grads[k].grad_rho
        if wp.static(has["grad_p"]):
            q.grad_p = grads[k].grad_p
        if wp.static(has["grad_v_slope"]):
            q.grad_v_slope = grads[k].grad_v_slope
        if wp.static(has["grad_sigma"]):
            q.grad_sigma = grads[k].grad_sigma
        return q

    return read


@wp.struct
class PairParams:
    h: float
    radius: float
    alpha: float  #: delta-SPH artificial viscosity coefficient
    delta: float  #: delta-SPH density diffusion coefficient
    stress_eps: float  #: artificial stress epsilon (`Scheme.artificial_stress`)
    inv_w_dx: float  #: 1 / W(dx, h), the artificial stress's reference


@wp.struct
class PairFlux:
    """Contribution of neighbour j to particle i."""

    drho: float  #: to D rho_i / Dt [kg/m^3/s]
    acc: wp.vec2  #: to D U_i / Dt [m/s^2]
    face_dv: wp.vec2  #: interface velocity minus the pair mean (U_i + U_j)/2, for grad U of eq. 45


def make_fields(state, model, scratch) -> Fields:
    f = Fields()
    f.rec = state.rec
    f.constants, f.materials = model.constants, model.materials
    f.L, f.K, f.grad_rho, f.grad_p = scratch.L, scratch.K, scratch.grad_rho, scratch.grad_p
    f.grad_v, f.grad_v_slope, f.grad_sigma = scratch.grad_v, scratch.grad_v_slope, scratch.grad_sigma
    return f
