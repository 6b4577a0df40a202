"""The study's results table: one row per design (labels: the study's inputs, dh, dim; key, status,
metrics, timings.*), numeric columns as floats (a record's null metric -> NaN), nested timings flattened so
the table is parquet-safe."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mps_opt.runs.store import RunStore

__all__ = ["RESULTS_NAME", "gather_results", "read_results", "add_wall_time"]

RESULTS_NAME = "results.parquet"
TEXT_COLUMNS = ("key", "status", "reason")


def _flatten_dicts(df: pd.DataFrame) -> pd.DataFrame:
    """Expand columns holding dicts (e.g. timings.stages_s) into ``<column>.<name>`` columns."""
    for col in list(df.columns):
        values = df[col]
        if not values.map(lambda v: isinstance(v, Mapping)).any():
            continue
        expanded = pd.DataFrame(
            [dict(v) if isinstance(v, Mapping) else {} for v in values], index=df.index
        ).add_prefix(f"{col}.")
        df = pd.concat([df.drop(columns=col), expanded], axis=1)
    return df


def _numeric(df: pd.DataFrame) -> pd.DataFrame:
    """Text columns as str or None, ``dim`` as int, every other column as float64 (None -> NaN)."""
    out = {}
    for col in df.columns:
        if col in TEXT_COLUMNS:
            out[col] = df[col].astype(object).where(df[col].notna(), None)
        elif col == "dim":
            out[col] = df[col].astype(int)
        else:
            out[col] = pd.to_numeric(df[col], errors="coerce").astype(float)
    return pd.DataFrame(out, index=df.index)


def add_wall_time(df: pd.DataFrame, store: RunStore) -> pd.DataFrame:
    """Add ``sweep_wall_s``: the worker's wall time per run (from the record's sweep block), s."""
    wall = []
    for key in df["key"]:
        try:
            record = store.read(key) or {}
        except ValueError:
            record = {}
        wall.append((record.get("sweep") or {}).get("wall_s", np.nan))
    return df.assign(sweep_wall_s=np.asarray(wall, dtype=float))


def gather_results(designs: Sequence[Mapping[str, Any]], store: RunStore,
                   solver_version: str) -> pd.DataFrame:
    """One parquet-safe row per design, in design order (missing records get status 'missing')."""
    df = store.gather(designs, solver_version=solver_version)
    df = _numeric(_flatten_dicts(df))
    return add_wall_time(df, store)


def read_results(run_dir: str | Path) -> pd.DataFrame:
    """The results table of a finished study directory."""
    return pd.read_parquet(Path(run_dir) / RESULTS_NAME)
