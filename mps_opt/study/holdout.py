"""Held-out points of a study: space-filling (Latin hypercube, seeded with [validate] seed), not on the design,
run at every resolution like the design but never fitted; the analysis checks the surfaces against them
(mps_opt.analysis.holdout)."""

from __future__ import annotations

from typing import Any

from mps_opt.study.definition import Study, run_config
from mps_opt.study.designs import DESIGNS

__all__ = ["holdout_points", "expand_holdout", "HOLDOUT_LABEL"]

HOLDOUT_LABEL = "holdout"
"""Label (value 1) that marks a held-out run in the results table."""
_SEED_OFFSET = 7919  # keeps the held-out Latin hypercube apart from a design drawn with the same seed


def holdout_points(study: Study) -> tuple[tuple[float, ...], ...]:
    """[validate] points off-design points over the axes' ranges (none for a study that fits no surfaces)."""
    n = study.validate.points
    if n == 0 or not study.fits_surfaces:
        return ()
    design = set(study.points)
    draw = DESIGNS["lhs"].build(study.axes, n + len(design), study.validate.seed + _SEED_OFFSET, None)
    out = [p for p in draw if p not in design]
    return tuple(dict.fromkeys(out))[:n]


def expand_holdout(study: Study) -> list[dict[str, Any]]:
    """Designs of the held-out runs (labels as the design's plus holdout = 1), dims x dh x points; with
    replicates every held-out run is realisation 1, like the design's unreplicated points."""
    seed = 1 if study.replicates > 1 else None
    out = []
    for dim in study.dims or (None,):
        for dh in study.dh:
            for point in holdout_points(study):
                cfg = run_config(study, point, dh, dim, seed)
                labels = {**dict(zip(study.inputs, point)), "dh": dh, "dim": int(cfg["scene"]["dim"]),
                          HOLDOUT_LABEL: 1}
                if seed is not None:
                    labels["replicate"] = seed
                out.append({"run_config": cfg, "labels": labels})
    return out
