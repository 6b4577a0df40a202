"""Records that tell the truth and runs that survive a splash (robustness issue, items 9-12).

Truth used: a diverged run measured nothing (its metrics must be NaN, not the t = 0 sample's perfect values);
the maximum over every step does not depend on how often the metrics are sampled; a parked particle has no
neighbour; the still-water defaults scale with sqrt(h/g), so the step count per unit of t sqrt(g/h) is the same at
every depth."""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import cached_run
from mps_opt.config import ConfigError, resolve
from mps_opt.kernel.escape import Container, park_escaped
from mps_opt.kernel.particles import FLUID, LOST, WALL
from mps_opt.scenes.base import StepSeries

COARSE = {"scene.dh": 0.1, "run.end_time": 0.3}


def test_diverged_run_records_nan_metrics_with_step_and_reason():
    """A PPE capped at one iteration cannot converge: the run stops at step 1, and none of the metrics that the
    t = 0 lattice would make perfect (max velocity 0, gradient error 0, compression 1) is recorded."""
    r = cached_run("still_water", **COARSE, **{"solver.max_iterations": 1})
    assert r.status == "diverged" and "PPE not converged" in r.reason
    assert r.diverged_at["step"] == 1
    for name in ("max_velocity", "gradient_error_pct", "compression_ratio", "pressure_std_pct"):
        assert math.isnan(r.metrics[name]), name
    rec = r.to_record()
    assert rec["metrics"]["max_velocity"] is None and rec["diverged_at"]["step"] == 1
    assert r.metrics["lost_particles"] == 0


def test_max_velocity_is_over_every_step_not_the_samples():
    """Sampling changes nothing in the dynamics, so the window maximum over every step must not depend on it;
    taken from the samples it would (coarser samples can only miss the peak)."""
    fine = cached_run("still_water", **COARSE, **{"run.sample_interval": 0.002})
    coarse = cached_run("still_water", **COARSE, **{"run.sample_interval": 0.05})
    assert fine.status == coarse.status == "ok"
    assert coarse.metrics["max_velocity"] == fine.metrics["max_velocity"]
    sampled = coarse.timeseries["max_speed"][coarse.timeseries["t"] >= 0.1].max() / math.sqrt(9.81 * 0.1)
    assert coarse.metrics["max_velocity"] >= sampled


def test_step_series_window_max():
    s = StepSeries(t=np.array([0.0, 0.1, 0.2, 0.3]), max_speed=np.array([5.0, 1.0, 3.0, 2.0]))
    assert s.window_max(0.1) == 3.0 and s.window_max(0.25) == 2.0 and math.isnan(s.window_max(0.4))


def _tank():
    """A 2D U of wall particles (x in [0, 10], floor z = 0, top z = 5) with three fluid particles."""
    wall = [(x, 0.0) for x in range(11)] + [(0.0, z) for z in range(1, 6)] + [(10.0, z) for z in range(1, 6)]
    fluid = [(5.0, 1.0), (-3.0, 7.0), (11.0, 2.0)]  # inside; spilled over the left wall; through the right wall
    pos = np.array(wall + fluid, dtype=float)
    ptype = np.array([WALL] * len(wall) + [FLUID] * 3, dtype=np.int8)
    return pos, ptype


def test_escaped_particles_are_parked_apart_and_classified():
    pos, ptype = _tank()
    box = Container.of_scene(pos, ptype, pos.min(axis=0) - 2.0, pos.max(axis=0) + 2.0, list_radius=3.6)
    vel = np.ones_like(pos)
    p = np.ones(len(pos))
    new_pos, new_vel, new_p, new_ptype, spilled, lost = park_escaped(pos, vel, p, ptype, box, n_parked=0)
    assert (spilled, lost) == (1, 1)
    gone = new_ptype == LOST
    assert gone.sum() == 2 and new_ptype[-3] == FLUID
    assert np.all(new_vel[gone] == 0.0) and np.all(new_p[gone] == 0.0)
    assert ptype[-1] == FLUID and pos[-1, 0] == 11.0  # inputs untouched
    # a parked particle is farther than the list radius from every other particle
    d = np.sqrt(((new_pos[gone][:, None, :] - new_pos[None, :, :]) ** 2).sum(axis=2))
    d[d == 0.0] = np.inf
    assert d.min() > 3.6
    # the next escapee takes the next slot, not an occupied one
    again = new_pos.copy()
    again[-3] = (20.0, 1.0)
    more = park_escaped(again, new_vel, new_p, new_ptype, box, n_parked=2)
    assert more[5] == 1 and not any(np.allclose(more[0][-3], q) for q in new_pos[gone])


def test_dam_break_splash_does_not_end_the_run():
    """The collapse runs on past the far wall's run-up, which splashes over the tank walls (README, dam break):
    the run stays ok, with the spilled water counted as volume loss, and nothing leaks through a wall."""
    r = cached_run("dam_break", **{"scene.dh": 0.05, "run.end_time": 1.0})
    assert r.status == "ok", r.reason
    assert r.metrics["lost_fraction"] <= 0.005
    assert r.timeseries["spilled_particles"][-1] == r.metrics["spilled_particles"]


def test_still_water_defaults_scale_with_depth():
    """End time and sampling scale with sqrt(h/g): 1.5 s at h = 0.1 m, i.e. t sqrt(g/h) = 14.85 at every h."""
    for h in (0.05, 0.1, 0.5):
        cfg = resolve("still_water", {"scene.height": h})
        assert cfg.run.end_time * math.sqrt(9.81 / h) == pytest.approx(1.5 * math.sqrt(9.81 / 0.1))


def test_still_water_end_time_scales_with_the_crossing_time_of_wide_tanks():
    """A tank wider than deep gets width/height times the square tank's time (the start-up wave crosses it at
    sqrt(g h)); a narrower one keeps the square tank's."""
    square = resolve("still_water", {"scene.height": 0.2}).run.end_time
    assert resolve("still_water", {"scene.height": 0.2, "scene.aspect": 4}).run.end_time == pytest.approx(4 * square)
    assert resolve("still_water", {"scene.height": 0.2, "scene.aspect": 0.5}).run.end_time == square
    assert resolve("still_water", {"scene.width": 0.3}).run.end_time == pytest.approx(4.5)


def test_still_water_aspect_sets_the_width():
    from mps_opt.scenes import SCENES

    cfg = resolve("still_water", {"scene.height": 0.2, "scene.aspect": 4, "scene.dh": 0.05})
    scene = SCENES["still_water"].build(cfg)
    fluid = scene.pos[scene.ptype == FLUID]
    assert fluid[:, 0].max() - fluid[:, 0].min() + scene.l0 == pytest.approx(0.8)
    with pytest.raises(ConfigError, match="scene.aspect"):
        resolve("still_water", {"scene.aspect": 2, "scene.width": 0.3})


def test_still_water_viscosity_keeps_the_screened_reynolds_number():
    """Default nu keeps Re_h = h sqrt(g h) / nu of the screened tank (0.1 m, 1e-4 m^2/s) at every depth and gravity;
    an explicit fluid.nu wins (also when a record's config is read back)."""
    from mps_opt.config import from_dict

    re_ref = 0.1 * math.sqrt(9.81 * 0.1) / 1e-4
    for h, g in ((0.05, 9.81), (0.1, 9.81), (0.5, 9.81), (0.2, 1.62)):
        cfg = resolve("still_water", {"scene.height": h, "fluid.gravity": g})
        assert h * math.sqrt(g * h) / cfg.fluid.nu == pytest.approx(re_ref, rel=1e-12)
        assert from_dict(cfg.to_dict()) == cfg
    assert resolve("still_water").fluid.nu == 1e-4
    assert resolve("still_water", {"scene.height": 0.5, "fluid.nu": 1e-6}).fluid.nu == 1e-6


def test_shape_table_marks_each_goal_and_reynolds_number():
    import pandas as pd

    from mps_opt.report.still_water_shapes import DEFAULT_GOALS, shape_table

    df = pd.DataFrame({"key": ["a", "b", "c"], "group": "g", "method": "m", "status": ["ok", "ok", "diverged"],
                       "max_velocity": [0.01, 0.09, np.nan], "gradient_error_pct": [0.1, 0.1, np.nan],
                       "compression_ratio": [0.995, 1.0, np.nan], "timings.simulated_s": [1.5, 3.354, 1.0]})
    recs = {k: {"config": {"fluid": {"nu": 1e-4, "gravity": 9.81},
                           "scene": {"dim": 2, "height": h, "dh": 0.025, "width": None, "aspect": None}}}
            for k, h in zip("abc", (0.1, 0.5, 0.5))}
    t = shape_table(df, recs, DEFAULT_GOALS).set_index("key")
    assert t.loc["a", "re_h"] == pytest.approx(990.45, rel=1e-4)
    assert t.loc["b", "re_h"] == pytest.approx(0.5 * math.sqrt(9.81 * 0.5) / 1e-4)
    assert t.loc["b", "settle_units"] == pytest.approx(14.85, rel=1e-3)
    assert t["meets_all"].tolist() == [True, False, False]
    assert t["aspect"].tolist() == [1.0, 1.0, 1.0]


def test_partial_case_study_never_replaces_a_fuller_one(tmp_path):
    """A case study re-analysed with records missing writes its table, report and summary under partial/ and says
    so (exit 1); the fuller results.parquet beside it is left as it was."""
    import contextlib
    import io
    import shutil

    from mps_opt.sweep.cli import main

    study = tmp_path / "tiny.toml"
    study.write_text('''schema = 1
kind = "cases"
[study]
name = "tiny"
description = "two coarse still-water runs"
report = "still_water_shapes"
[methods.standard]
"source.name" = "standard"
[[groups]]
name = "g"
scene = "still_water"
methods = ["standard"]
[groups.set]
"scene.dh" = 0.125
"run.end_time" = 0.05
[groups.axes]
"scene.aspect" = [1.0, 2.0]
[executor]
kind = "serial"
''')
    out = tmp_path / "run"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["--study", str(study), "--out", str(out), "--progress", "off"]) == 0
    full = (out / "results.parquet").read_bytes()
    first = sorted((out / "records").glob("*.json"))[0]
    shutil.move(first, tmp_path / first.name)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["report", str(out)]) == 1
    assert "PARTIAL: 1 of 2 runs missing" in buf.getvalue()
    assert (out / "results.parquet").read_bytes() == full
    assert (out / "partial" / "results.parquet").is_file() and (out / "partial" / "report" / "index.md").is_file()
