"""Still water in a 2D tank (d/h = 0.025, 1.5 s): every registered source term is stable and hydrostatic;
Kondo-Koshizuka at the report's optimum meets the report's accuracy goals. How much quieter one method is than
another is a replicated measurement (benchmarks/method_comparison.py, README), not a single-run assertion."""
import numpy as np
import pytest

from helpers import cached_run
from mps_opt.kernel.source_terms import SOURCE_TERMS


def _assert_still(r):
    m = r.metrics
    assert r.status == "ok", r.reason
    assert r.timeseries["t"][-1] >= 1.0, "stable for at least 1 s of physical time"
    assert m["gradient_error_pct"] < 1.0, "hydrostatic pressure gradient within 1 % of rho g"
    assert 0.95 < m["compression_ratio"] < 1.05
    assert m["max_velocity"] < 0.1, "MPS-Basic's tank moves at 0.11-0.13 sqrt(gh)"
    assert abs(m["probe_mean_error_pct"]) < 5.0, "probe pressure near rho g (h - z)"
    assert np.all(np.isfinite(r.timeseries["probe_pressure"]))


@pytest.mark.parametrize("source", sorted(SOURCE_TERMS))
def test_every_source_term_keeps_still_water_still(source):
    _assert_still(cached_run("still_water", source=source))


def test_cmps_gradient_keeps_still_water_still_at_its_time_step():
    """The antisymmetric CMPS pair force (p_i + p_j) acts on the absolute pressure, a stiffer coupling: stable at
    Courant 0.2, not at the scene's 0.5; used as published, without the moment-matrix correction, which breaks
    its antisymmetry (with it the gradient error is 1.4 %; docs/methods.md)."""
    _assert_still(cached_run("still_water", **{"kernel.pressure_gradient": "cmps", "run.courant": 0.2,
                                               "kernel.gradient_correction": "none",
                                               "source.beta": 0.64, "source.gamma": 0.15}))


def test_published_cmps_local_minimum_cannot_hold_still_water():
    """With the pairwise local minima p^_i + p^_j the CMPS force vanishes in a uniform gradient on the lattice
    (tests/test_higher_order.py), so the water falls through itself: the run must end as diverged, with a reason."""
    r = cached_run("still_water", **{"kernel.pressure_gradient": "cmps_local_min", "run.courant": 0.2,
                                     "scene.dh": 0.05, "run.end_time": 0.5})
    assert r.status == "diverged" and r.reason


def test_kondo_koshizuka_at_the_report_optimum_meets_the_reports_accuracy_goals():
    opt = cached_run("still_water", **{"source.beta": 0.64, "source.gamma": 0.15})
    assert opt.status == "ok"
    o = opt.metrics
    assert o["gradient_error_pct"] < 0.5
    assert o["compression_ratio"] > 0.9
    assert o["max_velocity"] < 0.05


def test_kondo_koshizuka_at_one_is_standard_mps():
    """Same trajectory to round-off over the first steps (the sources agree to solver tolerance)."""
    kw = {"run.end_time": 0.03, "scene.dh": 0.05}
    a = cached_run("still_water", source="standard", **kw)
    b = cached_run("still_water", **{"source.beta": 1.0, "source.gamma": 1.0}, **kw)
    for k in ("max_velocity", "gradient_error_pct", "compression_ratio"):
        assert a.metrics[k] == pytest.approx(b.metrics[k], rel=1e-6, abs=1e-9)


def test_same_config_gives_bit_identical_metrics():
    from mps_opt.config import resolve
    from mps_opt.run import simulate

    cfg = resolve("still_water", {"run.end_time": 0.05, "scene.dh": 0.05, "source.beta": 0.64, "source.gamma": 0.15})
    a, b = simulate(cfg).metrics, simulate(cfg).metrics
    assert a == b


def test_short_3d_cylinder_is_stable():
    """Ten particles deep (the coarsest allowed): stable and hydrostatic, though noisier than 2D at 40."""
    r = cached_run("still_water", **{"scene.dim": 3, "scene.dh": 0.1, "run.end_time": 0.3})
    assert r.status == "ok", r.reason
    assert r.metrics["max_velocity"] < 0.25
    assert r.metrics["gradient_error_pct"] < 3.0
    assert 0.95 < r.metrics["compression_ratio"] < 1.05


def test_unstable_configuration_is_reported_as_diverged():
    """A fixed time step 10x past the Courant limit: the run ends with status diverged and a reason."""
    r = cached_run("still_water", **{"scene.dh": 0.05, "run.dt": 0.02, "run.end_time": 1.0})
    assert r.status == "diverged"
    assert r.reason and r.diverged_at["step"] >= 1 and r.diverged_at["time_s"] > 0
    rec = r.to_record()
    assert rec["status"] == "diverged" and rec["reason"] == r.reason


def test_courant_past_the_stability_limit_is_reported_as_diverged():
    """The stability study (studies/stability.toml) finds Kondo-Koshizuka at the optimum stable up to Courant 1.5
    at d/h = 0.05 and diverged at 2.0: the run must say so, with the detector's reason; at the scene's 0.5 it is ok."""
    kw = {"scene.dh": 0.05, "source.beta": 0.964, "source.gamma": 0.1, "run.end_time": 1.0}
    bad = cached_run("still_water", **kw, **{"run.courant": 2.0})
    assert bad.status == "diverged" and bad.reason and bad.diverged_at["step"] >= 1
    assert cached_run("still_water", **kw, **{"run.courant": 0.5}).status == "ok"
