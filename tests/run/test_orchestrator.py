"""Run set-up checks of the orchestrator: controller mappings and the warnings a run records."""

import pytest
from hydra import compose, initialize_config_dir

from nnltl.errors import SpecError
from nnltl.run.app import CONF_DIR
from nnltl.run.orchestrator import build_problem, run, run_record


def config(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(
            config_name="config",
            overrides=[
                "+experiment=paper_example",
                "tracking=none",
                "plots.enabled=false",
                "validation.samples=200",
                "counterexample.samples=100",
                *overrides,
            ],
        )


def test_a_controller_mapping_to_an_unknown_controller_is_an_error():
    with pytest.raises(SpecError, match="maps l1 to xi9, but no such controller is configured"):
        build_problem(config("+spec.controller_of.l1=xi9"))


def test_a_goal_region_without_a_controller_is_a_warning_in_the_result():
    summary = run_record(run(config("~controllers.xi2", "composition=time"))).to_dict()
    assert summary["verdict"] == "not_verified"
    warning = "goal region l2 has no dedicated controller (xi2 is not configured; map it with spec.controller_of): "
    assert any(
        w.startswith(warning + "edges whose goal needs l2 try every configured controller") for w in summary["warnings"]
    )
    assert {a["controller"] for a in summary["attempts"] if a["to"] == "2"} == {"xi1"}  # the only one there is


def test_a_run_without_trouble_records_no_warnings():
    summary = run_record(run(config())).to_dict()
    assert summary["verdict"] == "verified" and summary["warnings"] == []


def test_the_record_of_a_library_run_has_the_versions_its_stages_declare():
    versions = run_record(run(config("reach=interval"))).versions
    assert "python" in versions and "lark" in versions and "mona" in versions  # declared by the mona DFA builder


def test_the_event_triggered_composition_runs_through_the_engine():
    summary = run_record(run(config("composition=event", "validation.samples=2000"))).to_dict()
    assert summary["verdict"] == "verified" and summary["composition"] == "event" and summary["edge_rule"] is None
    assert summary["strategy"]["kind"] == "event" and set(summary["strategy"]["mode"].values()) <= {"xi1", "xi2"}
    v = summary["validation"]
    assert v["samples"] == v["done"] == 2000 and v["outside_tube"] == 0
    assert summary["total_horizon"] == summary["strategy"]["horizon"] and summary["attempts"]


def test_a_formula_that_is_not_co_safe_is_a_warning_that_says_how_it_is_read():
    summary = run_record(run(config("spec.formula='G !l2'"))).to_dict()
    (warning,) = [w for w in summary["warnings"] if "co-safe" in w]
    assert "finite word" in warning and "G !l2 holds on the empty strategy" in warning


def test_the_record_fingerprints_every_controller_as_the_run_read_it():
    import hashlib

    from nnltl.config.stages import resolve_path

    cfg = config("reach=interval")
    summary = run_record(run(cfg)).to_dict()
    problem = build_problem(cfg)
    assert set(summary["controllers"]) == set(problem.controllers)
    for name, entry in summary["controllers"].items():
        path = resolve_path(str(cfg.controllers[name])).resolve()
        assert entry == {
            "file": str(path),
            "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "weights_sha256": problem.controllers[name].weights_sha256(),
        }


def test_the_log_says_which_region_x0_reads_and_names_the_state_the_search_starts_in(caplog):
    with caplog.at_level("INFO", logger="nnltl.run.orchestrator"):
        run(config("composition=time", "reach=interval", "validation.samples=0"))
    assert "X0 reads no region (symbol {}), the time composition starts in state 1 (start)" in caplog.text
