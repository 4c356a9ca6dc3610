"""The printed summary (readable, each distinct failure once) and the versions record."""

import json
import shutil

import numpy as np
import pytest

from nnltl.compose.record import DFAInfo, RunRecord, Verdict
from nnltl.compose.tube import EventStrategy
from nnltl.compose.verdict import Attempt, Counterexample, Outcome, TimeStrategy
from nnltl.problem.automaton import edge_text
from nnltl.run.app import execute
from nnltl.run.results import CORE_REQUIRES, format_summary, stage_versions, versions
from nnltl.stage import Stage
from tests.helpers import cfg_for, event_run


def attempt(t0: int, detail: str = "R_3 may read {l3}, which moves the DFA out of 1: touches l3", **kwargs) -> Attempt:
    return Attempt("1", "2", "xi1", Outcome.ENTERS_FORBIDDEN, 3, detail, 0.0, 0.0, None, t0, **kwargs)


def dfa_info(names: dict[str, str] | None = None) -> DFAInfo:
    return DFAInfo(["1", "2"], "1", "1", [], [], [], [], [], state_names=names or {})


def read(path) -> RunRecord:
    return RunRecord.read(path / "result.json")


def test_repeated_failures_are_printed_once_with_their_count_and_start_steps():
    text = format_summary(RunRecord(Verdict.NOT_VERIFIED, formula="F l1", attempts=[attempt(t) for t in range(25)]))
    lines = [line for line in text.splitlines() if "enters_forbidden" in line]
    assert len(lines) == 1 and "[25 times, from steps 0, 1, 2, 3, 4, 5, 6, 7, ...]" in lines[0]


def test_different_failures_stay_apart():
    text = format_summary(
        RunRecord(Verdict.NOT_VERIFIED, formula="F l1", attempts=[attempt(0), attempt(2, "R_3 leaves the workspace")])
    )
    assert len([line for line in text.splitlines() if "enters_forbidden" in line]) == 2 and "times" not in text


class _Stage(Stage):
    """A stage that declares one installed distribution, one that is not installed, and a tool."""

    requires = ("numpy", "no-such-distribution-nnltl")

    @classmethod
    def tool_versions(cls) -> dict[str, str]:
        return {"some-tool": "1.2"}


def test_a_stage_reports_the_distributions_it_requires_and_its_tools():
    assert stage_versions(_Stage) == {
        "numpy": np.__version__,
        "no-such-distribution-nnltl": "not installed",
        "some-tool": "1.2",
    }
    assert stage_versions(Stage) == {}  # a stage that declares nothing adds nothing
    assert stage_versions(object) == stage_versions(len) == {}  # nor does a target that is no stage class


def test_versions_are_the_core_packages_plus_those_of_the_configured_stages():
    core = versions()
    assert set(core) == {"python", *CORE_REQUIRES}
    interval = versions(cfg_for("+experiment=paper_example", "reach=interval", "dfa=progression", "tracking=none"))
    assert set(interval) == set(core) | {"ltlf2dfa", "lark"}
    sdp = versions(cfg_for("+experiment=paper_example", "reach=sdp", "dfa=progression", "tracking=mlflow"))
    assert set(sdp) == set(interval) | {"scs", "cvxopt", "mlflow"}
    assert all(isinstance(v, str) for v in sdp.values())


def test_result_json_records_the_versions_of_the_stages_the_run_used(tmp_path):
    cfg = cfg_for(
        "+experiment=paper_example",
        "reach=interval",
        "dfa=mona",
        "tracking=none",
        "plots.enabled=false",
        "validation.samples=200",
    )
    code, summary = execute(cfg, tmp_path)
    assert code == 0
    written = json.loads((tmp_path / "result.json").read_text())["versions"]
    assert written == summary["versions"] and {"python", "nnltl", "ltlf2dfa"} <= set(written)
    assert (
        ("mona" in written) == (shutil.which("mona") is not None) and "scs" not in written and "mlflow" not in written
    )


def test_a_safety_goal_without_a_region_is_attempted_with_every_controller(tmp_path, caplog):
    """X(!l1 & !l2): the goal of its only edge needs no region, so no controller is its own; every configured one is
    tried (before: the edge was skipped and the run not verified without an attempt)."""
    import logging

    with caplog.at_level(logging.INFO, logger="nnltl"):
        code, summary = execute(
            cfg_for(
                "+experiment=paper_example",
                "composition=time",  # the time search's account of attempting no edge
                "tracking=none",
                "plots.enabled=false",
                'spec.formula="X(!l1 & !l2)"',
            ),
            tmp_path,
        )
    assert code == 0 and summary["verdict"] == "verified" and summary["search"]["skipped_edges"] == []
    assert [(a["from"], a["to"], a["controller"], a["outcome"]) for a in summary["attempts"]] == [
        ("2", "3", "xi1", "verified")
    ]
    assert summary["validation"]["rejected_words"] == 0 and "skipped" not in caplog.text


def test_a_not_verified_verdict_without_attempts_prints_why():
    """A search that skipped its only edge: the summary says so, and that no edge was attempted."""
    names = {"1": "start", "2": "accepting for good"}
    reason = "no controller configured"
    record = RunRecord(
        Verdict.NOT_VERIFIED,
        formula="X true",
        dfa=dfa_info(names),
        search={"caps_hit": [], "skipped_edges": [{"from": "1", "to": "2", "reason": reason}]},
    )
    lines = format_summary(record).splitlines()
    assert lines[1:3] == [f"  {edge_text('1', '2', names)}: skipped: {reason}", "  no edge was attempted"]


def test_not_verified_reasons_name_a_depth_cap_and_an_empty_search():
    from nnltl.run.results import not_verified_reasons

    record = RunRecord(
        Verdict.NOT_VERIFIED, dfa=dfa_info(), search={"max_depth": 1, "caps_hit": ["max_depth"], "skipped_edges": []}
    )
    assert not_verified_reasons(record) == ["the search stopped at its max_depth cap 1", "no edge was attempted"]
    record.search = {"caps_hit": [], "skipped_edges": []}
    assert not_verified_reasons(record) == [
        "no edge was attempted: the search found no DFA edge from state 1 worth verifying"
    ]


@pytest.mark.parametrize("verdict", ["verified", "not_verified"])
def test_the_summary_of_an_event_run_names_its_states_and_mode_map(tmp_path, verdict):
    _, _summary = event_run(tmp_path, verdict)
    text = format_summary(read(tmp_path))
    assert text.startswith(f"verdict: {verdict.upper()}")
    if verdict == "verified":
        assert (
            "strategy (event-triggered mode map): 1 (start): xi1, 2 (after l1): xi2" in text
            and "validation (supervisor)" in text
        )
    else:
        assert "in state 1 (start) with xi1: goal_not_reached at step 2" in text and "strategy" not in text
        failure = _summary["search"]["failure"]  # the search's most informative failure, its detail printed
        assert failure["outcome"] == "goal_not_reached" and f"  failure: {failure['detail']}" in text.splitlines()


NAMES = {"1": "start", "2": "after l1", "3": "rejecting sink", "4": "accepting for good"}


def test_the_summary_names_the_dfa_states_of_the_strategy_and_of_a_failure_into_the_rejecting_sink():
    failed = attempt(
        0,
        "R_5 may read {l2}, which moves the DFA out of 1 (start) into 3 (rejecting sink): touches l2",
        counterexample=Counterexample(
            True, 20, enters_forbidden=20, x0=[0.0, 0.0], kind="enters_forbidden", step=5, symbol=["l2"], dfa_state="3"
        ),
    )
    strategy = TimeStrategy.from_dict(
        [
            {"controller": "xi1", "horizon": 3, "from": "1", "to": "2", "t0": 0},
            {"controller": "xi2", "horizon": 2, "from": "2", "to": "4", "t0": 3},
        ]
    )
    text = format_summary(
        RunRecord(
            Verdict.VERIFIED, formula="F l2 & (!l2 U l1)", strategy=strategy, attempts=[failed], dfa=dfa_info(NAMES)
        )
    )
    lines = text.splitlines()
    assert (
        lines[1]
        == "strategy: xi1 x3 (1 start -> 2 after l1), xi2 x2 (2 after l1 -> 4 accepting for good); total horizon 5"
    )
    assert lines[2].startswith("  1 start -> 2 after l1 with xi1: enters_forbidden at step 3: ")
    assert lines[3].endswith("(enters_forbidden at step 5, reading l2 -> 3 rejecting sink)")
    event = format_summary(
        RunRecord(
            Verdict.VERIFIED, strategy=EventStrategy({"1": "xi1", "2": "xi2"}, {}, 5, 5, None), dfa=dfa_info(NAMES)
        )
    )
    assert "mode map): 1 (start): xi1, 2 (after l1): xi2;" in event


def test_a_run_names_its_dfa_states_in_result_json_and_the_summary(tmp_path):
    code, _summary = execute(
        cfg_for(
            "+experiment=paper_example",
            "reach=interval",
            "tracking=none",
            "plots.enabled=false",
            "validation.samples=200",
        ),
        tmp_path,
    )
    assert code == 0
    written = json.loads((tmp_path / "result.json").read_text())
    assert written["dfa"]["state_names"] == NAMES  # MONA's numbers for F l2 & (!l2 U l1)
    assert [(s["from_name"], s["to_name"]) for s in written["strategy"]] == [
        ("start", "after l1"),
        ("after l1", "accepting for good"),
    ]
    assert "strategy: xi1 x3 (1 start -> 2 after l1), xi2 x2 (2 after l1 -> 4 accepting for good)" in format_summary(
        read(tmp_path)
    )


def test_case1s_summary_names_the_regions_its_strategy_visits_and_the_accepting_state(tmp_path):
    code, summary = execute(
        cfg_for("+experiment=case1", "tracking=none", "plots.enabled=false", "validation.samples=200"), tmp_path
    )
    assert code == 0 and summary["verdict"] == "verified"
    names = summary["dfa"]["state_names"]
    assert sorted(names.values()) == ["accepting for good", "after l1", "after l2", "rejecting sink", "start"]
    (line,) = [line for line in format_summary(read(tmp_path)).splitlines() if line.startswith("strategy:")]
    steps = [f"({edge_text(s['from'], s['to'], names)})" for s in summary["strategy"]]
    assert (
        all(step in line for step in steps)
        and steps[0].startswith("(1 start -> ")
        and steps[-1].endswith("accepting for good)")
    )
