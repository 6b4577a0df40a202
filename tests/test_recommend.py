"""`python -m mps_opt.recommend`: the cheapest run meeting a target, the best one named when none does, bad
input refused; and the shipped table is the measured one (every registered method, both scenes)."""
from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pytest

from mps_opt.kernel.source_terms import SOURCE_TERMS
from mps_opt.recommend import load_table, main, recommend

ROWS = [  # scene, group, method, resolution, dim, status, error, cost
    ("still_water", "still_water_2d", "standard", 0.05, 2, "ok", 0.8, 1.0),
    ("still_water", "still_water_2d", "kk", 0.05, 2, "ok", 0.3, 1.1),
    ("still_water", "still_water_2d", "kk", 0.025, 2, "ok", 0.1, 4.0),
    ("still_water", "still_water_3d", "kk", 0.1, 3, "ok", 0.2, 30.0),
    ("still_water", "still_water_2d", "hs", 0.01, 2, "diverged", float("nan"), 60.0),
]


@pytest.fixture
def table(tmp_path):
    df = pd.DataFrame(ROWS, columns=["scene", "group", "method", "resolution", "dim", "status", "error",
                                     "cpu_s_per_simulated_s"])
    df["error_metric"] = "gradient_error_pct"
    path = tmp_path / "speed_accuracy.csv"
    df.to_csv(path, index=False)
    return path


def test_cheapest_run_meeting_the_target(table):
    best, meets, _ = recommend(load_table(str(table)), "still_water", 0.25)
    assert (best["method"], best["resolution"], best["dim"]) == ("kk", 0.025, 2)  # 4 CPU s beats 3D's 30
    assert list(meets["cpu_s_per_simulated_s"]) == [4.0, 30.0]
    best, _, _ = recommend(load_table(str(table)), "still_water", 0.25, dims=(3,))
    assert best["dim"] == 3


def test_no_run_meets_the_target_names_the_best(table, capsys):
    assert main(["still_water", "--target", "0.01", "--table", str(table)]) == 1
    assert "most accurate was kk at d/h = 0.025" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["nowhere", "--target", "1"], ["still_water", "--target", "-1"]])
def test_bad_input_is_refused(table, argv):
    r = subprocess.run([sys.executable, "-m", "mps_opt.recommend", *argv, "--table", str(table)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.startswith("error:") and "Traceback" not in r.stderr


def test_shipped_table_covers_every_method_and_scene():
    t = load_table(None)
    assert {"still_water", "rotating_cylinder"} <= set(t["scene"])
    names = {"standard": "standard", "tanaka_masunaga": "tanaka_masunaga", "hs": "khayyer_gotoh_hs",
             "ecs": "khayyer_gotoh_ecs"}
    assert set(names.values()) | {"kondo_koshizuka"} == set(SOURCE_TERMS)
    assert set(names) | {"kk_optimum", "kk_report", "cmps"} <= set(t["method"])
    assert t.groupby("group")["resolution"].nunique().min() >= 3


def test_recommendation_prints_the_parameters_and_a_command_that_resolves_to_the_measured_case(capsys):
    """Every shipped row's printed command is a valid run config carrying that method's parameters."""
    import shlex

    from mps_opt.config import resolve
    from mps_opt.recommend import how_to_run, load_cases

    cases = load_cases(None)
    table = load_table(None)
    for _, row in table.iterrows():
        params, cmd = how_to_run(row, cases)
        words = shlex.split(cmd)
        assert words[:4] == ["python", "-m", "mps_opt.run", row["scene"]]
        sets = dict(w.split("=", 1) for w in words[words.index("--dim") + 2:] if w != "--set")
        cfg = resolve(row["scene"], {"scene.dim": int(words[words.index("--dim") + 1]), **sets})
        res = cfg.scene.dD if row["scene"] == "rotating_cylinder" else cfg.scene.dh
        assert res == pytest.approx(row["resolution"])
        for key, value in cases.methods[row["method"]].items():
            section, name = key.split(".")
            assert str(getattr(getattr(cfg, section), name)).lower() == str(value).lower() or \
                getattr(getattr(cfg, section), name) == pytest.approx(value)
            assert key in params
    assert main(["still_water", "--target", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "parameters: source.name = " in out and "run it: python -m mps_opt.run still_water --dim" in out
