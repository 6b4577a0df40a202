"""Rotating container (seed section 4): stability, the surface rises at the wall, both frames agree, and the 2D
slot settles onto its exact forced-vortex profile (mps_opt.analytic), dry centre included."""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import cached_run
from mps_opt.config import ConfigError, resolve
from mps_opt.scenes.rotating_cylinder import TABLE1_RE_OVER_SQRT_FR


def test_short_rotating_run_is_stable_and_its_surface_rises_at_the_wall():
    """3D cylinder with moving walls, rigid start with a flat surface at Fr = 1: within a quarter of a slosh the
    rim rises and the centre drops, towards the exact rise (0.32 h0 between r >= 0.7 R and r <= 0.3 R)."""
    r = cached_run("rotating_cylinder", **{"scene.froude": 1.0, "run.end_time": 0.25})
    assert r.status == "ok", r.reason
    rise = r.timeseries["surface_rise"]
    exact = r.metrics["exact_surface_rise"]
    assert exact > 0.25
    assert rise[0] == pytest.approx(0.0, abs=1e-12)
    assert rise.max() > 0.5 * exact
    assert r.metrics["volume_ratio"] == pytest.approx(1.0, abs=0.05)


def test_record_states_the_dimensional_rotation_and_viscosity():
    r = cached_run("rotating_cylinder", **{"scene.froude": 1.0, "run.end_time": 0.25})
    i = r.info
    R, h0, om, nu = i["radius_m"], i["depth_m"], i["omega_rad_s"], i["nu_m2_s"]
    assert om**2 * R**2 / (9.81 * h0) == pytest.approx(1.0, rel=1e-12)
    assert om * R**2 / nu == pytest.approx(TABLE1_RE_OVER_SQRT_FR, rel=1e-12)  # Re = 289 sqrt(Fr) at Fr = 1
    assert R == pytest.approx(0.05, rel=0.02) and h0 == pytest.approx(0.05, rel=0.05)


@pytest.mark.xfail(strict=True, reason="known discrepancy (docs/rotating.md): at 10 particles across the two frames "
                                       "err in opposite ways (the inertial fluid lags the walls, the rotating one "
                                       "over-rises, +24 % at d/D = 0.08); the gap closes with resolution (21 / 13 / 7 "
                                       "points at d/D = 0.08 / 0.06 / 0.04)")
def test_inertial_and_rotating_frames_agree():
    """The same adjustment seen with turning walls (inertial frame) and with fixed walls plus centrifugal, Coriolis
    and Euler forces (rotating frame): the swirl relative to the walls and the surface rise follow the same course."""
    kw = {"scene.froude": 3.0, "run.end_time": 0.6, "scene.dD": 0.1}
    a = cached_run("rotating_cylinder", **kw, **{"scene.frame": "inertial"})
    b = cached_run("rotating_cylinder", **kw, **{"scene.frame": "rotating"})
    assert a.status == b.status == "ok"
    sa, sb = a.timeseries["relative_swirl"], b.timeseries["relative_swirl"]
    n = min(sa.size, sb.size)
    assert np.max(np.abs(sa[:n] - sb[:n])) < 0.03  # swirl / omega
    assert a.metrics["surface_rise"] == pytest.approx(b.metrics["surface_rise"], rel=0.1)


def test_slot_settles_onto_its_exact_profile():
    """2D slot, Fr = 1, d/D = 0.04 (25 particles across), flat start: after the slosh decays the time-mean
    surface matches z = h0 + omega^2 (x^2 - R^2/3)/(2g) to a few per cent of h0, volume kept."""
    r = cached_run("rotating_cylinder", **{"scene.dim": 2, "scene.froude": 1.0, "scene.dD": 0.04,
                                           "run.end_time": 3.0})
    assert r.status == "ok", r.reason
    m = r.metrics
    assert m["surface_rms_error_mean_profile"] < 0.03
    assert m["surface_rise"] == pytest.approx(m["exact_surface_rise"], rel=0.2)
    assert m["volume_ratio"] == pytest.approx(1.0, abs=0.02)


def test_slot_dry_centre():
    """Past the slot's critical Fr = 6 the centre runs dry. Spun up from rest over 1 s (a flat start at Fr = 9
    slams the water into the wall at 9 g and diverges): the band |x| < x0 is dry and the water's edge sits where
    the exact profile has it, within one bin."""
    r = cached_run("rotating_cylinder", **{"scene.dim": 2, "scene.froude": 9.0, "scene.dD": 0.04,
                                           "scene.start": "rest", "scene.ramp_time": 1.0, "run.end_time": 3.0})
    assert r.status == "ok", r.reason
    p = r.profiles
    x = np.asarray(p["r_over_R"])
    exact = np.asarray(p["exact_z_over_h0"])
    z = np.asarray(p["z_over_h0"])
    assert exact[0] == 0.0 and exact[-1] > 3.0
    dry = exact == 0.0
    assert np.all(z[dry] < 0.1)  # no water there, not even a one-particle film (0.04 D = 0.08 h0)
    bin_width = x[1] - x[0]
    edge, edge_exact = x[np.argmax(z > 0.1)], x[np.argmax(exact > 0.1)]
    assert abs(edge - edge_exact) <= bin_width + 1e-12
    assert r.metrics["surface_rms_error_mean_profile"] < 0.1  # measured 0.067, most of it the wall bin


@pytest.mark.parametrize("override, key", [
    ({"scene.dim": 2, "scene.frame": "inertial"}, "scene.frame"),
    ({"scene.froude": 0}, "scene.froude"),
    ({"scene.dD": 0.3}, "scene.dD"),
    ({"scene.start": "spinning"}, "scene.start"),
])
def test_bad_rotating_input_is_refused(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        resolve("rotating_cylinder", override)


def test_default_end_time_covers_the_measured_settling():
    cfg = resolve("rotating_cylinder", {})
    assert cfg.run.end_time >= 4.0 and math.isfinite(cfg.run.end_time)


def test_rotating_frame_forces():
    """Centrifugal omega^2 r; Coriolis as an exact rotation of the horizontal velocity by -2 omega dt (keeps |u|,
    tends to -2 Omega x u for small dt); no Euler force at constant omega; 2D keeps the centrifugal part only."""
    from mps_opt.kernel.motion import RigidMotion
    from mps_opt.scenes.rotating_cylinder import rotating_frame_force

    rng = np.random.default_rng(0)
    pos, vel = rng.normal(size=(10, 3)), rng.normal(size=(10, 3))
    m = RigidMotion(index=np.arange(1), reference=np.zeros((1, 3)), centre=np.zeros(3), omega=3.0)
    dt = 1e-3
    a = rotating_frame_force(m, 0.5, pos, np.zeros_like(vel), dt)
    np.testing.assert_allclose(a[:, :2], 9.0 * pos[:, :2], rtol=1e-12)
    assert np.all(a[:, 2] == 0.0)
    cor = rotating_frame_force(m, 0.5, np.zeros_like(pos), vel, dt)
    new = vel + dt * cor
    np.testing.assert_allclose(np.linalg.norm(new[:, :2], axis=1), np.linalg.norm(vel[:, :2], axis=1), rtol=1e-12)
    small = rotating_frame_force(m, 0.5, np.zeros_like(pos), vel, 1e-7)
    np.testing.assert_allclose(small, -2.0 * np.cross([0.0, 0.0, 3.0], vel), atol=1e-5)
    a2 = rotating_frame_force(m, 0.5, pos[:, [0, 2]], vel[:, [0, 2]], dt)
    np.testing.assert_allclose(a2[:, 0], 9.0 * pos[:, 0])
    np.testing.assert_array_equal(a2[:, 1], 0.0)


def test_3d_record_keeps_its_last_state_for_the_report(tmp_path):
    """The 3D record carries the fluid of its last sample (io.last_state); written back it is a VTU of every fluid
    particle and a closed free surface whose volume is the fluid's (-5.5 % measured; bound 10 %: at 12 particles
    across the Gaussian splat rounds the rim and the bottom corner, io.isosurface)."""
    from mps_opt.io.last_state import write_last_state
    from mps_opt.io.vtk import read_vtu

    r = cached_run("rotating_cylinder", **{"scene.froude": 1.0, "run.end_time": 0.25})
    last = r.profiles["final_fluid"]
    n_fluid = len(last["pos"])
    assert n_fluid == r.timings["fluid_particles"]
    surf = write_last_state(tmp_path, "last", last, r.info["l0"])
    pts, data = read_vtu(tmp_path / "last.vtu")[:2]
    assert pts.shape == (n_fluid, 3) and np.allclose(data["speed"], np.linalg.norm(data["velocity"], axis=1))
    volume = n_fluid * r.info["l0"] ** 3
    assert surf["volume_m3"] == pytest.approx(volume, rel=0.10)
    assert (tmp_path / "last.png").stat().st_size > 0 and (tmp_path / "last.pvd").is_file()
