"""The seal_gap scene (docs/seal.md): its design is the shipped file's, its labyrinths leave an open path, its
numbers are the stated ones, and its truth checks against statics and slot flow:

* communicating vessels: Newtonian mud under the bath level fills the cavity to one common level, the level the
  particles' volume gives; a gap above the bath level lets nothing in;
* Bingham statics: a plug in a slot of width w and length L holds a head rho g dh while rho g dh w < 2 tau_y L
  (S < 1), so mud with S = 0.4 stays in the gap's mouth and mud with S = 3 crosses into the cavity;
* every run keeps its number-density volume within 2 %.

The runs use the default design (w = 3 mm, L = 15 mm, 20 mm head, l0 = w/8, 4007 particles) on one thread."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mps_opt.config import ConfigError, resolve
from mps_opt.kernel.particles import FLUID
from mps_opt.scenes import SCENES
from mps_opt.scenes.ingress_metrics import IngressRule, ingress_metrics, steady_since, trailing_rate
from mps_opt.scenes.ingress_zone import PenetrationZone
from mps_opt.scenes.seal_gap import SwirlForce
from mps_opt.scenes.seal_geometry import box
from mps_opt.scenes.zones import ZONES, Sample

SEAL = SCENES["seal_gap"]
NEWTONIAN = {"fluid.rheology": "newtonian", "fluid.yield_stress": 0.0}
STANDING = {"scene.omega": 0.0}  # the truth checks are a standing roller's statics (the plain section)


def run(overrides):
    from mps_opt.run import simulate

    r = simulate(resolve("seal_gap", {"run.threads": 1, **overrides}))
    assert r.status == "ok", r.reason
    return r


# ------------------------------------------------------------------------------------------ set-up (no runs)


def test_the_default_design_is_the_shipped_file():
    """The scene at its defaults lays the same particles and zones as the file run alone (scene_file)."""
    cfg = resolve("seal_gap", {})
    a = SEAL.build(cfg)
    b = SCENES["scene_file"].build(resolve("scene_file", {"scene.path": "seal_gap_2d"}))
    assert np.array_equal(a.ptype, b.ptype) and np.allclose(a.pos, b.pos, rtol=0, atol=1e-12)
    assert a.info["gap_over_l0"] == pytest.approx(8.0) and a.pos.shape[0] <= 15_000
    mine, theirs = SEAL.scene_file(cfg)[0].zones, SCENES["scene_file"].file(resolve(
        "scene_file", {"scene.path": "seal_gap_2d"})).zones
    assert [z.name for z in mine] == [z.name for z in theirs]
    for z, f in zip(mine, theirs):
        for k in ("point", "normal", "direction", "radius"):
            if hasattr(z, k):
                assert np.allclose(getattr(z, k), getattr(f, k), atol=1e-12), (z.name, k)


def test_case_numbers():
    """S = rho g dh w / (2 tau_y L), Bn = tau_y w / (mu_p omega R), Re = omega R w / nu, Fr = (omega R)^2 / (g R);
    scene.static_ratio sets tau_y from S."""
    cfg = resolve("seal_gap", {"scene.static_ratio": 0.5})
    info = SEAL.case(cfg)
    tau = 1300.0 * 9.81 * 0.02 * 0.003 / (2 * 0.5 * 0.015)
    assert cfg.fluid.yield_stress == pytest.approx(tau) and info["static_ratio"] == pytest.approx(0.5)
    U = 11.0 * 0.07
    assert info["rim_speed_m_s"] == pytest.approx(U)
    assert info["bingham"] == pytest.approx(tau * 0.003 / (1300.0 * 5e-5 * U))
    assert info["reynolds_rim"] == pytest.approx(U * 0.003 / 5e-5)
    assert info["froude_rim"] == pytest.approx(U * U / (9.81 * 0.07))
    steps = SEAL.case(resolve("seal_gap", {"scene.labyrinth": "steps", "scene.labyrinth_count": 2}))
    assert steps["path_length_m"] == pytest.approx(0.018) and steps["exit_head_m"] == pytest.approx(0.017)


def test_refused_settings_name_the_field():
    with pytest.raises(ConfigError, match="scene.swirl_force = true with scene.dim = 3"):
        resolve("seal_gap", {"scene.dim": 3, "scene.swirl_force": True})
    with pytest.raises(ConfigError, match=r"scene.slab_layers = 8: .* at least 11 l0"):
        resolve("seal_gap", {"scene.dim": 3, "scene.slab_layers": 8})
    with pytest.raises(ConfigError, match="scene.swirl = true with scene.dim = 3"):
        resolve("seal_gap", {"scene.dim": 3, "scene.swirl": True})
    with pytest.raises(ConfigError, match="scene.swirl_force = true with scene.swirl = true"):
        resolve("seal_gap", {"scene.swirl": True, "scene.swirl_force": True})
    with pytest.raises(ConfigError, match="fluid.viscosity_scheme = 'explicit'.*allowed 'implicit'"):
        resolve("seal_gap", {"scene.swirl": True, "fluid.viscosity_scheme": "explicit", **NEWTONIAN})
    with pytest.raises(ConfigError, match="scene.swirl_curvature = true without the 2.5D section"):
        resolve("seal_gap", {"scene.swirl_curvature": True, "scene.omega": 0.0})
    with pytest.raises(ConfigError, match="scene.swirl_curvature = true without the 2.5D section"):
        resolve("seal_gap", {"scene.swirl_curvature": True, "scene.dim": 3})
    with pytest.raises(ConfigError, match=r"scene.omega = 11 \(scene.swirl unset.*'implicit' \(or scene.swirl = false"):
        resolve("seal_gap", {"fluid.viscosity_scheme": "explicit", **NEWTONIAN})
    with pytest.raises(ConfigError, match="scene.labyrinth_count"):
        resolve("seal_gap", {"scene.labyrinth": "grooves", "scene.labyrinth_count": 10})
    with pytest.raises(ConfigError, match="scene.labyrinth_depth"):
        resolve("seal_gap", {"scene.labyrinth": "steps", "scene.labyrinth_depth": 0.0005})
    with pytest.raises(ConfigError, match="scene.head"):
        resolve("seal_gap", {"scene.head": -0.01})
    with pytest.raises(ConfigError, match="give one of them"):
        resolve("seal_gap", {"scene.static_ratio": 2.0, "fluid.yield_stress": 3.0})
    with pytest.raises(ConfigError, match="yield-stress mud"):
        resolve("seal_gap", {"scene.static_ratio": 2.0, **NEWTONIAN})
    with pytest.raises(ConfigError, match="scene.gap_width"):
        resolve("seal_gap", {"scene.gap_width": 0.5})


@pytest.mark.parametrize("labyrinth", ["none", "steps", "grooves"])
def test_the_turning_roller_is_the_solid_below_the_path(labyrinth):
    """The walls the 2.5D section and the slab turn (scenes.seal_slab.roller_mask) are exactly the solid on the far
    side of the path from the collar: the lattice's solid points fall into connected pieces, the collar above the
    path and the roller (with the bath's floor and the cavity's walls) below it; the roller is the lower piece on
    the cavity side of the bath (x > 0) but for the cavity's far wall, the steps' risers included, the grooves'
    walls (in the collar) not. Both models accept every labyrinth."""
    from scipy import ndimage

    from mps_opt.geometry.walls import lattice_points
    from mps_opt.scenes.seal_slab import roller_mask

    over = {"scene.labyrinth": labyrinth, "scene.labyrinth_count": 2}
    for model in ({"scene.swirl": True}, {"scene.dim": 3}):
        resolve("seal_gap", {**over, **model})
    cfg = resolve("seal_gap", over)
    sf, lay, l0 = SEAL.scene_file(cfg)
    scene = SEAL.build(cfg)
    pts = lattice_points(l0, (sf.lo, sf.hi))
    free = np.minimum(sf.bodies[0].solid.distance(pts), sf.bodies[1].solid.distance(pts)) > 0.0
    origin = pts.min(axis=0)
    ix = np.round((pts - origin) / l0).astype(int)
    solid = np.zeros(ix.max(axis=0) + 1, dtype=bool)
    solid[ix[:, 0], ix[:, 1]] = ~free
    labels, _ = ndimage.label(solid)

    def piece(x, y):
        return labels[tuple(np.round((np.array([x, y]) - origin) / l0).astype(int))]

    below = piece(0.5 * lay.gap_length, -3.0 * l0)
    above = piece(0.5 * lay.gap_length, lay.rise + lay.gap_width + lay.depth + 3.0 * l0)
    assert below > 0 and above > 0 and below != above
    wall = scene.ptype != FLUID
    j = np.round((scene.pos[wall] - origin) / l0).astype(int)
    assert np.allclose(origin + j * l0, scene.pos[wall], rtol=0, atol=1e-9 * l0)  # walls sit on the lattice
    x, y = scene.pos[wall, 0], scene.pos[wall, 1]
    far_wall = (x > lay.gap_length + lay.cavity_width) & (y >= lay.rise)  # the cavity's far wall stands
    truth = (labels[j[:, 0], j[:, 1]] == below) & (x > 0.0) & ~far_wall
    mask = roller_mask(scene.pos, scene.ptype, lay)
    assert not mask[~wall].any()
    assert np.array_equal(mask[wall], truth)
    if labyrinth == "steps":  # the risers turn: roller particles right of each passage, above the first floor
        x = scene.pos[mask, 0]
        assert np.any((x > lay.segments()[1] + lay.gap_width) & (scene.pos[mask, 1] > 0.0))


@pytest.mark.parametrize("labyrinth, count", [("none", 0), ("steps", 2), ("grooves", 3)])
def test_the_path_from_bath_to_cavity_is_open(labyrinth, count):
    """Every design leaves one connected fluid space from the bath through the gap to the cavity, at least w/l0 - 1
    lattice points wide everywhere along the path (a labyrinth must narrow nothing below the gap)."""
    from scipy import ndimage

    from mps_opt.geometry.walls import lattice_points

    over = {"scene.labyrinth": labyrinth, "scene.labyrinth_count": max(count, 1)}
    sf, lay, l0 = SEAL.scene_file(resolve("seal_gap", over))
    pts = lattice_points(l0, (sf.lo, sf.hi))
    free = np.minimum(sf.bodies[0].solid.distance(pts), sf.bodies[1].solid.distance(pts)) > 0.0
    ix = np.round((pts - pts.min(axis=0)) / l0).astype(int)
    grid = np.zeros(ix.max(axis=0) + 1, dtype=bool)
    grid[ix[:, 0], ix[:, 1]] = free
    labels, _ = ndimage.label(grid)
    bath = labels[tuple(np.round((np.array([-0.006, -0.003]) - pts.min(axis=0)) / l0).astype(int))]
    cavity = labels[tuple(np.round((np.array([lay.gap_length + 0.004, lay.rise + 0.001]) - pts.min(axis=0))
                                   / l0).astype(int))]
    assert bath > 0 and bath == cavity
    x0 = pts[:, 0].min()
    strip = [c for c in range(grid.shape[0]) if 0.0 < x0 + c * l0 < lay.gap_length]  # the columns 0 < x < L
    assert min(grid[c].sum() for c in strip) >= round(lay.gap_width / l0)


def test_swirl_force_is_outward_in_the_gap_only():
    """(omega/2)^2 r towards -y (away from the axis above the section) inside 0 <= x <= L, 0 outside."""
    f = SwirlForce(omega=5.5, axis_height=0.0715, x0=0.0, x1=0.015)
    pos = np.array([[0.005, 0.0015], [-0.001, 0.0015], [0.02, 0.0015]])
    a = f(0.0, pos, np.zeros_like(pos), 1e-4)
    assert a[0, 1] == pytest.approx(-5.5**2 * 0.07) and a[0, 0] == 0.0 and not a[1:].any()


# ------------------------------------------------------------------------------------------ metrics (no runs)


def sample(pos, fluid, l0=0.001):
    n = pos.shape[0]
    return Sample(t=0.0, pos=pos, vel=np.zeros_like(pos), p=np.zeros(n), dirichlet=np.zeros(n, bool), fluid=fluid,
                  volumes=np.full(n, l0 * l0), l0=l0, up=np.array([0.0, 1.0]), g=9.81, rho=1000.0)


def test_penetration_is_the_farthest_fluid_particle_in_the_region():
    """Farthest centre along the direction + l0/2, among fluid particles inside the region; 0 before entering."""
    assert ZONES["penetration"] is PenetrationZone
    zone = PenetrationZone("front", (0.0, 0.0015), (1.0, 0.0), box((0.0, -1.0), (0.015, 1.0)))
    meter = zone.start()
    pos = np.array([[-0.0005, 0.001], [0.0035, 0.001], [0.0105, 0.002], [0.0205, 0.001], [0.0125, 0.0]])
    fluid = np.array([True, True, True, True, False])  # the last is a wall particle: never the front
    assert meter.measure(sample(pos, fluid))["depth"] == pytest.approx(0.011)
    assert meter.measure(sample(pos[:1], fluid[:1]))["depth"] == 0.0
    t = np.linspace(0.0, 1.0, 11)
    series = {"depth": np.array([0, 2, 4, 6, 8, 9, 9.5, 9.6, 9.6, 9.6, 9.6]) * 1e-3}
    out = meter.summary(t, series, t >= 0.5)
    assert out["depth_max"] == pytest.approx(0.0096) and out["steady_time_s"] == pytest.approx(0.5)


def test_steady_rule():
    """steady_since: first time after which the series stays within tol of its end; the ingress rule confirms a
    steady rate after one window and measures it as the slope of the crossed volume."""
    t = np.linspace(0.0, 1.0, 101)
    assert steady_since(t, np.minimum(t, 0.4), 0.01) == pytest.approx(0.40)
    tr, r = trailing_rate(t, 2.0 * t, 0.1)
    assert tr[0] == pytest.approx(0.1) and np.allclose(r, 2.0)
    crossed = np.where(t < 0.3, 0.0, 1e-4 * (t - 0.3))  # ingress starts at 0.3 s at 1e-4 m^2/s
    depth = np.minimum(t, 0.3) * 0.05
    series = {"inlet_crossed": crossed, "front_depth": depth}
    m = ingress_metrics(t, series, IngressRule("front", "inlet", 0.1), l0=1e-4, dim=2)
    assert m["ingress_steady"] == 1.0 and 0.3 <= m["ingress_steady_time_s"] <= 0.41
    assert m["ingress_rate"] == pytest.approx(1e-4, rel=1e-6)


def test_snapshots_carry_where_each_particle_started(tmp_path):
    """start_position (the t = 0 position) and start_region (0 bath, 1 gap, 2 cavity, -1 wall) in every VTU."""
    import glob

    from mps_opt.io.vtk import read_vtu
    from mps_opt.run import simulate

    cfg = resolve("seal_gap", {"scene.dh": 0.25, "run.end_time": 0.002, "run.threads": 1, **NEWTONIAN})
    r = simulate(cfg, tmp_path)
    assert r.status == "ok", r.reason
    first = sorted(glob.glob(str(tmp_path / "snapshots" / "*.vtu")))[0]
    pos, fields = read_vtu(first)
    fluid = fields["type"] == FLUID
    assert np.allclose(fields["start_position"][:, :2], pos[:, :2])
    assert set(np.unique(fields["start_region"][fluid])) == {0} and (fields["start_region"][~fluid] == -1).all()


# ------------------------------------------------------------------------------------------ truth checks (runs)


@pytest.fixture(scope="module")
def vessels():
    """Newtonian mud (the default mud without its yield stress, nu = 4.5e-5 m^2/s) under the bath, 0.5 s."""
    return run({**NEWTONIAN, **STANDING, "fluid.nu": 4.5e-5, "run.end_time": 0.5})


def test_communicating_vessels_fill_the_cavity_to_the_common_level(vessels):
    """Communicating vessels: at rest the bath and the cavity stand at one level H, the level that holds the
    fluid's volume V: B (H + D) + w L + Bc H = V (bath B wide over its floor D below the gap, gap w x L full,
    cavity Bc wide from the gap's floor). The run must get there: the level difference relaxes with the slot's
    Poiseuille conductance, q = w^3 rho g dh / (12 mu L), over the two free surfaces, time constant
    tau = 12 nu L / (g w^3 (1/B + 1/Bc)) = 0.14 s at nu = 4.5e-5 m^2/s (overdamped: 12 nu / w^2 = 60 /s against
    the U-tube's 2 sqrt(g w (1/B + 1/Bc) / L) = 41 /s), so 0.5 s is 3.5 tau, and the 21.5 mm start difference
    falls below l0 after ln(21.5 / 0.375) tau = 0.57 s; measured faster (0.36 s), since the particle gap is
    hydraulically about 1.3 l0 wider (the no-slip plane lies 0.17 l0 outside the first wall layer,
    docs/viscosity.md). Asserted: both levels within l0 of each other and of H, volume within 2 %."""
    r = vessels
    m, info = r.metrics, r.info
    l0 = info["l0"]
    B, D, Bc, w, L = 0.012, 0.006, 0.0075, info["gap_width_m"], info["gap_length_m"]
    V = float(r.timeseries["volume"][0])
    H = (V - B * D - w * L) / (B + Bc)
    assert abs(m["bath_level_m"] - m["cavity_level_m"]) <= l0, (m["bath_level_m"], m["cavity_level_m"])
    assert abs(m["bath_level_m"] - H) <= l0 and abs(m["cavity_level_m"] - H) <= l0, (H, m)
    assert m["cavity_inlet_crossed_volume"] == pytest.approx(m["cavity_volume_final"], rel=0.05)
    assert abs(m["final_volume_ratio"] - 1.0) <= 0.02 and abs(m["volume_ratio"] - 1.0) <= 0.02


def test_nothing_enters_a_gap_above_the_bath_level():
    """With the bath level 2 l0 below the gap's floor (head = -(w/2 + 2 l0)) the bath is still water in a tank:
    no particle crosses the gap's entrance plane, the front stays at 0 and the cavity dry; volume within 2 %."""
    l0 = 0.003 / 8
    r = run({**NEWTONIAN, **STANDING, "fluid.nu": 4.5e-5, "scene.head": -(0.0015 + 2 * l0), "run.end_time": 0.15})
    m = r.metrics
    assert m["entrance_crossed_volume"] == 0.0 and m["front_depth_max"] == 0.0 and m["cavity_volume_final"] == 0.0
    assert abs(m["final_volume_ratio"] - 1.0) <= 0.02


def test_bingham_mud_below_the_static_criterion_stays_out():
    """Bingham statics: a plug filling a slot of width w to depth x is held by the wall stress 2 tau_y x against
    the head's force rho g dh w, so it stops at x_s = rho g dh w / (2 tau_y) = S L and never crosses while
    S = rho g dh w / (2 tau_y L) < 1. At S = 0.4 (tau_y = 63.8 Pa) the mud may fill at most x_s = 6 mm of the
    15 mm; even an inviscid column overshooting its rest point (the head's work rho g dh w x against the yield work
    tau_y x^2) would stop at 2 x_s = 12 mm, short of the cavity. The regularisation (m = 100 s) creeps below yield
    with the wall shear rate X / m at yield (X e^X = m tau_y / mu_p, X = 9.3), i.e. the front by at most
    w X / (2 m) = 0.14 mm/s, 0.035 mm over the run. "Does not enter": the front stays under x_s over the whole run
    and no volume reaches the cavity. (Measured: the mud bulges 0.8 mm into the gap and stops; the entrance, where
    the bath itself must yield, holds it before the gap does; docs/seal.md.)"""
    r = run({**STANDING, "scene.static_ratio": 0.4, "run.end_time": 0.25})
    m, info = r.metrics, r.info
    assert info["static_ratio"] == pytest.approx(0.4) and info["static_stop_m"] == pytest.approx(0.006)
    assert m["front_depth_max"] < info["static_stop_m"], m["front_depth_max"]
    assert m["cavity_inlet_crossed_volume"] == 0.0 and m["cavity_volume_final"] == 0.0 and m["ingress_volume"] == 0.0
    assert abs(m["final_volume_ratio"] - 1.0) <= 0.02


def test_bingham_mud_above_the_static_criterion_enters_the_cavity():
    """At S = 3 (tau_y = 8.5 Pa) the head overcomes the plug's wall stress over the whole gap three times over;
    the entrance, where the bath must yield, costs at most about (2 + pi) tau_y (a plastic punch), which lowers
    the effective S by (2 + pi) w / (2 L) = 0.5 to 2.5, still > 1. The front reaches the cavity (within l0 of L)
    and mud crosses into it (at least 10 particle volumes). Volume within 2 %."""
    r = run({**STANDING, "scene.static_ratio": 3.0, "run.end_time": 0.25})
    m, info = r.metrics, r.info
    l0 = info["l0"]
    assert m["front_depth_max"] >= info["gap_length_m"] - l0
    assert m["ingress_volume"] >= 10 * l0**2 and m["cavity_volume_final"] > 0.0
    assert abs(m["final_volume_ratio"] - 1.0) <= 0.02
    assert math.isfinite(m["front_steady_time_s"])


# ------------------------------------------------------------------------------------------- the 3D slab check

def test_slab_is_the_section_extruded_with_the_roller_sliding():
    """Set-up of scene.dim = 3 (scenes.seal_slab): every section particle repeated slab_layers times along the
    periodic circumference, the section's starting pressure, gravity along -z, and exactly the roller's particles
    (below the gap floor, cavity side of the bath wall) sliding at omega R along the circumference."""
    from mps_opt.kernel.motion import SlidingSurface

    cfg2 = resolve("seal_gap", {"scene.dh": 0.25})
    cfg3 = resolve("seal_gap", {"scene.dh": 0.25, "scene.dim": 3})
    s2, s3 = SEAL.build(cfg2), SEAL.build(cfg3)
    layers = cfg3.scene.slab_layers
    n2 = s2.pos.shape[0]
    assert s3.pos.shape == (n2 * layers, 3)
    assert np.allclose(s3.pos[:n2][:, [0, 2]], s2.pos) and np.allclose(s3.p0[:n2], s2.p0)
    assert np.allclose(np.unique(np.round(s3.pos[:, 1] / s3.l0 - 0.5)), np.arange(layers))
    assert s3.period == (0.0, layers * s3.l0, 0.0)
    assert np.allclose(s3.gravity, [0.0, 0.0, -cfg3.fluid.gravity])
    assert isinstance(s3.walls, SlidingSurface)
    moving = np.zeros(s3.pos.shape[0], dtype=bool)
    moving[s3.walls.index] = True
    assert not moving[s3.ptype == FLUID].any()
    assert np.all(s3.pos[moving, 2] < 0.0) and np.all(s3.pos[moving, 0] > 0.0)
    floor = (s3.ptype != FLUID) & (s3.pos[:, 2] < 0.0) & (s3.pos[:, 0] > 0.0)
    assert np.array_equal(moving, floor)
    pos, vel = s3.walls.at(1.0)
    assert np.allclose(pos, s3.pos[moving]) and np.allclose(vel, [0.0, cfg3.scene.omega * cfg3.scene.gap_radius, 0.0])


def test_slab_at_rest_measures_what_the_section_measures():
    """With the roller standing, the slab is the section repeated along a periodic axis: the same Newtonian
    inflow through the gap's entrance (per metre of circumference; measured -2.2 %: the 3D number-density volume
    of a particle differs from the 2D one near the surfaces) within 5 %, the same front within l0, and its
    volume conserved within 2 %."""
    over = {"scene.dh": 0.25, "scene.omega": 0.0, "run.end_time": 0.06, **NEWTONIAN}
    r2 = run(over)
    r3 = run({**over, "scene.dim": 3, "run.threads": 2})  # 15 k particles: the suite's costliest run, on both cores
    m2, m3 = r2.metrics, r3.metrics
    assert m2["entrance_crossed_volume"] > 0.0
    assert m3["entrance_crossed_volume"] == pytest.approx(m2["entrance_crossed_volume"], rel=0.05)
    assert m3["front_depth_final"] == pytest.approx(m2["front_depth_final"], abs=r3.info["l0"])
    assert abs(m3["final_volume_ratio"] - 1.0) < 0.02
    assert math.isnan(m3["swirl_ratio"])  # no rim speed to compare with: nothing turns


def test_a_run_ends_when_its_ingress_has_been_steady_for_two_windows():
    """scene.stop_when_steady: a stiff mud (S = 0.4) stops in the gap at once; the run ends as soon as the rule has
    held for 2 windows T (T = 10 % of the 0.4 s end time), status ok with the reason recorded, and measures the
    same front as the full run (within l0); with the stop off it runs to the end."""
    over = {**STANDING, "scene.dh": 0.25, "scene.static_ratio": 0.4, "run.end_time": 0.4}
    early = run(over)
    full = run({**over, "scene.stop_when_steady": False})
    stop = early.info["stopped_early"]
    T = 0.1 * 0.4
    assert early.status == "ok" and "steady since" in stop["reason"]
    assert 4 * T - 0.01 <= stop["time_s"] < 0.4 - 0.01
    assert early.metrics["ingress_steady_time_s"] <= stop["time_s"] - 2 * T + 1e-9
    assert "stopped_early" not in full.info and full.timings["simulated_s"] >= 0.4 - 1e-9
    assert early.metrics["front_depth_final"] == pytest.approx(full.metrics["front_depth_final"], abs=early.info["l0"])


@pytest.mark.parametrize("over, carried", [
    ({}, True),                                            # the default: the roller turns at 11 rad/s
    ({"scene.omega": 22.0}, True),
    ({"scene.omega": 0.0}, False),                         # a standing roller: the plain section
    ({"scene.swirl": False}, False),                       # the plain section asked for
    ({"scene.swirl_force": True}, False),                  # the stand-in force is for the plain section
    ({"scene.omega": 0.0, "scene.swirl": True}, True),     # asked for: walls hold w = 0
    ({"scene.dim": 3}, True),                              # the slab carries it itself
])
def test_a_turning_roller_is_the_2p5d_section_unless_told_otherwise(over, carried):
    """scene.swirl unset: the 2D section carries the swirl whenever the roller turns (omega > 0) and the stand-in
    swirl_force is off, so a user who sets a speed gets a turning roller; the record says which (swirl_carried),
    and the built scene has the turning walls (SceneSetup.swirl) exactly when the 2D section carries it."""
    cfg = resolve("seal_gap", {"scene.dh": 0.25, **over})
    assert SEAL.case(cfg)["swirl_carried"] is carried
    if cfg.scene.dim == 2:
        assert (SEAL.build(cfg).swirl is not None) is carried
        if carried:  # the curvature on request, about the roller axis w/2 + R above the gap's floor
            assert SEAL.build(cfg).swirl.axis is None
            curved = SEAL.build(resolve("seal_gap", {"scene.dh": 0.25, **over, "scene.swirl_curvature": True}))
            assert curved.swirl.axis == pytest.approx(0.5 * 0.003 + cfg.scene.gap_radius)


def test_the_default_run_is_seven_revolutions():
    cfg = resolve("seal_gap", {})
    assert cfg.run.end_time == pytest.approx(7 * 2 * math.pi / 11.0)
    assert resolve("seal_gap", {"scene.omega": 0.0}).run.end_time == pytest.approx(1.0)  # standing: the file's


# --------------------------------------------------------------------------- the 2.5D section (scene.swirl)


@pytest.mark.parametrize("labyrinth", ["none", "steps"])
def test_swirl_is_passive_for_a_newtonian_mud_and_the_roller_drives_it(tmp_path, labyrinth):
    """scene.swirl = true (scenes.seal_swirl): for a Newtonian mud with no centrifugal force the swirl does not act
    back on the plane, so every in-plane number is the plain section's (same matrix, one more column); the roller's
    walls hold w = omega R after the 0.05 s spin-up, everything else that is not fluid w = 0, and the gap's mud
    swirls between the two (swirl ratio in (0, 1); plane Couette 0.5 once developed, w^2/nu = 0.18 s here). With
    a stepped path too, whose risers turn with the roller."""
    from mps_opt.io.vtk import read_vtu
    from mps_opt.run import simulate
    from mps_opt.scenes.seal_slab import roller_mask

    over = {"scene.dh": 0.25, "run.end_time": 0.06, "run.threads": 1, "scene.labyrinth": labyrinth, **NEWTONIAN}
    plain = run({**over, "scene.swirl": False})
    cfg = resolve("seal_gap", {**over, "scene.swirl": True})
    turning = simulate(cfg, tmp_path)
    assert turning.status == "ok", turning.reason
    for k in ("entrance_crossed_volume", "front_depth_final", "final_volume_ratio", "max_velocity"):
        assert turning.metrics[k] == pytest.approx(plain.metrics[k], rel=1e-9, abs=1e-15), k
    assert 0.0 < turning.metrics["swirl_ratio"] < 1.0
    assert math.isnan(plain.metrics.get("swirl_ratio", math.nan))
    pos, fields = read_vtu(sorted((tmp_path / "snapshots").glob("step_*.vtu"))[-1])
    U = cfg.scene.omega * cfg.scene.gap_radius
    roller = roller_mask(pos, fields["type"], SEAL.layout(cfg))
    assert roller.sum() == turning.info["roller_wall_particles"] > 0
    assert np.allclose(fields["swirl"][roller], U)
    assert np.all(fields["swirl"][(fields["type"] != FLUID) & ~roller] == 0.0)
    fluid = fields["type"] == FLUID
    assert np.all((fields["swirl"][fluid] >= -1e-9 * U) & (fields["swirl"][fluid] <= U * (1 + 1e-9)))


def test_the_swirl_lets_a_bingham_mud_in_that_the_static_section_holds_out():
    """tau_y = 12.5 Pa, w = 3 mm (S = 2: held by the static criterion) at 11 rad/s: the swirl's shear stress is
    uniform across the thin gap (plane Couette), so once the roller turns it is at least tau_y everywhere in the gap
    and no plug can hold the head (the 3D slab shows it, docs/seal.md). The plain section stops the front inside
    the gap and the cavity stays dry; the 2.5D section lets the mud through to the cavity within the same 0.1 s."""
    over = {"scene.dh": 0.25, "run.end_time": 0.1, "fluid.yield_stress": 12.5, "scene.stop_when_steady": False}
    plain, turning = run({**over, "scene.swirl": False}), run({**over, "scene.swirl": True})
    assert plain.info["static_ratio"] > 1.0
    L = plain.info["gap_length_m"]
    assert plain.metrics["front_depth_final"] < L - plain.info["l0"]
    assert plain.metrics["cavity_inlet_crossed_volume"] == 0.0
    assert turning.metrics["front_depth_final"] > L
    assert turning.metrics["cavity_inlet_crossed_volume"] > 0.0
