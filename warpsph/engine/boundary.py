"""Ghost-particle walls (eq. 49-52), found at every rebuild of the neighbour list and
filled before every evaluation of the rates.

Each wall is a line through ``point`` with inward unit normal ``n``. Every real particle
closer to a wall than the support radius 2h (plus half the list skin, `neighbours.py`) gets a
ghost slot (atomic counter) holding its mirror image x_g = x_i - 2 ((x_i - x_S) . n) n with

* velocity: free-slip mirror ``u_g = u_i + 2 ((u_S - u_i) . n) n`` (eq. 49 as printed) or
  no-slip ``u_g = 2 u_S - u_i`` (per wall, ``Wall.no_slip``);
* density: eq. 50 with the hydrostatic sign, ``rho_g = rho_i exp(+(f - a_S) . n (x_g - x_i) . n / c0^2)``,
  with the body force f and wall acceleration a_S = 0 (walls move at constant velocity), and
  the pressure from the EOS. The paper prints a minus sign, which makes a ghost below a bottom
  wall lighter than its source; hydrostatics, c0^2 d rho = rho (f - a_S) . dx, makes it heavier
  (SPEC 5 asks for the hydrostatic-consistent density; tested in tests/unit/test_ghosts.py); under a stress-pressure scheme (Riemann-sigma) ``p_g = p_i``;
* deviatoric stress: at a no-slip wall (the clamp) ``S_g = S_i`` (eq. 51), hence ``sigma_g = sigma_i``
  (eq. 52); at a free-slip wall, a plane of symmetry, the mirror image ``S_g = R S_i R`` (the shear
  stress across the plane changes sign). With eq. 51 there, the half wedge of Riemann-sigma + test1
  drifted from the full one (H/dx = 2, 0.4 ms: keel pressure 0.8 MPa rms, mid-span deflection 1.9 %),
  its interface velocities reading the traction jump; with the image they agree to float32 rounding.

After the renormalisation pass the ghosts also receive the mirrored gradients of their
sources (needed by the delta term and MUSCL on the neighbour side): with R = I - 2 n n^T,
L_g = R L_i R and K_g = R K_i T (T maps the quadratic terms q(d) to q(R d)) for the
consistent momentum sum, grad phi_g = R grad phi_i for scalars, grad U_g = R (grad U_i) R (free-slip) or
-(grad U_i) R (no-slip), and grad sigma_g = (grad sigma_i) R (no-slip) or, row by row, the components
of R sigma R with each gradient mirrored (free-slip).
Unused slots have zero mass (they contribute nothing) and sit at a parking position.

A wall mirrors the particles of its ``materials`` only, and its ghosts enter the neighbour lists of the
particles of its ``acts_on`` only (`sim.model.Wall`; the list build filters them, `neighbours.py`): a clamp
of the plate in water is the plate's alone.
"""

from __future__ import annotations

import functools

import warp as wp

from warpsph.physics.stress import eos_pressure
from warpsph.sim.fields import Fields
from warpsph.sim.model import MaterialProps

wp.set_module_options({"enable_backward": False})  # no adjoints: nothing differentiates the step


@wp.kernel
def find_ghosts(x: wp.array(dtype=wp.vec2), material: wp.array(dtype=wp.int32), wall_point: wp.array(dtype=wp.vec2),
                wall_normal: wp.array(dtype=wp.vec2), wall_mirrors: wp.array(dtype=wp.int32),
                n_walls: int, radius: float, capacity: int,
                count: wp.array(dtype=wp.int32), source: wp.array(dtype=wp.int32), wall_of: wp.array(dtype=wp.int32)):
    i = wp.tid()
    for w in range(n_walls):
        dist = wp.dot(x[i] - wall_point[w], wall_normal[w])
        mirrored = ((wall_mirrors[w] >> material[i]) & 1) == 1
        # dist > 0: the mirror of a particle on the wall would sit on the particle (r = 0 gives the pair
        # loops 0 / 0), and it would add nothing there, the smoothing gradient vanishing at r = 0
        if mirrored and dist > 0.0 and dist < radius:
            slot = wp.atomic_add(count, 0, 1)
            if slot < capacity:
                source[slot] = i
                wall_of[slot] = w


@functools.cache
def fill_kernel(stress_pressure: bool):
    @wp.kernel(module="unique", module_options={"enable_backward": False})
    def fill_ghosts(
        count: wp.array(dtype=wp.int32), source: wp.array(dtype=wp.int32), wall_of: wp.array(dtype=wp.int32),
        n_real: int, park: wp.vec2, body_force: wp.vec2,
        wall_point: wp.array(dtype=wp.vec2), wall_normal: wp.array(dtype=wp.vec2),
        wall_velocity: wp.array(dtype=wp.vec2), wall_no_slip: wp.array(dtype=wp.int32),
        x: wp.array(dtype=wp.vec2), v: wp.array(dtype=wp.vec2), rho: wp.array(dtype=float),
        p: wp.array(dtype=float), S: wp.array(dtype=wp.mat22),
        mass: wp.array(dtype=float), material: wp.array(dtype=wp.int32), materials: wp.array(dtype=MaterialProps),
    ):
        g = wp.tid()
        k = n_real + g
        if g >= wp.min(count[0], source.shape[0]):
            mass[k] = 0.0
            x[k] = park
            v[k] = wp.vec2()
            rho[k] = 1.0
            p[k] = 0.0
            S[k] = wp.mat22()
            return
        i = source[g]
        w = wall_of[g]
        n = wall_normal[w]
        dist = wp.dot(x[i] - wall_point[w], n)
        x[k] = x[i] - 2.0 * dist * n
        uS = wall_velocity[w]
        if wall_no_slip[w] == 1:
            v[k] = 2.0 * uS - v[i]
        else:
            v[k] = v[i] + 2.0 * wp.dot(uS - v[i], n) * n
        m = materials[material[i]]
        # eq. 50 with the hydrostatic sign, (x_g - x_i) . n = -2 dist, wall acceleration zero
        rg = rho[i] * wp.exp(-2.0 * dist * wp.dot(body_force, n) / (m.c0 * m.c0))
        rho[k] = rg
        if wp.static(stress_pressure) and m.fluid == 0:
            p[k] = p[i]
        else:
            p[k] = eos_pressure(rg, m)
        if wall_no_slip[w] == 1:
            S[k] = S[i]  # eq. 51, the clamp's
        else:  # the mirror image of a symmetry plane: sigma_g = R sigma_i R
            R = wp.identity(n=2, dtype=float) - 2.0 * wp.outer(n, n)
            S[k] = R * S[i] * R
        mass[k] = mass[i]
        material[k] = material[i]

    return fill_ghosts


@wp.kernel
def mirror_gradients(count: wp.array(dtype=wp.int32), source: wp.array(dtype=wp.int32), wall_of: wp.array(dtype=wp.int32),
                     n_real: int, wall_normal: wp.array(dtype=wp.vec2), wall_no_slip: wp.array(dtype=wp.int32), f: Fields):
    g = wp.tid()
    if g >= wp.min(count[0], source.shape[0]):
        return
    k = n_real + g
    i = source[g]
    n = wall_normal[wall_of[g]]
    R = wp.identity(n=2, dtype=float) - 2.0 * wp.outer(n, n)
    a = R[0, 0]
    b = R[0, 1]
    c = R[1, 1]
    T = wp.mat33(a * a, 2.0 * a * b, b * b, a * b, a * c + b * b, b * c, b * b, 2.0 * b * c, c * c)  # q(R d) = T q(d)
    f.L[k] = R * f.L[i] * R
    f.K[k] = R * f.K[i] * T
    f.grad_rho[k] = R * f.grad_rho[i]
    f.grad_p[k] = R * f.grad_p[i]
    # a ghost's own grad U (f.grad_v; the slopes' array itself under the linear fit) is read by no loop, which
    # runs over real particles only: its neighbours read the slopes
    if wall_no_slip[wall_of[g]] == 1:
        f.grad_v_slope[k] = -(f.grad_v_slope[i] * R)
        f.grad_sigma[k] = f.grad_sigma[i] * R
    else:
        f.grad_v_slope[k] = R * f.grad_v_slope[i] * R
        # the components of sigma_g = R sigma_i R (rows xx, yy, xy, zz), each gradient mirrored
        M = wp.mat44(a * a, b * b, 2.0 * a * b, 0.0, b * b, c * c, 2.0 * b * c, 0.0, a * b, b * c, a * c + b * b, 0.0,
                     0.0, 0.0, 0.0, 1.0)
        f.grad_sigma[k] = M * f.grad_sigma[i] * R


class Ghosts:
    """Ghost slots of a model and the launches that refresh them."""

    def __init__(self, model, park):
        self.model = model
        self.park = park
        d = model.device
        cap = max(model.ghost_capacity, 1)
        self.count = wp.zeros(1, dtype=wp.int32, device=d)
        self.source = wp.zeros(cap, dtype=wp.int32, device=d)
        self.wall_of = wp.zeros(cap, dtype=wp.int32, device=d)

    @property
    def active(self) -> bool:
        return self.model.ghost_capacity > 0 and self.model.n_walls > 0

    def find(self, state, radius: float):
        """Give a ghost slot to every real particle of ``state`` within ``radius`` of a wall.

        Runs when the neighbour list is rebuilt, with ``radius`` = 2h + skin/2: until the next
        rebuild no particle comes closer to a wall than 2h without already having its slot.
        A ghost whose source is beyond 2h has no real particle within 2h and adds nothing."""
        m = self.model
        if not self.active:
            return
        self.count.zero_()
        wp.launch(find_ghosts, dim=m.n_real,
                  inputs=[state.x, m.material, m.wall_point, m.wall_normal, m.wall_mirrors, m.n_walls, float(radius),
                          m.ghost_capacity,
                          self.count, self.source, self.wall_of], device=m.device)

    def fill(self, state, scheme):
        """Fill the ghost slots from their sources' current values (before every evaluation)."""
        m = self.model
        if not self.active:
            return
        wp.launch(fill_kernel(scheme.stress_pressure), dim=m.ghost_capacity,
                  inputs=[self.count, self.source, self.wall_of, m.n_real, self.park, wp.vec2(*m.body_force),
                          m.wall_point, m.wall_normal, m.wall_velocity, m.wall_no_slip,
                          state.x, state.v, state.rho, state.p, state.S, m.mass, m.material, m.materials],
                  device=m.device)

    def mirror(self, fields: Fields):
        m = self.model
        if not self.active:
            return
        wp.launch(mirror_gradients, dim=m.ghost_capacity,
                  inputs=[self.count, self.source, self.wall_of, m.n_real, m.wall_normal, m.wall_no_slip, fields],
                  device=m.device)

    def overflow(self) -> int:
        """Ghosts requested beyond the capacity at the last refresh (host sync; call rarely)."""
        if not self.active:
            return 0
        return max(0, int(self.count.numpy()[0]) - self.model.ghost_capacity)
