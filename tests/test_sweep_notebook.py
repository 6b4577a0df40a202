"""notebooks/analysis.ipynb runs headless against the session's quick-study run directory, and against
fake-run studies of one and three inputs (a log axis, an LHS design)."""

from __future__ import annotations

import json
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from mps_opt.study.definition import load_study

from fake_runs import fake_study, run_fake_study

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "analysis.ipynb"


def _execute(out: Path, monkeypatch, tmp_path: Path) -> None:
    """Execute through a Jupyter kernel with its own (inline) backend, as a user's JupyterLab would."""
    monkeypatch.setenv("MPS_OPT_RUN_DIR", str(out))
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=180, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    text = "".join(o.get("text", "") for o in outputs)
    assert "changed" in text and str(out) in text
    assert (out / "notebook" / "refilter.png").is_file() and (out / "notebook" / "score_surface.png").is_file()
    # the figures are in the saved notebook itself, not only in files
    inline = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(inline) >= 3
    # the notebook's re-filter with the study's own thresholds and rule gives the study's optimum
    summary = json.loads((out / "summary.json").read_text())
    axes = load_study(out / "config.toml").axes
    point = ", ".join(f"{a.name}={a.fmt(summary['optimum'][a.name])}" for a in axes)
    study_line = next(line for line in text.splitlines() if "-> optimum" in line)
    assert f"optimum ({point})" in study_line


def test_notebook_executes(study_run, monkeypatch, tmp_path):
    out, _, _ = study_run
    _execute(out, monkeypatch, tmp_path)


@pytest.mark.parametrize("name", ["d1", "d3"])
def test_notebook_executes_on_other_studies(name, monkeypatch, tmp_path):
    study = fake_study(name, tmp_path)
    run_fake_study(study, tmp_path / "run")
    _execute(tmp_path / "run", monkeypatch, tmp_path)
