"""Run directory of one simulation: config.toml, record.json, timeseries.csv, snapshots/*.vtu + run.pvd."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .atomic import write_atomic
from .vtk import write_pvd, write_vtu


def _toml_ready(d):
    """Drop None values (TOML has no null; a missing key means the documented default)."""
    return {k: _toml_ready(v) if isinstance(v, dict) else v for k, v in d.items() if v is not None}


class RunWriter:
    """Writes the resolved config at start, VTU snapshots at run.snapshot_interval, the rest at the end.

    A failed write (disk full, folder removed or made read-only mid-run) never stops or loses the run: the first
    error is kept in `error` and the record's info["output_error"], later snapshots are skipped, finish() still
    tries timeseries.csv and then record.json (last, so a record.json on disk means a complete folder), and the
    CLI prints the record to stdout when `output_error` is set (run.main)."""

    def __init__(self, out_dir, cfg, scene):
        import tomli_w

        self.dir = Path(out_dir)
        self.error: str | None = None
        self.interval = cfg.run.snapshot_interval or scene.end_time / 20.0
        self.next = 0.0
        self.entries: list[tuple[float, str]] = []
        self.ptype = scene.ptype
        self.constant_fields = dict(scene.snapshot_fields or {})
        self.period = np.asarray(getattr(scene, "period", ()) or (), dtype=np.float64)
        if self._try("snapshots", (self.dir / "snapshots").mkdir, parents=True, exist_ok=True):
            self._try("config.toml", write_atomic, self.dir / "config.toml", tomli_w.dumps(_toml_ready(cfg.to_dict())))

    def _failed(self, what: str, exc: OSError) -> None:
        """Keep the first write error as 'what: reason (file)'."""
        if self.error is None:
            where = f" ({exc.filename})" if exc.filename else ""
            self.error = f"{what}: {exc.strerror or exc}{where}"

    def snapshot(self, state) -> None:
        """Write one VTU snapshot (skipped once a write has failed)."""
        self.next = state.t + self.interval
        if self.error is not None:
            return
        name = f"snapshots/step_{state.step:07d}.vtu"
        n_star = state.n_star if state.n_star is not None else state.n_prev
        fields = {"velocity": state.vel, "pressure": state.p, "type": state.ptype.astype(np.int8),
                  "number_density": n_star, "free_surface": state.dirichlet, **self.constant_fields}
        if state.swirl is not None:
            fields["swirl"] = state.swirl  # a 2.5D section's circumferential velocity (m/s)
        if self._try(name, write_vtu, self.dir / name, wrapped(state.pos, self.period), fields):
            self.entries.append((float(state.t), name))

    def maybe_snapshot(self, state) -> None:
        if state.t >= self.next - 1e-12:
            self.snapshot(state)

    def _try(self, name: str, write, *args, **kwargs) -> bool:
        """write(*args, **kwargs); an OSError becomes the writer's error (False) instead of propagating."""
        try:
            write(*args, **kwargs)
        except OSError as exc:
            self._failed(name, exc)
            return False
        return True

    def finish(self, state, result) -> None:
        """Last snapshot, run.pvd, timeseries.csv, then record.json; a failure sets result.info["output_error"]."""
        if not self.entries or self.entries[-1][0] < state.t:
            self.snapshot(state)
        series = result.timeseries
        cols = list(series)
        lines = [",".join(cols)]
        for i in range(len(series["t"])):
            lines.append(",".join(repr(float(series[c][i])) for c in cols))
        self._try("run.pvd", write_pvd, self.dir / "run.pvd", self.entries)
        self._try("timeseries.csv", write_atomic, self.dir / "timeseries.csv", "\n".join(lines) + "\n")
        if self.error is not None:
            result.info["output_error"] = self.error
        record = json.dumps(result.to_record(), indent=2) + "\n"
        self._try("record.json", write_atomic, self.dir / "record.json", record)
        if self.error is not None:
            result.info["output_error"] = self.error


def wrapped(pos: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Positions (m) with the periodic axes (period > 0, m) wrapped into [0, period): how a periodic run is drawn."""
    if period.size == 0 or not (period > 0.0).any():
        return pos
    out = pos.copy()
    for k in np.flatnonzero(period > 0.0):
        out[:, k] = np.mod(out[:, k], period[k])
    return out
