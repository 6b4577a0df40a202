"""An adaptive study over its run store: run the current design points (every resolution), read their records
back as observations, ask mps_opt.analysis.adaptive.next_points for the next batch, add it, and repeat until the
design stops. Without a run function the same loop only reads (``report DIR``): it replays the decisions from
the stored records, so it rebuilds the point list the sweep ran, simulating nothing. A batch whose records are
missing (lost runs, a killed sweep) ends the loop there; the next sweep computes them and carries on.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mps_opt import SOLVER_VERSION
from mps_opt.analysis.rows import USABLE
from mps_opt.runs.results import gather_results
from mps_opt.runs.store import RunStore
from mps_opt.analysis.adaptive import Criteria, Observation, Step, next_points
from mps_opt.study.adaptive_settings import initial_count
from mps_opt.study.criteria import parse_thresholds
from mps_opt.study.definition import Study, expand, resolution_label

__all__ = ["AdaptiveRun", "criteria_of", "resolution_labels", "observations", "drive"]

RunBatch = Callable[[list[dict]], Mapping[str, int]]
RUNS_MISSING = "runs missing"


@dataclass(frozen=True)
class AdaptiveRun:
    """The loop's outcome: the study with every point run (``design_size`` = their number), each decision,
    why it stopped and (when it ran) the run counts over the whole study."""

    study: Study
    steps: tuple[Step, ...]
    stop: str
    counts: Mapping[str, int] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The summary's ``adaptive`` entry: settings, stop reason, points and runs used, every decision."""
        s = self.study
        resolutions = resolution_labels(s)
        return {"settings": s.adaptive.to_dict() if s.adaptive else None, "seed": s.seed, "stop": self.stop,
                "points_run": len(s.points), "runs_used": len(s.points) * len(resolutions),
                "resolutions": list(resolutions), "initial_points": [
                    dict(zip(s.inputs, p)) for p in s.points[:initial_count(s.adaptive, len(s.axes))]],
                "steps": [step.to_dict(s.inputs) for step in self.steps]}


def resolution_labels(study: Study) -> tuple[str, ...]:
    """The study's resolution labels (as the analysis names them: mps_opt.analysis.rows), in design order."""
    pairs = [(int(d["labels"]["dim"]), float(d["labels"]["dh"]))
             for d in expand(dataclasses.replace(study, points=study.points[:1]))]
    mixed = len({dim for dim, _ in pairs}) > 1
    return tuple(resolution_label(dim, dh, mixed) for dim, dh in pairs)


def criteria_of(study: Study) -> Criteria:
    """The design's criteria from the study's [filter], [select] and [surrogate] (the analysis' own)."""
    return Criteria(thresholds=parse_thresholds(study.filter), score=study.select.score,
                    objectives=study.surrogate.objectives, resolutions=resolution_labels(study),
                    policy=study.surrogate.diverged_policy, rule=study.select.rule,
                    restarts=study.surrogate.restarts, grid=study.select.grid, seed=int(study.seed or 0))


def observations(study: Study, designs: Sequence[Mapping[str, Any]], store: RunStore,
                 criteria: Criteria) -> list[Observation] | None:
    """One observation per design (in design order) from its record; None if a record is missing."""
    df = gather_results(designs, store, SOLVER_VERSION)
    if not df["status"].isin(USABLE).all():
        return None
    mixed = len({int(d["labels"]["dim"]) for d in designs}) > 1
    out = []
    for design, (_, row) in zip(designs, df.iterrows()):
        labels = design["labels"]
        metrics = {m: float(row[m]) for m in criteria.fitted if m in row.index}
        out.append(Observation(tuple(float(labels[n]) for n in study.inputs),
                               resolution_label(int(labels["dim"]), float(labels["dh"]), mixed),
                               str(row["status"]), metrics))
    return out


def _with_points(study: Study, points: Sequence[tuple[float, ...]]) -> Study:
    return dataclasses.replace(study, points=tuple(points), design_size=len(points))


def _total(counts: list[Mapping[str, int]]) -> dict[str, int]:
    """Counts over the whole study from one run_designs call per round (each over all points so far)."""
    last = dict(counts[-1])
    computed = sum(c.get("runs_computed", 0) for c in counts)
    last["runs_computed"] = computed
    last["corrupt_recomputed"] = sum(c.get("corrupt_recomputed", 0) for c in counts)
    last["runs_reused"] = max(last["runs_total"] - computed - last.get("runs_lost", 0), 0)
    return last


def drive(study: Study, store: RunStore, run: RunBatch | None = None) -> AdaptiveRun:
    """Run (``run`` given) or replay (``run`` None) the adaptive design of ``study`` over ``store``."""
    if study.adaptive is None:
        raise ValueError(f"study {study.name!r}: design {study.design!r} is not adaptive")
    criteria = criteria_of(study)
    points = list(study.points)
    steps: list[Step] = []
    counts: list[Mapping[str, int]] = []
    memo: dict[str, Any] = {}
    while True:
        current = _with_points(study, points)
        designs = expand(current)
        if run is not None:
            counts.append(run(designs))
        observed = observations(current, designs, store, criteria)
        if observed is None:
            stop = f"{RUNS_MISSING}: the records of some of the {len(points)} design points are missing"
            break
        step = next_points(current.axes, study.adaptive, criteria, observed, memo)
        steps.append(step)
        if not step.points:
            stop = step.stop or "stopped"
            break
        points.extend(step.points)
    return AdaptiveRun(current, tuple(steps), stop, _total(counts) if counts else None)
