"""The Pareto table of a study whose score is not one of its Pareto objectives (the tuning studies): it holds the
non-dominated runs, carries the score and is sorted by it."""

import numpy as np
import pandas as pd

from mps_opt.analysis.rows import resolutions
from mps_opt.analysis.tables import pareto_runs
from mps_opt.study.definition import load_study


def test_pareto_table_sorts_by_a_score_outside_the_pareto_objectives():
    study = load_study("tune-tanaka-masunaga")
    assert study.select.score not in study.select.pareto
    rng = np.random.default_rng(3)
    n = 12
    df = pd.DataFrame({"dim": 2, "dh": np.repeat([0.025, 0.015], n // 2), "status": "ok",
                       "gamma": rng.uniform(0.005, 1, n), "re_laplacian": rng.uniform(2.1, 3.1, n),
                       **{k: rng.uniform(0.1, 1, n) for k in study.select.pareto},
                       study.select.score: rng.uniform(0.05, 1, n), "timings.wall_s": 1.0})
    table = pareto_runs(df, study, resolutions(df))
    assert study.select.score in table.columns and len(table) >= 2
    for _, rows in table.groupby("resolution"):
        assert rows[study.select.score].is_monotonic_increasing
