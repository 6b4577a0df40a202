"""A study's compute cost is the sum of its runs' own times, whatever invocation wrote the report."""

import json

from mps_opt.runs.compute_cost import compute_cost, directory_compute_cost
from mps_opt.runs.store import RunStore


def _record(wall, cpu_rate, simulated, version="v1"):
    return {"status": "ok", "solver_version": version,
            "timings": {"wall_s": wall, "cpu_time_s": cpu_rate * simulated, "simulated_s": simulated}}


def test_sums_wall_and_cpu_seconds():
    cost = compute_cost([_record(2.0, 3.0, 1.5), _record(4.0, 1.0, 2.0)])
    assert cost == {"runs": 2, "run_s": 6.0, "cpu_s": 3.0 * 1.5 + 1.0 * 2.0}


def test_missing_or_bad_timings_count_the_run_but_no_seconds():
    cost = compute_cost([{"status": "failed"}, {"timings": {"wall_s": None}},
                         {"timings": {"wall_s": float("nan"), "simulated_s": "x"}}, _record(1.0, 2.0, 0.5)])
    assert cost == {"runs": 4, "run_s": 1.0, "cpu_s": 1.0}


def test_a_record_without_cpu_time_counts_its_loop_wall_time():
    assert compute_cost([{"timings": {"wall_s": 3.0, "run_s": 2.5}}]) == {"runs": 1, "run_s": 3.0, "cpu_s": 2.5}


def test_directory_cost_reads_every_record_extra_files_and_filters_the_solver(tmp_path):
    store = RunStore(tmp_path / "study")
    store.write("a" * 16, _record(1.0, 1.0, 1.0))
    store.write("b" * 16, _record(2.0, 1.0, 1.0, version="old"))
    (store.records_dir / ("c" * 16 + ".json")).write_text("{not json")   # damaged: costs nothing here
    fig = tmp_path / "figure" / "record.json"
    fig.parent.mkdir()
    fig.write_text(json.dumps(_record(5.0, 2.0, 1.0)))
    assert directory_compute_cost(store, [fig, tmp_path / "absent.json"]) == {"runs": 3, "run_s": 8.0,
                                                                             "cpu_s": 4.0}
    assert directory_compute_cost(store, [fig], solver_version="v1") == {"runs": 2, "run_s": 6.0, "cpu_s": 3.0}
