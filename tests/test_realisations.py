"""Independent realisations (run.seed) and the drift-free probe objective (metrics.detrended_std)."""
import numpy as np
import pytest

from mps_opt.config import ConfigError, resolve
from mps_opt.kernel.particles import FLUID, jittered_fluid
from mps_opt.metrics import detrended_std, settle_time
from mps_opt.run import simulate
from mps_opt.scenes import SCENES


def test_detrending_removes_a_linear_drift_exactly():
    """y = a + b t + r with r orthogonal to span{1, t}: the detrended std is std(r) and the slope b, exactly."""
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0.5, 1.5, 101))
    basis = np.column_stack([np.ones_like(t), t])
    noise = rng.normal(0.0, 0.3, t.size)
    r = noise - basis @ np.linalg.lstsq(basis, noise, rcond=None)[0]
    std, slope = detrended_std(t, 2.0 - 7.5 * t + r)
    assert std == pytest.approx(np.std(r), rel=1e-12)
    assert slope == pytest.approx(-7.5, rel=1e-12)
    assert detrended_std(t, 3.0 + 0.0 * t)[0] == pytest.approx(0.0, abs=1e-12)


def test_settling_test():
    t = np.linspace(0.0, 1.0, 11)
    speed = np.array([9, 5, 3, 0.5, 2, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    assert settle_time(t, speed, 0.0, 1.0) == pytest.approx(0.5)  # after the last excursion at t = 0.4
    assert settle_time(t, speed, 0.7, 1.0) == pytest.approx(0.7)  # never before the window start
    assert np.isnan(settle_time(t, np.full(11, 2.0), 0.0, 1.0))


def test_jitter_moves_fluid_only_within_its_amplitude_and_the_seed_fixes_it():
    cfg = resolve("still_water", {"scene.dh": 0.05})
    scene = SCENES["still_water"].build(cfg)
    a = jittered_fluid(scene.pos, scene.ptype, 0.01 * scene.l0, 7)
    assert np.array_equal(a, jittered_fluid(scene.pos, scene.ptype, 0.01 * scene.l0, 7))
    assert not np.array_equal(a, jittered_fluid(scene.pos, scene.ptype, 0.01 * scene.l0, 8))
    fluid = scene.ptype == FLUID
    assert np.array_equal(a[~fluid], scene.pos[~fluid])
    d = np.abs(a[fluid] - scene.pos[fluid])
    assert d.max() <= 0.01 * scene.l0 and d.max() > 0.005 * scene.l0


def test_same_seed_is_bit_identical_and_seeds_change_the_realisation():
    kw = {"scene.dh": 0.05, "run.end_time": 0.2, "method.name": "kk_report"}
    a = simulate(resolve("still_water", {**kw, "run.seed": 1}))
    b = simulate(resolve("still_water", {**kw, "run.seed": 1}))
    c = simulate(resolve("still_water", {**kw, "run.seed": 2}))
    lattice = simulate(resolve("still_water", kw))
    assert a.metrics == b.metrics
    assert np.array_equal(a.timeseries["probe_pressure"], b.timeseries["probe_pressure"])
    assert not np.array_equal(a.timeseries["probe_pressure"], c.timeseries["probe_pressure"])
    assert not np.array_equal(a.timeseries["probe_pressure"], lattice.timeseries["probe_pressure"])
    assert a.to_record()["seed"] == 1 and lattice.to_record()["seed"] is None


def test_seed_must_be_a_whole_number_in_range():
    with pytest.raises(ConfigError, match="run.seed"):
        resolve("still_water", {"run.seed": -1})
    with pytest.raises(ConfigError, match="run.seed"):
        resolve("still_water", {"run.seed": "1.5"})
    assert resolve("still_water", {"run.seed": "3"}).run.seed == 3
