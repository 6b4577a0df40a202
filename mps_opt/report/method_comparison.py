"""Report ``method_comparison`` of a case study: named methods x resolutions, each over replicated
realisations (``run.seed`` axis), as mean ± standard error with a 95 % t interval per metric, and each
method's ratio to a reference method with a 95 % interval (log-ratio, Welch; mps_opt.analysis.replicates).

Report options ([report] of the study file): ``reference`` (method the ratios divide by; default the first
listed), ``metrics`` (record metrics to tabulate; default the still-water objectives). Writes
``report/comparison.csv`` (one row per method x resolution x metric), ``report/index.md`` and a figure.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mps_opt.analysis.replicates import ratio_interval, summarise
from mps_opt.report.case_studies import _md_table, register_report
from mps_opt.report.style import new_figure, save

__all__ = ["method_comparison_report", "comparison_table", "DEFAULT_METRICS"]

DEFAULT_METRICS = ("pressure_std_detrended_pct", "pressure_std_pct", "gradient_error_pct", "max_velocity",
                   "compression_ratio")
COST = "timings.cpu_s_per_simulated_s"
_TITLES = {"pressure_std_detrended_pct": "probe std, detrended (% ρgh)", "pressure_std_pct": "probe std, raw (% ρgh)",
           "gradient_error_pct": "gradient error (%)", "max_velocity": "max |u| / √(gh)",
           "compression_ratio": "volume ratio", COST: "CPU s per simulated s"}


def _resolution_column(df: pd.DataFrame) -> str:
    return "dh" if "dh" in df and df["dh"].notna().any() else "dD"


def comparison_table(df: pd.DataFrame, metrics, reference: str, methods) -> pd.DataFrame:
    """One row per (method, resolution, metric): counts, mean, se, t interval, ratio to ``reference`` and its
    interval. Diverged or failed runs count in ``runs`` but carry no value (``n`` < ``runs``)."""
    res_col = _resolution_column(df)
    rows = []
    for res in sorted(df[res_col].dropna().unique(), reverse=True):
        at = df[np.isclose(df[res_col], res)]
        ref = at[at["method"] == reference]
        for method in methods:
            sub = at[at["method"] == method]
            if sub.empty:
                continue
            ok = sub["status"] == "ok"
            for metric in metrics:
                if metric not in sub:
                    continue
                values = sub[metric].where(ok).to_numpy(float)
                s = summarise(values)
                ratio, lo, hi = (ratio_interval(values, ref[metric].where(ref["status"] == "ok").to_numpy(float))
                                 if metric in ref and method != reference else (np.nan, np.nan, np.nan))
                rows.append({"method": method, res_col: float(res), "metric": metric, "runs": s.runs,
                             "ok": int(ok.sum()), "n": s.n, "mean": s.mean, "se": s.se, "ci_lo": s.lo,
                             "ci_hi": s.hi, "text": s.text(), "ratio_to_reference": ratio, "ratio_lo": lo,
                             "ratio_hi": hi})
    return pd.DataFrame(rows)


def _wide(table: pd.DataFrame, res_col: str, metrics, reference: str) -> pd.DataFrame:
    """Markdown-ready: one row per method x resolution, one cell per metric (mean ± se [ci] (n)), plus the
    ratio of the first metric to the reference."""
    out = []
    first = metrics[0]
    for (method, res), grp in table.groupby(["method", res_col], sort=False):
        cells = grp.set_index("metric")
        row = {"method": method, res_col: res, "ok / runs": f"{int(cells['ok'].iloc[0])} / {int(cells['runs'].iloc[0])}"}
        for m in metrics:
            row[_TITLES.get(m, m)] = cells.loc[m, "text"] if m in cells.index else "-"
        if first in cells.index and method != reference and np.isfinite(cells.loc[first, "ratio_to_reference"]):
            c = cells.loc[first]
            row[f"{_TITLES.get(first, first)} / {reference}"] = (
                f"{c['ratio_to_reference']:.2f} [{c['ratio_lo']:.2f}, {c['ratio_hi']:.2f}]")
        else:
            row[f"{_TITLES.get(first, first)} / {reference}"] = "1 (reference)" if method == reference else "-"
        out.append(row)
    return pd.DataFrame(out)


def _figure(table: pd.DataFrame, res_col: str, metrics, methods, path: Path) -> str:
    """One panel per metric (3 per row): mean and 95 % interval per method and resolution; a method with no
    finite value at a resolution (all runs diverged) is written out instead of drawn."""
    shown = [m for m in metrics if m in set(table["metric"])]
    ncols = min(3, len(shown))
    nrows = -(-len(shown) // ncols)
    fig, axes = new_figure(nrows, ncols, panel=(3.6, 3.0))
    flat = axes.ravel()
    resolutions = sorted(table[res_col].unique(), reverse=True)
    for k_ax, (ax, metric) in enumerate(zip(flat, shown)):
        sub = table[table["metric"] == metric]
        for k, res in enumerate(resolutions):
            at = sub[np.isclose(sub[res_col], res)].set_index("method").reindex(methods)
            y = np.arange(len(methods)) + (k - (len(resolutions) - 1) / 2) * 0.3
            mean = at["mean"].to_numpy(float)
            err = np.vstack([mean - at["ci_lo"].to_numpy(float), at["ci_hi"].to_numpy(float) - mean])
            ax.errorbar(mean, y, xerr=np.where(np.isfinite(err), err, 0.0), fmt="o", ms=4, capsize=2,
                        label=f"{res_col} = {res:g}")
            for yi, (n, runs) in zip(y, zip(at["n"].fillna(0), at["runs"].fillna(0))):
                if runs and not n:
                    ax.annotate(f"diverged {int(runs)}/{int(runs)}", (0.02, yi), xycoords=("axes fraction", "data"),
                                fontsize=6, color="tab:red", va="center")
        ax.set_yticks(np.arange(len(methods)), methods if k_ax % ncols == 0 else [""] * len(methods), fontsize=7)
        ax.set_title(_TITLES.get(metric, metric), fontsize=8)
        if metric != "compression_ratio":
            ax.set_xscale("log")
        ax.grid(alpha=0.3, axis="x", which="both")
    for ax in flat[len(shown):]:
        ax.set_visible(False)
    flat[0].legend(fontsize=7)
    return str(save(fig, path).name)


@register_report("method_comparison")
def method_comparison_report(df: pd.DataFrame, camp, recs: dict, out: Path) -> dict[str, Any]:
    """The replicated comparison: table, csv, figure; the summary holds the table's numbers."""
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    methods = list(dict.fromkeys(m for g in camp.groups for m in g.methods))
    opts = dict(camp.report_options)
    reference = str(opts.get("reference", methods[0]))
    metrics = tuple(opts.get("metrics", DEFAULT_METRICS))
    res_col = _resolution_column(df)
    table = comparison_table(df, (*metrics, COST), reference, methods)
    table.to_csv(rep / "comparison.csv", index=False)
    fig = _figure(table, res_col, (*metrics, COST), methods, rep / "comparison.png")
    seeds = sorted(int(s) for s in df["seed"].dropna().unique()) if "seed" in df else []
    text = [f"# {camp.name}: named methods, replicated", "", camp.description, "",
            f"Each cell: mean ± standard error [95 % t interval] (n = runs with the metric) over seeds "
            f"{', '.join(map(str, seeds)) or '-'}; a diverged run counts in 'runs' without a value. Ratio: "
            f"mean over the reference's mean, 95 % interval on the log ratio (delta method, Welch degrees of "
            f"freedom).", "",
            _md_table(_wide(table, res_col, metrics, reference)), "",
            "Cost (CPU s per simulated s, single thread):", "",
            _md_table(_wide(table[table["metric"] == COST], res_col, (COST,), reference)), "",
            f"![comparison]({fig})", ""]
    (rep / "index.md").write_text("\n".join(text), encoding="utf-8")
    records = table.drop(columns=["text"]).replace({np.nan: None}).to_dict(orient="records")
    return {"reference": reference, "methods": methods, "seeds": seeds, "table": records, "figures": [fig]}
