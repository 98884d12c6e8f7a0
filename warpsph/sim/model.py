"""Static model data and time-varying state of a simulation (2D plane strain).

Particles are stored in one set of arrays of length ``n_total = n_real + ghost_capacity``:
indices ``[0, n_real)`` are real particles, ``[n_real, n_total)`` are ghost slots that the
boundary kernels refill from their source particles before every evaluation of the rates.
Unused ghost slots carry zero mass and are parked far from the domain.

Units are SI throughout (m, s, kg, Pa); "per metre of width" is implied in 2D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from warpsph.sim.layout import strided_view

# particle kinds
FREE = 0  #: integrated normally
PRESCRIBED = 1  #: position and velocity follow ``Model.v_prescribed``; rho and stress evolve
GHOST = 2  #: mirror image of a real particle, refilled every evaluation


@wp.struct
class MaterialProps:
    """Per-material constants, indexed by ``Model.material``."""

    rho0: float  #: reference density [kg/m^3]
    c0: float  #: equation-of-state sound speed, p = c0^2 (rho - rho0) [m/s]
    inv_c0_sq: float  #: 1 / c0^2 [s^2/m^2], so that a pair loop's inverse EOS takes no division
    inv_c0: float  #: 1 / c0 [s/m] (Riemann-p's interface state of one material, `riemann.solve_pressure_one`)
    bulk: float  #: bulk modulus K = lambda + 2G/3 [Pa]
    shear: float  #: shear modulus G [Pa]
    cl: float  #: longitudinal wave speed sqrt((lambda + 2G)/rho0) [m/s]
    ct: float  #: transverse wave speed sqrt(G/rho0) [m/s]
    inv_cl: float  #: 1 / cl [s/m] (Riemann-sigma's interface state of one material, `riemann.solve_stress_one`)
    fluid: int  #: 1 for an inviscid fluid (sigma = -p I), 0 for an elastic solid


@dataclass(frozen=True)
class Material:
    """A linear elastic solid (``shear > 0``) or an inviscid weakly-compressible fluid."""

    name: str
    density: float
    youngs_modulus: float = 0.0
    poisson_ratio: float = 0.0
    sound_speed: float = 0.0  # fluids only
    fluid: bool = False

    def __post_init__(self):
        problems = []
        if not self.density > 0.0:
            problems.append(f"density must be positive, got {self.density}")
        if self.fluid and not self.sound_speed > 0.0:
            problems.append(f"a fluid needs a positive sound_speed, got {self.sound_speed}")
        if not self.fluid and not self.youngs_modulus > 0.0:
            problems.append(f"a solid needs a positive youngs_modulus, got {self.youngs_modulus}")
        if not self.fluid and not -1.0 < self.poisson_ratio < 0.5:
            problems.append(f"a solid's poisson_ratio must be in (-1, 0.5), got {self.poisson_ratio}")
        if problems:
            raise ValueError(f"material {self.name!r}: " + "; ".join(problems))

    @property
    def lame(self) -> tuple[float, float]:
        """(lambda, G) from eq. 7."""
        E, nu = self.youngs_modulus, self.poisson_ratio
        return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))

    @property
    def bulk(self) -> float:
        if self.fluid:
            return self.density * self.sound_speed**2
        lam, G = self.lame
        return lam + 2.0 * G / 3.0

    @property
    def shear(self) -> float:
        return 0.0 if self.fluid else self.lame[1]

    @property
    def c0(self) -> float:
        """EOS sound speed: reproduces the bulk modulus, rho0 c0^2 = K (SPEC section 2)."""
        return self.sound_speed if self.fluid else math.sqrt(self.bulk / self.density)

    @property
    def cl(self) -> float:
        if self.fluid:
            return self.sound_speed
        lam, G = self.lame
        return math.sqrt((lam + 2 * G) / self.density)

    @property
    def ct(self) -> float:
        return 0.0 if self.fluid else math.sqrt(self.shear / self.density)

    @property
    def plane_strain_modulus(self) -> float:
        """E' = E / (1 - nu^2)."""
        return self.youngs_modulus / (1.0 - self.poisson_ratio**2)

    def props(self) -> MaterialProps:
        m = MaterialProps()
        m.rho0, m.c0, m.bulk, m.shear = self.density, self.c0, self.bulk, self.shear
        m.inv_c0_sq, m.inv_c0 = 1.0 / (self.c0 * self.c0), 1.0 / self.c0
        m.cl, m.ct, m.fluid = self.cl, self.ct, int(self.fluid)
        m.inv_cl = 1.0 / self.cl
        return m


@dataclass(frozen=True)
class Wall:
    """A ghost-particle wall: the half plane ``(x - point) . normal < 0`` is outside.

    ``no_slip`` selects the ghost velocity rule: ``u_g = 2 u_S - u_i`` (no-slip) or
    ``u_g = u_i + 2 ((u_S - u_i) . n) n`` (eq. 49 as printed, a free-slip mirror).

    ``materials`` are the indices of the materials whose particles the wall mirrors, and ``acts_on``
    those of the particles that see its ghosts (None: every material). A wall that clamps one solid
    of a scene with water mirrors the solid for the solid alone; the wedge's plane of symmetry is two
    walls, one mirroring the water for everything and one mirroring the plate for the water only (each
    side is clamped on its own, so the plate does not see its mirror image).

    ``rigid_behind``: the far side is a rigid body to the materials the wall acts on, which then see no
    point of another material there, real or ghost: the wedge's clamps hold the plate to the keel and the
    chine, and the water beyond them (the jet past the chine) loads those, not the plate.
    """

    point: tuple[float, float]
    normal: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    no_slip: bool = False
    materials: tuple[int, ...] | None = None
    acts_on: tuple[int, ...] | None = None
    rigid_behind: bool = False

    def masks(self, n_materials: int) -> tuple[int, int]:
        """(mirrored, acted on) as bit masks over the material indices (bit m: material m)."""
        out = []
        for name in ("materials", "acts_on"):
            ids = getattr(self, name)
            if ids is None:
                out.append((1 << n_materials) - 1)
                continue
            bad = [m for m in ids if not 0 <= int(m) < n_materials]
            if bad:
                raise ValueError(f"Wall.{name} = {ids}: no material {bad[0]} (the model has {n_materials})")
            out.append(sum(1 << int(m) for m in set(ids)))
        return out[0], out[1]


class Model:
    """Static description of a particle system. Arrays live on ``device``.

    Attributes:
        dim: spatial dimension (2).
        dx: initial particle spacing [m].
        h: smoothing length [m]; the support radius is 2h.
        n_real: number of real (free + prescribed) particles.
        ghost_capacity: number of ghost slots.
        mass: ``wp.array(float)`` [kg per m of width], shape (n_total,).
        material: ``wp.array(int32)``, index into ``materials``, shape (n_total,).
        constants: the same storage as mass and material, one `Constants` per particle: the pair
            loops read a neighbour's mass and material through one address (``mass`` and ``material``
            are strided views of it).
        kind: ``wp.array(int32)``, FREE / PRESCRIBED / GHOST, shape (n_total,).
        x0: ``wp.array(vec2)`` reference (initial) positions [m], shape (n_real,).
        v_prescribed: ``wp.array(vec2)`` velocity of PRESCRIBED particles [m/s], shape (n_real,).
        materials: ``wp.array(MaterialProps)``, shape (n_materials,).
        walls: list of :class:`Wall`; the arrays ``wall_point``, ``wall_normal``,
            ``wall_velocity`` (vec2), ``wall_no_slip``, ``wall_mirrors``, ``wall_acts_on`` and ``wall_hides``
            (int32; the last three bit masks over the materials, `Wall.masks`; ``wall_hides``: ``acts_on`` of a
            ``rigid_behind`` wall, else 0) mirror it.
        body_force: acceleration f [m/s^2] applied to free particles.
        ids: host ``np.ndarray`` (n_real,): the scene's number of the particle stored in each slot
            (``arange`` unless the model was :meth:`permuted`); outputs are written in that numbering.
    """

    def __init__(self, *, x0, mass, material, kind, v_prescribed, materials, dx, h,
                 walls=(), ghost_capacity=0, body_force=(0.0, 0.0), device=None, dim=2):
        if dim != 2:
            raise NotImplementedError("only 2D (plane strain) is implemented")
        self.device = wp.get_device(device)
        self.dim = dim
        self.dx = float(dx)
        self.h = float(h)
        self.n_real = int(len(x0))
        self.ghost_capacity = int(ghost_capacity)
        self.n_total = self.n_real + self.ghost_capacity
        self.material_list = list(materials)
        self.walls = list(walls)
        self.body_force = tuple(float(f) for f in body_force)

        m = np.asarray(mass, np.float64)
        if m.shape != (self.n_real,) or not np.all(m > 0.0) or not np.all(np.isfinite(m)):
            raise ValueError(f"mass must hold one finite, positive value per particle ({self.n_real}); the pair "
                             "loops take every listed neighbour as a particle (zero mass marks unused ghost slots, "
                             "which are never listed)")
        mat = np.asarray(material)
        if mat.shape != (self.n_real,) or not np.all((mat >= 0) & (mat < len(self.material_list))):
            raise ValueError(f"material must hold one index into the {len(self.material_list)} materials per "
                             f"particle ({self.n_real})")

        pad = self.ghost_capacity
        d = self.device
        self.x0 = wp.array(np.asarray(x0, dtype=np.float32), dtype=wp.vec2, device=d)
        self.constants = wp.zeros(self.n_total, dtype=Constants, device=d)
        self.mass = strided_view(self.constants, 0, float, (self.n_total,), (8,))
        self.material = strided_view(self.constants, 4, wp.int32, (self.n_total,), (8,))
        self.mass.assign(np.concatenate([np.asarray(mass, np.float32), np.zeros(pad, np.float32)]))
        self.material.assign(np.concatenate([mat.astype(np.int32), np.zeros(pad, np.int32)]))
        self.kind = wp.array(np.concatenate([np.asarray(kind, np.int32), np.full(pad, GHOST, np.int32)]), dtype=wp.int32, device=d)
        self.v_prescribed = wp.array(np.asarray(v_prescribed, np.float32).reshape(-1, 2), dtype=wp.vec2, device=d)
        self.materials = wp.array([m.props() for m in self.material_list], dtype=MaterialProps, device=d)

        nw = max(len(self.walls), 1)
        pts = np.zeros((nw, 2), np.float32)
        nrm = np.zeros((nw, 2), np.float32)
        vel = np.zeros((nw, 2), np.float32)
        ns = np.zeros(nw, np.int32)
        mirrors = np.zeros(nw, np.int32)
        acts_on = np.zeros(nw, np.int32)
        hides = np.zeros(nw, np.int32)
        if self.walls and len(self.material_list) > 31:
            raise ValueError("a model with walls takes at most 31 materials (the walls' material bit masks)")
        for k, w in enumerate(self.walls):
            n = np.asarray(w.normal, np.float64)
            pts[k], nrm[k], vel[k], ns[k] = w.point, n / np.linalg.norm(n), w.velocity, int(w.no_slip)
            mirrors[k], acts_on[k] = w.masks(len(self.material_list))
            hides[k] = acts_on[k] if w.rigid_behind else 0
        self.wall_point = wp.array(pts, dtype=wp.vec2, device=d)
        self.wall_normal = wp.array(nrm, dtype=wp.vec2, device=d)
        self.wall_velocity = wp.array(vel, dtype=wp.vec2, device=d)
        self.wall_no_slip = wp.array(ns, dtype=wp.int32, device=d)
        self.wall_mirrors = wp.array(mirrors, dtype=wp.int32, device=d)
        self.wall_acts_on = wp.array(acts_on, dtype=wp.int32, device=d)
        self.wall_hides = wp.array(hides, dtype=wp.int32, device=d)

        self.kind_host = np.asarray(kind, np.int32)
        self.mass_host = np.asarray(mass, np.float64)
        self.material_host = np.asarray(material, np.int32)
        self.ids = np.arange(self.n_real)

    def permuted(self, order) -> "Model":
        """The same model with real particle ``order[k]`` stored in slot ``k`` (ghost slots and
        walls unchanged); each particle keeps its id."""
        order = np.asarray(order)
        if order.shape != (self.n_real,) or not np.array_equal(np.sort(order), np.arange(self.n_real)):
            raise ValueError(f"permuted: order must be a permutation of range({self.n_real})")
        m = self.replaced(x0=self.x0.numpy()[order], mass=self.mass_host[order], material=self.material_host[order],
                          kind=self.kind_host[order], v_prescribed=self.v_prescribed.numpy()[order])
        m.ids = self.ids[order]
        return m

    def replaced(self, **changes) -> "Model":
        """The same model with some of its constructor's arguments changed (``walls``, ``body_force``, ...), on
        its device unless ``device`` is given; each particle keeps its id (unless the arrays change order:
        `permuted`)."""
        args = dict(x0=self.x0.numpy(), mass=self.mass_host, material=self.material_host, kind=self.kind_host,
                    v_prescribed=self.v_prescribed.numpy(), materials=self.material_list, dx=self.dx, h=self.h,
                    walls=self.walls, ghost_capacity=self.ghost_capacity, body_force=self.body_force,
                    device=self.device, dim=self.dim)
        args.update(changes)
        m = Model(**args)
        m.ids = self.ids.copy()
        return m

    @property
    def n_walls(self) -> int:
        return len(self.walls)

    def state(self, v=None, rho=None) -> "State":
        """A new State in the reference configuration, unstressed, at rest unless ``v``."""
        s = State(self.n_total, self.device)
        n = self.n_real
        xs = np.zeros((self.n_total, 2), np.float32)
        xs[:n] = self.x0.numpy()
        vs = np.zeros((self.n_total, 2), np.float32)
        if v is not None:
            vs[:n] = v
        rho0 = np.array([self.material_list[m].density for m in self.material_host])
        rs = np.ones(self.n_total, np.float32)
        rs[:n] = rho0 if rho is None else rho
        s.x.assign(xs)
        s.v.assign(vs)
        s.rho.assign(rs)
        es = np.zeros(self.n_total, np.float32)
        es[:n] = rs[:n] / rho0 - 1.0
        s.e.assign(es)
        p = np.zeros(self.n_total, np.float32)
        p[:n] = [self.material_list[m].c0 ** 2 * self.material_list[m].density for m in self.material_host] * es[:n]
        s.p.assign(p)
        return s


@wp.struct
class Constants:
    """One particle's constants as a pair loop reads them of a neighbour (`Model.constants`)."""

    mass: float  #: [kg per m of width]
    material: wp.int32  #: index into `Model.materials`


@wp.struct
class Record:
    """One particle's state as a pair loop reads it of a neighbour: `State.record`'s 40 bytes, field by
    field (`State.RECORD`). Read through `State.rec`, the fields of particle j share one address
    computation instead of one per array."""

    x: wp.vec2
    v: wp.vec2
    rho: float
    p: float
    S: wp.mat22


class State:
    """Time-varying particle fields, each of shape (n_total,).

    Integrated variables are the displacement ``u`` and the density deviation
    ``e = rho/rho0 - 1``: their per-step increments (1e-9 m, 1e-8 relative) are below one
    float32 ulp of the position or density themselves and would be rounded away. ``x`` and
    ``rho`` are derived from them after every step (ghost slots set ``x`` and ``rho`` directly).

    Attributes:
        x: positions x0 + u [m], vec2.
        u: displacements from the reference position [m], vec2.
        v: velocities [m/s], vec2.
        rho: densities rho0 (1 + e) [kg/m^3].
        e: density deviations rho/rho0 - 1 [-].
        p: pressures [Pa]; sigma = -p I + S.
        S: in-plane deviatoric stress [Pa], mat22; plane strain gives S_zz = -(S_xx + S_yy).
        record: (n_total, 10) float32, the storage of x, v, rho, p and S.
        rec: the same storage as one `Record` per particle.

    Layout: the fields a pair loop reads of a neighbour (x, v, rho, p, S) are interleaved in one
    40-byte record per particle (``record``; x, v, rho, p, S at byte offsets 0, 8, 16, 20, 24),
    and the attributes are strided views of it. A neighbour's state then comes in two or three
    cache sectors instead of five, one per array. ``u`` and ``e``, which
    only the particle's own advance reads, are separate arrays.
    """

    RECORD = (("x", wp.vec2, 0), ("v", wp.vec2, 2), ("rho", float, 4), ("p", float, 5), ("S", wp.mat22, 6))
    RECORD_FLOATS = 10

    def __init__(self, n: int, device):
        self.record = wp.zeros((n, self.RECORD_FLOATS), dtype=float, device=device)
        stride = 4 * self.RECORD_FLOATS
        for name, dtype, offset in self.RECORD:
            setattr(self, name, strided_view(self.record, 4 * offset, dtype, (n,), (stride,)))
        self.rec = strided_view(self.record, 0, Record, (n,), (stride,))
        self.u = wp.zeros(n, dtype=wp.vec2, device=device)
        self.e = wp.zeros(n, dtype=float, device=device)

    def arrays(self):
        return (self.x, self.u, self.v, self.rho, self.e, self.p, self.S)

    def assign(self, other: "State"):
        for a, b in ((self.record, other.record), (self.u, other.u), (self.e, other.e)):
            wp.copy(a, b)

    def cauchy_stress(self, n: int | None = None) -> np.ndarray:
        """Full Cauchy stress (n, 3, 3) on the host, plane strain (sigma_zz from S_zz)."""
        S = self.S.numpy()[:n]
        p = self.p.numpy()[:n]
        out = np.zeros((len(p), 3, 3))
        out[:, :2, :2] = S
        out[:, 2, 2] = -(S[:, 0, 0] + S[:, 1, 1])
        out -= p[:, None, None] * np.eye(3)
        return out


def _check_record_layout():
    """`Record` must lay its fields where `State.RECORD` puts them (offsets in floats), and `Constants`
    mass then material, as `Model` stores them."""
    k = Constants.ctype
    if (k.mass.offset, k.material.offset, wp.types.type_size_in_bytes(Constants)) != (0, 4, 8):
        raise RuntimeError("Constants must hold mass at byte 0 and material at byte 4, 8 bytes in all")
    c = Record.ctype
    offsets = {name: getattr(c, name).offset // 4 for name, _, _ in State.RECORD}
    if offsets != {name: at for name, _, at in State.RECORD} or wp.types.type_size_in_bytes(Record) != 4 * State.RECORD_FLOATS:
        raise RuntimeError(f"Record's layout {offsets} does not match State.RECORD")


_check_record_layout()
