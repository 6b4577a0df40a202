"""The study answers of recorded data are unchanged: the stored records of tests/data/ (a real smoke study
and the paper study's 242-run design with fake still-water records), re-analysed by the current code, give
the golden answers made at commit 5415876 (optimum, P(feasible), feasible areas and nodes, surface means /
stds / Q2 / length-scales at fixed points, classifiers, Pareto runs, standard point, summary) to golden.RTOL
(1e-4: the surfaces' hyperparameters are an optimiser's answer, defined to ~1e-5 across library versions)."""

from __future__ import annotations

import json

import pytest

from golden import DATA, answer, compare, load_table
from mps_opt.analysis.study_analysis import analyse
from mps_opt.study.definition import load_study


@pytest.mark.parametrize("name", ["golden-smoke", "golden-paper-fake"])
def test_recorded_study_answer_is_unchanged(name):
    run_dir = DATA / name
    study = load_study(run_dir / "config.toml")
    got = answer(analyse(load_table(run_dir, study), study))
    expected = json.loads((run_dir / "golden.json").read_text())
    diffs = compare(expected, got)
    assert not diffs, "\n".join(diffs[:20])


@pytest.mark.parametrize("name,shipped", [("golden-smoke", "smoke"), ("golden-paper-fake", "paper")])
def test_shipped_study_is_the_recorded_one(name, shipped):
    """The shipped study file still parses to the study the golden answer was made with ([validate], the
    held-out points added later, is run and analysed apart from the design, and the description is prose: neither
    enters the answer)."""
    import dataclasses

    recorded = load_study(DATA / name / "config.toml")
    shipped_study = dataclasses.replace(load_study(shipped), validate=recorded.validate,
                                        description=recorded.description)
    assert shipped_study == recorded
