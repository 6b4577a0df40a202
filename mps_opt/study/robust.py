"""Robust-calibration studies (``kind = "robust"``): one parameter set that meets every scene's constraints.

A robust study names two or more member studies (design studies, any design; adaptive is the shipped default)
over the same inputs and ranges, e.g. still water at two resolutions, the rotating container and the dam break.
Each member runs as the study it is, with its own surfaces, thresholds and resolutions (optionally with its
[filter] replaced here); the robust answer is the set of points feasible for every member at every one of its
resolutions, and in it the lowest score of one named member (docs/robust.md)::

    schema = 1
    kind = "robust"
    [study]
    name = "robust"
    description = "..."
    [[members]]
    label = "still_water"             # a name for the report (letters, digits, _ and -)
    study = "paper-adaptive"          # shipped study name, or a path (relative to this file)
    filter = { gradient_error_pct = "< 0.1" }   # optional: replaces the member's [filter]
    [[members]]
    ...
    [select]
    score = "still_water"             # the member whose [select] score the robust optimum minimises
    grid = 101                        # evaluation grid per axis over the common ranges
"""
from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mps_opt.study.criteria import parse_thresholds
from mps_opt.study.definition import (Study, StudyError, load_study, parse_study_toml, read_study_file,
                                      study_file_kind)

__all__ = ["Member", "RobustStudy", "is_robust", "load_robust", "parse_robust", "robust_to_dict"]

KIND = "robust"
_TOP = ("schema", "kind", "study", "members", "select")
_MEMBER = ("label", "study", "filter")
_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,39}$")


@dataclass(frozen=True)
class Member:
    """One scene of a robust study: its label, the study (its [filter] replaced if the robust file says so)
    and the reference it was loaded from."""

    label: str
    study: Study
    ref: str


@dataclass(frozen=True)
class RobustStudy:
    name: str
    description: str
    members: tuple[Member, ...]
    score: str
    """Label of the member whose select.score the robust optimum minimises."""
    grid: int
    source: str = dataclasses.field(default="", compare=False)

    @property
    def inputs(self) -> tuple[str, ...]:
        return self.members[0].study.inputs

    @property
    def axes(self):
        return self.members[0].study.axes

    def member(self, label: str) -> Member:
        return next(m for m in self.members if m.label == label)


def is_robust(ref: str | os.PathLike[str]) -> bool:
    """True when the study file (shipped name or path) declares kind = "robust"."""
    return study_file_kind(ref) == KIND


def load_robust(ref: str | os.PathLike[str]) -> RobustStudy:
    text, source, base = read_study_file(ref)
    return parse_robust(parse_study_toml(text, source), source, base)


def _member_study(ref: str, base: Path, where: str) -> Study:
    """A member's study: a path (relative to the robust file's folder) or a shipped name."""
    path = Path(ref)
    if not path.is_absolute() and (base / path).is_file():
        path = base / path
    try:
        return load_study(str(path) if path.is_file() else ref)
    except StudyError as exc:
        raise StudyError(f"{where}.study = {ref!r}: {exc}") from None


def parse_robust(data: Mapping[str, Any], source: str = "<dict>", base: Path | None = None) -> RobustStudy:
    """Validate a robust study (module docstring); StudyError naming the field and what is allowed."""
    base = base or Path.cwd()
    unknown = sorted(set(data) - set(_TOP))
    if unknown:
        raise StudyError(f"{source}: unknown top-level key(s) {', '.join(unknown)}; allowed {', '.join(_TOP)}")
    if data.get("kind") != KIND:
        raise StudyError(f"{source}: kind = {data.get('kind')!r}; a robust study needs kind = {KIND!r}")
    study = data.get("study") or {}
    name = study.get("name")
    if not isinstance(name, str) or not name:
        raise StudyError(f"{source}: study.name must be a non-empty string")
    raw_members = data.get("members") or []
    if not isinstance(raw_members, list) or len(raw_members) < 2:
        raise StudyError(f"{source}: members: a robust study needs at least 2 [[members]]; got "
                         f"{len(raw_members) if isinstance(raw_members, list) else 0}")
    members: list[Member] = []
    for i, m in enumerate(raw_members):
        where = f"members[{i}]"
        bad = sorted(set(m) - set(_MEMBER))
        if bad:
            raise StudyError(f"{source}: {where}: unknown key(s) {', '.join(bad)}; allowed {', '.join(_MEMBER)}")
        label = m.get("label")
        if not isinstance(label, str) or not _LABEL.match(label):
            raise StudyError(f"{source}: {where}.label = {label!r}: expected a name of 1-40 letters, digits, _ or -, "
                             "starting with a letter")
        if label in {x.label for x in members}:
            raise StudyError(f"{source}: {where}.label = {label!r}: used by another member; labels must differ")
        ref = m.get("study")
        if not isinstance(ref, str) or not ref:
            raise StudyError(f"{source}: {where}.study: expected a shipped study name or a path to a .toml")
        s = _member_study(ref, base, f"{source}: {where}")
        if "filter" in m:
            if not isinstance(m["filter"], Mapping) or not m["filter"]:
                raise StudyError(f"{source}: {where}.filter: expected a table objective = \"< value\"")
            try:
                parse_thresholds(m["filter"])
            except ValueError as exc:
                raise StudyError(f"{source}: {where}.filter: {exc}") from None
            missing = sorted(set(m["filter"]) - set(s.surrogate.objectives))
            if missing:
                raise StudyError(f"{source}: {where}.filter: {', '.join(missing)} not among the member's surface "
                                 f"objectives ({', '.join(s.surrogate.objectives)})")
            s = dataclasses.replace(s, filter=dict(m["filter"]))
        if not s.fits_surfaces:
            raise StudyError(f"{source}: {where}.study = {ref!r}: design {s.design!r} fits no response surfaces; "
                             "allowed a grid, lhs, sobol or adaptive design")
        if not s.filter:
            raise StudyError(f"{source}: {where}.study = {ref!r} has no [filter] thresholds: a member must constrain "
                             "something (give members.filter)")
        members.append(Member(label=label, study=s, ref=ref))
    first = members[0].study
    for i, m in enumerate(members[1:], start=1):
        _check_same_inputs(first, m.study, f"{source}: members[{i}] ({m.label})", members[0].label)
    select = data.get("select") or {}
    bad = sorted(set(select) - {"score", "grid"})
    if bad:
        raise StudyError(f"{source}: select: unknown key(s) {', '.join(bad)}; allowed score, grid")
    score = select.get("score", members[0].label)
    labels = [m.label for m in members]
    if score not in labels:
        raise StudyError(f"{source}: select.score = {score!r}: expected one of the members' labels "
                         f"({', '.join(labels)})")
    if not next(m for m in members if m.label == score).study.select.score:
        raise StudyError(f"{source}: select.score = {score!r}: that member's study has no [select] score")
    grid = select.get("grid", first.select.grid)
    if not isinstance(grid, int) or isinstance(grid, bool) or not 11 <= grid <= 401:
        raise StudyError(f"{source}: select.grid = {grid!r}: expected a whole number in 11..401")
    return RobustStudy(name=name, description=str(study.get("description", "")), members=tuple(members),
                       score=score, grid=grid, source=source)


def _check_same_inputs(a: Study, b: Study, where: str, first: str) -> None:
    """The members' inputs must be the same axes over the same ranges (one parameter set for all)."""
    if a.inputs != b.inputs:
        raise StudyError(f"{where}: inputs {', '.join(b.inputs)} differ from {first}'s ({', '.join(a.inputs)}); "
                         "every member must vary the same inputs")
    for x, y in zip(a.axes, b.axes):
        if x.key != y.key or x.log != y.log or abs(x.lo - y.lo) > 1e-12 * max(1.0, abs(x.lo)) \
                or abs(x.hi - y.hi) > 1e-12 * max(1.0, abs(x.hi)):
            raise StudyError(f"{where}: input {y.name} = {y.key} over [{y.lo:g}, {y.hi:g}]{' (log)' if y.log else ''} "
                             f"differs from {first}'s {x.key} over [{x.lo:g}, {x.hi:g}]{' (log)' if x.log else ''}; "
                             "every member must span the same ranges")


def robust_to_dict(r: RobustStudy, member_refs: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The robust study as TOML-ready data; ``member_refs`` replaces each member's study reference (e.g. by
    its run directory's config.toml, so ``report DIR`` reads the resolved members)."""
    refs = member_refs or {}
    return {"schema": 1, "kind": KIND, "study": {"name": r.name, "description": r.description},
            "members": [{"label": m.label, "study": refs.get(m.label, m.ref), "filter": dict(m.study.filter)}
                        for m in r.members],
            "select": {"score": r.score, "grid": r.grid}}
