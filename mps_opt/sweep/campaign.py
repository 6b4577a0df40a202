"""Case studies (``kind = "cases"`` study files): named methods x a full-factorial product of config axes, per
scene group, run through the same resumable store and executors as the (beta, gamma) sweeps, then summarised by
a registered report (``mps_opt.report.case_studies``: rotating, speed_accuracy, stability).

File layout (schema 1)::

    schema = 1
    kind = "cases"
    [study]   name, description, report
    [methods.NAME]   "section.key" = value ...      (or from_summary = "PATH/summary.json": beta, gamma of its optimum)
                     a group may also name a registered method (mps_opt.methods) without a table
    [[groups]] name, scene, methods = [...], [groups.set] fixed overrides, [groups.axes] "section.key" = [values]
    [report]  options of the report;  [executor] kind, workers
"""
from __future__ import annotations

import functools
import itertools
import json
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from mps_opt.kernel.params import nearest
from mps_opt.methods import METHODS
from mps_opt.study.settings import ExecutorSettings
from mps_opt.study.settings import parse_executor as _parse_executor
from mps_opt.study.definition import StudyError, parse_study_toml, read_study_file, study_file_kind

__all__ = ["Group", "Campaign", "is_campaign", "load_campaign", "parse_campaign", "expand_campaign",
           "run_campaign", "report_campaign"]

_TOP = ("schema", "kind", "study", "methods", "groups", "report", "executor")
_STUDY = ("name", "description", "report")
_GROUP = ("name", "scene", "methods", "set", "axes")


@dataclass(frozen=True)
class Group:
    """One scene's block of cases: fixed overrides, axes (key -> values, crossed) and the methods run on it."""

    name: str
    scene: str
    methods: tuple[str, ...]
    set: Mapping[str, Any]
    axes: Mapping[str, tuple]


@dataclass(frozen=True)
class Campaign:
    """A validated case study."""

    name: str
    description: str
    report: str
    methods: Mapping[str, Mapping[str, Any]]
    groups: tuple[Group, ...]
    report_options: Mapping[str, Any] = field(default_factory=dict)
    executor: ExecutorSettings = field(default_factory=ExecutorSettings)
    source: str = "<dict>"
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)


def _check(table: Mapping[str, Any], allowed, where: str) -> None:
    for key in table:
        if key not in allowed:
            near = nearest(key, allowed)
            hint = f"; did you mean '{near}'?" if near else f"; allowed: {', '.join(allowed)}"
            raise StudyError(f"{where}.{key}: unknown key{hint}")


def _method_overrides(name: str, raw: Mapping[str, Any], base: Path) -> dict[str, Any]:
    """A method's overrides; `from_summary` reads the optimum of a response-surface study's summary.json: its
    inputs (run-config keys, e.g. source.beta, source.gamma) and the study's source term."""
    out = {k: v for k, v in raw.items() if k != "from_summary"}
    if "from_summary" in raw:
        path = Path(raw["from_summary"])
        path = path if path.is_absolute() else (base / path)
        try:
            summary = json.loads(path.read_text())
            opt = summary["optimum"]
        except (OSError, KeyError, ValueError, TypeError) as exc:
            raise StudyError(f"methods.{name}.from_summary = {raw['from_summary']!r}: no optimum there ({exc})") from None
        inputs = summary.get("inputs") or [{"name": "beta", "key": "source.beta"},
                                           {"name": "gamma", "key": "source.gamma"}]
        out.update({"source.name": summary.get("source_name") or "kondo_koshizuka",
                    **{i["key"]: float(opt[i["name"]]) for i in inputs}})
    return out


def parse_campaign(data: Mapping[str, Any], source: str = "<dict>", base: Path | None = None) -> Campaign:
    """Validate a case-study dict (parsed TOML); every design is resolved through config.resolve, so a bad
    override fails here, before any compute."""
    from mps_opt.config import ConfigError, resolve

    _check(data, _TOP, "study file")
    if data.get("schema") != 1:
        raise StudyError(f"schema = {data.get('schema')!r}: this version reads schema 1")
    if data.get("kind") != "cases":
        raise StudyError(f"kind = {data.get('kind')!r}: expected 'cases'")
    study = data.get("study") or {}
    _check(study, _STUDY, "study")
    for key in ("name", "report"):
        if not isinstance(study.get(key), str):
            raise StudyError(f"study.{key}: required (a string)")
    from mps_opt.report.case_studies import REPORTS

    if study["report"] not in REPORTS:
        raise StudyError(f"study.report = {study['report']!r}: allowed one of {', '.join(sorted(REPORTS))}")
    base = base or Path.cwd()
    methods = {name: MappingProxyType(_method_overrides(name, dict(m), base))
               for name, m in (data.get("methods") or {}).items()}
    groups = []
    for i, g in enumerate(data.get("groups") or []):
        where = f"groups[{i}]"
        _check(g, _GROUP, where)
        for m in g.get("methods", []):
            if m in methods:
                continue
            if m in METHODS:  # a registered method (mps_opt.methods) needs no table of its own
                methods[m] = MappingProxyType({"method.name": m})
                continue
            near = nearest(m, [*methods, *METHODS])
            hint = f"; did you mean {near!r}?" if near else ""
            raise StudyError(f"{where}.methods: {m!r} is neither defined in [methods] nor a registered method "
                             f"({', '.join(METHODS)}){hint}")
        axes = {k: tuple(v if isinstance(v, list) else [v]) for k, v in (g.get("axes") or {}).items()}
        groups.append(Group(name=str(g.get("name", f"group{i}")), scene=str(g.get("scene")),
                            methods=tuple(g.get("methods") or ()), set=MappingProxyType(dict(g.get("set") or {})),
                            axes=MappingProxyType(axes)))
    if not groups:
        raise StudyError("groups: at least one [[groups]] table is needed")
    camp = Campaign(name=study["name"], description=str(study.get("description", "")), report=study["report"],
                    methods=MappingProxyType(methods), groups=tuple(groups),
                    report_options=MappingProxyType(dict(data.get("report") or {})),
                    executor=_parse_executor(data.get("executor") or {}), source=source, raw=data)
    for d in expand_campaign(camp, check_only=True):
        try:
            resolve(d["scene"], d["overrides"])
        except ConfigError as exc:
            raise StudyError(f"group {d['labels']['group']!r}, method {d['labels']['method']!r}: {exc}") from None
    return camp


def _label(key: str) -> str:
    return key.rpartition(".")[2]


def expand_campaign(camp: Campaign, check_only: bool = False) -> list[dict[str, Any]]:
    """Designs {"run_config", "labels"} per group x method x axis product (labels: group, scene, method, each
    axis by its field name, dim)."""
    from mps_opt.config import resolve

    out = []
    for g in camp.groups:
        keys = list(g.axes)
        for method in g.methods or ("default",):
            for values in itertools.product(*(g.axes[k] for k in keys)):
                overrides = {**g.set, **camp.methods.get(method, {}), **dict(zip(keys, values))}
                labels = {"group": g.name, "scene": g.scene, "method": method,
                          **{_label(k): v for k, v in zip(keys, values)}}
                if check_only:
                    out.append({"scene": g.scene, "overrides": overrides, "labels": labels})
                    continue
                cfg = resolve(g.scene, overrides)
                labels["dim"] = int(getattr(cfg.scene, "dim", 2))
                out.append({"run_config": cfg.to_dict(), "labels": labels})
    return out


def is_campaign(ref: str | os.PathLike[str]) -> bool:
    """True when the study file (shipped name or path) declares kind = "cases"."""
    return study_file_kind(ref) == "cases"


def load_campaign(ref: str | os.PathLike[str]) -> Campaign:
    """Load a case study by shipped name or path."""
    text, source, base = read_study_file(ref)
    return parse_campaign(parse_study_toml(text, source), source, base=base)


def _warmup_scenes(pairs: tuple[tuple[str, tuple[int, ...]], ...]) -> None:
    from mps_opt.runs.pool import warmup_worker

    for scene, dims in pairs:
        warmup_worker(scene, dims)


def gather(designs, store, solver_version: str):
    """Results table: labels (text kept), status, metrics, flattened timings; numeric columns as floats."""
    import pandas as pd

    from mps_opt.runs.results import _flatten_dicts

    df = _flatten_dicts(store.gather(designs, solver_version=solver_version))
    text = {"group", "scene", "method", "key", "status", "reason"}
    for col in df.columns:
        if col not in text:
            df[col] = pd.to_numeric(df[col], errors="coerce")
    return df


def records(df, store) -> dict[str, dict]:
    """Stored records by key (for profiles and info)."""
    out = {}
    for key in df["key"]:
        try:
            out[key] = store.read(key) or {}
        except ValueError:
            out[key] = {}
    return out


def _write_config(camp: Campaign, run_dir: Path) -> None:
    import tomli_w

    raw = dict(camp.raw)
    raw["methods"] = {k: dict(v) for k, v in camp.methods.items()}  # from_summary resolved to numbers
    (run_dir / "config.toml").write_text(f"# Resolved case study {camp.name!r} (from {camp.source}).\n"
                                         + tomli_w.dumps(raw), encoding="utf-8")


def run_campaign(camp: Campaign, out: Path, kind: str, workers: int, scheduler: str | None = None,
                 progress: bool | str = True) -> dict[str, Any]:
    """Run the missing cases into `out` (resumable), then write results.parquet/.csv and the report."""
    from mps_opt import SOLVER_VERSION
    from mps_opt.run import run_record
    from mps_opt.runs.driver import run_designs
    from mps_opt.runs.executors import make_executor
    from mps_opt.runs.pool import LazyExecutor
    from mps_opt.runs.store import RunStore

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    _write_config(camp, out)
    designs = expand_campaign(camp)
    store = RunStore(out)
    pairs = {}
    for d in designs:
        pairs.setdefault(d["labels"]["scene"], set()).add(d["labels"]["dim"])
    warm = functools.partial(_warmup_scenes, tuple((s, tuple(sorted(v))) for s, v in pairs.items()))
    with LazyExecutor(lambda: make_executor(kind, workers, scheduler, warmup=warm)) as executor:
        counts = run_designs(designs, store, run_record, executor, solver_version=SOLVER_VERSION,
                             progress=progress)
    return _report(camp, designs, store, out, counts, t0)


def _report(camp, designs, store, out: Path, counts, t0) -> dict[str, Any]:
    from mps_opt import SOLVER_VERSION
    from mps_opt.report.case_studies import REPORTS

    from mps_opt.analysis.study_analysis import USABLE
    from mps_opt.runs.compute_cost import directory_compute_cost
    from mps_opt.sweep.pipeline import _usable_rows

    df = gather(designs, store, SOLVER_VERSION)
    usable = int(df["status"].isin(USABLE).sum())
    partial = usable < len(df)
    target = out
    if partial and _usable_rows(out / "results.parquet") > usable:
        # never replace a fuller analysis by a partial one: this one goes to out/partial/
        target = out / "partial"
        target.mkdir(exist_ok=True)
    df.to_parquet(target / "results.parquet")
    df.to_csv(target / "results.csv", index=False)
    summary = REPORTS[camp.report](df, camp, records(df, store), target)
    summary.update({"study": camp.name, "kind": "cases", "report": camp.report, "runs_total": len(df),
                    **{k: v for k, v in counts.items()}, "runs_missing": len(df) - usable, "partial": partial,
                    "results_file": str((target / "results.parquet").relative_to(out)),
                    "wall_s": time.perf_counter() - t0, "solver_version": SOLVER_VERSION,
                    "compute": directory_compute_cost(store, solver_version=SOLVER_VERSION)})
    (target / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return summary


def report_campaign(run_dir: Path) -> dict[str, Any]:
    """Re-render a finished case study from its stored records (no simulation)."""
    from mps_opt.runs.store import RunStore

    camp = load_campaign(run_dir / "config.toml")
    designs = expand_campaign(camp)
    return _report(camp, designs, RunStore(run_dir), run_dir, {"runs_computed": 0}, time.perf_counter())
