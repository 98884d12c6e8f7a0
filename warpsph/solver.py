"""The time stepper: evaluates the rates and advances a State on the model's device.

``Solver.step(state_in, state_out)`` is one explicit midpoint step; ``Solver.advance(a, b,
n)`` runs ``n`` (even) steps swapping ``a`` and ``b`` and leaves the result in ``a``. On CUDA
the double step ``a -> b -> a`` is captured once in a CUDA graph and replayed: the loop
makes no allocation, host copy or synchronisation. The time step lives in a one-element
device array that the host sets between replays (``set_dt``).

Every step starts from a device flag that says whether a real particle is due to move half the
neighbour-list skin from where the list was built by the step's midpoint; only then are the
ghosts found again and the list rebuilt (``wp.capture_if``: a conditional node inside the graph;
`neighbours.py`), and the list then serves both evaluations of the step. The advance that ends
a step sets the flag for the next (`integrate.py`); a state the host wrote gets a check launch
first (the first step of ``step`` and of ``advance``). A skin of 0 rebuilds before every
evaluation.

``midpoint_gradients = "step_start"`` (default "fresh") saves one of the step's four pair loops:
the midpoint evaluation runs no renormalisation pass and reuses the step start's L, K and the
neighbour-side gradients (grad rho of the delta term, the MUSCL slopes), while its rates pass sums
the particle's own grad U (eq. 30, and eq. 45 whole for Riemann-sigma) from the midpoint's
velocities and positions (`rates.rates_kernel`, ``own_gradient``). The lagged terms are the
stabilisation's (and L, which moves with the strain), so the step stays consistent but is first
order in dt in them; docs/results.md has its beam accuracy ('Steppers') and its speed ('Block, NVIDIA H100').

``integrator = "extrapolated"`` (default "midpoint") evaluates the rates once a step instead of
twice: the step's midpoint is extrapolated from the last two states (`integrate.py`). The advance
that ends a step writes the next step's midpoint (into ``mid`` and ``mid_next`` by turns: the rates
pass reads the one it does not write) and tests the list's skin there, where the list is rebuilt
when due. Each ``advance`` call starts with one midpoint step (the history is the call's own, so a
state the host wrote between calls, or a resumed run, starts afresh); docs/results.md has its
accuracy ('Steppers'), speed ('Block, NVIDIA H100') and stability ('Largest stable CFL').

``midpoint_gradients = "previous_step"`` (extrapolated integrator, linear fit) makes the
rates pass the step's only pair loop: it sums M beside the rates and applies L_i after the loop to the
particle's own grad U (eq. 30) and eq. 45's face term, so these are the midpoint's own, while the
gradients the flux reads (the MUSCL slopes and delta's grad rho, of the particle and its neighbours)
are those the previous step's pass wrote (and, under the consistent momentum, the L of its pair weights); it writes the midpoint's own for the next step (`rates.rates_kernel`,
``renormalises``; ``scratch`` and ``scratch_next`` by turns).

The schemes whose flux reads no gradient at all (plain, riemann_p and riemann_sigma without MUSCL,
under the linear fit and the paper's momentum) take that pass at every evaluation, with either
integrator and nothing lagged (``Solver.single_pass``): two pair loops a midpoint step instead of four,
one an extrapolated step. docs/results.md has the accuracy ('Steppers') and the speed ('Block, NVIDIA H100')
of both.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from warpsph.engine.boundary import Ghosts
from warpsph.engine.integrate import Advance, launch_advance, make_advance, make_drift, make_kick
from warpsph.engine.loops import LoopBuild
from warpsph.engine.neighbours import SKIN, Neighbours
from warpsph.engine.rates import can_renormalise, launch_rates, rates_kernel
from warpsph.physics.smoothing import W_numpy
from warpsph.engine.renormalisation import launch_renormalise, renormalise_kernel
from warpsph.schemes.base import Scheme, quadratic_max_cfl, scheme_problems
from warpsph.sim.fields import NEIGHBOUR_GRADIENTS, GradientRecord, PairParams, make_fields
from warpsph.sim.layout import strided_view
from warpsph.sim.model import Model, State


class Scratch:
    """Per-particle work arrays shared by the evaluations (renormalisation outputs).

    Attributes (shape (n,)): ``L``, ``K``, ``grad_rho``, ``grad_p``, ``grad_v_slope``, ``grad_sigma``
    (`fields.NEIGHBOUR_GRADIENTS`), ``grad_v``; ``record``, one ``layout.dtype`` per particle, and ``layout``
    (a `fields.GradientRecord`: what the scheme's flux reads of a neighbour). Those fields are stored in
    ``record``, interleaved, and their arrays are strided views of it; the others are arrays of their own.
    ``grad_v`` (eq. 30) is the ``grad_v_slope`` array itself (the MUSCL slopes of the linear fit) unless
    ``separate_slopes`` (the quadratic fit)."""

    def __init__(self, n, device, layout: GradientRecord = GradientRecord(), separate_slopes: bool = False):
        self.layout = layout
        self.record = wp.zeros(n, dtype=layout.dtype, device=device)
        at = layout.offsets
        for name, _, dtype in NEIGHBOUR_GRADIENTS:
            if name in at:
                view = strided_view(self.record, at[name][0], dtype, (n,), (layout.size,))
            else:
                view = wp.zeros(n, dtype=dtype, device=device)
            setattr(self, name, view)
        self.grad_v = wp.zeros(n, dtype=wp.mat22, device=device) if separate_slopes else self.grad_v_slope


class Rates:
    """Time derivatives of one evaluation: D rho/Dt, DU/Dt, DS/Dt, Dp/Dt."""

    def __init__(self, n, device):
        self.drho = wp.zeros(n, dtype=float, device=device)
        self.dv = wp.zeros(n, dtype=wp.vec2, device=device)
        self.dS = wp.zeros(n, dtype=wp.mat22, device=device)
        self.dp = wp.zeros(n, dtype=float, device=device)


MIDPOINT_GRADIENTS = ("fresh", "step_start", "previous_step")
#: two evaluations of the rates a step, or one (the extrapolated midpoint, the leapfrog; module docstring)
INTEGRATORS = ("midpoint", "extrapolated", "leapfrog")

#: ``lanes=None`` on CUDA: (below this many real particles, lanes per particle), the first that applies;
#: one thread each above the last. Measured on an H100 (2026-12-15), delta and
#: riemann_sigma+test1: best 8 (16 for delta) at 5 060 particles, 4 at 20 120, 2 at 50 000, 1 at
#: 200 000 and 1 M; the bounds between are placed, not measured.
LANES_BY_SIZE = ((10_000, 8), (32_768, 4), (100_000, 2))


def option_problems(scheme: str, muscl: str = "none", gradient: str = "linear", momentum: str = "paper",
                    integrator: str = "midpoint", midpoint_gradients: str = "fresh", cfl: float | None = None) -> list:
    """Every reason the solver options do not combine, one line each, worded with the case keys: the
    scheme's (`schemes.scheme_problems`), the stepper's (module docstring) and, given ``cfl``, the quadratic
    fit's measured Courant limit. The one copy of these rules: the case check lists them, `Solver` raises them
    (without the Courant limit, which a stability study may exceed)."""
    problems = scheme_problems(scheme, muscl, gradient, momentum)
    if integrator not in INTEGRATORS:
        return problems + [f"solver.integrator = {integrator!r} is unknown; choose one of {', '.join(INTEGRATORS)}"]
    if midpoint_gradients not in MIDPOINT_GRADIENTS:
        return problems + [f"solver.midpoint_gradients = {midpoint_gradients!r} is unknown; choose one of "
                           f"{', '.join(MIDPOINT_GRADIENTS)}"]
    if integrator == "leapfrog":
        if momentum != "consistent":
            problems.append("solver.integrator = 'leapfrog' takes solver.momentum = 'consistent' (its drift is the "
                            "renormalised grad U of the strain rate and the continuity)")
        if midpoint_gradients != "fresh":
            problems.append("solver.midpoint_gradients applies to the midpoint steppers; solver.integrator = "
                            "'leapfrog' takes 'fresh'")
    if integrator == "extrapolated" and midpoint_gradients == "step_start":
        problems.append("solver.midpoint_gradients = 'step_start' needs solver.integrator = 'midpoint' (it reuses the "
                        "gradients of a step's first evaluation; the extrapolated integrator evaluates once a step)")
    if midpoint_gradients == "previous_step":
        if integrator != "extrapolated":
            problems.append("solver.midpoint_gradients = 'previous_step' needs solver.integrator = 'extrapolated' (it "
                            "takes the gradients of the previous step's one evaluation)")
        elif gradient != "linear":
            problems.append("solver.midpoint_gradients = 'previous_step' takes solver.gradient = 'linear' (the "
                            "quadratic fit's K_i enters the pair weight; solver.formulation = 'paper' has it)")
    if cfl is not None and gradient == "quadratic" and cfl > quadratic_max_cfl(integrator):
        limit = quadratic_max_cfl(integrator)
        stepper = f" and solver.integrator = {integrator!r}"
        problems.append(f"solver.cfl = {cfl} is above {limit}, the measured stability limit with solver.gradient = "
                        f"'quadratic'{stepper} (docs/results.md)")
    return problems


def single_pass(scheme: Scheme) -> bool:
    """Whether `Solver` evaluates ``scheme`` in one pair loop (`Solver.single_pass`)."""
    return not scheme.record.names and can_renormalise(scheme)  # the consistent momentum's record holds L


def default_lanes(device, n_real: int) -> int:
    """Threads per particle in the pair loops when the caller does not choose: one on the CPU."""
    if not wp.get_device(device).is_cuda:
        return 1
    return next((lanes for below, lanes in LANES_BY_SIZE if n_real < below), 1)


def one_material_loops(n_materials: int, is_cuda: bool) -> bool:
    """Whether a Solver builds the pair loops of one material (`LoopBuild.one_material`): on CUDA, for a
    model of a single material; the CPU keeps the general loops, with which riemann_sigma+test1's rates pass
    measured faster there (the one-material pass took 16 % longer)."""
    return n_materials == 1 and is_cuda


def compile_pair_loops(plans, device, max_workers: int = 8, stored: bool = False, step_start: bool = False,
                       previous_step: bool = False):
    """Compile and load the two pair-loop kernels of each (scheme, LoopBuild) in ``plans`` (fused
    stepper; ``stored``: also the rates pass that stores its rates, as ``Solver.evaluate`` without
    an advance launches it; ``step_start``: also the midpoint's rates pass of ``midpoint_gradients =
    "step_start"``; ``previous_step``: also the rates pass that renormalises, of ``"previous_step"``, for the
    schemes it serves) in parallel threads, e.g. before a benchmark sweep builds many Solvers (each
    otherwise compiles its own, one after the other, at its first step)."""
    device = wp.get_device(device)
    by_block = {}
    for scheme, build in plans:
        block = build.block_dim if device.is_cuda or (build.lanes > 1 and wp.config.enable_cpu_blocks) else None
        if single_pass(scheme):
            kernels = [rates_kernel(scheme, build, fused, renormalises=True) for fused in (True, False)[: 1 + stored]]
        else:
            kernels = [renormalise_kernel(scheme, build), rates_kernel(scheme, build, True)]
            if stored:
                kernels.append(rates_kernel(scheme, build, False))
            if step_start:
                kernels.append(rates_kernel(scheme, build, True, True))
            if previous_step and can_renormalise(scheme):
                kernels.append(rates_kernel(scheme, build, True, renormalises=True))
        for k in kernels:
            by_block.setdefault(block, {})[id(k.module)] = k.module
    for block, modules in by_block.items():
        wp.force_load(device=device, modules=list(modules.values()), block_dim=block, max_workers=max_workers)


class Solver:
    def __init__(self, model: Model, scheme: Scheme, *, alpha: float = 0.5, delta: float = 0.1,
                 cfl: float = 0.3, bounds=None, use_graph: bool | None = None, skin: float = SKIN,
                 lanes: int | None = None, fused: bool = True, fast_math: bool = False,
                 max_registers: int | None = None, midpoint_gradients: str = "fresh",
                 integrator: str = "midpoint", artificial_stress: float = 0.0):
        problems = option_problems(scheme.name, scheme.muscl, scheme.gradient, scheme.momentum, integrator,
                                   midpoint_gradients)
        if not fused and integrator == "leapfrog":
            problems.append("the leapfrog's passes are fused (its kick and drift are in the pair loops)")
        if not artificial_stress >= 0.0:
            problems.append(f"solver.artificial_stress = {artificial_stress} must be >= 0 (0: none)")
        if problems:
            raise ValueError("; ".join(problems))
        if artificial_stress > 0.0:  # the scheme's kernels with the term (`Scheme.artificial_stress`)
            scheme = dataclasses.replace(scheme, artificial_stress=True)
        #: "midpoint": two evaluations of the rates a step; "extrapolated", "leapfrog": one (module docstring)
        self.integrator = integrator
        self.model = model
        self.scheme = scheme
        #: "fresh": every evaluation runs the renormalisation pass; "step_start": the midpoint reuses the step
        #: start's L, K and neighbour-side gradients; "previous_step": one pair loop a step (module docstring)
        self.midpoint_gradients = midpoint_gradients
        self.cfl = float(cfl)
        d = model.device
        x0 = model.x0.numpy()
        lo, hi = (x0.min(axis=0), x0.max(axis=0)) if bounds is None else bounds
        if lanes is None:
            lanes = default_lanes(d, model.n_real)
        #: how the pair loops are built: lanes (threads per particle), fast math, register cap (ValueError if
        #: bad), and on CUDA whether the model has one material (the loops then read no material at j; on the
        #: CPU they measured slower for riemann_sigma+test1: see one_material_loops)
        self.build = LoopBuild(int(lanes), bool(fast_math), max_registers,
                               one_material_loops(len(model.material_list), d.is_cuda))
        if not d.is_cuda and not wp.config.enable_cpu_blocks:  # a CPU block is one thread: it would do every lane's work
            self.build = dataclasses.replace(self.build, lanes=1)
        self.neighbours = nb = Neighbours(model.n_total, model.n_real, model.h, lo, hi, d, skin,
                                          particle_major=self.lanes > 1)
        self.ghosts = Ghosts(model, nb.park)
        nb.ghost_count = self.ghosts.count  # the grid bins the live ghost slots only
        nb.use_walls(model, self.ghosts.wall_of)
        self.scratch = Scratch(model.n_total, d, scheme.record, scheme.gradient == "quadratic")
        #: under "previous_step" the record the rates pass writes while it reads ``scratch``'s, by turns
        self.scratch_next = (Scratch(model.n_total, d, scheme.record)
                             if midpoint_gradients == "previous_step" and not single_pass(scheme) else None)
        self.rates = Rates(model.n_total, d)
        self.mid = State(model.n_total, d)
        #: the extrapolated integrator's second midpoint buffer (module docstring)
        self.mid_next = State(model.n_total, d) if integrator == "extrapolated" else None
        self.dt = wp.zeros(1, dtype=float, device=d)
        self.prm = PairParams()
        self.prm.h, self.prm.radius = model.h, self.neighbours.radius
        self.prm.alpha, self.prm.delta = float(alpha), float(delta)
        self.prm.stress_eps = float(artificial_stress)
        self.prm.inv_w_dx = 1.0 / float(W_numpy(np.array([model.dx]), model.h)[0])
        self._fields = {}
        self._advances = {}
        self.fused = bool(fused)  #: advance inside the rates pass (see step)
        self.use_graph = d.is_cuda if use_graph is None else bool(use_graph and d.is_cuda)
        self._graphs = {}
        #: rebuild the list only when due; a graph without conditional nodes (CUDA < 12.4) rebuilds every evaluation
        self._conditional = not self.use_graph or wp.is_conditional_graph_supported()
        self.max_cl = max(m.cl for m in model.material_list)
        self._rebuild(model.state(), allocate=True)

    @property
    def single_pass(self) -> bool:
        """Whether every evaluation is the rates pass alone, which renormalises (`rates.rates_kernel`,
        ``renormalises``): the scheme's flux reads no gradient (plain, riemann_p and riemann_sigma without
        MUSCL, under the linear fit and the paper's momentum), so the pass sums what the renormalisation
        pass would give it, with nothing lagged, and the step runs half the pair loops."""
        return single_pass(self.scheme)

    @property
    def pair_loops_per_step(self) -> int:
        """Pair-loop launches of a step (besides a list rebuild): 4 for the midpoint with fresh gradients,
        3 with step_start, 2 with one pass an evaluation (`single_pass`) or for the extrapolated integrator,
        1 for it with one pass (previous_step, or `single_pass`); 2 for the leapfrog (and a call of ``advance`` one
        renormalisation pass to start and one rates pass to end)."""
        passes = 1 if self.single_pass or self.midpoint_gradients == "previous_step" else 2
        if self.integrator in ("extrapolated", "leapfrog"):
            return passes
        return 2 * passes - int(self.midpoint_gradients == "step_start" and not self.single_pass)

    @property
    def lanes(self) -> int:
        """Threads per particle in the pair loops (`loops.launch_pairs`)."""
        return self.build.lanes

    def _rebuild(self, state: State, allocate: bool = False, serves_midpoint: bool = True):
        """Ghost slots and neighbour list at the positions of ``state`` (``allocate``: also size the
        list); ``serves_midpoint``: the list must serve the step's midpoint too, which
        `Neighbours.verify_half_step` tests (not when the midpoint is rebuilt itself)."""
        nb, m = self.neighbours, self.model
        self.ghosts.find(state, nb.radius + 0.5 * nb.skin)
        self.ghosts.fill(state, self.scheme)
        (nb.allocate if allocate else nb.build)(state.x)
        if serves_midpoint:
            nb.verify_half_step(state.v, m.kind, m.v_prescribed, self.dt)

    # -- one evaluation of the rates --------------------------------------------------
    def fields(self, state: State, scratch: Scratch | None = None):
        scratch = self.scratch if scratch is None else scratch
        key = (id(state), id(scratch))
        if key not in self._fields:
            self._fields[key] = (state, make_fields(state, self.model, scratch))
        return self._fields[key][1]

    def _advance(self, base: State, evaluated: State, factor: float, out: State, next_midpoint: State | None = None):
        key = (id(base), id(evaluated), factor, id(out), id(next_midpoint))
        if key not in self._advances:
            adv = make_advance(self.model, base, evaluated.v, self.dt, factor, out, self.neighbours,
                               end_of_step=factor == 1.0, next_midpoint=next_midpoint)
            self._advances[key] = (base, evaluated, out, next_midpoint, adv)  # the states kept alive: ids unique
        return self._advances[key][-1]

    def evaluate(self, state: State, advance: Advance | None = None, check: bool = True, midpoint: bool = False,
                 extrapolated: bool = False, records: tuple | None = None):
        """The rates of ``state`` into ``self.rates``; or, given ``advance``, the advanced state
        written straight from the rates pass (fused). ``check=False``: the list's flag is already
        up to date for ``state`` (an advance of this solver wrote it). ``midpoint``: ``state`` is a
        step's midpoint, which the list built or kept at the step's start serves (no test; a skin
        of 0 rebuilds). ``extrapolated``: ``state`` is an extrapolated midpoint, whose extrapolation
        set the list's flag for ``state`` itself; a rebuild then serves this evaluation alone. ``records``:
        (read, write) `Scratch` pair of a rates pass that renormalises (``midpoint_gradients =
        "previous_step"``): it reads the gradients of read and writes ``state``'s into write. A scheme that
        reads no gradient (``single_pass``) always evaluates in that one pass."""
        m, nb = self.model, self.neighbours
        rebuilt = not self._conditional or (midpoint and nb.skin == 0)  # every evaluation rebuilds
        if rebuilt:
            self._rebuild(state, serves_midpoint=False)
        elif extrapolated:
            wp.capture_if(nb.flag, on_true=self._rebuild, state=state, serves_midpoint=False)
        elif not midpoint:
            if check:
                nb.check(state.x, state.v, m.kind, m.v_prescribed, self.dt)
            wp.capture_if(nb.flag, on_true=self._rebuild, state=state)
        single = self.single_pass
        lagged = midpoint and self.midpoint_gradients == "step_start" and not single
        self.ghosts.fill(state, self.scheme)
        # the record the pass reads, and the one it writes (None: the renormalisation pass writes the read one
        # first); a single pass reads and writes no gradient, so its record is scratch's either way
        if single or records is None:
            records = (self.scratch, self.scratch if single else None)
        read, write = records
        f = self.fields(state, read)
        if not lagged and write is None:
            launch_renormalise(self.scheme, nb, f, m.h, m.n_real, m.device, self.build)
        if (not lagged or rebuilt) and not single:  # a rebuild may have given the ghost slots other sources
            self.ghosts.mirror(f)
        launch_rates(self.scheme, nb, f, read.record, self.prm, m.kind, m.body_force, self.rates, m.n_real,
                     m.device, self.build, advance, own_gradient=lagged,
                     out=None if write is None else self.fields(state, write))

    # -- time stepping ---------------------------------------------------------------
    def step(self, state_in: State, state_out: State, check: bool = True, next_midpoint: State | None = None):
        """One midpoint step; ``fused`` (default) advances inside the rates pass, else the rates
        are stored and a separate launch advances. ``check=False``: ``state_in`` was written by
        this solver's previous midpoint step (its advance set the list's flag for this step; after an
        extrapolated ``advance`` the flag is that of another state). ``next_midpoint``: the end of
        the step also writes the extrapolated integrator's next midpoint there. The leapfrog's is one
        step from and to synchronised states (its start, step and end: `leapfrog_step`)."""
        if self.integrator == "leapfrog":
            self.leapfrog_start(state_in, check)
            self.leapfrog_step(state_in, state_out, first=True)
            self.leapfrog_end(state_out)
            return
        for evaluated, factor, out in ((state_in, 0.5, self.mid), (self.mid, 1.0, state_out)):
            adv = self._advance(state_in, evaluated, factor, out, next_midpoint if factor == 1.0 else None)
            midpoint = evaluated is self.mid
            if self.fused:
                self.evaluate(evaluated, adv, check, midpoint)
            else:
                self.evaluate(evaluated, check=check, midpoint=midpoint)
                launch_advance(self.scheme, self.model, adv, self.rates)

    def extrapolated_step(self, state_in: State, state_out: State, mid: State, next_midpoint: State):
        """One step of the extrapolated midpoint (`integrate.py`): the rates of ``mid``, which the step
        before wrote, advance ``state_in`` into ``state_out``; the advance writes the next step's
        midpoint into ``next_midpoint`` and tests the list's skin there."""
        adv = self._advance(state_in, mid, 1.0, state_out, next_midpoint)
        records = None
        if self.scratch_next is not None:  # "previous_step": the evaluation of mid_next reads scratch, mid's the other
            records = ((self.scratch, self.scratch_next) if mid is self.mid_next
                       else (self.scratch_next, self.scratch))
        if self.fused:
            self.evaluate(mid, adv, extrapolated=True, records=records)
        else:
            self.evaluate(mid, extrapolated=True, records=records)
            launch_advance(self.scheme, self.model, adv, self.rates)

    # -- the leapfrog (integrate.py) ---------------------------------------------------
    def _list_at(self, state: State, check: bool):
        """The neighbour list for an evaluation at ``state``'s positions, rebuilt where due (``check``: test them
        first; else the advance that wrote them set the flag)."""
        m, nb = self.model, self.neighbours
        if not self._conditional:
            self._rebuild(state, serves_midpoint=False)
            return
        if check:
            nb.check(state.x, state.v, m.kind, m.v_prescribed, self.dt)
        wp.capture_if(nb.flag, on_true=self._rebuild, state=state, serves_midpoint=False)

    def _kick(self, state: State, first: bool, sync: bool, out: State):
        key = ("kick", id(state), first, sync, id(out))
        if key not in self._advances:
            k = make_kick(self.model, state, state.v if first else self.mid.v, first, sync, self.dt, self.mid,
                          out.v, self.neighbours)
            self._advances[key] = (state, out, k)  # the states kept alive: ids unique
        return self._advances[key][-1]

    def _drift(self, out: State):
        key = ("drift", id(out))
        if key not in self._advances:
            self._advances[key] = (out, make_drift(self.model, self.mid, self.dt, out))
        return self._advances[key][-1]

    def _renormalise(self, state: State, drift=None):
        m = self.model
        self.ghosts.fill(state, self.scheme)
        f = self.fields(state)
        launch_renormalise(self.scheme, self.neighbours, f, m.h, m.n_real, m.device, self.build, drift)
        self.ghosts.mirror(f)

    def _kick_pass(self, state: State, kick):
        m = self.model
        if kick.first == 0:  # the first step's state was filled for its renormalisation pass
            self.ghosts.fill(state, self.scheme)
        launch_rates(self.scheme, self.neighbours, self.fields(state), self.scratch.record, self.prm, m.kind,
                     m.body_force, self.rates, m.n_real, m.device, self.build, kick, leapfrog=True)

    def leapfrog_start(self, state: State, check: bool = True):
        """The renormalisation pass of a synchronised ``state`` that the first `leapfrog_step` of an ``advance``
        call kicks from (``check``: test the list at its positions)."""
        self._list_at(state, check)
        self._renormalise(state)

    def leapfrog_step(self, state_in: State, state_out: State, first: bool):
        """One leapfrog step (`integrate.py`): the rates pass of ``state_in`` kicks and drifts into ``mid``, the
        renormalisation pass of ``mid`` drifts into ``state_out``. ``first``: ``state_in`` holds the synchronised
        velocity (`leapfrog_start` ran); else the half-step velocity (as ``mid``)."""
        self._kick_pass(state_in, self._kick(state_in, first, False, state_out))
        self._list_at(self.mid, check=False)  # the kick tested the skin at mid's positions
        self._renormalise(self.mid, self._drift(state_out))

    def leapfrog_end(self, state: State):
        """Synchronise ``state``'s velocity, v^n = v^{n-1/2} + dt/2 B^n (the rates pass of ``state``)."""
        self._kick_pass(state, self._kick(state, False, True, state))
        wp.copy(state.v, self.mid.v, count=self.model.n_real)

    def _double_step(self, a: State, b: State, first: bool, check: bool):
        """a -> b -> a: two steps of the integrator; ``first``: the first two of an ``advance`` call
        (the extrapolated integrator's first is a midpoint step, which has no history to need; it
        writes the second step's midpoint)."""
        if self.integrator == "midpoint":
            self.step(a, b, check=check)
            self.step(b, a, check=False)
            return
        if self.integrator == "leapfrog":
            if first:
                self.leapfrog_start(a, check)
            self.leapfrog_step(a, b, first)
            self.leapfrog_step(b, a, False)
            return
        m1, m2 = self.mid, self.mid_next
        if first:
            self.step(a, b, check=check, next_midpoint=m2)
        else:
            self.extrapolated_step(a, b, m1, m2)
        self.extrapolated_step(b, a, m2, m1)

    def set_dt(self, dt: float):
        self.dt.fill_(float(dt))

    def stable_dt(self, state: State) -> float:
        """Acoustic CFL limit cfl h / (max c_l + max |U|) (reads the velocities back)."""
        v = state.v.numpy()[: self.model.n_real]
        vmax = float(np.sqrt((v.astype(np.float64) ** 2).sum(axis=1).max(initial=0.0)))
        return self.cfl * self.model.h / (self.max_cl + vmax)

    def advance(self, a: State, b: State, n_steps: int, synchronise: bool = True):
        """Run ``n_steps`` (even) steps; the result is in ``a`` (``b`` is scratch). ``synchronise=False`` (the
        leapfrog): leave ``a`` with the half-step velocity, for `_double_step` calls to go on from (a run's pieces
        of one chunk); `leapfrog_end` then synchronises it."""
        if n_steps % 2:
            raise ValueError("advance() takes an even number of steps")
        pairs = n_steps // 2
        if not self.use_graph:
            for k in range(pairs):
                self._double_step(a, b, first=k == 0, check=k == 0)
            if self.integrator == "leapfrog" and synchronise:
                self.leapfrog_end(a)
            return
        kinds = (True,) if self.integrator == "midpoint" else (True, False)  # the first double step, the rest
        keys = [(id(a), id(b), first) for first in kinds]
        if keys[0] not in self._graphs:
            self._warm_up(a)
            for key in keys:
                with wp.ScopedCapture(device=self.model.device) as cap:
                    self._double_step(a, b, first=key[2], check=False)
                self._graphs[key] = cap.graph
        graphs = [self._graphs[key] for key in keys]
        m = self.model  # the host may have written a since the last replay: test it
        self.neighbours.check(a.x, a.v, m.kind, m.v_prescribed, self.dt)
        for k in range(pairs):
            wp.capture_launch(graphs[min(k, len(graphs) - 1)])
        if self.integrator == "leapfrog" and synchronise:
            self.leapfrog_end(a)

    def _warm_up(self, like: State):
        """Compile and load every kernel (capture cannot) on throw-away copies of ``like``."""
        s1, s2 = State(self.model.n_total, self.model.device), State(self.model.n_total, self.model.device)
        s1.assign(like)
        self.neighbours.flag.fill_(1)  # the rebuild kernels too, which the graph may not run
        if self.integrator == "extrapolated":
            self._double_step(s1, s2, first=True, check=True)
        elif self.integrator == "leapfrog":
            self._double_step(s1, s2, first=True, check=True)
            self._double_step(s1, s2, first=False, check=False)
            self.leapfrog_end(s1)
        else:
            self.step(s1, s2)
        wp.synchronize_device(self.model.device)
        self._fields = {k: v for k, v in self._fields.items() if k[0] not in (id(s1), id(s2))}
        self._advances = {k: v for k, v in self._advances.items() if not any(x is s1 or x is s2 for x in v[:-1])}
