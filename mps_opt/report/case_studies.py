"""Reports of case studies (registry REPORTS: name -> fn(df, campaign, records, out) -> summary dict).

rotating: the source's Fig. 8 (z/h0 against r/R, exact vs methods, per Froude number), volume ratio against
omega, and the surface-error table against the goals. speed_accuracy: per scene, cost (CPU s per simulated s)
against error with the Pareto front, and speed_accuracy.csv for `python -m mps_opt.recommend`. stability: the
largest stable Courant number per method and resolution, and the status map over (beta, gamma)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mps_opt.report.style import new_figure, save
from mps_opt.runs.results import cpu_rate

REPORTS: dict = {}


def register_report(name):
    def deco(fn):
        REPORTS[name] = fn
        return fn
    return deco


def _md_table(df: pd.DataFrame, floatfmt: str = ".3g") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
    for _, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            if isinstance(v, (float, np.floating)):
                cells.append("" if not np.isfinite(v) else format(v, floatfmt))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def pareto_front(cost: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Mask of the points no other point beats in both cost and error (lower is better for both)."""
    cost, error = np.asarray(cost, float), np.asarray(error, float)
    ok = np.isfinite(cost) & np.isfinite(error)
    front = np.zeros(cost.size, dtype=bool)
    for i in np.nonzero(ok)[0]:  # a few dozen points per scene
        dominated = ok & (cost <= cost[i]) & (error <= error[i]) & ((cost < cost[i]) | (error < error[i]))
        front[i] = not dominated.any()
    return front


# --------------------------------------------------------------------------- rotating container


def _last_state_surfaces(df: pd.DataFrame, recs: dict, rep: Path) -> list[str]:
    """Free-surface PNGs (and VTU/PVD/VTP) of the 3D runs whose records keep their last state (io.last_state)."""
    from mps_opt.io.last_state import write_last_states

    items = [(f"{row['group']}_{row['method']}_fr{row['froude']:g}_dD{row['dD']:g}", recs.get(row["key"]),
              f"{row['method']}, Fr {row['froude']:g}, d/D {row['dD']:g}") for _, row in df.iterrows()]
    return write_last_states(items, rep / "last_state", rep)


@register_report("rotating")
def rotating_report(df: pd.DataFrame, camp, recs: dict, out: Path) -> dict[str, Any]:
    """Fig. 8 analogue, volume ratio vs omega, and the surface RMS error table with the goals."""
    opts = camp.report_options
    goals = {float(k): float(v) for k, v in (opts.get("goals") or {}).items()}
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    ok = df["status"] == "ok"
    info = {k: (recs.get(k) or {}).get("info") or {} for k in df["key"]}
    df = df.assign(omega=[info[k].get("omega_rad_s", np.nan) for k in df["key"]],
                   nu=[info[k].get("nu_m2_s", np.nan) for k in df["key"]],
                   reynolds=[info[k].get("reynolds", np.nan) for k in df["key"]])
    cols = ["group", "method", "froude", "reynolds", "dD", "dim", "status", "surface_rms_error",
            "surface_rms_error_mean_profile", "volume_ratio", "time_to_steady_s", "omega", "nu",
            "timings.cpu_s_per_simulated_s"]
    table = df[[c for c in cols if c in df.columns]].copy()
    if goals and "dD" in table:
        goal = table["dD"].map(lambda d: goals.get(float(d), np.nan))
        table["goal"] = goal
        table["meets_goal"] = np.where(table["status"] != "ok", "",
                                       np.where(table["surface_rms_error"] <= goal, "yes", "no"))
    table.to_csv(rep / "rotating_table.csv", index=False)
    groups = sorted(df["group"].unique())
    figs = []
    for g in groups:
        sub = df[(df["group"] == g) & ok]
        frs = sorted(sub["froude"].unique()) if "froude" in sub else []
        if not frs:
            continue
        fig, axes = new_figure(1, len(frs), panel=(3.2, 3.0))
        for ax, fr in zip(axes[0], frs):
            runs = sub[sub["froude"] == fr]
            exact_done = False
            for _, row in runs.iterrows():
                prof = (recs.get(row["key"]) or {}).get("profiles") or {}
                if not prof:
                    continue
                r = np.asarray(prof["r_over_R"])
                if not exact_done:
                    ax.plot(r, prof["exact_z_over_h0"], "k-", lw=2, label="exact (forced vortex)")
                    exact_done = True
                ax.plot(r, prof["z_over_h0"], "o-" if row["method"] != "standard" else "s--", ms=3,
                        label=f"{row['method']} d/D={row['dD']:g}")
            ax.set_title(f"Fr = {fr:g}")
            ax.set_xlabel("r / R")
            ax.set_ylabel("z / h0")
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=7)
        figs.append(str(save(fig, rep / f"fig8_{g}.png").name))
        fig, axes = new_figure(1, 1, panel=(4.5, 3.2))
        ax = axes[0][0]
        for (m, d), grp in sub.groupby(["method", "dD"]):
            grp = grp.sort_values("omega")
            ax.plot(grp["omega"], grp["volume_ratio"], "o-", label=f"{m} d/D={d:g}")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xlabel("omega (rad/s)")
        ax.set_ylabel("volume ratio (window mean)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        figs.append(str(save(fig, rep / f"volume_vs_omega_{g}.png").name))
    surfaces = _last_state_surfaces(df[ok], recs, rep)
    text = [f"# {camp.name}: rotating container against the exact forced vortex", "", camp.description, "",
            _md_table(table), ""] + [f"![{f}]({f})" for f in figs]
    if surfaces:
        text += ["", "## Last states (free surface coloured by speed; VTU/PVD beside each PNG)", ""]
        text += [f"![{f}]({f})" for f in surfaces]
    (rep / "index.md").write_text("\n".join(text) + "\n")
    return {"table": table.replace({np.nan: None}).to_dict(orient="records"), "figures": figs}


# --------------------------------------------------------------------------- speed vs accuracy


def speed_accuracy_table(df: pd.DataFrame, errors: dict) -> pd.DataFrame:
    """One row per run: scene, group, method, resolution, dim, cost (CPU s per simulated s, us/particle-step),
    error (the scene's chosen metric) and whether the run is on its scene's Pareto front."""
    rows = []
    cost = cpu_rate(df)  # process CPU time of the loop, or (older records) its wall time: one clock per table
    for i, r in df.iterrows():
        metric = errors.get(r["group"]) or errors.get(r["scene"])
        res = r.get("dh") if pd.notna(r.get("dh", np.nan)) else r.get("dD", np.nan)
        rows.append({"scene": r["scene"], "group": r["group"], "method": r["method"], "resolution": res,
                     "dim": int(r["dim"]), "status": r["status"], "error_metric": metric,
                     "error": r.get(metric, np.nan) if r["status"] == "ok" else np.nan,
                     "cpu_s_per_simulated_s": cost[i],
                     "us_per_particle_step": r.get("timings.us_per_particle_step", np.nan),
                     "particles": r.get("timings.particles", np.nan)})
    t = pd.DataFrame(rows)
    t["pareto"] = False
    for g, idx in t.groupby("group").groups.items():
        sub = t.loc[idx]
        t.loc[idx, "pareto"] = pareto_front(sub["cpu_s_per_simulated_s"].to_numpy(), sub["error"].to_numpy())
    return t


@register_report("speed_accuracy")
def speed_accuracy_report(df: pd.DataFrame, camp, recs: dict, out: Path) -> dict[str, Any]:
    """Cost against error per group with the Pareto front; writes report/speed_accuracy.csv."""
    errors = dict(camp.report_options.get("error") or {})
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    t = speed_accuracy_table(df, errors)
    t.to_csv(rep / "speed_accuracy.csv", index=False)
    figs = []
    for g, sub in t.groupby("group"):
        fig, axes = new_figure(1, 1, panel=(5.0, 3.8))
        ax = axes[0][0]
        for m, ms in sub.groupby("method"):
            ax.loglog(ms["cpu_s_per_simulated_s"], ms["error"], "o", label=m, alpha=0.8)
            for _, r in ms.iterrows():
                if np.isfinite(r["error"]):
                    ax.annotate(f"{r['resolution']:g}{'' if r['dim'] == 2 else ' 3D'}",
                                (r["cpu_s_per_simulated_s"], r["error"]), fontsize=6)
        front = sub[sub["pareto"]].sort_values("cpu_s_per_simulated_s")
        ax.loglog(front["cpu_s_per_simulated_s"], front["error"], "k-", lw=1.2, label="Pareto front")
        ax.set_xlabel("CPU s per simulated s (1 thread)")
        ax.set_ylabel(str(sub["error_metric"].iloc[0]))
        ax.set_title(str(g))
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        figs.append(str(save(fig, rep / f"speed_accuracy_{g}.png").name))
    text = [f"# {camp.name}: speed against accuracy", "", camp.description, "",
            _md_table(t.drop(columns=["status"])), ""] + [f"![{f}]({f})" for f in figs]
    (rep / "index.md").write_text("\n".join(text) + "\n")
    return {"pareto": t[t["pareto"]].replace({np.nan: None}).to_dict(orient="records"), "figures": figs}


# --------------------------------------------------------------------------- stability


def classify(df: pd.DataFrame, oscillating: dict) -> pd.Series:
    """ok | oscillating (ok but a metric above its limit, e.g. max_velocity > 0.1 sqrt(g h)) | diverged | failed."""
    cls = df["status"].astype(str).copy()
    for metric, limit in oscillating.items():
        if metric in df:
            cls[(cls == "ok") & (df[metric] > float(limit))] = "oscillating"
    return cls


def courant_limits(cdf: pd.DataFrame, res_col: str) -> pd.DataFrame:
    """Per method and resolution: the longest run of consecutive ok Courant numbers (stable_courant_min/max),
    the outcome at every Courant tried, and the reason of the first failure above the range. Density sources
    fail at small steps too (their 1/dt^2), so a stable range, not a single limit, is the answer."""
    mark = {"ok": "ok", "oscillating": "~", "diverged": "x", "failed": "x"}
    rows = []
    for (m, res), grp in cdf.groupby(["method", res_col]):
        grp = grp.sort_values("courant")
        c, o = grp["courant"].to_numpy(float), grp["outcome"].to_numpy(str)
        best, start = (None, None), None
        for k in range(len(c) + 1):
            if k < len(c) and o[k] == "ok":
                start = k if start is None else start
                continue
            if start is not None and (best[0] is None or k - start > best[1] - best[0] + 1):
                best = (start, k - 1)
            start = None
        lo, hi = (c[best[0]], c[best[1]]) if best[0] is not None else (np.nan, np.nan)
        above = grp[(grp["courant"] > hi) & (grp["outcome"] != "ok")] if np.isfinite(hi) else grp[grp["outcome"] != "ok"]
        first = above.iloc[0] if len(above) else None
        rows.append({"method": m, res_col: res, "stable_courant_min": lo, "stable_courant_max": hi,
                     "outcomes": " ".join(f"{ci:g}:{mark.get(oi, oi)}" for ci, oi in zip(c, o)),
                     "first_failure_above": first["courant"] if first is not None else np.nan,
                     "reason": (first["reason"] or first["outcome"]) if first is not None else ""})
    return pd.DataFrame(rows)


@register_report("stability")
def stability_report(df: pd.DataFrame, camp, recs: dict, out: Path) -> dict[str, Any]:
    """Largest stable Courant number per method and resolution (groups with a `courant` axis), and the status
    map over (beta, gamma) (groups with beta and gamma axes); each failed run's reason in a table."""
    osc = dict(camp.report_options.get("oscillating") or {})
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    df = df.assign(outcome=classify(df, osc))
    figs, summary, text = [], {}, [f"# {camp.name}: where methods fail", "", camp.description, ""]
    if "courant" in df:
        cdf = df[df["courant"].notna()]
        res_col = "dh" if "dh" in cdf and cdf["dh"].notna().any() else "dD"
        limits = courant_limits(cdf, res_col)
        limits.to_csv(rep / "courant_limits.csv", index=False)
        text += ["## Stable Courant range (longest run of ok outcomes; ~ = oscillating, x = diverged/failed)", "",
                 _md_table(limits), ""]
        fig, axes = new_figure(1, 1, panel=(5.2, 3.6))
        ax = axes[0][0]
        methods = sorted(limits["method"].unique())
        res_values = sorted(limits[res_col].unique())
        width = 0.8 / max(len(res_values), 1)
        for k, res in enumerate(res_values):
            sub = limits[limits[res_col] == res].set_index("method").reindex(methods)
            lo, hi = sub["stable_courant_min"].to_numpy(float), sub["stable_courant_max"].to_numpy(float)
            x = np.arange(len(methods)) + (k - (len(res_values) - 1) / 2) * width
            ok = np.isfinite(lo)
            bars = ax.bar(x[ok], (hi - lo)[ok], bottom=lo[ok], width=width * 0.9, label=f"{res_col} = {res:g}")
            single = ok & (hi == lo)  # a one-point range has no height: mark it
            ax.plot(x[single], lo[single], "s", color=bars.patches[0].get_facecolor() if bars.patches else "k")
            ax.plot(x[~ok], np.zeros((~ok).sum()), "rx")
        ax.set_xticks(np.arange(len(methods)))
        ax.set_xticklabels(methods, rotation=45, ha="right", fontsize=7)
        ax.set_ylabel("stable Courant range")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both", axis="y")
        figs.append(str(save(fig, rep / "courant_limits.png").name))
        summary["courant_limits"] = limits.replace({np.nan: None}).to_dict(orient="records")
    if "beta" in df and "gamma" in df:
        bg = df[df["beta"].notna() & df["gamma"].notna()]
        panels = sorted(bg["group"].unique())
        fig, axes = new_figure(1, len(panels), panel=(3.8, 3.3))
        from matplotlib.colors import LogNorm

        okv = bg.loc[bg["outcome"].isin(["ok", "oscillating"]), "max_velocity"]
        norm = LogNorm(vmin=max(okv.min(), 1e-3), vmax=max(okv.max(), 1e-2)) if len(okv) else None
        counts, sc = {}, None
        for ax, g in zip(axes[0], panels):
            sub = bg[bg["group"] == g]
            alive = sub[sub["outcome"].isin(["ok", "oscillating"])]
            sc = ax.scatter(alive["beta"], alive["gamma"], c=alive["max_velocity"], norm=norm, cmap="viridis",
                            s=26, edgecolors=np.where(alive["outcome"] == "oscillating", "tab:orange", "none"))
            dead = sub[~sub["outcome"].isin(["ok", "oscillating"])]
            ax.scatter(dead["beta"], dead["gamma"], marker="x", c="tab:red", s=30, label="diverged")
            ax.set_title(f"{g}: colour = max |u|/sqrt(gh)", fontsize=8)
            ax.set_xlabel("beta")
            ax.set_ylabel("gamma")
            counts[g] = sub["outcome"].value_counts().to_dict()
        if sc is not None:
            fig.colorbar(sc, ax=axes[0].tolist(), shrink=0.8)
        axes[0][0].legend(fontsize=7, loc="lower right")
        figs.append(str(save(fig, rep / "beta_gamma_map.png").name))
        summary["beta_gamma_counts"] = counts
        text += ["## Outcome over (beta, gamma)", "", _md_table(pd.DataFrame(counts).T.fillna(0).reset_index()
                                                               .rename(columns={"index": "group"})), ""]
    failed = df[~df["outcome"].isin(["ok"])]
    keep = [c for c in ("group", "method", "dh", "dD", "courant", "beta", "gamma", "outcome", "reason",
                        "max_velocity") if c in failed]
    failed[keep].to_csv(rep / "failed_runs.csv", index=False)
    text += ["## Runs that failed or oscillated (reason from the divergence detector)", "",
             _md_table(failed[keep]), ""] + [f"![{f}]({f})" for f in figs]
    (rep / "index.md").write_text("\n".join(text) + "\n")
    summary["figures"] = figs
    return summary


from mps_opt.report import still_water_shapes  # noqa: E402,F401  (registers the still_water_shapes report)
from mps_opt.report import method_comparison  # noqa: E402,F401  (registers the method_comparison report)
from mps_opt.report import bearing_report  # noqa: E402,F401  (registers the bearing report)
from mps_opt.report import bearing3d_report  # noqa: E402,F401  (registers the bearing3d report)
from mps_opt.report import seal_report  # noqa: E402,F401  (registers the seal report)
