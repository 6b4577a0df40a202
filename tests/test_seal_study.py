"""The seal design study (docs/seal.md, "Design study"): the shipped study expands to its stated design, and its
quick variant, run through the study pipeline on the real kernel, lets the Newtonian mud into the cavity and holds
the mud with S well below 1 in the gap's mouth, and the seal report writes its table, figures and verdict."""
from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

STUDIES = Path(__file__).parents[1] / "studies"


def test_the_study_crosses_width_labyrinth_mud_and_rotation_and_replicates_a_standing_and_a_turning_point():
    """2 widths x 3 labyrinths x (Newtonian + 3 yield stresses) on the plain section (a standing roller: omega = 0, so
    the unset scene.swirl carries none), 2 widths x 3 yield stresses x 3 speeds on the 2.5D section (plain gap),
    the two labyrinths turning at 11 rad/s (2 widths x 3 yield stresses), the default design with the 5 Pa
    mud twice more from jittered starts, and one turning design (3 mm, plain, 12.5 Pa, 11 rad/s) likewise."""
    from mps_opt.sweep.campaign import expand_campaign, load_campaign

    designs = expand_campaign(load_campaign(str(STUDIES / "seal.toml")))
    assert len(designs) == 26 + 18 + 12 + 2
    cfgs = [d["run_config"] for d in designs]
    assert not any(c["scene"]["swirl_force"] for c in cfgs)
    plain = [c for c in cfgs if not c["scene"]["swirl"]]
    lattice = [c for c in plain if c["run"]["seed"] is None]
    seen = {(c["scene"]["gap_width"], c["scene"]["labyrinth"], c["fluid"]["rheology"], c["fluid"]["yield_stress"])
            for c in lattice}
    assert len(seen) == len(lattice) == 24
    assert {c["scene"]["omega"] for c in plain} == {0.0} and {c["scene"]["swirl"] for c in plain} == {None}
    swirl = [c for c in cfgs if c["scene"]["swirl"]]
    assert {c["fluid"]["rheology"] for c in swirl} == {"bingham"}
    turning = [c for c in swirl if c["scene"]["labyrinth"] == "none" and c["run"]["seed"] is None]
    grid = {(c["scene"]["gap_width"], c["fluid"]["yield_stress"], c["scene"]["omega"]) for c in turning}
    assert len(grid) == len(turning) == 18
    mazes = [c for c in swirl if c["scene"]["labyrinth"] != "none" and c["run"]["seed"] is None]
    maze_grid = {(c["scene"]["gap_width"], c["scene"]["labyrinth"], c["fluid"]["yield_stress"]) for c in mazes}
    assert len(maze_grid) == len(mazes) == 12 and {c["scene"]["omega"] for c in mazes} == {11.0}
    # every turning labyrinth has its plain reference turning at the same speed
    assert {(w, t) for w, _, t in maze_grid} <= {(g[0], g[1]) for g in grid if g[2] == 11.0}
    assert {g[2] for g in grid} == {5.5, 11.0, 22.0}
    # every turning design has its standing reference among the plain runs
    assert {(g[0], g[1]) for g in grid} <= {(w, t) for w, lab, _, t in seen if lab == "none"}
    seeded = [c for c in cfgs if c["run"]["seed"] is not None]
    assert sorted(c["run"]["seed"] for c in seeded) == [1, 1, 2, 2]
    point = {(c["scene"]["gap_width"], c["scene"]["labyrinth"], c["fluid"]["yield_stress"], c["scene"]["omega"],
              bool(c["scene"]["swirl"])) for c in seeded}
    assert point == {(0.003, "none", 5.0, 0.0, False), (0.003, "none", 12.5, 11.0, True)}
    # each replicated point also runs from the lattice start
    assert all(any(c["run"]["seed"] is None and all(c[s][k] == r[s][k] for s, k in
                   (("scene", "gap_width"), ("scene", "labyrinth"), ("scene", "omega"), ("fluid", "yield_stress")))
                   for c in cfgs) for r in seeded)
    assert {c["scene"]["dh"] for c in cfgs} == {0.125} and {c["run"]["end_time"] for c in cfgs} == {1.0}


def test_quick_study_lets_newtonian_mud_in_and_holds_mud_below_the_static_criterion(tmp_path):
    """seal-quick through the study pipeline on the real kernel (w = 3 mm, L = 15 mm, 20 mm head, l0 = w/4, 0.4 s):

    * Newtonian mud fills the cavity towards the common level of the communicating vessels, H = (V - B D - w L) /
      (B + Bc) (as tests/test_seal_gap.py), with the fill time tau = 12 nu L / (g w^3 (1/B + 1/Bc)) = 0.16 s; by
      0.4 s = 2.5 tau the level difference has fallen to e^-2.5 = 8 % of its start, so at least 90 % of the final
      share Bc H has crossed; asserted half of it (the first l0 of the start and the coarse gap's wider hydraulic
      width move the time, not the end state);
    * the mud at tau_y = 64 Pa (S = 0.40) stops where the plug's wall stress holds the head: the front stays under
      x_s = S L = 6 mm (an inviscid overshoot would reach 2 x_s = 12 mm, still < L), no volume crosses into the
      cavity;
    * the 5 Pa mud (S = 5.1) enters too (at least 10 particle volumes), less than the Newtonian mud: it flows
      slower and stops once the level difference falls to 2 tau_y L / (rho g w) = 3.9 mm, where the plug's wall
      stress holds it; its replicate from a jittered start lands within 5 particle volumes of it (measured: 1);
    * the 5 Pa mud with the roller turning (2.5D section) is yielded by the swirl all along the gap, so
      no plug holds the head: by 0.4 s its bath and cavity levels differ by less than the standing mud's stop,
      2 tau_y L / (rho g w), and more has entered than with the roller standing (measured 73 against 11 mm^2);
    * every run keeps its volume within 2 %; the report writes its table and both figures, judges the mud's and the
      rotation's effects real against the measured scatter, and leaves gap shape untested (one design)."""
    from mps_opt.config import from_dict
    from mps_opt.report.seal_report import seal_report
    from mps_opt.run import simulate
    from mps_opt.sweep.campaign import expand_campaign, load_campaign

    camp = load_campaign(str(STUDIES / "seal-quick.toml"))
    recs, rows = {}, []
    for k, design in enumerate(expand_campaign(camp)):
        r = simulate(from_dict(design["run_config"])).to_record()
        assert r["status"] == "ok", r["reason"]
        recs[str(k)] = r
        rows.append({"key": str(k), "status": r["status"], **design["labels"]})
    by = {(r["info"]["yield_stress_pa"], r["seed"], r["info"]["swirl_carried"]): r for r in recs.values()}
    newt, mud5, held, rep = by[(0.0, None, False)], by[(5.0, None, False)], by[(64.0, None, False)], by[(5.0, 1, False)]
    turning = by[(5.0, None, True)]
    for r in recs.values():
        assert abs(r["metrics"]["final_volume_ratio"] - 1.0) <= 0.02
    info = newt["info"]
    l0, w, L = info["l0"], info["gap_width_m"], info["gap_length_m"]
    B, D, Bc = 0.012, 0.006, 0.0075
    V = B * (D + info["bath_level_m"])  # the bath block at the start (info: the start level; gap and cavity empty)
    H = (V - B * D - w * L) / (B + Bc)
    m = newt["metrics"]
    assert m["ingress_volume"] >= 0.5 * Bc * H, (m["ingress_volume"], Bc * H)
    assert m["front_depth_max"] >= L - l0 and m["cavity_volume_final"] > 0.0
    h = held["metrics"]
    assert held["info"]["static_ratio"] == pytest.approx(0.4, abs=0.01)
    assert h["front_depth_max"] < held["info"]["static_stop_m"], h["front_depth_max"]
    assert h["ingress_volume"] == 0.0 and h["cavity_volume_final"] == 0.0
    assert 10 * l0**2 <= mud5["metrics"]["ingress_volume"] < m["ingress_volume"]
    assert abs(rep["metrics"]["ingress_volume"] - mud5["metrics"]["ingress_volume"]) <= 5 * l0**2
    assert set(newt["profiles"]["ingress"]) == {"t", "entrance_crossed", "cavity_inlet_crossed", "front_depth"}
    tm = turning["metrics"]
    fl = turning["config"]["fluid"]
    stop_head = 2.0 * fl["yield_stress"] * L / (fl["rho"] * fl["gravity"] * w)  # 3.9 mm
    assert 0.0 < tm["swirl_ratio"] < 1.0
    assert tm["bath_level_m"] - tm["cavity_level_m"] < stop_head
    assert tm["ingress_volume"] > mud5["metrics"]["ingress_volume"] + 5 * l0**2

    summary = seal_report(pd.DataFrame(rows), camp, recs, tmp_path)
    rep_dir = tmp_path / "report"
    for name in ("seal_table.csv", "seal_effects.csv", "ranking.png", "ingress_vs_time.png", "index.md"):
        assert (rep_dir / name).stat().st_size > 0, name
    assert summary["figures"] == ["ranking.png", "ingress_vs_time.png"]
    table = pd.read_csv(rep_dir / "seal_table.csv")
    assert len(table) == 5 and {"ingress_mm2", "static_ratio", "swirl_speed_m_s", "cpu_s_per_simulated_s"} <= set(
        table.columns)
    effects = pd.read_csv(rep_dir / "seal_effects.csv")
    rot = effects[effects["factor"] == "rotation"]
    assert len(rot) == 1 and rot["reference"].iloc[0] == "standing" and bool(rot["exceeds_scatter"].iloc[0])
    assert table["cpu_s_per_simulated_s"].notna().all()
    assert summary["verdict"]["mud_changes_ingress"] is True
    assert summary["verdict"]["gap_shape_changes_ingress"] is None
    assert summary["verdict"]["rotation_changes_ingress"] is True
    assert len(summary["scatter"]["points"]) == 1
    text = (rep_dir / "index.md").read_text()
    assert "Scatter." in text and "The source's claim" in text


def test_the_ingress_profile_is_thinned_and_keeps_the_last_sample():
    """The record's `ingress` profile (IngressSampler.profiles): t, every flux zone's crossed volume and the front's
    depth, at most PROFILE_POINTS samples evenly thinned with the last one kept; the inner sampler's own profiles
    pass through."""
    from mps_opt.scenes.ingress_metrics import PROFILE_POINTS, IngressRule, IngressSampler

    class Inner:
        rows = [(0.0025 * i, 1.0, 0.0) for i in range(401)]
        zone_rows = {"entrance": [{"flux": 0.0, "crossed": 1e-6 * i} for i in range(401)],
                     "cavity_inlet": [{"flux": 0.0, "crossed": 2e-6 * i} for i in range(401)],
                     "front": [{"depth": 1e-5 * i} for i in range(401)],
                     "cavity": [{"volume": 0.0}] * 401}

        def profiles(self):
            return {"other": [1]}

    prof = IngressSampler(Inner(), IngressRule("front", "cavity_inlet", 0.1), 1e-3, 2).profiles()
    ing = prof["ingress"]
    assert prof["other"] == [1] and set(ing) == {"t", "entrance_crossed", "cavity_inlet_crossed", "front_depth"}
    assert len(ing["t"]) <= PROFILE_POINTS and ing["t"][0] == 0.0 and ing["t"][-1] == pytest.approx(1.0)
    assert ing["cavity_inlet_crossed"][-1] == pytest.approx(8e-4) and ing["front_depth"][-1] == pytest.approx(4e-3)
    assert len({len(v) for v in ing.values()}) == 1


def test_without_a_newtonian_mud_the_weakest_yield_stress_is_the_mud_reference():
    """A study of yield-stress muds only still compares muds: against the lowest tau_y, with its sign."""
    from mps_opt.report.seal_report import seal_effects

    def row(tau, ingress):
        return {"gap_width_mm": 3.0, "gap_length_mm": 15.0, "head_mm": 20.0, "labyrinth": "none",
                "mud": f"Bingham tau_y {tau:g} Pa", "swirl_speed_m_s": 0.77, "l0_mm": 0.375, "tau_y_pa": tau,
                "status": "ok", "seed": "", "ingress_mm2": ingress, "enters": "yes" if ingress > 0 else "no"}

    table = pd.DataFrame([row(25.0, 43.2), row(5.0, 77.2), row(12.5, 65.3)])
    e = seal_effects(table, {"abs_mm2": float("nan"), "relative": float("nan"), "points": []})
    mud = e[e["factor"] == "mud"].set_index("level")
    assert set(mud["reference"]) == {"Bingham tau_y 5 Pa"} and len(mud) == 2
    assert mud.loc["Bingham tau_y 25 Pa", "difference_mm2"] == pytest.approx(43.2 - 77.2)
    assert mud["exceeds_scatter"].all()
