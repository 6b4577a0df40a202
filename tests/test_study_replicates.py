"""Replicated design points in response-surface studies (study.replicates, study.replicated_points)."""
import tomllib
from importlib.resources import files

import numpy as np
import pytest

from mps_opt.study.definition import StudyError, expand, parse_study, study_to_dict


def _smoke(**study):
    data = tomllib.loads(files("mps_opt.studies").joinpath("smoke.toml").read_text())
    data["study"].update(study)
    return parse_study(data, "test")


def test_replicated_points_get_seeds_the_others_one_realisation():
    s = _smoke(replicates=3, replicated_points=4)
    designs = expand(s)
    n_points, n_dh = len(s.points), len(s.dh)
    assert len(designs) == n_dh * ((n_points - 4) + 4 * 3)
    seeds = [d["run_config"]["run"]["seed"] for d in designs]
    assert set(seeds) == {1, 2, 3} and all(d["labels"]["replicate"] == d["run_config"]["run"]["seed"]
                                           for d in designs)
    keys = {(tuple(d["labels"][k] for k in ("beta", "gamma", "dh")), d["labels"]["replicate"]) for d in designs}
    assert len(keys) == len(designs)  # every (point, seed) once


def test_replicated_subset_starts_at_the_centre_and_spreads():
    s = _smoke(replicates=2, replicated_points=5)
    chosen = [s.points[i] for i in sorted(s.replicated_indices)]
    assert (0.55, 0.55) in chosen
    assert {(0.1, 0.1), (0.1, 1.0), (1.0, 0.1), (1.0, 1.0)} <= set(chosen)  # maximin: the corners next
    U = np.array(chosen)
    d = np.sqrt(((U[:, None] - U[None]) ** 2).sum(-1))[np.triu_indices(len(U), 1)]
    assert d.min() >= 0.6


def test_without_replicates_nothing_changes():
    s = _smoke()
    assert s.replicates == 1 and all(d["run_config"]["run"]["seed"] is None for d in expand(s))
    assert "replicate" not in expand(s)[0]["labels"] and "replicates" not in study_to_dict(s)["study"]


def test_round_trip_and_refusals():
    s = _smoke(replicates=4, replicated_points=3)
    assert parse_study(study_to_dict(s)) == s
    with pytest.raises(StudyError, match="replicated_points: needs study.replicates"):
        _smoke(replicated_points=3)
    with pytest.raises(StudyError, match="study.replicates"):
        _smoke(replicates=0)
    data = tomllib.loads(files("mps_opt.studies").joinpath("smoke.toml").read_text())
    data["study"]["replicates"] = 2
    data["study"]["set"]["run.seed"] = 5
    with pytest.raises(StudyError, match="run.seed is set per run"):
        parse_study(data)
