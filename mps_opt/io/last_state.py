"""A run's last fluid state, kept in its record, and written back out as VTU + PVD + a free-surface PNG.

Study runs write no snapshots (that would be gigabytes over a study), so a 3D scene's sampler keeps the fluid
particles of its last sample in the record (`final_fluid_profile`: positions to 0.01 mm, velocities to
0.1 mm/s) and a report turns it into files ParaView opens and a picture (`write_last_state`, io.isosurface)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["final_fluid_profile", "write_last_state", "write_last_states"]


def final_fluid_profile(t: float, pos: np.ndarray, vel: np.ndarray) -> dict:
    """{"t": s, "pos": [[x, y, z], ...] m, "vel": [[u, v, w], ...] m/s} of the fluid particles, rounded."""
    return {"t": float(t), "pos": np.round(np.asarray(pos, dtype=float), 5).tolist(),
            "vel": np.round(np.asarray(vel, dtype=float), 4).tolist()}


def write_last_state(out: Path, stem: str, profile: dict, l0: float, title: str | None = None) -> dict | None:
    """`stem`.vtu/.pvd (particles with velocity and speed) and the free surface as `stem`.vtp/.stl/.png in `out`;
    returns io.isosurface.snapshot_surface's summary, or None for a profile with fewer than 8 particles or in 2D."""
    from .isosurface import snapshot_surface
    from .vtk import write_pvd, write_vtu

    pos, vel = np.asarray(profile["pos"], dtype=float), np.asarray(profile["vel"], dtype=float)
    if pos.ndim != 2 or pos.shape[0] < 8 or pos.shape[1] != 3:
        return None
    out.mkdir(parents=True, exist_ok=True)
    write_vtu(out / f"{stem}.vtu", pos, {"velocity": vel, "speed": np.sqrt((vel**2).sum(axis=1))})
    write_pvd(out / f"{stem}.pvd", [(profile["t"], f"{stem}.vtu")])
    return snapshot_surface(out, stem, pos, vel, np.ones(len(pos), dtype=bool), l0, title=title)


def write_last_states(items, out: Path, relative_to: Path) -> list[str]:
    """write_last_state for each (stem, record, title) whose record's profiles hold a final_fluid; returns the
    PNG paths relative to `relative_to` (a report folder)."""
    pngs = []
    for stem, rec, title in items:
        last = ((rec or {}).get("profiles") or {}).get("final_fluid")
        if not last:
            continue
        surf = write_last_state(out, stem, last, rec["info"]["l0"], title=title)
        if surf and surf.get("png"):
            pngs.append(str(Path(surf["png"]).relative_to(relative_to)))
    return pngs
