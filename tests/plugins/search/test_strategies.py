"""The search strategies on a suite of tasks where they differ."""

import pytest
from hydra import compose, initialize_config_dir

from nnltl.run.app import CONF_DIR, execute

SUITE = ["paper_example", "search_gap", "search_dwell", "case1", "case2", "case3"]
STRATEGIES = ["dfs", "bfs", "exhaustive"]


def run(experiment: str, search: str, tmp_path, *extra: str) -> dict:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                f"+experiment={experiment}",
                f"search={search}",
                "composition=time",  # the search is the time composition's stage
                "tracking=none",
                "plots.enabled=false",
                "counterexample.samples=0",
                *extra,
            ],
        )
    code, summary = execute(cfg, tmp_path)
    assert code == 0, summary.get("error")
    return summary


@pytest.fixture(scope="module")
def verdicts(tmp_path_factory):
    return {(e, s): run(e, s, tmp_path_factory.mktemp(f"{e}-{s}")) for e in SUITE for s in STRATEGIES}


# Each strategy's verdict on each task: dfs and bfs keep the first controller that verifies an edge and never
# dwell, so the gap and dwell tasks need the exhaustive search; case III fails for real (refuted by simulation).
VERIFIED, NOT = "verified", "not_verified"
EXPECTED = {
    "paper_example": (VERIFIED, VERIFIED, VERIFIED),
    "search_gap": (NOT, NOT, VERIFIED),
    "search_dwell": (NOT, NOT, VERIFIED),
    "case1": (VERIFIED, VERIFIED, VERIFIED),
    "case2": (VERIFIED, VERIFIED, VERIFIED),
    "case3": (NOT, NOT, NOT),
}
RUNS = [(e, s, verdict) for e in SUITE for s, verdict in zip(STRATEGIES, EXPECTED[e], strict=True)]


def test_the_expected_verdicts_cover_the_suite_and_exhaustive_verifies_whatever_dfs_does():
    assert set(EXPECTED) == set(SUITE)
    assert all(EXPECTED[e][2] == VERIFIED for e in SUITE if EXPECTED[e][0] == VERIFIED)


@pytest.mark.slow
@pytest.mark.parametrize("experiment, search, verdict", RUNS)
def test_each_strategy_has_its_verdict_on_each_task(verdicts, experiment, search, verdict):
    assert verdicts[(experiment, search)]["verdict"] == verdict


@pytest.mark.slow
@pytest.mark.parametrize("experiment, search", [(e, s) for e, s, verdict in RUNS if verdict == VERIFIED])
def test_every_verified_strategy_passes_validation(verdicts, experiment, search):
    v = verdicts[(experiment, search)]["validation"]
    assert (
        v["samples"] >= 10_000
        and v["rejected_words"] == 0
        and v["outside_reach_sets"] == 0
        and v["left_workspace"] == 0
    )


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
def test_shortest_objective_minimises_the_total_horizon(verdicts, tmp_path):
    first = verdicts[("search_gap", "exhaustive")]
    shortest = run("search_gap", "exhaustive", tmp_path, "search.objective=shortest")
    assert shortest["verdict"] == "verified" and shortest["total_horizon"] < first["total_horizon"]


def test_caps_hit_are_reported(tmp_path):
    summary = run("search_dwell", "exhaustive", tmp_path, "search.max_reach_calls=2")
    assert summary["verdict"] == "not_verified" and "max_reach_calls" in summary["search"]["caps_hit"]
