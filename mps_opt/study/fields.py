"""Checked reads of study-file values: each helper returns the value in its Python type or raises StudyError
naming the key (``where``) and what is allowed; unknown keys are refused with the nearest valid one."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from mps_opt.kernel.params import nearest

__all__ = ["StudyError", "suggest", "check_keys", "table", "number", "number_list", "boolean", "integer",
           "string", "flatten", "as_text"]


class StudyError(ValueError):
    """A study file (or an override of it) that cannot be used; the message names the key."""


def suggest(key: str, allowed: Iterable[str]) -> str:
    """'; did you mean X?' for the nearest allowed name, else the list of allowed names."""
    allowed = list(allowed)
    near = nearest(key, allowed)
    return f"; did you mean '{near}'?" if near else f"; allowed: {', '.join(sorted(allowed))}"


def check_keys(table_: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    """StudyError for the first key of ``table_`` not in ``allowed``."""
    for key in table_:
        if key not in allowed:
            raise StudyError(f"{where}.{key}: unknown key{suggest(key, allowed)}")


def table(parent: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
    """``parent[key]`` as a table ({} if absent)."""
    value = parent.get(key, {})
    if not isinstance(value, Mapping):
        raise StudyError(f"{where}.{key}: expected a table, got {type(value).__name__}")
    return value


def number(value: Any, where: str, lo: float | None = None, hi: float | None = None) -> float:
    """A finite number in (lo, hi] (either bound None = open)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StudyError(f"{where} = {value!r}: expected a finite number")
    value = float(value)
    if (lo is not None and value <= lo) or (hi is not None and value > hi):
        raise StudyError(f"{where} = {value!r}: allowed in ({lo}, {hi}]")
    return value


def number_list(value: Any, where: str, lo: float | None = None, hi: float | None = None) -> tuple[float, ...]:
    """A non-empty list of distinct numbers in (lo, hi]."""
    if not isinstance(value, list) or not value:
        raise StudyError(f"{where}: expected a non-empty list of numbers, got {value!r}")
    out = tuple(number(v, f"{where}[{i}]", lo, hi) for i, v in enumerate(value))
    if len(set(out)) != len(out):
        raise StudyError(f"{where}: repeated values in {list(out)}")
    return out


def boolean(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise StudyError(f"{where} = {value!r}: expected true or false")
    return value


def integer(value: Any, where: str, lo: int, hi: int | None = None) -> int:
    """A whole number in [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int) or value < lo or (hi is not None and value > hi):
        allowed = f">= {lo}" if hi is None else f"in {lo}..{hi}"
        raise StudyError(f"{where} = {value!r}: expected a whole number {allowed}")
    return value


def string(value: Any, where: str, choices: Sequence[str] | None = None) -> str:
    """A string (one of ``choices`` if given)."""
    if not isinstance(value, str):
        raise StudyError(f"{where} = {value!r}: expected a string")
    if choices is not None and value not in choices:
        raise StudyError(f"{where} = {value!r}: allowed one of {', '.join(choices)}"
                         f"{suggest(value, choices) if nearest(value, choices) else ''}")
    return value


def flatten(table_: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"scene": {"dim": 2}} and {"scene.dim": 2} both become {"scene.dim": 2}."""
    out: dict[str, Any] = {}
    for key, value in table_.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def as_text(value: Any) -> Any:
    """Config override as text, so resolve() converts it by the field's type (1 -> 1.0 for floats)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    return value
