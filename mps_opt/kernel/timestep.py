"""One semi-implicit MPS time step (Koshizuka & Oka 1996), as a short list of stages.

neighbours -> number density n^k -> viscosity (explicit, or implicit: kernel.viscosity) + gravity (u*, r*) ->
collision -> n* and free surface -> PPE (source term, assembly, solve) -> clip p < 0 -> pressure gradient,
correction -> particle shifting.
The step is a pure function of (state, setup, dt): it returns a new state and a StepInfo."""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from . import higher_order as ho
from . import operators as ops
from .neighbours import build_lists, max_displacement
from .particles import FLUID
from .pressure_poisson import assemble_pressure_poisson
from .shifting import shift_displacement
from .solvers import SOLVERS
from .solver_choice import AUTO, resolve_solver
from .source_terms import SourceInputs
from .viscosity import implicit_viscous_step
from .weights import lattice_constants

STAGES = ("neighbours", "explicit", "collision", "density_surface", "ppe_assemble", "ppe_solve", "correct",
          "shifting", "viscous")
"""Stage timing keys; "viscous" is the implicit viscous step (kernel.viscosity), 0 with the explicit scheme."""


@dataclass(frozen=True)
class KernelSetup:
    """Resolved numerical constants of one run (SI units; radii in m). Built once from the config."""

    dim: int
    l0: float
    rho: float
    nu: float
    gravity: np.ndarray
    re_n: float
    re_grad: float
    re_lap: float
    n0_n: float
    n0_grad: float
    n0_lap: float
    lam_lap: float
    surface_threshold: float
    surface_asymmetry: float
    collision_distance: float
    restitution: float
    shifting: float
    shifting_cap: float
    source: object
    solver: str
    tolerance: float
    max_iterations: int
    unanchored_boost: float
    skin: float
    gradient_correction: str = "all"
    aggregate_size: float = 0.0
    max_aggregates: int = 0
    near_surface_tension: bool = True
    surface_correction: str = "gradient"
    ppe_gain: float = 1.0
    pressure_gradient: str = "mps"
    hs_lattice_sum: float = 0.0
    """Sum of re/r over the perfect lattice at re_n (dimensionless; renormalises the HS divergence)."""
    implicit_viscosity: object = None
    """kernel.viscosity.ImplicitViscosity: backward-Euler viscous step with its rheology; None = explicit nu."""
    period: tuple = ()
    """Periodic box lengths (m) per axis, 0 = not periodic; () = none (kernel.neighbours.build_lists: y, z only)."""

    @property
    def periodic(self):
        """`period` as the operators take it: a float array, or None when no axis is periodic (no cost)."""
        return np.asarray(self.period, dtype=np.float64) if any(p > 0.0 for p in self.period) else None

    @property
    def lap_coef(self) -> float:
        """2d/(lambda n0) of the Laplacian radius (1/m^2)."""
        return 2.0 * self.dim / (self.lam_lap * self.n0_lap)

    @property
    def list_radius(self) -> float:
        return max(self.re_n, self.re_grad, self.re_lap) + self.skin

    @property
    def short_radius(self) -> float:
        """Radius of the second list used by the number-density/gradient/collision/shifting operators."""
        return max(self.re_n, self.re_grad) + self.skin

    @classmethod
    def from_lattice(cls, dim, l0, re_n, re_grad, re_lap, **kw) -> "KernelSetup":
        """Take n0 and lambda from the perfect lattice of spacing l0 (radii given in units of l0); the PPE
        solver `auto` and an unset tolerance are resolved here, by dimension (kernel.solver_choice)."""
        cn = lattice_constants(re_n, dim, l0)
        cg = lattice_constants(re_grad, dim, l0)
        cl = lattice_constants(re_lap, dim, l0)
        kw["solver"], kw["tolerance"] = resolve_solver(kw.get("solver", AUTO), kw.get("tolerance"), dim)
        consistent = kw.pop("consistent_ppe", True)
        if kw.get("source") is not None and not kw["source"].density_based:
            consistent = False  # a divergence source needs no projection gain (source_terms docstring)
        return cls(dim=dim, l0=l0, re_n=cn.re, re_grad=cg.re, re_lap=cl.re, n0_n=cn.n0, n0_grad=cg.n0,
                   n0_lap=cl.n0, lam_lap=cl.lam, ppe_gain=cn.projection_gain if consistent else 1.0,
                   hs_lattice_sum=cn.projection_gain * dim * cn.n0, **kw)


@dataclass(frozen=True)
class State:
    """Particle arrays at time t (positions m, velocities m/s, pressure Pa) plus the PPE history."""

    pos: np.ndarray
    vel: np.ndarray
    p: np.ndarray
    ptype: np.ndarray
    n_prev: np.ndarray
    """Number density at the positions the last step started from: n^{k-1} of the next step's source."""
    t: float = 0.0
    step: int = 0
    nbr_start: np.ndarray = field(default=None, repr=False)
    nbr_idx: np.ndarray = field(default=None, repr=False)
    nbr_ref: np.ndarray = field(default=None, repr=False)
    nbr_ref_t: float = 0.0
    """Time (s) of the positions nbr_ref the lists were built from."""
    short_start: np.ndarray = field(default=None, repr=False)
    short_idx: np.ndarray = field(default=None, repr=False)
    dirichlet: np.ndarray = field(default=None, repr=False)
    n_star: np.ndarray = field(default=None, repr=False)
    swirl: np.ndarray | None = field(default=None, repr=False)
    """A 2.5D section's circumferential velocity w (N,; m/s), normal to the plane; None = a plain section. Carried
    by the particles, diffused by the implicit viscous step, sheared into the rheology; no pressure acts on it
    (an axisymmetric pressure has no circumferential gradient)."""


@dataclass(frozen=True)
class StepInfo:
    """Diagnostics of one step: PPE iterations/convergence and per-stage wall time (s)."""

    ppe_iterations: int
    ppe_converged: bool
    ppe_residual: float
    unknowns: int
    rebuilt: int
    stage_s: dict
    viscous_iterations: int = 0
    """CG iterations of the implicit viscous step, summed over the velocity components (0 when explicit)."""
    viscous_converged: bool = True


PRESSURE_GRADIENTS = {"mps": ops.pressure_gradient, "cmps": ho.zero_floor_pressure_gradient,
                      "cmps_local_min": ho.cmps_pressure_gradient}
"""Pressure-gradient operators by kernel.pressure_gradient (same signature as operators.pressure_gradient):
mps = (p_j - p^_i) with the local minimum p^; cmps = the antisymmetric (p_i + p_j) pair form of Khayyer & Gotoh
(2008) with the floor at the global minimum pressure 0 (exact for linear p on the lattice, momentum
conserving); cmps_local_min = the same with the pairwise local minima p^_i + p^_j as published, which gives no
force at all in a uniform gradient on a regular lattice (kernel.higher_order) and so cannot hold still water."""

_GRADIENT_CORRECTION = {
    "none": lambda dirichlet, fluid: np.zeros_like(fluid),
    "surface": lambda dirichlet, fluid: dirichlet & fluid,
    "all": lambda dirichlet, fluid: fluid.copy(),
}
"""Which particles get the moment-matrix gradient correction (registry: name -> mask builder)."""


class _Clock:
    def __init__(self):
        self.t = time.perf_counter()
        self.stages = dict.fromkeys(STAGES, 0.0)

    def lap(self, name):
        now = time.perf_counter()
        self.stages[name] += now - self.t
        self.t = now


def _ensure_list(setup, pos, lists, ref, walls=None, t_ref=0.0, t=0.0):
    """Reuse the Verlet lists (long, short) while every particle stays within skin/2 of where they were built.

    With a rigid wall motion the displacement is measured from the build positions carried along by that motion
    from t_ref to t: a rigid motion of everything keeps every pair distance, so a turning vessel does not force a
    rebuild every step (measured: 10.6 -> 2.4 us per particle-step in the collision/list stage)."""
    if lists is not None and lists[0] is not None:
        moved = ref if walls is None else walls.carry(ref, t_ref, t)
        if max_displacement(pos, moved) < 0.5 * setup.skin:
            return lists, ref, 0
    ns, ni, ss, si = build_lists(pos, setup.list_radius, setup.short_radius, setup.periodic)
    return (ns, ni, ss, si), pos.copy(), 1


def initial_state(pos, vel, ptype, setup: KernelSetup, p0=None, swirl=None) -> State:
    """State at t = 0 with the history densities set to the initial number-density field; swirl (N,; m/s): a
    2.5D section's circumferential velocity (State.swirl), None for none."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    (ns, ni, ss, si), _, _ = _ensure_list(setup, pos, None, None)
    n = ops.number_density(pos, ss, si, setup.re_n, setup.periodic)
    p = np.zeros(pos.shape[0]) if p0 is None else np.asarray(p0, dtype=np.float64).copy()
    return State(pos=pos, vel=np.ascontiguousarray(vel, dtype=np.float64), p=p, ptype=ptype, n_prev=n,
                 nbr_start=ns, nbr_idx=ni, nbr_ref=pos.copy(), short_start=ss, short_idx=si,
                 dirichlet=np.zeros(pos.shape[0], dtype=np.bool_), n_star=n.copy(),
                 swirl=None if swirl is None else np.array(swirl, dtype=np.float64))


def _pressure_acceleration(state: State, setup: KernelSetup, lists) -> np.ndarray:
    """-<grad p^k>/rho (m/s^2) at r^k with the correction's own operator and masks: the previous step's pressure
    force, which the implicit viscous predictor includes and takes off again (kernel.viscosity)."""
    fluid = state.ptype == FLUID
    dirichlet = state.dirichlet if state.dirichlet is not None else np.zeros_like(fluid)
    corrected = _GRADIENT_CORRECTION[setup.gradient_correction](dirichlet, fluid)
    grad = PRESSURE_GRADIENTS[setup.pressure_gradient](state.pos, state.p, state.ptype, lists[2], lists[3],
                                                        setup.re_grad, setup.n0_grad, fluid, corrected, setup.periodic)
    if setup.surface_correction == "extrapolate":
        grad = ops.extrapolate_to_surface(state.pos, state.ptype, dirichlet, grad, lists[2], lists[3], setup.re_n,
                                          setup.periodic)
    return -grad / setup.rho


def _swirl_radius(axis: float, pos: np.ndarray, fluid: np.ndarray) -> np.ndarray:
    """Distance (m) of the fluid particles from a 2.5D section's rotation axis at height `axis` above them."""
    r = axis - pos[fluid, 1]
    if r.size and r.min() <= 0.0:
        raise ValueError(f"SwirlSurface.axis = {axis:g} m: a fluid particle reached y = {pos[fluid, 1].max():g} m, "
                         "on or above the rotation axis")
    return r


def advance(state: State, setup: KernelSetup, dt: float, body_accel: np.ndarray | None = None,
            walls=None, swirl_walls=None) -> tuple[State, StepInfo]:
    """Advance by dt (s): returns the new State and this step's StepInfo.

    body_accel: (N, dim) extra acceleration of fluid particles (m/s^2), e.g. the centrifugal force of a
    rotating frame. walls: a RigidMotion (kernel.motion) whose particles are put at their prescribed positions
    and velocities of t + dt before n* is taken, so the PPE sees the wall where it will be. swirl_walls: a
    kernel.motion.SwirlSurface giving the walls' swirl at t + dt, the Dirichlet data of State.swirl (which needs
    the implicit viscous step); with its `axis` set, the swirl's curvature terms too (its centrifugal acceleration
    w^2/r on the fluid, and r w kept as a particle moves radially)."""
    clock = _Clock()
    fluid = state.ptype == FLUID
    rebuilt = 0
    lists, ref, r = _ensure_list(setup, state.pos, (state.nbr_start, state.nbr_idx, state.short_start,
                                                    state.short_idx), state.nbr_ref, walls, state.nbr_ref_t, state.t)
    ref_t = state.t if r else state.nbr_ref_t
    rebuilt += r
    lists_k = lists  # valid at r^k (for sources that look at the start of the step)
    clock.lap("neighbours")

    if body_accel is None:
        body_accel = np.zeros_like(state.vel)
    curved = state.swirl is not None and swirl_walls is not None and swirl_walls.axis is not None
    if curved:  # the swirl's centrifugal acceleration w^2 / r, away from the axis (-y)
        radius_k = _swirl_radius(swirl_walls.axis, state.pos, fluid)
        body_accel = body_accel.copy()
        body_accel[fluid, 1] -= state.swirl[fluid] ** 2 / radius_k
    implicit = setup.implicit_viscosity
    vel_star, n_k = ops.viscosity_gravity(state.pos, state.vel, state.ptype, lists[0], lists[1], setup.re_lap,
                                          setup.lap_coef, 0.0 if implicit is not None else setup.nu,
                                          setup.gravity, dt, body_accel, setup.re_n, setup.periodic)
    visc = None
    swirl = state.swirl
    if swirl is not None and implicit is None:
        raise ValueError("State.swirl needs the implicit viscous step (fluid.viscosity_scheme = 'implicit')")
    wall_end = walls.at(state.t + dt) if walls is not None else None  # (positions, velocities) at t + dt
    if implicit is not None:  # u* of (I - dt L_nu) u* = u + dt (g + a_body), walls as Dirichlet data at t + dt
        clock.lap("explicit")
        if walls is not None:
            vel_star[walls.index] = wall_end[1]
        vel_k = state.vel
        if swirl is not None:  # the swirl rides along as one more velocity column
            swirl = swirl.copy()
            if swirl_walls is not None:
                swirl[swirl_walls.index] = swirl_walls.at(state.t + dt)
            vel_k = np.column_stack((state.vel, state.swirl))
            vel_star = np.column_stack((vel_star, swirl))
        vel_star, visc = implicit_viscous_step(state.pos, vel_k, vel_star, state.ptype, lists[0], lists[1],
                                               setup.re_lap, setup.lap_coef, setup.re_grad, setup.n0_grad, dt,
                                               implicit, period=setup.periodic,
                                               pressure_accel=_pressure_acceleration(state, setup, lists))
        if swirl is not None:
            vel_star, swirl = np.ascontiguousarray(vel_star[:, :setup.dim]), vel_star[:, setup.dim].copy()
        clock.lap("viscous")
    n_km1 = state.n_prev if state.step > 0 else n_k
    pos_star = state.pos.copy()
    ops.drift(pos_star, vel_star, state.ptype, dt)
    if walls is not None:
        pos_star[walls.index], vel_star[walls.index] = wall_end
    clock.lap("explicit")

    lists, ref, r = _ensure_list(setup, pos_star, lists, ref, walls, ref_t, state.t + dt)
    ref_t = state.t + dt if r else ref_t
    rebuilt += r
    ns, ni, ss, si = lists
    if setup.collision_distance > 0.0:
        v_col = ops.collision(pos_star, vel_star, state.ptype, ss, si, setup.collision_distance, setup.restitution,
                              setup.periodic)
        ops.drift(pos_star, v_col - vel_star, state.ptype, dt)  # the position change the collision implies
        vel_star = v_col
    clock.lap("collision")

    n_star, dirichlet = ops.density_and_surface(pos_star, state.ptype, ss, si, setup.re_n, setup.n0_n,
                                                setup.surface_threshold, setup.surface_asymmetry, setup.periodic)
    clock.lap("density_surface")

    src = setup.source
    div = None
    if src.needs_divergence:
        div = ops.velocity_divergence(pos_star, vel_star, state.ptype, ss, si, setup.re_grad, setup.n0_grad,
                                      setup.periodic)
    hs = {}
    if src.needs_hs:
        if "star" in src.needs_hs:
            hs["div_hs_star"] = ho.hs_divergence(pos_star, vel_star, state.ptype, ss, si, setup.re_n,
                                              setup.hs_lattice_sum, setup.periodic)
        if "k" in src.needs_hs:
            hs["div_hs_k"] = ho.hs_divergence(state.pos, state.vel, state.ptype, lists_k[2], lists_k[3], setup.re_n,
                                           setup.hs_lattice_sum, setup.periodic)
    b_all = src.rhs(SourceInputs(n_star=n_star, n_k=n_k, n_km1=n_km1, n0=setup.n0_n, dt=dt, div_u_star=div, **hs))
    if not setup.near_surface_tension:
        # next to the free surface n* < n0 is the kernel's truncation, not expansion: a fluid that cannot
        # hold tension (p is clipped at 0 anyway) gets no negative source there
        near = ops.near_surface(pos_star, state.ptype, dirichlet, ss, si, setup.re_n, setup.periodic)
        b_all = np.where(near & (b_all < 0.0), 0.0, b_all)
    coef = setup.ppe_gain * setup.lap_coef / setup.rho
    system = assemble_pressure_poisson(pos_star, state.ptype, dirichlet, ns, ni, setup.re_lap, coef,
                                       src.diagonal(dt), setup.unanchored_boost, setup.aggregate_size,
                                       setup.max_aggregates, setup.periodic)
    clock.lap("ppe_assemble")

    b = b_all[system.unknowns]
    x0 = state.p[system.unknowns]
    res = SOLVERS[setup.solver](system, b, x0, setup.tolerance, setup.max_iterations)
    p = np.zeros_like(state.p)
    p[system.unknowns] = res.x
    np.maximum(p, 0.0, out=p)
    clock.lap("ppe_solve")

    corrected = _GRADIENT_CORRECTION[setup.gradient_correction](dirichlet, fluid)
    grad = PRESSURE_GRADIENTS[setup.pressure_gradient](pos_star, p, state.ptype, ss, si, setup.re_grad,
                                                        setup.n0_grad, fluid, corrected, setup.periodic)
    if setup.surface_correction == "extrapolate":
        # free-surface particles move with the fluid beneath them instead of being kicked by their one-sided
        # gradient (the PPE treats them as fixed Dirichlet points, so their own kick is not accounted for)
        grad = ops.extrapolate_to_surface(pos_star, state.ptype, dirichlet, grad, ss, si, setup.re_n, setup.periodic)
    vel_new = vel_star.copy()
    pos_new = pos_star
    ops.correct_in_place(pos_new, vel_new, state.ptype, grad, -dt / setup.rho, dt)
    clock.lap("correct")

    if setup.shifting > 0.0:
        lists, ref, r = _ensure_list(setup, pos_new, lists, ref, walls, ref_t, state.t + dt)
        ref_t = state.t + dt if r else ref_t
        rebuilt += r
        ns, ni, ss, si = lists
        shift = shift_displacement(pos_new, state.ptype, dirichlet, ss, si, setup.re_n, setup.n0_n,
                                   setup.shifting, setup.l0, setup.shifting_cap, setup.periodic)
        pos_new += shift
    clock.lap("shifting")

    if curved:  # a fluid ring that moves to radius r keeps its angular momentum r w
        swirl[fluid] *= radius_k / _swirl_radius(swirl_walls.axis, pos_new, fluid)
    new = replace(state, pos=pos_new, vel=vel_new, p=p, n_prev=n_k, t=state.t + dt,
                  step=state.step + 1, nbr_start=ns, nbr_idx=ni, nbr_ref=ref, nbr_ref_t=ref_t, short_start=ss,
                  short_idx=si, dirichlet=dirichlet, n_star=n_star, swirl=swirl)
    info = StepInfo(ppe_iterations=res.iterations, ppe_converged=res.converged, ppe_residual=res.residual,
                    unknowns=system.size, rebuilt=rebuilt, stage_s=clock.stages,
                    viscous_iterations=0 if visc is None else visc.iterations,
                    viscous_converged=True if visc is None else visc.converged)
    return new, info
