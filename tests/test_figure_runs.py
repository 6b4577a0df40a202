"""Figure re-runs (mps_opt.runs.figure_runs) sample after every time step, so the probe series of report
Fig. 6 is not aliased by the design runs' 0.01 s sampling; everything else is the design point's config."""

from __future__ import annotations

import numpy as np
import pytest

from mps_opt import SOLVER_VERSION
from mps_opt.config import ConfigError, from_dict, resolve
from mps_opt.runs.figure_runs import FIGURE_SAMPLE_INTERVAL, plan_figure_runs
from mps_opt.study.definition import load_study, run_config


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    study = load_study("smoke")
    optimum = {"beta": 0.5, "gamma": 0.25}
    return study, plan_figure_runs(study, tmp_path_factory.mktemp("figs"), optimum, (2, min(study.dh)),
                                   SOLVER_VERSION)


def test_figure_runs_differ_from_their_design_point_only_in_the_sampling(plan):
    study, runs = plan
    assert [r.name for r in runs] == ["standard", "optimum"]
    for run in runs:
        point = {a.name: run.labels[a.name] for a in study.axes}
        design = run_config(study, point, run.labels["dh"], None)
        assert run.run_config["run"]["sample_interval"] == FIGURE_SAMPLE_INTERVAL
        assert design["run"]["sample_interval"] is None
        assert {**run.run_config, "run": {**run.run_config["run"], "sample_interval": None}} == design
        assert from_dict(run.run_config).run.sample_interval == FIGURE_SAMPLE_INTERVAL  # a valid run config


def test_figure_run_config_samples_every_time_step(plan):
    from mps_opt.run import simulate

    _, runs = plan
    cfg = dict(runs[0].run_config)
    cfg["run"] = {**cfg["run"], "end_time": 0.05}
    result = simulate(from_dict(cfg))
    t = np.asarray(result.timeseries["t"])
    assert result.status == "ok"
    assert len(t) == result.timings["steps"] + 1  # the initial state, then once after every step
    assert len(result.timeseries["probe_pressure"]) == len(t)
    assert np.all(np.diff(t) > 0)


def test_sample_interval_is_validated():
    with pytest.raises(ConfigError, match="run.sample_interval"):
        resolve("still_water", {"run.sample_interval": "0"})
    assert resolve("still_water", {"run.sample_interval": repr(FIGURE_SAMPLE_INTERVAL)}).run.sample_interval == \
        FIGURE_SAMPLE_INTERVAL
