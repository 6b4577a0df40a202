"""Analysis and report on a synthetic results table with diverged runs: both diverged-run policies,
the divergence classifier, a feasible optimum, re-filtering, summary and report rendering."""

from __future__ import annotations

import json
import tomllib
from importlib.resources import files

import numpy as np
import pandas as pd
import pytest

from mps_opt.report import render_report
from mps_opt.analysis.study_analysis import analyse, filter_surfaces
from mps_opt.study.definition import parse_study
from mps_opt.analysis.summary import build_summary

LEVELS = [0.1, 0.325, 0.55, 0.775, 1.0]


def _study():
    data = tomllib.loads(files("mps_opt.studies").joinpath("smoke.toml").read_text())
    data["study"]["levels"] = {"beta": LEVELS, "gamma": LEVELS}
    return parse_study(data, "synthetic")


def _table() -> pd.DataFrame:
    rows = []
    for dh, shift in ((0.125, 0.0), (0.1, 0.02)):
        for b in LEVELS:
            for g in LEVELS:
                diverged = b < 0.4 and g < 0.2
                rows.append({
                    "beta": b, "gamma": g, "dh": dh, "dim": 2, "key": f"{dh}-{b}-{g}",
                    "status": "diverged" if diverged else "ok", "reason": "blow-up" if diverged else "",
                    "max_velocity": 20.0 if diverged else 0.1 + 0.3 * (1 - g) * (1 - b) + shift,
                    "gradient_error_pct": np.nan if diverged else
                    0.1 + 0.6 * (b - 0.6) ** 2 + 0.4 * (g - 0.4) ** 2 + shift,
                    "compression_ratio": 0.6 if diverged else 0.99 - 0.04 * (1 - g),
                    "pressure_std_pct": np.inf if diverged else 0.5 + b + 0.5 * g,
                    "pressure_scatter_pct": 1.0, "probe_mean_error_pct": -1.0,
                    "timings.wall_s": 0.1 + dh,
                })
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def analysis():
    return analyse(_table(), _study())


def test_both_policies_fit(analysis):
    assert set(analysis.policies) == {"clip", "mask"} and analysis.primary == "clip"
    clip, mask = analysis.policies["clip"], analysis.policies["mask"]
    n, n_bad = 25, 2
    for res in ("dh=0.125", "dh=0.1"):
        assert int(clip.surfaces[res]["gradient_error_pct"].used.sum()) == n
        assert int(mask.surfaces[res]["gradient_error_pct"].used.sum()) == n - n_bad
        assert clip.stability[res] is None
        p_stable = mask.stability[res].predict_proba_stable(np.array([[0.1, 0.1], [0.9, 0.9]]))
        assert p_stable[0] < p_stable[1]
    d = analysis.diagnostics
    assert len(d) == 2 * 2 * 4 and d["q2"].notna().all()


def test_feasible_optimum_inside_the_region(analysis):
    o = analysis.main.optimum
    assert o["feasible"] and o["p_feasible"] > 0.0
    assert 0.3 < o["beta"] < 0.9 and 0.1 <= o["gamma"] < 0.8
    assert 0.0 < analysis.main.areas["intersection"] <= min(analysis.main.areas["dh=0.1"],
                                                            analysis.main.areas["dh=0.125"])
    assert set(analysis.standard) == {"dh=0.125", "dh=0.1"}
    assert not analysis.pareto.empty


def test_refilter_with_a_stricter_threshold(analysis):
    main = analysis.main
    strict = {**analysis.thresholds, "gradient_error_pct": "< 0.05"}
    f = filter_surfaces(main.surfaces, main.stability, strict, analysis.grid, score="pressure_std_pct")
    assert f["areas"]["intersection"] == 0.0 and not f["optimum"]["feasible"]


def test_summary_and_report_render(analysis, tmp_path):
    counts = {"runs_total": 50, "runs_reused": 0, "runs_computed": 50, "runs_diverged": 4}
    summary = build_summary(analysis, counts, {"total": 0, "computed": 0, "reused": 0}, {}, 1.0)
    json.dumps(summary, allow_nan=False)
    assert summary["optimum"]["feasible"] and summary["feasible_area_by_policy"].keys() == {"clip", "mask"}
    paths = render_report(tmp_path, analysis, summary, {})
    names = {p.name for p in paths}
    assert {"fig3_surfaces.png", "fig4_filter.png", "index.md", "index.html"} <= names
    assert "fig5_pressure_profile.png" not in names  # no figure re-runs given
    md = (tmp_path / "report" / "index.md").read_text()
    assert "**Optimum (beta, gamma)" in md and "Figure re-runs are not available" in md


def _best_score_study():
    data = tomllib.loads(files("mps_opt.studies").joinpath("smoke.toml").read_text())
    data["study"]["levels"] = {"beta": LEVELS, "gamma": LEVELS}
    data["select"]["rule"] = "best_score"
    data["select"]["grid"] = 41
    return parse_study(data, "synthetic")


def test_a_loose_filter_is_reported_as_not_binding():
    """Every threshold met everywhere: nothing is active and the surface is fully feasible."""
    a = analyse(_table(), _best_score_study(), thresholds={"max_velocity": "< 100", "compression_ratio": "> 0.1"})
    b = a.binding
    assert b["active"] == []
    for r in b["resolutions"].values():
        assert r["surface_feasible"] == 1.0
        assert r["runs_feasible"] == pytest.approx(23 / 25)  # the two diverged runs fail


def _smooth_table() -> pd.DataFrame:
    """No divergence, smooth objectives: the score pressure_std = 0.5 + beta + gamma / 2 is best at the corner
    (0.1, 0.1); gradient_error = 0.1 + 0.6 (beta - 0.6)^2 + 0.4 (gamma - 0.4)^2 is 0.286 there."""
    rows = []
    for dh in (0.125, 0.1):
        for b in LEVELS:
            for g in LEVELS:
                rows.append({"beta": b, "gamma": g, "dh": dh, "dim": 2, "key": f"{dh}-{b}-{g}", "status": "ok",
                             "reason": "", "max_velocity": 0.1 + 0.01 * b, "compression_ratio": 0.99,
                             "gradient_error_pct": 0.1 + 0.6 * (b - 0.6) ** 2 + 0.4 * (g - 0.4) ** 2,
                             "pressure_std_pct": 0.5 + b + 0.5 * g, "pressure_scatter_pct": 1.0,
                             "probe_mean_error_pct": -1.0, "timings.wall_s": 0.1})
    return pd.DataFrame(rows)


def test_a_binding_threshold_is_named_active():
    """gradient_error < 0.2 excludes the score's corner, so it is active (and without it the optimum goes to
    the corner); max_velocity < 100 is met everywhere and is not."""
    th = {"gradient_error_pct": "< 0.2", "max_velocity": "< 100"}
    a = analyse(_smooth_table(), _best_score_study(), thresholds=th)
    b = a.binding
    assert a.main.optimum["feasible"]
    assert b["active"] == ["gradient_error_pct"]
    for r in b["resolutions"].values():
        assert 0.2 < r["surface_feasible"] < 0.8
        assert r["per_threshold"]["max_velocity"] == 1.0
    without = b["optimum_without"]["gradient_error_pct"]
    assert without["beta"] == pytest.approx(0.1, abs=0.03) and without["gamma"] == pytest.approx(0.1, abs=0.03)
    assert a.main.optimum["beta"] > 0.15


def test_optimum_region_is_tight_on_a_clear_minimum_and_wide_on_noise():
    """Clear minimum: the score 0.5 + beta + gamma/2 (exact, no noise) is lowest at the corner (0.1, 0.1), so
    the 95 % credible set is a few nodes there and holds the point optimum. Pure noise: the same table with the
    score replaced by 0.5 + N(0, 0.05) has no best point, and the set spreads over much of the domain."""
    study = _best_score_study()
    clear = analyse(_smooth_table(), study, thresholds={"max_velocity": "< 100"})
    r = clear.region
    assert r is not None and r["set_fraction"] < 0.05
    assert r["bounds"]["beta"][0] == pytest.approx(0.1) and r["bounds"]["gamma"][0] == pytest.approx(0.1)
    assert r["p_point"] >= 0.2
    table = _smooth_table()
    rng = np.random.default_rng(3)
    table["pressure_std_pct"] = 0.5 + rng.normal(0.0, 0.05, len(table))
    noisy = analyse(table, study, thresholds={"max_velocity": "< 100"}).region
    assert noisy["set_fraction"] > 0.2 and noisy["p_best_max"] < 0.3


def test_report_of_a_study_without_the_still_water_metrics(tmp_path):
    """A rotating or dam-break study records its own objectives only: the report draws no compression figure
    (there is no compression ratio), and the speed-accuracy figure plots the study's objectives instead."""
    data = tomllib.loads(files("mps_opt.studies").joinpath("smoke.toml").read_text())
    data["study"]["levels"] = {"beta": LEVELS, "gamma": LEVELS}
    data["surrogate"]["objectives"] = {"surface_rms_error": {"log": True, "clip": 1.0},
                                       "volume_change_pct": {"log": True, "clip": 100.0}}
    data["filter"] = {"surface_rms_error": "< 0.2", "volume_change_pct": "< 3.0"}
    data["select"] = {"score": "surface_rms_error", "grid": 41}
    data.pop("validate")
    study = parse_study(data, "synthetic")
    rows = [{"beta": b, "gamma": g, "dh": dh, "dim": 2, "key": f"{dh}-{b}-{g}", "status": "ok", "reason": "",
             "surface_rms_error": 0.05 + 0.3 * (1 - b) * g + 0.01 * dh, "volume_change_pct": 0.5 + 4.0 * g,
             "timings.wall_s": 0.1 + dh} for dh in (0.125, 0.1) for b in LEVELS for g in LEVELS]
    a = analyse(pd.DataFrame(rows), study)
    summary = build_summary(a, {"runs_total": 50, "runs_reused": 0, "runs_computed": 50, "runs_diverged": 0},
                            {"total": 0, "computed": 0, "reused": 0}, {}, 1.0)
    names = {p.name for p in render_report(tmp_path, a, summary, {})}
    assert "fig_speed_accuracy.png" in names and "fig3_surfaces.png" in names
    assert not {"fig2_compression_vs_gamma.png", "fig2_compression.png"} & names
