"""Study files: versioned TOML (``schema = 1``) that defines a design over 1-4 run-config inputs x particle
resolutions, its surfaces, filter, selection, executor defaults and report options; load, validate,
override and expand to designs.

A study is found by name among the shipped ``mps_opt.studies`` (the repo's ``studies/`` folder) or by
path. Unknown keys are refused with the nearest valid key suggested; the axes are checked against the
scene's config (mps_opt.study.axes), the design laid out by its registry entry (mps_opt.study.designs), and
every design point is resolved through ``mps_opt.config.resolve``, so a bad key, range or fixed override
fails before any compute. The analysis tables ([surrogate], [filter], [select], ...) are parsed by
mps_opt.study.settings.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from mps_opt.space import InputSpace
from mps_opt.study.adaptive_settings import AdaptiveSettings, parse_adaptive
from mps_opt.study.axes import ALIASES, Axis, input_space, parse_axes
from mps_opt.study.designs import DESIGNS, MAX_DESIGN_SIZE, adaptive_initial, maximin_subset
from mps_opt.study.settings import (
    DEFAULT_OBJECTIVES, DEFAULT_PARETO, POLICIES, SENSES, ExecutorSettings, ObjectiveSettings, ReportSettings,
    SelectSettings, SurrogateSettings, ValidateSettings, parse_executor, parse_filter, parse_report, parse_select,
    parse_surrogate, parse_validate,
)
from mps_opt.study.fields import (
    StudyError, as_text, check_keys, flatten, integer, number_list, string, suggest, table,
)

__all__ = [
    "SCHEMA", "StudyError", "ObjectiveSettings", "SurrogateSettings", "SelectSettings", "ExecutorSettings",
    "ReportSettings", "Study", "available_studies", "load_study", "parse_study", "expand", "run_config",
    "study_to_dict", "resolution_label", "parse_filter", "POLICIES", "SENSES", "DEFAULT_OBJECTIVES",
    "DEFAULT_PARETO",
]

SCHEMA = 1
MAX_REPLICATES = 20
"""Most realisations per design point (run.seed 1..replicates)."""
"""The study-file schema this module reads."""

_TOP = ("schema", "study", "surrogate", "filter", "select", "executor", "report", "validate")
_STUDY = ("name", "description", "scene", "design", "design_size", "seed", "levels", "ranges", "log", "domain",
          "points", "inputs", "dh", "dim", "set", "method", "replicates", "replicated_points", "adaptive")
_DESIGN_TABLES = {"levels": "levels", "ranges": "ranges", "points": "points"}
_parse_executor = parse_executor  # campaign.py's name for it


@dataclass(frozen=True)
class Study:
    """A validated study: its axes (inputs), design and the points of the design (in axis order; the same
    at every resolution), resolutions (dh x dims), fixed overrides and analysis settings."""

    name: str
    description: str
    scene: str
    dh: tuple[float, ...]
    dims: tuple[int, ...] | None
    axes: tuple[Axis, ...]
    design: str
    points: tuple[tuple[float, ...], ...]
    set: Mapping[str, Any]
    design_size: int | None = None
    seed: int | None = None
    surrogate: SurrogateSettings = SurrogateSettings()
    filter: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    select: SelectSettings = SelectSettings()
    executor: ExecutorSettings = ExecutorSettings()
    report: ReportSettings = ReportSettings()
    source: str = field(default="", compare=False)
    replicates: int = 1
    """Independent realisations (run.seed 1..replicates) per replicated design point; 1 = one lattice run."""
    replicated_points: int | None = None
    """How many design points are replicated (a space-filling subset; None = all); the others run seed 1."""
    validate: ValidateSettings = ValidateSettings()
    adaptive: AdaptiveSettings | None = None
    """[study.adaptive] of an adaptive design (None for the others); ``points`` are then its initial design."""

    def seeds(self, index: int) -> tuple[int | None, ...]:
        """run.seed values of design point ``index``: (None,) without replicates, else 1..replicates for the
        replicated points and (1,) for the others (every run of a replicated study is a jittered realisation)."""
        if self.replicates == 1:
            return (None,)
        return tuple(range(1, self.replicates + 1)) if index in self.replicated_indices else (1,)

    @property
    def replicated_indices(self) -> frozenset[int]:
        """Indices of the replicated design points: greedy maximin in the unit input space, from the point
        nearest the centre, so they spread over the domain (deterministic)."""
        n = len(self.points)
        k = n if self.replicated_points is None else min(self.replicated_points, n)
        if k >= n:
            return frozenset(range(n))
        return frozenset(maximin_subset(self.space.to_unit(np.asarray(self.points, dtype=float)), k))

    @property
    def inputs(self) -> tuple[str, ...]:
        """Axis names, in column order of the points (e.g. ("beta", "gamma"))."""
        return tuple(a.name for a in self.axes)

    @property
    def levels(self) -> Mapping[str, tuple[float, ...]] | None:
        """Grid levels per axis name (None unless the design is a grid)."""
        if self.design != "grid":
            return None
        return MappingProxyType({a.name: a.levels for a in self.axes})

    @property
    def is_grid(self) -> bool:
        """True when the points are a full-factorial grid of ``levels``."""
        return self.design == "grid"

    @property
    def fits_surfaces(self) -> bool:
        """True when the design supports response surfaces (grid, lhs, sobol) and the study asks for them."""
        return self.surrogate.fit and DESIGNS[self.design].fits

    @property
    def space(self) -> InputSpace:
        """The surrogates' input space (names, domains, log flags)."""
        return input_space(self.axes)

    @property
    def standard(self) -> dict[str, float] | None:
        """The scene's default values of the axes (with [study.set]) if all lie in the ranges, else None;
        for kondo_koshizuka's (beta, gamma) it is (1, 1), standard MPS."""
        if any(a.default is None for a in self.axes):
            return None
        return {a.name: float(a.default) for a in self.axes}

    def axis(self, name: str) -> Axis:
        """The axis named ``name`` (or with run-config key ``name``)."""
        for a in self.axes:
            if name in (a.name, a.key):
                return a
        raise KeyError(name)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Study:
        """A copy with run-config overrides (``section.key -> value``) added to ``set``; re-validated."""
        merged = {**self.set, **overrides}
        _check_set_keys(merged, "--set", self.axes)
        if self.dims is not None and "scene.dim" in overrides:
            raise StudyError("--set scene.dim: this study varies the dimension (study.dim)")
        data = study_to_dict(self)
        data["study"]["set"] = merged
        study = parse_study(data, self.source)  # axes re-checked against the new fixed set, designs resolved
        return dataclasses.replace(study, source=self.source)


# --------------------------------------------------------------------------- parsing


def _check_set_keys(values: Mapping[str, Any], where: str, axes: Sequence[Axis]) -> None:
    axis_keys = {"scene.dh", *(a.key for a in axes)}
    for key in values:
        if key in axis_keys:
            raise StudyError(f"{where}: {key} is a study axis (use [study] dh / [study.levels] / "
                             "[study.ranges] / points)")


def _check_design_keys(study: Mapping[str, Any], design: str) -> None:
    """The design's own table must be there, the other designs' keys must not."""
    d = DESIGNS[design]
    own = {"levels": "[study.levels] (levels per axis)", "ranges": "[study.ranges] ([lo, hi] per axis)",
           "points": "study.points"}[d.takes]
    if d.takes not in study:
        raise StudyError(f"study: design {design!r} needs {own}")
    for other in _DESIGN_TABLES:
        if other != d.takes and other in study:
            raise StudyError(f"study.{other}: not used by design {design!r} (it takes {own})")
    if "inputs" in study and d.takes != "points":
        raise StudyError(f"study.inputs: names the columns of study.points; design {design!r} takes {own}")
    if d.sequential and "design_size" in study:
        raise StudyError(f"study.design_size: design {design!r} sizes itself ([study.adaptive] initial_size, "
                         "max_runs)")
    for key in ("design_size", "seed"):
        if d.sized and key == "design_size" and key not in study:
            raise StudyError(f"study.design_size: missing (points per resolution of design {design!r})")
        if not d.sized and key in study and not (d.sequential and key == "seed"):
            takers = [n for n, x in DESIGNS.items() if (x.seeded if key == "seed" else x.sized)]
            raise StudyError(f"study.{key}: only sampled designs ({', '.join(takers)}) take it")
    if "adaptive" in study and not d.sequential:
        raise StudyError(f"study.adaptive: only sequential designs "
                         f"({', '.join(n for n, x in DESIGNS.items() if x.sequential)}) take it")


def _check_fixed(scene: str, fixed: Mapping[str, Any], name: str) -> None:
    """Resolve the fixed overrides alone, so a bad one is named as such (before the axes use them)."""
    from mps_opt.config import ConfigError, resolve

    try:
        resolve(scene, {k: as_text(v) for k, v in fixed.items()})
    except ConfigError as exc:
        raise StudyError(f"study {name!r}: {exc}") from None


def _points(study: Mapping[str, Any], design: str, axes: Sequence[Axis],
            adaptive: AdaptiveSettings | None = None) -> tuple[tuple[float, ...], ...]:
    d = DESIGNS[design]
    size = integer(study["design_size"], "study.design_size", 3, MAX_DESIGN_SIZE) if d.sized else None
    seed = integer(study.get("seed", 0), "study.seed", 0) if d.seeded else None
    given = [tuple(float(v) for v in p) for p in study["points"]] if d.takes == "points" else None
    points = d.build(axes, size, seed, given) if adaptive is None else \
        adaptive_initial(axes, adaptive.initial_size, seed, adaptive.initial_boundary)
    if len(set(points)) != len(points):
        raise StudyError(f"study: design {design!r} repeats points; "
                         + ("remove the repeated study.points" if given is not None else "use fewer digits"))
    return tuple(points)


def parse_study(data: Mapping[str, Any], source: str = "<dict>") -> Study:
    """Validate a parsed study TOML and return the Study; StudyError names the offending key."""
    if "schema" not in data:
        raise StudyError(f"{source}: missing 'schema = {SCHEMA}' at the top of the study file")
    if data["schema"] != SCHEMA:
        raise StudyError(f"{source}: schema = {data['schema']!r} is not supported; this mps_opt reads "
                         f"schema {SCHEMA}")
    check_keys(data, _TOP, "")
    study = table(data, "study", "")
    check_keys(study, _STUDY, "study")
    for key in ("name", "scene", "dh"):
        if key not in study:
            raise StudyError(f"study.{key}: missing")
    name = string(study["name"], "study.name")
    scene = string(study["scene"], "study.scene")
    design = string(study.get("design", "points" if "points" in study else "grid"), "study.design",
                    tuple(DESIGNS))
    _check_design_keys(study, design)
    fixed = flatten(table(study, "set", "study"))
    if "method" in study:  # a named method (mps_opt.methods): its values sit under [study.set] and the axes
        if "method.name" in fixed:
            raise StudyError("study.method and study.set 'method.name' both given; set it in one place")
        fixed = {"method.name": string(study["method"], "study.method"), **fixed}
    _check_fixed(scene, fixed, name)
    axes = parse_axes(study, DESIGNS[design].takes, scene, fixed, needs_range=DESIGNS[design].fits)
    _check_set_keys(fixed, "study.set", axes)
    dims = None
    if "dim" in study:
        dims = tuple(int(d) for d in number_list(study["dim"], "study.dim", 1.0, 3.0))
    if dims is not None and "scene.dim" in fixed:
        raise StudyError("study.set: scene.dim is given by study.dim; set it in one place")
    surrogate = parse_surrogate(table(data, "surrogate", ""))
    replicates = integer(study.get("replicates", 1), "study.replicates", 1, MAX_REPLICATES)
    replicated = study.get("replicated_points")
    if replicated is not None:
        if replicates == 1:
            raise StudyError("study.replicated_points: needs study.replicates >= 2")
        replicated = integer(replicated, "study.replicated_points", 1, MAX_DESIGN_SIZE)
    if replicates > 1 and "run.seed" in fixed:
        raise StudyError("study.set: run.seed is set per run by study.replicates; set one of them")
    adaptive = None
    if DESIGNS[design].sequential:
        if replicates > 1:
            raise StudyError(f"study.replicates: design {design!r} runs one realisation per point; drop "
                             "replicates (or use a sampled design)")
        adaptive = parse_adaptive(table(study, "adaptive", "study"), len(axes))
    parsed = Study(
        name=name,
        description=string(study.get("description", ""), "study.description"),
        scene=scene,
        dh=number_list(study["dh"], "study.dh", 0.0, 1.0),
        dims=dims, axes=axes, design=design, points=_points(study, design, axes, adaptive),
        design_size=study.get("design_size"), seed=study.get("seed", 0) if DESIGNS[design].seeded else None,
        set=MappingProxyType(fixed), surrogate=surrogate,
        filter=parse_filter(table(data, "filter", ""), surrogate.objectives),
        select=parse_select(table(data, "select", ""), surrogate.objectives, len(axes)),
        executor=parse_executor(table(data, "executor", "")),
        report=parse_report(table(data, "report", "")),
        source=source, replicates=replicates, replicated_points=replicated,
        validate=parse_validate(table(data, "validate", "")), adaptive=adaptive,
    )
    expand(parsed)
    return parsed


# --------------------------------------------------------------------------- loading


def _studies_dir() -> Any:
    return importlib.resources.files("mps_opt.studies")


def read_study_file(ref: str | os.PathLike[str]) -> tuple[str, str, Path]:
    """(text, source label, folder that relative paths inside it start from: the file's, or the cwd) of a study
    file given as a path or a shipped name; StudyError if there is none."""
    text_ref = os.fspath(ref)
    path = Path(text_ref)
    if path.is_file():
        return path.read_text(encoding="utf-8"), str(path), path.resolve().parent
    res = _studies_dir().joinpath(f"{text_ref}.toml")
    if res.is_file():
        return res.read_text(encoding="utf-8"), f"mps_opt.studies/{text_ref}.toml", Path.cwd()
    raise StudyError(f"study {text_ref!r} not found")


def parse_study_toml(text: str, source: str) -> dict:
    """A study file's TOML as a dict; StudyError naming the file if it is not valid TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{source}: invalid TOML: {exc}") from None


def study_file_kind(ref: str | os.PathLike[str]) -> str | None:
    """The ``kind`` a study file declares ("cases", "robust"; None for a design study, an unreadable or a
    missing file)."""
    try:
        kind = tomllib.loads(read_study_file(ref)[0]).get("kind")
    except (StudyError, tomllib.TOMLDecodeError):
        return None
    return kind if isinstance(kind, str) else None


def available_studies() -> list[str]:
    """Names of the shipped studies (``studies/*.toml``), sorted."""
    return sorted(p.name[:-5] for p in _studies_dir().iterdir() if p.name.endswith(".toml"))


def _looks_like_path(ref: str) -> bool:
    return ref.endswith(".toml") or os.sep in ref or "/" in ref or Path(ref).is_file()


def load_study(ref: str | os.PathLike[str]) -> Study:
    """Load a study by shipped name (``paper``) or by path to a TOML file; StudyError if unusable."""
    text_ref = os.fspath(ref)
    if _looks_like_path(text_ref):
        path = Path(text_ref)
        if not path.is_file():
            raise StudyError(f"study file {text_ref!r} not found")
        text, source = path.read_text(encoding="utf-8"), str(path)
    else:
        names = available_studies()
        if text_ref not in names:
            raise StudyError(f"unknown study {text_ref!r}{suggest(text_ref, names)} "
                             f"(shipped: {', '.join(names)}; or give a path to a .toml file)")
        text = _studies_dir().joinpath(f"{text_ref}.toml").read_text(encoding="utf-8")
        source = f"mps_opt.studies/{text_ref}.toml"
    return parse_study(parse_study_toml(text, source), source)


# --------------------------------------------------------------------------- designs


def resolution_label(dim: int, dh: float, mixed_dims: bool) -> str:
    """Name of one particle resolution in tables and summary keys, e.g. 'dh=0.025' or '3D dh=0.125'."""
    return f"{dim}D dh={dh:g}" if mixed_dims else f"dh={dh:g}"


def resolution_key(scene) -> str:
    """The scene parameter a study's ``dh`` sets: the particle size over the scene's reference length (``dh``
    for most scenes; a scene may name its own, e.g. the rotating container's ``dD``)."""
    return getattr(scene, "resolution_key", "dh")


def run_config(study: Study, point: Sequence[float] | Mapping[str, float], dh: float,
               dim: int | None, seed: int | None = None) -> dict[str, Any]:
    """Resolved run config (``Config.to_dict()``) of one design point (values in axis order, or by axis
    name); StudyError on a bad override."""
    from mps_opt.config import ConfigError, resolve
    from mps_opt.scenes import SCENES

    values = [point[a.name] for a in study.axes] if isinstance(point, Mapping) else list(point)
    overrides = {k: as_text(v) for k, v in study.set.items()}
    overrides[f"scene.{resolution_key(SCENES.get(study.scene))}"] = repr(dh)
    overrides.update({a.key: repr(float(v)) for a, v in zip(study.axes, values)})
    if dim is not None:
        overrides["scene.dim"] = str(dim)
    if seed is not None:
        overrides["run.seed"] = str(seed)
    try:
        return resolve(study.scene, overrides).to_dict()
    except ConfigError as exc:
        raise StudyError(f"study {study.name!r}: {exc}") from None


def expand(study: Study) -> list[dict[str, Any]]:
    """Designs ``{"run_config", "labels": {<axis name>: value, ..., dh, dim}}``: dims x dh x points, in that
    order."""
    designs = []
    for dim in study.dims or (None,):
        for dh in study.dh:
            for i, point in enumerate(study.points):
                for seed in study.seeds(i):
                    cfg = run_config(study, point, dh, dim, seed)
                    labels = {**dict(zip(study.inputs, point)), "dh": dh, "dim": int(cfg["scene"]["dim"])}
                    if seed is not None:
                        labels["replicate"] = seed
                    designs.append({"run_config": cfg, "labels": labels})
    return designs


# --------------------------------------------------------------------------- writing


def _spelled(axis: Axis) -> str:
    """How the study file names an axis: beta / gamma for their aliases, else the run-config key."""
    return axis.name if ALIASES.get(axis.name) == axis.key else axis.key


def study_to_dict(study: Study) -> dict[str, Any]:
    """The study as a TOML-ready dict (schema 1) that ``parse_study`` reads back to an equal Study."""
    body: dict[str, Any] = {"name": study.name, "description": study.description,
                            "scene": study.scene, "dh": list(study.dh), "design": study.design}
    if study.dims is not None:
        body["dim"] = list(study.dims)
    takes = DESIGNS[study.design].takes
    if takes == "levels":
        body["levels"] = {_spelled(a): list(a.levels) for a in study.axes}
    elif takes == "ranges":
        body["ranges"] = {_spelled(a): [a.lo, a.hi] for a in study.axes}
        if study.adaptive is not None:
            body["seed"], body["adaptive"] = study.seed, study.adaptive.to_dict()
        else:
            body["design_size"], body["seed"] = study.design_size, study.seed
    else:
        body["inputs"] = [_spelled(a) for a in study.axes]
        body["points"] = [list(p) for p in study.points]
    if any(a.log for a in study.axes):
        body["log"] = {_spelled(a): True for a in study.axes if a.log}
    if any(a.domain_given for a in study.axes):
        body["domain"] = {_spelled(a): list(a.domain) for a in study.axes if a.domain_given}
    body["set"] = dict(study.set)
    if study.replicates > 1:
        body["replicates"] = study.replicates
        if study.replicated_points is not None:
            body["replicated_points"] = study.replicated_points
    objectives = {}
    for name, o in study.surrogate.objectives.items():
        entry: dict[str, Any] = {"log": o.log}
        if o.clip is not None:
            entry["clip"] = o.clip
        if o.diverged_value is not None:
            entry["diverged_value"] = o.diverged_value
        objectives[name] = entry
    s, e = study.surrogate, study.executor
    executor: dict[str, Any] = {"kind": e.kind, "workers": "auto" if e.workers is None else e.workers}
    if e.scheduler is not None:
        executor["scheduler"] = e.scheduler
    return {
        "schema": SCHEMA, "study": body,
        "surrogate": {"fit": s.fit, "diverged_policy": s.diverged_policy, "restarts": s.restarts,
                      "objectives": objectives},
        "filter": dict(study.filter),
        "select": {"score": study.select.score, "rule": study.select.rule, "grid": study.select.grid,
                   "pareto": dict(study.select.pareto)},
        "executor": executor,
        "report": {"figure_runs": study.report.figure_runs},
        "validate": {"points": study.validate.points, "seed": study.validate.seed},
    }
