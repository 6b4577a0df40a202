"""The bearing report on records whose film is known: a film equal to lubrication theory reads zero error, a
fill above the largest film is predicted a pool, and the report writes its table and figures."""
import numpy as np
import pandas as pd
import pytest

from mps_opt.config import resolve
from mps_opt.report.bearing_report import bearing_report, bearing_table, theory_profile
from mps_opt.scenes import SCENES


def _record(fr, fill, shift=0.0, coverage=1.0):
    cfg = resolve("roller_bearing", {"scene.froude_r": fr, "scene.fill": fill})
    info = {**SCENES["roller_bearing"].case(cfg), "l0": cfg.scene.dh * 0.1}
    metrics = {"volume_ratio": 1.0, "film_coverage": coverage, "top_volume_share": 0.5 * coverage}
    th = theory_profile(info, metrics, 36)
    h = (th if th is not None else np.full(36, 0.01)) + shift
    metrics.update({f"film_h_{k:03d}": float(v) for k, v in enumerate(h)})
    return {"status": "ok", "info": info, "metrics": metrics}


class _Camp:
    name, description = "bearing-test", "synthetic"


def test_table_reads_the_film_error_and_the_regimes(tmp_path):
    recs = {"a": _record(3.0, 0.15), "b": _record(3.0, 0.15, shift=5e-4), "c": _record(0.1, 0.15, coverage=0.4)}
    df = pd.DataFrame({"key": list(recs), "group": "speeds", "status": "ok", "dh": 0.025,
                       "timings.cpu_time_s_per_simulated_s": [1.0, 1.0, 1.0]})
    t = bearing_table(df, recs).set_index(df["key"])
    assert t.loc["a", "film_rms_mm"] == pytest.approx(0.0, abs=1e-9)
    assert t.loc["b", "film_rms_mm"] == pytest.approx(0.5, rel=1e-6)  # a uniform 0.5 mm offset
    assert (t.loc["a", "predicted"], t.loc["a", "observed"]) == ("film", "film")
    assert (t.loc["c", "predicted"], t.loc["c", "observed"]) == ("pool", "pool")
    summary = bearing_report(df, _Camp(), recs, tmp_path)
    assert {"film_profiles.png", "regime.png"} <= set(summary["figures"])
    assert (tmp_path / "report" / "index.md").read_text().count("|") > 10


def test_weir_effects_split_the_spiral_into_pumping_and_damming():
    """weir_effects compares each weir with the plain bore at its speed and against the replicate scatter;
    spiral_split's parts rebuild both spiral runs: forward = none + damming + pumping, reversed = none + damming -
    pumping."""
    import pandas as pd

    from mps_opt.report.bearing3d_report import spiral_split, weir_effects

    rows = [("weirs", "none", 1.0, 3.0, None, 0.06), ("weirs", "spiral", 1.0, 3.0, None, 0.12),
            ("reversed", "spiral", -1.0, 3.0, None, 0.09), ("scatter", "none", 1.0, 3.0, 1, 0.065),
            ("scatter", "spiral", 1.0, 3.0, 1, 0.118), ("weirs", "annular", 1.0, 3.0, None, 0.062)]
    table = pd.DataFrame([{"group": g, "weir": w, "sense": s, "froude_r": f, "seed": sd, "upper_share": u,
                           "status": "ok"} for g, w, s, f, sd, u in rows])
    eff = weir_effects(table).set_index(["weir", "sense"])
    assert eff.loc[("spiral", 1.0), "difference"] == pytest.approx(0.06)
    assert eff.loc[("spiral", 1.0), "scatter"] == pytest.approx(0.005)  # the larger replicate gap (none's)
    assert bool(eff.loc[("spiral", 1.0), "exceeds_scatter"]) and not bool(eff.loc[("annular", 1.0), "exceeds_scatter"])
    split = spiral_split(eff.reset_index()).iloc[0]
    assert split["no_weir"] + split["damming"] + split["pumping"] == pytest.approx(0.12)
    assert split["no_weir"] + split["damming"] - split["pumping"] == pytest.approx(0.09)
