"""Report of the still-water shapes study: every tank shape against the quiet-water goals, with Re_h.

Depth acts through Re_h = h sqrt(g h) / nu (the step count per unit of t sqrt(g/h) does not depend on h), so the
table gives it per shape; a shape meets the goals when its run is ok and max velocity, gradient error and
|compression - 1| are all below the study's [report.goals]."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullLocator

from mps_opt.report.style import new_figure, save
from mps_opt.report.case_studies import _md_table, register_report

DEFAULT_GOALS = {"max_velocity": 0.05, "gradient_error_pct": 0.3, "compression_deviation": 0.01}
"""Quiet still water (the robustness issue's goals): |u|max / sqrt(g h), %, |ratio - 1|."""


class _Shape:
    """A record's scene section as attributes (what StillWater.across reads)."""

    def __init__(self, scene: dict) -> None:
        self.dim, self.height = scene.get("dim", 2), scene["height"]
        self.width, self.diameter, self.aspect = scene.get("width"), scene.get("diameter"), scene.get("aspect")


def shape_table(df: pd.DataFrame, recs: dict, goals: dict[str, float]) -> pd.DataFrame:
    """One row per run: shape (depth, width/height, d/h from the run's own config), Re_h, the metrics, and which
    goals it meets."""
    cfg = {k: (recs.get(k) or {}).get("config") or {} for k in df["key"]}
    nu = np.array([(cfg[k].get("fluid") or {}).get("nu", np.nan) for k in df["key"]], dtype=float)
    g = np.array([(cfg[k].get("fluid") or {}).get("gravity", np.nan) for k in df["key"]], dtype=float)
    from mps_opt.scenes.still_water import StillWater

    scene = [(cfg[k].get("scene") or {}) for k in df["key"]]
    h = np.array([sc.get("height", np.nan) for sc in scene], dtype=float)
    aspect = [StillWater.across(_Shape(sc)) / sc["height"] if sc else np.nan for sc in scene]
    out = df.assign(height=h, aspect=aspect, dh=[sc.get("dh", np.nan) for sc in scene],
                    re_h=h * np.sqrt(g * h) / nu, nu=nu,
                    settle_units=df["timings.simulated_s"].to_numpy(float) * np.sqrt(g / h),
                    compression_deviation=(df["compression_ratio"] - 1.0).abs())
    ok = out["status"] == "ok"
    for name, limit in goals.items():
        out[f"meets_{name}"] = ok & (out[name] < limit)
    out["meets_all"] = ok & np.all([out[f"meets_{n}"] for n in goals], axis=0)
    cols = ["group", "method", "height", "aspect", "dh", "re_h", "status", "max_velocity", "gradient_error_pct",
            "compression_ratio", "pressure_std_pct", "lost_particles", "settle_units", "meets_all", "reason", "key"]
    return out[[c for c in cols if c in out]].sort_values(["group", "method", "dh", "height", "aspect"])


@register_report("still_water_shapes")
def still_water_shapes_report(df: pd.DataFrame, camp, recs: dict, out: Path) -> dict[str, Any]:
    """Table of every shape against the goals (CSV + markdown) and a map of max velocity over shape."""
    goals = {**DEFAULT_GOALS, **{k: float(v) for k, v in (camp.report_options.get("goals") or {}).items()}}
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    table = shape_table(df, recs, goals)
    table.to_csv(rep / "shapes_table.csv", index=False)
    figs = []
    groups = sorted(table["group"].unique())
    columns = sorted({(m, d) for m, d in zip(table["method"], table["dh"])})
    if groups and columns:
        fig, axes = new_figure(len(groups), len(columns), panel=(3.2, 3.0))
        sc = None
        for row, grp in zip(axes, groups):
            for ax, (m, d) in zip(row, columns):
                sub = table[(table["group"] == grp) & (table["method"] == m) & (table["dh"] == d)
                            & np.isfinite(table["max_velocity"])]
                if sub.empty:
                    ax.set_axis_off()
                    continue
                sc = ax.scatter(sub["aspect"], sub["height"], c=np.log10(sub["max_velocity"].clip(lower=1e-3)),
                                vmin=-2.5, vmax=-0.5, cmap="viridis", s=60,
                                edgecolors=np.where(sub["meets_all"], "none", "tab:red"), linewidths=1.5)
                ax.set_xscale("log")
                ax.set_yscale("log")
                for axis, values in ((ax.xaxis, sub["aspect"]), (ax.yaxis, sub["height"])):
                    axis.set_major_locator(FixedLocator(sorted(set(values))))
                    axis.set_major_formatter(FormatStrFormatter("%g"))
                    axis.set_minor_locator(NullLocator())
                ax.set_xlabel("width / height")
                ax.set_ylabel("h (m)")
                ax.set_title(f"{grp}: {m}, d/h = {d:g}", fontsize=8)
        if sc is not None:
            fig.colorbar(sc, ax=[a for row in axes for a in row], shrink=0.8,
                         label="log10 max |u| / sqrt(gh) (red edge: misses a goal)")
        figs.append(str(save(fig, rep / "shapes_max_velocity.png").name))
    met = table.groupby(["group", "method", "dh"])["meets_all"].agg(["sum", "count"]).reset_index()
    goal_text = ", ".join(f"{k} < {v:g}" for k, v in goals.items())
    text = [f"# {camp.name}: quiet still water over tank shapes", "", camp.description, "",
            f"Goals: {goal_text}.", "", _md_table(met.rename(columns={"sum": "shapes_meeting_all", "count": "shapes"})),
            "", _md_table(table), ""] + [f"![{f}]({f})" for f in figs]
    (rep / "index.md").write_text("\n".join(text) + "\n")
    return {"goals": goals, "table": table.replace({np.nan: None}).to_dict(orient="records"),
            "meeting_all": met.to_dict(orient="records"), "figures": figs}
