"""Figures and table of the seal gap's 3D check (docs/seal.md): the periodic slab with the roller turning against
the 2.5D section and the plain 2D section (and any other seal_gap run), all at one design point.

    python benchmarks/seal_slab_figures.py SLAB_DIR OTHER_DIR [OTHER_DIR ...] [--out docs/figures/seal-3d]

Each DIR is a `python -m mps_opt.run seal_gap ... --out DIR` folder (record.json, timeseries.csv, snapshots); the
first is the 3D slab. Each run is labelled from its record (model and rim speed). Writes ingress.png (front and
crossed volume against time), table.md (metrics and cost per run) and, from the slab's last snapshot, the mud's
free surface (surface.vtp/.stl/.png, io.isosurface; the slab tiled three times along the circumference so the
periodic ends do not look like walls)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402



def label(rec: dict) -> str:
    """'3D slab, roller turning', '2.5D section, roller turning', '2D section (standing roller)' from a record."""
    info = rec["info"]
    model = str(info.get("model", ""))
    if model.startswith("3D"):
        return "3D slab, roller " + ("turning" if info.get("rim_speed_slab_m_s", 0.0) > 0 else "standing")
    if model.startswith("2.5D"):
        return "2.5D section, roller " + ("turning" if info.get("rim_speed_m_s", 0.0) > 0 else "standing")
    return "2D section (standing roller)"


def _load(d: Path) -> dict:
    rec = json.loads((d / "record.json").read_text())
    ts = np.genfromtxt(d / "timeseries.csv", delimiter=",", names=True)
    return {"rec": rec, "ts": ts, "dir": d}


def _row(label: str, run: dict) -> str:
    m, t, i = run["rec"]["metrics"], run["rec"]["timings"], run["rec"]["info"]
    swirl = m.get("swirl_ratio", float("nan"))
    return (f"| {label} | {run['rec']['status']} | {t['simulated_s']:.3f} | {1e3 * m['front_depth_final']:.2f} | "
            f"{1e6 * m['entrance_crossed_volume']:.2f} | {1e6 * m['cavity_inlet_crossed_volume']:.3f} | "
            f"{'—' if swirl != swirl else f'{swirl:.2f}'} | {m['final_volume_ratio']:.3f} | {t['particles']} | "
            f"{t['steps']} | {t['us_per_particle_step']:.1f} | {t['run_s'] / 60:.1f} |  {i.get('bingham', float('nan')):.2f} |")


def _surface(run: dict, out: Path) -> dict | None:
    from mps_opt.io.isosurface import snapshot_surface
    from mps_opt.io.vtk import read_vtu

    snaps = sorted((run["dir"] / "snapshots").glob("step_*.vtu"))
    if not snaps:
        return None
    pos, fields = read_vtu(snaps[-1])
    fluid = fields["type"] == 0
    info = run["rec"]["info"]
    depth, l0 = float(info["slab_depth_m"]), float(info["l0"])
    tiles = [pos[fluid] + np.array([0.0, k * depth, 0.0]) for k in range(3)]
    vel = np.tile(fields["velocity"][fluid], (3, 1))
    t = run["rec"]["timings"]["simulated_s"]
    return snapshot_surface(out, "surface", np.concatenate(tiles), vel, np.ones(vel.shape[0], dtype=bool), l0,
                            title=f"mud surface at t = {t:.2f} s, roller turning (3 slab periods)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", type=Path, nargs="+", metavar="DIR")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "figures" / "seal-3d")
    args = ap.parse_args(argv)
    for d in args.dirs:
        if not (d / "record.json").is_file():
            ap.error(f"{d}: no record.json (a finished `python -m mps_opt.run seal_gap --out DIR` folder)")
    runs = [_load(d) for d in args.dirs]
    labels = [label(r["rec"]) for r in runs]
    args.out.mkdir(parents=True, exist_ok=True)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    for k, (name, run) in enumerate(zip(labels, runs)):
        ts, c = run["ts"], f"C{k}"
        a1.plot(ts["t"], 1e3 * ts["front_depth"], color=c, label=name)
        a2.plot(ts["t"], 1e6 * ts["entrance_crossed"], color=c, label=f"{name}: entrance")
        a2.plot(ts["t"], 1e6 * ts["cavity_inlet_crossed"], "--", color=c, label=f"{name}: cavity inlet")
    L = runs[0]["rec"]["info"]["gap_length_m"]
    a1.axhline(1e3 * L, color="grey", lw=0.8)
    a1.set(xlabel="t (s)", ylabel="deepest mud along the gap (mm)", title=f"front (gap length {1e3 * L:.0f} mm)")
    a2.set(xlabel="t (s)", ylabel="mud crossed (mm² per unit depth)", title="crossed volume")
    a1.legend(fontsize=8)
    a2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out / "ingress.png", dpi=110)
    lines = ["| run | status | t (s) | front (mm) | entered the gap (mm²) | entered the cavity (mm²) | swirl ratio | "
             "final volume ratio | particles | steps | µs/particle-step | run (min) | Bn |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += [_row(name, run) for name, run in zip(labels, runs)]
    (args.out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    surf = _surface(runs[0], args.out)
    if surf:
        print(f"surface: {surf['n_triangles']} triangles, volume {surf['volume_m3']:.3e} m^3 -> {surf['png']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
