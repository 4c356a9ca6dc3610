"""The search strategies on a suite of tasks where they differ."""

import pytest
from hydra import compose, initialize_config_dir

from nnltl.run.app import CONF_DIR, execute

SUITE = ["paper_example", "search_gap", "search_dwell", "case1", "case2", "case3"]
STRATEGIES = ["dfs", "bfs", "exhaustive"]


def run(experiment: str, search: str, tmp_path, *extra: str) -> dict:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"+experiment={experiment}", f"search={search}", "tracking=none",
                                                       "plots.enabled=false", "counterexample.samples=0", *extra])
    code, summary = execute(cfg, tmp_path)
    assert code == 0, summary.get("error")
    return summary


@pytest.fixture(scope="module")
def verdicts(tmp_path_factory):
    return {(e, s): run(e, s, tmp_path_factory.mktemp(f"{e}-{s}")) for e in SUITE for s in STRATEGIES}


@pytest.mark.slow
@pytest.mark.parametrize("experiment", ["paper_example", "case1", "case2"])
def test_all_strategies_agree_on_the_paper_tasks(verdicts, experiment):
    assert len({verdicts[(experiment, s)]["verdict"] for s in STRATEGIES}) == 1


@pytest.mark.slow
@pytest.mark.parametrize("experiment", SUITE)
def test_whatever_dfs_verifies_exhaustive_verifies(verdicts, experiment):
    if verdicts[(experiment, "dfs")]["verdict"] == "verified":
        assert verdicts[(experiment, "exhaustive")]["verdict"] == "verified"


@pytest.mark.slow
@pytest.mark.parametrize("experiment", ["search_gap", "search_dwell"])
def test_gap_tasks_need_the_exhaustive_search(verdicts, experiment):
    assert verdicts[(experiment, "dfs")]["verdict"] == "not_verified"
    ex = verdicts[(experiment, "exhaustive")]
    assert ex["verdict"] == "verified"
    v = ex["validation"]
    assert v["samples"] >= 10_000 and v["rejected_words"] == 0 and v["outside_reach_sets"] == 0 and v["left_workspace"] == 0


@pytest.mark.slow
def test_search_gap_needs_more_than_the_first_verifying_controller(verdicts, tmp_path):
    """dfs keeps xi1 on the first edge and fails; exhaustive gets to l3 (with xi3, directly or by a dwell)."""
    strategy = verdicts[("search_gap", "exhaustive")]["strategy"]
    assert "xi3" in [s["controller"] for s in strategy]
    shortest = run("search_gap", "exhaustive", tmp_path, "search.objective=shortest")
    assert [(s["controller"], s["horizon"]) for s in shortest["strategy"]] == [("xi3", 3), ("xi2", 3)]


@pytest.mark.slow
def test_search_dwell_dwells_before_leaving(verdicts):
    strategy = verdicts[("search_dwell", "exhaustive")]["strategy"]
    assert strategy[0]["from"] == strategy[0]["to"] and strategy[0]["controller"] == "xi1"
    assert strategy[-1]["controller"] == "xi2"


@pytest.mark.slow
def test_a_verified_case_iii_would_have_a_validated_strategy(verdicts):
    for s in STRATEGIES:
        summary = verdicts[("case3", s)]
        if summary["verdict"] == "verified":
            assert summary["validation"]["rejected_words"] == 0 and summary["validation"]["outside_reach_sets"] == 0


@pytest.mark.slow
def test_shortest_objective_minimises_the_total_horizon(verdicts, tmp_path):
    first = verdicts[("search_gap", "exhaustive")]
    shortest = run("search_gap", "exhaustive", tmp_path, "search.objective=shortest")
    assert shortest["verdict"] == "verified" and shortest["total_horizon"] < first["total_horizon"]


def test_caps_hit_are_reported(tmp_path):
    summary = run("search_dwell", "exhaustive", tmp_path, "search.max_reach_calls=2")
    assert summary["verdict"] == "not_verified" and "max_reach_calls" in summary["search"]["caps_hit"]
