"""The analysis and execution tables of a study file: [surrogate], [filter], [select], [executor], [report],
as frozen settings with their defaults, each parsed and validated once (StudyError names the key)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from mps_opt.study.criteria import OPTIMUM_RULES, parse_thresholds
from mps_opt.study.fields import (
    StudyError, boolean, check_keys, integer, number, string, suggest, table,
)

__all__ = [
    "POLICIES", "SENSES", "ObjectiveSettings", "DEFAULT_OBJECTIVES", "DEFAULT_PARETO", "SurrogateSettings",
    "SelectSettings", "ExecutorSettings", "ReportSettings", "DEFAULT_GRID", "MAX_GRID_NODES",
    "parse_surrogate", "parse_filter", "parse_select", "parse_executor", "parse_report", "ValidateSettings",
    "parse_validate", "DEFAULT_HOLDOUT",
]

POLICIES = ("clip", "mask")
SENSES = ("min", "max")

_SURROGATE = ("fit", "diverged_policy", "restarts", "objectives")
_OBJECTIVE = ("log", "clip", "diverged_value")
_SELECT = ("score", "rule", "grid", "pareto")
_EXECUTOR = ("kind", "workers", "scheduler")
_REPORT = ("figure_runs",)
_VALIDATE = ("points", "seed")
#: Held-out points per resolution of a study that fits surfaces, unless [validate] points says otherwise.
DEFAULT_HOLDOUT = 15
#: The [executor] kinds; mps_opt.runs.executors.EXECUTORS holds one factory per kind (a test checks both agree).
EXECUTOR_KINDS = ("serial", "process", "dask-local", "dask")

DEFAULT_GRID: Mapping[int, int] = MappingProxyType({1: 201, 2: 101, 3: 31, 4: 15})
"""Evaluation-grid points per input when [select] grid is not given, by number of inputs."""
MAX_GRID_NODES = 250_000
"""Largest evaluation grid (grid ** inputs nodes): every surface is predicted on it per policy."""


@dataclass(frozen=True)
class ObjectiveSettings:
    """How one objective is fitted: log surface, cap (objective units), value for diverged runs."""

    log: bool = False
    clip: float | None = None
    diverged_value: float | None = None

    @property
    def diverged_fill(self) -> float | None:
        """Value a diverged run takes under the clip policy (diverged_value, else clip)."""
        return self.diverged_value if self.diverged_value is not None else self.clip


DEFAULT_OBJECTIVES: Mapping[str, ObjectiveSettings] = MappingProxyType({
    "max_velocity": ObjectiveSettings(log=True, clip=10.0),
    "gradient_error_pct": ObjectiveSettings(log=True, clip=100.0),
    "compression_ratio": ObjectiveSettings(log=False, clip=1.5, diverged_value=0.5),
    "pressure_std_pct": ObjectiveSettings(log=True, clip=100.0),
})
"""Objectives fitted when a study has no [surrogate.objectives] (max_velocity in sqrt(g h))."""


DEFAULT_PARETO: Mapping[str, str] = MappingProxyType({
    "max_velocity": "min", "gradient_error_pct": "min", "compression_ratio": "max", "pressure_std_pct": "min"})
"""Pareto senses when a study has no [select.pareto]."""


@dataclass(frozen=True)
class SurrogateSettings:
    """[surrogate]: whether to fit, primary diverged policy, optimizer restarts, objectives."""

    fit: bool = True
    diverged_policy: str = "clip"
    restarts: int = 5
    objectives: Mapping[str, ObjectiveSettings] = field(default_factory=lambda: DEFAULT_OBJECTIVES)


@dataclass(frozen=True)
class SelectSettings:
    """[select]: score objective (lower is better), optimum rule, grid points per input, Pareto senses."""

    score: str = "pressure_std_pct"
    rule: str = "interior"
    grid: int = 101
    pareto: Mapping[str, str] = field(default_factory=lambda: DEFAULT_PARETO)


@dataclass(frozen=True)
class ExecutorSettings:
    """[executor]: kind (see mps_opt.runs.executors.EXECUTORS), workers (None = os.cpu_count())."""

    kind: str = "process"
    workers: int | None = None
    scheduler: str | None = None


@dataclass(frozen=True)
class ReportSettings:
    """[report]: re-run the standard point and the optimum at the finest dh for the profile/time-series figures."""

    figure_runs: bool = True


def _parse_objectives(raw: Mapping[str, Any], where: str) -> Mapping[str, ObjectiveSettings]:
    if not raw:
        return DEFAULT_OBJECTIVES
    out = {}
    for name, spec in raw.items():
        w = f"{where}.{name}"
        if not isinstance(spec, Mapping):
            raise StudyError(f"{w}: expected a table with log / clip / diverged_value")
        check_keys(spec, _OBJECTIVE, w)
        obj = ObjectiveSettings(
            log=boolean(spec.get("log", False), f"{w}.log"),
            clip=number(spec["clip"], f"{w}.clip") if "clip" in spec else None,
            diverged_value=(number(spec["diverged_value"], f"{w}.diverged_value")
                            if "diverged_value" in spec else None))
        for label, v in (("clip", obj.clip), ("diverged_value", obj.diverged_value)):
            if obj.log and v is not None and v <= 0:
                raise StudyError(f"{w}.{label} = {v}: must be > 0 for a log surface")
        out[name] = obj
    return MappingProxyType(out)


def parse_surrogate(raw: Mapping[str, Any]) -> SurrogateSettings:
    """[surrogate] with its objectives."""
    check_keys(raw, _SURROGATE, "surrogate")
    return SurrogateSettings(
        fit=boolean(raw.get("fit", True), "surrogate.fit"),
        diverged_policy=string(raw.get("diverged_policy", "clip"), "surrogate.diverged_policy", POLICIES),
        restarts=integer(raw.get("restarts", 5), "surrogate.restarts", 0),
        objectives=_parse_objectives(table(raw, "objectives", "surrogate"), "surrogate.objectives"),
    )


def parse_filter(raw: Mapping[str, Any], objectives: Mapping[str, Any]) -> Mapping[str, str]:
    """[filter]: ``objective = "< value"`` per surrogate objective."""
    check_keys(raw, tuple(objectives), "filter")
    for key, value in raw.items():
        if not isinstance(value, str):
            raise StudyError(f"filter.{key} = {value!r}: expected a string like \"< 0.5\"")
    try:
        parse_thresholds(raw)
    except ValueError as exc:
        raise StudyError(f"filter: {exc}") from None
    return MappingProxyType(dict(raw))


def parse_select(raw: Mapping[str, Any], objectives: Mapping[str, Any], n_inputs: int = 2) -> SelectSettings:
    """[select]; the grid default and its largest value depend on the number of study inputs."""
    check_keys(raw, _SELECT, "select")
    default = SelectSettings()
    score = string(raw.get("score", default.score), "select.score")
    if score not in objectives:
        raise StudyError(f"select.score = {score!r}: not a surrogate objective{suggest(score, objectives)}")
    pareto = table(raw, "pareto", "select") or default.pareto
    for key, sense in pareto.items():
        string(sense, f"select.pareto.{key}", SENSES)
    rule = string(raw.get("rule", default.rule), "select.rule", OPTIMUM_RULES)
    largest = int(round(MAX_GRID_NODES ** (1.0 / n_inputs)))
    while largest ** n_inputs > MAX_GRID_NODES:
        largest -= 1
    grid = raw.get("grid", DEFAULT_GRID.get(n_inputs, 3))
    if isinstance(grid, int) and not isinstance(grid, bool) and grid > largest:
        raise StudyError(f"select.grid = {grid}: {grid}^{n_inputs} evaluation nodes for {n_inputs} input(s); "
                         f"allowed 3..{largest} (at most {MAX_GRID_NODES} nodes)")
    return SelectSettings(score=score, rule=rule, grid=integer(grid, "select.grid", 3, largest),
                          pareto=MappingProxyType(dict(pareto)))


def parse_executor(raw: Mapping[str, Any]) -> ExecutorSettings:
    """[executor]: kind, workers ("auto" = os.cpu_count()), scheduler."""
    check_keys(raw, _EXECUTOR, "executor")
    workers = raw.get("workers", "auto")
    if workers != "auto":
        workers = integer(workers, "executor.workers", 1)
    scheduler = raw.get("scheduler")
    return ExecutorSettings(
        kind=string(raw.get("kind", "process"), "executor.kind", EXECUTOR_KINDS),
        workers=None if workers == "auto" else workers,
        scheduler=None if scheduler is None else string(scheduler, "executor.scheduler"))


@dataclass(frozen=True)
class ValidateSettings:
    """[validate]: held-out points per resolution (space-filling, seeded; 0 = none) that check the surfaces."""

    points: int = DEFAULT_HOLDOUT
    seed: int = 1


def parse_validate(raw: Mapping[str, Any]) -> ValidateSettings:
    """[validate]: points (0..200), seed."""
    check_keys(raw, _VALIDATE, "validate")
    return ValidateSettings(points=integer(raw.get("points", DEFAULT_HOLDOUT), "validate.points", 0, 200),
                            seed=integer(raw.get("seed", 1), "validate.seed", 0))


def parse_report(raw: Mapping[str, Any]) -> ReportSettings:
    """[report]: figure_runs."""
    check_keys(raw, _REPORT, "report")
    return ReportSettings(figure_runs=boolean(raw.get("figure_runs", True), "report.figure_runs"))
