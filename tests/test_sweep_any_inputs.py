"""Studies of 1, 3 and 4 inputs end to end on fake still-water runs (records -> results.parquet -> surfaces ->
summary -> report, as `report DIR` does it), `predict` equal to the saved surfaces (Python and CLI), its bad
points refused by name, and the two shipped new studies: through the fake run at their shipped size, and
for real at a tiny size (d/h 0.125, 0.05 s)."""

from __future__ import annotations

import json
import tomllib
from importlib.resources import files

import numpy as np
import pandas as pd
import pytest

from fake_runs import fake_study, run_fake_study
from helpers import run_sweep_cli
from mps_opt.sweep import predict
from mps_opt.analysis.study_analysis import load_surrogates
from mps_opt.study.definition import StudyError, expand, load_study, parse_study

FIGURES = {1: ("fig3_curves", "fig4_filter_curves", "fig_p_feasible_curves", "fig2_compression_vs_gamma"),
           3: ("fig3_slices", "fig_profiles", "fig4_filter_slices", "fig_p_feasible_slices", "fig2_compression"),
           4: ("fig3_slices", "fig_profiles", "fig4_filter_slices", "fig_p_feasible_slices", "fig2_compression")}


_run = run_sweep_cli


@pytest.fixture(scope="module")
def fake_dirs(tmp_path_factory):
    """name -> (study, run dir, summary) of the fake 1-, 3- and 4-input studies."""
    base = tmp_path_factory.mktemp("any-inputs")
    out = {}
    for name in ("d1", "d3", "d4"):
        study = fake_study(name, base)
        out[name] = (study, base / name, run_fake_study(study, base / name))
    return out


@pytest.mark.parametrize("name", ["d1", "d3", "d4"])
def test_study_end_to_end(fake_dirs, name):
    study, run_dir, summary = fake_dirs[name]
    d = len(study.axes)
    df = pd.read_parquet(run_dir / "results.parquet")
    assert list(df.columns[:d + 2]) == [*study.inputs, "dh", "dim"] and len(df) == len(study.points) * len(study.dh)
    assert [i["name"] for i in summary["inputs"]] == list(study.inputs)
    o = summary["optimum"]
    for axis in study.axes:
        assert axis.lo <= o[axis.name] <= axis.hi
    assert o["feasible"] and set(o["metrics"]) == set(summary["resolutions"])
    assert set(summary["surface_q2"][summary["resolutions"][0]]) == set(study.surrogate.objectives)
    report = run_dir / "report"
    md = (report / "index.md").read_text()
    for fig in (*FIGURES[d], "fig_loo", "fig_speed_accuracy"):
        assert (report / f"{fig}.png").stat().st_size > 1000, fig
        assert f"]({fig}.png)" in md
    assert "fig3_surfaces.png" not in md and "fig4_filter.png" not in md
    names = study.inputs[0] if d == 1 else "(" + ", ".join(study.inputs) + ")"
    assert f"**Optimum {names} = " in md and "- inputs: " in md
    for axis in study.axes:
        assert f"length_scale_{axis.name}" in md


@pytest.mark.parametrize("name", ["d1", "d3", "d4"])
def test_predict_equals_the_surfaces(fake_dirs, name):
    study, run_dir, summary = fake_dirs[name]
    o = summary["optimum"]
    at_optimum = predict(run_dir, **{n: o[n] for n in study.inputs})
    for res, r in at_optimum["resolutions"].items():
        assert r["p_feasible"] == pytest.approx(o["p_feasible_by_resolution"][res], rel=1e-9, abs=1e-12)
        for obj, m in r["objectives"].items():
            assert m["mean"] == pytest.approx(o["metrics"][res][obj]["mean"], rel=1e-9)
            assert m["std"] == pytest.approx(o["metrics"][res][obj]["std"], rel=1e-9)
    rng = np.random.default_rng(0)
    point = {a.key: float(a.from_range_unit(rng.uniform())) for a in study.axes}  # by run-config key too
    got = predict(run_dir, policy="mask", **point)
    saved = load_surrogates(run_dir)["policies"]["mask"]["surfaces"]
    X = np.array([[point[a.key] for a in study.axes]])
    for res, by in saved.items():
        for obj, surface in by.items():
            mean, std = surface.predict(X)
            assert got["resolutions"][res]["objectives"][obj] == {"mean": float(mean[0]), "std": float(std[0])}
        assert got["resolutions"][res]["p_stable"] is not None
    code, stdout, _ = _run(["predict", str(run_dir), *[f"{k}={v!r}" for k, v in point.items()], "--policy", "mask",
                            "--json"])
    assert code == 0 and json.loads(stdout)["resolutions"] == got["resolutions"]
    code, stdout, _ = _run(["predict", str(run_dir), *[f"{a.name}={a.lo!r}" for a in study.axes]])
    assert code == 0 and "P(feasible)" in stdout and all(a.name in stdout for a in study.axes)


def test_predict_refuses_bad_points_by_name(fake_dirs, tmp_path):
    study, run_dir, _ = fake_dirs["d3"]
    ok = {a.name: a.lo for a in study.axes}
    for params, needle in [({**ok, "courant": 0.6}, "courant = 0.6: outside the study's range [0.1, 0.5]"),
                           ({k: v for k, v in ok.items() if k != "relaxation"}, "relaxation: missing"),
                           ({**ok, "courrant": 0.2}, "did you mean 'courant'"),
                           ({**ok, "relaxation": "abc"}, "relaxation = 'abc': not a number")]:
        with pytest.raises(StudyError, match=needle.replace("[", r"\[").replace("]", r"\]")):
            predict(run_dir, **params)
        code, stdout, stderr = _run(["predict", str(run_dir), *[f"{k}={v}" for k, v in params.items()]])
        assert code == 2 and stdout == "" and len(stderr.strip().splitlines()) == 1 and needle in stderr
    code, _, stderr = _run(["predict", str(tmp_path), "beta=0.5"])
    assert code == 2 and "no surrogates.pkl" in stderr


# --------------------------------------------------------------------------- shipped studies

SHIPPED = ("tanaka-gamma", "standard-relaxation-compressibility")


def _shipped(name: str, **study_edits) -> dict:
    data = tomllib.loads(files("mps_opt.studies").joinpath(f"{name}.toml").read_text())
    data["study"].update(study_edits)
    return data


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_study_through_the_fake_run(name, tmp_path):
    """Its resolutions and settings with every other level (the full design is expanded in test_studies)."""
    assert len(expand(load_study(name))) == {"tanaka-gamma": 22, "standard-relaxation-compressibility": 84}[name]
    data = _shipped(name)
    data["study"]["levels"] = {k: v[::2] for k, v in data["study"]["levels"].items()}
    data["surrogate"]["restarts"] = 1
    study = parse_study(data, name)
    summary = run_fake_study(study, tmp_path / "run")
    assert summary["optimum"] is not None and set(summary["optimum"]) >= set(study.inputs)
    assert (tmp_path / "run" / "report" / "index.md").is_file()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_study_runs_for_real_at_a_tiny_size(name, tmp_path):
    """The real kernel at d/h 0.125 and 0.05 s, three levels per axis, surfaces and figure re-runs included."""
    import tomli_w

    full = load_study(name)
    levels = {k: [v[0], v[len(v) // 2], v[-1]] for k, v in _shipped(name)["study"]["levels"].items()}
    data = _shipped(name, dh=[0.125], levels=levels)
    data["study"]["set"]["run.end_time"] = 0.05
    data["surrogate"]["restarts"] = 0
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(data))
    code, stdout, stderr = _run(["--study", str(path), "--out", str(tmp_path / "run"), "--executor", "serial",
                                 "--progress", "off"])
    assert code == 0, stdout + stderr
    run_dir = tmp_path / "run"
    df = pd.read_parquet(run_dir / "results.parquet")
    assert set(df["status"]) <= {"ok", "diverged"} and list(df.columns[:len(full.axes)]) == list(full.inputs)
    cfg = json.loads(next((run_dir / "records").glob("*.json")).read_text())["config"]
    assert cfg["source"]["name"] == {"tanaka-gamma": "tanaka_masunaga",
                                     "standard-relaxation-compressibility": "standard"}[name]
    summary = json.loads((run_dir / "summary.json").read_text())
    expected_runs = 2 if full.standard is not None else 1  # the standard point (gamma = 0.05) and the optimum
    assert summary["figure_runs"] == {"total": expected_runs, "computed": expected_runs, "reused": 0, "missing": 0}
    assert (run_dir / "report" / "fig6_probe_pressure.png").is_file()
    o = summary["optimum"]
    assert predict(run_dir, **{n: o[n] for n in full.inputs})["p_feasible_min"] == pytest.approx(o["p_feasible"])
