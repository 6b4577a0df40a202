"""Named methods (mps_opt.methods): the baselines carry the parameters their sources publish, a method's values
sit between scene defaults and explicit keys, the record says which method ran, and the projection gain is
exactly a relaxation 1/g0 of a density source."""
import pytest

from mps_opt.config import ConfigError, from_dict, resolve
from mps_opt.kernel.source_terms import SOURCE_TERMS
from mps_opt.kernel.weights import lattice_constants
from mps_opt.methods import METHODS
from mps_opt.run import kernel_setup, simulate


def test_public_baseline_is_the_textbook_codes_setting():
    """Koshizuka et al. (2018) mps.c and MPS-Basic's hydrostatic case: relaxation 0.2, compressibility
    0.45e-9 1/Pa, and (they have no such thing) no projection gain."""
    cfg = resolve("still_water", {"method.name": "standard_public"})
    assert cfg.source_name == "standard"
    assert (cfg.source.relaxation, cfg.source.compressibility) == (0.2, 0.45e-9)
    assert cfg.kernel.consistent_ppe is False
    assert (cfg.kernel.re_number_density, cfg.kernel.re_gradient, cfg.kernel.re_laplacian) == (2.1, 2.1, 3.1)
    assert cfg.kernel.surface_threshold == 0.97


def test_textbook_and_report_methods():
    t = resolve("still_water", {"method.name": "standard_textbook"})
    assert (t.source.relaxation, t.source.compressibility, t.kernel.consistent_ppe) == (1.0, 0.0, False)
    k = resolve("still_water", {"method.name": "kk_report"})
    assert (k.source_name, k.source.beta, k.source.gamma, k.kernel.consistent_ppe) == (
        "kondo_koshizuka", 0.64, 0.15, True)
    assert resolve("still_water", {"method.name": "kk_report_nogain"}).kernel.consistent_ppe is False


@pytest.mark.parametrize("name", sorted(METHODS))
def test_every_method_resolves_states_its_gain_and_round_trips(name):
    m = METHODS[name]
    assert m.source in SOURCE_TERMS and "kernel.consistent_ppe" in m.values and m.reference
    cfg = resolve("still_water", {"method.name": name})
    assert cfg.method_name == name and cfg.to_dict()["method"] == {"name": name}
    assert from_dict(cfg.to_dict()) == cfg


def test_explicit_keys_override_a_method_and_contradictions_are_refused():
    cfg = resolve("still_water", {"method.name": "standard_public", "source.relaxation": 0.5})
    assert (cfg.source.relaxation, cfg.source.compressibility) == (0.5, 0.45e-9)
    with pytest.raises(ConfigError, match="contradicts method 'standard_public'"):
        resolve("still_water", {"method.name": "standard_public", "source.name": "kondo_koshizuka"})
    with pytest.raises(ConfigError, match="did you mean 'standard_public'"):
        resolve("still_water", {"method.name": "standard_publik"})


def test_divergence_sources_get_no_projection_gain():
    """The rule of kernel/source_terms.py, Tanaka-Masunaga included (its gain was the inconsistency)."""
    for source in ("tanaka_masunaga", "khayyer_gotoh_hs", "khayyer_gotoh_ecs"):
        cfg = resolve("still_water", {"source.name": source, "kernel.consistent_ppe": True})
        assert kernel_setup(cfg, 0.0025, 2).ppe_gain == 1.0
    kk = resolve("still_water", {"method.name": "kk_report"})
    assert kernel_setup(kk, 0.0025, 2).ppe_gain == pytest.approx(lattice_constants(2.1, 2).projection_gain)


def test_the_gain_is_a_relaxation_of_one_over_g0():
    """standard_consistent (relaxation 1, gain g0) and relaxation 1/g0 without the gain solve the same PPE up to
    a factor g0 on A and on b: the same trajectory to solver tolerance (docs/kernel.md, methods.py)."""
    g0 = lattice_constants(2.1, 2).projection_gain
    kw = {"scene.dh": 0.05, "run.end_time": 0.3}
    a = simulate(resolve("still_water", {"method.name": "standard_consistent", **kw}))
    b = simulate(resolve("still_water", {"source.name": "standard", "source.relaxation": 1.0 / g0,
                                         "kernel.consistent_ppe": False, **kw}))
    assert a.status == b.status == "ok"
    for k in ("max_velocity", "pressure_std_pct", "compression_ratio", "gradient_error_pct"):
        assert a.metrics[k] == pytest.approx(b.metrics[k], rel=1e-4), k


def test_run_cli_takes_a_method_and_the_record_names_it(tmp_path):
    import json

    from mps_opt.run import main

    out = tmp_path / "r.json"
    assert main(["still_water", "--method", "standard_public", "--dh", "0.1", "--end-time", "0.05",
                 "--json", str(out)]) == 0
    rec = json.loads(out.read_text())
    assert rec["method"] == "standard_public" and rec["config"]["source"]["relaxation"] == 0.2


TUNED = {"standard_tuned": "tune-standard", "kk_nogain_tuned": "tune-kk-nogain", "kk_gain_tuned": "tune-kk-gain",
         "tanaka_masunaga_tuned": "tune-tanaka-masunaga", "hs_tuned": "tune-hs", "ecs_tuned": "tune-ecs"}


@pytest.mark.parametrize("name,study", sorted(TUNED.items()))
def test_tuned_methods_are_their_tuning_study_optimum(name, study):
    """Each tuned method is the optimum its tuning study measured (summary shipped in docs/figures/tune/), to the
    3 significant figures the registry keeps; its source and gain are the study's."""
    import json
    from pathlib import Path

    from mps_opt.study.definition import load_study

    summary = json.loads((Path(__file__).resolve().parents[1] / "docs" / "figures" / "tune" /
                          f"{study}.summary.json").read_text())
    method = METHODS[name]
    assert method.role == "tuned" and method.source == summary["source_name"]
    for axis in summary["inputs"]:
        assert method.values[axis["key"]] == pytest.approx(summary["optimum"][axis["name"]], rel=5e-3)
    assert method.values["kernel.consistent_ppe"] == load_study(study).set["kernel.consistent_ppe"]
