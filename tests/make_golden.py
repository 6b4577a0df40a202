"""Write the golden record sets and answers under tests/data/ (run once, at commit 5415876, before the
any-axes study plumbing; see tests/golden.py and tests/test_sweep_golden.py).

    python tests/make_golden.py SMOKE_RUN_DIR

* ``golden-smoke``: the records and config.toml of a real ``python -m mps_opt.sweep --study smoke`` run
  (18 runs, kernel mps-kernel-3), copied from SMOKE_RUN_DIR;
* ``golden-paper-fake``: the paper study's design (11 x 11 (beta, gamma) x d/h 0.025, 0.015, 242 runs) with
  the records of ``fake_runs.fake_still_water`` (no simulation), ``sweep.run_config`` dropped from each
  record to keep the set small (the analysis does not read it);

then ``golden.json`` of each: ``golden.answer`` of ``analyse`` on the table rebuilt from the records.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fake_runs import fake_still_water  # noqa: E402
from golden import DATA, answer, load_table  # noqa: E402


def _answer(run_dir: Path) -> None:
    from mps_opt.analysis.study_analysis import analyse
    from mps_opt.study.definition import load_study

    study = load_study(run_dir / "config.toml")
    result = answer(analyse(load_table(run_dir, study), study))
    (run_dir / "golden.json").write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")


def smoke(src: Path) -> Path:
    dst = DATA / "golden-smoke"
    shutil.rmtree(dst, ignore_errors=True)
    (dst / "records").mkdir(parents=True)
    for p in (src / "records").glob("*.json"):
        shutil.copy2(p, dst / "records" / p.name)
    shutil.copy2(src / "config.toml", dst / "config.toml")
    return dst


def paper_fake() -> Path:
    from mps_opt import SOLVER_VERSION
    from mps_opt.runs.driver import run_designs
    from mps_opt.runs.executors import SerialExecutor
    from mps_opt.sweep.pipeline import write_config
    from mps_opt.runs.store import RunStore
    from mps_opt.study.definition import expand, load_study

    dst = DATA / "golden-paper-fake"
    shutil.rmtree(dst, ignore_errors=True)
    study = load_study("paper")
    with tempfile.TemporaryDirectory() as tmp:
        store = RunStore(Path(tmp))
        run_designs(expand(study), store, fake_still_water, SerialExecutor(), solver_version=SOLVER_VERSION,
                    progress=False)
        (dst / "records").mkdir(parents=True)
        for p in (Path(tmp) / "records").glob("*.json"):
            record = json.loads(p.read_text())
            sweep = record["sweep"]
            record["sweep"] = {k: sweep[k] for k in ("key", "solver_version", "labels", "wall_s")}
            (dst / "records" / p.name).write_text(json.dumps(record, allow_nan=True) + "\n")
    write_config(study, dst)
    return dst


if __name__ == "__main__":
    for run_dir in (smoke(Path(sys.argv[1])), paper_fake()):
        _answer(run_dir)
        print(run_dir, sum(p.stat().st_size for p in run_dir.rglob("*") if p.is_file()), "bytes")
