"""The roller_bearing scene: its non-dimensional set-up, and the oil at rest (a horizontal surface, hydrostatic
pressure, volume kept)."""
import math

import pytest

from mps_opt.config import ConfigError, resolve
from mps_opt.scenes import SCENES
from mps_opt.scenes.roller_bearing import pool_level


def test_pool_level_holds_the_fill():
    R = 0.1
    for fill in (0.05, 0.3, 0.5, 0.8):
        y = R + pool_level(R, fill)
        seg = R**2 * math.acos((R - y) / R) - (R - y) * math.sqrt(2 * R * y - y * y)
        assert seg == pytest.approx(fill * math.pi * R**2, rel=1e-10)
    assert pool_level(R, 0.5) == pytest.approx(0.0, abs=1e-12)


def test_case_numbers_follow_froude_and_reynolds():
    cfg = resolve("roller_bearing", {"scene.froude_r": 2.0, "scene.reynolds": 50.0, "scene.revolutions": 3})
    w = math.sqrt(2.0 * 9.81 / 0.1)
    assert cfg.fluid.nu == pytest.approx(w * 0.01 / 50.0)
    assert cfg.run.end_time == pytest.approx(3 * 2 * math.pi / w)
    info = SCENES["roller_bearing"].case(cfg)
    assert info["omega_rad_s"] == pytest.approx(w) and info["reynolds"] == pytest.approx(50.0)
    with pytest.raises(ConfigError, match="scene.fill"):
        resolve("roller_bearing", {"scene.fill": 1.5})
    with pytest.raises(ConfigError, match="scene.froude_r"):
        resolve("roller_bearing", {"scene.froude_r": 0.0, "scene.reynolds": 10.0})


def test_oil_at_rest_is_level_and_hydrostatic():
    from mps_opt.run import simulate

    r = simulate(resolve("roller_bearing", {"scene.froude_r": 0.0, "scene.dh": 0.05, "scene.fill": 0.4,
                                            "scene.rest_time": 0.4}))
    assert r.status == "ok", r.reason
    m = r.metrics
    assert m["surface_tilt_deg"] < 2.0
    assert m["hydrostatic_gradient_error_pct"] < 3.0
    assert abs(m["volume_ratio"] - 1.0) < 0.02
    assert m["film_coverage"] < 0.7  # a pool, not a film: the upper bore is dry


def test_quick_study_carries_oil_up_only_when_the_roller_is_fast(tmp_path):
    """bearing-quick through the study pipeline on the real kernel: at Fr_R 0.3 the oil stays a pool (theory: the
    fill exceeds the largest film), at Fr_R 3 the roller carries it round (about half of it in the upper half);
    the bearing report predicts both regimes and writes its table."""
    from pathlib import Path

    import pandas as pd

    from mps_opt.config import from_dict
    from mps_opt.report.bearing_report import bearing_report
    from mps_opt.run import simulate
    from mps_opt.sweep.campaign import expand_campaign, load_campaign

    camp = load_campaign(str(Path(__file__).parents[1] / "studies" / "bearing-quick.toml"))
    recs, rows = {}, []
    for k, design in enumerate(expand_campaign(camp)):
        r = simulate(from_dict(design["run_config"])).to_record()
        recs[str(k)] = r
        rows.append({"key": str(k), "status": r["status"], **design["labels"]})
    share = {recs[k]["info"]["froude_r"]: recs[k]["metrics"]["top_volume_share"] for k in recs}
    assert share[0.3] < 0.1 and share[3.0] > 0.4, share
    summary = bearing_report(pd.DataFrame(rows), camp, recs, tmp_path)
    regimes = {row["froude_r"]: row["predicted"] for row in summary["table"]}
    assert regimes == {0.3: "pool", 3.0: "film"}


# ------------------------------------------------------------------------------------------------ 3D roller


def _roller(**over):
    return resolve("roller_bearing", {"scene.dim": 3, "scene.dh": 0.125, **over})


def test_3d_weirs_keep_the_oil_charge_and_gravity_follows_theta():
    """Every weir holds the same oil (fill x the plain annulus' lattice points, within the level's ties), the
    ribs raise the level, and gravity is |g| at theta from the axis' normal, +z up the slope."""
    import numpy as np

    built = {w: SCENES["roller_bearing"].build(_roller(**{"scene.weir": w, "scene.froude_r": 1.0, "scene.weir_width": 0.25}))
             for w in ("none", "annular", "spiral")}
    oil = {w: int((s.ptype == 0).sum()) for w, s in built.items()}
    for w in ("annular", "spiral"):
        assert abs(oil[w] - oil["none"]) <= 0.01 * oil["none"], oil
        assert built[w].info["oil_level_m"] > built["none"].info["oil_level_m"]
        assert built[w].info["body_particles"]["roller"] > built["none"].info["body_particles"]["roller"]
    g = built["none"].gravity
    assert np.linalg.norm(g) == pytest.approx(9.81)
    assert math.degrees(math.atan2(-g[2], -g[1])) == pytest.approx(15.0)
    # the oil starts in rigid rotation with the roller (start = rigid, the 3D default)
    s = built["none"]
    fluid = s.ptype == 0
    w = s.info["omega_rad_s"]
    expect = w * np.stack([-s.pos[fluid, 1], s.pos[fluid, 0]], axis=1)
    assert np.allclose(s.vel[fluid, :2], expect) and np.allclose(s.vel[fluid, 2], 0.0)


def test_3d_settings_are_checked_before_any_compute():
    with pytest.raises(ConfigError, match="scene.weir"):
        resolve("roller_bearing", {"scene.weir": "spiral"})  # 2D has no weir
    with pytest.raises(ConfigError, match="scene.weir_height"):
        _roller(**{"scene.weir": "annular", "scene.weir_height": 0.55})  # would touch the shaft
    with pytest.raises(ConfigError, match="scene.weir_width"):
        _roller(**{"scene.weir": "spiral", "scene.weir_width": 0.2, "scene.pitch": 0.2})
    with pytest.raises(ConfigError, match="scene.theta_deg"):
        _roller(**{"scene.theta_deg": 95.0})


def test_3d_oil_at_rest_keeps_the_exact_inclined_pool():
    """Fr_R = 0: the surface stays normal to gravity, pressure hydrostatic, volume kept, and the oil by slice along
    the axis matches the exact inclined pool (lubrication.rest_slice_volumes). Bound on the cumulative share: the
    lattice places the pool's ends within l0/2, worth l0/2 x the largest cross-section per unit oil volume."""
    import numpy as np

    from mps_opt.lubrication import rest_slice_volumes
    from mps_opt.run import simulate

    cfg = _roller(**{"scene.froude_r": 0.0, "scene.rest_time": 0.4})
    r = simulate(cfg)
    assert r.status == "ok", r.reason
    m, info = r.metrics, r.info
    assert m["surface_tilt_deg"] < 2.0
    # second order in l0: 2.3 % measured at R/l0 = 12 (1 s) scales to 5.2 % at R/l0 = 8 (5.5 % measured)
    assert m["hydrostatic_gradient_error_pct"] < 7.0
    assert abs(m["volume_ratio"] - 1.0) < 0.02
    exact = rest_slice_volumes(info["oil_level_m"], math.radians(15.0), 0.1, 0.2, 0.04, bins=10)
    mps = np.array([m[f"axial_s_{i:03d}"] for i in range(10)])
    bound = 0.5 * info["l0"] * (exact / 0.02).max() / exact.sum()
    assert np.abs(np.cumsum(mps) - np.cumsum(exact / exact.sum())).max() < bound
    assert m["upper_volume_share"] < m["lower_volume_share"]  # the inclined pool gathers at the low end
