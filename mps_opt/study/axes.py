"""Study inputs ("axes"): which run-config keys a study varies, over which range, on which scale.

An axis is any float field of the scene's run config (``source.relaxation``, ``source.compressibility``,
``kernel.re_laplacian``, ``run.courant``, ...), checked against the config like every ``--set`` key
(mps_opt.config.field_info): an unknown key is refused with the nearest valid one, a range outside the
field's declared bounds is refused by name, and so is a log axis whose range reaches zero. ``beta`` and
``gamma`` are short for ``source.beta`` and ``source.gamma`` (the original study files).

Each axis has a *name* (column of results.parquet, label of a run, keyword of ``predict``): the key's last
part (``relaxation``), or the whole key where that would be ambiguous or clash with a fixed column. Its
*range* is where the study samples and searches (a grid's levels span it); its *domain* is the interval
that the surrogates map to [0, 1]: the field's declared bounds for a linear axis when both are finite (so
(beta, gamma) in (0, 1] fit on their raw values, as they always did), else the range; for a log axis the
range in log10. ``[study.domain]`` sets it explicitly for a linear axis.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mps_opt.space import InputSpace
from mps_opt.study.fields import StudyError, as_text, boolean, number, number_list, suggest, table

__all__ = ["ALIASES", "MAX_INPUTS", "RESERVED", "Axis", "parse_axes", "input_space", "format_value",
           "round_value", "axis_to_dict"]

ALIASES: Mapping[str, str] = {"beta": "source.beta", "gamma": "source.gamma"}
"""Short axis names of the (beta, gamma) study files and the keys they stand for."""
MAX_INPUTS = 4
RESERVED = frozenset({
    "dh", "dim", "key", "status", "reason", "resolution", "passes", "feasible", "p_feasible", "margin_grid",
    "rule", "policy", "metrics", "figure_run", "p_feasible_by_resolution", "sweep_wall_s", "point",
    "max_velocity", "gradient_error_pct", "compression_ratio", "pressure_std_pct", "pressure_scatter_pct",
    "probe_mean_error_pct", "final_compression_ratio", "window_start_s", "samples", "lost_particles",
    "lost_fraction", "spilled_particles", "spilled_fraction"})
"""Names an axis may not take (results columns, optimum fields, still-water record metrics): such an axis is
named by its whole key."""
DOMAIN_WARN_FRACTION = 0.1
"""The analysis warns when an axis' range is less than this fraction of its domain (unit interval)."""


@dataclass(frozen=True)
class Axis:
    """One study input: run-config key, name, range [lo, hi] (input units), log scale, grid levels (grid
    designs), the domain mapped to [0, 1] by the surrogates, and the scene's default value (None if outside
    the range): the defaults of all axes are the study's standard point."""

    key: str
    name: str
    lo: float
    hi: float
    log: bool = False
    levels: tuple[float, ...] | None = None
    domain: tuple[float, float] = (0.0, 1.0)
    domain_given: bool = False
    default: float | None = None
    unit: str = ""

    @property
    def span_fraction(self) -> float:
        """Share of the domain the range covers, in the surrogate's (log or linear) coordinate."""
        if self.log:
            return 1.0
        return (self.hi - self.lo) / (self.domain[1] - self.domain[0])

    def range_values(self, n: int) -> np.ndarray:
        """``n`` values evenly spaced over the range (log-spaced for a log axis), ends exact."""
        if self.log:
            values = 10.0 ** np.linspace(math.log10(self.lo), math.log10(self.hi), n)
            values[0], values[-1] = self.lo, self.hi
            return values
        return np.linspace(self.lo, self.hi, n)

    def from_range_unit(self, u: np.ndarray) -> np.ndarray:
        """Unit-interval coordinates (e.g. of a Latin hypercube) to values over the range."""
        u = np.asarray(u, dtype=float)
        if self.log:
            a, b = math.log10(self.lo), math.log10(self.hi)
            return np.clip(10.0 ** (a + u * (b - a)), self.lo, self.hi)
        return np.clip(self.lo + u * (self.hi - self.lo), self.lo, self.hi)

    def fmt(self, value: float) -> str:
        """The value as the report and CLI print it: 3 decimals on a unit-wide domain, 3 significant digits
        on a log axis."""
        return format_value(value, self.log, self.domain)

    def round(self, value: float) -> float:
        """The value to the precision figure re-runs use (format precision + 0), kept inside the range."""
        return min(max(round_value(value, self.log, self.domain), self.lo), self.hi)

    def describe(self) -> str:
        """e.g. 'compressibility = source.compressibility in [1e-11, 1e-08] 1/Pa, log'."""
        unit = f" {self.unit}" if self.unit else ""
        scale = ", log" if self.log else f", domain [{self.domain[0]:g}, {self.domain[1]:g}]"
        return f"{self.name} = {self.key} in [{self.lo:g}, {self.hi:g}]{unit}{scale}"


def _decimals(domain: tuple[float, float]) -> int:
    span = domain[1] - domain[0]
    return max(0, 3 - math.floor(math.log10(span))) if span > 0 else 3


def format_value(value: float, log: bool, domain: tuple[float, float]) -> str:
    """Print precision of an axis value: '.3g' on a log axis, else 3 decimals per unit of domain width."""
    if log:
        return f"{value:.3g}"
    return f"{value:.{_decimals(domain)}f}"


def round_value(value: float, log: bool, domain: tuple[float, float]) -> float:
    """``value`` rounded to 4 significant digits (log axis) or to ``format_value``'s decimals."""
    if log:
        return float(f"{value:.4g}")
    return round(float(value), _decimals(domain))


# --------------------------------------------------------------------------- parsing


def _canonical(spelled: str, where: str, valid_keys: Sequence[str]) -> str:
    """The run-config key of an axis as written: an alias, or ``section.key``."""
    if spelled in ALIASES:
        return ALIASES[spelled]
    if "." in spelled:
        return spelled
    ending = [k for k in valid_keys if k.endswith(f".{spelled}")]
    hint = f"; did you mean '{ending[0]}'?" if len(ending) == 1 else suggest(spelled, list(ALIASES))
    raise StudyError(f"{where}.{spelled}: an axis is a run-config key section.key (or beta / gamma){hint}")


def _values(study: Mapping[str, Any], takes: str) -> tuple[dict[str, tuple[float, ...]], str]:
    """Spelled axis -> values (levels, [lo, hi], or the points' columns) and the table they come from."""
    if takes == "levels":
        raw = table(study, "levels", "study")
        return {k: number_list(v, f"study.levels.{k}") for k, v in raw.items()}, "levels"
    if takes == "ranges":
        raw = table(study, "ranges", "study")
        out = {}
        for k, v in raw.items():
            pair = number_list(v, f"study.ranges.{k}")
            if len(pair) != 2 or pair[0] >= pair[1]:
                raise StudyError(f"study.ranges.{k} = {list(v)}: expected [lo, hi] with lo < hi")
            out[k] = pair
        return out, "ranges"
    names = study.get("inputs", list(ALIASES))
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise StudyError(f"study.inputs = {names!r}: expected a list of axis keys (the columns of study.points)")
    raw_points = study.get("points")
    if not isinstance(raw_points, list) or not raw_points:
        raise StudyError(f"study.points: expected a non-empty list of [{', '.join(names)}] points")
    columns: list[list[float]] = [[] for _ in names]
    for i, point in enumerate(raw_points):
        if not isinstance(point, list) or len(point) != len(names):
            raise StudyError(f"study.points[{i}] = {point!r}: expected [{', '.join(names)}]")
        for j, v in enumerate(point):
            columns[j].append(number(v, f"study.points[{i}][{j}]"))
    return {n: tuple(c) for n, c in zip(names, columns)}, "points"


def _name(key: str, taken: Sequence[str]) -> str:
    short = key.rpartition(".")[2]
    clash = short in RESERVED or sum(k.rpartition(".")[2] == short for k in taken) > 1
    return key if clash else short


def parse_axes(study: Mapping[str, Any], takes: str, scene: str, fixed: Mapping[str, Any],
               needs_range: bool = True) -> tuple[Axis, ...]:
    """Validated axes of a ``[study]`` table: values from ``[study.levels]`` / ``[study.ranges]`` / points
    (``takes``), log flags from ``[study.log]``, domains from ``[study.domain]``; every key checked against
    ``scene`` with the fixed overrides ``fixed``. ``needs_range``: each axis must span lo < hi."""
    from mps_opt.config import ConfigError, all_keys, field_info
    from mps_opt.scenes import SCENES

    values, where_t = _values(study, takes)
    where = f"study.{where_t}" if takes != "points" else "study.inputs"
    if not 1 <= len(values) <= MAX_INPUTS:
        raise StudyError(f"{where}: {len(values)} axes; a study varies 1 to {MAX_INPUTS} inputs")
    valid = all_keys(SCENES[scene].Params) if scene in SCENES else []
    keys = {spelled: _canonical(spelled, where, valid) for spelled in values}
    seen: dict[str, str] = {}
    for spelled, key in keys.items():
        if key in seen:
            raise StudyError(f"{where}: {seen[key]!r} and {spelled!r} are the same axis {key}")
        if key in ("scene.dh", "scene.dim", "scene.name", "source.name"):
            raise StudyError(f"{where}.{spelled}: {key} cannot be a study axis (dh and dim are the study's "
                             "resolutions: [study] dh, dim)")
        seen[key] = spelled
    flags = _flags(study, "log", keys)
    domains = _flags(study, "domain", keys)
    overrides = {k: as_text(v) for k, v in fixed.items()}
    axes = []
    for spelled, key in keys.items():
        w = f"{where}.{spelled}"
        try:
            info = field_info(scene, key, overrides)
        except ConfigError as exc:
            raise StudyError(f"{w}: {exc}") from None
        if not info.is_float:
            raise StudyError(f"{w}: {key} is a {info.type} parameter; a study axis must be a float parameter")
        vals = values[spelled]
        for v in vals:
            why = info.spec.check(v)
            if why is not None:
                raise StudyError(f"{w} = {list(vals)}: {v:g} is {why}; {key} is allowed {info.spec.describe()}")
        lo, hi = min(vals), max(vals)
        if needs_range and not lo < hi:
            raise StudyError(f"{w} = {list(vals)}: an axis needs at least two distinct values (a fixed value "
                             "belongs in [study.set])")
        log = boolean(flags.get(key, False), f"study.log.{seen[key]}")
        if log and lo <= 0:
            raise StudyError(f"study.log.{seen[key]}: a log axis needs values > 0, got the range [{lo:g}, {hi:g}]")
        domain, given = _domain(key, seen[key], domains.get(key), log, info, lo, hi)
        default = info.value if isinstance(info.value, (int, float)) and lo <= info.value <= hi else None
        axes.append(Axis(key=key, name="", lo=lo, hi=hi, log=log,
                         levels=vals if takes == "levels" else None, domain=domain, domain_given=given,
                         default=None if default is None else float(default), unit=info.spec.unit))
    taken = [a.key for a in axes]
    return tuple(dataclasses.replace(a, name=_name(a.key, taken)) for a in axes)


def _flags(study: Mapping[str, Any], name: str, keys: Mapping[str, str]) -> dict[str, Any]:
    """``[study.<name>]`` keyed by canonical axis key; a key that is not an axis is refused."""
    raw = table(study, name, "study")
    by_key = {v: k for k, v in keys.items()}
    out = {}
    for spelled, value in raw.items():
        key = ALIASES.get(spelled, spelled)
        if key not in by_key:
            raise StudyError(f"study.{name}.{spelled}: not a study axis{suggest(spelled, list(keys))}")
        out[key] = value
    return out


def _domain(key: str, spelled: str, raw: Any, log: bool, info: Any, lo: float,
            hi: float) -> tuple[tuple[float, float], bool]:
    """The interval the surrogates map to [0, 1], and whether the study file gave it."""
    if raw is not None:
        where = f"study.domain.{spelled}"
        if log:
            raise StudyError(f"{where}: a log axis maps its range to [0, 1]; drop the domain or the log flag")
        pair = number_list(raw, where)
        if len(pair) != 2 or not (pair[0] <= lo and hi <= pair[1] and pair[0] < pair[1]):
            raise StudyError(f"{where} = {list(raw)}: expected [lo, hi] containing the range [{lo:g}, {hi:g}]")
        return (pair[0], pair[1]), True
    spec = info.spec
    if not log and spec.lo is not None and spec.hi is not None and math.isfinite(spec.lo) \
            and math.isfinite(spec.hi) and spec.lo < spec.hi:
        return (float(spec.lo), float(spec.hi)), False
    return (lo, hi), False


def input_space(axes: Sequence[Axis]) -> InputSpace:
    """The surrogates' input space of the axes: names, domains, log flags."""
    return InputSpace(tuple(a.name for a in axes), tuple(float(a.domain[0]) for a in axes),
                      tuple(float(a.domain[1]) for a in axes), tuple(a.log for a in axes))


def axis_to_dict(axis: Axis) -> dict[str, Any]:
    """JSON-ready description of an axis (summary.json, surrogates.pkl)."""
    return {"name": axis.name, "key": axis.key, "range": [axis.lo, axis.hi], "log": axis.log,
            "domain": list(axis.domain), "default": axis.default, "unit": axis.unit,
            "levels": None if axis.levels is None else list(axis.levels)}
