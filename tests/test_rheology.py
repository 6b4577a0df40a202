"""Rheology laws (kernel.rheology) against their closed forms, the shear rate (kernel.shear_rate) against linear
velocity fields, and the fluid config's validation of the rheology fields."""
import numpy as np
import pytest

from helpers import lattice_block
from mps_opt.config import ConfigError, resolve
from mps_opt.kernel.neighbours import build_neighbour_list
from mps_opt.kernel.particles import FLUID
from mps_opt.kernel.rheology import RHEOLOGIES, RheologyParams
from mps_opt.kernel.shear_rate import shear_rate, velocity_gradient
from mps_opt.kernel.weights import lattice_constants

RHO, MU_P, TAU_Y, M = 1200.0, 0.8, 30.0, 500.0
RATES = np.array([0.0, 1e-12, 1e-6, 1e-3, 0.1, 1.0, 10.0, 1e3, 1e6])


def bingham(**kw):
    return RheologyParams("bingham", rho=RHO, nu=MU_P / RHO, yield_stress=TAU_Y, regularisation=M, **kw)


def test_registry_names_are_the_config_choices():
    from mps_opt.config import RHEOLOGY_NAMES, VISCOUS_PRECONDITIONER_NAMES
    from mps_opt.kernel.viscosity import VISCOUS_PRECONDITIONERS

    assert set(RHEOLOGIES) == set(RHEOLOGY_NAMES)
    assert set(VISCOUS_PRECONDITIONERS) == set(VISCOUS_PRECONDITIONER_NAMES)


def test_newtonian_viscosity_is_constant():
    nu = RheologyParams("newtonian", rho=RHO, nu=3e-4).kinematic_viscosity(RATES)
    assert np.all(nu == 3e-4)


def test_papanastasiou_at_rest_is_plastic_plus_yield_stress_times_m():
    """mu -> mu_p + tau_y m as gamma_dot -> 0 (the finite viscosity of the regularised plug), exactly at 0, and
    approaches it as the series mu_p + tau_y m (1 - x/2 + x^2/6 - x^3/24), x = m gamma_dot."""
    g = np.array([0.0, 1e-12, 1e-9, 1e-6])
    mu = bingham().dynamic_viscosity(g)
    x = M * g
    assert mu[0] == pytest.approx(MU_P + TAU_Y * M, rel=1e-15)
    np.testing.assert_allclose(mu, MU_P + TAU_Y * M * (1.0 - x / 2 + x**2 / 6 - x**3 / 24),
                               rtol=1e-13)


def test_papanastasiou_at_high_shear_rate_is_bingham():
    """tau = mu gamma_dot -> tau_y + mu_p gamma_dot once m gamma_dot >> 1 (the error is tau_y exp(-m gamma_dot))."""
    g = np.array([50.0 / M, 1.0, 1e3, 1e6])
    tau = bingham().shear_stress(g)
    np.testing.assert_allclose(tau, TAU_Y + MU_P * g, rtol=1e-14, atol=TAU_Y * np.exp(-50.0))


def test_papanastasiou_series_branch_is_continuous():
    """The small-m gamma_dot series and the closed form agree across the switch (no jump at 1e-8)."""
    g = np.array([0.999e-8, 1.001e-8]) / M
    mu = bingham().dynamic_viscosity(g)
    exact = MU_P + TAU_Y * (-np.expm1(-M * g)) / g
    np.testing.assert_allclose(mu, exact, rtol=1e-15)


def test_papanastasiou_stress_is_monotonic_and_below_the_bingham_stress():
    g = np.logspace(-8, 4, 400)
    tau = bingham().shear_stress(g)
    assert np.all(np.diff(tau) > 0.0)
    assert np.all(tau <= (TAU_Y + MU_P * g) * (1.0 + 1e-14))  # round-off of mu = rho nu


def test_herschel_bulkley_at_n_one_is_bingham():
    hb = RheologyParams("herschel_bulkley", rho=RHO, yield_stress=TAU_Y, regularisation=M, consistency=MU_P,
                        flow_index=1.0)
    np.testing.assert_allclose(hb.kinematic_viscosity(RATES), bingham().kinematic_viscosity(RATES), rtol=1e-14)


@pytest.mark.parametrize("n", [0.4, 1.6])
def test_herschel_bulkley_without_yield_stress_is_the_power_law(n):
    """mu = K gamma_dot^(n-1) above the floor and K floor^(n-1) below it (a cap for shear thinning, a positive
    floor for shear thickening)."""
    k, floor = 2.5, 1e-2
    hb = RheologyParams("herschel_bulkley", rho=RHO, yield_stress=0.0, regularisation=M, consistency=k,
                        flow_index=n, shear_rate_floor=floor)
    g = np.array([0.02, 0.5, 3.0, 400.0])
    np.testing.assert_allclose(hb.dynamic_viscosity(g), k * g ** (n - 1.0), rtol=1e-14)
    low = hb.dynamic_viscosity(np.array([0.0, 1e-5, floor]))
    np.testing.assert_allclose(low, k * floor ** (n - 1.0), rtol=1e-14)


# -------------------------------------------------------------------------------------------- shear rate

def _jittered_block(dim, m=6, l0=0.01, seed=3):
    pos = lattice_block(dim, m, l0)
    pos = pos + np.random.default_rng(seed).uniform(-0.1 * l0, 0.1 * l0, pos.shape)
    ptype = np.full(pos.shape[0], FLUID, dtype=np.int8)
    inner = np.abs(pos).max(axis=1) < (m - 2.5) * l0  # full neighbourhoods
    return pos, ptype, inner


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("field,rate", [
    ("shear", 4.0),        # u_x = 4 y: gamma_dot = |4|
    ("extension", 2 * 3.0),  # u = 3 (x, -y): D = diag(3, -3), sqrt(2 D:D) = 6
    ("rotation", 0.0),     # rigid rotation: D = 0
])
def test_shear_rate_is_exact_for_linear_velocity_on_a_disordered_lattice(dim, field, rate):
    """The moment-matrix-corrected gradient reproduces any linear field exactly (to round-off), so gamma_dot is the
    closed form of each flow on a jittered lattice."""
    l0 = 0.01 if dim == 2 else 0.02
    pos, ptype, inner = _jittered_block(dim, 6 if dim == 2 else 5, l0)
    c = lattice_constants(2.1, dim, l0)
    grad = np.zeros((dim, dim))
    if field == "shear":
        grad[0, 1] = 4.0
    elif field == "extension":
        grad[0, 0], grad[1, 1] = 3.0, -3.0
    else:
        grad[0, 1], grad[1, 0] = -2.0, 2.0
    vel = pos @ grad.T + 0.7
    ns, ni = build_neighbour_list(pos, c.re)
    g = shear_rate(pos, vel, ptype, ns, ni, c.re, c.n0)
    np.testing.assert_allclose(g[inner], rate, rtol=0, atol=1e-9)
    full = velocity_gradient(pos, vel, ptype, ns, ni, c.re, c.n0, np.zeros(dim))
    np.testing.assert_allclose(full[inner], np.broadcast_to(grad, full[inner].shape), rtol=0, atol=1e-9)


def test_shear_rate_is_zero_off_the_fluid():
    pos, ptype, _ = _jittered_block(2)
    ptype[:10] = 1
    c = lattice_constants(2.1, 2, 0.01)
    ns, ni = build_neighbour_list(pos, c.re)
    vel = np.stack([pos[:, 1], np.zeros(len(pos))], axis=1)
    assert np.all(shear_rate(pos, vel, ptype, ns, ni, c.re, c.n0)[:10] == 0.0)


# ------------------------------------------------------------------------------------------ config checks

@pytest.mark.parametrize("overrides,key", [
    ({"fluid.rheology": "bingam"}, "fluid.rheology"),
    ({"fluid.viscosity_scheme": "implicit", "fluid.rheology": "bingham", "fluid.yield_stress": -1.0},
     "fluid.yield_stress"),
    ({"fluid.regularisation": 0.0}, "fluid.regularisation"),
    ({"fluid.flow_index": 0.0}, "fluid.flow_index"),
    ({"fluid.viscosity_scheme": "semi"}, "fluid.viscosity_scheme"),
    ({"fluid.nu": 11.0}, "fluid.nu"),
    ({"fluid.viscous_tolerance": 0.0}, "fluid.viscous_tolerance"),
])
def test_bad_rheology_values_are_refused_with_the_field_and_range(overrides, key):
    with pytest.raises(ConfigError) as err:
        resolve("still_water", overrides)
    assert str(err.value).startswith(key) and "allowed" in str(err.value)


def test_yield_stress_fluid_needs_the_implicit_step():
    with pytest.raises(ConfigError, match="fluid.viscosity_scheme = 'implicit'"):
        resolve("still_water", {"fluid.rheology": "bingham", "fluid.yield_stress": 10.0})
    cfg = resolve("still_water", {"fluid.rheology": "bingham", "fluid.yield_stress": 10.0,
                                  "fluid.viscosity_scheme": "implicit", "fluid.nu": 10.0})
    assert cfg.fluid.rheology == "bingham" and cfg.fluid.nu == 10.0
    # judged after the scene's own defaults: the seal scene's file supplies the implicit step for its mud
    seal = resolve("seal_gap", {"fluid.rheology": "bingham", "fluid.yield_stress": 10.0})
    assert seal.fluid.viscosity_scheme == "implicit" and seal.fluid.yield_stress == 10.0


def test_defaults_keep_the_explicit_newtonian_step():
    from mps_opt.run import _time_step, kernel_setup

    cfg = resolve("still_water")
    assert (cfg.fluid.viscosity_scheme, cfg.fluid.rheology) == ("explicit", "newtonian")
    assert kernel_setup(cfg, 0.01, 2).implicit_viscosity is None
    nu = 1.0
    capped = _time_step(cfg, 0.01, 1.0, 0.0, nu)
    assert capped == pytest.approx(cfg.run.viscous_number * 0.01**2 / nu)
    implicit = resolve("still_water", {"fluid.viscosity_scheme": "implicit"})
    assert _time_step(implicit, 0.01, 1.0, 0.0, nu) == pytest.approx(implicit.run.courant * 0.01 / 1.0)
    setup = kernel_setup(implicit, 0.01, 2, nu=0.5)
    assert setup.implicit_viscosity.rheology.nu == 0.5 and setup.implicit_viscosity.tolerance == 1e-6
