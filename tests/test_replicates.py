"""Replicate statistics (mps_opt.analysis.replicates) against their definitions and their nominal coverage on
synthetic data with a known truth."""
import numpy as np
import pytest
from scipy import stats

from mps_opt.analysis.replicates import ratio_interval, summarise


def test_summary_is_the_t_interval():
    v = np.array([1.0, 2.0, 4.0, 3.0, 5.0])
    s = summarise(v)
    se = v.std(ddof=1) / np.sqrt(5)
    assert (s.mean, s.se, s.n, s.runs) == (3.0, pytest.approx(se), 5, 5)
    assert s.hi - s.mean == pytest.approx(stats.t.ppf(0.975, 4) * se)


def test_diverged_runs_count_as_runs_without_values():
    s = summarise([1.0, np.nan, 3.0])
    assert (s.n, s.runs, s.mean) == (2, 3, 2.0) and "n 2 of 3" in s.text()
    assert summarise([np.nan, np.nan]).text().startswith("-")
    assert np.isnan(ratio_interval([1.0, np.nan], [1.0, 2.0])[0])


@pytest.mark.parametrize("cv", [0.1, 0.4])
def test_intervals_cover_the_truth_at_their_nominal_rate(cv):
    """2000 synthetic comparisons of 5 against 5 normal replicates (true means 2 and 1, true ratio 2): the
    mean's t interval covers 95 % (binomial 3-sigma band ±1.5 %); the log-ratio interval 95-98.5 % (it is
    slightly conservative: measured 96-97 %)."""
    rng = np.random.default_rng(11)
    hit_mean = hit_ratio = 0
    trials = 2000
    for _ in range(trials):
        a, b = rng.normal(2.0, 2.0 * cv, 5), rng.normal(1.0, cv, 5)
        s = summarise(a)
        hit_mean += s.lo <= 2.0 <= s.hi
        _, lo, hi = ratio_interval(a, b)
        hit_ratio += lo <= 2.0 <= hi
    assert 0.935 <= hit_mean / trials <= 0.965
    assert 0.935 <= hit_ratio / trials <= 0.985
