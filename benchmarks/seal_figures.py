"""Figure of docs/seal.md: the particles of the seal_gap scene's default design and of its two labyrinths.

    python benchmarks/seal_figures.py      # writes docs/figures/seal/layout.png (no simulation; a few seconds)
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mps_opt.config import resolve  # noqa: E402
from mps_opt.scenes import SCENES  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "figures" / "seal" / "layout.png"
DESIGNS = {"default: w = 3 mm, L = 15 mm, head 20 mm": {},
           "labyrinth = steps (2 x 1.5 mm)": {"scene.labyrinth": "steps", "scene.labyrinth_count": 2},
           "labyrinth = grooves (3 x 1.5 mm)": {"scene.labyrinth": "grooves", "scene.labyrinth_count": 3}}
COLOURS = {0: "#8b5a2b", 1: "#333333", 2: "#aaaaaa"}
"""Particle type -> colour: fluid (mud), wall, dummy."""


def main() -> None:
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6), sharey=True)
    for ax, (title, over) in zip(axes, DESIGNS.items()):
        scene = SCENES["seal_gap"].build(resolve("seal_gap", over))
        for kind, colour in COLOURS.items():
            m = scene.ptype == kind
            size = 2.5 if kind == 0 else 1.2
            ax.scatter(scene.pos[m, 0] * 1e3, scene.pos[m, 1] * 1e3, s=size, c=colour, linewidths=0)
        ax.set_title(f"{title}\n{scene.pos.shape[0]} particles, l0 = {scene.l0 * 1e3:.3f} mm", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("x along the roller axis (mm)")
    axes[0].set_ylabel("y up, radially inward (mm)")
    axes[0].annotate("bath (mud)", (-11, 18), fontsize=8, color="white")
    axes[0].annotate("collar", (5, 14), fontsize=8)
    axes[0].annotate("gap", (6, 0.6), fontsize=7)
    axes[0].annotate("cavity", (15.5, 14), fontsize=8)
    axes[0].annotate("roller", (6, -5), fontsize=8)
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(OUT)


if __name__ == "__main__":
    main()
