"""Implicit viscous step (kernel.viscosity) against exact solutions: the decay of a shear wave, plane Couette flow
and the Poiseuille flow of a Bingham fluid; its matrix against the explicit operator; the step inside a run.

Periodicity: the kernel's Verlet lists are not periodic, so the flow tests build periodic pair lists with scipy's
cKDTree(boxsize=...) and pass the box to the operators as `period` (minimum image of r_ij, kernel.shear_rate),
which the assembly supports; the kernel's own runs pass no period. The channels are periodic along x (8 columns:
more than twice the Laplacian radius 3.1 l0, so no pair sees two images of one particle) and bounded in y by
plates of 4 particle layers (2 wall + 2 dummy, `scenes.geometry.wall_layers`) that carry the plate velocity. The
plate is its first particle layer: the wall particles are where the velocity is prescribed."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from helpers import cached_run
from mps_opt.config import resolve
from mps_opt.kernel import operators as ops
from mps_opt.kernel.neighbours import build_neighbour_list
from mps_opt.kernel.particles import DUMMY, FLUID, WALL
from mps_opt.kernel.rheology import RheologyParams
from mps_opt.kernel.viscosity import (VISCOUS_PRECONDITIONERS, ImplicitViscosity, assemble_viscous,
                                      implicit_viscous_step, viscous_acceleration)
from mps_opt.kernel.weights import lattice_constants, lattice_offsets
from mps_opt.run import kernel_setup
from mps_opt.scenes import SCENES

RE_LAP, RE_GRAD = 3.1, 2.1
COLUMNS = 8


@pytest.fixture(autouse=True)
def one_thread():
    """These systems have a few hundred rows: a parallel region costs more than its work, and on a loaded
    machine waiting threads make it slower still (measured 10 x), so the operator-level tests run on one thread
    (simulate() sets run.threads = 1 itself)."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(before)


def periodic_lists(pos, radius, period):
    """CSR pair list (rows sorted, i excluded) of all pairs closer than radius under the minimum image of period
    (0 = not periodic along that axis)."""
    lo = pos.min(axis=0)
    box = np.where(period > 0, period, 4.0 * (np.ptp(pos, axis=0) + radius))
    tree = cKDTree(np.mod(pos - lo, box), boxsize=box)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.lexsort((j, i))
    ns = np.zeros(len(pos) + 1, dtype=np.int64)
    np.cumsum(np.bincount(i, minlength=len(pos)), out=ns[1:])
    return ns, j[order].astype(np.int64)


def operators(l0, dim=2):
    """(re_lap, lap_coef, re_grad, n0_grad) of the kernel's default radii on the lattice of spacing l0."""
    cl, cg = lattice_constants(RE_LAP, dim, l0), lattice_constants(RE_GRAD, dim, l0)
    return cl.re, 2.0 * dim / (cl.lam * cl.n0), cg.re, cg.n0


def channel(rows, l0, layers=4):
    """Fluid between plates whose first particle layers are at y = 0 and y = rows l0 (rows - 1 fluid rows), periodic
    along x: (pos, ptype, period, lists)."""
    ys = np.arange(-layers + 1, rows + layers)
    g = np.stack(np.meshgrid(np.arange(COLUMNS), ys, indexing="ij"), axis=-1).reshape(-1, 2).astype(float)
    depth = np.maximum(-g[:, 1], g[:, 1] - rows)
    ptype = np.where(depth < 0, FLUID, np.where(depth < 2, WALL, DUMMY)).astype(np.int8)
    pos = (g + [0.5, 0.0]) * l0
    period = np.array([COLUMNS * l0, 0.0])
    return pos, ptype, period, periodic_lists(pos, RE_LAP * l0, period)


def march(pos, ptype, period, lists, vel, dt, model, body=0.0, steps=600, settled=1e-13):
    """Backward-Euler steps (body force along x, m/s^2) until the largest velocity change is below `settled`:
    (velocity, last change). For a yield-stress fluid every step is one Picard iteration of the steady problem."""
    l0 = period[0] / COLUMNS
    re_lap, lap_coef, re_grad, n0_grad = operators(l0)
    fluid = ptype == FLUID
    change = np.inf
    for _ in range(steps):
        tilde = vel.copy()
        tilde[fluid, 0] += dt * body
        new, info = implicit_viscous_step(pos, vel, tilde, ptype, *lists, re_lap, lap_coef, re_grad, n0_grad, dt,
                                          model, period)
        assert info.converged
        change = np.abs(new - vel).max()
        vel = new
        if change < settled:
            break
    return vel, change


# ------------------------------------------------------------------------------------- matrix and operator

def tank(dim=2, seed=0):
    cfg = resolve("still_water", {"scene.dh": 0.1 if dim == 2 else 0.125, "scene.dim": dim})
    scene = SCENES["still_water"].build(cfg)
    setup = kernel_setup(cfg, scene.l0, dim)
    rng = np.random.default_rng(seed)
    pos = scene.pos.copy()
    fluid = scene.ptype == FLUID
    pos[fluid] += 0.05 * scene.l0 * rng.standard_normal((fluid.sum(), dim))
    vel = rng.standard_normal(pos.shape) * 0.1
    ns, ni = build_neighbour_list(pos, setup.list_radius)
    return pos, vel, scene.ptype, ns, ni, setup


def test_matrix_is_a_symmetric_diagonally_dominant_m_matrix():
    """A = I - dt L_nu with a per-particle viscosity: symmetric (harmonic pair mean), off-diagonals <= 0, every row
    dominant by at least 1 (the identity), hence SPD; r0 is dt times the explicit operator's update."""
    pos, vel, ptype, ns, ni, setup = tank()
    nu = np.random.default_rng(1).uniform(1e-3, 1.0, len(pos))
    dt = 0.01
    period = np.zeros(2)
    system, r0 = assemble_viscous(pos, vel, ptype, ns, ni, setup.re_lap, dt * setup.lap_coef, nu, period)
    A = system.to_scipy().toarray()
    assert system.size == (ptype == FLUID).sum() > 50
    np.testing.assert_allclose(A, A.T, rtol=0, atol=1e-13 * np.abs(A).max())
    off = A - np.diag(np.diag(A))
    assert np.all(off <= 0.0)
    assert np.all(np.diag(A) + off.sum(axis=1) >= 1.0 - 1e-12)
    assert np.linalg.eigvalsh(A).min() >= 1.0 - 1e-9
    acc = viscous_acceleration(pos, vel, ptype, ns, ni, setup.re_lap, setup.lap_coef, nu, period)
    np.testing.assert_allclose(r0, dt * acc[system.unknowns], rtol=1e-12, atol=1e-15)
    still = vel.copy()
    still[ptype != FLUID] = 0.0  # resting walls: A u = u - dt L_nu u exactly
    system, r0 = assemble_viscous(pos, still, ptype, ns, ni, setup.re_lap, dt * setup.lap_coef, nu, period)
    u = still[system.unknowns]
    np.testing.assert_allclose(system.to_scipy() @ u, u - r0, rtol=0, atol=1e-14 * np.abs(u - r0).max())


def test_constant_viscosity_operator_is_the_kernels_explicit_viscosity():
    pos, vel, ptype, ns, ni, setup = tank()
    nu, dt = 3e-3, 1e-3
    zero = np.zeros(2)
    no_body = np.zeros_like(vel)
    with_nu, _ = ops.viscosity_gravity(pos, vel, ptype, ns, ni, setup.re_lap, setup.lap_coef, nu, zero, dt, no_body,
                                       setup.re_n)
    acc = viscous_acceleration(pos, vel, ptype, ns, ni, setup.re_lap, setup.lap_coef, np.full(len(pos), nu), zero)
    fluid = ptype == FLUID
    np.testing.assert_allclose(with_nu[fluid], (vel + dt * acc)[fluid], rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("dim,preconditioner", [(2, p) for p in sorted(VISCOUS_PRECONDITIONERS)] + [(3, "ic0")])
def test_step_matches_a_direct_solve(dim, preconditioner):
    import scipy.sparse.linalg as spla

    pos, vel, ptype, ns, ni, setup = tank(dim)
    dt = 0.05
    model = ImplicitViscosity(RheologyParams("bingham", nu=0.05, yield_stress=20.0, regularisation=10.0),
                              tolerance=1e-12, preconditioner=preconditioner)
    out, info = implicit_viscous_step(pos, vel, vel, ptype, ns, ni, setup.re_lap, setup.lap_coef, setup.re_grad,
                                      setup.n0_grad, dt, model)
    assert info.converged and info.iterations > 0
    from mps_opt.kernel.viscosity import particle_viscosity

    nu = particle_viscosity(pos, vel, ptype, ns, ni, setup.re_grad, setup.n0_grad, model.rheology)
    system, r0 = assemble_viscous(pos, vel, ptype, ns, ni, setup.re_lap, dt * setup.lap_coef, nu)
    delta = np.stack([spla.spsolve(system.to_scipy().tocsc(), r0[:, k]) for k in range(dim)], axis=1)
    np.testing.assert_allclose(out[system.unknowns], vel[system.unknowns] + delta, rtol=0, atol=1e-10)
    assert np.array_equal(out[ptype != FLUID], vel[ptype != FLUID])


def test_fluid_at_rest_in_hydrostatic_balance_gets_the_uniform_gravity_increment():
    """With the previous pressure force -grad p/rho = -g in the predictor the viscous increment vanishes, so
    u* = dt g exactly (a gradient the projection removes), however viscous; without it the resting walls drag it."""
    pos, _, ptype, ns, ni, setup = tank()
    dt, g = 1e-3, np.array([0.0, -9.81])
    rest = np.zeros_like(pos)
    tilde = rest.copy()
    tilde[ptype == FLUID] += dt * g
    model = ImplicitViscosity(RheologyParams(nu=1.0))
    args = (pos, rest, tilde, ptype, ns, ni, setup.re_lap, setup.lap_coef, setup.re_grad, setup.n0_grad, dt, model)
    balanced, _ = implicit_viscous_step(*args, pressure_accel=np.broadcast_to(-g, pos.shape))
    assert np.array_equal(balanced, tilde)
    dragged, _ = implicit_viscous_step(*args)
    assert np.abs(dragged - tilde).max() > 0.1 * dt * 9.81


# ------------------------------------------------------------------------------------------- shear wave

@pytest.mark.parametrize("nu", [1e-3, 1e-2])
def test_shear_wave_decays_as_exp_minus_nu_k2_t_at_ten_times_the_explicit_limit(nu):
    """u_x = U sin(k y) in a periodic box (32 x 8 particles): the sine is an eigenvector of the lattice Laplacian
    with eigenvalue -k^2 s, s = (2/M2) sum_j w_j (1 - cos k y_j)/k^2 (M2 = sum_j w_j y_j^2), so backward Euler
    gives exactly A_N = U (1 + dt nu k^2 s)^-N. Against the continuum exp(-nu k^2 t): 1 - s <= k^2 M4/(12 M2)
    (M4 = sum_j w_j y_j^4; cos alternating series) and ln(1 + a s)/a >= s (1 - a s/2), a = dt nu k^2, so the
    measured decay rate nu_eff = -ln(A_N/U)/(k^2 t) obeys |nu_eff/nu - 1| <= k^2 M4/(12 M2) + a/2. The explicit
    step at the same dt = 10 x 0.2 l0^2/nu amplifies the lattice's highest mode by |1 - dt nu lambda_max| ~ 3 a
    step and blows up from a 1e-6 perturbation."""
    rows, l0, u0 = 32, 1.0 / 32, 1.0
    length = rows * l0
    g = (np.stack(np.meshgrid(np.arange(COLUMNS), np.arange(rows), indexing="ij"), -1).reshape(-1, 2) + 0.5) * l0
    ptype = np.full(len(g), FLUID, dtype=np.int8)
    period = np.array([COLUMNS * l0, length])
    lists = periodic_lists(g, RE_LAP * l0, period)
    re_lap, lap_coef, re_grad, n0_grad = operators(l0)
    k = 2.0 * np.pi / length
    dt = 10.0 * 0.2 * l0**2 / nu
    steps = int(round(2.0 / (nu * k * k * dt)))
    shape = np.sin(k * g[:, 1])
    vel = np.zeros_like(g)
    vel[:, 0] = u0 * shape
    model = ImplicitViscosity(RheologyParams(nu=nu), tolerance=1e-12)
    for _ in range(steps):
        vel, info = implicit_viscous_step(g, vel, vel, ptype, *lists, re_lap, lap_coef, re_grad, n0_grad, dt, model,
                                          period)
        assert info.converged
    amplitude = vel[:, 0] @ shape / (shape @ shape)
    np.testing.assert_allclose(vel[:, 0], amplitude * shape, rtol=0, atol=1e-10)
    assert np.abs(vel[:, 1]).max() < 1e-12

    offs = lattice_offsets(4, 2) * l0
    r = np.hypot(*offs.T)
    w = np.where(r < re_lap, re_lap / r - 1.0, 0.0)
    y = offs[:, 1]
    m2, m4 = (w * y**2).sum(), (w * y**4).sum()
    s = (2.0 / m2) * (w * (1.0 - np.cos(k * y))).sum() / k**2
    assert amplitude == pytest.approx(u0 * (1.0 + dt * nu * k * k * s) ** -steps, rel=1e-9)
    t = steps * dt
    nu_eff = -np.log(amplitude / u0) / (k * k * t)
    bound = k * k * m4 / (12.0 * m2) + dt * nu * k * k / 2.0
    assert abs(nu_eff / nu - 1.0) <= bound  # measured 4.49 % against the bound 4.75 %

    explicit = np.zeros_like(g)
    explicit[:, 0] = u0 * shape + 1e-6 * np.random.default_rng(0).standard_normal(len(g))
    nus = np.full(len(g), nu)
    for _ in range(steps):
        explicit = explicit + dt * viscous_acceleration(g, explicit, ptype, *lists, re_lap, lap_coef, nus, period)
    assert not np.abs(explicit).max() < 1e3 * u0, "explicit viscosity at 10 x its limit must blow up"


# ------------------------------------------------------------------------------------------------ Couette

@pytest.mark.parametrize("column", [0, 2], ids=["in-plane", "swirl"])
@pytest.mark.parametrize("rows", [8, 16])
def test_plane_couette_flow_is_linear(rows, column):
    """Fixed plate at y = 0, plate at y = H = rows l0 moving at U along x (column 0) or out of the plane as a 2.5D
    section's swirl (column 2: one more velocity column of the same implicit step): the steady profile is
    u = U y/H, RMS <= 2 % U; the walls keep their data and every other component stays exactly zero."""
    l0, nu, speed = 0.01, 1e-2, 0.3
    height = rows * l0
    pos, ptype, period, lists = channel(rows, l0)
    vel = np.zeros((len(pos), 3 if column == 2 else 2))
    vel[(ptype != FLUID) & (pos[:, 1] > height / 2), column] = speed
    vel, change = march(pos, ptype, period, lists, vel, 0.5 * height**2 / nu, ImplicitViscosity(
        RheologyParams(nu=nu), tolerance=1e-12), steps=60)
    assert change < 1e-12
    fluid = ptype == FLUID
    err = vel[fluid, column] - speed * pos[fluid, 1] / height
    assert np.sqrt(np.mean(err**2)) <= 0.02 * speed
    assert np.all(vel[ptype != FLUID, column] == np.where(pos[ptype != FLUID, 1] > height / 2, speed, 0.0))
    assert np.all(np.delete(vel, column, axis=1) == 0.0)


# ---------------------------------------------------------------------------------------- Bingham Poiseuille

def bingham_poiseuille(a, half, y0, mu_p, grad_p):
    """Exact Bingham velocity between plates at |y| = half driven by the pressure gradient grad_p (Pa/m): plug
    u = G (h - y0)^2/(2 mu_p) for |y| < y0 = tau_y/G, else G/(2 mu_p) ((h^2 - y^2) - 2 y0 (h - |y|))."""
    a = np.abs(a)
    plug = grad_p * (half - y0) ** 2 / (2.0 * mu_p)
    sheared = grad_p / (2.0 * mu_p) * ((half**2 - a**2) - 2.0 * y0 * (half - a))
    return np.where(a < y0, plug, sheared)


@pytest.mark.parametrize("yield_stress", [0.0, 12.5, 25.0])
def test_bingham_poiseuille_flow_has_the_exact_plug_and_profile(yield_stress):
    """Pressure-driven channel (H = 1 m = 64 l0, G = 100 Pa/m as a body force G/rho, mu_p = 10 Pa s, m = 1000 s):
    tau = G |y| by force balance, so the plug is |y| < y0 = tau_y/G (0, h/4, h/2 here; 0 is Newtonian).

    Plug width: the sheared layer's profile is the parabola u = c - G (|y| - y0)^2/(2 mu_p), whose vertex is y0
    whatever the position of the no-slip plane; a parabola fitted to the particles of the sheared layer (away
    from the plate and from the plug edge by the gradient radius, where the smoothed shear rate mixes both)
    must put it within half a particle spacing of tau_y/G. The regularisation moves the yield surface by less:
    the regularised stress differs from tau_y by tau_y exp(-m gamma_dot), < 1 % once m gamma_dot > 4.6, i.e.
    within 4.6 mu_p/(m G) = 0.5 mm = 0.03 l0 of y0.

    Profile: the no-slip plane of a particle wall is known to within half a spacing (delta <= l0/2), which
    shifts the whole profile by gamma_wall delta, i.e. RMS/U_plug <= 2 delta/(h - y0) = l0/(h - y0); the
    regularised plug creeps by at most int gamma_dot dy = y0/m (gamma_dot = -ln(1 - tau/tau_y)/m), adding
    y0/(m U_plug). The RMS error against the exact Bingham profile must stay below the sum."""
    rows, height = 64, 1.0
    l0, half = height / rows, height / 2
    rho, nu, grad_p, m = 1000.0, 1e-2, 100.0, 1000.0
    mu_p, y0 = rho * nu, yield_stress / grad_p
    pos, ptype, period, lists = channel(rows, l0)
    model = ImplicitViscosity(RheologyParams("bingham", rho=rho, nu=nu, yield_stress=yield_stress,
                                             regularisation=m), tolerance=1e-10)
    vel, change = march(pos, ptype, period, lists, np.zeros_like(pos), 5.0, model, body=grad_p / rho)
    u_plug = grad_p * (half - y0) ** 2 / (2.0 * mu_p)
    assert change < 1e-10 * u_plug, "Picard iteration settled"
    fluid = ptype == FLUID
    a = np.abs(pos[fluid, 1] - half)
    u = vel[fluid, 0]
    exact = bingham_poiseuille(a, half, y0, mu_p, grad_p)
    rms = np.sqrt(np.mean((u - exact) ** 2)) / u_plug
    assert rms <= l0 / (half - y0) + y0 / (m * u_plug)

    sheared = (a > y0 + RE_GRAD * l0) & (a < half - 1.5 * l0)
    c2, c1, _ = np.polyfit(a[sheared], u[sheared], 2)
    assert abs(-c1 / (2.0 * c2) - y0) <= 0.5 * l0


# ------------------------------------------------------------------------------------------------- in a run

def test_viscous_still_water_holds_at_ten_times_the_explicit_time_step():
    """Still water of nu = 1e-2 m^2/s (a cold oil) with the implicit step at the Courant time step, 10 x the explicit
    viscous limit 0.2 l0^2/nu: stable and hydrostatic (the thresholds of tests/test_still_water.py)."""
    nu = 1e-2
    r = cached_run("still_water", **{"fluid.viscosity_scheme": "implicit", "fluid.nu": nu, "run.end_time": 0.5})
    assert r.status == "ok", r.reason
    l0, dt = r.info["l0"], r.info["dt_s"]
    assert dt >= 10.0 * 0.2 * l0**2 / nu
    m = r.metrics
    assert m["gradient_error_pct"] < 1.0
    assert 0.95 < m["compression_ratio"] < 1.05
    assert m["max_velocity"] < 0.1
    assert abs(m["probe_mean_error_pct"]) < 5.0
    assert r.timings["stages_s"]["viscous"] > 0.0


@pytest.mark.parametrize("n,consistency", [(0.5, 37.0), (1.5, 50.0)])
def test_power_law_poiseuille_flow_matches_the_exact_profile(n, consistency):
    """Herschel-Bulkley without yield stress (the power law mu = K gamma_dot^(n-1)) in the same channel:
    u = n/(n+1) (G/K)^(1/n) (h^((n+1)/n) - |y|^((n+1)/n)), about 0.3 m/s here. The no-slip plane known to within
    l0/2 bounds the RMS error by gamma_wall l0/(2 U_max) = l0 (n+1)/(2 n h) (gamma_wall h/U_max = (n+1)/n). The
    shear-rate floor (1e-3 1/s) changes mu only where |y| < K floor^n/G (< l0 here) and u there by less than
    floor l0."""
    rows, height = 64, 1.0
    l0, half = height / rows, height / 2
    rho, grad_p = 1000.0, 100.0
    pos, ptype, period, lists = channel(rows, l0)
    model = ImplicitViscosity(RheologyParams("herschel_bulkley", rho=rho, yield_stress=0.0, consistency=consistency,
                                             flow_index=n), tolerance=1e-10)
    vel, change = march(pos, ptype, period, lists, np.zeros_like(pos), 5.0, model, body=grad_p / rho)
    u_max = n / (n + 1.0) * (grad_p / consistency) ** (1.0 / n) * half ** ((n + 1.0) / n)
    assert change < 1e-10 * u_max
    fluid = ptype == FLUID
    a = np.abs(pos[fluid, 1] - half)
    exact = u_max * (1.0 - (a / half) ** ((n + 1.0) / n))
    rms = np.sqrt(np.mean((vel[fluid, 0] - exact) ** 2)) / u_max
    assert rms <= l0 * (n + 1.0) / (2.0 * n * half)


def test_unconverged_viscous_solve_ends_the_run_as_diverged():
    """A viscous solve that cannot meet its tolerance is a result (status diverged, the step and the setting
    named), not a silently wrong velocity."""
    from mps_opt.config import resolve
    from mps_opt.run import simulate

    cfg = resolve("still_water", {"scene.dh": 0.1, "run.end_time": 0.05, "fluid.viscosity_scheme": "implicit",
                                  "fluid.nu": 0.01, "fluid.viscous_tolerance": 1e-12,
                                  "fluid.viscous_max_iterations": 1})
    r = simulate(cfg)
    assert r.status == "diverged" and "fluid.viscous_max_iterations" in r.reason
    assert r.diverged_at["step"] == 1


# ------------------------------------------------------------------------------- swirl (2.5D section, 3rd column)

def swirl_reference(rows, height, speed, rho, nu, yield_stress, m, grad_p, cells=400, sweeps=400):
    """Exact (to the grid) steady channel of a regularised Bingham fluid with an in-plane pressure gradient grad_p
    along x and a swirl w driven by the plate at y = H moving at `speed` out of the plane: (mu u')' = -grad_p,
    (mu w')' = 0, u = w = 0 at y = 0, u = 0, w = speed at y = H, mu = mu_p + tau_y (1 - exp(-m g))/g with
    g = sqrt(u'^2 + w'^2): finite differences on `cells` cells, Picard on mu. Returns (y, u) at the nodes."""
    from scipy.linalg import solve_banded

    y = np.linspace(0.0, height, cells + 1)
    h = y[1] - y[0]
    u, w = np.zeros_like(y), speed * y / height
    for _ in range(sweeps):
        g = np.hypot(np.diff(u), np.diff(w)) / h
        mu = rho * nu + yield_stress * -np.expm1(-m * g) / np.maximum(g, 1e-300)
        ab = np.zeros((3, cells - 1))
        ab[0, 1:] = -mu[1:-1]
        ab[1] = mu[:-1] + mu[1:]
        ab[2, :-1] = -mu[1:-1]
        u[1:-1] = solve_banded((1, 1), ab, np.full(cells - 1, grad_p * h * h))
        rhs = np.zeros(cells - 1)
        rhs[-1] = mu[-1] * speed
        w[1:-1] = solve_banded((1, 1), ab, rhs)
    return y, u


def test_swirl_shear_rate_adds_the_out_of_plane_shear_exactly_on_a_lattice():
    """u_x = A y in the plane and w = G x + H y out of it: D_xy = A/2, D_xz = G/2, D_yz = H/2 and nothing else, so
    2 D:D = A^2 + G^2 + H^2; the corrected gradient is exact for linear fields, so every particle with a full
    stencil gets it to rounding. With w = 0 it is the plain shear rate."""
    from mps_opt.kernel.shear_rate import shear_rate

    l0 = 0.01
    g = (np.stack(np.meshgrid(np.arange(12), np.arange(12), indexing="ij"), -1).reshape(-1, 2) + 0.5) * l0
    ptype = np.full(len(g), FLUID, dtype=np.int8)
    ns, ni = build_neighbour_list(g, RE_GRAD * l0 + 1e-9)
    a, gx, gy = 3.0, -4.0, 12.0
    vel = np.zeros_like(g)
    vel[:, 0] = a * g[:, 1]
    swirl = gx * g[:, 0] + gy * g[:, 1]
    _, _, re_grad, n0_grad = operators(l0)
    got = shear_rate(g, np.column_stack((vel, swirl)), ptype, ns, ni, re_grad, n0_grad)
    inner = np.all((g > 3 * l0) & (g < 9 * l0), axis=1)
    np.testing.assert_allclose(got[inner], np.sqrt(a * a + gx * gx + gy * gy), rtol=1e-10)
    np.testing.assert_allclose(shear_rate(g, np.column_stack((vel, 0.0 * swirl)), ptype, ns, ni, re_grad, n0_grad),
                               shear_rate(g, vel, ptype, ns, ni, re_grad, n0_grad), rtol=0, atol=1e-12)


def test_swirl_shear_yields_a_bingham_plug_that_gravity_alone_cannot_move():
    """A Bingham channel (H = 1 m = 64 l0, mu_p = 10 Pa s, tau_y = 60 Pa, m = 1000 s) under an in-plane pressure
    gradient of 100 Pa/m: the wall stress G H/2 = 50 Pa < tau_y, so at rest it is one plug (creep only, the
    regularisation's, below 1e-3 m/s). Turn one plate at 10 m/s out of the plane: the swirl's shear (10 1/s)
    yields the whole channel and the in-plane flow starts. Its profile is the 1D steady solution of the same
    continuum equations (swirl_reference, finite differences) to the no-slip plane's half-spacing uncertainty,
    RMS <= l0/(H/2) of the peak speed, as in the in-plane Bingham test."""
    rows, height = 64, 1.0
    l0 = height / rows
    rho, nu, tau_y, m, grad_p, speed = 1000.0, 1e-2, 60.0, 1000.0, 100.0, 10.0
    pos, ptype, period, lists = channel(rows, l0)
    model = ImplicitViscosity(RheologyParams("bingham", rho=rho, nu=nu, yield_stress=tau_y, regularisation=m),
                              tolerance=1e-10)
    fluid = ptype == FLUID
    parked, _ = march(pos, ptype, period, lists, np.zeros_like(pos), 5.0, model, body=grad_p / rho)
    assert np.abs(parked[fluid, 0]).max() < 1e-3

    vel = np.zeros((len(pos), 3))
    vel[(ptype != FLUID) & (pos[:, 1] > height / 2), 2] = speed
    vel, change = march(pos, ptype, period, lists, vel, 5.0, model, body=grad_p / rho)
    y, u_ref = swirl_reference(rows, height, speed, rho, nu, tau_y, m, grad_p)
    peak = u_ref.max()
    assert change < 1e-9 * peak
    assert peak > 0.5  # the plug moves: 0.76 m/s (mu_eff = mu_p + tau_y / 10 1/s = 16 Pa s)
    got = vel[fluid, 0]
    exact = np.interp(pos[fluid, 1], y, u_ref)
    rms = np.sqrt(np.mean((got - exact) ** 2))
    print(f"swirl-yielded Bingham channel: peak {peak:.3f} m/s, RMS {rms / peak:.4f} of it (bound "
          f"{l0 / (height / 2):.4f}); parked creep {np.abs(parked[fluid, 0]).max():.2e} m/s")
    assert rms <= l0 / (height / 2) * peak
